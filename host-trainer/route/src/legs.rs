//! A UAV's route as the aircraft flies it: the depot, then waypoints that are either inspection
//! targets or via-points, and the expansion of a closed tour into straight, clear legs.

use crate::astar::FlyGrid;
use crate::error::RouteError;

pub use ckmfly_types::route::Route;

/// Expands a closed tour into the waypoints the aircraft flies: A* via-points on every leg
/// (depot → targets → depot), the final depot left out (the controller returns there itself).
pub fn expand_with_via_points(grid: &FlyGrid, route: &Route) -> Result<Route, RouteError> {
    let stops = route.closed_polyline_m();
    let mut waypoints = Vec::new();
    let mut is_target = Vec::new();
    for leg in stops.windows(2) {
        let via = grid
            .plan(leg[0], leg[1])
            .ok_or_else(|| no_path_between(leg[0], leg[1]))?;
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

/// [`RouteError::NoPath`] between two points, named by their positions (m).
pub fn no_path_between(from_m: [f64; 2], to_m: [f64; 2]) -> RouteError {
    let at = |p: [f64; 2]| format!("({:.1}, {:.1}) m", p[0], p[1]);
    RouteError::NoPath {
        from: at(from_m),
        to: at(to_m),
    }
}
