//! Where a figure is drawn: PNG or SVG by the file's extension, with DejaVu Sans embedded in the
//! binary (plotters' `ab_glyph` text, no system fonts), and the pieces every figure shares:
//! colour bars, map axes in metres, legends.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

/// The font family every figure names.
pub const FONT: &str = "sans-serif";

/// File format of the figures a command writes.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum FigureFormat {
    /// PNG (bitmap).
    #[default]
    Png,
    /// SVG (vector, for papers and slides).
    Svg,
}

impl FigureFormat {
    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            FigureFormat::Png => "png",
            FigureFormat::Svg => "svg",
        }
    }

    /// `dir/stem.<extension>`.
    pub fn file(self, dir: &Path, stem: &str) -> std::path::PathBuf {
        dir.join(format!("{stem}.{}", self.extension()))
    }
}

/// Registers the embedded font once per process.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans: the bytes are a valid TrueType font, so registration cannot fail.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// A figure: its data and how it draws itself on any plotters backend.
pub trait Figure {
    /// Size in pixels.
    fn size_px(&self) -> (u32, u32);
    /// Draws on `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>;
}

/// Writes `figure` to `path`: SVG when the extension is `svg`, else PNG.
pub fn render(path: &Path, figure: &impl Figure) -> Result<(), DrawError> {
    register_font();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        use ckmfly_types::file::{FileAction, FileResult};
        std::fs::create_dir_all(dir).file(FileAction::CreatingFolder, dir)?;
    }
    let size = figure.size_px();
    let svg = path.extension().is_some_and(|e| e == "svg");
    if svg {
        let root = SVGBackend::new(path, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        figure.draw(&root)?;
        root.present().map_err(|e| DrawError::Write {
            path: path.to_path_buf(),
            why: e.to_string(),
        })
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        figure.draw(&root)?;
        root.present().map_err(|e| DrawError::Write {
            path: path.to_path_buf(),
            why: e.to_string(),
        })
    }
}

/// Draws `figure` into an RGB buffer (tests: the pixels a PNG would hold).
pub fn render_rgb(figure: &impl Figure) -> Result<(Vec<u8>, (u32, u32)), DrawError> {
    register_font();
    let size = figure.size_px();
    let mut buffer = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        figure.draw(&root)?;
        root.present().map_err(err)?;
    }
    Ok((buffer, size))
}

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum DrawError {
    /// plotters refused to draw (a range, a font, a backend error).
    #[error("drawing: {0}")]
    Draw(String),
    /// The finished figure could not be written.
    #[error("writing {path}: {why}")]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// What plotters said.
        why: String,
    },
    /// The figure's folder could not be made.
    #[error(transparent)]
    File(#[from] ckmfly_types::file::FileError),
}

/// plotters' errors as [`DrawError::Draw`].
pub fn err(e: impl std::fmt::Display) -> DrawError {
    DrawError::Draw(e.to_string())
}

/// Text style of a title.
pub fn title_font(px: u32) -> TextStyle<'static> {
    (FONT, px).into_font().style(FontStyle::Bold).into()
}

/// Text style of labels and ticks.
pub fn label_font(px: u32) -> TextStyle<'static> {
    (FONT, px).into_font().into()
}

/// A vertical colour bar on `area`: `colour(t)` from `lo` (bottom) to `hi` (top), ticks in the
/// unit given, and its caption.
pub fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    caption: &str,
    colour: impl Fn(f64) -> RGBColor,
) -> Result<(), DrawError> {
    let (lo, hi) = if hi > lo { (lo, hi) } else { (lo, lo + 1.0) };
    let mut chart = ChartBuilder::on(area)
        .margin_top(30)
        .margin_bottom(40)
        .margin_right(4)
        .y_label_area_size(0)
        .right_y_label_area_size(44)
        .caption(caption, label_font(13))
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(err)?
        .set_secondary_coord(0.0..1.0, lo..hi);
    let steps = 64;
    chart
        .draw_series((0..steps).map(|k| {
            let (a, b) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
            Rectangle::new(
                [(0.0, lo + a * (hi - lo)), (1.0, lo + b * (hi - lo))],
                colour((a + b) / 2.0).filled(),
            )
        }))
        .map_err(err)?;
    chart
        .configure_secondary_axes()
        .x_labels(0)
        .y_labels(6)
        .label_style(label_font(12))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()
        .map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::LearningCurve;
    use crate::figure::{Panel, PanelGrid};
    use crate::plan_figure::Bar;
    use crate::stats::Interval;

    /// Pixels of `rgb` (width `w`) in rows `y0..y1` and columns `x0..x1` darker than 100 in
    /// every channel: text and lines, not white background or the viridis colours' light end.
    fn dark_pixels(rgb: &[u8], w: u32, (x0, x1): (u32, u32), (y0, y1): (u32, u32)) -> usize {
        let mut n = 0;
        for y in y0..y1 {
            for x in x0..x1 {
                let i = 3 * (y * w + x) as usize;
                if rgb[i] < 100 && rgb[i + 1] < 100 && rgb[i + 2] < 100 {
                    n += 1;
                }
            }
        }
        n
    }

    fn map(rows: u16, cols: u16) -> ckmfly_radio::map::RadioMap {
        let grid = ckmfly_shared::grid::GridSpec::square_cells(0, 0, rows, cols, 8_000);
        ckmfly_radio::map::RadioMap {
            grid,
            rss_dbm: (0..rows as usize * cols as usize)
                .map(|i| {
                    if i % 7 == 0 {
                        f32::NAN
                    } else {
                        -100.0 + (i % 40) as f32
                    }
                })
                .collect(),
        }
    }

    /// Each figure kind, from small data: text in its title band and in its axis areas, and an
    /// empty figure has none (so the check can fail).
    #[test]
    fn every_figure_kind_has_text_in_its_title_band_and_axes() {
        struct Blank;
        impl Figure for Blank {
            fn size_px(&self) -> (u32, u32) {
                (400, 300)
            }
            fn draw<DB: DrawingBackend>(
                &self,
                _: &DrawingArea<DB, Shift>,
            ) -> Result<(), DrawError> {
                Ok(())
            }
        }
        let (rgb, (w, h)) = render_rgb(&Blank).unwrap();
        assert_eq!(dark_pixels(&rgb, w, (0, w), (0, h)), 0);

        let m = map(16, 16);
        let values = m.rss_dbm.clone();
        let panels = [Panel {
            title: "(a) truth",
            values: &values,
            lo: -100.0,
            hi: -60.0,
            unit: "RSS (dBm)",
        }];
        let grid = PanelGrid {
            rows: 16,
            cols: 16,
            cell_m: 8.0,
            panels: &panels,
            layout: (1, 1),
            title: "CKM construction",
        };
        let points = [(0.0, 1.0, 1.2), (10.0, 0.5, 0.7), (20.0, 0.3, 0.6)];
        let curve = LearningCurve {
            title: "SAC",
            x: "transitions",
            cost: "completion",
            points: &points,
        };
        let interval = |mean| Interval { mean, ci95: 1.0 };
        let bars = [
            Bar {
                map_set: "procedural",
                method: "1 distance TSP",
                distance_m: interval(1800.0),
                min_rss_dbm: interval(-93.0),
                highlight: false,
            },
            Bar {
                map_set: "procedural",
                method: "6 proposed",
                distance_m: interval(1850.0),
                min_rss_dbm: interval(-90.0),
                highlight: true,
            },
        ];
        struct Dots;
        impl crate::figure::PanelContent for Dots {
            fn draw_panel<DB: DrawingBackend>(
                &self,
                _k: usize,
                chart: &mut crate::figure::Chart<'_, DB>,
            ) -> Result<(), DrawError> {
                chart
                    .draw_series([Circle::new((40.0, 40.0), 5, BLACK.filled())])
                    .map_err(err)?;
                Ok(())
            }
            fn legend(&self) -> Vec<crate::figure::LegendEntry> {
                vec![crate::figure::LegendEntry {
                    label: "target".into(),
                    colour: BLACK,
                    marker: crate::figure::Marker::Dot,
                }]
            }
        }
        let titles = ["baseline".to_string(), "proposed".to_string()];
        let panels_over_map = crate::figure::MapPanels {
            map: &m,
            title: "Planned routes",
            panel_titles: &titles,
            layout: (1, 2),
            bar_caption: "dBm",
            content: &Dots,
        };
        // (name, pixels, size, (height of the band of the x axis's labels, width of the y axis's))
        type Rendered = (&'static str, Vec<u8>, (u32, u32), (u32, u32));
        let figures: Vec<Rendered> = vec![
            {
                let (b, s) = render_rgb(&grid).unwrap();
                ("panel grid", b, s, (60, 70))
            },
            {
                let (b, s) = render_rgb(&curve).unwrap();
                ("learning curve", b, s, (60, 70))
            },
            {
                // The legend row sits under the x axis.
                let (b, s) = render_rgb(&panels_over_map).unwrap();
                ("map panels", b, s, (100, 70))
            },
            {
                // Method names down the y axis, right-aligned in a wide label area.
                let (b, s) = render_rgb(&crate::plan_figure::bars_figure(&bars)).unwrap();
                ("bars", b, s, (60, 260))
            },
        ];
        for (name, rgb, (w, h), (bottom_band, left_band)) in &figures {
            let title = dark_pixels(rgb, *w, (0, *w), (0, 34));
            let bottom = dark_pixels(rgb, *w, (0, *w), (h - bottom_band, *h));
            let left = dark_pixels(rgb, *w, (0, *left_band), (40, h - 40));
            assert!(title > 30, "{name}: {title} dark pixels in the title band");
            assert!(bottom > 30, "{name}: {bottom} in the bottom axis area");
            assert!(left > 30, "{name}: {left} in the left axis area");
        }
    }

    #[test]
    fn svg_by_extension_holds_the_text() {
        let dir = std::env::temp_dir().join(format!("ckmfly-svg-{}", std::process::id()));
        let points = [(0.0, 1.0, 1.2), (10.0, 0.5, 0.7)];
        let path = FigureFormat::Svg.file(&dir, "curve");
        render(
            &path,
            &LearningCurve {
                title: "GAT training",
                x: "training step",
                cost: "tour cost",
                points: &points,
            },
        )
        .unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.starts_with("<svg") && text.contains("GAT training"),
            "{}",
            &text[..200.min(text.len())]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
