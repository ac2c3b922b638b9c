//! Joint draws of whole maps given the data: what the truth may be, jointly over the cells a
//! corridor crosses, where the per-cell bound only says what each cell may be alone.
//!
//! Each draw is `mean − score · spread` per cell, the score drawn from the calibration's own
//! distribution of (mean − truth) / spread in the cell's distance bin ([`Conformal`]), and the
//! scores of different cells tied together by a Gaussian copula: a unit Gaussian field with
//! exponential correlation e^(−h/ℓ), pushed through Φ and the bin's empirical quantile. So every
//! cell's draws are calibrated exactly as the bound is, and neighbouring cells err together over
//! ℓ cells, which is what makes the minimum along a corridor a joint question. Measured cells
//! (distance below one cell) are the mean in every draw, as in the bound.
//!
//! The field is a sum of random Fourier features (Rahimi & Recht 2007): for the exponential
//! covariance in two dimensions the spectral density is a bivariate Cauchy of scale 1/ℓ, so
//! ω = g / (ℓ·|t|) with g ~ N(0, I₂), t ~ N(0, 1); Z(x) = √(2/M) Σ cos(ω·x + φ). Its covariance
//! is exact in expectation and the field Gaussian as M grows (tested against the known
//! correlation below); a draw costs two multiplications per cell and feature.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::conformal::{Conformal, ScoreBin, bin_of, effective_spread};
use crate::geo_pool::distance_to_nearest;

/// Fourier features per field: the field's marginal is within a few per cent of Gaussian in
/// its quantiles at this count (test below).
pub const FEATURES: usize = 256;

/// The correlation range the planner's draws use (cells), chosen with scenario P0's rule on
/// validation cities (2, 4 and 8 tried; BENCHMARKS.md, "Scenario P0 on joint draws"). Not
/// fitted per map: the per-map variogram of the data describes the field, not the completion's
/// error.
pub const DEFAULT_RANGE_CELLS: f64 = 8.0;

/// The per-cell distribution of a draw's score (mean − truth) / spread.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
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
pub enum Marginal {
    /// The calibration's own scores in the cell's distance bin (heavy-tailed: the rare cells a
    /// completion misses by 20 dB and more come back in every large draw).
    Empirical,
    /// A normal of the bin's calibrated scale, q₉₅ / 1.645: the bound's level, light tails.
    Gaussian,
}

/// Draws of a completed map.
pub struct JointDraws<'a> {
    mean: &'a [f32],
    spread: &'a [f32],
    distance_cells: Vec<f32>,
    bins: &'a [ScoreBin],
    rows: usize,
    cols: usize,
    range_cells: f64,
    marginal: Marginal,
    /// Per bin, q₉₅ / z₉₅ (the Gaussian marginal's scale).
    gaussian_scale: Vec<f64>,
}

/// z of the normal's 95 % quantile.
const Z95: f64 = 1.644_853_6;

/// Why draws cannot be made.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DrawError {
    /// Mean, spread and observed mask differ in length from the grid.
    #[error("the map has {cells} cells, the grid {rows} × {cols}")]
    Grid {
        /// Cells given.
        cells: usize,
        /// Grid rows.
        rows: usize,
        /// Grid columns.
        cols: usize,
    },
    /// The correlation range is not a positive finite number of cells.
    #[error("the correlation range must be a positive number of cells, not {0}")]
    Range(f64),
    /// A distance bin of the calibration holds no scores.
    #[error("the calibration's distance bin {0} holds no scores")]
    EmptyBin(usize),
}

impl<'a> JointDraws<'a> {
    /// Draws of `mean` with `spread` (dB) on a `rows × cols` grid whose measured cells are
    /// `observed`, calibrated by `conformal`, correlated over `range_cells`.
    pub fn new(
        mean: &'a [f32],
        spread: &'a [f32],
        observed: &[bool],
        (rows, cols): (usize, usize),
        conformal: &'a Conformal,
        range_cells: f64,
    ) -> Result<Self, DrawError> {
        let cells = rows * cols;
        if [mean.len(), spread.len(), observed.len()]
            .iter()
            .any(|&n| n != cells)
        {
            return Err(DrawError::Grid {
                cells: mean.len(),
                rows,
                cols,
            });
        }
        if !(range_cells.is_finite() && range_cells > 0.0) {
            return Err(DrawError::Range(range_cells));
        }
        if let Some(b) = conformal
            .bins
            .iter()
            .position(|b| b.order_statistics.is_empty())
        {
            return Err(DrawError::EmptyBin(b));
        }
        Ok(JointDraws {
            mean,
            spread,
            distance_cells: distance_to_nearest(observed, rows, cols),
            bins: &conformal.bins,
            rows,
            cols,
            range_cells,
            marginal: Marginal::Empirical,
            gaussian_scale: conformal
                .bins
                .iter()
                .map(|b| {
                    b.quantile(0.95)
                        .min(b.order_statistics[b.order_statistics.len() - 1])
                        / Z95
                })
                .collect(),
        })
    }

    /// The same draws with scores from `marginal`.
    pub fn with_marginal(mut self, marginal: Marginal) -> Self {
        self.marginal = marginal;
        self
    }

    /// Draw `seed` of the map (dBm; the mean's NaN cells stay NaN).
    pub fn draw(&self, seed: u64) -> Vec<f32> {
        let field = unit_field(self.rows, self.cols, self.range_cells, seed);
        (0..self.rows * self.cols)
            .map(|i| {
                let m = self.mean[i];
                let d = self.distance_cells[i];
                if !m.is_finite() || d < 1.0 {
                    return m;
                }
                let bin = bin_of(d as f64);
                let score = match self.marginal {
                    Marginal::Empirical => {
                        empirical_quantile(&self.bins[bin], standard_normal_cdf(field[i] as f64))
                    }
                    Marginal::Gaussian => field[i] as f64 * self.gaussian_scale[bin],
                };
                (m as f64 - score * effective_spread(self.spread[i] as f64)) as f32
            })
            .collect()
    }

    /// `count` draws, seeded `seed`, `seed + 1`, ….
    pub fn draws(&self, count: usize, seed: u64) -> Vec<Vec<f32>> {
        (0..count as u64)
            .map(|k| self.draw(seed.wrapping_add(k)))
            .collect()
    }
}

/// A unit-variance Gaussian field on `rows × cols` cells with correlation e^(−h/`range_cells`),
/// h in cells (random Fourier features, seeded).
pub fn unit_field(rows: usize, cols: usize, range_cells: f64, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut field = vec![0.0f64; rows * cols];
    for _ in 0..FEATURES {
        let t: f64 = StandardNormal.sample(&mut rng);
        let (gx, gy): (f64, f64) = (
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        );
        let scale = 1.0 / (range_cells * t.abs().max(1e-12));
        let (wx, wy) = (gx * scale, gy * scale);
        let phase: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        // Along a row the phase grows by wx per cell: rotate instead of calling cos per cell.
        let (step_sin, step_cos) = wx.sin_cos();
        for r in 0..rows {
            let (mut s, mut c) = (wy * r as f64 + phase).sin_cos();
            for v in &mut field[r * cols..(r + 1) * cols] {
                *v += c;
                (s, c) = (s * step_cos + c * step_sin, c * step_cos - s * step_sin);
            }
        }
    }
    let norm = (2.0 / FEATURES as f64).sqrt();
    field.into_iter().map(|v| (v * norm) as f32).collect()
}

/// The score at probability `u` of a bin's stored order statistics (a step function).
fn empirical_quantile(bin: &ScoreBin, u: f64) -> f64 {
    let stats = &bin.order_statistics;
    let k = ((u * stats.len() as f64) as usize).min(stats.len() - 1);
    stats[k]
}

/// Φ(x), the standard normal distribution function, through libm's erfc (accurate in both
/// tails, where 1 + erf would cancel).
pub fn standard_normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::CompletionMethod;
    use crate::conformal::ScoreSet;

    /// The field's correlation at lags 0, ℓ/2, ℓ, 2ℓ is e^(−h/ℓ) (the known Gaussian field),
    /// averaged over many draws; its marginal quantiles are the standard normal's.
    #[test]
    fn the_field_has_the_exponential_correlation_it_was_asked_for() {
        let (rows, cols, range) = (32usize, 32usize, 4.0);
        let draws = 400;
        let lags = [0usize, 2, 4, 8];
        let mut products = [0.0f64; 4];
        let mut pairs = [0usize; 4];
        let mut values = Vec::new();
        for seed in 0..draws {
            let f = unit_field(rows, cols, range, seed);
            for r in 0..rows {
                for c in 0..cols {
                    for (k, &lag) in lags.iter().enumerate() {
                        if c + lag < cols {
                            products[k] += f64::from(f[r * cols + c] * f[r * cols + c + lag]);
                            pairs[k] += 1;
                        }
                    }
                }
            }
            values.push(f64::from(f[17 * cols + 9]));
        }
        for (k, &lag) in lags.iter().enumerate() {
            let correlation = products[k] / pairs[k] as f64;
            let expected = (-(lag as f64) / range).exp();
            assert!(
                (correlation - expected).abs() < 0.06,
                "lag {lag}: correlation {correlation:.3}, expected {expected:.3}"
            );
        }
        values.sort_by(f64::total_cmp);
        let at = |p: f64| values[(p * values.len() as f64) as usize];
        assert!((at(0.5)).abs() < 0.15, "median {}", at(0.5));
        assert!((at(0.05) + 1.645).abs() < 0.25, "5 % quantile {}", at(0.05));
        assert!(
            (at(0.95) - 1.645).abs() < 0.25,
            "95 % quantile {}",
            at(0.95)
        );
    }

    #[test]
    fn the_normal_distribution_function_by_hand() {
        assert!((standard_normal_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((standard_normal_cdf(1.644_853_6) - 0.95).abs() < 1e-6);
        assert!((standard_normal_cdf(-1.959_964) - 0.025).abs() < 1e-6);
    }

    /// A calibration fitted on a known error model (truth = mean − 2·z, z standard normal,
    /// spread 2 dB): each unobserved cell's draws have that model's quantiles, measured cells
    /// are the mean in every draw, and NaN cells stay NaN.
    #[test]
    fn draws_are_calibrated_per_cell_and_pinned_at_the_data() {
        let (rows, cols) = (16usize, 16usize);
        let n = rows * cols;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut set = ScoreSet::new();
        let mut observed = vec![false; n];
        observed[0] = true;
        let distance: Vec<f32> = distance_to_nearest(&observed, rows, cols);
        for _ in 0..200 {
            let mean = vec![-80.0f32; n];
            let spread = vec![2.0f32; n];
            let truth: Vec<f32> = (0..n)
                .map(|_| {
                    -80.0 - 2.0 * Distribution::<f64>::sample(&StandardNormal, &mut rng) as f32
                })
                .collect();
            let unobserved: Vec<bool> = observed.iter().map(|o| !o).collect();
            set.add(&mean, &spread, &truth, &distance, &unobserved);
        }
        let conformal = set.fit(
            CompletionMethod::Kriging,
            None,
            (16, 16, 8.0),
            "test".into(),
        );
        let mut mean = vec![-80.0f32; n];
        mean[5] = f32::NAN;
        let spread = vec![2.0f32; n];
        let draws = JointDraws::new(&mean, &spread, &observed, (rows, cols), &conformal, 3.0)
            .unwrap()
            .draws(600, 11);
        assert!(draws.iter().all(|d| d[0] == -80.0 && d[5].is_nan()));
        let mut cell: Vec<f32> = draws.iter().map(|d| d[200]).collect();
        cell.sort_by(f32::total_cmp);
        let at = |p: f64| cell[(p * cell.len() as f64) as usize];
        // Truth = −80 − 2z: 5 % quantile −83.29, median −80.
        assert!((at(0.05) + 83.29).abs() < 0.5, "5 % quantile {}", at(0.05));
        assert!((at(0.5) + 80.0).abs() < 0.3, "median {}", at(0.5));
        // Bad input is named.
        let short = vec![0.0f32; 3];
        assert_eq!(
            JointDraws::new(&short, &spread, &observed, (rows, cols), &conformal, 3.0).err(),
            Some(DrawError::Grid {
                cells: 3,
                rows,
                cols
            })
        );
        assert_eq!(
            JointDraws::new(&mean, &spread, &observed, (rows, cols), &conformal, 0.0).err(),
            Some(DrawError::Range(0.0))
        );
    }
}
