//! `eval-plan` figures: the flown trajectories of every method on one mission over the true map
//! (one titled panel per method), and the paper's bars of distance and −MinRSS per method with
//! 95 % intervals, method names on the axis.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::{Chart, LegendEntry, MapPanels, Marker, PanelContent, map_panels};
use crate::render::{DrawError, Figure, err, label_font, render, title_font};
use crate::stats::Interval;
use ckmfly_radio::map::RadioMap;

/// One colour per method, in the comparison's order.
pub const METHOD_COLOURS: [RGBColor; 9] = [
    RGBColor(230, 60, 60),
    RGBColor(240, 150, 40),
    RGBColor(150, 90, 200),
    RGBColor(120, 120, 120),
    RGBColor(60, 170, 230),
    RGBColor(200, 200, 60),
    RGBColor(255, 255, 255),
    RGBColor(255, 120, 200),
    RGBColor(20, 20, 20),
];

fn method_colour(k: usize) -> RGBColor {
    METHOD_COLOURS[k % METHOD_COLOURS.len()]
}

struct Trajectories<'a> {
    paths: &'a [Vec<Vec<[f64; 2]>>],
    targets: &'a [[f64; 2]],
}

impl PanelContent for Trajectories<'_> {
    fn draw_panel<DB: DrawingBackend>(
        &self,
        k: usize,
        chart: &mut Chart<'_, DB>,
    ) -> Result<(), DrawError> {
        if let Some(uavs) = self.paths.get(k) {
            for uav in uavs {
                chart
                    .draw_series(LineSeries::new(
                        uav.iter().map(|p| (p[0], p[1])),
                        method_colour(k).stroke_width(2),
                    ))
                    .map_err(err)?;
            }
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
        vec![LegendEntry {
            label: "target".into(),
            colour: BLACK,
            marker: Marker::Dot,
        }]
    }
}

/// One panel per method (titled with `methods`): the true map (viridis, grey = no-fly), each
/// UAV's flown path in the method's colour, targets as black dots.
pub fn trajectories(
    path: &Path,
    truth: &RadioMap,
    methods: &[String],
    paths: &[Vec<Vec<[f64; 2]>>],
    targets: &[[f64; 2]],
) -> Result<(), DrawError> {
    let columns = paths.len().clamp(1, 3);
    map_panels(
        path,
        &MapPanels {
            map: truth,
            title: "Flown trajectories of each method on one mission (true map)",
            panel_titles: methods,
            layout: (paths.len().div_ceil(columns).max(1), columns),
            bar_caption: "dBm",
            content: &Trajectories { paths, targets },
        },
    )
}

/// One bar of [`bars`]: a method's result on one map set.
#[derive(Debug, Clone, PartialEq)]
pub struct Bar<'a> {
    /// Map set the bar belongs to (one column of panels each).
    pub map_set: &'a str,
    /// The method, as the tables name it.
    pub method: &'a str,
    /// Total distance (m).
    pub distance_m: Interval,
    /// Minimum RSS (dBm); drawn as −MinRSS.
    pub min_rss_dbm: Interval,
    /// Drawn with a black outline (the proposed method).
    pub highlight: bool,
}

/// The bars figure of [`bars`] (its rows grouped by map set).
pub struct Bars<'a> {
    rows: &'a [Bar<'a>],
    sets: Vec<&'a str>,
}

impl Figure for Bars<'_> {
    fn size_px(&self) -> (u32, u32) {
        (720 * self.sets.len() as u32, 760)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let root = root
            .titled(
                "Total distance and −MinRSS per method (means, 95 % intervals)",
                title_font(20),
            )
            .map_err(err)?;
        let columns = root.split_evenly((2, self.sets.len()));
        for (s, set) in self.sets.iter().enumerate() {
            let mine: Vec<&Bar> = self.rows.iter().filter(|r| r.map_set == *set).collect();
            for row in 0..2 {
                let get = |r: &Bar| {
                    if row == 0 {
                        (r.distance_m.mean, r.distance_m.ci95)
                    } else {
                        (-r.min_rss_dbm.mean, r.min_rss_dbm.ci95)
                    }
                };
                let top = mine
                    .iter()
                    .map(|r| get(r).0 + get(r).1.max(0.0))
                    .filter(|v| v.is_finite())
                    .fold(1.0, f64::max)
                    * 1.1;
                let (title, unit) = if row == 0 {
                    (format!("{set}: total distance"), "distance (m)")
                } else {
                    (format!("{set}: −MinRSS (lower is better)"), "−MinRSS (dB)")
                };
                let n = mine.len().max(1);
                let names: Vec<String> = mine.iter().map(|r| r.method.to_string()).collect();
                let area = &columns[row * self.sets.len() + s];
                // Methods down the y axis (their names read horizontally), values along x;
                // the first method on top, as in the tables.
                let mut chart = ChartBuilder::on(area)
                    .caption(title, label_font(15))
                    .margin(10)
                    .x_label_area_size(40)
                    .y_label_area_size(250)
                    .build_cartesian_2d(0.0..top, (0..n as i32 - 1).into_segmented())
                    .map_err(err)?;
                let slot = |k: usize| (n - 1 - k) as i32;
                chart
                    .configure_mesh()
                    .disable_y_mesh()
                    .light_line_style(WHITE)
                    .x_desc(unit)
                    .y_labels(n)
                    .x_label_formatter(&|v| format!("{v:.0}"))
                    .y_label_formatter(&|v| match v {
                        SegmentValue::CenterOf(k) => names
                            .get(n - 1 - *k as usize)
                            .map(|s| shorten(s, 40))
                            .unwrap_or_default(),
                        _ => String::new(),
                    })
                    .label_style(label_font(12))
                    .axis_desc_style(label_font(13))
                    .draw()
                    .map_err(err)?;
                for (k, r) in mine.iter().enumerate() {
                    let (v, ci) = get(r);
                    if !v.is_finite() {
                        continue;
                    }
                    let colour = method_colour(k);
                    let (lo, hi) = (
                        SegmentValue::Exact(slot(k)),
                        SegmentValue::Exact(slot(k) + 1),
                    );
                    chart
                        .draw_series([Rectangle::new(
                            [(0.0, lo.clone()), (v, hi.clone())],
                            colour.filled(),
                        )])
                        .map_err(err)?;
                    // An outline on every bar (white bars on white), heavier for the proposed.
                    chart
                        .draw_series([Rectangle::new(
                            [(0.0, lo), (v, hi)],
                            BLACK.stroke_width(if r.highlight { 3 } else { 1 }),
                        )])
                        .map_err(err)?;
                    if ci.is_finite() && ci > 0.0 {
                        let centre = SegmentValue::CenterOf(slot(k));
                        chart
                            .draw_series(LineSeries::new(
                                [(v - ci, centre.clone()), (v + ci, centre)],
                                BLACK.stroke_width(2),
                            ))
                            .map_err(err)?;
                    }
                }
            }
        }
        Ok(())
    }
}

fn shorten(s: &str, chars: usize) -> String {
    if s.chars().count() <= chars {
        s.to_string()
    } else {
        let mut out: String = s.chars().take(chars - 1).collect();
        out.push('…');
        out
    }
}

/// Two rows of bars per map set: mean distance (top) and mean −MinRSS (bottom), one bar per
/// method in its colour (methods in order within each set, named on the axis), the 95 %
/// interval as a black line, the proposed method outlined.
pub fn bars(path: &Path, rows: &[Bar<'_>]) -> Result<(), DrawError> {
    if rows.is_empty() {
        return Ok(());
    }
    render(path, &bars_figure(rows))
}

/// The figure [`bars`] draws.
pub fn bars_figure<'a>(rows: &'a [Bar<'a>]) -> Bars<'a> {
    let mut sets: Vec<&str> = Vec::new();
    for r in rows {
        if !sets.contains(&r.map_set) {
            sets.push(r.map_set);
        }
    }
    Bars { rows, sets }
}
