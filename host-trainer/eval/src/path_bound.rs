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
    /// Per fit, how the statement held on cities its own fit did not see.
    pub cross_city: Vec<CrossCity>,
}

/// Leave-one-city-out coverage of one fit: for each calibration city, the statement fitted
/// on the other cities' tours, checked on its own. Split-conformal holds on average over
/// exchangeable tours, and tours of one city share its errors, so this is what a new city
/// can expect (and how far a bad one falls), which the in-sample fit cannot say.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossCity {
    /// World.
    pub world: CalibrationWorld,
    /// Mask.
    pub mask: LogMask,
    /// Cities.
    pub cities: usize,
    /// Share of all tours whose held-out statement held.
    pub coverage: f64,
    /// The city it held least on, and its share.
    pub worst: (String, f64),
}

/// The city a map belongs to: the corpus's maps of one scene (`city_0070_s2_h35.npy`: city
/// 70, station 2, 35 m) share it; every procedural map is its own city.
pub fn city_of(map: &str) -> &str {
    match map.strip_prefix("city_") {
        Some(rest) => {
            let digits = rest
                .find(|c: char| !c.is_ascii_digit())
                .unwrap_or(rest.len());
            &map[..5 + digits]
        }
        None => map,
    }
}

/// One calibration tour's score and where it flew.
struct ScoredTour {
    key: (CalibrationWorld, LogMask),
    city: String,
    score: f64,
}

/// [`CrossCity`] of the `tours` of one key.
fn cross_city(
    key: (CalibrationWorld, LogMask),
    tours: &[&ScoredTour],
    confidence: Confidence,
) -> Option<CrossCity> {
    let mut cities: Vec<&str> = tours.iter().map(|t| t.city.as_str()).collect();
    cities.sort_unstable();
    cities.dedup();
    if cities.len() < 2 {
        return None;
    }
    let (mut held, mut worst) = (0usize, (String::new(), f64::INFINITY));
    for city in &cities {
        let others: Vec<f64> = tours
            .iter()
            .filter(|t| t.city != *city)
            .map(|t| t.score)
            .collect();
        // The statement the other cities make (too few of them for the level: none, +∞).
        let q = PathConformal::fit(&others, confidence, (1.0, 0.0), String::new())
            .map_or(f64::INFINITY, |f| f.widening);
        let own: Vec<f64> = tours
            .iter()
            .filter(|t| t.city == *city)
            .map(|t| t.score)
            .collect();
        let held_here = own.iter().filter(|&&s| s <= q).count();
        held += held_here;
        let share = held_here as f64 / own.len() as f64;
        if share < worst.1 {
            worst = (city.to_string(), share);
        }
    }
    Some(CrossCity {
        world: key.0,
        mask: key.1,
        cities: cities.len(),
        coverage: held as f64 / tours.len() as f64,
        worst,
    })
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

/// Fits the statement at `confidence`, `floor_db` and over the cells within `corridor_m` of
/// each planned tour, on the stated plans' UAV tours
/// ([`STATED_METHODS`]: before and after one flight's logs) of the
/// `eval-plan` output folders `runs`, one fit per world (Mondrian split-conformal: procedural
/// cities and ray-traced maps apart). Every run must be on the validation split, plan on the
/// survey's CKM with the calibrated bound, and share one completion method and bound level:
/// a test run, a truth-noise run or a mix is refused by name.
pub fn calibrate(
    runs: &[PathBuf],
    confidence: Confidence,
    (floor_db, corridor_m): (f64, f64),
) -> anyhow::Result<PathCalibration> {
    anyhow::ensure!(!runs.is_empty(), "no eval-plan run given");
    anyhow::ensure!(
        corridor_m.is_finite() && corridor_m >= 0.0,
        "corridor {corridor_m} m: must be a number of metres, 0 or more"
    );
    let mut scored: Vec<ScoredTour> = Vec::new();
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
                anyhow::ensure!(
                    corridor_m <= t.corridor_m,
                    "{}: its tours' cells were recorded within {} m of the plan, the fit asks                      for {corridor_m} m: run eval-plan again, or fit a narrower corridor",
                    run.display(),
                    t.corridor_m
                );
                let off_path = |k: usize| t.cells_off_path_m.get(k).map_or(0.0, |&d| d as f64);
                let cells = t
                    .cells_mean_dbm
                    .iter()
                    .zip(&t.cells_half_width_db)
                    .enumerate()
                    .filter(|(k, _)| off_path(*k) <= corridor_m)
                    .map(|(_, (&m, &w))| (m as f64, w as f64));
                scored.push(ScoredTour {
                    key: (world_of(&m.map_set), mask_of(t.method)),
                    city: city_of(&m.map).to_string(),
                    score: tour_score(cells, t.flown_min_dbm, floor_db),
                });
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
    let (mut fits, mut cross) = (Vec::new(), Vec::new());
    for &world in CalibrationWorld::VARIANTS {
        for &mask in LogMask::VARIANTS {
            let tours: Vec<&ScoredTour> =
                scored.iter().filter(|t| t.key == (world, mask)).collect();
            let of_key: Vec<f64> = tours.iter().map(|t| t.score).collect();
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
            let fit =
                PathConformal::fit(&of_key, confidence, (floor_db, corridor_m), calibrated_on)
                    .with_context(|| format!("the {world} tours, {mask}"))?;
            fits.push(PathFit { world, mask, fit });
            cross.extend(cross_city((world, mask), &tours, confidence));
        }
    }
    Ok(PathCalibration {
        fits: PathCalibrations { fits },
        method,
        model_dir,
        tours_per_set,
        cross_city: cross,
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
    map: String,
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
            off_path_m: 0.0,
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
            corridor_m: 4.0,
            // A third cell 3 m off the plan, at −100 dBm: in the band only from a 3 m
            // corridor on.
            cells_off_path_m: vec![0.0, 0.0, 3.0],
            cells_mean_dbm: vec![-80.0, -90.0, -100.0],
            cells_half_width_db: vec![4.0, 0.0, 0.0],
            cells_truth_dbm: Vec::new(),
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
        let cal = calibrate(std::slice::from_ref(&run), level, (1.0, 0.0)).unwrap();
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
    fn the_corridor_takes_the_cells_near_the_plan_and_no_wider_than_recorded() {
        let flown: Vec<f64> = (0..19).map(|i| -90.0 - 0.1 * f64::from(i)).collect();
        let run = run_folder("corridor", validation(), &flown);
        let level = Confidence::new(0.95).unwrap();
        let fit = |corridor_m: f64| {
            calibrate(std::slice::from_ref(&run), level, (1.0, corridor_m)).map(|c| {
                let f = c
                    .fits
                    .get(CalibrationWorld::Procedural, LogMask::Survey)
                    .unwrap();
                (f.widening, f.corridor_m)
            })
        };
        // Crossed cells only: the −90 dBm cell bounds the score, 1.8 at worst (above).
        let (w, c) = fit(2.9).unwrap();
        assert!((w - 1.8).abs() < 1e-9 && c == 2.9, "{w} {c}");
        // With the cell 3 m off: (−100 − f)/1, negative for every flight above −100 dBm,
        // −8.2 at worst.
        let (w, c) = fit(3.0).unwrap();
        assert!((w + 8.2).abs() < 1e-9 && c == 3.0, "{w} {c}");
        // Wider than the 4 m the tours were recorded within, or not a distance: refused.
        let err = fit(5.0).unwrap_err();
        assert!(err.to_string().contains("recorded within 4 m"), "{err}");
        assert!(fit(-1.0).is_err() && fit(f64::NAN).is_err());
        std::fs::remove_dir_all(&run).unwrap();
    }

    #[test]
    fn cities_are_scenes_and_each_is_left_out_in_turn() {
        assert_eq!(city_of("city_0070_s2_h35.npy"), "city_0070");
        assert_eq!(city_of("city_12"), "city_12");
        assert_eq!(
            city_of("validation city 2501005"),
            "validation city 2501005"
        );
        let key = (CalibrationWorld::RayTraced, LogMask::Survey);
        // Ten cities of 19 tours scoring 1..19; the eleventh's tours all score 30. With an
        // ordinary city left out, the eleventh's 30s reach the quantile's rank (182nd of
        // 190): the city holds on all its tours. With the eleventh left out the quantile is
        // 19 (the 182nd of ten each of 1..19): none of its tours holds.
        let mut tours = Vec::new();
        for city in 0..11 {
            for k in 1..=19 {
                let score = if city == 10 { 30.0 } else { k as f64 };
                tours.push(ScoredTour {
                    key,
                    city: format!("city_{city:04}"),
                    score,
                });
            }
        }
        let refs: Vec<&ScoredTour> = tours.iter().collect();
        let level = Confidence::new(0.95).unwrap();
        let cross = cross_city(key, &refs, level).unwrap();
        assert_eq!(cross.cities, 11);
        assert!(
            (cross.coverage - 10.0 / 11.0).abs() < 1e-12,
            "{}",
            cross.coverage
        );
        assert_eq!(cross.worst, ("city_0010".to_string(), 0.0));
        // One city cannot be left out.
        assert!(cross_city(key, &refs[..19], level).is_none());
    }

    #[test]
    fn a_test_run_a_truth_noise_run_or_a_mix_of_bounds_is_refused() {
        let flown = vec![-91.0; 30];
        let level = Confidence::new(0.95).unwrap();
        let test = run_folder("test", PlanEvalSettings::default(), &flown);
        let err = calibrate(std::slice::from_ref(&test), level, (1.0, 0.0)).unwrap_err();
        assert!(err.to_string().contains("validation runs only"), "{err}");
        let noise = PlanEvalSettings {
            planner_map: PlannerMap::TruthNoise,
            ..validation()
        };
        let noise = run_folder("noise", noise, &flown);
        let err = calibrate(std::slice::from_ref(&noise), level, (1.0, 0.0)).unwrap_err();
        assert!(err.to_string().contains("truth-noise"), "{err}");
        let a = run_folder("a", validation(), &flown);
        let other = PlanEvalSettings {
            confidence: 0.9,
            ..validation()
        };
        let b = run_folder("b", other, &flown);
        let err = calibrate(&[a.clone(), b.clone()], level, (1.0, 0.0)).unwrap_err();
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
        let err = calibrate(std::slice::from_ref(&nodir), level, (1.0, 0.0)).unwrap_err();
        assert!(err.to_string().contains("completion_dirs"), "{err}");
        report["completion_dirs"] = serde_json::json!([["geo-unet", "models/ckm-geo"]]);
        std::fs::write(&path, report.to_string()).unwrap();
        let err = calibrate(&[a.clone(), nodir.clone()], level, (1.0, 0.0)).unwrap_err();
        assert!(
            err.to_string().contains("one model per calibration"),
            "{err}"
        );
        // Too few tours for the level (5 per mask): named by the fit.
        let few = run_folder("few", validation(), &flown[..5]);
        let err = calibrate(std::slice::from_ref(&few), level, (1.0, 0.0)).unwrap_err();
        assert!(format!("{err:#}").contains("at least 19"), "{err:#}");
        for d in [test, noise, a, b, few, nodir] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}
