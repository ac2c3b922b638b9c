//! Leg planning on the CKM grid: 8-connected A* over free cells kept one cell clear of no-fly
//! cells, then shortened to via-points joined by straight segments whose supercover is free.
//! This is the paper's "TSP + A*" path layer; the via-points become package waypoints so the
//! aircraft flies straight lines that never cross a building.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::supercover::supercover;

/// Free-space grid (row-major, `true` = flyable) with its cell size.
#[derive(Debug, Clone, PartialEq)]
pub struct FlyGrid {
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// Cell size (m).
    pub cell_m: f64,
    /// `true` where flyable with one cell of clearance from any no-fly cell.
    pub clear: Vec<bool>,
}

impl FlyGrid {
    /// From a free mask: a cell is clear when it and its 8 neighbours are free.
    pub fn with_clearance(free: &[bool], rows: usize, cols: usize, cell_m: f64) -> Self {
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
        FlyGrid {
            rows,
            cols,
            cell_m,
            clear,
        }
    }

    /// Cell (row, column) holding a point (m), clamped to the grid.
    pub fn cell_of(&self, p_m: [f64; 2]) -> (usize, usize) {
        let r = ((p_m[1] / self.cell_m).floor().max(0.0) as usize).min(self.rows - 1);
        let c = ((p_m[0] / self.cell_m).floor().max(0.0) as usize).min(self.cols - 1);
        (r, c)
    }

    /// Straight segment a → b (m) touches only clear cells (the end cells are exempt).
    pub fn segment_clear(&self, a_m: [f64; 2], b_m: [f64; 2]) -> bool {
        let (ends_a, ends_b) = (self.cell_of(a_m), self.cell_of(b_m));
        let to_cells = |p: [f64; 2]| [p[0] / self.cell_m, p[1] / self.cell_m];
        supercover(to_cells(a_m), to_cells(b_m), self.rows, self.cols)
            .into_iter()
            .all(|cell| cell == ends_a || cell == ends_b || self.clear[cell.0 * self.cols + cell.1])
    }

    /// Via-points from `a` to `b` (m), ending with `b`; `None` when no clear path exists.
    pub fn plan(&self, a_m: [f64; 2], b_m: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        if self.segment_clear(a_m, b_m) {
            return Some(vec![b_m]);
        }
        let cells = self.astar(self.cell_of(a_m), self.cell_of(b_m))?;
        let centre = |(r, c): (usize, usize)| {
            [
                (c as f64 + 0.5) * self.cell_m,
                (r as f64 + 0.5) * self.cell_m,
            ]
        };
        let mut points: Vec<[f64; 2]> = cells.into_iter().map(centre).collect();
        if let Some(last) = points.last_mut() {
            *last = b_m;
        }
        // Greedy shortening: from each kept point, jump to the farthest point still in sight.
        let mut out = Vec::new();
        let mut here = a_m;
        let mut i = 0;
        while i < points.len() {
            let mut j = points.len() - 1;
            while j > i && !self.segment_clear(here, points[j]) {
                j -= 1;
            }
            out.push(points[j]);
            here = points[j];
            i = j + 1;
        }
        Some(out)
    }

    fn astar(&self, start: (usize, usize), goal: (usize, usize)) -> Option<Vec<(usize, usize)>> {
        self.astar_weighted(start, goal, |_| 1.0)
    }

    /// Cell path from `start` to `goal` minimising Σ step length · `multiplier(cell entered)`
    /// (row-major index; multiplier ≥ 1 keeps the octile heuristic admissible).
    pub fn astar_weighted(
        &self,
        start: (usize, usize),
        goal: (usize, usize),
        multiplier: impl Fn(usize) -> f64,
    ) -> Option<Vec<(usize, usize)>> {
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
        let (rows, cols) = (self.rows, self.cols);
        let index = |(r, c): (usize, usize)| r * cols + c;
        let octile = |a: usize| {
            let (dr, dc) = (
                (a / cols).abs_diff(goal.0) as f64,
                (a % cols).abs_diff(goal.1) as f64,
            );
            dr.max(dc) + (std::f64::consts::SQRT_2 - 1.0) * dr.min(dc)
        };
        let passable = |i: usize| self.clear[i] || i == index(start) || i == index(goal);
        let mut cost = vec![f64::INFINITY; rows * cols];
        let mut parent = vec![usize::MAX; rows * cols];
        let mut open = BinaryHeap::new();
        cost[index(start)] = 0.0;
        open.push(Node(octile(index(start)), index(start)));
        while let Some(Node(_, i)) = open.pop() {
            if i == index(goal) {
                let mut path = vec![(i / cols, i % cols)];
                let mut k = i;
                while parent[k] != usize::MAX {
                    k = parent[k];
                    path.push((k / cols, k % cols));
                }
                path.reverse();
                return Some(path);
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
                if nr < 0 || nc < 0 || nr >= rows as isize || nc >= cols as isize {
                    continue;
                }
                let n = nr as usize * cols + nc as usize;
                // No diagonal squeeze between two blocked cells.
                let diagonal = dr != 0 && dc != 0;
                if !passable(n)
                    || (diagonal
                        && (!passable(r as usize * cols + nc as usize)
                            || !passable(nr as usize * cols + c as usize)))
                {
                    continue;
                }
                let step = if diagonal {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                } * multiplier(n).max(1.0);
                if cost[i] + step < cost[n] {
                    cost[n] = cost[i] + step;
                    parent[n] = i;
                    open.push(Node(cost[n] + octile(n), n));
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 10 × 10 cells of 1 m with a wall at column 5, rows 0..=7 (gap at rows 8, 9).
    fn walled() -> FlyGrid {
        let mut free = vec![true; 100];
        for r in 0..8 {
            free[r * 10 + 5] = false;
        }
        // Clearance would close the 2-cell gap; keep the raw mask as the clear mask here.
        FlyGrid {
            rows: 10,
            cols: 10,
            cell_m: 1.0,
            clear: free,
        }
    }

    #[test]
    fn goes_around_the_wall_and_every_segment_is_clear() {
        let grid = walled();
        let (a, b) = ([1.5, 1.5], [8.5, 1.5]);
        assert!(!grid.segment_clear(a, b));
        let via = grid.plan(a, b).unwrap();
        assert_eq!(via.last(), Some(&b));
        let mut here = a;
        for p in &via {
            assert!(grid.segment_clear(here, *p), "{here:?} → {p:?}");
            here = *p;
        }
        // Through the gap: some via-point lies at row ≥ 8.
        assert!(via.iter().any(|p| p[1] >= 8.0), "{via:?}");
    }

    #[test]
    fn direct_when_in_sight_and_none_when_enclosed() {
        let grid = walled();
        assert_eq!(grid.plan([1.5, 1.5], [3.5, 6.5]), Some(vec![[3.5, 6.5]]));
        let mut boxed = vec![true; 100];
        for (r, c) in [
            (4, 4),
            (4, 5),
            (4, 6),
            (5, 4),
            (5, 6),
            (6, 4),
            (6, 5),
            (6, 6),
        ] {
            boxed[r * 10 + c] = false;
        }
        let grid = FlyGrid {
            rows: 10,
            cols: 10,
            cell_m: 1.0,
            clear: boxed,
        };
        assert_eq!(grid.plan([1.5, 1.5], [5.5, 5.5]), None);
    }

    #[test]
    fn clearance_inflates_by_one_cell() {
        let mut free = vec![true; 25];
        free[12] = false; // centre of 5 × 5
        let grid = FlyGrid::with_clearance(&free, 5, 5, 1.0);
        assert_eq!(grid.clear.iter().filter(|c| !**c).count(), 9);
    }
}
