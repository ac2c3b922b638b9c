//! The front planner over a whole mission: partition the targets between UAVs, then per UAV the
//! leg fronts of every pair of its nodes and P0 over them (the order and every leg's corridor
//! solved together), on the bound alone or scored on joint draws of the map (scenario P0).

use serde::{Deserialize, Serialize};

use crate::fronts::{LegGrid, NodeFronts, target_radius_m};
use crate::p0::{self, P0Form};
use ckmfly_radio::map::RadioMap;
use ckmfly_route::RouteError;
use ckmfly_route::graph::fly_grid;
use ckmfly_route::objective::TourScore;
use ckmfly_route::plan::{Partition, SolveOptions, UavRoute, assign};

/// One UAV's route from the front planner: the order, every waypoint (targets and the
/// corridors' via-points) and the P0 figures of its tour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UavFrontRoute {
    /// The order and its score, as the other planners give it.
    pub route: UavRoute,
    /// Waypoints in flying order, via-points included (m); the depot is not repeated.
    pub waypoints_m: Vec<[f64; 2]>,
    /// Which waypoints are inspection targets (same length).
    pub is_target: Vec<bool>,
    /// Per leg (depot → … → depot): length (m) and planned bottleneck (dBm).
    pub legs: Vec<(f64, f64)>,
    /// The threshold the tour was solved at (dBm).
    pub threshold_dbm: f64,
    /// The shortest tour over the same legs, L(−∞) (m).
    pub shortest_length_m: f64,
    /// Its planned bottleneck (dBm).
    pub shortest_bottleneck_dbm: f64,
    /// Thresholds solved.
    pub thresholds_tried: usize,
    /// Front points over all pairs of its nodes.
    pub front_points: usize,
    /// Scenario P0: the tour's worst link on each joint draw of the map (dBm; empty for the
    /// other planners).
    #[serde(default)]
    pub draw_minima_dbm: Vec<f64>,
}

/// Every UAV's route from the front planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontMissionPlan {
    /// What the tours trade.
    pub form: P0Form,
    /// Partition.
    pub partition: Partition,
    /// Capture radius the legs were planned for (m).
    pub capture_radius_m: f64,
    /// One route per UAV, in the order of the starts.
    pub uavs: Vec<UavFrontRoute>,
    /// Longest tour (m).
    pub makespan_m: f64,
}

impl FrontMissionPlan {
    /// Scenario P0's statement of the mission's worst link: the `1 − confidence` quantile
    /// over the joint draws of the least of the UAVs' worst links on each draw (both UAVs
    /// judged together, as the mission's minimum is over both); None without draws.
    pub fn promised_minimum_dbm(&self, confidence: f64) -> Option<f64> {
        let draws = self.uavs.first()?.draw_minima_dbm.len();
        if draws == 0 || self.uavs.iter().any(|u| u.draw_minima_dbm.len() != draws) {
            return None;
        }
        let mission: Vec<f64> = (0..draws)
            .map(|s| {
                self.uavs
                    .iter()
                    .map(|u| u.draw_minima_dbm[s])
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        Some(p0::lower_quantile(&mission, 1.0 - confidence))
    }

    /// What each UAV flies: its depot and every waypoint (targets and via-points).
    pub fn routes(&self) -> Vec<ckmfly_route::legs::Route> {
        self.uavs
            .iter()
            .map(|u| ckmfly_route::legs::Route {
                depot_m: u.route.depot_m,
                waypoints_m: u.waypoints_m.clone(),
                is_target: u.is_target.clone(),
            })
            .collect()
    }
}

/// Routes `targets_m` for UAVs starting at `starts_m` over `map` with P0 over the leg fronts:
/// per UAV, the fronts of every pair of its nodes, then the order and the corridors of `form`.
/// Legs are planned for the capture radius `capture_radius_m` (not flown within
/// [`target_radius_m`] of a target).
pub fn route_mission_fronts(
    map: &RadioMap,
    starts_m: &[[f64; 2]],
    targets_m: &[[f64; 2]],
    partition: Partition,
    form: P0Form,
    capture_radius_m: f64,
    options: &SolveOptions<'_>,
) -> Result<FrontMissionPlan, RouteError> {
    route_each_uav(
        map,
        starts_m,
        targets_m,
        partition,
        form,
        capture_radius_m,
        |grid, nodes| {
            let fronts = NodeFronts::build(grid, nodes)?;
            let tour = p0::solve(&fronts, form, options.time_limit, options.seed)?;
            Ok((tour, fronts.points(), Vec::new()))
        },
    )
}

/// What scenario P0 plans on: joint draws of the map, and the mean beside the bound whose
/// fronts give the candidate corridors.
pub struct ScenarioMaps<'a> {
    /// The completed map's mean (its fronts add candidates beside the bound's).
    pub mean: &'a RadioMap,
    /// Joint draws of the truth given the data, on the bound's grid.
    pub draws: &'a [RadioMap],
    /// The choice among the candidates.
    pub rule: p0::ScenarioRule,
}

/// [`route_mission_fronts`] with scenario P0 ([`p0::solve_scenario`]): candidates from the
/// fronts on `bound` and on `scenario.mean`, chosen on the draws within `max_detour`.
#[allow(clippy::too_many_arguments)]
pub fn route_mission_scenario(
    bound: &RadioMap,
    scenario: &ScenarioMaps<'_>,
    starts_m: &[[f64; 2]],
    targets_m: &[[f64; 2]],
    partition: Partition,
    max_detour: f64,
    capture_radius_m: f64,
    options: &SolveOptions<'_>,
) -> Result<FrontMissionPlan, RouteError> {
    scenario.rule.validate()?;
    let same_grid = |m: &RadioMap| m.grid == bound.grid && m.rss_dbm.len() == bound.rss_dbm.len();
    if !(same_grid(scenario.mean) && scenario.draws.iter().all(same_grid)) {
        return Err(RouteError::Scenario(
            "the mean and every draw must lie on the bound's grid",
        ));
    }
    let radius = target_radius_m(capture_radius_m);
    let mean_grid = LegGrid::new(scenario.mean, radius);
    let draw_grids: Vec<LegGrid<'_>> = scenario
        .draws
        .iter()
        .map(|d| LegGrid::new(d, radius))
        .collect();
    route_each_uav(
        bound,
        starts_m,
        targets_m,
        partition,
        P0Form::Budget { max_detour },
        capture_radius_m,
        |grid, nodes| {
            let on_bound = NodeFronts::build(grid, nodes)?;
            // The mean may lack a path the bound has (no-fly cells are the same, so it should
            // not): then the bound's fronts alone.
            let on_mean = NodeFronts::build(&mean_grid, nodes).ok();
            let mut sets = vec![&on_bound];
            sets.extend(on_mean.as_ref());
            let chosen = p0::solve_scenario(
                &sets,
                max_detour,
                &draw_grids,
                scenario.rule,
                options.time_limit,
                options.seed,
            )?;
            Ok((chosen.tour, on_bound.points(), chosen.draw_minima_dbm))
        },
    )
}

/// One UAV's P0 tour, the size of the fronts it used and its worst link on each draw (dBm).
type UavTour = (p0::P0Tour, usize, Vec<f64>);

/// Assigns the targets, checks every node, and routes each UAV's nodes (depot first) with
/// `solve_uav`, which returns the tour, the size of the fronts it used and the tour's worst link
/// on each draw (scenario P0).
fn route_each_uav(
    map: &RadioMap,
    starts_m: &[[f64; 2]],
    targets_m: &[[f64; 2]],
    partition: Partition,
    form: P0Form,
    capture_radius_m: f64,
    solve_uav: impl Fn(&LegGrid<'_>, &[[f64; 2]]) -> Result<UavTour, RouteError>,
) -> Result<FrontMissionPlan, RouteError> {
    let assignment = assign(map, starts_m, targets_m, partition)?;
    // Every node in a flyable cell, named for the error.
    let fly = fly_grid(map);
    let mut all = starts_m.to_vec();
    all.extend_from_slice(targets_m);
    for (i, p) in all.iter().enumerate() {
        let name = if i < starts_m.len() {
            format!("UAV {}'s start", i + 1)
        } else {
            format!("target {} (input order)", i - starts_m.len() + 1)
        };
        let extent_m = [
            map.cols() as f64 * fly.cell_m,
            map.rows() as f64 * fly.cell_m,
        ];
        let on_map = (0..2).all(|a| p[a].is_finite() && p[a] >= 0.0 && p[a] < extent_m[a]);
        if !on_map {
            return Err(RouteError::OffMap {
                node: name,
                at_m: *p,
            });
        }
        let (r, c) = fly.cell_of(*p);
        if !map.at(r, c).is_finite() {
            return Err(RouteError::NoFlyNode {
                node: name,
                at_m: *p,
            });
        }
    }
    let grid = LegGrid::new(map, target_radius_m(capture_radius_m));
    let mut uavs = Vec::with_capacity(starts_m.len());
    for (k, &depot) in starts_m.iter().enumerate() {
        let indices: Vec<usize> = (0..targets_m.len())
            .filter(|&i| assignment[i] == k)
            .collect();
        let mut nodes = vec![depot];
        nodes.extend(indices.iter().map(|&i| targets_m[i]));
        let (tour, front_points, draw_minima_dbm) =
            solve_uav(&grid, &nodes).map_err(|e| e.for_uav(k + 1, indices.len()))?;
        let order: Vec<usize> = tour.order[1..].iter().map(|&v| indices[v - 1]).collect();
        let mut waypoints_m = Vec::new();
        let mut is_target = Vec::new();
        for leg in &tour.legs {
            for p in leg.via_points_m() {
                waypoints_m.push(*p);
                is_target.push(false);
            }
            if let Some(end) = leg.points_m.last() {
                waypoints_m.push(*end);
                is_target.push(true);
            }
        }
        // The last leg ends at the depot: the controller returns there itself.
        waypoints_m.pop();
        is_target.pop();
        let worst = tour.bottleneck_dbm;
        uavs.push(UavFrontRoute {
            route: UavRoute {
                depot_m: depot,
                targets_m: order.iter().map(|&i| targets_m[i]).collect(),
                target_indices: order,
                score: TourScore {
                    length_m: tour.length_m,
                    worst_link_dbm: worst,
                    mean_link_dbm: tour
                        .legs
                        .iter()
                        .map(|l| l.bottleneck_dbm.max(worst))
                        .sum::<f64>()
                        / tour.legs.len().max(1) as f64,
                    value: tour.value,
                },
            },
            waypoints_m,
            is_target,
            legs: tour
                .legs
                .iter()
                .map(|l| (l.length_m, l.bottleneck_dbm))
                .collect(),
            threshold_dbm: tour.threshold_dbm,
            shortest_length_m: tour.shortest_length_m,
            shortest_bottleneck_dbm: tour.shortest_bottleneck_dbm,
            thresholds_tried: tour.thresholds_tried,
            front_points,
            draw_minima_dbm,
        });
    }
    let makespan_m = uavs
        .iter()
        .map(|u| u.route.score.length_m)
        .fold(0.0, f64::max);
    Ok(FrontMissionPlan {
        form,
        partition,
        capture_radius_m,
        uavs,
        makespan_m,
    })
}
