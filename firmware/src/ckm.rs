//! Onboard CKM lookup on the quantised tiles.

use ckmfly_shared::fixed::{Q12_ONE, div_i64};
use ckmfly_shared::grid::GridSpec;
use ckmfly_shared::observation::QualityMap;
use ckmfly_shared::schema::{CkmTiles, NO_FLY_CODE};

/// What the CKM says about a cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    /// No-fly (building above altitude) or unknown.
    NoFly,
    /// Received signal strength in centi-dBm.
    RssCdb(i32),
}

/// View over validated CKM tiles (borrowed from the package).
#[derive(Debug, Clone, Copy)]
pub struct CkmMap<'a> {
    tiles: CkmTiles<'a>,
}

impl<'a> CkmMap<'a> {
    /// Wraps tiles that [`crate::parse`] validated (only the parser holds such tiles).
    pub(crate) fn new(tiles: CkmTiles<'a>) -> Self {
        CkmMap { tiles }
    }

    /// The grid.
    pub fn grid(&self) -> &GridSpec {
        &self.tiles.grid
    }

    /// Raw code of cell (row, col); out-of-range indices read as no-fly.
    pub fn code(&self, row: u16, col: u16) -> u8 {
        self.tiles
            .cell_offset(row as usize, col as usize)
            .and_then(|at| self.tiles.cells.get(at).copied())
            .unwrap_or(NO_FLY_CODE)
    }

    /// The cell under (x, y) mm, by g_x / g_y (clipped to the grid).
    pub fn cell_at(&self, x_mm: i32, y_mm: i32) -> Cell {
        let g = &self.tiles.grid;
        match self.code(g.row_of(y_mm), g.col_of(x_mm)) {
            NO_FLY_CODE => Cell::NoFly,
            code => Cell::RssCdb(
                self.tiles
                    .dbm_offset_cdb
                    .saturating_add(code as i32 * self.tiles.dbm_step_cdb as i32),
            ),
        }
    }
}

/// Most cells [`CkmMap::segment_blocked`] walks exactly; longer segments are sampled.
pub const SEGMENT_CELLS_MAX: u32 = 64;

impl CkmMap<'_> {
    /// True when the segment from `from_mm` to `to_mm` touches a no-fly cell: every cell the
    /// segment passes through is checked (an integer grid walk, Amanatides–Woo, both cells at an
    /// exact corner), so a path that clips the corner of a building is caught, which point
    /// samples along the segment can miss. Parts outside the grid are the geofence's business
    /// and are not checked. Segments crossing more than [`SEGMENT_CELLS_MAX`] cells are checked
    /// at that many evenly spaced points instead (bounded work per tick).
    pub fn segment_blocked(&self, from_mm: [i32; 2], to_mm: [i32; 2]) -> bool {
        let g = self.tiles.grid;
        let (cx, cy) = (g.cell_x_mm().max(1) as i64, g.cell_y_mm().max(1) as i64);
        let (x0, y0) = (from_mm[0] as i64, from_mm[1] as i64);
        let (dx, dy) = (to_mm[0] as i64 - x0, to_mm[1] as i64 - y0);
        // Unclipped cell indices (floor division), so cells beyond the grid are recognised.
        // Floor division with the 32-bit SDIV when the operands fit (one instruction on the
        // M4 instead of a 64-bit libcall); checked, so no panic path reaches the flight image.
        let cell = |c: i64, min: i32, size: i64| {
            let offset = c - min as i64;
            match (i32::try_from(offset), i32::try_from(size)) {
                (Ok(n), Ok(d)) => n.checked_div_euclid(d).unwrap_or(0) as i64,
                _ => offset.checked_div_euclid(size).unwrap_or(0),
            }
        };
        let (mut col, mut row) = (cell(x0, g.x_min_mm, cx), cell(y0, g.y_min_mm, cy));
        let (end_col, end_row) = (cell(x0 + dx, g.x_min_mm, cx), cell(y0 + dy, g.y_min_mm, cy));
        let in_grid = |row: i64, col: i64| {
            (0..g.rows as i64).contains(&row) && (0..g.cols as i64).contains(&col)
        };
        let no_fly = |row: i64, col: i64| {
            in_grid(row, col) && self.code(row as u16, col as u16) == NO_FLY_CODE
        };
        let crossings = (end_col - col).abs() + (end_row - row).abs();
        if crossings > SEGMENT_CELLS_MAX as i64 {
            let n = SEGMENT_CELLS_MAX as i64;
            return (0..=n).any(|k| {
                let x = x0 + div_i64(dx * k, n);
                let y = y0 + div_i64(dy * k, n);
                no_fly(cell(x, g.x_min_mm, cx), cell(y, g.y_min_mm, cy))
            });
        }
        let (step_x, step_y) = (dx.signum(), dy.signum());
        let (adx, ady) = (dx.abs(), dy.abs());
        for _ in 0..=crossings {
            if no_fly(row, col) {
                return true;
            }
            if col == end_col && row == end_row {
                break;
            }
            // Distance from the start to the next x and y cell boundaries along each axis;
            // the nearer one in segment parameter (dist / |d|, compared cross-multiplied, both
            // factors < 2^33) is crossed first.
            let boundary_x = g.x_min_mm as i64 + (col + i64::from(step_x > 0)) * cx;
            let boundary_y = g.y_min_mm as i64 + (row + i64::from(step_y > 0)) * cy;
            let tx = (boundary_x - x0).abs() * ady;
            let ty = (boundary_y - y0).abs() * adx;
            match (step_x, step_y) {
                (0, _) => row += step_y,
                (_, 0) => col += step_x,
                _ if tx < ty => col += step_x,
                _ if ty < tx => row += step_y,
                _ => {
                    // Through a corner exactly: both side cells count.
                    if no_fly(row, col + step_x) || no_fly(row + step_y, col) {
                        return true;
                    }
                    col += step_x;
                    row += step_y;
                }
            }
        }
        false
    }
}

impl QualityMap for CkmMap<'_> {
    fn grid(&self) -> GridSpec {
        self.tiles.grid
    }

    fn quality_q12(&self, x_mm: i32, y_mm: i32) -> i16 {
        match self.cell_at(x_mm, y_mm) {
            Cell::NoFly => 0,
            Cell::RssCdb(rss) => {
                let floor = self.tiles.quality_floor_cdb as i64;
                let span = (self.tiles.quality_ceil_cdb as i64 - floor).max(1);
                div_i64((rss as i64 - floor) * Q12_ONE as i64, span).clamp(0, Q12_ONE as i64) as i16
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_major_layout_and_no_fly() {
        // 4 × 4 grid, 2 × 2 tiles: tile 0 = cells (0..2, 0..2), tile 1 = (0..2, 2..4), ...
        let mut cells = [0u8; 16];
        for (i, c) in cells.iter_mut().enumerate() {
            *c = i as u8;
        }
        cells[7] = NO_FLY_CODE; // tile 1, local (1, 1) = cell (row 1, col 3)
        let tiles = CkmTiles {
            grid: GridSpec::square_cells(0, 0, 4, 4, 1_000),
            tile_rows: 2,
            tile_cols: 2,
            dbm_offset_cdb: -12_000,
            dbm_step_cdb: 50,
            quality_floor_cdb: -12_000,
            quality_ceil_cdb: -11_000,
            cells: &cells,
        };
        let map = CkmMap::new(tiles);
        assert_eq!(map.code(0, 0), 0);
        assert_eq!(map.code(0, 1), 1);
        assert_eq!(map.code(1, 0), 2);
        assert_eq!(map.code(0, 2), 4);
        assert_eq!(map.code(2, 0), 8);
        assert_eq!(map.code(3, 3), 15);
        assert_eq!(map.cell_at(3_500, 1_500), Cell::NoFly);
        // Cell (row 2, col 1) = tile 2 local (0, 1) = code 9 → −120 + 9 · 0.5 dBm.
        assert_eq!(map.cell_at(1_200, 2_900), Cell::RssCdb(-12_000 + 9 * 50));
        assert_eq!(map.quality_q12(1_200, 2_900), (450 * 4096 / 1000) as i16);
        assert_eq!(map.quality_q12(3_500, 1_500), 0);
        // Clipped outside the grid, as eq. 2 does.
        assert_eq!(map.code(9, 9), NO_FLY_CODE);
        assert_eq!(map.cell_at(-50_000, -50_000), Cell::RssCdb(-12_000));
    }

    /// 16 × 16 cells of 1 m with a pseudo-random scatter of no-fly cells.
    fn scattered() -> std::vec::Vec<u8> {
        let mut state = 7u32;
        (0..256)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                if state >> 28 == 0 { NO_FLY_CODE } else { 10 }
            })
            .collect()
    }

    fn scattered_map(cells: &[u8]) -> CkmMap<'_> {
        CkmMap::new(CkmTiles {
            grid: GridSpec::square_cells(0, 0, 16, 16, 1_000),
            tile_rows: 16,
            tile_cols: 16,
            dbm_offset_cdb: -12_000,
            dbm_step_cdb: 50,
            quality_floor_cdb: -12_000,
            quality_ceil_cdb: -11_000,
            cells,
        })
    }

    #[test]
    fn segment_walk_catches_a_clipped_corner() {
        let mut cells = [10u8; 256];
        cells[5 * 16 + 5] = NO_FLY_CODE; // cell (row 5, col 5) = [5, 6) m × [5, 6) m
        let map = scattered_map(&cells);
        // Clips the corner (5 m, 6 m) by 0.1 m: samples 1 m apart would miss it.
        assert!(map.segment_blocked([4_000, 6_950], [5_100, 5_850]));
        // Passes just beside the corner.
        assert!(!map.segment_blocked([3_900, 7_000], [4_950, 5_950]));
        // Exactly through the corner point (5, 5): both diagonal neighbours count.
        assert!(map.segment_blocked([4_000, 4_000], [5_000, 5_000]));
        assert!(!map.segment_blocked([0, 0], [0, 0]));
        // Beyond the grid is the fence's business.
        assert!(!map.segment_blocked([-5_000, -5_000], [-1_000, -9_000]));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(3000))]
        /// The walk sees every cell a dense sampling of the segment sees. Samples are rounded
        /// to whole mm, so only those ≥ 2 mm inside a cell count (a sample rounded across a
        /// boundary the segment itself never crosses is not a miss).
        #[test]
        fn segment_walk_covers_dense_samples(x0 in -2_000i32..18_000, y0 in -2_000i32..18_000, x1 in -2_000i32..18_000, y1 in -2_000i32..18_000) {
            let cells = scattered();
            let map = scattered_map(&cells);
            let inside = |c: i64| (0..16_000).contains(&c) && (2..=998).contains(&(c % 1_000));
            let sampled = (0..=2_000i64).any(|k| {
                let x = x0 as i64 + (x1 as i64 - x0 as i64) * k / 2_000;
                let y = y0 as i64 + (y1 as i64 - y0 as i64) * k / 2_000;
                inside(x) && inside(y)
                    && map.code((y / 1_000) as u16, (x / 1_000) as u16) == NO_FLY_CODE
            });
            if sampled {
                proptest::prop_assert!(map.segment_blocked([x0, y0], [x1, y1]));
            }
        }
    }
}
