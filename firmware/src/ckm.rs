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
    /// Wraps tiles that [`crate::parse`] validated.
    pub fn new(tiles: CkmTiles<'a>) -> Self {
        CkmMap { tiles }
    }

    /// The grid.
    pub fn grid(&self) -> &GridSpec {
        &self.tiles.grid
    }

    /// Raw code of cell (row, col); out-of-range indices read as no-fly.
    pub fn code(&self, row: u16, col: u16) -> u8 {
        let t = &self.tiles;
        if t.tile_rows == 0 || t.tile_cols == 0 {
            return NO_FLY_CODE;
        }
        let (row, col) = (row as usize, col as usize);
        let (tile_rows, tile_cols) = (t.tile_rows as usize, t.tile_cols as usize);
        let tiles_per_row = t.grid.cols as usize / tile_cols;
        let tile = (row / tile_rows) * tiles_per_row + col / tile_cols;
        let offset = tile * tile_rows * tile_cols + (row % tile_rows) * tile_cols + col % tile_cols;
        *t.cells.get(offset).unwrap_or(&NO_FLY_CODE)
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
}
