//! What a planned tour promises about its worst link, and how far that promise can be trusted.
//!
//! A per-cell bound is not a path bound: the minimum over a tour of ~200 cells is a joint
//! question, and the tour the planner picked is by construction one whose errors looked kind.
//! So the tour's statement is calibrated on tours, not cells: split-conformal on the gap
//! between the tour's predicted minimum (on the completed mean) and the minimum the aircraft
//! flew on the truth, scaled by the per-cell bound's half-width at the predicted bottleneck, so
//! a tour through cells the data has not seen gets a wider statement than one along the survey.

use std::path::Path;

use serde::{Deserialize, Serialize};

use ckmfly_radio::map::RadioMap;
use ckmfly_route::legs::Route;
use ckmfly_route::supercover::supercover;
use ckmfly_types::Confidence;
use ckmfly_types::file::FileError;

/// One cell a planned tour crosses, in flying order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TourCell {
    /// Cell centre (m).
    pub at_m: [f64; 2],
    /// Distance flown along the planned tour to it (m).
    pub along_m: f64,
    /// The leg it lies on (0 = depot to the first target).
    pub leg: usize,
    /// Completed mean (dBm).
    pub mean_dbm: f64,
    /// Mean minus the per-cell lower bound (dB): the map's uncertainty there.
    pub half_width_db: f64,
    /// Distance from the cell to the planned tour (m): 0 where the tour crosses it, else how
    /// far off the plan the aircraft must drift to enter it. Records written before it read 0.
    #[serde(default)]
    pub off_path_m: f64,
}

/// Every valued cell a planned tour crosses on its planning maps, each once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TourCells {
    /// In flying order.
    pub cells: Vec<TourCell>,
}

/// Where a tour's statement sits and what it says.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TourLink {
    /// Least completed-mean RSS over the tour's cells (dBm): the predicted minimum.
    pub predicted_min_dbm: f64,
    /// Its cell.
    pub predicted_at: TourCell,
    /// Least per-cell lower bound over the tour's cells (dBm), the per-cell bound's view.
    pub bound_min_dbm: f64,
    /// Cells the tour crosses.
    pub cells: usize,
}

/// Why a tour has no statement.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TourLinkError {
    /// The mean and the bound are on different grids.
    #[error("the mean map is {mean:?} cells and the bound {lower:?}: one grid is needed")]
    GridsDiffer {
        /// Mean's rows and columns.
        mean: (usize, usize),
        /// Bound's rows and columns.
        lower: (usize, usize),
    },
    /// No cell of the tour has a finite mean and bound.
    #[error("the tour crosses no cell with a value on the planning map")]
    NoValuedCell,
}

impl TourCells {
    /// The tour `route` (depot → waypoints → depot) over the completed `mean` and its per-cell
    /// `lower` bound: every cell its segments touch ([`TourCells::within`] at 0 m).
    pub fn along(mean: &RadioMap, lower: &RadioMap, route: &Route) -> Result<Self, TourLinkError> {
        Self::within(mean, lower, route, 0.0)
    }

    /// Every cell within `corridor_m` of the tour `route`: the cells its segments touch
    /// (`off_path_m` 0), and those a drift of up to `corridor_m` off the plan would enter
    /// (the flown minimum is over the whole flight, and a cell edge is never more than a
    /// few decimetres of cross-track error away).
    pub fn within(
        mean: &RadioMap,
        lower: &RadioMap,
        route: &Route,
        corridor_m: f64,
    ) -> Result<Self, TourLinkError> {
        let (rows, cols) = (mean.rows(), mean.cols());
        if (lower.rows(), lower.cols()) != (rows, cols) {
            return Err(TourLinkError::GridsDiffer {
                mean: (rows, cols),
                lower: (lower.rows(), lower.cols()),
            });
        }
        let corridor_m = if corridor_m.is_finite() {
            corridor_m.max(0.0)
        } else {
            0.0
        };
        let cell_m = mean.grid.cell_x_mm() as f64 / 1000.0;
        let points = route.closed_polyline_m();
        // Index into `cells` of each grid cell met so far.
        let mut met: Vec<Option<usize>> = vec![None; rows * cols];
        let mut cells: Vec<TourCell> = Vec::new();
        let (mut along_start_m, mut leg) = (0.0, 0usize);
        for (k, w) in points.windows(2).enumerate() {
            let (p, q) = (w[0], w[1]);
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            let length_m = dx.hypot(dy);
            let crossed = supercover(
                [p[0] / cell_m, p[1] / cell_m],
                [q[0] / cell_m, q[1] / cell_m],
                rows,
                cols,
            );
            let near = near_cells(p, q, corridor_m, cell_m, rows, cols);
            let candidates = crossed.into_iter().map(|rc| (rc, 0.0)).chain(near);
            for ((r, c), off_path_m) in candidates {
                let i = r * cols + c;
                if let Some(j) = met[i] {
                    // Met before off the path, crossed now: it is on the tour.
                    cells[j].off_path_m = cells[j].off_path_m.min(off_path_m);
                    continue;
                }
                let (m, l) = (mean.rss_dbm[i] as f64, lower.rss_dbm[i] as f64);
                if !m.is_finite() || !l.is_finite() {
                    continue;
                }
                met[i] = Some(cells.len());
                let at_m = [(c as f64 + 0.5) * cell_m, (r as f64 + 0.5) * cell_m];
                // Projected onto the segment: where along the tour the aircraft meets it.
                let t = projection(p, q, at_m);
                cells.push(TourCell {
                    at_m,
                    along_m: along_start_m + t * length_m,
                    leg,
                    mean_dbm: m,
                    half_width_db: (m - l).max(0.0),
                    off_path_m,
                });
            }
            along_start_m += length_m;
            // The segment ends at a target (or back at the depot): the next one starts a leg.
            if route.is_target.get(k).copied().unwrap_or(true) {
                leg += 1;
            }
        }
        if cells.is_empty() {
            return Err(TourLinkError::NoValuedCell);
        }
        Ok(TourCells { cells })
    }

    /// The cells the planned tour crosses: the plan's own view of its link (all of them when
    /// none of the crossed cells has a value, so it is never empty).
    pub fn crossed(&self) -> TourCells {
        let crossed = self.within_corridor(0.0);
        if crossed.cells.is_empty() {
            self.clone()
        } else {
            crossed
        }
    }

    /// The cells within `corridor_m` of the planned tour (0: the ones it crosses).
    pub fn within_corridor(&self, corridor_m: f64) -> TourCells {
        TourCells {
            cells: self
                .cells
                .iter()
                .filter(|c| c.off_path_m <= corridor_m)
                .copied()
                .collect(),
        }
    }

    /// The least of `mean − widening · max(half_width, floor)` over the tour, and its cell
    /// (the cells are never empty).
    pub fn band_minimum(&self, widening: f64, floor_db: f64) -> (f64, TourCell) {
        self.cells
            .iter()
            .map(|c| (c.mean_dbm - widening * c.half_width_db.max(floor_db), *c))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap_or((f64::NAN, self.cells[0]))
    }

    /// The predicted minimum and the per-cell bound's minimum.
    pub fn link(&self) -> TourLink {
        let (predicted_min_dbm, predicted_at) = self.band_minimum(0.0, 1.0);
        TourLink {
            predicted_min_dbm,
            predicted_at,
            bound_min_dbm: self
                .cells
                .iter()
                .map(|c| c.mean_dbm - c.half_width_db)
                .fold(f64::INFINITY, f64::min),
            cells: self.cells.len(),
        }
    }

    /// A calibration tour's score: the least widening of the per-cell half-width (floored at
    /// `floor_db`) whose band minimum over the tour reaches down to the flown minimum,
    /// min over cells of `(mean − flown) / max(half_width, floor)`. The statement at widening
    /// q holds on the tour exactly when q ≥ its score.
    pub fn score(&self, flown_min_dbm: f64, floor_db: f64) -> f64 {
        let cells = self.cells.iter().map(|c| (c.mean_dbm, c.half_width_db));
        tour_score(cells, flown_min_dbm, floor_db)
    }
}

/// The cells of a `rows × cols` grid of `cell_m` squares within `corridor_m` of the segment
/// `p`–`q` (m) but not touching it, each with its distance to the segment (m).
fn near_cells(
    p: [f64; 2],
    q: [f64; 2],
    corridor_m: f64,
    cell_m: f64,
    rows: usize,
    cols: usize,
) -> Vec<((usize, usize), f64)> {
    if corridor_m <= 0.0 {
        return Vec::new();
    }
    let span = |a: f64, b: f64, n: usize| {
        // The cell whose far edge lies exactly at the corridor's edge counts too.
        let lo = (((a.min(b) - corridor_m) / cell_m).ceil() - 1.0).max(0.0) as usize;
        let hi = ((a.max(b) + corridor_m) / cell_m).floor();
        (lo, (hi.max(0.0) as usize).min(n.saturating_sub(1)))
    };
    let ((c0, c1), (r0, r1)) = (span(p[0], q[0], cols), span(p[1], q[1], rows));
    let mut out = Vec::new();
    for r in r0..=r1 {
        for c in c0..=c1 {
            let square = [c as f64 * cell_m, r as f64 * cell_m, cell_m];
            let d = segment_square_distance(p, q, square);
            if d > 0.0 && d <= corridor_m {
                out.push(((r, c), d));
            }
        }
    }
    out
}

/// Where `a` projects onto the segment `p`–`q`, as a share of its length in [0, 1] (0 for a
/// segment of no length).
fn projection(p: [f64; 2], q: [f64; 2], a: [f64; 2]) -> f64 {
    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
    let length2 = dx * dx + dy * dy;
    if length2 > 0.0 {
        (((a[0] - p[0]) * dx + (a[1] - p[1]) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Distance (m) between the segment `p`–`q` and the square `[x0, y0, side]`; 0 when they
/// meet. Two disjoint convex sets are nearest at a vertex of one of them, so the least of the
/// endpoints' distances to the square and the corners' distances to the segment.
fn segment_square_distance(p: [f64; 2], q: [f64; 2], [x0, y0, side]: [f64; 3]) -> f64 {
    let to_square = |a: [f64; 2]| {
        let dx = (x0 - a[0]).max(a[0] - (x0 + side)).max(0.0);
        let dy = (y0 - a[1]).max(a[1] - (y0 + side)).max(0.0);
        dx.hypot(dy)
    };
    let to_segment = |a: [f64; 2]| {
        let t = projection(p, q, a);
        (a[0] - p[0] - t * (q[0] - p[0])).hypot(a[1] - p[1] - t * (q[1] - p[1]))
    };
    if crosses(p, q, [x0, y0, side]) {
        return 0.0;
    }
    let corners = [
        [x0, y0],
        [x0 + side, y0],
        [x0, y0 + side],
        [x0 + side, y0 + side],
    ];
    corners
        .into_iter()
        .map(to_segment)
        .chain([to_square(p), to_square(q)])
        .fold(f64::INFINITY, f64::min)
}

/// Whether the segment `p`–`q` meets the closed square `[x0, y0, side]` (Liang–Barsky clip).
fn crosses(p: [f64; 2], q: [f64; 2], [x0, y0, side]: [f64; 3]) -> bool {
    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (step, room) in [
        (-dx, p[0] - x0),
        (dx, x0 + side - p[0]),
        (-dy, p[1] - y0),
        (dy, y0 + side - p[1]),
    ] {
        if step == 0.0 {
            if room < 0.0 {
                return false;
            }
        } else {
            let t = room / step;
            if step < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    t0 <= t1
}

/// [`TourCells::score`] over a tour's (mean dBm, half-width dB) pairs, as evaluation records
/// keep them.
pub fn tour_score(
    cells: impl Iterator<Item = (f64, f64)>,
    flown_min_dbm: f64,
    floor_db: f64,
) -> f64 {
    cells
        .map(|(mean, half_width)| (mean - flown_min_dbm) / half_width.max(floor_db))
        .fold(f64::INFINITY, f64::min)
}

/// The shipped floor of a tour score's scale (dB), chosen on validation tours (BENCHMARKS,
/// "A plan that says what it promises").
pub const DEFAULT_FLOOR_DB: f64 = 2.0;

/// The shipped corridor around a planned tour whose cells its statement covers (m), chosen on
/// validation tours (BENCHMARKS, "A plan that says what it promises").
pub const DEFAULT_CORRIDOR_M: f64 = 0.0;

/// The file a path-level calibration is kept in, beside the completion's `conformal.json`.
pub const PATH_CONFORMAL_FILE: &str = "path_conformal.json";

/// Split-conformal calibration of a tour's worst link: the tour's statement at `confidence` is
/// the least over its cells of `mean − q · max(half_width, floor)`, where q is the conformal
/// quantile of the calibration tours' scores ([`TourCells::score`]): the per-cell bound,
/// widened (or narrowed) by one factor until it holds for whole tours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathConformal {
    /// Share of tours the statement is to hold on.
    pub confidence: Confidence,
    /// The scores' conformal quantile: the ⌈(n + 1)·confidence⌉-th smallest.
    pub widening: f64,
    /// The scores' median: the widening half the calibration tours flew above, which makes
    /// the tour's expected minimum (the mean map's minimum is optimistic: a minimum over
    /// many uncertain cells sits below the minimum of their means).
    pub median_widening: f64,
    /// Least scale a score is divided by (dB).
    pub floor_db: f64,
    /// The corridor around the planned tour whose cells the statement covers (m): the
    /// aircraft flies the plan to within its cross-track error, and a drift of decimetres
    /// across a cell edge meets the neighbouring cell. Files written before it read 0 (the
    /// crossed cells only).
    #[serde(default)]
    pub corridor_m: f64,
    /// Calibration tours.
    pub tours: usize,
    /// What they were: planner, map sets, masks, seeds.
    pub calibrated_on: String,
}

/// A calibration that cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathConformalError {
    /// Too few tours to support the level: the conformal quantile would be +∞.
    #[error("{tours} calibration tours cannot support {confidence}: at least {needed} are needed")]
    TooFewTours {
        /// Tours given.
        tours: usize,
        /// Level asked.
        confidence: f64,
        /// Least count that supports it.
        needed: usize,
    },
    /// A floor that is not a positive number of dB.
    #[error("floor {0} dB: must be a positive number")]
    BadFloor(f64),
    /// A corridor that is not a distance.
    #[error("corridor {0} m: must be a number of metres, 0 or more")]
    BadCorridor(f64),
    /// A score that is not a number.
    #[error("calibration tour {0} has a score that is not a number")]
    NotANumber(usize),
}

/// A tour's statement of its worst link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TourPromise {
    /// The planning maps' view of the tour.
    pub link: TourLink,
    /// The worst link the tour is stated to fly above at `confidence` (dBm).
    pub bound_dbm: f64,
    /// Where along the tour the statement is tightest.
    pub bound_at: TourCell,
    /// The expected (median) worst link: half the calibration tours flew above their own
    /// (dBm).
    pub median_dbm: f64,
    /// The statement's level.
    pub confidence: f64,
}

impl PathConformal {
    /// Fits the conformal quantile of `scores` ([`TourCells::score`] of each calibration tour's
    /// cells within `corridor_m`, at `floor_db`).
    pub fn fit(
        scores: &[f64],
        confidence: Confidence,
        (floor_db, corridor_m): (f64, f64),
        calibrated_on: String,
    ) -> Result<Self, PathConformalError> {
        if !(floor_db > 0.0 && floor_db.is_finite()) {
            return Err(PathConformalError::BadFloor(floor_db));
        }
        if !(corridor_m >= 0.0 && corridor_m.is_finite()) {
            return Err(PathConformalError::BadCorridor(corridor_m));
        }
        if let Some(i) = scores.iter().position(|s| s.is_nan()) {
            return Err(PathConformalError::NotANumber(i));
        }
        let n = scores.len();
        let c = confidence.get();
        let rank = ((n + 1) as f64 * c).ceil() as usize;
        if rank > n {
            return Err(PathConformalError::TooFewTours {
                tours: n,
                confidence: c,
                needed: (c / (1.0 - c)).ceil() as usize,
            });
        }
        let mut sorted = scores.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median_widening = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
        };
        Ok(PathConformal {
            confidence,
            widening: sorted[rank - 1],
            median_widening,
            floor_db,
            corridor_m,
            tours: n,
            calibrated_on,
        })
    }

    /// The tour's statement, over the cells of `tour` (built with [`TourCells::within`] at
    /// this fit's corridor or wider) within the corridor; the predicted minimum is the crossed
    /// cells'.
    pub fn promise(&self, tour: &TourCells) -> TourPromise {
        let band = match tour.within_corridor(self.corridor_m) {
            // None crossed has a value: the cells near the tour are all it has.
            b if b.cells.is_empty() => tour.clone(),
            b => b,
        };
        let link = tour.crossed().link();
        let (bound_dbm, bound_at) = band.band_minimum(self.widening, self.floor_db);
        TourPromise {
            link,
            bound_dbm,
            bound_at,
            median_dbm: band.band_minimum(self.median_widening, self.floor_db).0,
            confidence: self.confidence.get(),
        }
    }
}

/// Which cities a tour statement is calibrated on. A statement holds at its level only on
/// maps like its calibration's, and the two worlds' errors differ in their tails: the
/// procedural cities' per-cell bound needs widening about 1.5×, the ray-traced ones' about
/// 2.2× (BENCHMARKS, "A plan that says what it promises").
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum CalibrationWorld {
    /// Ray-traced cities (the corpus's validation split): the physics closest to a real
    /// city, so the default for a mission over real data.
    #[default]
    RayTraced,
    /// The project's procedural cities (the demo's world).
    Procedural,
}

/// What the plan's CKM holds beside the survey: the two differ in how a tour's errors are
/// spread (after a flight its own cells are measured, and what is left to miss is rarer but
/// as deep), so each has its own fit.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, strum::Display, strum::VariantArray,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum LogMask {
    /// Survey logs only (measurement CSVs): the plan before any mission flight.
    Survey,
    /// An aircraft's flight RSS log (`.ckrl`) among them: the plan after a flight.
    AfterFlight,
}

/// One fit of a completion method's path-level statement: the world and the mask it holds for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathFit {
    /// The cities it was calibrated on.
    pub world: CalibrationWorld,
    /// The logs the calibration plans were made from.
    pub mask: LogMask,
    /// The fit.
    pub fit: PathConformal,
}

/// The path-level calibrations of one completion method, one per world and mask
/// (`path_conformal.json`; Mondrian split-conformal).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PathCalibrations {
    /// The fits.
    pub fits: Vec<PathFit>,
}

impl PathCalibrations {
    /// The calibration for `world` and `mask`, if fitted.
    pub fn get(&self, world: CalibrationWorld, mask: LogMask) -> Option<&PathConformal> {
        self.fits
            .iter()
            .find(|f| f.world == world && f.mask == mask)
            .map(|f| &f.fit)
    }

    /// The calibrations in `dir` ([`PATH_CONFORMAL_FILE`]), or None when the folder has none.
    pub fn load(dir: &Path) -> Result<Option<Self>, FileError> {
        match ckmfly_types::file::read_json(&dir.join(PATH_CONFORMAL_FILE), "path calibration") {
            Ok(c) => Ok(Some(c)),
            Err(e) if e.is_not_found() => Ok(None),
            Err(e) => Err(e),
        }
    }
}
