//! The length / minimum-RSS Pareto front no planner can beat on a given partition: for each
//! threshold q, the shortest closed tours (depot → its targets → depot, per UAV) through cells
//! whose *true* RSS is ≥ q, with 8-connected moves between cell centres (no corner cutting).
//! A threshold is feasible when every depot and target cell passes it and each UAV's nodes are
//! connected through passing cells; its total length is the sum of the UAVs' optimal tours
//! (Held-Karp up to 14 nodes, otherwise the long ILS) on the pairwise path lengths. The paths
//! are the leg planner's ([`FlyGrid::plan`] on the thresholded grid): 8-connected A*, which
//! overstates straight flight by up to 8 %, then shortened by line of sight from the true end
//! points, so the lengths are those of flyable any-angle paths.

use serde::{Deserialize, Serialize};

use crate::astar::FlyGrid;
use crate::graph::{MissionGraph, distance};
use crate::objective::{Objective, TourCost};
use crate::plan::{Method, SolveOptions, solve};
use ckmfly_radio::map::RadioMap;

/// One point of the front.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrontPoint {
    /// Threshold: every cell flown has true RSS ≥ this (dBm).
    pub threshold_dbm: f64,
    /// Total length of the shortest tours under that threshold (m).
    pub length_m: f64,
}

/// Total shortest-tour length under threshold `q` (None when infeasible). `tours` holds each
/// UAV's depot and targets.
pub fn length_at(truth: &RadioMap, tours: &[([f64; 2], Vec<[f64; 2]>)], q_dbm: f64) -> Option<f64> {
    // The leg planner on the thresholded grid: 8-connected A*, then line-of-sight shortening.
    let fly = FlyGrid {
        rows: truth.rows(),
        cols: truth.cols(),
        cell_m: truth.grid.cell_x_mm() as f64 / 1000.0,
        clear: truth
            .rss_dbm
            .iter()
            .map(|&v| v.is_finite() && v as f64 >= q_dbm)
            .collect(),
    };
    let passes = |p: [f64; 2]| {
        let (r, c) = fly.cell_of(p);
        fly.clear[r * fly.cols + c]
    };
    let path_length = |a: [f64; 2], b: [f64; 2]| -> Option<f64> {
        let via = fly.plan(a, b)?;
        Some(
            std::iter::once(a)
                .chain(via.iter().copied())
                .zip(via.iter().copied())
                .map(|(p, q)| distance(p, q))
                .sum(),
        )
    };
    let mut total = 0.0;
    for (depot, targets) in tours {
        if targets.is_empty() {
            continue;
        }
        let mut points = vec![*depot];
        points.extend_from_slice(targets);
        if !points.iter().all(|&p| passes(p)) {
            return None;
        }
        let n = points.len();
        let mut dist = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..i {
                // The shortening depends on the direction it runs: keep the shorter.
                let d = path_length(points[i], points[j])?.min(path_length(points[j], points[i])?);
                dist[i * n + j] = d;
                dist[j * n + i] = d;
            }
        }
        let graph = MissionGraph::from_distances(points, dist).ok()?;
        let method = if n <= 14 { Method::Exact } else { Method::Ils };
        let options = SolveOptions {
            time_limit: None,
            kicks_per_node: 100,
            ..SolveOptions::default()
        };
        let tour = solve(&graph, Objective::Distance, method, &options).ok()?;
        total += TourCost::new(&graph, Objective::Distance)
            .score(&tour)
            .length_m;
    }
    Some(total)
}

/// The front over `thresholds_dbm` (feasible points only, ascending threshold).
pub fn front(
    truth: &RadioMap,
    tours: &[([f64; 2], Vec<[f64; 2]>)],
    thresholds_dbm: &[f64],
) -> Vec<FrontPoint> {
    thresholds_dbm
        .iter()
        .filter_map(|&q| {
            length_at(truth, tours, q).map(|length_m| FrontPoint {
                threshold_dbm: q,
                length_m,
            })
        })
        .collect()
}

/// Best threshold the front reaches within `length_m` (−∞ when none does).
pub fn best_threshold_within(front: &[FrontPoint], length_m: f64) -> f64 {
    front
        .iter()
        .filter(|p| p.length_m <= length_m)
        .map(|p| p.threshold_dbm)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_shared::grid::GridSpec;

    /// 10 × 10 cells of 1 m at −60 dBm with a −100 dBm wall at column 5, rows 0..=7.
    fn walled() -> RadioMap {
        let mut rss = vec![-60.0f32; 100];
        for r in 0..8 {
            rss[r * 10 + 5] = -100.0;
        }
        RadioMap {
            grid: GridSpec::square_cells(0, 0, 10, 10, 1000),
            rss_dbm: rss,
        }
    }

    #[test]
    fn front_trades_length_for_link_by_hand() {
        let map = walled();
        // Depot (1.5, 1.5), one target (8.5, 1.5): 7 m straight through the weak wall.
        let tours = vec![([1.5, 1.5], vec![[8.5, 1.5]])];
        // q ≤ −100: straight there and back, 2 × 7 m.
        assert!((length_at(&map, &tours, -100.0).unwrap() - 14.0).abs() < 1e-9);
        // q = −80: round the wall's end. The any-angle optimum bends at the corner cell
        // (row 8, column 5) that every segment must keep clear of: its supercover may not touch
        // row 7, column 5. The shortened path is at most the 8-connected one (5√2 + 11 per
        // leg) and at least the two straight pieces to the corner point (5.0, 8.0).
        let around = length_at(&map, &tours, -80.0).unwrap();
        let grid_leg = 5.0 * std::f64::consts::SQRT_2 + 11.0;
        let taut_leg = 2.0 * (3.5f64.hypot(6.5));
        assert!(
            around <= 2.0 * grid_leg + 1e-9 && around >= 2.0 * taut_leg - 1e-9,
            "{around}"
        );
        assert!(
            around < 2.0 * grid_leg - 1.0,
            "line of sight shortens the grid path: {around}"
        );
        // Above every cell: infeasible.
        assert!(length_at(&map, &tours, -50.0).is_none());
        let f = front(&map, &tours, &[-100.0, -80.0, -50.0]);
        assert_eq!(f.len(), 2);
        assert_eq!(best_threshold_within(&f, 14.0), -100.0);
        assert_eq!(best_threshold_within(&f, around), -80.0);
        assert_eq!(best_threshold_within(&f, 10.0), f64::NEG_INFINITY);
    }
}
