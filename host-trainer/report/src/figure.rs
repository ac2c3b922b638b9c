//! The CKM figure: (a) measurement points, (b) mask, (c) reconstruction, (d) ground truth,
//! (e) absolute error, (f) per-cell spread. PNG via plotters; NaN (no-fly / unknown) is grey.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use ckmfly_radio::map::RadioMap;

/// Viridis-like colour for t in [0, 1] (five stops, linear between them).
pub fn colour(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 5] = [
        (68, 1, 84),
        (59, 82, 139),
        (33, 145, 140),
        (94, 201, 98),
        (253, 231, 37),
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let (i, f) = ((t.floor() as usize).min(3), t - t.floor().min(3.0));
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * f) as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// One panel's data: values row-major (row 0 drawn at the bottom: y north), colour range.
pub struct Panel<'a> {
    /// Title.
    pub title: &'a str,
    /// Values (NaN = grey).
    pub values: &'a [f32],
    /// Value mapped to the lowest colour.
    pub lo: f32,
    /// Value mapped to the highest colour.
    pub hi: f32,
}

/// Draws panels in a 3 × 2 grid into `path` (PNG); returns one legend line per panel.
pub fn draw(
    path: &Path,
    rows: usize,
    cols: usize,
    panels: &[Panel<'_>],
) -> anyhow::Result<Vec<String>> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let root = BitMapBackend::new(path, (1200, 820)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let areas = root.split_evenly((2, 3));
    for (area, panel) in areas.iter().zip(panels) {
        // No text: plotters is built without a font backend (no system fonts needed); the
        // panel order is fixed (a–f, row by row) and the caller prints titles and ranges.
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .build_cartesian_2d(0..cols as i32, 0..rows as i32)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let span = (panel.hi - panel.lo).max(1e-6) as f64;
        chart
            .draw_series((0..rows * cols).map(|i| {
                let (r, c) = ((i / cols) as i32, (i % cols) as i32);
                let v = panel.values[i];
                let fill = if v.is_finite() {
                    colour((v - panel.lo) as f64 / span)
                } else {
                    RGBColor(150, 150, 150)
                };
                Rectangle::new([(c, r), (c + 1, r + 1)], fill.filled())
            }))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    root.present()
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    Ok(panels
        .iter()
        .map(|p| {
            format!(
                "{}: colour range [{:.1}, {:.1}], grey = no-fly / unknown",
                p.title, p.lo, p.hi
            )
        })
        .collect())
}

/// A chart over a map's area in metres.
pub type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The map as the panel's background (viridis over its own range, grey = no-fly).
pub fn background(chart: &mut Chart<'_, '_>, map: &RadioMap) -> anyhow::Result<()> {
    let (rows, cols) = (map.rows(), map.cols());
    let cell_m = map.grid.cell_x_mm() as f64 / 1000.0;
    let (lo, hi) = finite_range(&map.rss_dbm);
    let span = (hi - lo).max(1e-6) as f64;
    chart
        .draw_series((0..rows * cols).map(|i| {
            let (r, c) = ((i / cols) as f64, (i % cols) as f64);
            let v = map.rss_dbm[i];
            let fill = if v.is_finite() {
                colour((v - lo) as f64 / span)
            } else {
                RGBColor(150, 150, 150)
            };
            Rectangle::new(
                [
                    (c * cell_m, r * cell_m),
                    ((c + 1.0) * cell_m, (r + 1.0) * cell_m),
                ],
                fill.filled(),
            )
        }))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

/// Lowest and highest finite value.
pub fn finite_range(values: &[f32]) -> (f32, f32) {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        })
}

/// A `layout` (rows, columns) of `size_px` panels over `map`'s area in metres, each with the map
/// as its [`background`]; `each(k, chart)` draws panel k's content, row by row.
pub fn map_panels<'b>(
    path: &'b Path,
    map: &RadioMap,
    layout: (usize, usize),
    size_px: (u32, u32),
    mut each: impl FnMut(usize, &mut Chart<'_, 'b>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let size = (
        map.cols() as f64 * map.grid.cell_x_mm() as f64 / 1000.0,
        map.rows() as f64 * map.grid.cell_y_mm() as f64 / 1000.0,
    );
    let root = BitMapBackend::new(path, size_px).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    for (k, area) in root.split_evenly(layout).iter().enumerate() {
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .build_cartesian_2d(0.0..size.0, 0.0..size.1)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        background(&mut chart, map)?;
        each(k, &mut chart)?;
    }
    root.present()
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}
