//! How far the planner can trust each completion method's calibrated lower bound: on held-out
//! maps (test cities, and the ray-traced fixtures except the selection scene) under the masks
//! the product sees ([`ObservationKind`]), the share of unobserved free cells whose truth lies
//! above the bound (overall and per distance bin), the bound's mean width (mean − lower), the
//! correlation of |error| with the spread, and the RMSE of the mean. Intervals are over maps
//! (95 %, t), since cells of one map are not independent.

use std::path::{Path, PathBuf};

use anyhow::Context;
use ckmfly_ckm::build::{Completer, CompletionMethod};
use ckmfly_ckm::calibrate::{ObservationKind, complete_case, conformal_dir, observe};
use ckmfly_ckm::cases::Case;
use ckmfly_ckm::conformal::{BoundRule, DISTANCE_BINS_CELLS, bin_of};
use ckmfly_report::stats::mean_ci95;
use serde::Serialize;
use strum::VariantArray;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct BoundEvalSettings {
    /// Methods (each needs its `conformal.json`).
    pub methods: Vec<CompletionMethod>,
    /// Held-out procedural cities (seeds from 1,000,000).
    pub cities: usize,
    /// Ray-traced fixture folder (every scene but `selection_scene` is held out).
    pub fixtures: Option<PathBuf>,
    /// The scene calibrations were fitted on, left out of the evaluation.
    pub selection_scene: String,
    /// Choose on validation cities (seeds from [`VALIDATION_EVAL_SEED_BASE`], past the
    /// calibration's) instead of the held-out test cities; pair with a validation fixtures
    /// folder.
    pub validation: bool,
    /// Training folder of the learned methods evaluated (None: their shipped folders); its
    /// `conformal.json` is the calibration used.
    pub model: Option<PathBuf>,
    /// Confidence level of the bound.
    pub confidence: f64,
    /// Diffusion samples.
    pub samples: usize,
    /// Seed of the masks.
    pub seed: u64,
    /// Output folder (eval_bound.md, eval_bound.json).
    pub out: PathBuf,
}

impl Default for BoundEvalSettings {
    fn default() -> Self {
        BoundEvalSettings {
            methods: vec![
                CompletionMethod::GeoUnet,
                CompletionMethod::Diffusion,
                CompletionMethod::TrendKriging,
                CompletionMethod::Kriging,
                CompletionMethod::Regression,
                CompletionMethod::Idw,
                CompletionMethod::Nearest,
            ],
            cities: 24,
            fixtures: Some("host-trainer/tests/fixtures/raytraced".into()),
            selection_scene: ckmfly_ckm::calibrate::SELECTION_SCENE.into(),
            validation: false,
            model: None,
            confidence: 0.95,
            samples: 8,
            seed: 7,
            out: "out/eval_bound".into(),
        }
    }
}

/// A mean over maps with its 95 % half-width.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct OverMaps {
    /// Mean over maps.
    pub mean: f64,
    /// 95 % half-width (t over maps).
    pub ci95: f64,
}

fn over_maps(values: &[f64]) -> OverMaps {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let (mean, ci95) = mean_ci95(&v);
    OverMaps { mean, ci95 }
}

/// One method on one family of maps under one mask kind.
#[derive(Debug, Clone, Serialize)]
pub struct BoundRow {
    /// Completion method.
    pub method: CompletionMethod,
    /// "procedural" or "raytraced".
    pub family: String,
    /// Mask kind.
    pub kind: ObservationKind,
    /// Maps.
    pub maps: usize,
    /// Share of unobserved free cells above the bound.
    pub coverage: OverMaps,
    /// Per distance bin: the share (over the maps with cells in the bin) and the cells.
    pub coverage_per_bin: Vec<(OverMaps, usize)>,
    /// Mean width of the bound, mean − lower (dB).
    pub width_db: OverMaps,
    /// Pearson correlation of |mean − truth| with the spread, per map.
    pub corr_abs_error_spread: OverMaps,
    /// RMSE of the mean over unobserved free cells (dB).
    pub rmse_db: OverMaps,
}

/// Per-map numbers of one completion.
struct MapScore {
    coverage: f64,
    per_bin: Vec<(usize, usize)>,
    width_db: f64,
    corr: f64,
    rmse_db: f64,
}

fn score_map(
    case: &Case,
    kind: ObservationKind,
    completer: &Completer,
    bound: &BoundRule,
    seed: u64,
) -> anyhow::Result<MapScore> {
    let k_raw = observe(&case.map, kind, seed);
    let done = complete_case(case, &k_raw, completer)?;
    let observed: Vec<bool> = k_raw.iter().map(|v| v.is_finite()).collect();
    let lower = bound.lower(
        &done.mean,
        &done.spread,
        &observed,
        (case.map.rows(), case.map.cols()),
    )?;
    let mut per_bin = vec![(0usize, 0usize); DISTANCE_BINS_CELLS.len()];
    let (mut held, mut n, mut width, mut sq) = (0usize, 0usize, 0.0f64, 0.0f64);
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    for (i, &lower_dbm) in lower.iter().enumerate() {
        let truth = case.map.rss_dbm[i] as f64;
        if !done.unobserved[i] || !truth.is_finite() || !done.mean[i].is_finite() {
            continue;
        }
        let error = done.mean[i] as f64 - truth;
        let above = truth >= lower_dbm as f64;
        let b = bin_of(done.distance_cells[i] as f64);
        per_bin[b].0 += above as usize;
        per_bin[b].1 += 1;
        held += above as usize;
        n += 1;
        width += done.mean[i] as f64 - lower_dbm as f64;
        sq += error * error;
        pairs.push((error.abs(), done.spread[i] as f64));
    }
    anyhow::ensure!(n > 0, "{}: no unobserved free cell", case.name);
    Ok(MapScore {
        coverage: held as f64 / n as f64,
        per_bin,
        width_db: width / n as f64,
        corr: pearson(&pairs),
        rmse_db: (sq / n as f64).sqrt(),
    })
}

/// Pearson correlation; NaN when either side is constant (a method without a spread).
pub fn pearson(pairs: &[(f64, f64)]) -> f64 {
    let n = pairs.len() as f64;
    let (ma, mb) = pairs
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in pairs {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    if saa <= 0.0 || sbb <= 1e-12 {
        return f64::NAN;
    }
    sab / (saa * sbb).sqrt()
}

/// Validation cities of `eval-bound --validation`: seeds from here, clear of the 24–100
/// calibration cities that start at the validation base.
pub const VALIDATION_EVAL_SEED_BASE: u64 = ckmfly_ckm::data::VALIDATION_SEED_BASE + 1_000;

/// The held-out maps: `cities` test cities and the fixtures' scenes other than the selection scene.
pub fn held_out_cases(
    cities: usize,
    fixtures: Option<&Path>,
    selection_scene: &str,
    validation: bool,
) -> anyhow::Result<Vec<Case>> {
    let mut cases = if validation {
        ckmfly_ckm::cases::cases_from(VALIDATION_EVAL_SEED_BASE, cities, None)?
    } else {
        ckmfly_ckm::cases::cases(cities, None)?
    };
    if let Some(dir) = fixtures.filter(|d| d.is_dir()) {
        cases.extend(
            ckmfly_ckm::cases::cases_from(0, 0, Some(dir))?
                .into_iter()
                .filter(|c| !c.source.is_scene(selection_scene)),
        );
    }
    Ok(cases)
}

/// `method`'s rows, one per map family and observation kind, from its per-map `scores`.
fn rows_of(
    method: CompletionMethod,
    scores: &[(String, ObservationKind, MapScore)],
) -> Vec<BoundRow> {
    let mut rows = Vec::new();
    for family in ["procedural", "raytraced"] {
        for &kind in ObservationKind::VARIANTS {
            let group: Vec<&MapScore> = scores
                .iter()
                .filter(|(f, k, _)| f == family && *k == kind)
                .map(|(_, _, s)| s)
                .collect();
            if group.is_empty() {
                continue;
            }
            let column = |f: &dyn Fn(&MapScore) -> f64| -> OverMaps {
                over_maps(&group.iter().map(|s| f(s)).collect::<Vec<_>>())
            };
            let coverage_per_bin = (0..DISTANCE_BINS_CELLS.len())
                .map(|b| {
                    let shares: Vec<f64> = group
                        .iter()
                        .filter(|s| s.per_bin[b].1 > 0)
                        .map(|s| s.per_bin[b].0 as f64 / s.per_bin[b].1 as f64)
                        .collect();
                    let cells = group.iter().map(|s| s.per_bin[b].1).sum();
                    (over_maps(&shares), cells)
                })
                .collect();
            rows.push(BoundRow {
                method,
                family: family.into(),
                kind,
                maps: group.len(),
                coverage: column(&|s| s.coverage),
                coverage_per_bin,
                width_db: column(&|s| s.width_db),
                corr_abs_error_spread: column(&|s| s.corr),
                rmse_db: column(&|s| s.rmse_db),
            });
        }
    }
    rows
}

/// Evaluates every method of `settings` on [`held_out_cases`]; writes the report.
pub fn run(settings: &BoundEvalSettings) -> anyhow::Result<Vec<BoundRow>> {
    let confidence = ckmfly_types::Confidence::new(settings.confidence)?;
    let cases = held_out_cases(
        settings.cities,
        settings.fixtures.as_deref(),
        &settings.selection_scene,
        settings.validation,
    )?;
    anyhow::ensure!(!cases.is_empty(), "no maps to evaluate on");
    let grid = &cases[0].map.grid;
    let grid = (grid.rows, grid.cols, grid.cell_x_mm() as f64 / 1000.0);
    let started = std::time::Instant::now();
    let mut rows = Vec::new();
    for &method in &settings.methods {
        let learned_model = settings
            .model
            .as_deref()
            .filter(|_| method.default_model_dir().is_some());
        let dir = conformal_dir(method, learned_model);
        let bound = BoundRule::calibrated(method, &dir, grid, confidence)
            .with_context(|| format!("{method}'s calibration"))?;
        // A learned method's calibration sits beside its weights: the same folder.
        let model = method.default_model_dir().map(|_| dir.clone());
        // Per (family, kind): one score per map.
        let mut scores: Vec<(String, ObservationKind, MapScore)> = Vec::new();
        for (k, case) in cases.iter().enumerate() {
            if method.needs_geometry() && case.geometry.is_none() {
                continue;
            }
            let completer = Completer::for_method(
                method,
                model.as_deref(),
                settings.samples,
                settings.seed,
                case.geometry.as_ref(),
                &ckmfly_unet::Networks,
            )?;
            for (j, &kind) in ObservationKind::VARIANTS.iter().enumerate() {
                let seed = settings.seed ^ ((k * 31 + j) as u64).wrapping_mul(0x9E37_79B9);
                let s = score_map(case, kind, &completer, &bound, seed)
                    .with_context(|| format!("{method} on {}", case.name))?;
                scores.push((case.family().to_string(), kind, s));
            }
        }
        rows.extend(rows_of(method, &scores));
        eprintln!(
            "eval-bound: {method} done ({:.0} s)",
            started.elapsed().as_secs_f64()
        );
    }
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    let (split, cities) = if settings.validation {
        (
            "validation maps",
            format!("validation cities (seeds from {VALIDATION_EVAL_SEED_BASE})"),
        )
    } else {
        (
            "held-out maps",
            "test cities (seeds from 1,000,000)".to_string(),
        )
    };
    let md = format!(
        "# Calibrated lower bound at {:.0} % on {split}\n\n{} {cities} and the ray-traced maps of {} other than scene {}; intervals 95 % over maps.\n\n{}",
        100.0 * settings.confidence,
        settings.cities,
        settings
            .fixtures
            .as_deref()
            .map_or("no fixtures".into(), |d| d.display().to_string()),
        settings.selection_scene,
        table(&rows)
    );
    std::fs::write(settings.out.join("eval_bound.md"), md)?;
    std::fs::write(
        settings.out.join("eval_bound.json"),
        serde_json::to_string_pretty(&rows)?,
    )?;
    Ok(rows)
}

fn cell(v: &OverMaps, scale: f64, digits: usize) -> String {
    if !v.mean.is_finite() {
        return "–".into();
    }
    if v.ci95.is_finite() {
        format!("{:.digits$} ± {:.digits$}", scale * v.mean, scale * v.ci95)
    } else {
        format!("{:.digits$}", scale * v.mean)
    }
}

/// The report's table: one row per method, family and mask.
pub fn table(rows: &[BoundRow]) -> String {
    let bins: Vec<String> = (0..DISTANCE_BINS_CELLS.len())
        .map(|b| {
            let lo = if b == 0 {
                1.0
            } else {
                DISTANCE_BINS_CELLS[b - 1]
            };
            let hi = DISTANCE_BINS_CELLS[b];
            if hi.is_finite() {
                format!("cov {lo:.0}–{hi:.0} cells %")
            } else {
                format!("cov ≥ {lo:.0} cells %")
            }
        })
        .collect();
    let mut out = format!(
        "| method | maps | mask | coverage % | {} | width dB | corr(\\|err\\|, spread) | RMSE dB |\n|{}\n",
        bins.join(" | "),
        " --- |".repeat(7 + bins.len())
    );
    for r in rows {
        let per_bin: Vec<String> = r
            .coverage_per_bin
            .iter()
            .map(|(v, _)| cell(v, 100.0, 1))
            .collect();
        out.push_str(&format!(
            "| {} | {} × {} | {} | {} | {} | {} | {} | {} |\n",
            r.method,
            r.maps,
            r.family,
            r.kind,
            cell(&r.coverage, 100.0, 1),
            per_bin.join(" | "),
            cell(&r.width_db, 1.0, 1),
            cell(&r.corr_abs_error_spread, 1.0, 2),
            cell(&r.rmse_db, 1.0, 2),
        ));
    }
    out
}
