//! `ckmfly-fronts`'s own tests, one module per source file, against its public API (in this
//! binary rather than a unit-test binary of their own: BENCHMARKS.md, "Build times").

use ckmfly_radio::map::RadioMap;
use ckmfly_shared::grid::GridSpec;

/// A `rows × cols` map of square `cell_mm` cells holding `rss` (row-major, dBm).
fn map(rows: u16, cols: u16, cell_mm: i32, rss: Vec<f32>) -> RadioMap {
    RadioMap {
        grid: GridSpec::square_cells(0, 0, rows, cols, cell_mm),
        rss_dbm: rss,
    }
}

/// `fronts.rs`: the leg grid and its fronts.
mod legs;
mod mission;
mod p0;
mod promise;
