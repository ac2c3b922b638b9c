//! Learning curves as PNG: the training cost (grey) and the validation cost (blue) against the
//! step. No text (plotters is built without a font backend); the numbers are in the JSON beside.

use std::path::Path;

use plotters::prelude::*;

/// Draws `(step, train, validation)` points into `path`.
pub fn draw_learning_curve(path: &Path, points: &[(f64, f64, f64)]) -> anyhow::Result<()> {
    if points.is_empty() {
        return Ok(());
    }
    let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let x_max = points.iter().map(|p| p.0).fold(1.0, f64::max);
    let values = points
        .iter()
        .flat_map(|p| [p.1, p.2])
        .filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let pad = ((hi - lo) * 0.05).max(1e-6);
    let mut chart = ChartBuilder::on(&root)
        .margin(20)
        .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let grey = RGBColor(160, 160, 160);
    chart
        .draw_series(LineSeries::new(
            points.iter().map(|p| (p.0, p.1)),
            grey.stroke_width(2),
        ))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    chart
        .draw_series(LineSeries::new(
            points.iter().map(|p| (p.0, p.2)),
            BLUE.stroke_width(3),
        ))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}
