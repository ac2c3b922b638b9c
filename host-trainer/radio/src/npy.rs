//! Real RSS grids from `.npy` (float32 dBm; `-inf` / NaN = no ray path, treated as no-fly;
//! `+inf` is a broken file, refused).

use std::path::Path;

use anyhow::{Context, bail};
use ckmfly_shared::grid::GridSpec;
use npyz::WriterBuilder;

use crate::map::RadioMap;

/// Largest `.npy` read (bytes): a 4096 × 4096 float32 grid and its header.
pub const NPY_MAX_BYTES: u64 = 4096 * 4096 * 4 + 4096;

/// Checks the file's size before reading it, so a wrong path to a huge file is an error, not an
/// out-of-memory.
pub fn read_capped(path: &Path) -> anyhow::Result<Vec<u8>> {
    read_capped_at(path, NPY_MAX_BYTES)
}

fn read_capped_at(path: &Path, cap: u64) -> anyhow::Result<Vec<u8>> {
    let size = std::fs::metadata(path)
        .with_context(|| format!("reading {}", path.display()))?
        .len();
    if size > cap {
        bail!(
            "{} is {size} bytes; RSS grids are at most {cap} bytes (4096 × 4096 float32)",
            path.display()
        );
    }
    std::fs::read(path).with_context(|| format!("reading {}", path.display()))
}

/// Loads a `(rows, cols)` float32 C-order grid with square cells of `cell_m`; −∞ and NaN → NaN
/// (no-fly), +∞ refused.
pub fn load_rss_npy(path: &Path, cell_m: f64) -> anyhow::Result<RadioMap> {
    let bytes = read_capped(path)?;
    rss_from_npy_bytes(&bytes, cell_m).with_context(|| format!("in {}", path.display()))
}

/// Parses `.npy` bytes as [`load_rss_npy`] does.
pub fn rss_from_npy_bytes(bytes: &[u8], cell_m: f64) -> anyhow::Result<RadioMap> {
    let npy = npyz::NpyFile::new(bytes).context("not an .npy file")?;
    let shape = npy.shape().to_vec();
    let [rows, cols] = shape[..] else {
        bail!("expected a 2-D array, found shape {shape:?}")
    };
    if rows < 2 || cols < 2 || rows > u16::MAX as u64 || cols > u16::MAX as u64 {
        bail!("grid {rows}×{cols} out of range (2..=65535 per axis)");
    }
    if npy.order() != npyz::Order::C {
        bail!("Fortran-order arrays are not supported");
    }
    ckmfly_types::map::require_f32(&npy)?;
    let values: Vec<f32> = npy.into_vec().context("expected float32 values")?;
    if let Some(at) = values.iter().position(|v| *v == f32::INFINITY) {
        bail!(
            "cell (row {}, col {}) is +inf: no-fly cells are -inf or NaN; +inf is not an RSS",
            at as u64 / cols,
            at as u64 % cols
        );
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
pub fn save_rss_npy(path: &Path, map: &RadioMap) -> anyhow::Result<()> {
    crate::files::write_atomic(path, &rss_npy_bytes(map)?)
}

/// A map as float32 `.npy` bytes (rows × cols, NaN for no-fly).
pub fn rss_npy_bytes(map: &RadioMap) -> anyhow::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    {
        let mut writer = npyz::WriteOptions::<f32>::new()
            .default_dtype()
            .shape(&[map.grid.rows as u64, map.grid.cols as u64])
            .writer(&mut bytes)
            .begin_nd()
            .context("npy header")?;
        writer
            .extend(map.rss_dbm.iter().copied())
            .context("npy data")?;
        writer.finish().context("npy finish")?;
    }
    Ok(bytes)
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
        let err = format!(
            "{:#}",
            rss_from_npy_bytes(&npy_f32(2, 2, &[-70.0, -71.0, f32::INFINITY, -80.0]), 8.0)
                .unwrap_err()
        );
        assert!(err.contains("(row 1, col 0) is +inf"), "{err}");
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
        let err = format!("{:#}", rss_from_npy_bytes(&bytes, 8.0).unwrap_err());
        assert!(
            err.contains("expected float32") && err.contains("<f8"),
            "{err}"
        );
    }

    #[test]
    fn oversized_files_are_refused_before_reading() {
        let path = std::env::temp_dir().join(format!("ckmfly-npy-cap-{}.npy", std::process::id()));
        std::fs::write(&path, npy_f32(2, 2, &[0.0; 4])).unwrap();
        let err = format!("{:#}", read_capped_at(&path, 16).unwrap_err());
        assert!(
            err.contains("bytes; RSS grids are at most 16 bytes"),
            "{err}"
        );
        assert!(read_capped_at(&path, 1 << 20).is_ok());
        let _ = std::fs::remove_file(&path);
    }
}
