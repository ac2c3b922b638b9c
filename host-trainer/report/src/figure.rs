//! Map figures: a grid of value panels (the CKM construction: measurements, mask, completion,
//! truth, |error|, spread), and map panels in metres with drawn content on top (tours,
//! trajectories). Every panel has its title, axes in metres and a colour bar with its unit;
//! NaN (no-fly / unknown) is grey.

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::render::{DrawError, Figure, colour_bar, err, label_font, render, title_font};
use ckmfly_radio::map::RadioMap;

/// Colour of no-fly / unknown cells.
pub const NO_DATA: RGBColor = RGBColor(150, 150, 150);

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
    /// Unit of the values, for the colour bar ("dBm", "dB").
    pub unit: &'a str,
}

/// A grid of value panels over one grid of cells.
pub struct PanelGrid<'a> {
    /// Cells per column.
    pub rows: usize,
    /// Cells per row.
    pub cols: usize,
    /// Cell size (m), for the axes.
    pub cell_m: f64,
    /// Panels, row by row.
    pub panels: &'a [Panel<'a>],
    /// Panel rows and columns.
    pub layout: (usize, usize),
    /// Figure title.
    pub title: &'a str,
}

impl Figure for PanelGrid<'_> {
    fn size_px(&self) -> (u32, u32) {
        (430 * self.layout.1 as u32, 400 * self.layout.0 as u32 + 40)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let root = root.titled(self.title, title_font(20)).map_err(err)?;
        let size_m = (
            self.cols as f64 * self.cell_m,
            self.rows as f64 * self.cell_m,
        );
        for (area, panel) in root.split_evenly(self.layout).iter().zip(self.panels) {
            let (map_area, bar_area) = area.split_horizontally(area.dim_in_pixel().0 - 70);
            let mut chart = map_chart(&map_area, panel.title, size_m)?;
            let span = (panel.hi - panel.lo).max(1e-6) as f64;
            let cell = self.cell_m;
            chart
                .draw_series((0..self.rows * self.cols).map(|i| {
                    let (r, c) = ((i / self.cols) as f64, (i % self.cols) as f64);
                    let v = panel.values[i];
                    let fill = if v.is_finite() {
                        colour((v - panel.lo) as f64 / span)
                    } else {
                        NO_DATA
                    };
                    Rectangle::new(
                        [(c * cell, r * cell), ((c + 1.0) * cell, (r + 1.0) * cell)],
                        fill.filled(),
                    )
                }))
                .map_err(err)?;
            colour_bar(
                &bar_area,
                panel.lo as f64,
                panel.hi as f64,
                panel.unit,
                colour,
            )?;
        }
        Ok(())
    }
}

/// Draws `panels` in a 3 × 2 grid (8 m cells) into `path` (PNG or SVG by extension); returns one
/// line per panel naming its colour range.
pub fn draw(
    path: &Path,
    title: &str,
    (rows, cols): (usize, usize),
    panels: &[Panel<'_>],
) -> Result<Vec<String>, DrawError> {
    render(
        path,
        &PanelGrid {
            rows,
            cols,
            cell_m: 8.0,
            panels,
            layout: (2, panels.len().div_ceil(2).max(1)),
            title,
        },
    )?;
    Ok(panels
        .iter()
        .map(|p| {
            format!(
                "{}: colour range [{:.1}, {:.1}] {}, grey = no-fly / unknown",
                p.title, p.lo, p.hi, p.unit
            )
        })
        .collect())
}

/// A chart over a map's area in metres.
pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart with `title`, x (m) east and y (m) north over `size_m`, its mesh drawn without grid
/// lines.
pub fn map_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    size_m: (f64, f64),
) -> Result<Chart<'a, DB>, DrawError> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, label_font(15))
        .margin(6)
        .x_label_area_size(34)
        .y_label_area_size(44)
        .build_cartesian_2d(0.0..size_m.0, 0.0..size_m.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .x_labels(5)
        .y_labels(5)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(label_font(12))
        .axis_desc_style(label_font(13))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// The map as the panel's background (viridis over `range`, grey = no-fly).
pub fn background<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    map: &RadioMap,
    (lo, hi): (f32, f32),
) -> Result<(), DrawError> {
    let (rows, cols) = (map.rows(), map.cols());
    let cell_m = map.grid.cell_x_mm() as f64 / 1000.0;
    let span = (hi - lo).max(1e-6) as f64;
    chart
        .draw_series((0..rows * cols).map(|i| {
            let (r, c) = ((i / cols) as f64, (i % cols) as f64);
            let v = map.rss_dbm[i];
            let fill = if v.is_finite() {
                colour((v - lo) as f64 / span)
            } else {
                NO_DATA
            };
            Rectangle::new(
                [
                    (c * cell_m, r * cell_m),
                    ((c + 1.0) * cell_m, (r + 1.0) * cell_m),
                ],
                fill.filled(),
            )
        }))
        .map_err(err)?;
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

/// What [`map_panels`] draws in each panel over the map: the panel's chart and its index.
pub trait PanelContent {
    /// Draws panel `k`'s content over the map.
    fn draw_panel<DB: DrawingBackend>(
        &self,
        k: usize,
        chart: &mut Chart<'_, DB>,
    ) -> Result<(), DrawError>;
    /// The legend: (label, colour, marker) of each entry, drawn under the panels.
    fn legend(&self) -> Vec<LegendEntry>;
}

/// How a legend entry is marked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Marker {
    /// A line in the colour.
    Line,
    /// A filled dot.
    Dot,
    /// A ring.
    Ring,
    /// A filled square.
    Square,
}

/// One legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    /// What it names.
    pub label: String,
    /// Its colour.
    pub colour: RGBColor,
    /// Its marker.
    pub marker: Marker,
}

/// Panels over one map (the map as background in each, a shared dBm colour bar, a legend row).
pub struct MapPanels<'a, C: PanelContent> {
    /// Background map.
    pub map: &'a RadioMap,
    /// Figure title.
    pub title: &'a str,
    /// Title of each panel.
    pub panel_titles: &'a [String],
    /// Panel rows and columns.
    pub layout: (usize, usize),
    /// Caption of the colour bar.
    pub bar_caption: &'a str,
    /// What each panel draws.
    pub content: &'a C,
}

impl<C: PanelContent> Figure for MapPanels<'_, C> {
    fn size_px(&self) -> (u32, u32) {
        (
            420 * self.layout.1 as u32 + 80,
            400 * self.layout.0 as u32 + 90,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let root = root.titled(self.title, title_font(20)).map_err(err)?;
        let (w, h) = root.dim_in_pixel();
        let (top, legend_area) = root.split_vertically(h - 44);
        let (panels_area, bar_area) = top.split_horizontally(w - 80);
        let size_m = (
            self.map.cols() as f64 * self.map.grid.cell_x_mm() as f64 / 1000.0,
            self.map.rows() as f64 * self.map.grid.cell_y_mm() as f64 / 1000.0,
        );
        let range = finite_range(&self.map.rss_dbm);
        for (k, area) in panels_area.split_evenly(self.layout).iter().enumerate() {
            let title = self.panel_titles.get(k).map_or("", String::as_str);
            let mut chart = map_chart(area, title, size_m)?;
            background(&mut chart, self.map, range)?;
            self.content.draw_panel(k, &mut chart)?;
        }
        colour_bar(
            &bar_area,
            range.0 as f64,
            range.1 as f64,
            self.bar_caption,
            colour,
        )?;
        legend_row(&legend_area, &self.content.legend())
    }
}

/// Legend entries side by side on `area`.
pub fn legend_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> Result<(), DrawError> {
    let mut x = 20i32;
    let y = 20i32;
    for e in entries {
        let style = e.colour.filled();
        match e.marker {
            Marker::Line => area
                .draw(&PathElement::new(
                    vec![(x, y), (x + 24, y)],
                    e.colour.stroke_width(3),
                ))
                .map_err(err)?,
            Marker::Dot => area
                .draw(&Circle::new((x + 12, y), 5, style))
                .map_err(err)?,
            Marker::Ring => area
                .draw(&Circle::new((x + 12, y), 5, e.colour.stroke_width(2)))
                .map_err(err)?,
            Marker::Square => area
                .draw(&Rectangle::new([(x + 6, y - 6), (x + 18, y + 6)], style))
                .map_err(err)?,
        }
        area.draw(&Text::new(e.label.clone(), (x + 30, y - 8), label_font(14)))
            .map_err(err)?;
        x += 46 + 8 * e.label.chars().count() as i32;
    }
    Ok(())
}

/// Renders [`MapPanels`] into `path`.
pub fn map_panels<C: PanelContent>(
    path: &Path,
    figure: &MapPanels<'_, C>,
) -> Result<(), DrawError> {
    render(path, figure)
}
