//! CKM completion from sparse observations: one interface, classical baselines. The learned
//! methods (regression UNet, conditional diffusion) implement it in `ckmfly-unet` (`ckmfly_unet::inference`).

use ckmfly_radio::map::RadioMap;

/// Sparse input: observed values (dBm, NaN where unobserved) and the no-fly mask to skip.
#[derive(Debug, Clone, PartialEq)]
pub struct Sparse<'a> {
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// K_raw: observed RSS (dBm), NaN elsewhere.
    pub observed_dbm: &'a [f32],
    /// Cells to fill (free cells); others stay NaN.
    pub fill: &'a [bool],
}

/// A method that completes a sparse CKM.
/// Dense map with its per-cell spread (dB; zero for deterministic methods and observed cells).
pub struct Completed {
    /// Mean RSS (dBm), NaN on no-fly cells.
    pub mean_dbm: Vec<f32>,
    /// Standard deviation across samples (dB).
    pub std_db: Vec<f32>,
}

impl Completed {
    /// Lower confidence bound mean − `z`·spread (dBm), what a cautious planner should assume.
    pub fn lower_bound_dbm(&self, z: f32) -> Vec<f32> {
        self.mean_dbm
            .iter()
            .zip(&self.std_db)
            .map(|(m, s)| m - z * s)
            .collect()
    }
}

pub trait Completion {
    /// Short name for tables.
    fn name(&self) -> &'static str;
    /// Whether the evaluation tables pair every other method against this one (ordinary
    /// kriging, the classical baseline).
    fn is_baseline(&self) -> bool {
        false
    }
    /// Dense map: observed cells keep their values, `fill` cells get estimates, others NaN.
    fn complete(&self, sparse: &Sparse<'_>) -> Vec<f32>;
    /// The map and a per-cell spread (dB) of its error: 0 where the method has none (nearest,
    /// IDW), the kriging deviation for the kriging methods.
    fn complete_with_std(&self, sparse: &Sparse<'_>) -> (Vec<f32>, Vec<f32>) {
        let mean = self.complete(sparse);
        let std = mean
            .iter()
            .map(|m| if m.is_finite() { 0.0 } else { f32::NAN })
            .collect();
        (mean, std)
    }
}

fn observed_points(s: &Sparse<'_>) -> Vec<(f64, f64, f64)> {
    s.observed_dbm
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .map(|(i, &v)| ((i / s.cols) as f64, (i % s.cols) as f64, v as f64))
        .collect()
}

fn fill_with(s: &Sparse<'_>, estimate: impl Fn(f64, f64) -> f64) -> Vec<f32> {
    (0..s.rows * s.cols)
        .map(|i| {
            let v = s.observed_dbm[i];
            if v.is_finite() {
                v
            } else if s.fill[i] {
                estimate((i / s.cols) as f64, (i % s.cols) as f64) as f32
            } else {
                f32::NAN
            }
        })
        .collect()
}

/// A completion method that also reads the city's geometry (surface heights, stations) as
/// per-cell features of the same grid.
pub trait GeoCompletion {
    /// Short name for tables.
    fn name(&self) -> &'static str;
    /// Dense map (dBm) on the fill cells, NaN elsewhere.
    fn complete(&self, sparse: &Sparse<'_>, inputs: &crate::geometry::GeoInputs) -> Vec<f32>;
}

/// Nearest observed cell (Euclidean in cells; ties to the first).
pub struct NearestNeighbour;

impl Completion for NearestNeighbour {
    fn name(&self) -> &'static str {
        "nearest"
    }
    fn complete(&self, s: &Sparse<'_>) -> Vec<f32> {
        let points = observed_points(s);
        fill_with(s, |r, c| {
            points
                .iter()
                .min_by(|a, b| {
                    ((a.0 - r).powi(2) + (a.1 - c).powi(2))
                        .total_cmp(&((b.0 - r).powi(2) + (b.1 - c).powi(2)))
                })
                .map_or(f64::NAN, |p| p.2)
        })
    }
}

/// Inverse-distance weighting, weight 1/d^power over every observed cell.
pub struct InverseDistance {
    /// Exponent (2 is the usual choice).
    pub power: f64,
}

impl Completion for InverseDistance {
    fn name(&self) -> &'static str {
        "idw"
    }
    fn complete(&self, s: &Sparse<'_>) -> Vec<f32> {
        let points = observed_points(s);
        fill_with(s, |r, c| {
            let (mut num, mut den) = (0.0, 0.0);
            for p in &points {
                let w = ((p.0 - r).powi(2) + (p.1 - c).powi(2)).powf(-self.power / 2.0);
                num += w * p.2;
                den += w;
            }
            if den > 0.0 { num / den } else { f64::NAN }
        })
    }
}

/// RMSE (dB) over cells that are free in `truth` and unobserved in `sparse`.
pub fn rmse_unobserved(estimate: &[f32], truth: &RadioMap, sparse: &Sparse<'_>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for ((&e, &t), &o) in estimate.iter().zip(&truth.rss_dbm).zip(sparse.observed_dbm) {
        if t.is_finite() && !o.is_finite() {
            sum += (e as f64 - t as f64).powi(2);
            n += 1;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Median absolute error (dB) of `estimate` on the unobserved free cells of `truth`: the
/// typical cell's error, which a few cells far off (shadow edges, ray-tracer speckle) cannot
/// move as they move the RMSE.
pub fn median_abs_error_unobserved(estimate: &[f32], truth: &RadioMap, sparse: &Sparse<'_>) -> f64 {
    let mut errors: Vec<f64> = estimate
        .iter()
        .zip(&truth.rss_dbm)
        .zip(sparse.observed_dbm)
        .filter(|((_, t), o)| t.is_finite() && !o.is_finite())
        .map(|((&e, &t), _)| (e as f64 - t as f64).abs())
        .collect();
    if errors.is_empty() {
        return f64::NAN;
    }
    errors.sort_by(f64::total_cmp);
    let n = errors.len();
    if n % 2 == 1 {
        errors[n / 2]
    } else {
        0.5 * (errors[n / 2 - 1] + errors[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_shared::grid::GridSpec;

    #[test]
    fn known_answers_on_a_tiny_grid() {
        // 1 × 5: observed −60 at col 0 and −80 at col 4.
        let observed = [-60.0, f32::NAN, f32::NAN, f32::NAN, -80.0];
        let fill = [true; 5];
        let s = Sparse {
            rows: 1,
            cols: 5,
            observed_dbm: &observed,
            fill: &fill,
        };
        assert_eq!(
            NearestNeighbour.complete(&s),
            vec![-60.0, -60.0, -60.0, -80.0, -80.0]
        );
        let idw = InverseDistance { power: 2.0 }.complete(&s);
        // Col 1: weights 1 and 1/9 → (−60 − 80/9) / (10/9) = −62.
        assert!((idw[1] + 62.0).abs() < 1e-4 && (idw[2] + 70.0).abs() < 1e-4);
        let truth = RadioMap {
            grid: GridSpec::square_cells(0, 0, 2, 5, 1000),
            rss_dbm: vec![-60.0, -64.0, -70.0, -76.0, -80.0],
        };
        // Unobserved cols 1..=3: NN errors 4, 10, 4 → RMSE √(132/3).
        let nn = NearestNeighbour.complete(&s);
        assert!((rmse_unobserved(&nn, &truth, &s) - (132.0f64 / 3.0).sqrt()).abs() < 1e-9);
        // Errors 4, 10, 4: the median is 4 where the RMSE is 6.6.
        assert_eq!(median_abs_error_unobserved(&nn, &truth, &s), 4.0);
    }

    #[test]
    fn no_fly_cells_stay_unknown() {
        let observed = [-60.0, f32::NAN, f32::NAN];
        let fill = [true, false, true];
        let s = Sparse {
            rows: 1,
            cols: 3,
            observed_dbm: &observed,
            fill: &fill,
        };
        let out = InverseDistance { power: 2.0 }.complete(&s);
        assert!(out[1].is_nan() && out[2] == -60.0);
    }
}

/// Ordinary kriging with an exponential variogram γ(h) = nugget + sill·(1 − e^(−h/range)),
/// fitted to the empirical semivariogram of the observations (15 bins up to half the grid
/// diagonal; range by grid search, nugget and sill by least squares). The (n+1)² system is
/// inverted once with nalgebra; each cell then costs one matrix–vector product.
pub struct OrdinaryKriging {
    /// Most observations used (a random subset beyond it keeps the system small).
    pub max_points: usize,
}

/// Fitted variogram parameters (cells, dB²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variogram {
    /// Nugget (dB²).
    pub nugget: f64,
    /// Partial sill (dB²).
    pub sill: f64,
    /// Range (cells).
    pub range: f64,
}

impl Variogram {
    /// γ(h).
    pub fn gamma(&self, h: f64) -> f64 {
        if h <= 0.0 {
            0.0
        } else {
            self.nugget + self.sill * (1.0 - (-h / self.range).exp())
        }
    }

    /// Least-squares fit to the empirical semivariogram of `points` (row, col, value).
    pub fn fit(points: &[(f64, f64, f64)], max_lag: f64) -> Variogram {
        const BINS: usize = 15;
        let mut sum = [0.0f64; BINS];
        let mut count = [0usize; BINS];
        for (i, a) in points.iter().enumerate() {
            for b in &points[i + 1..] {
                let h = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
                let bin = (h / max_lag * BINS as f64) as usize;
                if bin < BINS {
                    sum[bin] += 0.5 * (a.2 - b.2).powi(2);
                    count[bin] += 1;
                }
            }
        }
        let bins: Vec<(f64, f64, f64)> = (0..BINS)
            .filter(|&k| count[k] > 0)
            .map(|k| {
                (
                    (k as f64 + 0.5) * max_lag / BINS as f64,
                    sum[k] / count[k] as f64,
                    count[k] as f64,
                )
            })
            .collect();
        let variance = {
            let n = points.len().max(1) as f64;
            let mean = points.iter().map(|p| p.2).sum::<f64>() / n;
            points.iter().map(|p| (p.2 - mean).powi(2)).sum::<f64>() / n
        };
        let mut best = (
            f64::INFINITY,
            Variogram {
                nugget: 0.0,
                sill: variance.max(1e-6),
                range: max_lag / 3.0,
            },
        );
        for step in 1..=60 {
            let range = max_lag * step as f64 / 60.0;
            // Weighted least squares for (nugget, sill) with basis (1, 1 − e^(−h/r)).
            let (mut s11, mut s12, mut s22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for &(h, g, w) in &bins {
                let f = 1.0 - (-h / range).exp();
                s11 += w;
                s12 += w * f;
                s22 += w * f * f;
                b1 += w * g;
                b2 += w * f * g;
            }
            let det = s11 * s22 - s12 * s12;
            if det.abs() < 1e-12 {
                continue;
            }
            let nugget = ((s22 * b1 - s12 * b2) / det).max(0.0);
            let sill = ((s11 * b2 - s12 * b1) / det).max(1e-6);
            let v = Variogram {
                nugget,
                sill,
                range,
            };
            let err: f64 = bins
                .iter()
                .map(|&(h, g, w)| w * (v.gamma(h) - g).powi(2))
                .sum();
            if err < best.0 {
                best = (err, v);
            }
        }
        best.1
    }
}

impl Completion for OrdinaryKriging {
    fn name(&self) -> &'static str {
        "kriging"
    }
    fn is_baseline(&self) -> bool {
        true
    }
    fn complete(&self, s: &Sparse<'_>) -> Vec<f32> {
        self.kriging_with_std(s).0
    }
    fn complete_with_std(&self, s: &Sparse<'_>) -> (Vec<f32>, Vec<f32>) {
        self.kriging_with_std(s)
    }
}

impl OrdinaryKriging {
    /// The kriged estimate (dBm) and its kriging standard deviation (dB): σ²(x₀) =
    /// Σ λᵢ γ(xᵢ, x₀) + μ, with λ the weights and μ the Lagrange multiplier of the ordinary
    /// kriging system. Observed cells keep their value with the nugget's deviation √c₀ (what a
    /// re-measurement would scatter by); cells off the fill mask are NaN in both.
    pub fn kriging_with_std(&self, s: &Sparse<'_>) -> (Vec<f32>, Vec<f32>) {
        use nalgebra::{DMatrix, DVector};
        let mut points = observed_points(s);
        if points.len() > self.max_points {
            // Deterministic thinning: every k-th point.
            let k = points.len().div_ceil(self.max_points);
            points = points.into_iter().step_by(k).collect();
        }
        let n = points.len();
        if n == 0 {
            let nan = fill_with(s, |_, _| f64::NAN);
            return (nan.clone(), nan);
        }
        let max_lag = 0.5 * ((s.rows * s.rows + s.cols * s.cols) as f64).sqrt();
        let v = Variogram::fit(&points, max_lag);
        let dist =
            |a: &(f64, f64, f64), r: f64, c: f64| ((a.0 - r).powi(2) + (a.1 - c).powi(2)).sqrt();
        let mut a = DMatrix::<f64>::zeros(n + 1, n + 1);
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = v.gamma(dist(&points[i], points[j].0, points[j].1));
            }
            a[(i, n)] = 1.0;
            a[(n, i)] = 1.0;
        }
        let Some(inverse) = a
            .clone()
            .try_inverse()
            .or_else(|| a.pseudo_inverse(1e-9).ok())
        else {
            // A singular system: IDW's estimate, and the field's own spread as the deviation.
            let mean = InverseDistance { power: 2.0 }.complete(s);
            let sd = (v.nugget + v.sill).sqrt();
            let std = fill_with(s, |_, _| sd);
            return (mean, std);
        };
        let values = DVector::from_iterator(n, points.iter().map(|p| p.2));
        let solve = |r: f64, c: f64| -> (f64, f64) {
            let mut rhs = DVector::<f64>::zeros(n + 1);
            for (i, p) in points.iter().enumerate() {
                rhs[i] = v.gamma(dist(p, r, c));
            }
            rhs[n] = 1.0;
            let weights = &inverse * &rhs;
            let estimate = weights.rows(0, n).dot(&values);
            let variance = weights.rows(0, n).dot(&rhs.rows(0, n)) + weights[n];
            (estimate, variance.max(0.0).sqrt())
        };
        let mean = fill_with(s, |r, c| solve(r, c).0);
        let nugget_sd = v.nugget.sqrt() as f32;
        let std = (0..s.rows * s.cols)
            .map(|i| {
                if s.observed_dbm[i].is_finite() {
                    nugget_sd
                } else if s.fill[i] {
                    solve((i / s.cols) as f64, (i % s.cols) as f64).1 as f32
                } else {
                    f32::NAN
                }
            })
            .collect();
        (mean, std)
    }
}

#[cfg(test)]
mod kriging_tests {
    use super::*;

    /// The kriging deviation against the closed forms of ordinary kriging: with one datum,
    /// σ² = 2γ(h); midway between two data d apart, λ = ½ each and σ² = 2γ(d/2) − γ(d)/2.
    #[test]
    fn the_kriging_spread_matches_its_closed_form() {
        // Three observations on a 1 × 9 strip: too few to fit, so fix the variogram by
        // checking against the fitted one the method reports through its output.
        let (rows, cols) = (1usize, 9usize);
        let mut observed = vec![f32::NAN; cols];
        observed[2] = -70.0;
        observed[6] = -80.0;
        let fill = vec![true; cols];
        let s = Sparse {
            rows,
            cols,
            observed_dbm: &observed,
            fill: &fill,
        };
        let points = observed_points(&s);
        let max_lag = 0.5 * ((rows * rows + cols * cols) as f64).sqrt();
        let v = Variogram::fit(&points, max_lag);
        let (mean, std) = OrdinaryKriging { max_points: 600 }.kriging_with_std(&s);
        // Midway (column 4), 2 cells from each datum, 4 apart.
        let mid = 2.0 * v.gamma(2.0) - v.gamma(4.0) / 2.0;
        assert!(
            (std[4] as f64 - mid.sqrt()).abs() < 1e-4,
            "{} vs {}",
            std[4],
            mid.sqrt()
        );
        assert!((mean[4] + 75.0).abs() < 1e-4, "{}", mean[4]);
        // Observed cells keep their value, with the nugget's deviation.
        assert_eq!(mean[2], -70.0);
        assert!((std[2] as f64 - v.nugget.sqrt()).abs() < 1e-6);
        // One datum: σ² = 2γ(h).
        let mut one = vec![f32::NAN; cols];
        one[0] = -60.0;
        let s1 = Sparse {
            observed_dbm: &one,
            ..s
        };
        let v1 = Variogram::fit(&observed_points(&s1), max_lag);
        let (_, std1) = OrdinaryKriging { max_points: 600 }.kriging_with_std(&s1);
        for (h, sd) in std1.iter().enumerate().skip(1) {
            let want = (2.0 * v1.gamma(h as f64)).sqrt();
            assert!((*sd as f64 - want).abs() < 1e-4, "h {h}: {sd} vs {want}");
        }
    }

    #[test]
    fn kriging_interpolates_a_smooth_field_better_than_nearest() {
        // Smooth field on 24 × 24: a plane plus a bump; 40 observations on a jittered lattice.
        let (rows, cols) = (24usize, 24usize);
        let truth: Vec<f32> = (0..rows * cols)
            .map(|i| {
                let (r, c) = ((i / cols) as f32, (i % cols) as f32);
                -60.0 - 0.8 * r - 0.5 * c
                    + 6.0 * (-((r - 12.0).powi(2) + (c - 8.0).powi(2)) / 30.0).exp()
            })
            .collect();
        let observed: Vec<f32> = truth
            .iter()
            .enumerate()
            .map(|(i, &v)| if (i * 7919) % 14 == 0 { v } else { f32::NAN })
            .collect();
        let fill = vec![true; rows * cols];
        let s = Sparse {
            rows,
            cols,
            observed_dbm: &observed,
            fill: &fill,
        };
        let map = RadioMap {
            grid: ckmfly_shared::grid::GridSpec::square_cells(0, 0, rows as u16, cols as u16, 1000),
            rss_dbm: truth,
        };
        let k = rmse_unobserved(&OrdinaryKriging { max_points: 500 }.complete(&s), &map, &s);
        let nn = rmse_unobserved(&NearestNeighbour.complete(&s), &map, &s);
        assert!(k < 0.5 * nn, "kriging {k} vs nearest {nn}");
        // Exact at the data points.
        let out = OrdinaryKriging { max_points: 500 }.complete(&s);
        assert!(
            out.iter()
                .zip(&observed)
                .all(|(o, v)| !v.is_finite() || o == v)
        );
    }

    #[test]
    fn variogram_fit_recovers_the_model_a_gaussian_field_was_drawn_from() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        // The oracle: fields drawn from a known covariance (exponential, sill 9 dB², range 4
        // cells, nugget 1 dB²) by a Cholesky factor on a 20 × 20 grid; the fit sees only the
        // samples. Averaged over 12 fields, as one field's empirical variogram is noisy.
        let truth = Variogram {
            nugget: 1.0,
            sill: 9.0,
            range: 4.0,
        };
        let n_side = 20usize;
        let n = n_side * n_side;
        let cell = |i: usize| ((i / n_side) as f64, (i % n_side) as f64);
        let covariance = nalgebra::DMatrix::<f64>::from_fn(n, n, |i, j| {
            let (a, b) = (cell(i), cell(j));
            let h = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
            truth.sill * (-h / truth.range).exp() + if i == j { truth.nugget } else { 0.0 }
        });
        let factor = covariance.cholesky().expect("positive definite").l();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let max_lag = 0.5 * ((2 * n_side * n_side) as f64).sqrt();
        let fields = 12;
        let (mut nugget, mut sill, mut range) = (0.0, 0.0, 0.0);
        for _ in 0..fields {
            let z = nalgebra::DVector::<f64>::from_fn(n, |_, _| StandardNormal.sample(&mut rng));
            let field = &factor * z;
            let points: Vec<(f64, f64, f64)> =
                (0..n).map(|i| (cell(i).0, cell(i).1, field[i])).collect();
            let fit = Variogram::fit(&points, max_lag);
            nugget += fit.nugget / fields as f64;
            sill += fit.sill / fields as f64;
            range += fit.range / fields as f64;
        }
        // Tolerances for the mean of 12 fits on a 20 × 20 window: one field's fit varies widely
        // (range 1.4–14 cells, sill 3–17 dB² on these seeds), and a window five ranges wide
        // under-estimates the sill (the field's own mean is removed), so the sill and range are
        // checked within 35 %, the nugget within 1 dB² (measured: 8.0, 4.7, 1.2).
        assert!((sill - truth.sill).abs() < 0.35 * truth.sill, "sill {sill}");
        assert!(
            (range - truth.range).abs() < 0.35 * truth.range,
            "range {range}"
        );
        assert!((nugget - truth.nugget).abs() < 1.0, "nugget {nugget}");
        assert_eq!(truth.gamma(0.0), 0.0);
    }
}
