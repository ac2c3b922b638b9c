//! Physical bounds of every field the parser accepts.
//!
//! They are what a small multirotor over a city can be asked to do, with room to spare, and they
//! are what makes the controller's integer arithmetic total: with every coordinate within
//! ±[`COORD_ABS_MAX_MM`], speeds within [`SPEED_MAX_MM_S`] and accelerations within
//! [`ACCEL_MAX_MM_S2`], no product the controller forms leaves i64 (the corner tests in
//! `firmware/tests/hardening.rs` fly packages at every bound).

/// Largest |coordinate| of the CKM area (mm): ±500 km from the local origin.
pub const COORD_ABS_MAX_MM: i32 = 500_000_000;
/// Widest area on an axis (mm): 100 km.
pub const AREA_SPAN_MAX_MM: i64 = 100_000_000;
/// Cell size on each axis (mm), inclusive: 0.1 m to 100 m.
pub const CELL_MM: (i64, i64) = (100, 100_000);
/// ξ_max (mm/s), inclusive: 0.1 to 40 m/s.
pub const SPEED_MAX_MM_S: (i32, i32) = (100, 40_000);
/// a_max (mm/s²), inclusive: 0.1 to 20 m/s².
pub const ACCEL_MAX_MM_S2: (i32, i32) = (100, 20_000);
/// Capture radius (mm), inclusive: 0.1 to 50 m.
pub const CAPTURE_RADIUS_MM: (i32, i32) = (100, 50_000);
/// Flight altitude above the local origin (mm), inclusive: 0 to 1 km.
pub const ALTITUDE_MM: (i32, i32) = (0, 1_000_000);
/// Control period (µs), inclusive: 1 kHz to 1 Hz.
pub const CONTROL_PERIOD_US: (u32, u32) = (1_000, 1_000_000);
/// Most waypoints of one UAV.
pub const WAYPOINTS_MAX: usize = 4_096;
/// Distance every depot and waypoint keeps from the area's edges (mm). The controller's
/// geofence margin must not exceed it, or the fence would hold the aircraft off the point.
pub const POINT_CLEARANCE_MM: i32 = 3_000;
/// dBm of code 0 and the quality floor and ceiling (centi-dB), inclusive: −200 to +50 dBm.
pub const DBM_CDB: (i32, i32) = (-20_000, 5_000);
/// dBm per code step (centi-dB), inclusive: 0.01 to 2 dB.
pub const DBM_STEP_CDB: (u16, u16) = (1, 200);
/// Largest bias magnitude accepted: keeps the i32 accumulator from overflowing for any
/// `MAX_LAYER_WIDTH × 127 × 128` dot product (2^21) on top of it.
pub const BIAS_ABS_MAX: i32 = 1 << 28;
/// Largest |tanh(0)| the table may give (Q15): a table that is not centred on zero would push
/// the aircraft with a zero network output.
pub const TANH_ZERO_ABS_MAX: i16 = 256;

/// True when `value` lies in the inclusive range `(lo, hi)`.
#[inline]
pub(crate) fn within<T: PartialOrd>(value: T, (lo, hi): (T, T)) -> bool {
    lo <= value && value <= hi
}
