//! The routing graph of one UAV's mission, computed once per mission over any CKM (true map,
//! completed mean or its lower confidence bound): node 0 is the depot, nodes 1.. the targets.
//!
//! - Node features: position (m, in the map frame: origin at the grid's low corner) and
//!   k_i = the RSS of the node's cell (dBm).
//! - Edge features: d_ij = the flown length (m) and k_ij = the minimum RSS over every cell the
//!   flown path touches (dBm). The flown path is the straight segment when its supercover is
//!   clear (free, with the one-cell clearance the leg planner keeps), otherwise the A* via-point
//!   path the aircraft would fly instead ([`FlyGrid::plan`]), so every edge is flyable.
//!
//! Both matrices are symmetric (i→j is computed once and mirrored).

use crate::error::RouteError;

use crate::astar::FlyGrid;
use crate::supercover::supercover;
use ckmfly_radio::map::RadioMap;

/// Nodes and edge features of a complete graph.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionGraph {
    /// Node positions (m); node 0 is the depot.
    pub points_m: Vec<[f64; 2]>,
    /// RSS at each node (dBm); 0 on graphs without a CKM.
    pub node_rss_dbm: Vec<f64>,
    /// Flown length between nodes (m), row-major n × n.
    pub dist_m: Vec<f64>,
    /// Worst RSS along the flown path between nodes (dBm), row-major n × n; 0 without a CKM.
    pub link_dbm: Vec<f64>,
}

impl MissionGraph {
    /// Nodes.
    pub fn len(&self) -> usize {
        self.points_m.len()
    }

    /// No nodes.
    pub fn is_empty(&self) -> bool {
        self.points_m.is_empty()
    }

    /// d_ij (m).
    pub fn dist(&self, i: usize, j: usize) -> f64 {
        self.dist_m[i * self.len() + j]
    }

    /// k_ij (dBm).
    pub fn link(&self, i: usize, j: usize) -> f64 {
        self.link_dbm[i * self.len() + j]
    }

    /// A graph with the given symmetric distance matrix and no radio information (TSPLIB).
    pub fn from_distances(points_m: Vec<[f64; 2]>, dist_m: Vec<f64>) -> Result<Self, RouteError> {
        let n = points_m.len();
        if dist_m.len() != n * n {
            return Err(RouteError::MatrixSize {
                entries: dist_m.len(),
                nodes: n,
            });
        }
        if let Some(bad) = dist_m.iter().position(|d| !d.is_finite() || *d < 0.0) {
            return Err(RouteError::BadDistance {
                from: bad / n,
                to: bad % n,
                value: dist_m[bad],
            });
        }
        Ok(MissionGraph {
            node_rss_dbm: vec![0.0; n],
            link_dbm: vec![0.0; n * n],
            points_m,
            dist_m,
        })
    }

    /// Euclidean graph without radio information.
    pub fn euclidean(points_m: Vec<[f64; 2]>) -> Self {
        let n = points_m.len();
        let dist_m = (0..n * n)
            .map(|k| distance(points_m[k / n], points_m[k % n]))
            .collect();
        MissionGraph {
            node_rss_dbm: vec![0.0; n],
            link_dbm: vec![0.0; n * n],
            points_m,
            dist_m,
        }
    }

    /// The graph of `depot` + `targets` (m, map frame) over `map` (NaN cells are no-fly).
    /// Fails, naming the node, when a node lies off the map or on a no-fly cell, or when no
    /// clear path joins two nodes.
    pub fn over_ckm(
        map: &RadioMap,
        depot_m: [f64; 2],
        targets_m: &[[f64; 2]],
    ) -> Result<Self, RouteError> {
        let fly = fly_grid(map);
        Self::over_ckm_with(map, &fly, depot_m, targets_m)
    }

    /// As [`MissionGraph::over_ckm`], reusing a [`FlyGrid`] built from `map` by [`fly_grid`].
    pub fn over_ckm_with(
        map: &RadioMap,
        fly: &FlyGrid,
        depot_m: [f64; 2],
        targets_m: &[[f64; 2]],
    ) -> Result<Self, RouteError> {
        let mut points_m = vec![depot_m];
        points_m.extend_from_slice(targets_m);
        Self::over_ckm_nodes(map, fly, points_m, |i| {
            if i == 0 {
                "the depot".to_string()
            } else {
                format!("target {i}")
            }
        })
    }

    /// The graph of `points_m` over `map`; errors call node i `name(i)`.
    pub fn over_ckm_nodes(
        map: &RadioMap,
        fly: &FlyGrid,
        points_m: Vec<[f64; 2]>,
        name: impl Fn(usize) -> String,
    ) -> Result<Self, RouteError> {
        let n = points_m.len();
        let cell_m = fly.cell_m;
        let mut node_rss_dbm = Vec::with_capacity(n);
        for (i, p) in points_m.iter().enumerate() {
            let (r, c) = ((p[1] / cell_m).floor(), (p[0] / cell_m).floor());
            if !(p[0].is_finite() && p[1].is_finite())
                || r < 0.0
                || c < 0.0
                || r >= map.rows() as f64
                || c >= map.cols() as f64
            {
                return Err(RouteError::OffMap {
                    node: name(i),
                    at_m: *p,
                });
            }
            let rss = map.at(r as usize, c as usize);
            if !rss.is_finite() {
                return Err(RouteError::NoFlyNode {
                    node: name(i),
                    at_m: *p,
                });
            }
            node_rss_dbm.push(rss as f64);
        }
        let mut dist_m = vec![0.0; n * n];
        let mut link_dbm = vec![0.0; n * n];
        for i in 0..n {
            link_dbm[i * n + i] = node_rss_dbm[i];
            for j in i + 1..n {
                let (length, worst) =
                    flown_edge(map, fly, points_m[i], points_m[j]).ok_or_else(|| {
                        RouteError::NoPath {
                            from: name(i),
                            to: name(j),
                        }
                    })?;
                dist_m[i * n + j] = length;
                dist_m[j * n + i] = length;
                link_dbm[i * n + j] = worst;
                link_dbm[j * n + i] = worst;
            }
        }
        Ok(MissionGraph {
            points_m,
            node_rss_dbm,
            dist_m,
            link_dbm,
        })
    }

    /// The sub-graph of `nodes` (in that order; the first becomes the depot).
    pub fn subgraph(&self, nodes: &[usize]) -> Self {
        let n = self.len();
        let m = nodes.len();
        let pick = |matrix: &[f64]| -> Vec<f64> {
            (0..m * m)
                .map(|k| matrix[nodes[k / m] * n + nodes[k % m]])
                .collect()
        };
        MissionGraph {
            points_m: nodes.iter().map(|&i| self.points_m[i]).collect(),
            node_rss_dbm: nodes.iter().map(|&i| self.node_rss_dbm[i]).collect(),
            dist_m: pick(&self.dist_m),
            link_dbm: pick(&self.link_dbm),
        }
    }
}

/// The leg planner's grid over `map`: free = finite RSS, one cell of clearance.
pub fn fly_grid(map: &RadioMap) -> FlyGrid {
    let cell_m = map.grid.cell_x_mm() as f64 / 1000.0;
    FlyGrid::with_clearance(&map.free_mask(), map.rows(), map.cols(), cell_m)
}

/// Length (m) and worst RSS (dBm) of the path the aircraft flies from `a` to `b`.
pub fn flown_edge(
    map: &RadioMap,
    fly: &FlyGrid,
    a_m: [f64; 2],
    b_m: [f64; 2],
) -> Option<(f64, f64)> {
    let via = fly.plan(a_m, b_m)?;
    let mut here = a_m;
    let (mut length, mut worst) = (0.0, f64::INFINITY);
    for p in via {
        length += distance(here, p);
        worst = worst.min(worst_on_segment(map, fly.cell_m, here, p));
        here = p;
    }
    Some((length, worst))
}

/// Minimum RSS (dBm) over the supercover of the segment a → b; no-fly cells count as −∞.
pub fn worst_on_segment(map: &RadioMap, cell_m: f64, a_m: [f64; 2], b_m: [f64; 2]) -> f64 {
    let to_cells = |p: [f64; 2]| [p[0] / cell_m, p[1] / cell_m];
    supercover(to_cells(a_m), to_cells(b_m), map.rows(), map.cols())
        .into_iter()
        .map(|(r, c)| {
            let v = map.at(r, c);
            if v.is_finite() {
                v as f64
            } else {
                f64::NEG_INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// Euclidean distance (m).
pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Larger side of the points' bounding box (0 for fewer than two distinct points).
pub fn bounding_side(points: &[[f64; 2]]) -> f64 {
    let span = |k: usize| {
        let (lo, hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[k]), hi.max(p[k]))
            });
        if hi > lo { hi - lo } else { 0.0 }
    };
    span(0).max(span(1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_shared::grid::GridSpec;

    /// 10 × 10 cells of 10 m, RSS = −60 − column (dBm), a wall of no-fly cells at column 5,
    /// rows 0..=6.
    fn walled_map() -> RadioMap {
        let mut rss = vec![0.0f32; 100];
        for r in 0..10 {
            for c in 0..10 {
                rss[r * 10 + c] = -60.0 - c as f32;
            }
        }
        for r in 0..7 {
            rss[r * 10 + 5] = f32::NAN;
        }
        RadioMap {
            grid: GridSpec::square_cells(0, 0, 10, 10, 10_000),
            rss_dbm: rss,
        }
    }

    #[test]
    fn straight_edges_take_the_minimum_over_their_cells() {
        let map = walled_map();
        // Row 9 is clear of the wall's clearance (rows 0..=7 blocked around column 5).
        let g = MissionGraph::over_ckm(&map, [5.0, 95.0], &[[95.0, 95.0], [5.0, 75.0]]).unwrap();
        assert!((g.dist(0, 1) - 90.0).abs() < 1e-9);
        assert_eq!(g.link(0, 1), -69.0);
        assert_eq!(g.link(1, 0), -69.0);
        assert_eq!(g.link(0, 2), -60.0);
        assert_eq!(g.node_rss_dbm, vec![-60.0, -69.0, -60.0]);
    }

    #[test]
    fn an_edge_through_a_wall_uses_the_planned_detour() {
        let map = walled_map();
        let (a, b) = ([15.0, 15.0], [85.0, 15.0]);
        let g = MissionGraph::over_ckm(&map, a, &[b]).unwrap();
        // Around the wall through rows ≥ 8: longer than the straight 70 m.
        assert!(g.dist(0, 1) > 70.0 + 100.0, "{}", g.dist(0, 1));
        let fly = fly_grid(&map);
        let via = fly.plan(a, b).unwrap();
        let mut here = a;
        let mut length = 0.0;
        for p in &via {
            length += distance(here, *p);
            here = *p;
        }
        assert!((g.dist(0, 1) - length).abs() < 1e-9);
        assert!(g.link(0, 1).is_finite() && g.link(0, 1) <= -68.0);
    }

    #[test]
    fn bad_nodes_are_named() {
        let map = walled_map();
        let err = MissionGraph::over_ckm(&map, [5.0, 5.0], &[[55.0, 5.0]]).unwrap_err();
        assert!(
            matches!(&err, RouteError::NoFlyNode { node, at_m: [55.0, 5.0] } if node == "target 1"),
            "{err}"
        );
        let err = MissionGraph::over_ckm(&map, [-5.0, 5.0], &[]).unwrap_err();
        assert!(
            matches!(&err, RouteError::OffMap { node, .. } if node == "the depot"),
            "{err}"
        );
    }

    #[test]
    fn subgraph_keeps_the_features_of_its_nodes() {
        let g = MissionGraph::euclidean(vec![[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]]);
        let s = g.subgraph(&[2, 0]);
        assert_eq!(s.points_m, vec![[3.0, 4.0], [0.0, 0.0]]);
        assert_eq!(s.dist(0, 1), 5.0);
    }
}
