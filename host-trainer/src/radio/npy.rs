//! Real RSS grids from `.npy` (float32 dBm; `-inf` / NaN = no ray path, treated as no-fly).

use std::path::Path;

use anyhow::{Context, bail};
use ckmfly_shared::grid::GridSpec;
use npyz::WriterBuilder;

use crate::radio::map::RadioMap;

/// Loads a `(rows, cols)` float32 C-order grid with square cells of `cell_m`; non-finite → NaN.
pub fn load_rss_npy(path: &Path, cell_m: f64) -> anyhow::Result<RadioMap> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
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
    let values: Vec<f32> = npy.into_vec().context("expected float32 values")?;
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
    crate::export::files::write_atomic(path, &bytes)
}
