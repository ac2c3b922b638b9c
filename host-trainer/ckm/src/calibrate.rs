//! Fitting the conformal calibration of a completion method ([`crate::conformal`]) on maps the
//! method was not trained or tested on, with the measurements the product accumulates.
//!
//! Masks ([`ObservationKind`]): two days of survey flights as the demo flies them (2 receivers ×
//! 4 random legs a day, 1 dB noise); the same plus one mission's flight RSS log (a closed tour
//! through 6 random points, sampled at the firmware's ring rate, 2 dB radio noise); and random
//! cells (5 %, exact). Each map is completed once per kind and every unobserved free cell
//! scores.

use std::path::Path;

use crate::error::CkmError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::accumulate::Accumulator;
use crate::build::{Completer, CompletionMethod, CompletionNetworks};
use crate::cases::Case;
use crate::complete::Sparse;
use crate::conformal::ScoreSet;
use crate::geo_pool::distance_to_nearest;
use crate::survey::{SurveyConfig, fly_survey, random_survey};
use ckmfly_radio::map::RadioMap;

/// What the measurements of a calibration (or evaluation) map are.
#[derive(
    Debug,
    Clone,
    Copy,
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
pub enum ObservationKind {
    /// Two days of survey flights, as the demo flies them.
    Survey,
    /// The survey plus one mission's flight RSS log.
    SurveyAndFlight,
    /// 5 % of the free cells, exact.
    Random,
}

/// The accumulated measurements (K_raw, NaN where unobserved) of `kind` on `map`.
pub fn observe(map: &RadioMap, kind: ObservationKind, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut accumulator = Accumulator::new(map.grid);
    if kind == ObservationKind::Random {
        let free = map.free_mask();
        let mut k = vec![f32::NAN; free.len()];
        for (i, f) in free.iter().enumerate() {
            if *f && rng.random_bool(0.05) {
                k[i] = map.rss_dbm[i];
            }
        }
        return k;
    }
    for t0_s in [0.0, 86_400.0] {
        accumulator.add(&random_survey(map, 2, 4, 1.0, t0_s, rng.random()));
    }
    if kind == ObservationKind::SurveyAndFlight {
        let size_m = [
            map.cols() as f64 * map.grid.cell_x_mm() as f64 / 1000.0,
            map.rows() as f64 * map.grid.cell_y_mm() as f64 / 1000.0,
        ];
        let mut tour: Vec<[f64; 2]> = (0..6)
            .map(|_| {
                [
                    rng.random_range(0.0..size_m[0]),
                    rng.random_range(0.0..size_m[1]),
                ]
            })
            .collect();
        tour.push(tour[0]);
        // The firmware's ring at 20 Hz and 10 m/s: a sample every 0.5 m, 2 dB radio noise.
        let flight = SurveyConfig {
            speed_m_s: 10.0,
            sample_period_s: 0.05,
            noise_db: 2.0,
            receiver: 9,
        };
        accumulator.add(&fly_survey(map, &tour, &flight, 172_800.0, rng.random()));
    }
    accumulator.k_raw()
}

/// A completion of one case's measurements: the mean, the spread, and every cell's distance to
/// the nearest measured cell (cells).
pub struct CaseCompletion {
    /// Mean (dBm).
    pub mean: Vec<f32>,
    /// Spread (dB).
    pub spread: Vec<f32>,
    /// Distance to the nearest measurement (cells).
    pub distance_cells: Vec<f32>,
    /// Unobserved free cells.
    pub unobserved: Vec<bool>,
}

/// Completes `k_raw` on `case`'s grid with `completer`.
pub fn complete_case(
    case: &Case,
    k_raw: &[f32],
    completer: &Completer,
) -> Result<CaseCompletion, CkmError> {
    let free = case.map.free_mask();
    let (rows, cols) = (case.map.rows(), case.map.cols());
    let done = completer.complete(&Sparse {
        rows,
        cols,
        observed_dbm: k_raw,
        fill: &free,
    })?;
    let observed: Vec<bool> = k_raw.iter().map(|v| v.is_finite()).collect();
    Ok(CaseCompletion {
        distance_cells: distance_to_nearest(&observed, rows, cols),
        unobserved: free.iter().zip(&observed).map(|(&f, &o)| f && !o).collect(),
        mean: done.mean_dbm,
        spread: done.std_db,
    })
}

/// Scores of every unobserved free cell of `cases` under each kind of `kinds`, completed by
/// the completer `completer_for` builds for each case (the geometry methods need the case's).
pub fn scores(
    cases: &[Case],
    kinds: &[ObservationKind],
    completer_for: impl Fn(&Case) -> Result<Completer, CkmError>,
    seed: u64,
) -> Result<ScoreSet, CkmError> {
    let mut set = ScoreSet::new();
    for (k, case) in cases.iter().enumerate() {
        let completer = completer_for(case)?;
        for (j, &kind) in kinds.iter().enumerate() {
            let k_raw = observe(&case.map, kind, seed ^ ((k * 31 + j) as u64 * 0x9E37));
            let c = complete_case(case, &k_raw, &completer)?;
            set.add(
                &c.mean,
                &c.spread,
                &case.map.rss_dbm,
                &c.distance_cells,
                &c.unobserved,
            );
        }
    }
    Ok(set)
}

/// Where the calibration of `method` lives: beside its weights (`model`, or the method's default
/// training folder) for the learned methods, `models/conformal-<method>/` for the others (the
/// shipped folders found by [`ckmfly_radio::shipped`]).
pub fn conformal_dir(
    method: CompletionMethod,
    model: Option<&std::path::Path>,
) -> std::path::PathBuf {
    match (method.default_model_dir(), model) {
        (Some(_), Some(dir)) => dir.to_path_buf(),
        (Some(default), None) => ckmfly_radio::shipped::path_or_source_tree(default),
        (None, _) => {
            ckmfly_radio::shipped::path_or_source_tree(&format!("models/conformal-{method}"))
        }
    }
}

/// CRC-64/ECMA-182 of a weights file, as a calibration records it (`Conformal::weights_crc64`, the
/// networks' spread calibration).
pub fn weights_crc64(path: &Path) -> Result<u64, CkmError> {
    let bytes = ckmfly_types::file::read(path)?;
    Ok(crc::Crc::<u64>::new(&crc::CRC_64_ECMA_182).checksum(&bytes))
}

/// CRC-64 of the weights a learned method loads from `dir` (None for the others).
pub fn weights_crc(
    method: CompletionMethod,
    dir: &std::path::Path,
) -> Result<Option<u64>, CkmError> {
    match method.default_model_dir() {
        Some(_) => Ok(Some(weights_crc64(&dir.join("model.safetensors"))?)),
        None => Ok(None),
    }
}

/// The fixture scene design choices and calibrations are made on, unless told otherwise; the
/// evaluations hold every other scene out.
pub const SELECTION_SCENE: &str = "etoile";

/// The calibration maps: `maps` validation cities (seeds from 500,000, with their geometry)
/// and the maps of `fixtures` whose scene is `selection_scene` (the corpus's validation split
/// names its scene `city`).
pub fn calibration_cases(
    maps: usize,
    fixtures: Option<&std::path::Path>,
    selection_scene: &str,
) -> Result<Vec<Case>, CkmError> {
    let mut cases = crate::cases::cases_from(crate::data::VALIDATION_SEED_BASE, maps, None)?;
    if let Some(dir) = fixtures.filter(|d| d.is_dir()) {
        cases.extend(
            crate::cases::cases_from(0, 0, Some(dir))?
                .into_iter()
                .filter(|c| c.source.is_scene(selection_scene)),
        );
    }
    Ok(cases)
}

/// Fits the conformal calibration of `method` (resolved `auto` excluded: name the method) on
/// [`calibration_cases`] under every [`ObservationKind`]; returns it with the folder it belongs
/// in.
pub fn fit_conformal(
    method: CompletionMethod,
    model: Option<&std::path::Path>,
    maps: usize,
    fixtures: Option<&std::path::Path>,
    selection_scene: &str,
    seed: u64,
    networks: &dyn CompletionNetworks,
) -> Result<(crate::conformal::Conformal, std::path::PathBuf), CkmError> {
    if method == CompletionMethod::Auto {
        let rule = "name the method to calibrate (auto stands for geo-unet or diffusion)";
        return Err(CkmError::setting("--method", method, rule));
    }
    let dir = conformal_dir(method, model);
    let crc = weights_crc(method, &dir)?;
    let cases = calibration_cases(maps, fixtures, selection_scene)?;
    if cases.is_empty() {
        return Err(CkmError::setting("--maps", maps, "no calibration maps"));
    }
    let grid = &cases[0].map.grid;
    let grid = (grid.rows, grid.cols, grid.cell_x_mm() as f64 / 1000.0);
    let model_dir = method.default_model_dir().map(|_| dir.clone());
    let kinds = [
        ObservationKind::Survey,
        ObservationKind::SurveyAndFlight,
        ObservationKind::Random,
    ];
    let set = scores(
        &cases,
        &kinds,
        |case| {
            Completer::for_method(
                method,
                model_dir.as_deref(),
                8,
                0,
                case.geometry.as_ref(),
                networks,
            )
        },
        seed,
    )?;
    let fitted_on = format!(
        "{} validation cities (seeds from {}) and {} maps of the selection scene {selection_scene}; masks {}",
        cases.iter().filter(|c| c.source.is_procedural()).count(),
        crate::data::VALIDATION_SEED_BASE,
        cases.iter().filter(|c| !c.source.is_procedural()).count(),
        kinds.map(|k| k.to_string()).join(", ")
    );
    Ok((set.fit(method, crc, grid, fitted_on), dir))
}
