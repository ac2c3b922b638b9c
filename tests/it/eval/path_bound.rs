use ckmfly_ckm::build::CompletionMethod;
use ckmfly_eval::path_bound::*;
use ckmfly_eval::plan_eval::{MissionRecord, PlanEvalReport};
use ckmfly_eval::plan_eval::{PlanEvalSettings, PlanMethod, PlanSplit, PlannerMap, TourRecord};
use ckmfly_fronts::promise::{CalibrationWorld, LogMask};
use ckmfly_fronts::promise::{TourCell, TourLink};
use ckmfly_types::Confidence;
use std::path::PathBuf;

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
