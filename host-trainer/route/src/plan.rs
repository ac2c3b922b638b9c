//! Choosing a solver and routing a whole mission: partition the targets between UAVs, build each
//! UAV's graph over the CKM once, order it with the chosen method.

use std::time::Duration;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::RouteError;
use crate::exact;
use crate::graph::{MissionGraph, fly_grid};
use crate::ils::{Budget, iterated_local_search};
use crate::objective::{Objective, TourCost, TourScore, rotate_to};
use crate::three_opt::{improve, nearest_neighbour, neighbour_lists};
use crate::{kmeans, makespan};
use ckmfly_radio::map::RadioMap;

/// Ordering methods.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Method {
    /// Held-Karp (with the bottleneck threshold scan): the optimum, up to 13 targets.
    Exact,
    /// Iterated local search: Or-3opt with double-bridge kicks.
    Ils,
    /// GAT, greedy decoding.
    Gat,
    /// GAT, best of `samples` sampled tours.
    GatSample,
    /// GAT greedy, then Or-3opt on the objective (the paper's method).
    GatThreeOpt,
    /// Nearest neighbour, then Or-3opt on the objective.
    Greedy,
    /// Nearest neighbour + Or-3opt on distance alone (the paper's first baseline).
    DistanceOnly,
    /// A random order.
    Random,
}

impl Method {
    /// The planner's default: the method that measured best within the time budget
    /// (BENCHMARKS.md, "Routing").
    pub const DEFAULT: Method = Method::Ils;

    /// Whether the method needs trained GAT weights.
    pub fn needs_gat(self) -> bool {
        matches!(self, Method::Gat | Method::GatSample | Method::GatThreeOpt)
    }
}

/// A learned ordering policy (the paper's GAT, `ckmfly-gat`): what the `Gat*` methods ask of it.
/// Behind a trait so that routing links no learning framework.
pub trait LearnedOrdering {
    /// The tour decoded greedily (node 0 first).
    fn greedy(&self, graph: &MissionGraph, objective: Objective) -> Vec<usize>;
    /// The best of `samples` sampled tours under `objective`.
    fn best_of_samples(
        &self,
        graph: &MissionGraph,
        objective: Objective,
        samples: usize,
        seed: u64,
    ) -> Vec<usize>;
}

/// Settings shared by the methods.
#[derive(Clone, Copy)]
pub struct SolveOptions<'a> {
    /// Wall-time bound of the iterated local search (None: kicks alone bound it).
    pub time_limit: Option<Duration>,
    /// ILS kicks per node.
    pub kicks_per_node: usize,
    /// GAT samples for `GatSample`.
    pub samples: usize,
    /// Trained GAT (`ckmfly_gat::inference::GatSolver`), for the methods that need one.
    pub gat: Option<&'a dyn LearnedOrdering>,
    /// Seed of the random parts.
    pub seed: u64,
}

impl Default for SolveOptions<'_> {
    fn default() -> Self {
        SolveOptions {
            time_limit: Some(Duration::from_millis(10)),
            kicks_per_node: 20,
            samples: 16,
            gat: None,
            seed: 0,
        }
    }
}

/// The wall-time bound the local search gets by default for a graph of `nodes` nodes: 5 ms per
/// node, at least 10 ms (BENCHMARKS.md, "Routing at scale": within 0.5 % of LKH-3's tours on
/// 200–2,000 uniform nodes, ≤ 10 s at 2,000; the 20·N kicks end it sooner on smaller graphs).
pub fn default_time_limit(nodes: usize) -> Duration {
    Duration::from_millis((5 * nodes as u64).max(10))
}

/// Neighbour-list length: all nodes for small graphs, 12 beyond.
fn list_length(n: usize) -> usize {
    n.saturating_sub(1).min(12)
}

/// The tour of `graph` (node 0 first) that `method` finds for `objective`.
pub fn solve(
    graph: &MissionGraph,
    objective: Objective,
    method: Method,
    options: &SolveOptions<'_>,
) -> Result<Vec<usize>, RouteError> {
    let n = graph.len();
    if n <= 3 {
        // Every order of ≤ 2 targets is the same cycle.
        return Ok((0..n).collect());
    }
    let cost = TourCost::new(graph, objective);
    let gat = || options.gat.ok_or(RouteError::NeedsGat);
    let refine = |mut tour: Vec<usize>, cost: &TourCost| {
        let lists = neighbour_lists(cost, list_length(n));
        improve(cost, &lists, &mut tour, None);
        tour
    };
    let tour = match method {
        Method::Exact => exact::solve(&cost)?.1,
        Method::Ils => {
            let lists = neighbour_lists(&cost, list_length(n));
            let budget = Budget {
                kicks: options.kicks_per_node * n,
                time_limit: options.time_limit,
            };
            iterated_local_search(
                &cost,
                &lists,
                nearest_neighbour(&cost, 0),
                budget,
                options.seed,
            )
            .1
        }
        Method::Gat => gat()?.greedy(graph, objective),
        Method::GatSample => {
            gat()?.best_of_samples(graph, objective, options.samples, options.seed)
        }
        Method::GatThreeOpt => refine(gat()?.greedy(graph, objective), &cost),
        Method::Greedy => refine(nearest_neighbour(&cost, 0), &cost),
        Method::DistanceOnly => {
            let distance = TourCost::new(graph, Objective::Distance);
            refine(nearest_neighbour(&distance, 0), &distance)
        }
        Method::Random => {
            let mut tour: Vec<usize> = (0..n).collect();
            tour[1..].shuffle(&mut ChaCha8Rng::seed_from_u64(options.seed));
            tour
        }
    };
    Ok(rotate_to(&tour, 0))
}

/// How targets are split between UAVs.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Partition {
    /// Plain K-means.
    Kmeans,
    /// K-means with cluster sizes within ±1.
    Balanced,
    /// K-means, then targets moved out of the longest tour while that shortens it.
    Makespan,
}

/// One UAV's ordered route.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UavRoute {
    /// Depot = start position (m).
    pub depot_m: [f64; 2],
    /// Targets in visiting order (m).
    pub targets_m: Vec<[f64; 2]>,
    /// Their indices in the input targets, in visiting order.
    pub target_indices: Vec<usize>,
    /// Length, worst link and objective of the closed tour, on the CKM routed over.
    pub score: TourScore,
}

/// Every UAV's route and what produced it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionPlan {
    /// What the tours minimise.
    pub objective: Objective,
    /// Ordering method.
    pub method: Method,
    /// Partition.
    pub partition: Partition,
    /// One route per UAV, in the order of the starts.
    pub uavs: Vec<UavRoute>,
    /// Longest tour (m): the mission's makespan at equal speeds.
    pub makespan_m: f64,
}

/// Routes `targets_m` for UAVs starting at `starts_m` over `map`.
pub fn route_mission(
    map: &RadioMap,
    starts_m: &[[f64; 2]],
    targets_m: &[[f64; 2]],
    partition: Partition,
    objective: Objective,
    method: Method,
    options: &SolveOptions<'_>,
) -> Result<MissionPlan, RouteError> {
    if starts_m.is_empty() {
        return Err(RouteError::NoStart);
    }
    let mut assignment = match partition {
        Partition::Kmeans | Partition::Makespan => kmeans::cluster(targets_m, starts_m),
        Partition::Balanced => kmeans::cluster_balanced(targets_m, starts_m),
    };
    // One graph over every depot and target, computed once; each UAV routes a sub-graph.
    let fly = fly_grid(map);
    let uav_count = starts_m.len();
    let mut points = starts_m.to_vec();
    points.extend_from_slice(targets_m);
    let full = MissionGraph::over_ckm_nodes(map, &fly, points, |i| {
        if i < uav_count {
            format!("UAV {}'s start", i + 1)
        } else {
            format!("target {} (input order)", i - uav_count + 1)
        }
    })?;
    if partition == Partition::Makespan {
        makespan::rebalance(&full, uav_count, objective, &mut assignment);
    }
    let mut uavs = Vec::with_capacity(uav_count);
    for (k, &depot) in starts_m.iter().enumerate() {
        let indices: Vec<usize> = (0..targets_m.len())
            .filter(|&i| assignment[i] == k)
            .collect();
        let mut nodes = vec![k];
        nodes.extend(indices.iter().map(|&i| uav_count + i));
        let graph = full.subgraph(&nodes);
        let tour = solve(&graph, objective, method, options)
            .map_err(|e| e.for_uav(k + 1, indices.len()))?;
        let score = TourCost::new(&graph, objective).score(&tour);
        let order: Vec<usize> = tour[1..].iter().map(|&v| indices[v - 1]).collect();
        uavs.push(UavRoute {
            depot_m: depot,
            targets_m: order.iter().map(|&i| targets_m[i]).collect(),
            target_indices: order,
            score,
        });
    }
    let makespan_m = uavs.iter().map(|u| u.score.length_m).fold(0.0, f64::max);
    Ok(MissionPlan {
        objective,
        method,
        partition,
        uavs,
        makespan_m,
    })
}

/// How a mission's legs are chosen.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Planner {
    /// P0 over the leg fronts: the order and every leg's corridor solved together (default).
    Fronts,
    /// The order by the routing method on the objective, every leg the shortest A* path.
    OrderOnly,
    /// The distance-only order (nearest neighbour + Or-3opt on length), shortest A* legs.
    DistanceOnly,
}

impl Planner {
    /// The planner `route`, `plan` and the demo use unless told otherwise.
    pub const DEFAULT: Planner = Planner::Fronts;
}

/// Splits `targets_m` between the UAVs of `starts_m` (`partition`; the makespan variant
/// rebalances on tour lengths over `map`).
pub fn assign(
    map: &RadioMap,
    starts_m: &[[f64; 2]],
    targets_m: &[[f64; 2]],
    partition: Partition,
) -> Result<Vec<usize>, RouteError> {
    if starts_m.is_empty() {
        return Err(RouteError::NoStart);
    }
    let mut assignment = match partition {
        Partition::Kmeans | Partition::Makespan => kmeans::cluster(targets_m, starts_m),
        Partition::Balanced => kmeans::cluster_balanced(targets_m, starts_m),
    };
    if partition == Partition::Makespan {
        let fly = fly_grid(map);
        let mut points = starts_m.to_vec();
        points.extend_from_slice(targets_m);
        let full = MissionGraph::over_ckm_nodes(map, &fly, points, |i| format!("node {i}"))?;
        makespan::rebalance(&full, starts_m.len(), Objective::Distance, &mut assignment);
    }
    Ok(assignment)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instances::draw_points;
    use crate::objective::is_permutation;
    use ckmfly_radio::procedural::procedural_map;

    #[test]
    fn every_method_returns_a_tour_from_the_depot() {
        let map = procedural_map(1_000_001);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let points = draw_points(&map, 9, 16.0, &mut rng);
        let graph = MissionGraph::over_ckm(&map, points[0], &points[1..]).unwrap();
        let options = SolveOptions {
            time_limit: None,
            ..SolveOptions::default()
        };
        let (optimum, _) = exact::solve(&TourCost::new(&graph, Objective::DEFAULT)).unwrap();
        for method in [
            Method::Exact,
            Method::Ils,
            Method::Greedy,
            Method::DistanceOnly,
            Method::Random,
        ] {
            let tour = solve(&graph, Objective::DEFAULT, method, &options).unwrap();
            assert_eq!(tour[0], 0);
            assert!(is_permutation(&tour, 9), "{method:?}: {tour:?}");
            let value = TourCost::new(&graph, Objective::DEFAULT).value(&tour);
            assert!(value >= optimum - 1e-9);
            if method == Method::Ils || method == Method::Exact {
                assert!(value <= optimum + 1e-6, "{method:?} {value} vs {optimum}");
            }
        }
        let err = solve(&graph, Objective::DEFAULT, Method::Gat, &options).unwrap_err();
        assert!(matches!(err, RouteError::NeedsGat), "{err}");
        assert!(err.to_string().contains("train-route"), "{err}");
    }

    #[test]
    fn mission_covers_every_target_once_and_balances_on_request() {
        let map = procedural_map(1_000_002);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let points = draw_points(&map, 17, 16.0, &mut rng);
        let starts = [points[0], points[1], points[2]];
        let targets = &points[3..];
        for partition in [Partition::Kmeans, Partition::Balanced, Partition::Makespan] {
            let plan = route_mission(
                &map,
                &starts,
                targets,
                partition,
                Objective::DEFAULT,
                Method::Ils,
                &SolveOptions::default(),
            )
            .unwrap();
            let mut seen: Vec<usize> = plan
                .uavs
                .iter()
                .flat_map(|u| u.target_indices.clone())
                .collect();
            seen.sort_unstable();
            assert_eq!(seen, (0..targets.len()).collect::<Vec<_>>());
            if partition == Partition::Balanced {
                let sizes: Vec<usize> = plan.uavs.iter().map(|u| u.targets_m.len()).collect();
                assert!(
                    sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1,
                    "{sizes:?}"
                );
            }
            assert!(plan.makespan_m > 0.0);
        }
    }
}
