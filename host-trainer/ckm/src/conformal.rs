//! A lower confidence bound with a finite-sample guarantee: split-conformal calibration of the
//! completion's normalised error.
//!
//! On calibration maps (validation cities and the selection scene, with the masks the product
//! sees) every unobserved free cell gives a score s = (mean − truth) / max(spread, floor): how
//! many spreads the estimate stood above the truth. Scores are kept per bin of distance to the
//! nearest measured cell ([`DISTANCE_BINS_CELLS`]), since an estimate next to a measurement errs
//! less than one far from every measurement. For a confidence c the bound of a new cell in bin b
//! is mean − q_b·max(spread, floor), with q_b the ⌈(n_b + 1)·c⌉-th smallest of the bin's n_b
//! scores: if the new cell's score is exchangeable with the calibration scores, the truth lies
//! above the bound with probability at least c (Vovk et al.; Lei et al. 2018), in every bin.
//!
//! The file (`conformal.json`) names the method, the grid, the weights' CRC-64 (learned
//! methods) and the masks it was fitted on; loading refuses other weights or another cell size.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::build::CompletionMethod;
use crate::error::CkmError;
use ckmfly_types::Confidence;

/// Upper edges of the distance bins of the unobserved cells (cells, chamfer distance to the
/// nearest measured cell, ≥ 1): [1, 2) the neighbours, [2, 4), [4, 8), [8, 16), [16, ∞).
/// Measured cells (distance 0) are not scored and keep their value.
pub const DISTANCE_BINS_CELLS: [f64; 5] = [2.0, 4.0, 8.0, 16.0, f64::INFINITY];

/// Spreads below this (dB) count as this when normalising: a method without a spread (or a
/// kriging deviation near zero next to the data) still gets a margin that scales.
pub const SPREAD_FLOOR_DB: f64 = 1.0;

/// The calibration file beside a model's weights (or in `models/conformal-<method>/` for the
/// methods without weights).
pub const CONFORMAL_FILE: &str = "conformal.json";

/// Levels a file stores the scores at: the empirical quantile function of each bin on a grid of
/// `STORED_LEVELS` points, with the exact count, so the file stays small.
const STORED_LEVELS: usize = 2000;

/// One distance bin's scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreBin {
    /// Upper edge of the bin (cells; ∞ for the last, written as null).
    pub upper_cells: Option<f64>,
    /// Calibration scores in the bin.
    pub count: usize,
    /// The order statistics at ranks ⌈k·count / STORED_LEVELS⌉, k = 1..=STORED_LEVELS
    /// (all of them when there are fewer).
    pub order_statistics: Vec<f64>,
}

impl ScoreBin {
    /// The bin of `scores` (any order).
    fn from_scores(upper: f64, mut scores: Vec<f64>) -> Self {
        scores.retain(|s| s.is_finite());
        scores.sort_by(f64::total_cmp);
        let n = scores.len();
        let order_statistics = if n <= STORED_LEVELS {
            scores
        } else {
            (1..=STORED_LEVELS)
                .map(|k| scores[(k * n).div_ceil(STORED_LEVELS) - 1])
                .collect()
        };
        ScoreBin {
            upper_cells: upper.is_finite().then_some(upper),
            count: n,
            order_statistics,
        }
    }

    /// The conformal quantile at `confidence`: the ⌈(n + 1)·c⌉-th smallest score (from the
    /// stored order statistics, rounding the rank up so the bound only gets safer); +∞ when
    /// that rank exceeds n (too few scores for the level).
    pub fn quantile(&self, confidence: f64) -> f64 {
        let n = self.count;
        let rank = ((n + 1) as f64 * confidence).ceil() as usize;
        if n == 0 || rank > n {
            return f64::INFINITY;
        }
        let stored = self.order_statistics.len();
        if stored == n {
            return self.order_statistics[rank.max(1) - 1];
        }
        // Stored k holds rank ⌈k·n/S⌉: the first k whose rank is ≥ the wanted rank.
        let k = (rank * stored).div_ceil(n).clamp(1, stored);
        self.order_statistics[k - 1]
    }
}

/// A fitted calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Conformal {
    /// The completion method the scores belong to.
    pub method: CompletionMethod,
    /// CRC-64 of the weights the scores were computed with (learned methods).
    pub weights_crc64: Option<u64>,
    /// Grid of the calibration maps (rows, cols, cell m).
    pub grid: (u16, u16, f64),
    /// Spread floor (dB).
    pub spread_floor_db: f64,
    /// What the scores were computed on (maps, masks).
    pub fitted_on: String,
    /// Per distance bin.
    pub bins: Vec<ScoreBin>,
}

/// Index of the distance bin of `distance_cells`.
pub fn bin_of(distance_cells: f64) -> usize {
    DISTANCE_BINS_CELLS
        .iter()
        .position(|&upper| distance_cells < upper)
        .unwrap_or(DISTANCE_BINS_CELLS.len() - 1)
}

/// Scores per distance bin, accumulated over calibration maps.
#[derive(Debug, Clone, Default)]
pub struct ScoreSet {
    bins: Vec<Vec<f64>>,
}

impl ScoreSet {
    /// No scores.
    pub fn new() -> Self {
        ScoreSet {
            bins: vec![Vec::new(); DISTANCE_BINS_CELLS.len()],
        }
    }

    /// Adds the unobserved free cells of one completed map: its `mean` and `spread`, the
    /// `truth`, each cell's distance to the nearest measured cell, and which cells to score.
    pub fn add(
        &mut self,
        mean: &[f32],
        spread: &[f32],
        truth: &[f32],
        distance_cells: &[f32],
        score: &[bool],
    ) {
        for i in 0..mean.len() {
            if !score[i] || !mean[i].is_finite() || !truth[i].is_finite() {
                continue;
            }
            let s = normalised_score(mean[i] as f64, spread[i] as f64, truth[i] as f64);
            self.bins[bin_of(distance_cells[i] as f64)].push(s);
        }
    }

    /// Scores in each bin.
    pub fn counts(&self) -> Vec<usize> {
        self.bins.iter().map(Vec::len).collect()
    }

    /// The calibration these scores make.
    pub fn fit(
        self,
        method: CompletionMethod,
        weights_crc64: Option<u64>,
        grid: (u16, u16, f64),
        fitted_on: String,
    ) -> Conformal {
        Conformal {
            method,
            weights_crc64,
            grid,
            spread_floor_db: SPREAD_FLOOR_DB,
            fitted_on,
            bins: self
                .bins
                .into_iter()
                .zip(DISTANCE_BINS_CELLS)
                .map(|(scores, upper)| ScoreBin::from_scores(upper, scores))
                .collect(),
        }
    }
}

/// (mean − truth) / max(spread, floor).
pub fn normalised_score(mean: f64, spread: f64, truth: f64) -> f64 {
    (mean - truth) / effective_spread(spread)
}

pub(crate) fn effective_spread(spread: f64) -> f64 {
    if spread.is_finite() {
        spread.max(SPREAD_FLOOR_DB)
    } else {
        SPREAD_FLOOR_DB
    }
}

impl Conformal {
    /// The lower bound at `confidence` of every cell: mean − q_b·max(spread, floor) with q_b of
    /// the cell's distance bin; observed cells (distance 0) and NaN cells as the mean.
    pub fn lower_bound(
        &self,
        mean: &[f32],
        spread: &[f32],
        distance_cells: &[f32],
        confidence: Confidence,
    ) -> Result<Vec<f32>, CkmError> {
        let q: Vec<f64> = self
            .bins
            .iter()
            .map(|b| b.quantile(confidence.get()))
            .collect();
        if let Some(bin) = q.iter().position(|v| !v.is_finite()) {
            let count = self.bins[bin].count;
            return Err(CkmError::TooFewScores {
                bin,
                count,
                confidence: confidence.get(),
            });
        }
        Ok(mean
            .iter()
            .zip(spread)
            .zip(distance_cells)
            .map(|((&m, &s), &d)| {
                if !m.is_finite() || d < 1.0 {
                    return m;
                }
                (m as f64 - q[bin_of(d as f64)] * effective_spread(s as f64)) as f32
            })
            .collect())
    }

    /// Loads `dir/conformal.json`, refusing a file for another method, other weights (the CRC
    /// of `weights`, when the method has any) or another cell size.
    pub fn load(
        dir: &Path,
        method: CompletionMethod,
        weights_crc64: Option<u64>,
        grid: (u16, u16, f64),
    ) -> Result<Self, CkmError> {
        let path = dir.join(CONFORMAL_FILE);
        if !path.exists() {
            let method = method.to_string();
            return Err(CkmError::NoCalibration { path, method });
        }
        let c: Conformal = ckmfly_types::file::read_json(&path, "conformal calibration")?;
        let again = format!("run `ckmfly calibrate-bound --method {method}` again");
        let mismatch =
            |what, found: String, expected: String, fix: &str| CkmError::CalibrationMismatch {
                path: path.clone(),
                what,
                found,
                expected,
                fix: fix.to_string(),
            };
        if c.method != method {
            let (found, expected) = (c.method.to_string(), method.to_string());
            return Err(mismatch("method", found, expected, &again));
        }
        if c.weights_crc64 != weights_crc64 {
            let crc = |v: Option<u64>| format!("{v:?}");
            let (found, expected) = (crc(c.weights_crc64), crc(weights_crc64));
            return Err(mismatch("weights (CRC-64)", found, expected, &again));
        }
        // The bins count cells, so the cell size must match; the map's extent need not.
        if (c.grid.2 - grid.2).abs() > 1e-9 {
            let (found, expected) = (format!("{} m", c.grid.2), format!("{} m", grid.2));
            let fix = "calibrate on maps of this cell size";
            return Err(mismatch("cells of", found, expected, fix));
        }
        Ok(c)
    }
}

/// How a completion's lower bound is made.
#[derive(Debug, Clone, PartialEq)]
pub enum BoundRule {
    /// The conformally calibrated bound at a confidence level.
    Calibrated {
        /// The method's calibration.
        conformal: Box<Conformal>,
        /// Confidence level.
        confidence: Confidence,
    },
    /// mean − z·spread, uncalibrated (z = 0: the mean).
    Sigma(f32),
}

impl BoundRule {
    /// The calibration of `method` (loaded from `dir`, checked against the weights there and
    /// the grid) at `confidence`.
    pub fn calibrated(
        method: CompletionMethod,
        dir: &Path,
        grid: (u16, u16, f64),
        confidence: Confidence,
    ) -> Result<Self, CkmError> {
        let crc = crate::calibrate::weights_crc(method, dir)?;
        Ok(BoundRule::Calibrated {
            conformal: Box::new(Conformal::load(dir, method, crc, grid)?),
            confidence,
        })
    }

    /// The bound of `mean` with `spread`, the measured cells `observed` on a `rows × cols`
    /// grid.
    pub fn lower(
        &self,
        mean: &[f32],
        spread: &[f32],
        observed: &[bool],
        (rows, cols): (usize, usize),
    ) -> Result<Vec<f32>, CkmError> {
        match self {
            BoundRule::Sigma(z) => Ok(mean.iter().zip(spread).map(|(m, s)| m - z * s).collect()),
            BoundRule::Calibrated {
                conformal,
                confidence,
            } => {
                let distance = crate::geo_pool::distance_to_nearest(observed, rows, cols);
                conformal.lower_bound(mean, spread, &distance, *confidence)
            }
        }
    }

    /// How `plan.json` names the planning map.
    pub fn label(&self) -> String {
        match self {
            BoundRule::Calibrated { confidence, .. } => {
                format!("calibrated lower bound ({:.1} %)", 100.0 * confidence.get())
            }
            BoundRule::Sigma(z) if *z > 0.0 => format!("lower bound (z = {z})"),
            BoundRule::Sigma(_) => "mean".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A known error model: in bin b the error is Gaussian with a standard deviation that grows
    /// with the distance, the spread reports only part of it. Calibrated on one draw, the bound
    /// holds on another draw at the asked level in every bin, to within the binomial noise.
    #[test]
    fn the_guarantee_holds_per_bin_on_a_known_error_model() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let draw = |rng: &mut rand_chacha::ChaCha8Rng, n: usize| {
            let mut mean = Vec::new();
            let mut spread = Vec::new();
            let mut truth = Vec::new();
            let mut distance = Vec::new();
            for k in 0..n {
                let d = (1 + k % 20) as f32; // every bin
                let sigma = 1.0 + 0.6 * d as f64; // the true error scale
                let reported = 1.0 + 0.2 * d as f64; // what the method says
                let e: f64 = Normal::new(0.0, sigma).unwrap().sample(rng);
                let t = -80.0f64;
                truth.push(t as f32);
                mean.push((t + e) as f32);
                spread.push(reported as f32);
                distance.push(d);
            }
            (mean, spread, truth, distance)
        };
        let (m, s, t, d) = draw(&mut rng, 40_000);
        let mut set = ScoreSet::new();
        set.add(&m, &s, &t, &d, &vec![true; m.len()]);
        let c = set.fit(
            CompletionMethod::Kriging,
            None,
            (64, 64, 8.0),
            "test".into(),
        );
        let (m2, s2, t2, d2) = draw(&mut rng, 40_000);
        for confidence in [0.8, 0.95, 0.99] {
            let level = Confidence::new(confidence).unwrap();
            let lower = c.lower_bound(&m2, &s2, &d2, level).unwrap();
            for b in 0..DISTANCE_BINS_CELLS.len() {
                let cells: Vec<usize> = (0..m2.len())
                    .filter(|&i| bin_of(d2[i] as f64) == b)
                    .collect();
                let held = cells.iter().filter(|&&i| t2[i] >= lower[i]).count() as f64
                    / cells.len() as f64;
                let n = cells.len() as f64;
                let noise = 4.0 * (confidence * (1.0 - confidence) / n).sqrt() + 1.0 / n;
                assert!(
                    (held - confidence).abs() <= noise,
                    "bin {b} at {confidence}: held on {held:.4} of {n} cells"
                );
            }
        }
    }

    /// The finite-sample rank: with n scores the bound is the ⌈(n+1)c⌉-th smallest, +∞ when the
    /// level asks for more scores than there are; stored order statistics round up.
    #[test]
    fn quantiles_by_hand() {
        let bin = ScoreBin::from_scores(1.0, vec![5.0, 1.0, 3.0, 2.0, 4.0]);
        assert_eq!(bin.quantile(0.5), 3.0); // ⌈6·0.5⌉ = 3
        assert_eq!(bin.quantile(0.8), 5.0); // ⌈4.8⌉ = 5
        assert!(bin.quantile(0.9).is_infinite()); // ⌈5.4⌉ = 6 > 5
        let many = ScoreBin::from_scores(1.0, (0..10_000).map(|k| k as f64).collect());
        assert_eq!(many.order_statistics.len(), STORED_LEVELS);
        // ⌈10001·0.95⌉ = 9501 → value 9500; stored rounding may only raise it, by < n/S.
        let q = many.quantile(0.95);
        assert!((9500.0..9505.0).contains(&q), "{q}");
    }

    #[test]
    fn a_file_for_other_weights_or_another_cell_size_is_refused() {
        let dir = std::env::temp_dir().join(format!("ckmfly-conformal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut set = ScoreSet::new();
        set.add(&[1.0], &[1.0], &[0.0], &[0.0], &[true]);
        let c = set.fit(
            CompletionMethod::GeoUnet,
            Some(7),
            (64, 64, 8.0),
            "x".into(),
        );
        std::fs::write(dir.join(CONFORMAL_FILE), serde_json::to_string(&c).unwrap()).unwrap();
        assert!(Conformal::load(&dir, CompletionMethod::GeoUnet, Some(7), (64, 64, 8.0)).is_ok());
        let refused = |method, crc, grid| match Conformal::load(&dir, method, crc, grid) {
            Err(CkmError::CalibrationMismatch { what, .. }) => what,
            other => panic!("{other:?}"),
        };
        let geo = CompletionMethod::GeoUnet;
        assert_eq!(refused(geo, Some(8), (64, 64, 8.0)), "weights (CRC-64)");
        // Another extent is fine, another cell size is not.
        assert!(Conformal::load(&dir, CompletionMethod::GeoUnet, Some(7), (32, 80, 8.0)).is_ok());
        assert_eq!(refused(geo, Some(7), (64, 64, 5.0)), "cells of");
        assert_eq!(
            refused(CompletionMethod::Kriging, Some(7), (64, 64, 8.0)),
            "method"
        );
        std::fs::remove_file(dir.join(CONFORMAL_FILE)).unwrap();
        assert!(matches!(
            Conformal::load(&dir, geo, Some(7), (64, 64, 8.0)),
            Err(CkmError::NoCalibration { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
