//! Postcard payload of a flight package.
//!
//! postcard is not self-describing: field order is the wire order and must only change with
//! [`crate::header::FORMAT_MAJOR`]. Integers of 16 bits or more are varints, so every bulk array
//! (waypoints, CKM cells, weights) travels as a borrowed `&[u8]` in little-endian fixed-width
//! layout, decoded on access. Validation lives in the firmware parser.

use heapless::Vec;
use serde::{Deserialize, Serialize};

use crate::grid::GridSpec;

/// Most UAVs one package plans for.
pub const MAX_UAVS: usize = 8;
/// Most layers of the actor MLP.
pub const MAX_LAYERS: usize = 4;
/// Widest actor layer (inputs or outputs).
pub const MAX_LAYER_WIDTH: usize = 128;
/// CKM cell code reserved for no-fly or unknown cells.
pub const NO_FLY_CODE: u8 = 255;
/// Bytes per waypoint in [`UavPlan::waypoints_mm`]: x then y, i32 little endian.
pub const WAYPOINT_BYTES: usize = 8;

/// What a waypoint is for ([`UavPlan::waypoint_kinds`], one byte each).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaypointKind {
    /// An inspection target: the mission is complete only when every one is captured.
    Target,
    /// A via-point of the planned path around buildings: flown through, not counted.
    Via,
}

impl WaypointKind {
    /// Wire code: 0 target, 1 via-point.
    pub const fn code(self) -> u8 {
        match self {
            WaypointKind::Target => 0,
            WaypointKind::Via => 1,
        }
    }

    /// Kind of a wire code, `None` for an unknown one.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(WaypointKind::Target),
            1 => Some(WaypointKind::Via),
            _ => None,
        }
    }
}

/// The whole payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Payload<'a> {
    /// Per-UAV plans.
    #[serde(borrow)]
    pub mission: Mission<'a>,
    /// Quantised channel knowledge map.
    #[serde(borrow)]
    pub ckm: CkmTiles<'a>,
    /// Quantised SAC actor; `None` flies the proportional fallback.
    #[serde(borrow)]
    pub actor: Option<Actor<'a>>,
    /// WGS84 origin of the local frame.
    pub origin: GeoOrigin,
    /// What produced the package.
    #[serde(borrow)]
    pub meta: Metadata<'a>,
}

/// Plans for every UAV of the mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mission<'a> {
    /// One plan per UAV, index = UAV id.
    #[serde(borrow)]
    pub uavs: Vec<UavPlan<'a>, MAX_UAVS>,
}

/// One UAV's plan, local metric frame (x east, y north, mm).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct UavPlan<'a> {
    /// Start and return point (mm).
    pub depot_mm: [i32; 2],
    /// Ordered waypoints: [`WAYPOINT_BYTES`] per waypoint, (x, y) i32 LE in mm.
    pub waypoints_mm: &'a [u8],
    /// One [`WaypointKind`] code per waypoint (0 target, 1 via-point).
    pub waypoint_kinds: &'a [u8],
    /// Flight altitude above the local origin (mm).
    pub altitude_mm: i32,
    /// Capture radius r (mm): a waypoint counts as visited within it.
    pub capture_radius_mm: i32,
    /// Speed limit ξ_max (mm/s).
    pub speed_max_mm_s: i32,
    /// Acceleration limit a_max (mm/s²).
    pub accel_max_mm_s2: i32,
    /// Control period (µs).
    pub control_period_us: u32,
}

impl UavPlan<'_> {
    /// Number of waypoints (whole records only).
    pub fn waypoint_count(&self) -> usize {
        self.waypoints_mm.len() / WAYPOINT_BYTES
    }

    /// Kind of waypoint `index`, or `None` past the end or for an unknown code.
    pub fn waypoint_kind(&self, index: usize) -> Option<WaypointKind> {
        self.waypoint_kinds
            .get(index)
            .and_then(|&code| WaypointKind::from_code(code))
    }

    /// Number of inspection targets among the waypoints.
    pub fn target_count(&self) -> usize {
        self.waypoint_kinds
            .iter()
            .filter(|&&code| code == WaypointKind::Target.code())
            .count()
    }

    /// Waypoint `index` (mm), or `None` past the end.
    pub fn waypoint_mm(&self, index: usize) -> Option<[i32; 2]> {
        let at = index.checked_mul(WAYPOINT_BYTES)?;
        match self.waypoints_mm.get(at..at.checked_add(WAYPOINT_BYTES)?)? {
            &[a, b, c, d, e, f, g, h] => Some([
                i32::from_le_bytes([a, b, c, d]),
                i32::from_le_bytes([e, f, g, h]),
            ]),
            _ => None,
        }
    }
}

/// Quantised CKM: dBm = `dbm_offset_cdb + code · dbm_step_cdb` (centi-dB), code 255 = no-fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CkmTiles<'a> {
    /// Grid bounds and size.
    pub grid: GridSpec,
    /// Tile height in cells; divides `grid.rows`.
    pub tile_rows: u16,
    /// Tile width in cells; divides `grid.cols`.
    pub tile_cols: u16,
    /// dBm of code 0, in centi-dB (0.01 dB).
    pub dbm_offset_cdb: i32,
    /// dBm per code step, in centi-dB; > 0.
    pub dbm_step_cdb: u16,
    /// RSS mapped to quality 0 (centi-dB).
    pub quality_floor_cdb: i32,
    /// RSS mapped to quality 1 (centi-dB); > floor.
    pub quality_ceil_cdb: i32,
    /// `rows · cols` codes, tile-major: tiles row by row, cells row-major inside a tile.
    pub cells: &'a [u8],
}

impl CkmTiles<'_> {
    /// Index into [`CkmTiles::cells`] of cell (row, col) in the tile-major layout, or `None`
    /// for zero tile sizes. Checked arithmetic: the flight image links no panic path.
    #[inline]
    pub fn cell_offset(&self, row: usize, col: usize) -> Option<usize> {
        let (tile_rows, tile_cols) = (self.tile_rows as usize, self.tile_cols as usize);
        let tiles_per_row = (self.grid.cols as usize).checked_div(tile_cols)?;
        let tile = row.checked_div(tile_rows)? * tiles_per_row + col.checked_div(tile_cols)?;
        Some(
            tile * tile_rows * tile_cols
                + row.checked_rem(tile_rows)? * tile_cols
                + col.checked_rem(tile_cols)?,
        )
    }
}

/// Storage of one layer's weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WeightFormat {
    /// One i8 per weight, row-major (`outputs × inputs`).
    I8,
    /// One i16 LE per weight, row-major, values within i8 range.
    I16,
    /// One i16 LE per weight (values within i8 range) in SMLAD order: output rows in pairs,
    /// inputs in blocks of 4; for row pair p, block b: rows 2p then 2p+1, 4 weights each
    /// (16 bytes). Needs `outputs` even and `inputs % 4 == 0`; the writer 4-aligns the data so
    /// the Cortex-M4 kernel loads a block with one LDM.
    I16RowPairs,
}

impl WeightFormat {
    /// Bytes per weight.
    pub const fn bytes(self) -> usize {
        match self {
            WeightFormat::I8 => 1,
            WeightFormat::I16 | WeightFormat::I16RowPairs => 2,
        }
    }

    /// Byte offset of weight (output `o`, input `i`) in a layer with `inputs` inputs.
    pub const fn offset(self, inputs: usize, o: usize, i: usize) -> usize {
        match self {
            WeightFormat::I8 => o * inputs + i,
            WeightFormat::I16 => 2 * (o * inputs + i),
            WeightFormat::I16RowPairs => {
                2 * (((o / 2) * (inputs / 4) + i / 4) * 8 + (o % 2) * 4 + i % 4)
            }
        }
    }
}

/// Activation after requantisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    /// Clamp to [0, 127].
    Relu,
    /// Clamp to [−128, 127] (output layer: tanh follows through the LUT).
    Linear,
}

/// One fully connected layer, CMSIS-NN s8 convention with zero points 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Layer<'a> {
    /// Input width.
    pub inputs: u16,
    /// Output width (channels).
    pub outputs: u16,
    /// Weight storage.
    pub weight_format: WeightFormat,
    /// 0–3 zero bytes the writer inserts so that `weights` starts 4-byte aligned relative to
    /// the package start.
    pub pad: &'a [u8],
    /// `outputs × inputs` weights in `weight_format` layout.
    pub weights: &'a [u8],
    /// i32 LE bias per output, in units of input_scale · weight_scale.
    pub biases: &'a [u8],
    /// i32 LE Q31 multiplier per output channel.
    pub multipliers: &'a [u8],
    /// i8 shift per output channel (TFLite sign: > 0 left).
    pub shifts: &'a [u8],
    /// Activation clamp.
    pub activation: Activation,
}

/// Quantised actor: Q12 observation → int8 → layers → int8 → tanh LUT → Q15 action.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Actor<'a> {
    /// i32 LE Q31 multiplier per observation feature (Q12 → int8 input).
    pub input_multipliers: &'a [u8],
    /// i8 shift per observation feature.
    pub input_shifts: &'a [u8],
    /// Layers in order; the last is [`Activation::Linear`] with 2 outputs.
    #[serde(borrow)]
    pub layers: Vec<Layer<'a>, MAX_LAYERS>,
    /// 256 i16 LE Q15 values: tanh of the output layer's int8 value `q` at index `q + 128`.
    pub tanh_lut_q15: &'a [u8],
}

/// WGS84 origin of the local frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GeoOrigin {
    /// Latitude, 1e-7 degrees.
    pub lat_e7: i32,
    /// Longitude, 1e-7 degrees.
    pub lon_e7: i32,
    /// Altitude above the WGS84 ellipsoid (mm).
    pub alt_mm: i32,
}

/// Provenance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Metadata<'a> {
    /// Tool and version that wrote the package.
    pub producer: &'a str,
    /// Free text (scene, training run).
    pub notes: &'a str,
    /// Seed of the run that produced it.
    pub seed: u64,
    /// Creation time, Unix seconds (0 when reproducible builds ask for it).
    pub created_unix_s: u64,
}
