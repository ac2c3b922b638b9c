//! The length / minimum-RSS Pareto front no planner can beat on a given partition: for each
//! threshold q, the shortest closed tours (depot → its targets → depot, per UAV) through cells
//! whose *true* RSS is ≥ q, with 8-connected moves between cell centres (no corner cutting).
//! A threshold is feasible when every depot and target cell passes it and each UAV's nodes are
//! connected through passing cells; its total length is the sum of the UAVs' optimal tours
//! (Held-Karp up to 14 nodes, otherwise the long ILS) on the shortest-path distances.
//! 8-connected paths overstate straight flight by up to 8 %, so each pair's path is then
//! shortened by line of sight (a segment is kept when every cell its supercover touches
//! passes), from the true end points: the lengths are those of flyable any-angle paths.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use crate::radio::map::RadioMap;
use crate::route::graph::MissionGraph;
use crate::route::objective::{Objective, TourCost};
use crate::route::plan::{Method, SolveOptions, solve};
use crate::route::supercover::supercover;

/// One point of the front.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrontPoint {
    /// Threshold: every cell flown has true RSS ≥ this (dBm).
    pub threshold_dbm: f64,
    /// Total length of the shortest tours under that threshold (m).
    pub length_m: f64,
}

/// Shortest path lengths (m) from `source` to every cell through `pass` cells, and each
/// cell's parent on its path (`usize::MAX` for the source and unreached cells).
fn dijkstra(
    pass: &[bool],
    rows: usize,
    cols: usize,
    cell_m: f64,
    source: usize,
) -> (Vec<f64>, Vec<usize>) {
    #[derive(PartialEq)]
    struct Node(f64, usize);
    impl Eq for Node {}
    impl Ord for Node {
        fn cmp(&self, other: &Self) -> Ordering {
            other.0.total_cmp(&self.0).then(self.1.cmp(&other.1))
        }
    }
    impl PartialOrd for Node {
        fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
            Some(self.cmp(other))
        }
    }
    let mut dist = vec![f64::INFINITY; rows * cols];
    let mut parent = vec![usize::MAX; rows * cols];
    if !pass[source] {
        return (dist, parent);
    }
    dist[source] = 0.0;
    let mut open = BinaryHeap::from([Node(0.0, source)]);
    while let Some(Node(d, i)) = open.pop() {
        if d > dist[i] {
            continue;
        }
        let (r, c) = ((i / cols) as isize, (i % cols) as isize);
        for dr in -1isize..=1 {
            for dc in -1isize..=1 {
                if dr == 0 && dc == 0 {
                    continue;
                }
                let (nr, nc) = (r + dr, c + dc);
                if nr < 0 || nc < 0 || nr >= rows as isize || nc >= cols as isize {
                    continue;
                }
                let n = nr as usize * cols + nc as usize;
                let diagonal = dr != 0 && dc != 0;
                if !pass[n]
                    || diagonal
                        && (!pass[r as usize * cols + nc as usize]
                            || !pass[nr as usize * cols + c as usize])
                {
                    continue;
                }
                let step = if diagonal {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                } * cell_m;
                if d + step < dist[n] {
                    dist[n] = d + step;
                    parent[n] = i;
                    open.push(Node(d + step, n));
                }
            }
        }
    }
    (dist, parent)
}

/// Length of the path to `target` in the tree, shortened by line of sight through `pass`
/// cells, between the true end points `from_m` and `to_m`.
#[allow(clippy::too_many_arguments)]
fn shortened_length(
    pass: &[bool],
    rows: usize,
    cols: usize,
    cell_m: f64,
    parent: &[usize],
    target: usize,
    from_m: [f64; 2],
    to_m: [f64; 2],
) -> f64 {
    let mut cells = vec![target];
    while let Some(&p) = parent.get(*cells.last().unwrap_or(&usize::MAX)) {
        if p == usize::MAX {
            break;
        }
        cells.push(p);
    }
    cells.reverse();
    let mut points: Vec<[f64; 2]> = cells
        .iter()
        .map(|&i| {
            [
                ((i % cols) as f64 + 0.5) * cell_m,
                ((i / cols) as f64 + 0.5) * cell_m,
            ]
        })
        .collect();
    if let Some(first) = points.first_mut() {
        *first = from_m;
    }
    if let Some(last) = points.last_mut() {
        *last = to_m;
    }
    let clear = |a: [f64; 2], b: [f64; 2]| {
        supercover(
            [a[0] / cell_m, a[1] / cell_m],
            [b[0] / cell_m, b[1] / cell_m],
            rows,
            cols,
        )
        .into_iter()
        .all(|(r, c)| pass[r * cols + c])
    };
    let (mut length, mut i) = (0.0, 0);
    while i + 1 < points.len() {
        let mut j = points.len() - 1;
        while j > i + 1 && !clear(points[i], points[j]) {
            j -= 1;
        }
        length += (points[j][0] - points[i][0]).hypot(points[j][1] - points[i][1]);
        i = j;
    }
    length
}

fn cell_index(map: &RadioMap, p_m: [f64; 2], cell_m: f64) -> usize {
    let r = ((p_m[1] / cell_m).floor().max(0.0) as usize).min(map.rows() - 1);
    let c = ((p_m[0] / cell_m).floor().max(0.0) as usize).min(map.cols() - 1);
    r * map.cols() + c
}

/// Total shortest-tour length under threshold `q` (None when infeasible). `tours` holds each
/// UAV's depot and targets.
pub fn length_at(truth: &RadioMap, tours: &[([f64; 2], Vec<[f64; 2]>)], q_dbm: f64) -> Option<f64> {
    let cell_m = truth.grid.cell_x_mm() as f64 / 1000.0;
    let pass: Vec<bool> = truth
        .rss_dbm
        .iter()
        .map(|&v| v.is_finite() && v as f64 >= q_dbm)
        .collect();
    let mut total = 0.0;
    for (depot, targets) in tours {
        if targets.is_empty() {
            continue;
        }
        let mut points = vec![*depot];
        points.extend_from_slice(targets);
        let cells: Vec<usize> = points
            .iter()
            .map(|&p| cell_index(truth, p, cell_m))
            .collect();
        if cells.iter().any(|&c| !pass[c]) {
            return None;
        }
        let n = points.len();
        let mut dist = vec![0.0; n * n];
        let (rows, cols) = (truth.rows(), truth.cols());
        for i in 0..n {
            let (from, parent) = dijkstra(&pass, rows, cols, cell_m, cells[i]);
            for j in 0..n {
                if !from[cells[j]].is_finite() {
                    return None;
                }
                dist[i * n + j] = if i == j {
                    0.0
                } else {
                    shortened_length(
                        &pass, rows, cols, cell_m, &parent, cells[j], points[i], points[j],
                    )
                };
            }
        }
        // Symmetrise (the shortening depends on the direction it runs).
        for i in 0..n {
            for j in 0..i {
                let d = dist[i * n + j].min(dist[j * n + i]);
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
