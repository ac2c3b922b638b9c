use ckmfly_fronts::p0::P0Form;
use ckmfly_mission::error::MissionError;
use ckmfly_mission::survey::*;
use ckmfly_radio::map::RadioMap;
use ckmfly_route::graph::{distance, fly_grid};
use ckmfly_route::plan::{Partition, SolveOptions};
use ckmfly_shared::grid::GridSpec;
use strum::VariantArray;

/// A 40 × 40 open map of 8 m cells: mean −80 dBm, a lower bound 10 dB below it except on
/// the measured row 5.
fn open_ckm() -> (RadioMap, RadioMap, Vec<bool>) {
    let grid = GridSpec::square_cells(0, 0, 40, 40, 8_000);
    let mean = RadioMap {
        grid,
        rss_dbm: vec![-80.0; 1600],
    };
    let observed: Vec<bool> = (0..1600).map(|i| i / 40 == 5).collect();
    let lower = RadioMap {
        grid,
        rss_dbm: observed
            .iter()
            .map(|&o| if o { -80.5 } else { -90.0 })
            .collect(),
    };
    (mean, lower, observed)
}

fn mission<'a>(depots: &'a [[f64; 2]], targets: &'a [[f64; 2]]) -> SurveyMission<'a> {
    SurveyMission {
        depots_m: depots,
        targets_m: targets,
        partition: Partition::Kmeans,
        form: P0Form::DEFAULT,
        capture_radius_m: 6.0,
    }
}

/// [`plan_survey`] of `request` over `maps` (mean, lower bound, measured cells) for the
/// mission of `depots` and `targets`, with the default solver options.
fn survey(
    (mean, lower, observed): &(RadioMap, RadioMap, Vec<bool>),
    depots: &[[f64; 2]],
    targets: &[[f64; 2]],
    request: &SurveyRequest,
) -> Result<Vec<SurveyFlight>, MissionError> {
    plan_survey(
        CkmView {
            mean,
            lower,
            observed,
        },
        mission(depots, targets),
        request,
        &SolveOptions::default(),
    )
}

#[test]
fn every_pattern_closes_within_the_budget_and_the_active_one_passes_over_most_open_value() {
    let maps = open_ckm();
    let depots = [[20.0, 20.0]];
    let targets = [[250.0, 60.0], [260.0, 250.0], [60.0, 260.0]];
    let mut values = Vec::new();
    for &pattern in SurveyPattern::VARIANTS {
        let request = SurveyRequest {
            pattern,
            ..SurveyRequest::active(600.0)
        };
        let flights = survey(&maps, &depots, &targets, &request).unwrap();
        let f = &flights[0];
        assert!(
            f.length_m <= 600.0 + 1e-6 && f.length_m > 300.0,
            "{pattern}: {}",
            f.length_m
        );
        assert_eq!(f.route.waypoints_m.len(), f.route.is_target.len());
        assert_eq!(
            f.route.is_target.iter().filter(|&&t| t).count(),
            f.sites_m.len(),
            "{pattern}: one required waypoint per site"
        );
        assert!(f.value_db <= f.open_db + 1e-6);
        values.push(f.value_db);
    }
    assert!(
        values[0] > values[1] && values[0] > values[2],
        "active {:.0} against lawn-mower {:.0} and random legs {:.0} dB·cells",
        values[0],
        values[1],
        values[2]
    );
}

#[test]
fn a_budget_shorter_than_the_way_out_and_back_is_a_named_error() {
    let maps = open_ckm();
    let depots = [[20.0, 20.0]];
    let targets = [[250.0, 60.0], [260.0, 250.0]];
    let e = survey(&maps, &depots, &targets, &SurveyRequest::active(3.0)).unwrap_err();
    assert!(
        matches!(
            e,
            MissionError::Survey(SurveyError::BudgetTooShort { uav: 1, .. })
        ),
        "{e}"
    );
    for bad in [0.0, -5.0, f64::NAN] {
        let e = survey(&maps, &depots, &targets, &SurveyRequest::active(bad)).unwrap_err();
        assert!(
            matches!(e, MissionError::Survey(SurveyError::BadBudget { .. })),
            "{e}"
        );
    }
}

#[test]
fn the_mirrored_upper_bound_keeps_no_fly_cells_and_never_falls_below_the_mean() {
    let grid = GridSpec::square_cells(0, 0, 1, 3, 8_000);
    let mean = RadioMap {
        grid,
        rss_dbm: vec![-80.0, f32::NAN, -70.0],
    };
    let lower = RadioMap {
        grid,
        rss_dbm: vec![-86.0, f32::NAN, -69.0],
    };
    let upper = mirrored_upper(&mean, &lower);
    assert_eq!(upper.rss_dbm[0], -74.0);
    assert!(upper.rss_dbm[1].is_nan());
    assert_eq!(upper.rss_dbm[2], -70.0);
}

/// [`open_ckm`] with a walled pocket: a one-cell wall around rows and columns 4..=12
/// (the inside clear but out of reach from anywhere else), and a 6 × 6 building in the
/// middle of the map.
fn walled_ckm() -> (RadioMap, RadioMap, Vec<bool>) {
    let (mut mean, mut lower, observed) = open_ckm();
    for r in 0..40 {
        for c in 0..40 {
            let ring = (4..=12).contains(&r)
                && (4..=12).contains(&c)
                && (r == 4 || r == 12 || c == 4 || c == 12);
            let block = (17..23).contains(&r) && (17..23).contains(&c);
            if ring || block {
                mean.rss_dbm[r * 40 + c] = f32::NAN;
                lower.rss_dbm[r * 40 + c] = f32::NAN;
            }
        }
    }
    (mean, lower, observed)
}

/// Inside the walled pocket of [`walled_ckm`].
fn in_pocket(p: [f64; 2]) -> bool {
    let (r, c) = ((p[1] / 8.0) as usize, (p[0] / 8.0) as usize);
    (5..=11).contains(&r) && (5..=11).contains(&c)
}

#[test]
fn coverage_never_falls_as_the_budget_grows_and_no_leg_has_zero_length() {
    let maps = walled_ckm();
    let depots = [[20.0, 300.0], [300.0, 20.0]];
    let targets = [
        [250.0, 60.0],
        [260.0, 250.0],
        [60.0, 260.0],
        [200.0, 300.0],
        [300.0, 200.0],
        [120.0, 200.0],
    ];
    let mut previous = [0.0f64; 2];
    for budget_m in [150.0, 300.0, 500.0, 800.0, 1_200.0, 2_000.0, 3_000.0] {
        for &pattern in SurveyPattern::VARIANTS {
            let request = SurveyRequest {
                pattern,
                ..SurveyRequest::active(budget_m)
            };
            let flights = survey(&maps, &depots, &targets, &request).unwrap();
            for (k, f) in flights.iter().enumerate() {
                assert!(f.length_m <= budget_m + 1e-6, "{pattern} {budget_m}");
                let mut points = vec![f.route.depot_m];
                points.extend_from_slice(&f.route.waypoints_m);
                points.push(f.route.depot_m);
                for w in points.windows(2) {
                    assert!(
                        distance(w[0], w[1]) > 0.5,
                        "{pattern} {budget_m} m, UAV {k}: a zero-length leg at {:?}",
                        w[0]
                    );
                }
                assert!(!f.sites_m.iter().any(|&p| in_pocket(p)), "{pattern}");
                if pattern == SurveyPattern::Active {
                    assert!(
                        f.value_db >= previous[k] - 1e-9,
                        "UAV {k}: {:.1} dB·cells at {budget_m} m, {:.1} with less",
                        f.value_db,
                        previous[k]
                    );
                    previous[k] = f.value_db;
                }
            }
        }
    }
    // The largest budget flies over every open cell the corridors leave.
    let flights = survey(&maps, &depots, &targets, &SurveyRequest::active(3_000.0)).unwrap();
    for f in &flights {
        assert!(
            f.value_db >= 0.99 * f.open_db,
            "{} of {}",
            f.value_db,
            f.open_db
        );
    }
}

#[test]
fn a_lawn_mower_goes_on_past_a_pocket_it_cannot_reach() {
    let maps = walled_ckm();
    let depots = [[20.0, 20.0]];
    let targets = [[250.0, 60.0], [260.0, 250.0], [60.0, 260.0]];
    let flights = survey(
        &maps,
        &depots,
        &targets,
        &SurveyRequest {
            pattern: SurveyPattern::LawnMower,
            ..SurveyRequest::active(3_000.0)
        },
    )
    .unwrap();
    // Lanes cross the pocket: the points snapped inside it are skipped, and the pattern
    // goes on to its lanes beyond (rows past the pocket's wall).
    let f = &flights[0];
    assert!(f.length_m > 0.8 * 3_000.0, "{} m", f.length_m);
    assert!(!f.sites_m.iter().any(|&p| in_pocket(p)));
    assert!(
        f.sites_m.iter().any(|p| p[1] > 13.0 * 8.0),
        "{:?}",
        f.sites_m
    );
}

#[test]
fn a_depot_no_site_can_be_reached_from_is_named() {
    let (_, lower, _) = walled_ckm();
    let fly = fly_grid(&lower);
    let depot = [68.0, 68.0];
    assert!(in_pocket(depot));
    let mut tour = Tour::new(&fly, depot);
    // Value only outside the pocket.
    let value: Vec<f64> = (0..1600)
        .map(|i| {
            let p = [((i % 40) as f64 + 0.5) * 8.0, ((i / 40) as f64 + 0.5) * 8.0];
            if in_pocket(p) { 0.0 } else { 1.0 }
        })
        .collect();
    tour.orienteer(&value, None, 3, 2_000.0);
    assert!(tour.sites().is_empty());
    let err = tour.no_flight_error(2, 2_000.0);
    assert!(
        matches!(err, SurveyError::NoSiteReachable { uav: 2, tried, .. } if tried > 0),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains("no survey site is reachable from the depot at (68, 68) m"),
        "{text}"
    );
    assert!(!text.contains("inf"), "{text}");
    // Nothing to measure is its own case, and a short budget stays the budget's.
    let mut idle = Tour::new(&fly, [300.0, 300.0]);
    idle.orienteer(&[0.0; 1600], None, 3, 2_000.0);
    assert_eq!(
        idle.no_flight_error(1, 2_000.0),
        SurveyError::NothingToSurvey { uav: 1 }
    );
    let mut short = Tour::new(&fly, [300.0, 300.0]);
    short.orienteer(&value, None, 3, 5.0);
    assert!(matches!(
        short.no_flight_error(1, 5.0),
        SurveyError::BudgetTooShort { .. }
    ));
}
