//! The paper's grid mapping (eqs. 2–3) on integer millimetres.
//!
//! g(c) = clip(⌊(c − c_min) / (c_max − c_min) · (N − 1)⌋, 0, N − 1).
//!
//! With `c_max = c_min + (N − 1)·cell`, this is ⌊(c − c_min) / cell⌋: cell `i` covers
//! `[c_min + i·cell, c_min + (i+1)·cell)`. The paper names the x count H and the y count W; this
//! project stores maps row-major as rasters do (`row = y index`, `col = x index`), so x maps over
//! `cols` and y over `rows`.

use serde::{Deserialize, Serialize};

/// Axis-aligned grid in the local metric frame (x east, y north, millimetres).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GridSpec {
    /// X of the first cell's low edge (mm).
    pub x_min_mm: i32,
    /// Y of the first cell's low edge (mm).
    pub y_min_mm: i32,
    /// X_max of eq. 2: low edge of the last column (mm); `> x_min_mm`.
    pub x_max_mm: i32,
    /// Y_max of eq. 3: low edge of the last row (mm); `> y_min_mm`.
    pub y_max_mm: i32,
    /// Number of rows (y cells), ≥ 2.
    pub rows: u16,
    /// Number of columns (x cells), ≥ 2.
    pub cols: u16,
}

/// Index of coordinate `c_mm` on an axis of `count` cells spanning `min_mm..=max_mm` (eq. 2).
/// Degenerate axes (`count < 2` or `max_mm <= min_mm`) map everything to 0.
#[inline]
pub fn grid_index(c_mm: i32, min_mm: i32, max_mm: i32, count: u16) -> u16 {
    let span = max_mm as i64 - min_mm as i64;
    if count < 2 || span <= 0 {
        return 0;
    }
    let offset = c_mm as i64 - min_mm as i64;
    // Clip first (eq. 2's clip), so the division sees 0 < offset < span: floor = truncation.
    if offset <= 0 {
        return 0;
    }
    if offset >= span {
        return count - 1;
    }
    crate::fixed::div_i64(offset * (count as i64 - 1), span).clamp(0, count as i64 - 1) as u16
}

impl GridSpec {
    /// A grid of `rows × cols` square cells of `cell_mm` with its low corner at the origin given.
    pub fn square_cells(x_min_mm: i32, y_min_mm: i32, rows: u16, cols: u16, cell_mm: i32) -> Self {
        GridSpec {
            x_min_mm,
            y_min_mm,
            x_max_mm: x_min_mm.saturating_add(cell_mm.saturating_mul(cols as i32 - 1)),
            y_max_mm: y_min_mm.saturating_add(cell_mm.saturating_mul(rows as i32 - 1)),
            rows,
            cols,
        }
    }

    /// True when both axes have ≥ 2 cells and positive spans.
    pub fn is_valid(&self) -> bool {
        self.rows >= 2
            && self.cols >= 2
            && self.x_max_mm > self.x_min_mm
            && self.y_max_mm > self.y_min_mm
    }

    /// g_x: column of x (mm).
    #[inline]
    pub fn col_of(&self, x_mm: i32) -> u16 {
        grid_index(x_mm, self.x_min_mm, self.x_max_mm, self.cols)
    }

    /// g_y: row of y (mm).
    #[inline]
    pub fn row_of(&self, y_mm: i32) -> u16 {
        grid_index(y_mm, self.y_min_mm, self.y_max_mm, self.rows)
    }

    /// Cell width along x (mm), floor; saturates rather than wrapping for spans beyond i32.
    pub fn cell_x_mm(&self) -> i32 {
        crate::fixed::clamp_i32(crate::fixed::div_i64(
            self.x_max_mm as i64 - self.x_min_mm as i64,
            self.cols.max(2) as i64 - 1,
        ))
    }

    /// Cell height along y (mm), floor; saturates rather than wrapping for spans beyond i32.
    pub fn cell_y_mm(&self) -> i32 {
        crate::fixed::clamp_i32(crate::fixed::div_i64(
            self.y_max_mm as i64 - self.y_min_mm as i64,
            self.rows.max(2) as i64 - 1,
        ))
    }

    /// Exclusive upper x edge of the flyable area (mm): X_max plus one cell.
    pub fn x_end_mm(&self) -> i32 {
        self.x_max_mm.saturating_add(self.cell_x_mm())
    }

    /// Exclusive upper y edge of the flyable area (mm): Y_max plus one cell.
    pub fn y_end_mm(&self) -> i32 {
        self.y_max_mm.saturating_add(self.cell_y_mm())
    }

    /// True when (x, y) mm lies in the area: each axis from its low edge (inclusive) to its
    /// exclusive end. i64 so a caller's wider coordinate is never truncated into the area.
    pub fn contains_mm(&self, x_mm: i64, y_mm: i64) -> bool {
        (self.x_min_mm as i64..self.x_end_mm() as i64).contains(&x_mm)
            && (self.y_min_mm as i64..self.y_end_mm() as i64).contains(&y_mm)
    }

    /// Centre of cell (row, col) in mm.
    pub fn cell_centre_mm(&self, row: u16, col: u16) -> [i32; 2] {
        let cx = self.cell_x_mm();
        let cy = self.cell_y_mm();
        [
            self.x_min_mm
                .saturating_add(cx.saturating_mul(col as i32))
                .saturating_add(cx / 2),
            self.y_min_mm
                .saturating_add(cy.saturating_mul(row as i32))
                .saturating_add(cy / 2),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_paper_formula_by_hand() {
        // 64 cells of 8 m from 0: X_max = 504 m.
        let g = GridSpec::square_cells(0, 0, 64, 64, 8_000);
        assert_eq!(g.x_max_mm, 504_000);
        assert_eq!(g.col_of(0), 0);
        assert_eq!(g.col_of(7_999), 0);
        assert_eq!(g.col_of(8_000), 1);
        assert_eq!(g.col_of(503_999), 62);
        assert_eq!(g.col_of(504_000), 63);
        assert_eq!(g.col_of(511_999), 63);
        // Clip on both sides.
        assert_eq!(g.col_of(-1), 0);
        assert_eq!(g.col_of(i32::MIN), 0);
        assert_eq!(g.col_of(i32::MAX), 63);
        assert_eq!(g.x_end_mm(), 512_000);
    }

    #[test]
    fn floor_not_truncation_below_origin() {
        // Negative origin: −0.5 mm is in the cell left of 0, which clips to 0 only at the edge.
        let g = GridSpec::square_cells(-10_000, -10_000, 3, 3, 10_000);
        assert_eq!(g.col_of(-1), 0);
        assert_eq!(g.col_of(0), 1);
        assert_eq!(g.col_of(-10_001), 0);
    }

    #[test]
    fn non_square_grid_uses_each_axis_count() {
        let g = GridSpec::square_cells(0, 0, 4, 10, 1_000);
        assert_eq!(g.col_of(9_500), 9);
        assert_eq!(g.row_of(9_500), 3);
    }

    proptest::proptest! {
        #[test]
        fn index_always_in_range(c: i32, min in -1_000_000i32..1_000_000, span in 1i32..1_000_000, n in 0u16..2000) {
            let i = grid_index(c, min, min + span, n);
            proptest::prop_assert!(i < n.max(1));
        }
    }
}
