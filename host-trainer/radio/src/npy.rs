//! Real RSS grids from `.npy` (float32 dBm; `-inf` / NaN = no ray path, treated as no-fly;
//! `+inf` is a broken file, refused).

use std::path::Path;

use ckmfly_shared::grid::GridSpec;
use ckmfly_types::file::{FileAction, FileError, FileResult};
use ckmfly_types::map::NpyProblem;
use npyz::WriterBuilder;

use crate::map::RadioMap;

/// Largest `.npy` read (bytes): a 4096 × 4096 float32 grid and its header.
pub const NPY_MAX_BYTES: u64 = 4096 * 4096 * 4 + 4096;

/// Why an RSS grid file was refused.
#[derive(Debug, thiserror::Error)]
pub enum NpyError {
    /// The file could not be read.
    #[error(transparent)]
    File(#[from] FileError),
    /// Larger than any grid this reads.
    #[error("{path} is {size} bytes; RSS grids are at most {cap} bytes (4096 × 4096 float32)")]
    TooLarge {
        /// The file.
        path: std::path::PathBuf,
        /// Its size (bytes).
        size: u64,
        /// The most read (bytes).
        cap: u64,
    },
    /// Read, but not an RSS grid.
    #[error("{path}: {problem}")]
    Contents {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        problem: NpyProblem,
    },
}

/// Checks the file's size before reading it, so a wrong path to a huge file is an error, not an
/// out-of-memory.
pub fn read_capped(path: &Path) -> Result<Vec<u8>, NpyError> {
    read_capped_at(path, NPY_MAX_BYTES)
}

fn read_capped_at(path: &Path, cap: u64) -> Result<Vec<u8>, NpyError> {
    let size = std::fs::metadata(path)
        .file(FileAction::Reading, path)?
        .len();
    if size > cap {
        return Err(NpyError::TooLarge {
            path: path.to_path_buf(),
            size,
            cap,
        });
    }
    Ok(ckmfly_types::file::read(path)?)
}

/// Loads a `(rows, cols)` float32 C-order grid with square cells of `cell_m`; −∞ and NaN → NaN
/// (no-fly), +∞ refused.
pub fn load_rss_npy(path: &Path, cell_m: f64) -> Result<RadioMap, NpyError> {
    let bytes = read_capped(path)?;
    rss_from_npy_bytes(&bytes, cell_m).map_err(|problem| NpyError::Contents {
        path: path.to_path_buf(),
        problem,
    })
}

/// Parses `.npy` bytes as [`load_rss_npy`] does.
pub fn rss_from_npy_bytes(bytes: &[u8], cell_m: f64) -> Result<RadioMap, NpyProblem> {
    let npy = npyz::NpyFile::new(bytes).map_err(|e| NpyProblem::NotNpy(e.to_string()))?;
    let shape = npy.shape().to_vec();
    let in_range = |n: u64| (2..=u16::MAX as u64).contains(&n);
    let [rows, cols] = shape[..] else {
        return Err(NpyProblem::NotAGrid { shape });
    };
    if !in_range(rows) || !in_range(cols) {
        return Err(NpyProblem::NotAGrid { shape });
    }
    if npy.order() != npyz::Order::C {
        return Err(NpyProblem::FortranOrder);
    }
    ckmfly_types::map::require_f32(&npy)?;
    let values: Vec<f32> = npy
        .into_vec()
        .map_err(|e| NpyProblem::Values(e.to_string()))?;
    if let Some(at) = values.iter().position(|v| *v == f32::INFINITY) {
        return Err(NpyProblem::PlusInfinity(at));
    }
    let rss_dbm = values
        .into_iter()
        .map(|v| if v.is_finite() { v } else { f32::NAN })
        .collect();
    Ok(RadioMap {
        grid: GridSpec::square_cells(
            0,
            0,
            rows as u16,
            cols as u16,
            (cell_m * 1000.0).round() as i32,
        ),
        rss_dbm,
    })
}

/// Writes a map as float32 `.npy` (NaN for no-fly), atomically (temp file, then rename).
pub fn save_rss_npy(path: &Path, map: &RadioMap) -> Result<(), FileError> {
    crate::files::write_atomic(path, &rss_npy_bytes(map))
}

/// A map as float32 `.npy` bytes (rows × cols, NaN for no-fly).
pub fn rss_npy_bytes(map: &RadioMap) -> Vec<u8> {
    // npyz's writer fails only when its sink does; a Vec never does.
    const INFALLIBLE: &str = "writing .npy into memory cannot fail";
    let mut bytes = Vec::new();
    let mut writer = npyz::WriteOptions::<f32>::new()
        .default_dtype()
        .shape(&[map.grid.rows as u64, map.grid.cols as u64])
        .writer(&mut bytes)
        .begin_nd()
        .expect(INFALLIBLE);
    writer
        .extend(map.rss_dbm.iter().copied())
        .expect(INFALLIBLE);
    writer.finish().expect(INFALLIBLE);
    bytes
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy_f32(rows: u64, cols: u64, values: &[f32]) -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut writer = npyz::WriteOptions::<f32>::new()
            .default_dtype()
            .shape(&[rows, cols])
            .writer(&mut bytes)
            .begin_nd()
            .unwrap();
        writer.extend(values.iter().copied()).unwrap();
        writer.finish().unwrap();
        bytes
    }

    #[test]
    fn plus_infinity_is_an_error_and_minus_infinity_no_fly() {
        let ok = rss_from_npy_bytes(
            &npy_f32(2, 2, &[-70.0, f32::NEG_INFINITY, f32::NAN, -80.0]),
            8.0,
        )
        .unwrap();
        assert!(ok.rss_dbm[1].is_nan() && ok.rss_dbm[2].is_nan());
        let err = rss_from_npy_bytes(&npy_f32(2, 2, &[-70.0, -71.0, f32::INFINITY, -80.0]), 8.0)
            .unwrap_err();
        assert_eq!(err, NpyProblem::PlusInfinity(2));
    }

    #[test]
    fn wrong_dtype_names_the_dtype() {
        let mut bytes = Vec::new();
        let mut writer = npyz::WriteOptions::<f64>::new()
            .default_dtype()
            .shape(&[2, 2])
            .writer(&mut bytes)
            .begin_nd()
            .unwrap();
        writer.extend([1.0f64, 2.0, 3.0, 4.0]).unwrap();
        writer.finish().unwrap();
        let err = rss_from_npy_bytes(&bytes, 8.0).unwrap_err();
        assert_eq!(err, NpyProblem::DType("'<f8'".into()));
        let one_row = npy_f32(1, 4, &[0.0; 4]);
        assert_eq!(
            rss_from_npy_bytes(&one_row, 8.0).unwrap_err(),
            NpyProblem::NotAGrid { shape: vec![1, 4] }
        );
    }

    #[test]
    fn oversized_files_are_refused_before_reading() {
        let path = std::env::temp_dir().join(format!("ckmfly-npy-cap-{}.npy", std::process::id()));
        std::fs::write(&path, npy_f32(2, 2, &[0.0; 4])).unwrap();
        let err = read_capped_at(&path, 16).unwrap_err();
        assert!(matches!(err, NpyError::TooLarge { cap: 16, .. }), "{err}");
        let missing = path.with_extension("missing");
        assert!(matches!(read_capped_at(&missing, 16), Err(NpyError::File(e)) if e.is_not_found()));
        assert!(read_capped_at(&path, 1 << 20).is_ok());
        let _ = std::fs::remove_file(&path);
    }
}
