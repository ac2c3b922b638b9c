//! Zero-copy parsing and validation of a flight package.

use ckmfly_shared::header::{CRC32, HEADER_LEN, Header};
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::schema::{
    Activation, Actor, CkmTiles, Layer, MAX_LAYER_WIDTH, Payload, UavPlan, WAYPOINT_BYTES,
    WeightFormat,
};

use crate::error::PackageError;

/// Largest bias magnitude accepted: keeps the i32 accumulator from overflowing for any
/// `MAX_LAYER_WIDTH × 127 × 128` dot product (2^21) on top of it.
pub const MAX_BIAS_ABS: i32 = 1 << 28;
/// Shortest and longest accepted control period (µs): 1 kHz to 1 Hz.
pub const CONTROL_PERIOD_RANGE_US: (u32, u32) = (1_000, 1_000_000);

/// A validated package. Every array borrows from the bytes given to [`parse`]; every dimension
/// has been checked against the arrays, so the runtime needs no further length checks to be
/// correct (it still uses checked access, so a bug cannot become a panic).
#[derive(Debug, Clone, PartialEq)]
pub struct FlightPackage<'a> {
    /// Decoded header.
    pub header: Header,
    /// Validated payload.
    pub payload: Payload<'a>,
}

/// Parses a package that is exactly `bytes` long.
///
/// Checks, in order: header (magic, header length, header CRC, major, flags, schema hash,
/// payload size), total length (truncated or trailing), payload CRC, postcard decode with no
/// bytes left over, then every dimension (mission, CKM, actor). Borrows waypoints, CKM cells,
/// weights, biases, multipliers, shifts and strings from `bytes`; copies nothing bulk.
pub fn parse(bytes: &[u8]) -> Result<FlightPackage<'_>, PackageError> {
    let package = parse_slot(bytes)?;
    if bytes.len() != HEADER_LEN + package.header.payload_len as usize {
        return Err(PackageError::TrailingBytes);
    }
    Ok(package)
}

/// Parses the package at the start of a flash slot; bytes after the declared length are
/// ignored (erased flash). All other checks as [`parse`].
pub fn parse_slot(slot: &[u8]) -> Result<FlightPackage<'_>, PackageError> {
    let header = Header::decode(slot)?;
    let needed = HEADER_LEN + header.payload_len as usize;
    let body = slot
        .get(HEADER_LEN..needed)
        .ok_or(PackageError::Truncated {
            needed,
            got: slot.len(),
        })?;
    if CRC32.checksum(body) != header.payload_crc {
        return Err(PackageError::PayloadCrcMismatch);
    }
    let (payload, rest): (Payload<'_>, &[u8]) =
        postcard::take_from_bytes(body).map_err(|_| PackageError::PayloadDecode)?;
    if !rest.is_empty() {
        return Err(PackageError::PayloadTrailingBytes);
    }
    validate_ckm(&payload.ckm)?;
    for (index, plan) in payload.mission.uavs.iter().enumerate() {
        validate_plan(plan, &payload.ckm, index as u8)?;
    }
    if payload.mission.uavs.is_empty() {
        return Err(PackageError::NoUavs);
    }
    if let Some(actor) = &payload.actor {
        validate_actor(actor)?;
    }
    Ok(FlightPackage { header, payload })
}

fn validate_ckm(ckm: &CkmTiles<'_>) -> Result<(), PackageError> {
    if !ckm.grid.is_valid() {
        return Err(PackageError::BadGrid);
    }
    let (rows, cols) = (ckm.grid.rows, ckm.grid.cols);
    if ckm.tile_rows == 0
        || ckm.tile_cols == 0
        || rows % ckm.tile_rows != 0
        || cols % ckm.tile_cols != 0
    {
        return Err(PackageError::BadTiles);
    }
    if ckm.cells.len() != rows as usize * cols as usize {
        return Err(PackageError::CellCountMismatch);
    }
    if ckm.dbm_step_cdb == 0 || ckm.quality_ceil_cdb <= ckm.quality_floor_cdb {
        return Err(PackageError::BadQuantisation);
    }
    Ok(())
}

fn inside(ckm: &CkmTiles<'_>, point_mm: [i32; 2]) -> bool {
    let g = &ckm.grid;
    (g.x_min_mm..g.x_end_mm()).contains(&point_mm[0])
        && (g.y_min_mm..g.y_end_mm()).contains(&point_mm[1])
}

fn validate_plan(plan: &UavPlan<'_>, ckm: &CkmTiles<'_>, uav: u8) -> Result<(), PackageError> {
    let bad = PackageError::BadUavPlan { uav };
    let (period_min, period_max) = CONTROL_PERIOD_RANGE_US;
    if !plan.waypoints_mm.len().is_multiple_of(WAYPOINT_BYTES)
        || plan.waypoint_count() > u16::MAX as usize
        || plan.capture_radius_mm <= 0
        || plan.speed_max_mm_s <= 0
        || plan.accel_max_mm_s2 <= 0
        || !(period_min..=period_max).contains(&plan.control_period_us)
        || !inside(ckm, plan.depot_mm)
    {
        return Err(bad);
    }
    for index in 0..plan.waypoint_count() {
        match plan.waypoint_mm(index) {
            Some(point) if inside(ckm, point) => {}
            _ => return Err(bad),
        }
    }
    Ok(())
}

fn i32_at(bytes: &[u8], index: usize) -> Option<i32> {
    let at = index.checked_mul(4)?;
    match bytes.get(at..at + 4)? {
        &[a, b, c, d] => Some(i32::from_le_bytes([a, b, c, d])),
        _ => None,
    }
}

fn valid_requant(multiplier: i32, shift: i8) -> bool {
    // Normalised Q31 multiplier in [0.5, 1) or exactly 0 (a dead channel), TFLite's range.
    (multiplier == 0 || multiplier >= 1 << 30) && (-31..=30).contains(&shift)
}

fn validate_layer(layer: &Layer<'_>, index: u8) -> Result<(), PackageError> {
    let mismatch = PackageError::ActorLayerMismatch { layer: index };
    let bad = PackageError::BadRequantisation { layer: index };
    let (inputs, outputs) = (layer.inputs as usize, layer.outputs as usize);
    if inputs == 0 || outputs == 0 || inputs > MAX_LAYER_WIDTH || outputs > MAX_LAYER_WIDTH {
        return Err(mismatch);
    }
    if layer.pad.len() > 3 || layer.pad.iter().any(|&b| b != 0) {
        return Err(mismatch);
    }
    if layer.weight_format == WeightFormat::I16RowPairs && (outputs % 2 != 0 || inputs % 4 != 0) {
        return Err(mismatch);
    }
    if layer.weights.len() != inputs * outputs * layer.weight_format.bytes()
        || layer.biases.len() != 4 * outputs
        || layer.multipliers.len() != 4 * outputs
        || layer.shifts.len() != outputs
    {
        return Err(mismatch);
    }
    for channel in 0..outputs {
        let multiplier = i32_at(layer.multipliers, channel).ok_or(mismatch)?;
        let shift = *layer.shifts.get(channel).ok_or(mismatch)? as i8;
        let bias = i32_at(layer.biases, channel).ok_or(mismatch)?;
        if !valid_requant(multiplier, shift) || !(-MAX_BIAS_ABS..=MAX_BIAS_ABS).contains(&bias) {
            return Err(bad);
        }
    }
    if layer.weight_format != WeightFormat::I8 {
        let in_i8_range = layer
            .weights
            .chunks_exact(2)
            .all(|pair| matches!(pair, &[lo, hi] if (-128..=127).contains(&i16::from_le_bytes([lo, hi]))));
        if !in_i8_range {
            return Err(bad);
        }
    }
    Ok(())
}

fn validate_actor(actor: &Actor<'_>) -> Result<(), PackageError> {
    if actor.input_multipliers.len() != 4 * OBS_LEN || actor.input_shifts.len() != OBS_LEN {
        return Err(PackageError::ActorInputMismatch);
    }
    for feature in 0..OBS_LEN {
        let multiplier =
            i32_at(actor.input_multipliers, feature).ok_or(PackageError::ActorInputMismatch)?;
        let shift = *actor
            .input_shifts
            .get(feature)
            .ok_or(PackageError::ActorInputMismatch)? as i8;
        if !valid_requant(multiplier, shift) {
            return Err(PackageError::ActorInputMismatch);
        }
    }
    let mut width = OBS_LEN;
    for (index, layer) in actor.layers.iter().enumerate() {
        if layer.inputs as usize != width {
            return Err(PackageError::ActorLayerMismatch { layer: index as u8 });
        }
        validate_layer(layer, index as u8)?;
        let last = index + 1 == actor.layers.len();
        if !last && layer.activation != Activation::Relu {
            return Err(PackageError::ActorLayerMismatch { layer: index as u8 });
        }
        width = layer.outputs as usize;
    }
    match actor.layers.last() {
        Some(last) if last.outputs == 2 && last.activation == Activation::Linear => {}
        _ => return Err(PackageError::ActorOutputMismatch),
    }
    if actor.tanh_lut_q15.len() != 512 {
        return Err(PackageError::BadTanhTable);
    }
    Ok(())
}
