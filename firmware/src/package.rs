//! Zero-copy parsing and validation of a flight package.
//!
//! [`FlightPackage`] can only be made by [`parse`] / [`parse_slot`], and the runtime types built
//! on it ([`crate::ckm::CkmMap`], [`crate::mlp::QuantisedActor`], [`crate::Controller`]) only
//! from a `FlightPackage`: "validated" is a type, not a convention.

use ckmfly_shared::grid::GridSpec;
use ckmfly_shared::header::{CRC32, HEADER_LEN, Header};
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::schema::{
    Activation, Actor, CkmTiles, Layer, MAX_LAYER_WIDTH, NO_FLY_CODE, Payload, UavPlan,
    WAYPOINT_BYTES, WeightFormat,
};

use crate::bounds::{self, within};
use crate::ckm::CkmMap;
use crate::error::{GridProblem, PackageError, PlanProblem, PointProblem};
use crate::mlp::QuantisedActor;

/// A validated package. Every array borrows from the bytes given to [`parse`]; every dimension
/// has been checked against the arrays and every field against [`crate::bounds`], so the
/// runtime needs no further checks to be correct (it still uses checked access, so a bug
/// cannot become a panic).
#[derive(Debug, Clone, PartialEq)]
pub struct FlightPackage<'a> {
    header: Header,
    payload: Payload<'a>,
}

impl<'a> FlightPackage<'a> {
    /// Decoded header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The validated payload (read-only: a changed copy cannot be flown).
    pub fn payload(&self) -> &Payload<'a> {
        &self.payload
    }

    /// Number of UAV plans (≥ 1).
    pub fn uav_count(&self) -> usize {
        self.payload.mission.uavs.len()
    }

    /// Plan of UAV `uav`.
    pub fn plan(&self, uav: usize) -> Option<&UavPlan<'a>> {
        self.payload.mission.uavs.get(uav)
    }

    /// The CKM grid.
    pub fn grid(&self) -> GridSpec {
        self.payload.ckm.grid
    }

    /// Onboard CKM lookup over the validated tiles.
    pub fn ckm(&self) -> CkmMap<'a> {
        CkmMap::new(self.payload.ckm)
    }

    /// The validated actor, or `None` when the package flies the proportional fallback.
    pub fn actor(&self) -> Option<QuantisedActor<'a>> {
        self.payload.actor.clone().map(QuantisedActor::new)
    }
}

/// Parses a package that is exactly `bytes` long.
///
/// Checks, in order: header (magic, header length, header CRC, major, flags, schema hash,
/// payload size), total length (truncated or trailing), payload CRC, postcard decode with no
/// bytes left over, then every dimension and bound (CKM, mission, actor). Borrows waypoints,
/// CKM cells, weights, biases, multipliers, shifts and strings from `bytes`; copies nothing bulk.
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
        postcard::take_from_bytes(body).map_err(PackageError::PayloadDecode)?;
    if !rest.is_empty() {
        return Err(PackageError::PayloadTrailingBytes);
    }
    validate_ckm(&payload.ckm)?;
    if payload.mission.uavs.is_empty() {
        return Err(PackageError::NoUavs);
    }
    for (index, plan) in payload.mission.uavs.iter().enumerate() {
        validate_plan(plan, &payload.ckm).map_err(|problem| PackageError::BadUavPlan {
            uav: index as u8,
            problem,
        })?;
    }
    if let Some(actor) = &payload.actor {
        validate_actor(actor)?;
    }
    Ok(FlightPackage { header, payload })
}

fn validate_axis(min_mm: i32, max_mm: i32, count: u16) -> Result<(), GridProblem> {
    if count < 2 {
        return Err(GridProblem::TooFewCells);
    }
    let coord = (-bounds::COORD_ABS_MAX_MM, bounds::COORD_ABS_MAX_MM);
    if !within(min_mm, coord) || !within(max_mm, coord) {
        return Err(GridProblem::CoordinateRange);
    }
    // Span and cell in i64: the bounds above keep both far inside it.
    let span = max_mm as i64 - min_mm as i64;
    let cell = span / (count as i64 - 1);
    if span <= 0 || !within(cell, bounds::CELL_MM) {
        return Err(GridProblem::CellSize);
    }
    // The flyable area ends one cell past X_max (eq. 2's last cell).
    if span + cell > bounds::AREA_SPAN_MAX_MM {
        return Err(GridProblem::AreaTooLarge);
    }
    Ok(())
}

fn validate_ckm(ckm: &CkmTiles<'_>) -> Result<(), PackageError> {
    let g = &ckm.grid;
    validate_axis(g.x_min_mm, g.x_max_mm, g.cols).map_err(PackageError::BadGrid)?;
    validate_axis(g.y_min_mm, g.y_max_mm, g.rows).map_err(PackageError::BadGrid)?;
    let (rows, cols) = (g.rows, g.cols);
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
    let top_code_cdb =
        ckm.dbm_offset_cdb as i64 + (NO_FLY_CODE as i64 - 1) * ckm.dbm_step_cdb as i64;
    let dbm = (bounds::DBM_CDB.0 as i64, bounds::DBM_CDB.1 as i64);
    if !within(ckm.dbm_step_cdb, bounds::DBM_STEP_CDB)
        || !within(ckm.dbm_offset_cdb as i64, dbm)
        || !within(top_code_cdb, dbm)
        || !within(ckm.quality_floor_cdb, bounds::DBM_CDB)
        || !within(ckm.quality_ceil_cdb, bounds::DBM_CDB)
        || ckm.quality_ceil_cdb <= ckm.quality_floor_cdb
    {
        return Err(PackageError::BadQuantisation);
    }
    Ok(())
}

fn check_point(map: &CkmMap<'_>, point_mm: [i32; 2]) -> Result<(), PointProblem> {
    let g = map.grid();
    let (x, y) = (point_mm[0] as i64, point_mm[1] as i64);
    let (x0, y0) = (g.x_min_mm as i64, g.y_min_mm as i64);
    let (x1, y1) = (g.x_end_mm() as i64, g.y_end_mm() as i64);
    if !(x0..x1).contains(&x) || !(y0..y1).contains(&y) {
        return Err(PointProblem::OutsideArea);
    }
    let clear = bounds::POINT_CLEARANCE_MM as i64;
    if x < x0 + clear || x > x1 - clear || y < y0 + clear || y > y1 - clear {
        return Err(PointProblem::InFenceMargin);
    }
    if map.cell_at(point_mm[0], point_mm[1]) == crate::ckm::Cell::NoFly {
        return Err(PointProblem::NoFly);
    }
    Ok(())
}

fn validate_plan(plan: &UavPlan<'_>, ckm: &CkmTiles<'_>) -> Result<(), PlanProblem> {
    if !plan.waypoints_mm.len().is_multiple_of(WAYPOINT_BYTES) {
        return Err(PlanProblem::WaypointBytes);
    }
    if plan.waypoint_count() > bounds::WAYPOINTS_MAX {
        return Err(PlanProblem::TooManyWaypoints);
    }
    if plan.waypoint_kinds.len() != plan.waypoint_count()
        || (0..plan.waypoint_count()).any(|i| plan.waypoint_kind(i).is_none())
    {
        return Err(PlanProblem::WaypointKinds);
    }
    let checks = [
        (
            within(plan.capture_radius_mm, bounds::CAPTURE_RADIUS_MM),
            PlanProblem::CaptureRadius,
        ),
        (
            within(plan.speed_max_mm_s, bounds::SPEED_MAX_MM_S),
            PlanProblem::SpeedMax,
        ),
        (
            within(plan.accel_max_mm_s2, bounds::ACCEL_MAX_MM_S2),
            PlanProblem::AccelMax,
        ),
        (
            within(plan.altitude_mm, bounds::ALTITUDE_MM),
            PlanProblem::Altitude,
        ),
        (
            within(plan.control_period_us, bounds::CONTROL_PERIOD_US),
            PlanProblem::ControlPeriod,
        ),
    ];
    if let Some((_, problem)) = checks.iter().find(|(ok, _)| !ok) {
        return Err(*problem);
    }
    let map = CkmMap::new(*ckm);
    check_point(&map, plan.depot_mm).map_err(PlanProblem::Depot)?;
    for index in 0..plan.waypoint_count() {
        let point = plan.waypoint_mm(index).ok_or(PlanProblem::WaypointBytes)?;
        check_point(&map, point).map_err(|problem| PlanProblem::Waypoint {
            index: index as u16,
            problem,
        })?;
    }
    Ok(())
}

fn i32_at(bytes: &[u8], index: usize) -> Option<i32> {
    ckmfly_shared::le::i32_element(bytes, index)
}

fn valid_requant(multiplier: i32, shift: i8) -> bool {
    // Normalised Q31 multiplier in [0.5, 1) or exactly 0 (a dead channel), TFLite's range.
    (multiplier == 0 || multiplier >= 1 << 30) && (-31..=30).contains(&shift)
}

fn validate_layer(layer: &Layer<'_>, index: u8) -> Result<(), PackageError> {
    let mismatch = || PackageError::ActorLayerMismatch { layer: index };
    let bad = PackageError::BadRequantisation { layer: index };
    let (inputs, outputs) = (layer.inputs as usize, layer.outputs as usize);
    if inputs == 0 || outputs == 0 || inputs > MAX_LAYER_WIDTH || outputs > MAX_LAYER_WIDTH {
        return Err(mismatch());
    }
    if layer.pad.len() > 3 || layer.pad.iter().any(|&b| b != 0) {
        return Err(mismatch());
    }
    if layer.weight_format == WeightFormat::I16RowPairs && (outputs % 2 != 0 || inputs % 4 != 0) {
        return Err(mismatch());
    }
    if layer.weights.len() != inputs * outputs * layer.weight_format.bytes()
        || layer.biases.len() != 4 * outputs
        || layer.multipliers.len() != 4 * outputs
        || layer.shifts.len() != outputs
    {
        return Err(mismatch());
    }
    for channel in 0..outputs {
        let multiplier = i32_at(layer.multipliers, channel).ok_or_else(mismatch)?;
        let shift = *layer.shifts.get(channel).ok_or_else(mismatch)? as i8;
        let bias = i32_at(layer.biases, channel).ok_or_else(mismatch)?;
        if !valid_requant(multiplier, shift)
            || !(-bounds::BIAS_ABS_MAX..=bounds::BIAS_ABS_MAX).contains(&bias)
        {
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

/// 256 Q15 values, non-decreasing, ≤ 0 below index 128 (q < 0), ≥ 0 above it, and within
/// [`bounds::TANH_ZERO_ABS_MAX`] of 0 at q = 0: the shape of a squashing function.
fn valid_tanh_table(table: &[u8]) -> bool {
    if table.len() != 512 {
        return false;
    }
    let mut previous = i16::MIN;
    for (index, pair) in table.chunks_exact(2).enumerate() {
        let value = match pair {
            &[lo, hi] => i16::from_le_bytes([lo, hi]),
            _ => return false,
        };
        let sign_ok = match index {
            0..128 => value <= 0,
            128 => value.unsigned_abs() <= bounds::TANH_ZERO_ABS_MAX.unsigned_abs(),
            _ => value >= 0,
        };
        if !sign_ok || value < previous {
            return false;
        }
        previous = value;
    }
    true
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
    if !valid_tanh_table(actor.tanh_lut_q15) {
        return Err(PackageError::BadTanhTable);
    }
    Ok(())
}
