//! RSS maps on a grid: the true map a run is scored on, and every CKM the host builds (one type
//! from the radio model to the HIL, never copied between two shapes).

use std::path::{Path, PathBuf};

use ckmfly_shared::grid::GridSpec;

/// Why a map file or `.npy` bytes were refused.
#[derive(Debug, thiserror::Error)]
pub enum MapFileError {
    /// The file could not be read.
    #[error("reading truth map {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file is larger than any `.npy` of the grid could be.
    #[error(
        "truth map {path} is {size} bytes, more than a {rows}×{cols} float32 grid ({expected})"
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size (bytes).
        size: u64,
        /// The grid's rows and columns.
        rows: u16,
        /// Columns.
        cols: u16,
        /// The largest size the grid allows (bytes).
        expected: u64,
    },
    /// A readable file whose contents were refused.
    #[error("truth map {path}: {problem}")]
    Contents {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        problem: NpyProblem,
    },
}

/// What is wrong with `.npy` bytes as a map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NpyProblem {
    /// Not an `.npy` file at all.
    #[error("not an .npy file ({0})")]
    NotNpy(String),
    /// Another shape than the grid's.
    #[error("shape {shape:?} does not match the package grid {rows}×{cols}")]
    Shape {
        /// The array's shape.
        shape: Vec<u64>,
        /// The grid's rows.
        rows: u16,
        /// The grid's columns.
        cols: u16,
    },
    /// Not a 2-D grid of 2 to 65535 cells per axis.
    #[error("expected a 2-D grid of 2..=65535 cells per axis, found shape {shape:?}")]
    NotAGrid {
        /// The array's shape.
        shape: Vec<u64>,
    },
    /// Fortran order.
    #[error("Fortran-order arrays are not supported; save with C order")]
    FortranOrder,
    /// Not float32.
    #[error("expected float32 values (dtype '<f4'), found dtype {0}")]
    DType(String),
    /// Values that could not be decoded.
    #[error("expected float32 values ({0})")]
    Values(String),
    /// A +∞ cell.
    #[error("cell {0} (row-major) is +inf: no-fly cells are -inf or NaN; +inf is not an RSS")]
    PlusInfinity(usize),
}

/// Refuses an array that is not float32, naming the dtype found (shared with the host's loader).
pub fn require_f32(npy: &npyz::NpyFile<&[u8]>) -> Result<(), NpyProblem> {
    match npy.dtype() {
        npyz::DType::Plain(ty)
            if ty.type_char() == npyz::TypeChar::Float && ty.size_field() == 4 =>
        {
            Ok(())
        }
        other => Err(NpyProblem::DType(other.descr())),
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
    pub fn load_npy(path: &Path, grid: GridSpec) -> Result<Self, MapFileError> {
        let read = |source| MapFileError::Read {
            path: path.to_path_buf(),
            source,
        };
        // The grid is known: a file much larger than it would be is refused before reading.
        let expected = grid.rows as u64 * grid.cols as u64 * 4 + 4096;
        let size = std::fs::metadata(path).map_err(read)?.len();
        if size > expected {
            return Err(MapFileError::TooLarge {
                path: path.to_path_buf(),
                size,
                rows: grid.rows,
                cols: grid.cols,
                expected,
            });
        }
        let bytes = std::fs::read(path).map_err(read)?;
        Self::from_npy_bytes(&bytes, grid).map_err(|problem| MapFileError::Contents {
            path: path.to_path_buf(),
            problem,
        })
    }

    /// Parses `.npy` bytes (float32, 2-D, C order) onto `grid`.
    pub fn from_npy_bytes(bytes: &[u8], grid: GridSpec) -> Result<Self, NpyProblem> {
        let npy = npyz::NpyFile::new(bytes).map_err(|e| NpyProblem::NotNpy(e.to_string()))?;
        let shape = npy.shape().to_vec();
        if shape != [grid.rows as u64, grid.cols as u64] {
            return Err(NpyProblem::Shape {
                shape,
                rows: grid.rows,
                cols: grid.cols,
            });
        }
        if npy.order() != npyz::Order::C {
            return Err(NpyProblem::FortranOrder);
        }
        require_f32(&npy)?;
        let rss_dbm: Vec<f32> = npy
            .into_vec()
            .map_err(|e| NpyProblem::Values(e.to_string()))?;
        if let Some(at) = rss_dbm.iter().position(|v| *v == f32::INFINITY) {
            return Err(NpyProblem::PlusInfinity(at));
        }
        Ok(RadioMap { grid, rss_dbm })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A minimal version-1 `.npy` of `descr` and `shape`, C order, followed by `data`.
    fn npy(descr: &str, fortran: bool, shape: (usize, usize), data: &[u8]) -> Vec<u8> {
        let mut header = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': ({}, {}), }}",
            if fortran { "True" } else { "False" },
            shape.0,
            shape.1
        );
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend((header.len() as u16).to_le_bytes());
        bytes.extend(header.as_bytes());
        bytes.extend(data);
        bytes
    }

    fn f32s(values: &[f32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    #[test]
    fn each_refusal_is_its_own_variant() {
        let grid = GridSpec::square_cells(0, 0, 1, 2, 8_000);
        let good = npy("<f4", false, (1, 2), &f32s(&[-70.0, f32::NAN]));
        let map = RadioMap::from_npy_bytes(&good, grid).unwrap();
        assert_eq!(map.rss_dbm[0], -70.0);
        assert!(map.rss_dbm[1].is_nan());
        let problem = |bytes: &[u8]| RadioMap::from_npy_bytes(bytes, grid).unwrap_err();
        assert!(matches!(problem(b"not numpy"), NpyProblem::NotNpy(_)));
        assert_eq!(
            problem(&npy("<f4", false, (2, 1), &f32s(&[0.0, 0.0]))),
            NpyProblem::Shape {
                shape: vec![2, 1],
                rows: 1,
                cols: 2
            }
        );
        assert_eq!(
            problem(&npy("<f4", true, (1, 2), &f32s(&[0.0, 0.0]))),
            NpyProblem::FortranOrder
        );
        assert_eq!(
            problem(&npy("<f8", false, (1, 2), &[0; 16])),
            NpyProblem::DType("'<f8'".into())
        );
        assert_eq!(
            problem(&npy("<f4", false, (1, 2), &f32s(&[0.0, f32::INFINITY]))),
            NpyProblem::PlusInfinity(1)
        );
        // A file: missing, too large for the grid, or with refused contents, each by name.
        let dir = std::env::temp_dir().join(format!("ckmfly-types-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let missing = dir.join("missing.npy");
        assert!(matches!(
            RadioMap::load_npy(&missing, grid),
            Err(MapFileError::Read { path, .. }) if path == missing
        ));
        let large = dir.join("large.npy");
        std::fs::write(&large, vec![0u8; 5_000]).unwrap();
        assert!(matches!(
            RadioMap::load_npy(&large, grid),
            Err(MapFileError::TooLarge { size: 5_000, .. })
        ));
        let infinite = dir.join("inf.npy");
        std::fs::write(
            &infinite,
            npy("<f4", false, (1, 2), &f32s(&[f32::INFINITY, 0.0])),
        )
        .unwrap();
        let err = RadioMap::load_npy(&infinite, grid).unwrap_err();
        assert!(matches!(
            &err,
            MapFileError::Contents {
                problem: NpyProblem::PlusInfinity(0),
                ..
            }
        ));
        assert!(err.to_string().contains("inf.npy"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
