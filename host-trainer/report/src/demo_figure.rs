//! `ckmfly demo` figures: the CKM before and after the flight, the planned tours, the flown
//! trajectories; each titled, with axes in metres, a dBm colour bar and a legend.

use std::path::Path;

use plotters::prelude::*;

use crate::figure::{
    Chart, LegendEntry, MapPanels, Marker, Panel, PanelContent, draw, finite_range, map_panels,
};
use crate::render::{DrawError, err};
use ckmfly_radio::map::RadioMap;

/// One colour per UAV.
pub const UAV_COLOURS: [RGBColor; 4] = [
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
) -> Result<(), DrawError> {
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
        unit: "RSS (dBm)",
    };
    let err_panel = |title, values| Panel {
        title,
        values,
        lo: 0.0,
        hi: 15.0,
        unit: "|error| (dB)",
    };
    draw(
        path,
        "CKM construction: survey logs, completion, and after one flight",
        (truth.rows(), truth.cols()),
        &[
            rss("(a) true map", &truth.rss_dbm),
            rss("(b) measured cells, survey", &observed_before.rss_dbm),
            rss("(c) completed mean, survey", &mean_before.rss_dbm),
            err_panel("(d) |mean − truth|, survey", &e_before),
            rss("(e) measured cells, + flight logs", &observed_after.rss_dbm),
            err_panel("(f) |mean − truth|, + flight logs", &e_after),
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

struct Tours<'a> {
    plans: &'a [Vec<DrawnRoute<'a>>],
    targets: &'a [[f64; 2]],
    uavs: usize,
}

impl PanelContent for Tours<'_> {
    fn draw_panel<DB: DrawingBackend>(
        &self,
        k: usize,
        chart: &mut Chart<'_, DB>,
    ) -> Result<(), DrawError> {
        for (u, route) in self.plans[k].iter().enumerate() {
            let c = UAV_COLOURS[u % UAV_COLOURS.len()];
            let mut line = vec![route.depot_m];
            line.extend(route.waypoints_m.iter().copied());
            line.push(route.depot_m);
            chart
                .draw_series(LineSeries::new(
                    line.iter().map(|p| (p[0], p[1])),
                    c.stroke_width(2),
                ))
                .map_err(err)?;
            let targets_m = route
                .waypoints_m
                .iter()
                .zip(route.is_target)
                .filter(|(_, t)| **t)
                .map(|(w, _)| *w);
            chart
                .draw_series(targets_m.map(|t| Circle::new((t[0], t[1]), 5, c.filled())))
                .map_err(err)?;
            depot(chart, route.depot_m)?;
        }
        rings(chart, self.targets)
    }

    fn legend(&self) -> Vec<LegendEntry> {
        let mut entries = uav_entries(self.uavs);
        entries.push(LegendEntry {
            label: "target".into(),
            colour: BLACK,
            marker: Marker::Ring,
        });
        entries.push(LegendEntry {
            label: "depot".into(),
            colour: BLACK,
            marker: Marker::Square,
        });
        entries
    }
}

fn uav_entries(uavs: usize) -> Vec<LegendEntry> {
    (0..uavs)
        .map(|u| LegendEntry {
            label: format!("UAV {u}"),
            // White on a white legend is invisible: the key draws it grey-outlined as a line.
            colour: match UAV_COLOURS[u % UAV_COLOURS.len()] {
                RGBColor(255, 255, 255) => RGBColor(200, 200, 200),
                c => c,
            },
            marker: Marker::Line,
        })
        .collect()
}

fn depot<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, d: [f64; 2]) -> Result<(), DrawError> {
    chart
        .draw_series([Rectangle::new(
            [(d[0] - 6.0, d[1] - 6.0), (d[0] + 6.0, d[1] + 6.0)],
            BLACK.filled(),
        )])
        .map_err(err)?;
    Ok(())
}

fn rings<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    targets: &[[f64; 2]],
) -> Result<(), DrawError> {
    chart
        .draw_series(
            targets
                .iter()
                .map(|t| Circle::new((t[0], t[1]), 5, BLACK.stroke_width(1))),
        )
        .map_err(err)?;
    Ok(())
}

/// One panel per plan (titled) over the planning map (the lower bound): each UAV's route
/// (depot, targets and via-points) in its colour, its targets as dots of that colour, depots as
/// black squares.
pub fn tours(
    path: &Path,
    map: &RadioMap,
    titles: &[String],
    plans: &[Vec<DrawnRoute<'_>>],
    targets: &[[f64; 2]],
) -> Result<(), DrawError> {
    let uavs = plans.iter().map(Vec::len).max().unwrap_or(0);
    map_panels(
        path,
        &MapPanels {
            map,
            title: "Planned routes over the planning map (lower bound)",
            panel_titles: titles,
            layout: (1, plans.len().max(1)),
            bar_caption: "dBm",
            content: &Tours {
                plans,
                targets,
                uavs,
            },
        },
    )
}

struct Flown<'a> {
    flights: &'a [&'a Vec<Vec<[f64; 2]>>],
    targets: &'a [[f64; 2]],
    uavs: usize,
}

impl PanelContent for Flown<'_> {
    fn draw_panel<DB: DrawingBackend>(
        &self,
        k: usize,
        chart: &mut Chart<'_, DB>,
    ) -> Result<(), DrawError> {
        for (u, trajectory) in self.flights[k].iter().enumerate() {
            chart
                .draw_series(LineSeries::new(
                    trajectory.iter().map(|p| (p[0], p[1])),
                    UAV_COLOURS[u % UAV_COLOURS.len()].stroke_width(2),
                ))
                .map_err(err)?;
        }
        chart
            .draw_series(
                self.targets
                    .iter()
                    .map(|t| Circle::new((t[0], t[1]), 4, BLACK.filled())),
            )
            .map_err(err)?;
        Ok(())
    }

    fn legend(&self) -> Vec<LegendEntry> {
        let mut entries = uav_entries(self.uavs);
        entries.push(LegendEntry {
            label: "target".into(),
            colour: BLACK,
            marker: Marker::Dot,
        });
        entries
    }
}

/// One panel per flight (titled) over the true map: each UAV's true trajectory in its colour,
/// targets as black dots.
pub fn flown(
    path: &Path,
    truth: &RadioMap,
    titles: &[String],
    flights: &[&Vec<Vec<[f64; 2]>>],
    targets: &[[f64; 2]],
) -> Result<(), DrawError> {
    let uavs = flights.iter().map(|f| f.len()).max().unwrap_or(0);
    map_panels(
        path,
        &MapPanels {
            map: truth,
            title: "Flown trajectories over the true map (HIL, nominal disturbance)",
            panel_titles: titles,
            layout: (1, flights.len().max(1)),
            bar_caption: "dBm",
            content: &Flown {
                flights,
                targets,
                uavs,
            },
        },
    )
}
