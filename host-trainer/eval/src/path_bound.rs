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
pub struct ScoredTour {
    /// The calibration set the tour belongs to.
    pub key: (CalibrationWorld, LogMask),
    /// The city (map) it was flown in.
    pub city: String,
    /// Its conformity score (dB).
    pub score: f64,
}

/// [`CrossCity`] of the `tours` of one key.
pub fn cross_city(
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
