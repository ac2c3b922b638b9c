//! Learning curves: the training cost (grey) and the validation cost (blue, where the trainer
//! has one) against the step, titled, with axes and a legend; the numbers are in the JSON
//! beside.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::render::{DrawError, Figure, err, label_font, render};

/// A learning curve's data.
pub struct LearningCurve<'a> {
    /// Title (what was trained).
    pub title: &'a str,
    /// What the x axis counts.
    pub x: &'a str,
    /// What the cost is, with its unit.
    pub cost: &'a str,
    /// `(step, train, validation)`.
    pub points: &'a [(f64, f64, f64)],
}

impl Figure for LearningCurve<'_> {
    fn size_px(&self) -> (u32, u32) {
        (800, 500)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let points = self.points;
        let x_max = points.iter().map(|p| p.0).fold(1.0, f64::max);
        let values = points
            .iter()
            .flat_map(|p| [p.1, p.2])
            .filter(|v| v.is_finite());
        let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        let pad = ((hi - lo) * 0.05).max(1e-6);
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, crate::render::title_font(18))
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(self.x)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_desc(self.cost)
            .label_style(label_font(12))
            .axis_desc_style(label_font(14))
            .draw()
            .map_err(err)?;
        let grey = RGBColor(160, 160, 160);
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.0, p.1)),
                grey.stroke_width(2),
            ))
            .map_err(err)?
            .label("training")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(2))
            });
        // A trainer without a validation pass (the CKM's) draws the training cost alone.
        if points.iter().any(|p| p.2.is_finite()) {
            chart
                .draw_series(LineSeries::new(
                    points
                        .iter()
                        .filter(|p| p.2.is_finite())
                        .map(|p| (p.0, p.2)),
                    BLUE.stroke_width(3),
                ))
                .map_err(err)?
                .label("validation")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(label_font(13))
            .draw()
            .map_err(err)?;
        Ok(())
    }
}

/// Draws `(x, train, validation)` points into `path` (PNG or SVG by extension) under `title`,
/// the axes named `x` and `cost`.
pub fn draw_learning_curve(
    path: &Path,
    title: &str,
    (x, cost): (&str, &str),
    points: &[(f64, f64, f64)],
) -> Result<(), DrawError> {
    if points.is_empty() {
        return Ok(());
    }
    render(
        path,
        &LearningCurve {
            title,
            x,
            cost,
            points,
        },
    )
}
