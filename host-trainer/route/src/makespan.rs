//! Makespan-aware partition: starting from a K-means split, move single targets out of the UAV
//! with the longest tour into another UAV's cluster while that shortens the longest tour (ties:
//! the total). Tour lengths are those of nearest neighbour + Or-3opt on the mission's objective
//! over the mission's graph, so the measure is the flown length, detours included.

use crate::graph::MissionGraph;
use crate::objective::{Objective, TourCost};
use crate::three_opt::{improve, nearest_neighbour, neighbour_lists};

/// Rounds of moves at most.
const MAX_ROUNDS: usize = 200;

/// Length (m) of a good tour through `depot` and `members` (node indices of `graph`).
pub fn tour_length(
    graph: &MissionGraph,
    objective: Objective,
    depot: usize,
    members: &[usize],
) -> f64 {
    let mut nodes = vec![depot];
    nodes.extend_from_slice(members);
    let sub = graph.subgraph(&nodes);
    let cost = TourCost::new(&sub, objective);
    let mut tour = nearest_neighbour(&cost, 0);
    if tour.len() >= 4 {
        let lists = neighbour_lists(&cost, (tour.len() - 1).min(12));
        improve(&cost, &lists, &mut tour, None);
    }
    cost.score(&tour).length_m
}

/// Improves `assignment` (cluster of each target) for a graph whose nodes are the `uavs` depots
/// (0..uavs) followed by the targets in input order.
pub fn rebalance(
    graph: &MissionGraph,
    uavs: usize,
    objective: Objective,
    assignment: &mut [usize],
) {
    let members = |assignment: &[usize], k: usize| -> Vec<usize> {
        (0..assignment.len())
            .filter(|&t| assignment[t] == k)
            .map(|t| uavs + t)
            .collect()
    };
    let mut lengths: Vec<f64> = (0..uavs)
        .map(|k| tour_length(graph, objective, k, &members(assignment, k)))
        .collect();
    for _ in 0..MAX_ROUNDS {
        let longest = (0..uavs)
            .max_by(|&a, &b| lengths[a].total_cmp(&lengths[b]))
            .unwrap_or(0);
        let makespan = lengths[longest];
        let total: f64 = lengths.iter().sum();
        let mut best: Option<(f64, f64, usize, usize, f64, f64)> = None;
        for t in (0..assignment.len()).filter(|&t| assignment[t] == longest) {
            for to in (0..uavs).filter(|&k| k != longest) {
                let mut trial = assignment.to_vec();
                trial[t] = to;
                let from_len = tour_length(graph, objective, longest, &members(&trial, longest));
                let to_len = tour_length(graph, objective, to, &members(&trial, to));
                let new_makespan = (0..uavs)
                    .map(|k| match k {
                        k if k == longest => from_len,
                        k if k == to => to_len,
                        k => lengths[k],
                    })
                    .fold(0.0, f64::max);
                let new_total = total - lengths[longest] - lengths[to] + from_len + to_len;
                let better = new_makespan < makespan - 1e-6
                    || (new_makespan <= makespan + 1e-9 && new_total < total - 1e-6);
                if better && best.is_none_or(|b| (new_makespan, new_total) < (b.0, b.1)) {
                    best = Some((new_makespan, new_total, t, to, from_len, to_len));
                }
            }
        }
        let Some((_, _, t, to, from_len, to_len)) = best else {
            break;
        };
        assignment[t] = to;
        lengths[longest] = from_len;
        lengths[to] = to_len;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_far_heavy_cluster_sheds_targets_to_the_idle_uav() {
        // Depots at (0, 0) and (100, 0); ten targets in a line near the first depot, out to
        // x = 90: plain nearest-depot split gives depot 0 almost everything.
        let mut points = vec![[0.0, 0.0], [100.0, 0.0]];
        points.extend((0..10).map(|i| [10.0 + 8.0 * i as f64, 20.0]));
        let graph = MissionGraph::euclidean(points);
        let mut assignment = vec![0, 0, 0, 0, 0, 0, 0, 0, 0, 1];
        let longest = |assignment: &[usize]| -> f64 {
            (0..2)
                .map(|k| {
                    let m: Vec<usize> = (0..10)
                        .filter(|&t| assignment[t] == k)
                        .map(|t| 2 + t)
                        .collect();
                    tour_length(&graph, Objective::Distance, k, &m)
                })
                .fold(0.0, f64::max)
        };
        let before = longest(&assignment);
        rebalance(&graph, 2, Objective::Distance, &mut assignment);
        let after = longest(&assignment);
        assert!(after < before - 10.0, "makespan {before} → {after}");
        // The split is contiguous along the line: depot 0 keeps a prefix.
        let first_one = assignment.iter().position(|&a| a == 1).unwrap();
        assert!(
            assignment[first_one..].iter().all(|&a| a == 1),
            "{assignment:?}"
        );
    }
}
