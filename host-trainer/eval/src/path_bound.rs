//! The path-level calibration of the plan's statement ([`ckmfly_fronts::promise`]) from
//! `eval-plan` runs on the validation split: each proposed UAV tour's planned cells beside
//! the minimum it flew on the truth through the firmware and the HIL plant.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::plan_eval::{
    PlanEvalSettings, PlanMethod, PlanSplit, PlannerMap, STATED_METHODS, TourRecord,
};
use ckmfly_ckm::build::CompletionMethod;
use ckmfly_fronts::promise::{
    CalibrationWorld, LogMask, PathCalibrations, PathConformal, PathFit, tour_score,
};
use ckmfly_types::Confidence;
use strum::VariantArray;

/// What a path calibration was fitted from, and how.
#[derive(Debug, Clone)]
pub struct PathCalibration {
    /// The fits, one per world the runs flew.
    pub fits: PathCalibrations,
    /// The completion method whose bound they widen.
    pub method: CompletionMethod,
    /// The folder of its weights and bound the runs completed with: where the fits belong.
    pub model_dir: PathBuf,
    /// Tours per map set.
    pub tours_per_set: Vec<(String, usize)>,
}

/// The logs an `eval-plan` method's plan was made from.
pub fn mask_of(method: PlanMethod) -> LogMask {
    if method == PlanMethod::Replanned {
        LogMask::AfterFlight
    } else {
        LogMask::Survey
    }
}

/// The world of an `eval-plan` map set: its procedural cities, or ray-traced maps.
pub fn world_of(map_set: &str) -> CalibrationWorld {
    if map_set.starts_with("procedural") {
        CalibrationWorld::Procedural
    } else {
        CalibrationWorld::RayTraced
    }
}

/// Fits the statement at `confidence` and `floor_db` on the stated plans' UAV tours
/// ([`STATED_METHODS`]: before and after one flight's logs) of the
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
    let mut scores: Vec<((CalibrationWorld, LogMask), f64)> = Vec::new();
    let mut tours_per_set: Vec<(String, usize)> = Vec::new();
    let mut agreed = RunsAgree::default();
    for run in runs {
        // The settings alone: the report's rows carry NaN (JSON null) where a figure has no
        // data, which would not read back as numbers.
        let report: RunSettings = read_json(&run.join("eval_plan.json"))?;
        agreed.admit(run, &report)?;
        let missions: Vec<MissionTours> = read_json(&run.join("missions.json"))?;
        for m in &missions {
            for t in m
                .tours
                .iter()
                .filter(|t| STATED_METHODS.contains(&t.method))
            {
                let cells = t
                    .cells_mean_dbm
                    .iter()
                    .zip(&t.cells_half_width_db)
                    .map(|(&m, &w)| (m as f64, w as f64));
                let score = tour_score(cells, t.flown_min_dbm, floor_db);
                scores.push(((world_of(&m.map_set), mask_of(t.method)), score));
                let set = format!("{}, {}", m.map_set, mask_of(t.method));
                match tours_per_set.iter_mut().find(|(name, _)| *name == set) {
                    Some((_, n)) => *n += 1,
                    None => tours_per_set.push((set, 1)),
                }
            }
        }
    }
    let ((completion, bound_confidence), model_dir) = agreed.settled()?;
    // Runs on procedural cities resolve auto to the geometry model: every map set has geometry.
    let method = completion.resolve(true);
    let mut fits = Vec::new();
    for &world in CalibrationWorld::VARIANTS {
        for &mask in LogMask::VARIANTS {
            let of_key: Vec<f64> = scores
                .iter()
                .filter(|(k, _)| *k == (world, mask))
                .map(|(_, s)| *s)
                .collect();
            if of_key.is_empty() {
                continue;
            }
            let sets: Vec<String> = tours_per_set
                .iter()
                .filter(|(name, _)| world_of(name) == world && name.ends_with(&mask.to_string()))
                .map(|(name, n)| format!("{name} {n}"))
                .collect();
            let calibrated_on = format!(
                "eval-plan --split validation, UAV tours ({}) of the front planner's plans on \
                 the {method} completion's {bound_confidence} per-cell bound from two survey \
                 days (after-flight: re-planned with that plan's flight RSS logs), flown \
                 through the firmware and the HIL plant and scored on the (de-speckled) truth",
                sets.join(", ")
            );
            let fit = PathConformal::fit(&of_key, confidence, floor_db, calibrated_on)
                .with_context(|| format!("the {world} tours, {mask}"))?;
            fits.push(PathFit { world, mask, fit });
        }
    }
    Ok(PathCalibration {
        fits: PathCalibrations { fits },
        method,
        model_dir,
        tours_per_set,
    })
}

/// What every run of one calibration must share: the kind of run, the bound, the model.
#[derive(Default)]
struct RunsAgree {
    bound: Option<(CompletionMethod, f64)>,
    model_dir: Option<PathBuf>,
}

impl RunsAgree {
    /// Checks `run` (its `report`) is a validation run on the calibrated survey bound, with
    /// the bound and the model folder of the runs before it.
    fn admit(&mut self, run: &Path, report: &RunSettings) -> anyhow::Result<()> {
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
        let bound = (s.completion, s.confidence);
        if let Some(first) = self.bound.filter(|first| *first != bound) {
            anyhow::bail!(
                "{}: completion {} at confidence {}, where the first run has {} at {}: one \
                 bound per calibration",
                run.display(),
                bound.0,
                bound.1,
                first.0,
                first.1
            );
        }
        self.bound = Some(bound);
        let dir = report
            .completion_dirs
            .iter()
            .find(|(m, _)| *m == s.completion.resolve(true))
            .map(|(_, d)| d.clone())
            .with_context(|| {
                format!(
                    "{}: the run does not say which model folder it completed with \
                     (completion_dirs); run eval-plan again",
                    run.display()
                )
            })?;
        if let Some(first) = self.model_dir.as_ref().filter(|first| **first != dir) {
            anyhow::bail!(
                "{}: completed with {}, where the first run used {}: one model per calibration",
                run.display(),
                dir.display(),
                first.display()
            );
        }
        self.model_dir = Some(dir);
        Ok(())
    }

    /// The shared bound and model folder, once a run was admitted.
    fn settled(self) -> anyhow::Result<((CompletionMethod, f64), PathBuf)> {
        Ok((
            self.bound.context("no run read")?,
            self.model_dir.context("no run read")?,
        ))
    }
}

/// What a run's `eval_plan.json` is read for.
#[derive(serde::Deserialize)]
struct RunSettings {
    settings: PlanEvalSettings,
    #[serde(default)]
    completion_dirs: Vec<(CompletionMethod, PathBuf)>,
}

/// What a run's `missions.json` is read for (older runs' flight figures differ in shape).
#[derive(serde::Deserialize)]
struct MissionTours {
    map_set: String,
    #[serde(default)]
    tours: Vec<TourRecord>,
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    Ok(ckmfly_types::file::read_json(path, "eval-plan output")?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan_eval::{MissionRecord, PlanEvalReport};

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
            completion_dirs: vec![(CompletionMethod::GeoUnet, "models/ckm-geo2".into())],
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
                // The stated plans' tours are calibrated on, the baseline's not.
                tours: vec![
                    tour(PlanMethod::Proposed, f),
                    tour(PlanMethod::Replanned, f),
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
    fn the_widening_is_fitted_on_the_stated_tours_of_validation_runs() {
        // Scores at floor 1: min((−80 − f)/4, (−90 − f)/1) = −90 − f for f ≥ −93.3.
        let flown: Vec<f64> = (0..19).map(|i| -90.0 - 0.1 * f64::from(i)).collect();
        let run = run_folder("fit", validation(), &flown);
        let level = Confidence::new(0.95).unwrap();
        let cal = calibrate(std::slice::from_ref(&run), level, 1.0).unwrap();
        // 19 proposed and 19 re-planned tours, each mask its own fit: ⌈20 · 0.95⌉ = 19, the
        // largest score, 1.8, and the median 0.9; the distance-only tours at −200 dBm are not a
        // stated plan's and do not count. Only procedural cities were flown: no ray-traced fit.
        let procedural = CalibrationWorld::Procedural;
        for mask in [LogMask::Survey, LogMask::AfterFlight] {
            let fit = cal.fits.get(procedural, mask).unwrap();
            assert!((fit.widening - 1.8).abs() < 1e-9, "{}", fit.widening);
            let median = fit.median_widening;
            assert!((median - 0.9).abs() < 1e-9, "{median}");
            assert_eq!(fit.tours, 19);
            let set = format!("procedural (validation), {mask} 19");
            assert!(fit.calibrated_on.contains(&set), "{}", fit.calibrated_on);
        }
        assert_eq!(cal.fits.fits.len(), 2);
        assert_eq!(cal.method, CompletionMethod::GeoUnet);
        // The fits belong to the model the runs completed with.
        assert_eq!(cal.model_dir, PathBuf::from("models/ckm-geo2"));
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
        // A run that does not name its model folder, or two runs of different models.
        let nodir = run_folder("nodir", validation(), &flown);
        let path = nodir.join("eval_plan.json");
        let mut report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        report["completion_dirs"] = serde_json::json!([]);
        std::fs::write(&path, report.to_string()).unwrap();
        let err = calibrate(std::slice::from_ref(&nodir), level, 1.0).unwrap_err();
        assert!(err.to_string().contains("completion_dirs"), "{err}");
        report["completion_dirs"] = serde_json::json!([["geo-unet", "models/ckm-geo"]]);
        std::fs::write(&path, report.to_string()).unwrap();
        let err = calibrate(&[a.clone(), nodir.clone()], level, 1.0).unwrap_err();
        assert!(
            err.to_string().contains("one model per calibration"),
            "{err}"
        );
        // Too few tours for the level (5 per mask): named by the fit.
        let few = run_folder("few", validation(), &flown[..5]);
        let err = calibrate(std::slice::from_ref(&few), level, 1.0).unwrap_err();
        assert!(format!("{err:#}").contains("at least 19"), "{err:#}");
        for d in [test, noise, a, b, few, nodir] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}
