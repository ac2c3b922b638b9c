//! One UAV's route: where it starts and what it flies through, in metres.

use serde::{Deserialize, Serialize};

/// One UAV's route (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Route {
    /// Depot (m).
    pub depot_m: [f64; 2],
    /// Waypoints in visiting order (m).
    pub waypoints_m: Vec<[f64; 2]>,
    /// Which waypoints are inspection targets (the rest are via-points); same length.
    pub is_target: Vec<bool>,
}

impl Route {
    /// A route through inspection targets only (no via-points yet).
    pub fn through_targets(depot_m: [f64; 2], targets_m: Vec<[f64; 2]>) -> Self {
        let is_target = vec![true; targets_m.len()];
        Route {
            depot_m,
            waypoints_m: targets_m,
            is_target,
        }
    }

    /// The closed polyline flown: depot, every waypoint, depot (m).
    pub fn closed_polyline_m(&self) -> Vec<[f64; 2]> {
        let mut points = Vec::with_capacity(self.waypoints_m.len() + 2);
        points.push(self.depot_m);
        points.extend_from_slice(&self.waypoints_m);
        points.push(self.depot_m);
        points
    }

    /// The inspection targets, in order.
    pub fn targets_m(&self) -> Vec<[f64; 2]> {
        self.waypoints_m
            .iter()
            .zip(&self.is_target)
            .filter(|(_, t)| **t)
            .map(|(w, _)| *w)
            .collect()
    }
}
