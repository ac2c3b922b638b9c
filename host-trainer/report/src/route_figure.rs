//! `eval-route`'s mission figure: the CKM as a grey heatmap, each UAV's flown tour in its colour,
//! its targets as dots and its depot as a square.

use std::path::Path;

use ckmfly_radio::map::RadioMap;
use plotters::prelude::*;

/// One UAV's tour as drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnTour {
    /// Depot (m).
    pub depot_m: [f64; 2],
    /// The flown line from the depot back to it, via-points included (m).
    pub line_m: Vec<[f64; 2]>,
    /// Its targets (m).
    pub targets_m: Vec<[f64; 2]>,
}

/// Draws `tours` over `map` into the PNG `path` (800 × 800).
pub fn mission(path: &Path, map: &RadioMap, tours: &[DrawnTour]) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let (rows, cols) = (map.rows(), map.cols());
    let cell = map.grid.cell_x_mm() as f64 / 1000.0;
    let root = BitMapBackend::new(path, (800, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .margin(10)
        .build_cartesian_2d(0.0..cols as f64 * cell, 0.0..rows as f64 * cell)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let finite: Vec<f32> = map
        .rss_dbm
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let lo = finite.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = finite.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    chart
        .draw_series((0..rows * cols).map(|i| {
            let (r, c) = ((i / cols) as f64, (i % cols) as f64);
            let v = map.rss_dbm[i];
            let colour = if v.is_finite() {
                let t = ((v - lo) / (hi - lo).max(1e-6)) as f64;
                let g = (60.0 + 180.0 * t) as u8;
                RGBColor(g, g, g)
            } else {
                RGBColor(30, 30, 30)
            };
            Rectangle::new(
                [(c * cell, r * cell), ((c + 1.0) * cell, (r + 1.0) * cell)],
                colour.filled(),
            )
        }))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let colours = [
        RGBColor(230, 60, 40),
        RGBColor(40, 120, 230),
        RGBColor(40, 180, 70),
    ];
    for (uav, colour) in tours.iter().zip(colours.iter().cycle()) {
        let line: Vec<(f64, f64)> = uav.line_m.iter().map(|p| (p[0], p[1])).collect();
        chart
            .draw_series(LineSeries::new(line, colour.stroke_width(3)))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        chart
            .draw_series(
                uav.targets_m
                    .iter()
                    .map(|p| Circle::new((p[0], p[1]), 6, colour.filled())),
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let d = uav.depot_m;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(d[0] - 8.0, d[1] - 8.0), (d[0] + 8.0, d[1] + 8.0)],
                colour.filled(),
            )))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}
