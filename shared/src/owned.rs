//! Owned mirror of the payload, for writers (host trainer, HIL, tests). Feature `alloc`.

use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;

use crate::encode::{EncodeError, encode};
use crate::grid::GridSpec;
use crate::header::{HEADER_LEN, MAX_PAYLOAD_LEN};
use crate::schema::{
    Activation, Actor, CkmTiles, GeoOrigin, Layer, MAX_LAYERS, MAX_UAVS, Metadata, Mission,
    Payload, UavPlan, WaypointKind, WeightFormat,
};

/// One UAV's plan with owned waypoints (mm).
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedUavPlan {
    /// Start and return point (mm).
    pub depot_mm: [i32; 2],
    /// Ordered waypoints (mm).
    pub waypoints_mm: Vec<[i32; 2]>,
    /// Kind of each waypoint (same length as `waypoints_mm`).
    pub waypoint_kinds: Vec<WaypointKind>,
    /// Altitude (mm).
    pub altitude_mm: i32,
    /// Capture radius (mm).
    pub capture_radius_mm: i32,
    /// ξ_max (mm/s).
    pub speed_max_mm_s: i32,
    /// a_max (mm/s²).
    pub accel_max_mm_s2: i32,
    /// Control period (µs).
    pub control_period_us: u32,
}

/// CKM codes in row-major order (row = y); tiled on encode.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedCkm {
    /// Grid.
    pub grid: GridSpec,
    /// Tile height (cells).
    pub tile_rows: u16,
    /// Tile width (cells).
    pub tile_cols: u16,
    /// dBm of code 0 (centi-dB).
    pub dbm_offset_cdb: i32,
    /// dBm per code (centi-dB).
    pub dbm_step_cdb: u16,
    /// Quality 0 at this RSS (centi-dB).
    pub quality_floor_cdb: i32,
    /// Quality 1 at this RSS (centi-dB).
    pub quality_ceil_cdb: i32,
    /// `rows · cols` codes, row-major.
    pub codes_row_major: Vec<u8>,
}

/// One quantised layer with owned arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedLayer {
    /// Input width.
    pub inputs: u16,
    /// Output width.
    pub outputs: u16,
    /// Storage of the weights.
    pub weight_format: WeightFormat,
    /// `outputs × inputs` int8 weights, row-major.
    pub weights: Vec<i8>,
    /// Bias per output.
    pub biases: Vec<i32>,
    /// Q31 multiplier per output.
    pub multipliers: Vec<i32>,
    /// Shift per output.
    pub shifts: Vec<i8>,
    /// Activation.
    pub activation: Activation,
}

/// Quantised actor with owned arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedActor {
    /// Q31 multiplier per observation feature.
    pub input_multipliers: Vec<i32>,
    /// Shift per observation feature.
    pub input_shifts: Vec<i8>,
    /// Layers.
    pub layers: Vec<OwnedLayer>,
    /// tanh table, Q15, index `q + 128`.
    pub tanh_lut_q15: Vec<i16>,
}

/// Everything a package holds, owned.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedPackage {
    /// Plans, one per UAV.
    pub uavs: Vec<OwnedUavPlan>,
    /// CKM.
    pub ckm: OwnedCkm,
    /// Actor, if any.
    pub actor: Option<OwnedActor>,
    /// WGS84 origin.
    pub origin: GeoOrigin,
    /// Producer.
    pub producer: String,
    /// Notes.
    pub notes: String,
    /// Seed.
    pub seed: u64,
    /// Unix seconds.
    pub created_unix_s: u64,
}

/// Byte offsets (from the package start) of each layer's weights in an encoded package.
fn weight_offsets(bytes: &[u8]) -> Vec<usize> {
    let Some(body) = bytes.get(HEADER_LEN..) else {
        return Vec::new();
    };
    match postcard::take_from_bytes::<Payload<'_>>(body) {
        Ok((payload, _)) => payload
            .actor
            .map(|a| {
                a.layers
                    .iter()
                    .map(|l| l.weights.as_ptr() as usize - bytes.as_ptr() as usize)
                    .collect()
            })
            .unwrap_or_default(),
        Err(_) => Vec::new(),
    }
}

/// Weights of a row-major i8 layer laid out as [`WeightFormat::I16RowPairs`]. Rows or inputs
/// that do not fit the blocking are left to the parser to reject (written row-major).
fn row_pairs(layer: &OwnedLayer) -> Vec<u8> {
    let (inputs, outputs) = (layer.inputs as usize, layer.outputs as usize);
    let mut out = vec![0u8; 2 * inputs * outputs];
    for o in 0..outputs {
        for i in 0..inputs {
            let w = layer.weights.get(o * inputs + i).copied().unwrap_or(0) as i16;
            let at = if outputs % 2 == 0 && inputs % 4 == 0 {
                WeightFormat::I16RowPairs.offset(inputs, o, i)
            } else {
                WeightFormat::I16.offset(inputs, o, i)
            };
            if let Some(dst) = out.get_mut(at..at + 2) {
                dst.copy_from_slice(&w.to_le_bytes());
            }
        }
    }
    out
}

fn le_i32(values: &[i32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Byte arrays the borrowed payload points into.
struct Buffers {
    waypoints: Vec<Vec<u8>>,
    kinds: Vec<Vec<u8>>,
    cells: Vec<u8>,
    actor: Option<ActorBuffers>,
}

struct ActorBuffers {
    input_multipliers: Vec<u8>,
    input_shifts: Vec<u8>,
    layers: Vec<[Vec<u8>; 4]>,
    lut: Vec<u8>,
}

impl OwnedCkm {
    /// Codes in tile-major order, as the package stores them. Tiles that do not divide the
    /// grid are left to the parser to reject: the cells are then written row-major.
    pub fn tile_major(&self) -> Vec<u8> {
        let (rows, cols) = (self.grid.rows as usize, self.grid.cols as usize);
        let (tr, tc) = (self.tile_rows as usize, self.tile_cols as usize);
        if tr == 0
            || tc == 0
            || rows % tr != 0
            || cols % tc != 0
            || self.codes_row_major.len() != rows * cols
        {
            return self.codes_row_major.clone();
        }
        let mut out = Vec::with_capacity(rows * cols);
        for tile_row in 0..rows / tr {
            for tile_col in 0..cols / tc {
                for r in 0..tr {
                    let start = (tile_row * tr + r) * cols + tile_col * tc;
                    out.extend_from_slice(
                        self.codes_row_major.get(start..start + tc).unwrap_or(&[]),
                    );
                }
            }
        }
        out
    }
}

impl OwnedPackage {
    fn buffers(&self) -> Buffers {
        Buffers {
            waypoints: self
                .uavs
                .iter()
                .map(|u| u.waypoints_mm.iter().flat_map(|w| le_i32(w)).collect())
                .collect(),
            kinds: self
                .uavs
                .iter()
                .map(|u| u.waypoint_kinds.iter().map(|k| k.code()).collect())
                .collect(),
            cells: self.ckm.tile_major(),
            actor: self.actor.as_ref().map(|a| ActorBuffers {
                input_multipliers: le_i32(&a.input_multipliers),
                input_shifts: a.input_shifts.iter().map(|&s| s as u8).collect(),
                layers: a
                    .layers
                    .iter()
                    .map(|l| {
                        let weights = match l.weight_format {
                            WeightFormat::I8 => l.weights.iter().map(|&w| w as u8).collect(),
                            WeightFormat::I16 => l
                                .weights
                                .iter()
                                .flat_map(|&w| (w as i16).to_le_bytes())
                                .collect(),
                            WeightFormat::I16RowPairs => row_pairs(l),
                        };
                        [
                            weights,
                            le_i32(&l.biases),
                            le_i32(&l.multipliers),
                            l.shifts.iter().map(|&s| s as u8).collect(),
                        ]
                    })
                    .collect(),
                lut: a
                    .tanh_lut_q15
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
            }),
        }
    }

    /// Encodes header + payload, with each layer's weights 4-byte aligned relative to the
    /// package start. Fails when there are more UAVs or layers than the format holds.
    pub fn to_bytes(&self) -> Result<Vec<u8>, EncodeError> {
        let buffers = self.buffers();
        let layers = self.actor.as_ref().map_or(0, |a| a.layers.len());
        let mut pads = vec![0usize; layers];
        // Each pass aligns at least the first misaligned layer; pads stay 1-byte varints.
        for _ in 0..=layers + 4 {
            let bytes = self.encode_with_pads(&buffers, &pads)?;
            let misaligned =
                weight_offsets(&bytes)
                    .iter()
                    .zip(pads.iter_mut())
                    .find_map(|(offset, pad)| {
                        let skew = offset % 4;
                        (skew != 0).then(|| *pad = (*pad + 4 - skew) % 4)
                    });
            if misaligned.is_none() {
                return Ok(bytes);
            }
        }
        Err(EncodeError::Serialize)
    }

    fn encode_with_pads(&self, buffers: &Buffers, pads: &[usize]) -> Result<Vec<u8>, EncodeError> {
        const ZEROS: [u8; 3] = [0; 3];
        let mut uavs = heapless::Vec::<UavPlan<'_>, MAX_UAVS>::new();
        for ((plan, waypoints), kinds) in
            self.uavs.iter().zip(&buffers.waypoints).zip(&buffers.kinds)
        {
            uavs.push(UavPlan {
                depot_mm: plan.depot_mm,
                waypoints_mm: waypoints,
                waypoint_kinds: kinds,
                altitude_mm: plan.altitude_mm,
                capture_radius_mm: plan.capture_radius_mm,
                speed_max_mm_s: plan.speed_max_mm_s,
                accel_max_mm_s2: plan.accel_max_mm_s2,
                control_period_us: plan.control_period_us,
            })
            .map_err(|_| EncodeError::Serialize)?;
        }
        let actor = match (&self.actor, &buffers.actor) {
            (Some(actor), Some(bufs)) => {
                let mut layers = heapless::Vec::<Layer<'_>, MAX_LAYERS>::new();
                for ((layer, [w, b, m, s]), &pad) in actor.layers.iter().zip(&bufs.layers).zip(pads)
                {
                    layers
                        .push(Layer {
                            inputs: layer.inputs,
                            outputs: layer.outputs,
                            weight_format: layer.weight_format,
                            pad: ZEROS.get(..pad.min(3)).unwrap_or(&[]),
                            weights: w,
                            biases: b,
                            multipliers: m,
                            shifts: s,
                            activation: layer.activation,
                        })
                        .map_err(|_| EncodeError::Serialize)?;
                }
                Some(Actor {
                    input_multipliers: &bufs.input_multipliers,
                    input_shifts: &bufs.input_shifts,
                    layers,
                    tanh_lut_q15: &bufs.lut,
                })
            }
            _ => None,
        };
        let c = &self.ckm;
        let payload = Payload {
            mission: Mission { uavs },
            ckm: CkmTiles {
                grid: c.grid,
                tile_rows: c.tile_rows,
                tile_cols: c.tile_cols,
                dbm_offset_cdb: c.dbm_offset_cdb,
                dbm_step_cdb: c.dbm_step_cdb,
                quality_floor_cdb: c.quality_floor_cdb,
                quality_ceil_cdb: c.quality_ceil_cdb,
                cells: &buffers.cells,
            },
            actor,
            origin: self.origin,
            meta: Metadata {
                producer: &self.producer,
                notes: &self.notes,
                seed: self.seed,
                created_unix_s: self.created_unix_s,
            },
        };
        let mut slot = vec![0u8; HEADER_LEN + MAX_PAYLOAD_LEN as usize];
        let len = encode(&payload, &mut slot)?;
        slot.truncate(len);
        Ok(slot)
    }
}
