//! `eval-route`'s mission figure: the CKM as background, each UAV's flown tour in its colour,
//! its targets as dots and its depot as a square; titled, axes in metres, a dBm colour bar and a
//! legend.

use std::path::Path;

use ckmfly_radio::map::RadioMap;
use plotters::prelude::*;

use crate::figure::{Chart, LegendEntry, MapPanels, Marker, PanelContent, map_panels};
use crate::render::{DrawError, err};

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

const COLOURS: [RGBColor; 3] = [
    RGBColor(230, 60, 40),
    RGBColor(255, 255, 255),
    RGBColor(240, 150, 40),
];

struct Tours<'a>(&'a [DrawnTour]);

impl PanelContent for Tours<'_> {
    fn draw_panel<DB: DrawingBackend>(
        &self,
        _k: usize,
        chart: &mut Chart<'_, DB>,
    ) -> Result<(), DrawError> {
        for (uav, colour) in self.0.iter().zip(COLOURS.iter().cycle()) {
            let line: Vec<(f64, f64)> = uav.line_m.iter().map(|p| (p[0], p[1])).collect();
            chart
                .draw_series(LineSeries::new(line, colour.stroke_width(3)))
                .map_err(err)?;
            chart
                .draw_series(
                    uav.targets_m
                        .iter()
                        .map(|p| Circle::new((p[0], p[1]), 6, colour.filled())),
                )
                .map_err(err)?;
            let d = uav.depot_m;
            chart
                .draw_series([Rectangle::new(
                    [(d[0] - 8.0, d[1] - 8.0), (d[0] + 8.0, d[1] + 8.0)],
                    BLACK.filled(),
                )])
                .map_err(err)?;
        }
        Ok(())
    }

    fn legend(&self) -> Vec<LegendEntry> {
        let mut entries: Vec<LegendEntry> = (0..self.0.len())
            .map(|u| LegendEntry {
                label: format!("UAV {u}: tour and targets"),
                colour: match COLOURS[u % COLOURS.len()] {
                    RGBColor(255, 255, 255) => RGBColor(200, 200, 200),
                    c => c,
                },
                marker: Marker::Line,
            })
            .collect();
        entries.push(LegendEntry {
            label: "depot".into(),
            colour: BLACK,
            marker: Marker::Square,
        });
        entries
    }
}

/// Draws `tours` over `map` into `path` (PNG or SVG by extension).
pub fn mission(
    path: &Path,
    title: &str,
    map: &RadioMap,
    tours: &[DrawnTour],
) -> Result<(), DrawError> {
    map_panels(
        path,
        &MapPanels {
            map,
            title,
            panel_titles: &[String::new()],
            layout: (1, 1),
            bar_caption: "dBm",
            content: &Tours(tours),
        },
    )
}
