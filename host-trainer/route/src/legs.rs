//! A UAV's route as the aircraft flies it: the depot, then waypoints that are either inspection
//! targets or via-points, and the expansion of a closed tour into straight, clear legs.

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::astar::FlyGrid;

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

/// Expands a closed tour into the waypoints the aircraft flies: A* via-points on every leg
/// (depot → targets → depot), the final depot left out (the controller returns there itself).
pub fn expand_with_via_points(grid: &FlyGrid, route: &Route) -> anyhow::Result<Route> {
    let stops = route.closed_polyline_m();
    let mut waypoints = Vec::new();
    let mut is_target = Vec::new();
    for leg in stops.windows(2) {
        let via = grid
            .plan(leg[0], leg[1])
            .with_context(|| format!("no clear path from {:?} to {:?}", leg[0], leg[1]))?;
        // Every leg ends at its stop: the last point is the target, the rest via-points.
        is_target.extend((0..via.len()).map(|k| k + 1 == via.len()));
        waypoints.extend(via);
    }
    waypoints.pop();
    is_target.pop();
    Ok(Route {
        depot_m: route.depot_m,
        waypoints_m: waypoints,
        is_target,
    })
}
