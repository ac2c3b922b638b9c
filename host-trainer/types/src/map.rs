//! RSS maps on a grid: the true map a run is scored on, and every CKM the host builds (one type
//! from the radio model to the HIL, never copied between two shapes).

use std::path::Path;

use anyhow::{Context, bail};
use ckmfly_shared::grid::GridSpec;

/// Refuses an array that is not float32, naming the dtype found (shared with the host's loader).
pub fn require_f32(npy: &npyz::NpyFile<&[u8]>) -> anyhow::Result<()> {
    match npy.dtype() {
        npyz::DType::Plain(ty)
            if ty.type_char() == npyz::TypeChar::Float && ty.size_field() == 4 =>
        {
            Ok(())
        }
        other => bail!(
            "expected float32 values (dtype '<f4'), found dtype {}",
            other.descr()
        ),
    }
}

/// RSS in dBm on a grid, row-major (row = y); non-finite = no-fly / unknown.
#[derive(Debug, Clone, PartialEq)]
pub struct RadioMap {
    /// Grid the cells lie on (mm).
    pub grid: GridSpec,
    /// `rows · cols` RSS values (dBm).
    pub rss_dbm: Vec<f32>,
}

impl RadioMap {
    /// Cells that are free (finite RSS).
    pub fn free_mask(&self) -> Vec<bool> {
        self.rss_dbm.iter().map(|v| v.is_finite()).collect()
    }

    /// Rows.
    pub fn rows(&self) -> usize {
        self.grid.rows as usize
    }

    /// Columns.
    pub fn cols(&self) -> usize {
        self.grid.cols as usize
    }

    /// RSS at (row, col) (dBm), NaN outside the grid.
    pub fn at(&self, row: usize, col: usize) -> f32 {
        if row >= self.rows() || col >= self.cols() {
            return f32::NAN;
        }
        self.rss_dbm
            .get(row * self.cols() + col)
            .copied()
            .unwrap_or(f32::NAN)
    }

    /// RSS at (x, y) mm through g_x / g_y; `None` for no-fly / unknown cells.
    pub fn rss_at_mm(&self, x_mm: i32, y_mm: i32) -> Option<f32> {
        let index = self.grid.row_of(y_mm) as usize * self.grid.cols as usize
            + self.grid.col_of(x_mm) as usize;
        self.rss_dbm.get(index).copied().filter(|v| v.is_finite())
    }

    /// Loads a `(rows, cols)` float32 `.npy` (C order) onto `grid`.
    pub fn load_npy(path: &Path, grid: GridSpec) -> anyhow::Result<Self> {
        // The grid is known: a file much larger than it would be is refused before reading.
        let expected = grid.rows as u64 * grid.cols as u64 * 4 + 4096;
        let size = std::fs::metadata(path)
            .with_context(|| format!("reading truth map {}", path.display()))?
            .len();
        if size > expected {
            bail!(
                "truth map {} is {size} bytes, more than a {}×{} float32 grid ({expected})",
                path.display(),
                grid.rows,
                grid.cols
            );
        }
        let bytes =
            std::fs::read(path).with_context(|| format!("reading truth map {}", path.display()))?;
        Self::from_npy_bytes(&bytes, grid).with_context(|| format!("truth map {}", path.display()))
    }

    /// Parses `.npy` bytes (float32, 2-D, C order) onto `grid`.
    pub fn from_npy_bytes(bytes: &[u8], grid: GridSpec) -> anyhow::Result<Self> {
        let npy = npyz::NpyFile::new(bytes).context("not an .npy file")?;
        let shape = npy.shape().to_vec();
        if shape != [grid.rows as u64, grid.cols as u64] {
            bail!(
                "shape {:?} does not match the package grid {}×{}",
                shape,
                grid.rows,
                grid.cols
            );
        }
        if npy.order() != npyz::Order::C {
            bail!("Fortran-order arrays are not supported; save with C order");
        }
        require_f32(&npy)?;
        let rss_dbm: Vec<f32> = npy.into_vec().context("expected float32 values")?;
        if let Some(at) = rss_dbm.iter().position(|v| *v == f32::INFINITY) {
            bail!(
                "cell {at} (row-major) is +inf: no-fly cells are -inf or NaN; +inf is not an RSS"
            );
        }
        Ok(RadioMap { grid, rss_dbm })
    }
}
