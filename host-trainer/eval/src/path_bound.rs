//! The path-level calibration of the plan's statement ([`ckmfly_fronts::promise`]) from
//! `eval-plan` runs on the validation split: each proposed UAV tour's planned cells beside
//! the minimum it flew on the truth through the firmware and the HIL plant.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::plan_eval::{MissionRecord, PlanEvalSettings, PlanMethod, PlanSplit, PlannerMap};
use ckmfly_ckm::build::CompletionMethod;
use ckmfly_fronts::promise::{CalibrationWorld, PathCalibrations, PathConformal, tour_score};
use ckmfly_types::Confidence;

/// What a path calibration was fitted from, and how.
#[derive(Debug, Clone)]
pub struct PathCalibration {
    /// The fits, one per world the runs flew.
    pub fits: PathCalibrations,
    /// The completion method whose bound they widen.
    pub method: CompletionMethod,
    /// Tours per map set.
    pub tours_per_set: Vec<(String, usize)>,
}

/// The world of an `eval-plan` map set: its procedural cities, or ray-traced maps.
pub fn world_of(map_set: &str) -> CalibrationWorld {
    if map_set.starts_with("procedural") {
        CalibrationWorld::Procedural
    } else {
        CalibrationWorld::RayTraced
    }
}

/// Fits the statement at `confidence` and `floor_db` on the proposed plan's UAV tours of the
/// `eval-plan` output folders `runs`, one fit per world (Mondrian split-conformal: procedural
/// cities and ray-traced maps apart). Every run must be on the validation split, plan on the
/// survey's CKM with the calibrated bound, and share one completion method and bound level:
/// a test run, a truth-noise run or a mix is refused by name.
pub fn calibrate(
    runs: &[PathBuf],
    confidence: Confidence,
    floor_db: f64,
) -> anyhow::Result<PathCalibration> {
    anyhow::ensure!(!runs.is_empty(), "no eval-plan run given");
    let mut scores: Vec<(CalibrationWorld, f64)> = Vec::new();
    let mut tours_per_set: Vec<(String, usize)> = Vec::new();
    let mut setting: Option<(CompletionMethod, f64)> = None;
    for run in runs {
        // The settings alone: the report's rows carry NaN (JSON null) where a figure has no
        // data, which would not read back as numbers.
        let report: RunSettings = read_json(&run.join("eval_plan.json"))?;
        let s = &report.settings;
        anyhow::ensure!(
            s.split == PlanSplit::Validation,
            "{}: a {} run; the path calibration is fitted on validation runs only \
             (eval-plan --split validation), so the tables' test maps stay unseen",
            run.display(),
            s.split
        );
        anyhow::ensure!(
            s.planner_map == PlannerMap::Survey && s.z.is_none(),
            "{}: planned on {} {}; the statement widens the calibrated per-cell bound of the \
             survey's CKM, so its runs must plan on it",
            run.display(),
            s.planner_map,
            s.z.map(|z| format!("with z = {z}")).unwrap_or_default()
        );
        let this = (s.completion, s.confidence);
        match setting {
            None => setting = Some(this),
            Some(first) if first != this => anyhow::bail!(
                "{}: completion {} at confidence {}, where the first run has {} at {}: one \
                 bound per calibration",
                run.display(),
                this.0,
                this.1,
                first.0,
                first.1
            ),
            Some(_) => {}
        }
        let missions: Vec<MissionRecord> = read_json(&run.join("missions.json"))?;
        for m in &missions {
            for t in m.tours.iter().filter(|t| t.method == PlanMethod::Proposed) {
                let cells = t
                    .cells_mean_dbm
                    .iter()
                    .zip(&t.cells_half_width_db)
                    .map(|(&m, &w)| (m as f64, w as f64));
                let score = tour_score(cells, t.flown_min_dbm, floor_db);
                scores.push((world_of(&m.map_set), score));
                match tours_per_set
                    .iter_mut()
                    .find(|(name, _)| *name == m.map_set)
                {
                    Some((_, n)) => *n += 1,
                    None => tours_per_set.push((m.map_set.clone(), 1)),
                }
            }
        }
    }
    let (completion, bound_confidence) = setting.context("no run read")?;
    // Runs on procedural cities resolve auto to the geometry model: every map set has geometry.
    let method = completion.resolve(true);
    let fit = |world: CalibrationWorld| -> anyhow::Result<Option<PathConformal>> {
        let of_world: Vec<f64> = scores
            .iter()
            .filter(|(w, _)| *w == world)
            .map(|(_, s)| *s)
            .collect();
        if of_world.is_empty() {
            return Ok(None);
        }
        let sets: Vec<String> = tours_per_set
            .iter()
            .filter(|(name, _)| world_of(name) == world)
            .map(|(name, n)| format!("{name} {n}"))
            .collect();
        let calibrated_on = format!(
            "eval-plan --split validation, the proposed plan's UAV tours ({}), planned on the \
             {method} completion's {bound_confidence} per-cell bound from two survey days, flown \
             through the firmware and the HIL plant and scored on the (de-speckled) truth",
            sets.join(", ")
        );
        let fit = PathConformal::fit(&of_world, confidence, floor_db, calibrated_on)
            .with_context(|| format!("the {world} tours"))?;
        Ok(Some(fit))
    };
    Ok(PathCalibration {
        fits: PathCalibrations {
            ray_traced: fit(CalibrationWorld::RayTraced)?,
            procedural: fit(CalibrationWorld::Procedural)?,
        },
        method,
        tours_per_set,
    })
}

/// What a run's `eval_plan.json` is read for.
#[derive(serde::Deserialize)]
struct RunSettings {
    settings: PlanEvalSettings,
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    Ok(ckmfly_types::file::read_json(path, "eval-plan output")?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan_eval::{PlanEvalReport, TourRecord};

    #[test]
    fn map_sets_name_their_world() {
        assert_eq!(
            world_of("procedural (held-out)"),
            CalibrationWorld::Procedural
        );
        assert_eq!(
            world_of("procedural (validation)"),
            CalibrationWorld::Procedural
        );
        assert_eq!(world_of("ray-traced fixtures"), CalibrationWorld::RayTraced);
        assert_eq!(
            world_of("ray-traced (validation)"),
            CalibrationWorld::RayTraced
        );
    }
    use ckmfly_fronts::promise::{TourCell, TourLink};

    /// A tour of two cells, (−80 dBm, 4 dB) and (−90 dBm, 0 dB), that flew `flown` dBm.
    fn tour(method: PlanMethod, flown: f64) -> TourRecord {
        let cell = TourCell {
            at_m: [4.0, 4.0],
            along_m: 0.0,
            leg: 0,
            mean_dbm: -90.0,
            half_width_db: 0.0,
        };
        TourRecord {
            method,
            uav: 0,
            link: TourLink {
                predicted_min_dbm: -90.0,
                predicted_at: cell,
                bound_min_dbm: -90.0,
                cells: 2,
            },
            cells_mean_dbm: vec![-80.0, -90.0],
            cells_half_width_db: vec![4.0, 0.0],
            flown_min_dbm: flown,
            stated_dbm: None,
        }
    }

    /// Writes an eval-plan output folder with `settings` and one mission per flown minimum.
    fn run_folder(name: &str, settings: PlanEvalSettings, flown: &[f64]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ckmfly-path-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let report = PlanEvalReport {
            settings,
            rows: Vec::new(),
            bounds: Vec::new(),
            parity: Vec::new(),
            tails: Vec::new(),
            elapsed_s: 0.0,
        };
        let missions: Vec<MissionRecord> = flown
            .iter()
            .enumerate()
            .map(|(i, &f)| MissionRecord {
                map_set: "procedural (validation)".into(),
                map: format!("city {i}"),
                seed: i as u64,
                random_depots: false,
                forced_floor_dbm: -100.0,
                bound_dbm: -80.0,
                bound_at_length_dbm: -80.0,
                proposed_planned_dbm: -90.0,
                robust_promised_dbm: None,
                methods: Vec::new(),
                // Only the proposed plan's tours are calibrated on.
                tours: vec![
                    tour(PlanMethod::Proposed, f),
                    tour(PlanMethod::DistanceP, -200.0),
                ],
            })
            .collect();
        let json = ckmfly_types::file::json_compact(&report);
        std::fs::write(dir.join("eval_plan.json"), json).unwrap();
        let json = ckmfly_types::file::json_compact(&missions);
        std::fs::write(dir.join("missions.json"), json).unwrap();
        dir
    }

    fn validation() -> PlanEvalSettings {
        PlanEvalSettings {
            split: PlanSplit::Validation,
            ..PlanEvalSettings::default()
        }
    }

    #[test]
    fn the_widening_is_fitted_on_the_proposed_tours_of_validation_runs() {
        // Scores at floor 1: min((−80 − f)/4, (−90 − f)/1) = −90 − f for f ≥ −93.3.
        let flown: Vec<f64> = (0..19).map(|i| -90.0 - 0.1 * f64::from(i)).collect();
        let run = run_folder("fit", validation(), &flown);
        let level = Confidence::new(0.95).unwrap();
        let cal = calibrate(std::slice::from_ref(&run), level, 1.0).unwrap();
        // ⌈20 · 0.95⌉ = 19: the largest score, 1.8; the distance-only tours at −200 dBm are
        // not the plan's and do not count. Only procedural cities were flown: no ray-traced fit.
        let fit = cal.fits.procedural.as_ref().unwrap();
        assert!((fit.widening - 1.8).abs() < 1e-9, "{}", fit.widening);
        assert_eq!(fit.tours, 19);
        assert_eq!(cal.fits.ray_traced, None);
        assert_eq!(cal.method, CompletionMethod::GeoUnet);
        assert_eq!(
            cal.tours_per_set,
            vec![("procedural (validation)".into(), 19)]
        );
        assert!(fit.calibrated_on.contains("procedural (validation) 19"));
        std::fs::remove_dir_all(&run).unwrap();
    }

    #[test]
    fn a_test_run_a_truth_noise_run_or_a_mix_of_bounds_is_refused() {
        let flown = vec![-91.0; 30];
        let level = Confidence::new(0.95).unwrap();
        let test = run_folder("test", PlanEvalSettings::default(), &flown);
        let err = calibrate(std::slice::from_ref(&test), level, 1.0).unwrap_err();
        assert!(err.to_string().contains("validation runs only"), "{err}");
        let noise = PlanEvalSettings {
            planner_map: PlannerMap::TruthNoise,
            ..validation()
        };
        let noise = run_folder("noise", noise, &flown);
        let err = calibrate(std::slice::from_ref(&noise), level, 1.0).unwrap_err();
        assert!(err.to_string().contains("truth-noise"), "{err}");
        let a = run_folder("a", validation(), &flown);
        let other = PlanEvalSettings {
            confidence: 0.9,
            ..validation()
        };
        let b = run_folder("b", other, &flown);
        let err = calibrate(&[a.clone(), b.clone()], level, 1.0).unwrap_err();
        assert!(
            err.to_string().contains("one bound per calibration"),
            "{err}"
        );
        // Too few tours for the level: named by the fit.
        let few = run_folder("few", validation(), &flown[..5]);
        let err = calibrate(std::slice::from_ref(&few), level, 1.0).unwrap_err();
        assert!(format!("{err:#}").contains("at least 19"), "{err:#}");
        for d in [test, noise, a, b, few] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}
