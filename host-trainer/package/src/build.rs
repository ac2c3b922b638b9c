//! Builds flight packages from a map, per-UAV plans and an optional quantised actor.

use ckmfly_shared::owned::{OwnedActor, OwnedCkm, OwnedPackage, OwnedUavPlan};
use ckmfly_shared::schema::{GeoOrigin, WaypointKind};
use serde::{Deserialize, Serialize};

use ckmfly_types::route::Route;

use crate::quantise::CkmCoding;
use ckmfly_radio::map::RadioMap;

/// Flight limits shared by every UAV of a mission (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlightLimits {
    /// Altitude (m).
    pub altitude_m: f64,
    /// Capture radius r (m).
    pub capture_radius_m: f64,
    /// ξ_max (m/s).
    pub speed_max_m_s: f64,
    /// a_max (m/s²).
    pub accel_max_m_s2: f64,
    /// Control period (s).
    pub control_period_s: f64,
}

impl Default for FlightLimits {
    fn default() -> Self {
        FlightLimits {
            altitude_m: 40.0,
            capture_radius_m: 6.0,
            speed_max_m_s: 10.0,
            accel_max_m_s2: 3.0,
            control_period_s: 0.05,
        }
    }
}

/// Quality mapping of the onboard CKM (dBm): quality 0 at `floor`, 1 at `ceil`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QualityRange {
    /// dBm at quality 0.
    pub floor_dbm: f64,
    /// dBm at quality 1.
    pub ceil_dbm: f64,
}

impl Default for QualityRange {
    fn default() -> Self {
        QualityRange {
            floor_dbm: -110.0,
            ceil_dbm: -50.0,
        }
    }
}

fn mm(v: f64) -> i32 {
    (v * 1000.0).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
}

/// Largest tile edge ≤ 16 cells that divides `n`.
fn tile_edge(n: u16) -> u16 {
    (1..=16.min(n))
        .rev()
        .find(|t| n.is_multiple_of(*t))
        .unwrap_or(1)
}

/// The package for `routes` over `map`.
pub fn build_package(
    map: &RadioMap,
    routes: &[Route],
    limits: &FlightLimits,
    quality: &QualityRange,
    actor: Option<OwnedActor>,
    notes: &str,
    seed: u64,
) -> OwnedPackage {
    let coding = CkmCoding::default();
    OwnedPackage {
        uavs: routes
            .iter()
            .map(|r| OwnedUavPlan {
                depot_mm: [mm(r.depot_m[0]), mm(r.depot_m[1])],
                waypoints_mm: r.waypoints_m.iter().map(|w| [mm(w[0]), mm(w[1])]).collect(),
                // A waypoint without a kind is a target: it is then required, never dropped.
                waypoint_kinds: (0..r.waypoints_m.len())
                    .map(|i| match r.is_target.get(i) {
                        Some(false) => WaypointKind::Via,
                        _ => WaypointKind::Target,
                    })
                    .collect(),
                altitude_mm: mm(limits.altitude_m),
                capture_radius_mm: mm(limits.capture_radius_m),
                speed_max_mm_s: mm(limits.speed_max_m_s),
                accel_max_mm_s2: mm(limits.accel_max_m_s2),
                control_period_us: (limits.control_period_s * 1e6).round() as u32,
            })
            .collect(),
        ckm: OwnedCkm {
            grid: map.grid,
            tile_rows: tile_edge(map.grid.rows),
            tile_cols: tile_edge(map.grid.cols),
            dbm_offset_cdb: coding.offset_cdb,
            dbm_step_cdb: coding.step_cdb,
            quality_floor_cdb: (quality.floor_dbm * 100.0).round() as i32,
            quality_ceil_cdb: (quality.ceil_dbm * 100.0).round() as i32,
            codes_row_major: map.rss_dbm.iter().map(|&v| coding.encode(v)).collect(),
        },
        actor,
        // Local frame origin: Paris, Place de l'Étoile (demo); a real mission sets its own.
        origin: GeoOrigin {
            lat_e7: 488_738_000,
            lon_e7: 22_950_000,
            alt_mm: 35_000,
        },
        producer: concat!("ckmfly-trainer ", env!("CARGO_PKG_VERSION")).into(),
        notes: notes.into(),
        seed,
        created_unix_s: 0,
    }
}
