//! A UAV's route as the aircraft flies it: the depot, then waypoints that are either inspection
//! targets or via-points, and the expansion of a closed tour into straight, clear legs.

use anyhow::Context;

use crate::astar::FlyGrid;

pub use ckmfly_types::route::Route;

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
