//! Leg fronts: for a pair of mission nodes, every path worth flying between them, as the
//! Pareto front of length against bottleneck RSS (the worst cell the path touches) over a
//! planning map (by default the completed CKM's lower confidence bound).
//!
//! The model of a leg, the one the planner, the oracle and the tests share ([`LegGrid`]):
//! - a leg is a polyline from node `a` to node `b` (cell-centre corners in between);
//! - the aircraft only has to come within the capture radius r of a node, so the parts of the
//!   polyline inside the open disks of radius r around `a` and `b` are not flown; the cells the
//!   rest touches (supercover, corners included) are what the leg must keep above a threshold;
//! - every touched cell must also be clear: flyable with the leg planner's one cell of
//!   clearance from no-fly cells (the node cells themselves are exempt, as for the A* legs);
//! - grid moves are 8-connected between cell centres; a diagonal move touches both side
//!   cells at the corner it passes, so it needs them too;
//! - after the grid search the path is shortened by line of sight (the farthest point whose
//!   segment keeps every touched cell above the threshold), so lengths are those of flyable
//!   any-angle paths.
//!
//! The front is built by a threshold scan that only visits the bottleneck levels that matter:
//! the shortest path with no threshold has bottleneck b₀; the next search allows only cells
//! above b₀ (the map's next distinct value, no rounding), and so on until no path is left.
//! Each search is one A*, so a front of k points costs k searches.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use ckmfly_radio::map::RadioMap;

use ckmfly_route::RouteError;
use ckmfly_route::supercover::supercover;

/// How far inside its capture disk an aircraft flying the proportional law at ξ_max gets
/// before it turns for the next waypoint (m): the capture is tested at the disk's edge, then
/// inertia carries it on. Measured on validation missions (`eval-plan --split validation`:
/// the flights' worst cells lay 3.9–6.1 m from the target with r = 6 m).
pub const CAPTURE_PENETRATION_M: f64 = 2.5;

/// The radius around a target that legs are not flown in, for a capture radius (m).
pub fn target_radius_m(capture_radius_m: f64) -> f64 {
    (capture_radius_m - CAPTURE_PENETRATION_M).max(0.0)
}

/// One path of a leg front.
#[derive(Debug, Clone, PartialEq)]
pub struct LegPath {
    /// The polyline from the first node to the second, both included (m, map frame).
    pub points_m: Vec<[f64; 2]>,
    /// Its length (m), node centre to node centre.
    pub length_m: f64,
    /// The worst planning-map value among the cells it touches outside the capture disks
    /// (dBm); +∞ for a leg flown entirely inside the disks.
    pub bottleneck_dbm: f64,
}

impl LegPath {
    /// The same path flown the other way.
    pub fn reversed(&self) -> LegPath {
        let mut points_m = self.points_m.clone();
        points_m.reverse();
        LegPath {
            points_m,
            length_m: self.length_m,
            bottleneck_dbm: self.bottleneck_dbm,
        }
    }

    /// The points strictly between the two nodes: the via-points a package carries.
    pub fn via_points_m(&self) -> &[[f64; 2]] {
        let n = self.points_m.len();
        if n <= 2 {
            &[]
        } else {
            &self.points_m[1..n - 1]
        }
    }
}

/// The grid legs are planned on: the planning map, which cells are clear, the capture radius.
#[derive(Debug, Clone)]
pub struct LegGrid<'m> {
    map: &'m RadioMap,
    rows: usize,
    cols: usize,
    cell_m: f64,
    /// Flyable with one cell of clearance from any no-fly (non-finite) cell.
    clear: Vec<bool>,
    /// The radius around a target inside which the legs are not flown (m).
    target_radius_m: f64,
    /// Shorten grid paths by line of sight (off: raw 8-connected paths, for exact checks).
    shortening: bool,
}

/// One end of a leg: the node's position and the radius around it the leg is not flown in
/// (the target radius for targets, 0 for the depot, where the aircraft starts and stops).
pub type End = ([f64; 2], f64);

/// A cell-to-cell step's outcome under a threshold.
#[derive(PartialEq)]
struct Open(f64, usize);
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(self.1.cmp(&other.1))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl<'m> LegGrid<'m> {
    /// The grid over `map` (square cells; non-finite values are no-fly); legs are not flown
    /// within `target_radius_m` of a target (see [`target_radius_m`] for the flown value).
    pub fn new(map: &'m RadioMap, target_radius_m: f64) -> Self {
        let (rows, cols) = (map.rows(), map.cols());
        let free = map.free_mask();
        let at = |r: isize, c: isize| {
            r < 0
                || c < 0
                || r >= rows as isize
                || c >= cols as isize
                || free[r as usize * cols + c as usize]
        };
        let clear = (0..rows * cols)
            .map(|i| {
                let (r, c) = ((i / cols) as isize, (i % cols) as isize);
                (-1..=1).all(|dr| (-1..=1).all(|dc| at(r + dr, c + dc)))
            })
            .collect();
        LegGrid {
            map,
            rows,
            cols,
            cell_m: map.grid.cell_x_mm() as f64 / 1000.0,
            clear,
            target_radius_m: target_radius_m.max(0.0),
            shortening: true,
        }
    }

    /// The same grid with line-of-sight shortening on or off (off: legs are raw 8-connected
    /// cell paths, whose fronts a brute force over every cell path reproduces exactly).
    pub fn with_shortening(mut self, on: bool) -> Self {
        self.shortening = on;
        self
    }

    /// The planning map.
    pub fn map(&self) -> &RadioMap {
        self.map
    }

    /// The cell index holding `p_m` (clamped to the grid).
    pub fn cell_of(&self, p_m: [f64; 2]) -> usize {
        let r = ((p_m[1] / self.cell_m).floor().max(0.0) as usize).min(self.rows - 1);
        let c = ((p_m[0] / self.cell_m).floor().max(0.0) as usize).min(self.cols - 1);
        r * self.cols + c
    }

    /// The grid's (rows, cols).
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// A cell's centre (m).
    pub fn centre(&self, cell: usize) -> [f64; 2] {
        [
            ((cell % self.cols) as f64 + 0.5) * self.cell_m,
            ((cell / self.cols) as f64 + 0.5) * self.cell_m,
        ]
    }

    /// Value of `cell` for thresholds: the map's value where clear, −∞ elsewhere.
    fn value(&self, cell: usize) -> f64 {
        if self.clear[cell] {
            self.map.rss_dbm[cell] as f64
        } else {
            f64::NEG_INFINITY
        }
    }

    /// The part of segment `p → q` outside the open disks around `a` and `b`, as parameter
    /// intervals of the segment (at most three pieces).
    fn flown_pieces(&self, p: [f64; 2], q: [f64; 2], ends: [End; 2]) -> Vec<(f64, f64)> {
        let mut pieces = vec![(0.0, 1.0)];
        let d = [q[0] - p[0], q[1] - p[1]];
        let dd = d[0] * d[0] + d[1] * d[1];
        for (c, r) in ends {
            if r <= 0.0 {
                continue;
            }
            // |p + t·d − c|² < r² ⇔ dd·t² + 2·(p−c)·d·t + |p−c|² − r² < 0.
            let f = [p[0] - c[0], p[1] - c[1]];
            let (qa, qb, qc) = (
                dd,
                2.0 * (f[0] * d[0] + f[1] * d[1]),
                f[0] * f[0] + f[1] * f[1] - r * r,
            );
            let (t0, t1) = if qa <= 0.0 {
                if qc < 0.0 {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    continue;
                }
            } else {
                let disc = qb * qb - 4.0 * qa * qc;
                if disc <= 0.0 {
                    continue;
                }
                let s = disc.sqrt();
                ((-qb - s) / (2.0 * qa), (-qb + s) / (2.0 * qa))
            };
            pieces = pieces
                .into_iter()
                .flat_map(|(lo, hi)| {
                    let mut out = Vec::new();
                    if t0 > lo {
                        out.push((lo, t0.min(hi)));
                    }
                    if t1 < hi {
                        out.push((t1.max(lo), hi));
                    }
                    out.into_iter().filter(|(a, b)| b > a)
                })
                .collect();
        }
        pieces
    }

    /// The worst value among the cells segment `p → q` touches outside the disks of `ends`
    /// (+∞ when it is all inside them); the node cells of `ends` are exempt from clearance.
    fn segment_bottleneck(&self, p: [f64; 2], q: [f64; 2], ends: [End; 2]) -> f64 {
        let exempt = [self.cell_of(ends[0].0), self.cell_of(ends[1].0)];
        let to_cells = |x: [f64; 2]| [x[0] / self.cell_m, x[1] / self.cell_m];
        let mut worst = f64::INFINITY;
        for (t0, t1) in self.flown_pieces(p, q, ends) {
            let at = |t: f64| [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
            for (r, c) in supercover(to_cells(at(t0)), to_cells(at(t1)), self.rows, self.cols) {
                let cell = r * self.cols + c;
                let v = if exempt.contains(&cell) {
                    self.map.rss_dbm[cell] as f64
                } else {
                    self.value(cell)
                };
                worst = worst.min(if v.is_nan() { f64::NEG_INFINITY } else { v });
            }
        }
        worst
    }

    /// A target end at `p` (not flown within the target radius).
    pub fn target(&self, p: [f64; 2]) -> End {
        (p, self.target_radius_m)
    }

    /// The end of node `i` of a tour's `nodes_m`: node 0 the depot (flown to its centre), the
    /// others targets.
    pub fn node_end(&self, nodes_m: &[[f64; 2]], i: usize) -> End {
        if i == 0 {
            (nodes_m[0], 0.0)
        } else {
            self.target(nodes_m[i])
        }
    }

    /// The bottleneck of a leg between two targets: a polyline from its first to its last
    /// point.
    pub fn path_bottleneck(&self, points_m: &[[f64; 2]]) -> f64 {
        let (Some(&a), Some(&b)) = (points_m.first(), points_m.last()) else {
            return f64::INFINITY;
        };
        self.leg_bottleneck(points_m, [self.target(a), self.target(b)])
    }

    /// The bottleneck of a leg polyline between the ends `ends`.
    pub fn leg_bottleneck(&self, points_m: &[[f64; 2]], ends: [End; 2]) -> f64 {
        points_m
            .windows(2)
            .map(|w| self.segment_bottleneck(w[0], w[1], ends))
            .fold(f64::INFINITY, f64::min)
    }

    /// The shortest grid path from `a` to `b` whose touched cells all have value > `floor`
    /// (≥ −∞ allows every clear cell), as cell-centre polyline with the nodes at its ends.
    pub fn grid_path(&self, ends: [End; 2], floor: f64) -> Option<Vec<[f64; 2]>> {
        let (a, b) = (ends[0].0, ends[1].0);
        let (start, goal) = (self.cell_of(a), self.cell_of(b));
        let cols = self.cols;
        let passes = |v: f64| v > floor || (floor == f64::NEG_INFINITY && v > f64::NEG_INFINITY);
        // Steps far from both nodes touch exactly their two cells and, diagonally, the two
        // cells beside the corner: checked directly; steps near a node are clipped exactly.
        let near = |cell: usize| {
            let p = self.centre(cell);
            ends.iter()
                .any(|(e, r)| (p[0] - e[0]).hypot(p[1] - e[1]) < r + 1.5 * self.cell_m)
        };
        let step_ok = |from: usize, to: usize| {
            if from != start && to != goal && !near(from) && !near(to) {
                let (fr, fc, tr, tc) = (from / cols, from % cols, to / cols, to % cols);
                return passes(self.value(to))
                    && (fr == tr
                        || fc == tc
                        || (passes(self.value(fr * cols + tc))
                            && passes(self.value(tr * cols + fc))));
            }
            let (p, q) = (
                if from == start { a } else { self.centre(from) },
                if to == goal { b } else { self.centre(to) },
            );
            passes(self.segment_bottleneck(p, q, ends))
        };
        let octile = |i: usize| {
            let (dr, dc) = (
                (i / cols).abs_diff(goal / cols) as f64,
                (i % cols).abs_diff(goal % cols) as f64,
            );
            (dr.max(dc) + (std::f64::consts::SQRT_2 - 1.0) * dr.min(dc)) * self.cell_m
        };
        let n = self.rows * cols;
        let mut cost = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        let mut open = BinaryHeap::new();
        cost[start] = 0.0;
        open.push(Open(octile(start), start));
        while let Some(Open(_, i)) = open.pop() {
            if i == goal {
                let mut cells = vec![i];
                while parent[*cells.last()?] != usize::MAX {
                    let k = parent[*cells.last()?];
                    cells.push(k);
                }
                cells.reverse();
                let mut points: Vec<[f64; 2]> = cells.iter().map(|&c| self.centre(c)).collect();
                points[0] = a;
                *points.last_mut()? = b;
                if points.len() == 1 {
                    points.push(b);
                }
                return Some(points);
            }
            let (r, c) = ((i / cols) as isize, (i % cols) as isize);
            for (dr, dc) in [
                (-1, -1),
                (-1, 0),
                (-1, 1),
                (0, -1),
                (0, 1),
                (1, -1),
                (1, 0),
                (1, 1),
            ] {
                let (nr, nc) = (r + dr, c + dc);
                if nr < 0 || nc < 0 || nr >= self.rows as isize || nc >= cols as isize {
                    continue;
                }
                let j = nr as usize * cols + nc as usize;
                let step = if dr != 0 && dc != 0 {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                } * self.cell_m;
                if cost[i] + step >= cost[j] || !step_ok(i, j) {
                    continue;
                }
                cost[j] = cost[i] + step;
                parent[j] = i;
                open.push(Open(cost[j] + octile(j), j));
            }
        }
        None
    }

    /// Greedy line-of-sight shortening: from each kept point, jump to the farthest later point
    /// whose segment keeps every touched cell above `floor`.
    pub fn shorten(&self, points: &[[f64; 2]], ends: [End; 2], floor: f64) -> Vec<[f64; 2]> {
        let Some(&a) = points.first() else {
            return points.to_vec();
        };
        let passes = |v: f64| v > floor || (floor == f64::NEG_INFINITY && v > f64::NEG_INFINITY);
        let mut out = vec![a];
        let mut i = 0;
        while i + 1 < points.len() {
            let mut j = points.len() - 1;
            while j > i + 1 && !passes(self.segment_bottleneck(points[i], points[j], ends)) {
                j -= 1;
            }
            out.push(points[j]);
            i = j;
        }
        out
    }

    /// The forced floor of node `n` captured within `capture_radius_m`: the best value among
    /// the cells any capture of it must be in, the clear cells the open capture disk reaches
    /// (its own cell always counts). No trajectory that captures `n` keeps a worst link above
    /// it.
    pub fn forced_floor_dbm(&self, n: [f64; 2], capture_radius_m: f64) -> f64 {
        let own = self.cell_of(n);
        let r = capture_radius_m;
        let reach = (r / self.cell_m).ceil() as isize + 1;
        let (nr, nc) = ((own / self.cols) as isize, (own % self.cols) as isize);
        let mut best = self.map.rss_dbm[own] as f64;
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let (row, col) = (nr + dr, nc + dc);
                if row < 0 || col < 0 || row >= self.rows as isize || col >= self.cols as isize {
                    continue;
                }
                let cell = row as usize * self.cols + col as usize;
                // The cell's closest point to n.
                let (x0, y0) = (col as f64 * self.cell_m, row as f64 * self.cell_m);
                let px = n[0].clamp(x0, x0 + self.cell_m);
                let py = n[1].clamp(y0, y0 + self.cell_m);
                if (px - n[0]).hypot(py - n[1]) < r {
                    best = best.max(self.value(cell));
                }
            }
        }
        if best.is_nan() {
            f64::NEG_INFINITY
        } else {
            best
        }
    }

    /// The shortest flyable path between `ends` above `floor` (strictly; −∞: any clear path).
    pub fn shortest_above(&self, ends: [End; 2], floor: f64) -> Option<LegPath> {
        let grid = self.grid_path(ends, floor)?;
        let points_m = if self.shortening {
            self.shorten(&grid, ends, floor)
        } else {
            grid
        };
        let length_m = points_m
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum();
        let bottleneck_dbm = self.leg_bottleneck(&points_m, ends);
        Some(LegPath {
            points_m,
            length_m,
            bottleneck_dbm,
        })
    }

    /// The front of the leg between two targets `a → b` (see [`Self::front_between`]).
    pub fn front(&self, a: [f64; 2], b: [f64; 2]) -> Vec<LegPath> {
        self.front_between([self.target(a), self.target(b)])
    }

    /// The front of the leg between `ends`: Pareto-optimal paths, ascending bottleneck (and
    /// length), none dominated (longer without a better bottleneck). Empty when no clear path
    /// exists.
    pub fn front_between(&self, ends: [End; 2]) -> Vec<LegPath> {
        let mut found: Vec<LegPath> = Vec::new();
        let mut floor = f64::NEG_INFINITY;
        while let Some(path) = self.shortest_above(ends, floor) {
            if !path.bottleneck_dbm.is_finite() {
                // Entirely inside the capture disks: nothing better exists.
                found.push(path);
                break;
            }
            floor = path.bottleneck_dbm;
            found.push(path);
        }
        pareto(found)
    }
}

/// The non-dominated paths of `paths`, ascending bottleneck: a path is dropped when another
/// is no longer and has at least its bottleneck (one of two equal ones is kept).
pub fn pareto(mut paths: Vec<LegPath>) -> Vec<LegPath> {
    paths.sort_by(|x, y| {
        y.bottleneck_dbm
            .total_cmp(&x.bottleneck_dbm)
            .then(x.length_m.total_cmp(&y.length_m))
    });
    // Descending bottleneck: keep a path only if it is shorter than every one kept so far.
    let mut kept: Vec<LegPath> = Vec::new();
    for p in paths {
        if kept.last().is_none_or(|k| p.length_m < k.length_m - 1e-9) {
            kept.push(p);
        }
    }
    kept.reverse();
    kept
}

/// The fronts of every pair of a set of nodes (node 0 is the depot).
#[derive(Debug, Clone)]
pub struct NodeFronts {
    /// The nodes (m).
    pub nodes_m: Vec<[f64; 2]>,
    /// `fronts[i][j]` for i < j: the front from node i to node j (j → i is its reverse).
    fronts: Vec<Vec<Vec<LegPath>>>,
}

impl NodeFronts {
    /// Fronts between every pair of `nodes_m` over `grid` (node 0 the depot, flown to its
    /// centre; the others targets); fails naming the pair when two nodes have no clear path
    /// between them.
    pub fn build(grid: &LegGrid<'_>, nodes_m: &[[f64; 2]]) -> Result<Self, RouteError> {
        let n = nodes_m.len();
        let end = |i: usize| grid.node_end(nodes_m, i);
        let at = |k: usize| format!("node {k} at ({:.1}, {:.1}) m", nodes_m[k][0], nodes_m[k][1]);
        let mut fronts = vec![vec![Vec::new(); n]; n];
        for (i, row) in fronts.iter_mut().enumerate() {
            for (j, slot) in row.iter_mut().enumerate().skip(i + 1) {
                let front = grid.front_between([end(i), end(j)]);
                if front.is_empty() {
                    return Err(RouteError::NoPath {
                        from: at(i),
                        to: at(j),
                    });
                }
                *slot = front;
            }
        }
        Ok(NodeFronts {
            nodes_m: nodes_m.to_vec(),
            fronts,
        })
    }

    /// Nodes.
    pub fn len(&self) -> usize {
        self.nodes_m.len()
    }

    /// No nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes_m.is_empty()
    }

    /// The front between `i` and `j` (i ≠ j), paths as stored for `min(i, j) → max(i, j)`.
    pub fn front(&self, i: usize, j: usize) -> &[LegPath] {
        &self.fronts[i.min(j)][i.max(j)]
    }

    /// The shortest path from `i` to `j` whose bottleneck is at least `q_dbm`, oriented
    /// `i → j`; `None` when the front does not reach `q_dbm`.
    pub fn shortest_at_least(&self, i: usize, j: usize, q_dbm: f64) -> Option<LegPath> {
        let path = self
            .front(i, j)
            .iter()
            .find(|p| p.bottleneck_dbm >= q_dbm)?;
        Some(if i < j { path.clone() } else { path.reversed() })
    }

    /// Length of [`Self::shortest_at_least`] (m; +∞ when unreachable).
    pub fn length_at_least(&self, i: usize, j: usize, q_dbm: f64) -> f64 {
        self.front(i, j)
            .iter()
            .find(|p| p.bottleneck_dbm >= q_dbm)
            .map_or(f64::INFINITY, |p| p.length_m)
    }

    /// Every bottleneck value any front reaches, ascending and distinct: the thresholds at
    /// which some pair's shortest admissible path changes.
    pub fn thresholds(&self) -> Vec<f64> {
        let mut q: Vec<f64> = self
            .fronts
            .iter()
            .flatten()
            .flatten()
            .map(|p| p.bottleneck_dbm)
            .collect();
        q.sort_by(f64::total_cmp);
        q.dedup();
        q
    }

    /// Front points over all pairs (a size measure for benchmarks).
    pub fn points(&self) -> usize {
        self.fronts.iter().flatten().map(Vec::len).sum()
    }
}
