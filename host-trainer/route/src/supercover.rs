//! Every grid cell a segment touches (supercover): Amanatides–Woo traversal that, where the
//! segment passes exactly through a cell corner, also takes both cells beside the corner, so no
//! blocked cell is ever skipped. Coordinates in cell units (cell (r, c) spans [c, c+1)×[r, r+1)).

/// Cells `(row, col)` touched by the segment from `a` to `b` (x, y in cell units), in order.
/// Cells outside `rows × cols` are left out.
pub fn supercover(a: [f64; 2], b: [f64; 2], rows: usize, cols: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    // No cell comes twice: the walk only ever steps towards `b` on each axis, and a corner's
    // two side cells are each one step ahead on one axis of every cell before them and behind
    // on the other of every cell after (the proptest below checks it).
    let mut push = |x: i64, y: i64| {
        if x >= 0 && y >= 0 && (x as usize) < cols && (y as usize) < rows {
            out.push((y as usize, x as usize));
        }
    };
    let (mut x, mut y) = (a[0].floor() as i64, a[1].floor() as i64);
    let (end_x, end_y) = (b[0].floor() as i64, b[1].floor() as i64);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let step_x: i64 = if dx > 0.0 { 1 } else { -1 };
    let step_y: i64 = if dy > 0.0 { 1 } else { -1 };
    let boundary = |p: f64, cell: i64, step: i64| {
        if step > 0 {
            (cell + 1) as f64 - p
        } else {
            p - cell as f64
        }
    };
    let mut t_max_x = if dx != 0.0 {
        boundary(a[0], x, step_x) / dx.abs()
    } else {
        f64::INFINITY
    };
    let mut t_max_y = if dy != 0.0 {
        boundary(a[1], y, step_y) / dy.abs()
    } else {
        f64::INFINITY
    };
    let t_delta_x = if dx != 0.0 {
        1.0 / dx.abs()
    } else {
        f64::INFINITY
    };
    let t_delta_y = if dy != 0.0 {
        1.0 / dy.abs()
    } else {
        f64::INFINITY
    };
    push(x, y);
    let max_steps = ((end_x - x).abs() + (end_y - y).abs() + 2) as usize;
    for _ in 0..max_steps {
        if (x, y) == (end_x, end_y) {
            break;
        }
        let tie = (t_max_x - t_max_y).abs() < 1e-12;
        if tie {
            if t_max_x > 1.0 {
                break;
            }
            // Through a corner: both side cells are touched.
            push(x + step_x, y);
            push(x, y + step_y);
            x += step_x;
            y += step_y;
            t_max_x += t_delta_x;
            t_max_y += t_delta_y;
        } else if t_max_x < t_max_y {
            if t_max_x > 1.0 {
                break;
            }
            x += step_x;
            t_max_x += t_delta_x;
        } else {
            if t_max_y > 1.0 {
                break;
            }
            y += step_y;
            t_max_y += t_delta_y;
        }
        push(x, y);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Distinct cells, each a 4- or 8-neighbour of the one before, from `a`'s cell to `b`'s.
        #[test]
        fn cells_are_distinct_and_connected(
            a in prop::array::uniform2(-2.0f64..34.0),
            b in prop::array::uniform2(-2.0f64..34.0),
            whole in any::<bool>(),
        ) {
            // Whole-cell coordinates hit corners exactly, the case that pushes side cells.
            let (a, b) = if whole { (a.map(f64::round), b.map(f64::round)) } else { (a, b) };
            let cells = supercover(a, b, 32, 32);
            let mut seen = std::collections::HashSet::new();
            for cell in &cells {
                prop_assert!(seen.insert(*cell), "{cell:?} twice in {cells:?}");
            }
            let inside = |p: [f64; 2]| (0.0..32.0).contains(&p[0]) && (0.0..32.0).contains(&p[1]);
            if inside(a) && inside(b) {
                let cell = |p: [f64; 2]| (p[1].floor() as usize, p[0].floor() as usize);
                prop_assert_eq!(cells.first(), Some(&cell(a)));
                // An end on a cell edge may stop short of the cell beyond it (float steps).
                if !whole {
                    prop_assert_eq!(cells.last(), Some(&cell(b)));
                }
                for pair in cells.windows(2) {
                    let (dr, dc) = (pair[0].0.abs_diff(pair[1].0), pair[0].1.abs_diff(pair[1].1));
                    prop_assert!(dr <= 1 && dc <= 1, "{pair:?} not neighbours in {cells:?}");
                }
            }
        }
    }

    #[test]
    fn horizontal_and_vertical() {
        assert_eq!(
            supercover([0.5, 0.5], [3.5, 0.5], 4, 4),
            vec![(0, 0), (0, 1), (0, 2), (0, 3)]
        );
        assert_eq!(
            supercover([1.5, 3.5], [1.5, 1.2], 4, 4),
            vec![(3, 1), (2, 1), (1, 1)]
        );
    }

    #[test]
    fn exact_diagonal_takes_corner_neighbours() {
        let cells = supercover([0.5, 0.5], [2.5, 2.5], 3, 3);
        for cell in [(0, 0), (0, 1), (1, 0), (1, 1), (1, 2), (2, 1), (2, 2)] {
            assert!(cells.contains(&cell), "{cell:?} missing from {cells:?}");
        }
        assert!(!cells.contains(&(0, 2)) && !cells.contains(&(2, 0)));
    }

    #[test]
    fn shallow_line_visits_each_crossed_cell_once() {
        // From (0.1, 0.1) to (5.9, 1.7): crosses x = 1..5 and y = 1 once (at x ≈ 3.36, no corner).
        let cells = supercover([0.1, 0.1], [5.9, 1.7], 3, 6);
        assert_eq!(cells.len(), 6 + 1, "{cells:?}");
        assert_eq!(cells.first(), Some(&(0, 0)));
        assert_eq!(cells.last(), Some(&(1, 5)));
        // 4-connected: consecutive cells share an edge.
        for w in cells.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert_eq!(a.0.abs_diff(b.0) + a.1.abs_diff(b.1), 1, "{cells:?}");
        }
    }

    #[test]
    fn anti_diagonal_takes_its_corner_neighbours_too() {
        // Down-left from (2.5, 0.5) to (0.5, 2.5) through the corners (2, 1) and (1, 2).
        let cells = supercover([2.5, 0.5], [0.5, 2.5], 3, 3);
        for cell in [(0, 2), (0, 1), (1, 2), (1, 1), (1, 0), (2, 1), (2, 0)] {
            assert!(cells.contains(&cell), "{cell:?} missing from {cells:?}");
        }
        assert!(
            !cells.contains(&(0, 0)) && !cells.contains(&(2, 2)),
            "{cells:?}"
        );
        // Reversed, the same set.
        let mut back = supercover([0.5, 2.5], [2.5, 0.5], 3, 3);
        let mut forward = cells.clone();
        back.sort_unstable();
        forward.sort_unstable();
        assert_eq!(back, forward);
    }

    #[test]
    fn segment_starting_and_ending_on_corners() {
        // From the corner (1, 1) to the corner (3, 3): the cells the line passes through,
        // (1, 1) and (2, 2), and the cells beside the interior corner (2, 2).
        let cells = supercover([1.0, 1.0], [3.0, 3.0], 4, 4);
        for cell in [(1, 1), (1, 2), (2, 1), (2, 2)] {
            assert!(cells.contains(&cell), "{cell:?} missing from {cells:?}");
        }
        assert!(cells.iter().all(|&(r, c)| r >= 1 && c >= 1), "{cells:?}");
        // A slope-2 line crossing a corner exactly at (1, 2): (0.5, 1.0) → (1.5, 3.0).
        let cells = supercover([0.5, 1.0], [1.5, 3.0], 4, 4);
        for cell in [(1, 0), (2, 0), (1, 1), (2, 1)] {
            assert!(cells.contains(&cell), "{cell:?} missing from {cells:?}");
        }
    }

    #[test]
    fn cells_outside_the_grid_are_left_out() {
        let cells = supercover([-1.5, 0.5], [1.5, 0.5], 2, 2);
        assert_eq!(cells, vec![(0, 0), (0, 1)]);
    }
}
