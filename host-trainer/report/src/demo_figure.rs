//! `ckmfly demo` figures (PNG, no text: plotters is built without fonts; the legend is in the
//! README): the CKM before and after the flight, the planned tours, the flown trajectories.

use std::path::Path;

use plotters::prelude::*;

use crate::figure::{Panel, draw, finite_range, map_panels};
use ckmfly_radio::map::RadioMap;

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// One colour per UAV.
const UAV_COLOURS: [RGBColor; 4] = [
    RGBColor(230, 60, 60),
    RGBColor(255, 255, 255),
    RGBColor(240, 150, 40),
    RGBColor(60, 170, 230),
];

/// CKM panels, row by row: (a) true map, (b) observed cells before the flight, (c) completed
/// mean before, (d) |mean − truth| before (0–15 dB), (e) observed cells after folding in the
/// flight's RSS logs, (f) |mean − truth| after. RSS panels share the truth's colour range.
pub fn ckm_panels(
    path: &Path,
    truth: &RadioMap,
    [observed_before, mean_before, observed_after, mean_after]: [&RadioMap; 4],
) -> anyhow::Result<()> {
    let (lo, hi) = finite_range(&truth.rss_dbm);
    let error = |m: &RadioMap| -> Vec<f32> {
        m.rss_dbm
            .iter()
            .zip(&truth.rss_dbm)
            .map(|(a, t)| (a - t).abs())
            .collect()
    };
    let (e_before, e_after) = (error(mean_before), error(mean_after));
    let rss = |title, values| Panel {
        title,
        values,
        lo,
        hi,
    };
    let err_panel = |title, values| Panel {
        title,
        values,
        lo: 0.0,
        hi: 15.0,
    };
    draw(
        path,
        truth.rows(),
        truth.cols(),
        &[
            rss("truth", &truth.rss_dbm),
            rss("observed before", &observed_before.rss_dbm),
            rss("mean before", &mean_before.rss_dbm),
            err_panel("error before", &e_before),
            rss("observed after", &observed_after.rss_dbm),
            err_panel("error after", &e_after),
        ],
    )?;
    Ok(())
}

/// One UAV's planned route as drawn: depot, waypoints in order and which of them are targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawnRoute<'a> {
    /// Depot (m).
    pub depot_m: [f64; 2],
    /// Waypoints in visiting order, via-points included (m).
    pub waypoints_m: &'a [[f64; 2]],
    /// Which waypoints are inspection targets (same length).
    pub is_target: &'a [bool],
}

/// One panel per plan over the planning map (the lower bound): each UAV's route (depot,
/// targets and via-points) in its colour, its targets as dots of that colour, depots as
/// black squares.
pub fn tours(
    path: &Path,
    map: &RadioMap,
    plans: &[Vec<DrawnRoute<'_>>],
    targets: &[[f64; 2]],
) -> anyhow::Result<()> {
    map_panels(
        path,
        map,
        (1, plans.len()),
        (420 * plans.len() as u32, 420),
        |k, chart| {
            for (u, route) in plans[k].iter().enumerate() {
                let c = UAV_COLOURS[u % UAV_COLOURS.len()];
                let mut line = vec![route.depot_m];
                line.extend(route.waypoints_m.iter().copied());
                let targets_m = route
                    .waypoints_m
                    .iter()
                    .zip(route.is_target)
                    .filter(|(_, t)| **t)
                    .map(|(w, _)| *w);
                line.push(route.depot_m);
                chart
                    .draw_series(LineSeries::new(
                        line.iter().map(|p| (p[0], p[1])),
                        c.stroke_width(2),
                    ))
                    .map_err(err)?;
                chart
                    .draw_series(targets_m.map(|t| Circle::new((t[0], t[1]), 5, c.filled())))
                    .map_err(err)?;
                let d = route.depot_m;
                chart
                    .draw_series([Rectangle::new(
                        [(d[0] - 6.0, d[1] - 6.0), (d[0] + 6.0, d[1] + 6.0)],
                        BLACK.filled(),
                    )])
                    .map_err(err)?;
            }
            chart
                .draw_series(
                    targets
                        .iter()
                        .map(|t| Circle::new((t[0], t[1]), 5, BLACK.stroke_width(1))),
                )
                .map_err(err)?;
            Ok(())
        },
    )
}

/// One panel per flight over the true map: each UAV's true trajectory in its colour, targets
/// as black dots.
pub fn flown(
    path: &Path,
    truth: &RadioMap,
    flights: &[&Vec<Vec<[f64; 2]>>],
    targets: &[[f64; 2]],
) -> anyhow::Result<()> {
    map_panels(
        path,
        truth,
        (1, flights.len()),
        (420 * flights.len() as u32, 420),
        |k, chart| {
            for (u, trajectory) in flights[k].iter().enumerate() {
                chart
                    .draw_series(LineSeries::new(
                        trajectory.iter().map(|p| (p[0], p[1])),
                        UAV_COLOURS[u % UAV_COLOURS.len()].stroke_width(2),
                    ))
                    .map_err(err)?;
            }
            chart
                .draw_series(
                    targets
                        .iter()
                        .map(|t| Circle::new((t[0], t[1]), 4, BLACK.filled())),
                )
                .map_err(err)?;
            Ok(())
        },
    )
}
