//! Completion quality on maps training never saw: held-out procedural seeds (≥ 1,000,000) and
//! the ray-traced fixtures. Metrics on unobserved free cells: RMSE (dB); NMSE = Σ(ŷ − y)² /
//! Σ(y − ȳ)² (fraction of the map's variance left unexplained); SSIM on 7×7 windows lying wholly
//! on free cells, with L = the true map's dynamic range.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::cases::{Case, sources};
use crate::complete::{
    Completion, GeoCompletion, Sparse, median_abs_error_unobserved, rmse_unobserved,
};
use crate::data::{MaskKind, draw_mask};
use crate::geometry::GeoInputs;
use crate::measure::MeasurementNoise;
use ckmfly_radio::map::RadioMap;
use ckmfly_types::stats::mean_ci95;

/// A map with some cells observed: the mask, K_raw (NaN where unobserved) and the free cells.
pub struct Observation {
    /// Observed cells.
    pub mask: Vec<bool>,
    /// Observed RSS (dBm), NaN elsewhere.
    pub observed_dbm: Vec<f32>,
    /// Free (flyable, known) cells of the true map.
    pub free: Vec<bool>,
    rows: usize,
    cols: usize,
}

impl Observation {
    /// Draws the observed cells of `map` with [`draw_mask`], measured exactly.
    pub fn draw(map: &RadioMap, coverage: f64, kind: MaskKind, rng: &mut impl rand::Rng) -> Self {
        Self::draw_measured(map, coverage, kind, &MeasurementNoise::EXACT, rng)
    }

    /// Draws the observed cells of `map` with [`draw_mask`], measured as `noise` says (the
    /// exact model draws nothing more from `rng` than [`Observation::draw`]).
    pub fn draw_measured(
        map: &RadioMap,
        coverage: f64,
        kind: MaskKind,
        noise: &MeasurementNoise,
        rng: &mut impl rand::Rng,
    ) -> Self {
        let mask = draw_mask(map, coverage, kind, rng);
        let observed_dbm = noise.measure(map, &mask, rng);
        Observation {
            mask,
            observed_dbm,
            free: map.free_mask(),
            rows: map.rows(),
            cols: map.cols(),
        }
    }

    /// The sparse input the completion methods take.
    pub fn sparse(&self) -> Sparse<'_> {
        Sparse {
            rows: self.rows,
            cols: self.cols,
            observed_dbm: &self.observed_dbm,
            fill: &self.free,
        }
    }
}

/// Fraction of variance unexplained on unobserved free cells.
pub fn nmse_unobserved(estimate: &[f32], truth: &RadioMap, observed: &[f32]) -> f64 {
    let cells: Vec<(f64, f64)> = estimate
        .iter()
        .zip(&truth.rss_dbm)
        .zip(observed)
        .filter(|((_, t), o)| t.is_finite() && !o.is_finite())
        .map(|((&e, &t), _)| (e as f64, t as f64))
        .collect();
    let mean = cells.iter().map(|c| c.1).sum::<f64>() / cells.len().max(1) as f64;
    let err: f64 = cells.iter().map(|(e, t)| (e - t).powi(2)).sum();
    let var: f64 = cells.iter().map(|(_, t)| (t - mean).powi(2)).sum();
    if var > 0.0 { err / var } else { f64::NAN }
}

/// How well a method's per-cell spread describes its own error, on unobserved free cells.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Cells scored.
    pub cells: usize,
    /// RMSE of the mean (dB).
    pub rmse_db: f64,
    /// Root-mean-square predicted spread (dB); equal to `rmse_db` when calibrated.
    pub rms_spread_db: f64,
    /// Fraction of cells whose true RSS is at or above the lower bound mean − z·spread.
    pub lower_bound_coverage: f64,
    /// Pearson correlation between |error| and spread (does the spread find the bad cells?).
    pub error_spread_correlation: f64,
}

/// Scores `mean_dbm` ± `std_db` against `truth` with the bound mean − `z`·spread.
pub fn calibration(
    mean_dbm: &[f32],
    std_db: &[f32],
    truth: &RadioMap,
    observed: &[f32],
    z: f64,
) -> Calibration {
    let cells: Vec<(f64, f64)> = mean_dbm
        .iter()
        .zip(std_db)
        .zip(&truth.rss_dbm)
        .zip(observed)
        .filter(|(((m, _), t), o)| t.is_finite() && m.is_finite() && !o.is_finite())
        .map(|(((&m, &s), &t), _)| (m as f64 - t as f64, s as f64))
        .collect();
    let n = cells.len().max(1) as f64;
    let abs_err: Vec<f64> = cells.iter().map(|c| c.0.abs()).collect();
    let mean_abs = abs_err.iter().sum::<f64>() / n;
    let mean_spread = cells.iter().map(|c| c.1).sum::<f64>() / n;
    let (mut cov, mut var_e, mut var_s) = (0.0, 0.0, 0.0);
    for (e, (_, s)) in abs_err.iter().zip(&cells) {
        cov += (e - mean_abs) * (s - mean_spread);
        var_e += (e - mean_abs).powi(2);
        var_s += (s - mean_spread).powi(2);
    }
    Calibration {
        cells: cells.len(),
        rmse_db: (cells.iter().map(|c| c.0 * c.0).sum::<f64>() / n).sqrt(),
        rms_spread_db: (cells.iter().map(|c| c.1 * c.1).sum::<f64>() / n).sqrt(),
        // error = mean − truth, so truth ≥ mean − z·s ⇔ error ≤ z·s.
        lower_bound_coverage: cells.iter().filter(|(e, s)| *e <= z * s).count() as f64 / n,
        error_spread_correlation: if var_e > 0.0 && var_s > 0.0 {
            cov / (var_e * var_s).sqrt()
        } else {
            f64::NAN
        },
    }
}

/// Mean SSIM over 7×7 windows wholly on free cells.
pub fn ssim(estimate: &[f32], truth: &RadioMap) -> f64 {
    let (rows, cols) = (truth.rows(), truth.cols());
    let finite: Vec<f32> = truth
        .rss_dbm
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let range = finite.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b))
        - finite.iter().fold(f32::INFINITY, |a, &b| a.min(b));
    let (c1, c2) = ((0.01 * range as f64).powi(2), (0.03 * range as f64).powi(2));
    let (mut total, mut windows) = (0.0, 0usize);
    for r0 in 0..rows.saturating_sub(6) {
        for c0 in 0..cols.saturating_sub(6) {
            let idx: Vec<usize> = (0..49).map(|k| (r0 + k / 7) * cols + c0 + k % 7).collect();
            if idx
                .iter()
                .any(|&i| !truth.rss_dbm[i].is_finite() || !estimate[i].is_finite())
            {
                continue;
            }
            let (x, y): (Vec<f64>, Vec<f64>) = idx
                .iter()
                .map(|&i| (estimate[i] as f64, truth.rss_dbm[i] as f64))
                .unzip();
            let (mx, my) = (x.iter().sum::<f64>() / 49.0, y.iter().sum::<f64>() / 49.0);
            let vx = x.iter().map(|v| (v - mx).powi(2)).sum::<f64>() / 48.0;
            let vy = y.iter().map(|v| (v - my).powi(2)).sum::<f64>() / 48.0;
            let cov = x
                .iter()
                .zip(&y)
                .map(|(a, b)| (a - mx) * (b - my))
                .sum::<f64>()
                / 48.0;
            total += ((2.0 * mx * my + c1) * (2.0 * cov + c2))
                / ((mx * mx + my * my + c1) * (vx + vy + c2));
            windows += 1;
        }
    }
    if windows == 0 {
        f64::NAN
    } else {
        total / windows as f64
    }
}

/// Averages of one method on one setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Method.
    pub method: String,
    /// Whether it is the baseline the `vs_kriging` columns pair against.
    #[serde(default)]
    pub baseline: bool,
    /// "procedural" or the fixture scene.
    pub source: String,
    /// Fraction of free cells observed.
    pub coverage: f64,
    /// Mask kind.
    pub mask: MaskKind,
    /// Maps averaged.
    pub maps: usize,
    /// RMSE on unobserved free cells (dB), mean over maps.
    pub rmse_db: f64,
    /// Half-width of the 95 % interval of `rmse_db` over maps (dB; t quantile).
    #[serde(default)]
    pub rmse_ci95_db: f64,
    /// Median absolute error on the same cells (dB), mean over maps.
    #[serde(default)]
    pub median_abs_error_db: f64,
    /// Mean over maps of this method's RMSE minus kriging's on the same map and masks (dB;
    /// negative = better), when kriging is among the methods.
    #[serde(default)]
    pub vs_kriging_db: Option<f64>,
    /// Half-width of its 95 % interval (paired over maps).
    #[serde(default)]
    pub vs_kriging_ci95_db: Option<f64>,
    /// NMSE (variance unexplained).
    pub nmse: f64,
    /// SSIM.
    pub ssim: f64,
    /// Completion time per map (ms).
    pub time_ms: f64,
}

/// Per-map scores of one method.
#[derive(Default, Clone)]
struct Scores {
    rmse: Vec<f64>,
    median_abs: Vec<f64>,
    nmse: Vec<f64>,
    ssim: Vec<f64>,
    ms: Vec<f64>,
}

impl Scores {
    fn add(&mut self, estimate: &[f32], case: &Case, obs: &Observation, ms: f64) {
        let sparse = obs.sparse();
        self.rmse
            .push(rmse_unobserved(estimate, &case.map, &sparse));
        self.median_abs
            .push(median_abs_error_unobserved(estimate, &case.map, &sparse));
        self.nmse
            .push(nmse_unobserved(estimate, &case.map, &obs.observed_dbm));
        self.ssim.push(ssim(estimate, &case.map));
        self.ms.push(ms);
    }
}

/// A method of the table: one that completes the measurements alone, or one that also reads
/// the city's geometry.
#[derive(Clone, Copy)]
enum Entry<'a> {
    Sparse(&'a dyn Completion),
    /// With the geometry of every map of the source, in case order.
    Geo(&'a dyn GeoCompletion, &'a [GeoInputs]),
}

impl Entry<'_> {
    fn name(&self) -> &'static str {
        match self {
            Entry::Sparse(m) => m.name(),
            Entry::Geo(m, _) => m.name(),
        }
    }

    fn is_baseline(&self) -> bool {
        matches!(self, Entry::Sparse(m) if m.is_baseline())
    }

    /// The estimate on the source's map `k`.
    fn complete(&self, sparse: &Sparse<'_>, k: usize) -> Vec<f32> {
        match self {
            Entry::Sparse(m) => m.complete(sparse),
            Entry::Geo(m, inputs) => m.complete(sparse, &inputs[k]),
        }
    }
}

/// Runs every method on every case, coverage and mask (masks and measurements seeded per case
/// and setting, the same for every method), measured as `noise` says. The geometry methods run
/// on a source only where every map of it carries its geometry. Sources in order of first
/// appearance.
pub fn evaluate(
    cases: &[Case],
    methods: &[&dyn Completion],
    geo_methods: &[&dyn GeoCompletion],
    coverages: &[f64],
    masks: &[MaskKind],
    noise: &MeasurementNoise,
    seed: u64,
) -> Vec<Row> {
    let mut rows = Vec::new();
    for source in sources(cases) {
        let subset: Vec<&Case> = cases.iter().filter(|c| &c.source == source).collect();
        let inputs: Option<Vec<GeoInputs>> = (!geo_methods.is_empty())
            .then(|| {
                subset
                    .iter()
                    .map(|c| c.geometry.as_ref().map(GeoInputs::new))
                    .collect()
            })
            .flatten();
        let entries: Vec<Entry<'_>> = methods
            .iter()
            .map(|&m| Entry::Sparse(m))
            .chain(
                inputs
                    .iter()
                    .flat_map(|inputs| geo_methods.iter().map(move |&m| Entry::Geo(m, inputs))),
            )
            .collect();
        for &coverage in coverages {
            for &mask in masks {
                let mut scores = vec![Scores::default(); entries.len()];
                for (k, case) in subset.iter().enumerate() {
                    let mut rng = ChaCha8Rng::seed_from_u64(
                        seed ^ (k as u64 * 7919) ^ (coverage * 1e4) as u64 ^ (mask as u64) << 40,
                    );
                    let obs =
                        Observation::draw_measured(&case.map, coverage, mask, noise, &mut rng);
                    let sparse = obs.sparse();
                    for (entry, score) in entries.iter().zip(&mut scores) {
                        let start = Instant::now();
                        let estimate = entry.complete(&sparse, k);
                        let ms = start.elapsed().as_secs_f64() * 1e3;
                        score.add(&estimate, case, &obs, ms);
                    }
                }
                let kriging = entries.iter().position(Entry::is_baseline);
                for (entry, s) in entries.iter().zip(&scores) {
                    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
                    let (rmse, ci) = mean_ci95(&s.rmse);
                    let paired = kriging.map(|kr| {
                        let diffs: Vec<f64> = s
                            .rmse
                            .iter()
                            .zip(&scores[kr].rmse)
                            .map(|(a, b)| a - b)
                            .collect();
                        mean_ci95(&diffs)
                    });
                    rows.push(Row {
                        method: entry.name().into(),
                        baseline: entry.is_baseline(),
                        source: source.to_string(),
                        coverage,
                        mask,
                        maps: subset.len(),
                        rmse_db: rmse,
                        rmse_ci95_db: ci,
                        median_abs_error_db: mean(&s.median_abs),
                        vs_kriging_db: paired.map(|p| p.0),
                        vs_kriging_ci95_db: paired.map(|p| p.1),
                        nmse: mean(&s.nmse),
                        ssim: mean(&s.ssim),
                        time_ms: mean(&s.ms),
                    });
                }
            }
        }
    }
    rows
}

/// Markdown table of the rows.
pub fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| maps | coverage | mask | method | RMSE dB (95 % CI) | median abs. error dB | vs kriging dB (95 % CI) | NMSE | SSIM | ms/map |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in rows {
        let vs = match (r.vs_kriging_db, r.vs_kriging_ci95_db) {
            (Some(d), Some(ci)) if !r.baseline => format!("{d:+.2} ± {ci:.2}"),
            _ => "–".into(),
        };
        out.push_str(&format!(
            "| {} ×{} | {:.0} % | {:?} | {} | {:.2} ± {:.2} | {:.2} | {vs} | {:.3} | {:.3} | {:.1} |\n",
            r.source,
            r.maps,
            100.0 * r.coverage,
            r.mask,
            r.method,
            r.rmse_db,
            r.rmse_ci95_db,
            r.median_abs_error_db,
            r.nmse,
            r.ssim,
            r.time_ms
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_shared::grid::GridSpec;

    #[test]
    fn metrics_of_a_perfect_and_a_biased_estimate() {
        let rss: Vec<f32> = (0..256)
            .map(|i| -60.0 - (i % 16) as f32 - (i / 16) as f32 * 0.5)
            .collect();
        let truth = RadioMap {
            grid: GridSpec::square_cells(0, 0, 16, 16, 1000),
            rss_dbm: rss.clone(),
        };
        let observed = vec![f32::NAN; 256];
        assert!((ssim(&rss, &truth) - 1.0).abs() < 1e-12);
        assert_eq!(nmse_unobserved(&rss, &truth, &observed), 0.0);
        let biased: Vec<f32> = rss.iter().map(|v| v + 3.0).collect();
        let sparse = Sparse {
            rows: 16,
            cols: 16,
            observed_dbm: &observed,
            fill: &[true; 256],
        };
        assert!((rmse_unobserved(&biased, &truth, &sparse) - 3.0).abs() < 1e-6);
        assert!(ssim(&biased, &truth) < 1.0);
    }

    #[test]
    fn calibration_by_hand() {
        let truth = RadioMap {
            grid: GridSpec::square_cells(0, 0, 1, 4, 1000),
            rss_dbm: vec![-70.0, -70.0, -70.0, -70.0],
        };
        // Cell 0 observed (ignored); errors +1, −3, +4 with spreads 1, 1, 2.
        let observed = [-70.0, f32::NAN, f32::NAN, f32::NAN];
        let mean = [-70.0, -69.0, -73.0, -66.0];
        let std = [0.0, 1.0, 1.0, 2.0];
        let c = calibration(&mean, &std, &truth, &observed, 1.0);
        assert_eq!(c.cells, 3);
        assert!((c.rmse_db - (26.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((c.rms_spread_db - 2.0f64.sqrt()).abs() < 1e-12);
        // Bound holds where error ≤ spread: +1 ≤ 1 and −3 ≤ 1, not +4 ≤ 2.
        assert!((c.lower_bound_coverage - 2.0 / 3.0).abs() < 1e-12);
        // |error| 1, 3, 4 against spread 1, 1, 2: Σ products of deviations 4/3, Σ squares 14/3
        // and 2/3.
        let r = (4.0 / 3.0) / ((14.0f64 / 3.0) * (2.0 / 3.0)).sqrt();
        assert!((c.error_spread_correlation - r).abs() < 1e-12);
    }
}

#[cfg(test)]
mod calibration_tests {
    use super::*;
    use ckmfly_shared::grid::GridSpec;
    use rand::Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// The oracle: a truth drawn as mean + spread·N(0, 1) per cell, spreads varying over the
    /// map. A calibrated bound at z = 1.645 must cover 95 % of cells, the RMS spread must equal
    /// the RMSE, and |error| must correlate with the spread as for a half-normal scale
    /// family; observed and no-fly cells are not scored.
    #[test]
    fn scores_match_a_known_gaussian_error_model() {
        let n = 64 * 64;
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mean: Vec<f32> = (0..n).map(|i| -80.0 + (i % 64) as f32 * 0.2).collect();
        let spread: Vec<f32> = (0..n).map(|_| rng.random_range(0.5..6.0)).collect();
        let mut truth: Vec<f32> = mean
            .iter()
            .zip(&spread)
            .map(|(m, s)| {
                let z: f64 = StandardNormal.sample(&mut rng);
                m + s * z as f32
            })
            .collect();
        truth[0] = f32::NAN; // a no-fly cell
        let observed: Vec<f32> = (0..n)
            .map(|i| if i % 10 == 1 { truth[i] } else { f32::NAN })
            .collect();
        let truth = RadioMap {
            grid: GridSpec::square_cells(0, 0, 64, 64, 8_000),
            rss_dbm: truth,
        };
        let c = calibration(&mean, &spread, &truth, &observed, 1.645);
        assert_eq!(c.cells, n - 1 - (n + 8) / 10);
        // 3,686 cells: the coverage's standard error is √(0.95·0.05/3686) = 0.0036.
        assert!((c.lower_bound_coverage - 0.95).abs() < 0.012, "{c:?}");
        assert!((c.rms_spread_db / c.rmse_db - 1.0).abs() < 0.05, "{c:?}");
        // corr(σ|Z|, σ) = E|Z|·sd(σ) / √(E[σ²] − (2/π)·E[σ]²); σ ~ U(0.5, 6): 0.7979 · 1.5877 /
        // √(13.083 − 6.724) = 0.502.
        assert!((c.error_spread_correlation - 0.502).abs() < 0.04, "{c:?}");
        // A spread half as large covers what N(0,1) puts below 0.82: 79 %.
        let narrow: Vec<f32> = spread.iter().map(|s| s * 0.5).collect();
        let c = calibration(&mean, &narrow, &truth, &observed, 1.645);
        assert!((c.lower_bound_coverage - 0.794).abs() < 0.02, "{c:?}");
    }
}
