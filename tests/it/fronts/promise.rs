use super::map;
use ckmfly_fronts::promise::*;
use ckmfly_radio::map::RadioMap;
use ckmfly_route::legs::Route;
use ckmfly_types::Confidence;
use ckmfly_types::file::FileError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const CELL_M: f64 = 8.0;

/// A 10 × 10 map of 8 m cells at `value` everywhere.
fn flat(value: f32) -> RadioMap {
    map(10, 10, 8_000, vec![value; 100])
}

/// Mean −80 dBm with a −100 dBm cell at row 2, column 5, and a −120 dBm cell off the
/// tour; bound 4 dB below, 3 dB at the weak cell.
fn planted() -> (RadioMap, RadioMap) {
    let (mut mean, mut lower) = (flat(-80.0), flat(-84.0));
    mean.rss_dbm[2 * 10 + 5] = -100.0;
    lower.rss_dbm[2 * 10 + 5] = -103.0;
    mean.rss_dbm[8 * 10 + 5] = -120.0;
    lower.rss_dbm[8 * 10 + 5] = -125.0;
    (mean, lower)
}

/// Depot in row 2, column 0; one target in row 2, column 9; the tour flies along row 2.
fn along_row_2() -> Route {
    Route::through_targets([4.0, 20.0], vec![[76.0, 20.0]])
}

#[test]
fn a_tour_names_its_weakest_cell_and_where_it_sits() {
    let (mean, lower) = planted();
    let tour = TourCells::along(&mean, &lower, &along_row_2()).unwrap();
    // Out along row 2 and back over the same cells: each counted once.
    assert_eq!(tour.cells.len(), 10);
    let link = tour.link();
    assert_eq!(
        link.predicted_min_dbm, -100.0,
        "the −120 dBm cell is off the tour"
    );
    assert_eq!(link.predicted_at.at_m, [5.5 * CELL_M, 2.5 * CELL_M]);
    assert!((link.predicted_at.along_m - 40.0).abs() < 1e-9);
    assert_eq!(link.predicted_at.leg, 0);
    assert_eq!(link.predicted_at.half_width_db, 3.0);
    assert_eq!(link.bound_min_dbm, -103.0);
    // On the way back the same cell would be met on leg 1: the first passage counts.
    let back = Route::through_targets([76.0, 20.0], vec![[4.0, 20.0]]);
    let tour = TourCells::along(&mean, &lower, &back).unwrap();
    assert!((tour.link().predicted_at.along_m - 32.0).abs() < 1e-9);
}

#[test]
fn a_corridor_adds_the_cells_a_drift_off_the_plan_would_enter() {
    let (mean, lower) = planted();
    // Along row 2's centre line (y = 20 m): rows 1 and 3 are 4 m away.
    let centre = TourCells::within(&mean, &lower, &along_row_2(), 3.9).unwrap();
    assert_eq!(centre.cells.len(), 10);
    let wide = TourCells::within(&mean, &lower, &along_row_2(), 4.0).unwrap();
    assert_eq!(wide.cells.len(), 30);
    assert!(
        wide.cells
            .iter()
            .all(|c| c.off_path_m == 0.0 || c.off_path_m == 4.0)
    );
    assert_eq!(wide.within_corridor(0.0), centre);
    // 1 m from row 1's edge (y = 17 m): row 1 within 1.5 m, row 3 is 7 m away.
    let low = Route::through_targets([4.0, 17.0], vec![[76.0, 17.0]]);
    let near = TourCells::within(&mean, &lower, &low, 1.5).unwrap();
    assert_eq!(near.cells.len(), 20);
    let row_1: Vec<f64> = near
        .cells
        .iter()
        .filter(|c| c.at_m[1] == 1.5 * CELL_M)
        .map(|c| c.off_path_m)
        .collect();
    assert_eq!(row_1.len(), 10);
    assert!(row_1.iter().all(|d| (d - 1.0).abs() < 1e-9), "{row_1:?}");
    // Out along row 2, back along row 3 (y = 25 m): row 3, 4 m off on the way out, is
    // crossed on the way back, and counts once, at 0 m.
    let back = Route {
        depot_m: [4.0, 20.0],
        waypoints_m: vec![[76.0, 20.0], [76.0, 25.0], [4.0, 25.0]],
        is_target: vec![true, false, false],
    };
    let tour = TourCells::within(&mean, &lower, &back, 4.0).unwrap();
    let mut seen: Vec<[u64; 2]> = tour
        .cells
        .iter()
        .map(|c| [c.at_m[0].to_bits(), c.at_m[1].to_bits()])
        .collect();
    let n = seen.len();
    seen.sort_unstable();
    seen.dedup();
    assert_eq!(seen.len(), n, "each cell once");
    let row_3: Vec<&TourCell> = tour
        .cells
        .iter()
        .filter(|c| c.at_m[1] == 3.5 * CELL_M)
        .collect();
    assert_eq!(row_3.len(), 10);
    assert!(row_3.iter().all(|c| c.off_path_m == 0.0));
    // The statement over the corridor meets the −100 dBm cell only if it is within it.
    let (mut mean, mut lower) = planted();
    mean.rss_dbm[3 * 10 + 5] = -110.0;
    lower.rss_dbm[3 * 10 + 5] = -112.0;
    let tour = TourCells::within(&mean, &lower, &along_row_2(), 4.0).unwrap();
    let fit = |corridor_m| PathConformal {
        corridor_m,
        ..PathConformal::fit(
            &[1.0; 40],
            Confidence::new(0.95).unwrap(),
            (1.0, 0.0),
            "t".into(),
        )
        .unwrap()
    };
    let on_path = fit(0.0).promise(&tour);
    let wide = fit(4.0).promise(&tour);
    assert_eq!(
        on_path.link, wide.link,
        "the predicted link is the crossed cells'"
    );
    assert_eq!(on_path.link.predicted_min_dbm, -100.0);
    assert!(
        (on_path.bound_dbm - (-103.0)).abs() < 1e-9,
        "{}",
        on_path.bound_dbm
    );
    assert!(
        (wide.bound_dbm - (-112.0)).abs() < 1e-9,
        "{}",
        wide.bound_dbm
    );
    assert_eq!(wide.bound_at.off_path_m, 4.0);
}

#[test]
fn the_score_is_the_least_widening_that_reaches_the_flown_minimum() {
    let (mean, lower) = planted();
    let tour = TourCells::along(&mean, &lower, &along_row_2()).unwrap();
    // The weak cell needs (−100 + 106) / 3 = 2; every other (−80 + 106) / 4 = 6.5.
    let score = tour.score(-106.0, 1.0);
    assert!((score - 2.0).abs() < 1e-12);
    let (at_score, cell) = tour.band_minimum(score, 1.0);
    assert!((at_score + 106.0).abs() < 1e-9);
    assert_eq!(cell.mean_dbm, -100.0);
    // Just below the score the statement sits above the flown minimum: it does not hold.
    assert!(tour.band_minimum(score - 1e-6, 1.0).0 > -106.0);
    // The floor caps how narrow a cell's band can be: 3 dB floored to 5 gives (6 / 5).
    assert!((tour.score(-106.0, 5.0) - 1.2).abs() < 1e-12);
    // A flight above the mean everywhere scores below zero.
    assert!(tour.score(-70.0, 1.0) < 0.0);
}

#[test]
fn a_tour_over_two_grids_or_no_valued_cell_is_refused() {
    let (mean, _) = planted();
    let small = map(5, 5, 8_000, vec![-80.0; 25]);
    assert!(matches!(
        TourCells::along(&mean, &small, &along_row_2()),
        Err(TourLinkError::GridsDiffer {
            mean: (10, 10),
            lower: (5, 5)
        })
    ));
    let nothing = flat(f32::NAN);
    assert_eq!(
        TourCells::along(&nothing, &nothing, &along_row_2()),
        Err(TourLinkError::NoValuedCell)
    );
}

#[test]
fn the_conformal_quantile_is_the_rank_the_level_needs() {
    let level = Confidence::new(0.95).unwrap();
    let scores: Vec<f64> = (1..=19).rev().map(f64::from).collect();
    let fit = PathConformal::fit(&scores, level, (1.0, 0.0), "test".into()).unwrap();
    // ⌈(19 + 1) · 0.95⌉ = 19: the largest of 19; the median the 10th.
    assert_eq!(fit.widening, 19.0);
    assert_eq!(fit.median_widening, 10.0);
    let scores: Vec<f64> = (1..=39).map(f64::from).collect();
    let fit = PathConformal::fit(&scores, level, (1.0, 0.0), "test".into()).unwrap();
    assert_eq!(fit.widening, 38.0);
    assert_eq!(fit.median_widening, 20.0);
    assert_eq!(
        PathConformal::fit(&scores[..18], level, (1.0, 0.0), "test".into()),
        Err(PathConformalError::TooFewTours {
            tours: 18,
            confidence: 0.95,
            needed: 19
        })
    );
    assert_eq!(
        PathConformal::fit(&scores, level, (0.0, 0.0), "test".into()),
        Err(PathConformalError::BadFloor(0.0))
    );
    let mut bad = scores.clone();
    bad[7] = f64::NAN;
    assert_eq!(
        PathConformal::fit(&bad, level, (1.0, 0.0), "test".into()),
        Err(PathConformalError::NotANumber(7))
    );
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// A synthetic tour: 60 cells, half observed (half-width 0), the others with a half-width
/// of 2–10 dB; the truth is the mean plus an error whose spread follows the half-width
/// (1 dB where observed). Returns the tour and its true minimum.
fn synthetic_tour(rng: &mut ChaCha8Rng) -> (TourCells, f64) {
    let mut flown = f64::INFINITY;
    let cells = (0..60)
        .map(|i| {
            let half_width_db = if i % 2 == 0 {
                0.0
            } else {
                rng.random_range(2.0..10.0)
            };
            let mean_dbm = -85.0 + 6.0 * normal(rng);
            let sigma = (half_width_db / 1.645_f64).max(1.0);
            flown = flown.min(mean_dbm + sigma * normal(rng));
            TourCell {
                at_m: [i as f64 * CELL_M, 0.0],
                along_m: i as f64 * CELL_M,
                leg: 0,
                mean_dbm,
                half_width_db,
                off_path_m: 0.0,
            }
        })
        .collect();
    (TourCells { cells }, flown)
}

#[test]
fn the_statement_holds_on_the_level_s_share_of_fresh_tours() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let level = Confidence::new(0.95).unwrap();
    let floor = 1.0;
    let scores: Vec<f64> = (0..1500)
        .map(|_| {
            let (tour, flown) = synthetic_tour(&mut rng);
            tour.score(flown, floor)
        })
        .collect();
    let fit = PathConformal::fit(&scores, level, (floor, 0.0), "synthetic".into()).unwrap();
    // The per-cell 95 % band does not hold for a minimum over 60 cells: it widens.
    assert!(fit.widening > 1.0, "widening {}", fit.widening);
    let fresh = 4000;
    let held = (0..fresh)
        .filter(|_| {
            let (tour, flown) = synthetic_tour(&mut rng);
            flown >= fit.promise(&tour).bound_dbm
        })
        .count();
    let share = held as f64 / fresh as f64;
    assert!((0.935..=0.965).contains(&share), "held on {share}");
    // Half the fresh tours fly above their median statement.
    let above = (0..fresh)
        .filter(|_| {
            let (tour, flown) = synthetic_tour(&mut rng);
            flown >= fit.promise(&tour).median_dbm
        })
        .count() as f64
        / fresh as f64;
    assert!(
        (0.47..=0.53).contains(&above),
        "above the median on {above}"
    );
}

#[test]
fn a_missing_calibration_is_none_and_a_corrupt_one_an_error() {
    let dir = std::env::temp_dir().join(format!("ckmfly-fronts-promise-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    assert_eq!(PathCalibrations::load(&dir).unwrap(), None);
    std::fs::write(dir.join(PATH_CONFORMAL_FILE), "{ not json").unwrap();
    assert!(matches!(
        PathCalibrations::load(&dir),
        Err(FileError::Json { .. })
    ));
    let level = Confidence::new(0.9).unwrap();
    let fit = PathConformal::fit(&[1.0; 40], level, (1.0, 0.0), "t".into()).unwrap();
    let fits = PathCalibrations {
        fits: vec![PathFit {
            world: CalibrationWorld::Procedural,
            mask: LogMask::AfterFlight,
            fit: fit.clone(),
        }],
    };
    let json = ckmfly_types::file::json_pretty(&fits);
    std::fs::write(dir.join(PATH_CONFORMAL_FILE), json).unwrap();
    let loaded = PathCalibrations::load(&dir).unwrap().unwrap();
    let procedural = CalibrationWorld::Procedural;
    assert_eq!(loaded.get(procedural, LogMask::AfterFlight), Some(&fit));
    assert_eq!(loaded.get(procedural, LogMask::Survey), None);
    assert_eq!(
        loaded.get(CalibrationWorld::RayTraced, LogMask::AfterFlight),
        None
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
