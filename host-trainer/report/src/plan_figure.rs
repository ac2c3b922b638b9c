//! `eval-plan` figures (PNG, no text: plotters is built without fonts; the legend is in
//! BENCHMARKS.md): trajectories of every method over the true map, and bars of distance and
//! −MinRSS per method.

use std::path::Path;

use plotters::prelude::*;

use crate::figure::map_panels;
use crate::stats::Interval;
use ckmfly_radio::map::RadioMap;

/// One colour per method, in the comparison's order (the last is the proposed method).
pub const METHOD_COLOURS: [RGBColor; 6] = [
    RGBColor(230, 60, 60),
    RGBColor(240, 150, 40),
    RGBColor(150, 90, 200),
    RGBColor(120, 120, 120),
    RGBColor(60, 170, 230),
    RGBColor(255, 255, 255),
];

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// Six panels (one per method): the true map (viridis, grey = no-fly), each UAV's flown path in
/// the method's colour, targets as black dots.
pub fn trajectories(
    path: &Path,
    truth: &RadioMap,
    paths: &[Vec<Vec<[f64; 2]>>],
    targets: &[[f64; 2]],
) -> anyhow::Result<()> {
    map_panels(path, truth, (2, 3), (1200, 820), |k, chart| {
        if let Some(uavs) = paths.get(k) {
            for uav in uavs {
                chart
                    .draw_series(LineSeries::new(
                        uav.iter().map(|p| (p[0], p[1])),
                        METHOD_COLOURS[k % METHOD_COLOURS.len()].stroke_width(2),
                    ))
                    .map_err(err)?;
            }
        }
        chart
            .draw_series(
                targets
                    .iter()
                    .map(|t| Circle::new((t[0], t[1]), 4, BLACK.filled())),
            )
            .map_err(err)?;
        Ok(())
    })
}

/// One bar of [`bars`]: a method's result on one map set.
#[derive(Debug, Clone, PartialEq)]
pub struct Bar<'a> {
    /// Map set the bar belongs to (one column of panels each).
    pub map_set: &'a str,
    /// Total distance (m).
    pub distance_m: Interval,
    /// Minimum RSS (dBm); drawn as −MinRSS.
    pub min_rss_dbm: Interval,
    /// Drawn opaque with a black outline (the proposed method).
    pub highlight: bool,
}

/// Two rows of bars per map set: mean distance (top) and mean −MinRSS (bottom), one bar per
/// method in its colour (methods in order within each set), with the 95 % interval as a black
/// line.
pub fn bars(path: &Path, rows: &[Bar<'_>]) -> anyhow::Result<()> {
    let mut sets: Vec<&str> = Vec::new();
    for r in rows {
        if !sets.contains(&r.map_set) {
            sets.push(r.map_set);
        }
    }
    if sets.is_empty() {
        return Ok(());
    }
    let root = BitMapBackend::new(path, (600 * sets.len() as u32, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let columns = root.split_evenly((2, sets.len()));
    for (s, set) in sets.iter().enumerate() {
        let mine: Vec<&Bar> = rows.iter().filter(|r| r.map_set == *set).collect();
        for (row, value) in [(0usize, 0usize), (1, 1)] {
            let get = |r: &Bar| {
                if value == 0 {
                    (r.distance_m.mean, r.distance_m.ci95)
                } else {
                    (-r.min_rss_dbm.mean, r.min_rss_dbm.ci95)
                }
            };
            let top = mine
                .iter()
                .map(|r| get(r).0 + get(r).1)
                .filter(|v| v.is_finite())
                .fold(1.0, f64::max)
                * 1.1;
            let area = &columns[row * sets.len() + s];
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .build_cartesian_2d(0.0..mine.len().max(1) as f64, 0.0..top)
                .map_err(err)?;
            for (k, r) in mine.iter().enumerate() {
                let (v, ci) = get(r);
                if !v.is_finite() {
                    continue;
                }
                let x = k as f64;
                chart
                    .draw_series([Rectangle::new(
                        [(x + 0.1, 0.0), (x + 0.9, v)],
                        METHOD_COLOURS[k % METHOD_COLOURS.len()]
                            .mix(if r.highlight { 1.0 } else { 0.9 })
                            .filled(),
                    )])
                    .map_err(err)?;
                if r.highlight {
                    chart
                        .draw_series([Rectangle::new(
                            [(x + 0.1, 0.0), (x + 0.9, v)],
                            BLACK.stroke_width(2),
                        )])
                        .map_err(err)?;
                }
                chart
                    .draw_series(LineSeries::new(
                        [(x + 0.5, v - ci), (x + 0.5, v + ci)],
                        BLACK.stroke_width(2),
                    ))
                    .map_err(err)?;
            }
        }
    }
    root.present()
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}
