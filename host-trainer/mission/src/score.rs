//! A mission's outcome from its UAVs' HIL runs, as the demo and `eval-plan` report it.

use ckmfly_hil::score::RunScore;
use serde::{Deserialize, Serialize};

/// One method's flight of one mission (all UAVs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MissionResult {
    /// Every UAV completed and captured every waypoint.
    pub success: bool,
    /// Total flown length (m).
    pub distance_m: f64,
    /// Lowest true RSS flown by any UAV (dBm).
    pub min_rss_dbm: f64,
    /// Lowest 1 s mean RSS flown by any UAV, averaged in linear power (dBm).
    #[serde(default)]
    pub min_rss_1s_dbm: f64,
    /// Time-weighted fraction of flight below q_min.
    pub outage_fraction: f64,
    /// Longest UAV flight (s).
    pub mission_time_s: f64,
    /// Geofence exits + no-fly entries.
    pub safety_events: u32,
}

impl MissionResult {
    /// One mission from its UAVs' scores: success needs every UAV complete with every target
    /// captured; distances and safety events add up, the minimum RSS and the time are the
    /// worst UAV's, and the outage fraction is weighted by each UAV's flight time.
    pub fn from_scores(scores: &[RunScore]) -> Self {
        let mut result = MissionResult {
            success: true,
            distance_m: 0.0,
            min_rss_dbm: f64::INFINITY,
            min_rss_1s_dbm: f64::INFINITY,
            outage_fraction: 0.0,
            mission_time_s: 0.0,
            safety_events: 0,
        };
        let (mut outage_s, mut total_s) = (0.0, 0.0);
        for s in scores {
            result.success &= s.completed && s.targets_captured == s.targets_planned;
            result.distance_m += s.path_length_m;
            result.min_rss_dbm = result.min_rss_dbm.min(s.min_rss_dbm);
            result.min_rss_1s_dbm = result.min_rss_1s_dbm.min(s.min_rss_1s_dbm);
            outage_s += s.outage_fraction * s.mission_time_s;
            total_s += s.mission_time_s;
            result.mission_time_s = result.mission_time_s.max(s.mission_time_s);
            result.safety_events += s.geofence_exits + s.no_fly_entries;
        }
        result.outage_fraction = if total_s > 0.0 {
            outage_s / total_s
        } else {
            0.0
        };
        result
    }
}
