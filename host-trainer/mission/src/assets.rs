//! The embedded default scenario: a procedural city, 12 inspection targets, 2 UAVs.
//! `ckmfly export-demo` writes its package, its true map and a bench package to
//! `hil-sim/assets/`; the HIL harness flies them by default.

use crate::error::MissionError;
use ckmfly_shared::observation::{self, OBS_LEN, ObservationInputs};
use ckmfly_shared::owned::OwnedPackage;
use ckmfly_shared::schema::WeightFormat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use ckmfly_package::build::{FlightLimits, QualityRange, build_package};
use ckmfly_package::quantise::{FloatMlp, quantise_actor};
use ckmfly_radio::city::{City, CityConfig};
use ckmfly_radio::map::{RadioConfig, RadioMap};
use ckmfly_route::astar::FlyGrid;
use ckmfly_route::legs::{Route, expand_with_via_points};
use ckmfly_route::targets::{draw_targets, nearest_free};
use ckmfly_route::{kmeans, tsp};

/// Seed of the demo city (never used for training or evaluation).
pub const DEMO_CITY_SEED: u64 = 20_261_213;
/// Inspection targets in the demo.
pub const DEMO_TARGETS: usize = 12;

/// Everything the demo export produces.
pub struct Demo {
    /// The city.
    pub city: City,
    /// Its true RSS map.
    pub truth: RadioMap,
    /// Per-UAV routes.
    pub routes: Vec<Route>,
    /// Mission package (no actor yet: the fallback flies it).
    pub package: OwnedPackage,
    /// Same mission with a seeded random 12-64-64-2 actor, for size and latency checks.
    pub bench_package: OwnedPackage,
}

/// Observations from random states over the package's CKM (for calibration).
pub fn calibration_observations(
    package_bytes: &[u8],
    count: usize,
    seed: u64,
) -> Result<Vec<[i16; OBS_LEN]>, MissionError> {
    let package = ckmfly_firmware::parse(package_bytes).map_err(|e| MissionError::Package {
        what: "package rejected".into(),
        why: e.to_string(),
    })?;
    let map = package.ckm();
    let g = package.grid();
    let plan = package.plan(0).ok_or_else(|| MissionError::Package {
        what: "calibration observations".into(),
        why: "the package has no UAV".into(),
    })?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Ok((0..count)
        .map(|_| {
            let mut point = || {
                [
                    rng.random_range(g.x_min_mm..g.x_end_mm()),
                    rng.random_range(g.y_min_mm..g.y_end_mm()),
                ]
            };
            let (position_mm, goal_mm) = (point(), point());
            let v = plan.speed_max_mm_s;
            let velocity_mm_s = [rng.random_range(-v..=v), rng.random_range(-v..=v)];
            observation::build(
                &ObservationInputs {
                    position_mm,
                    velocity_mm_s,
                    goal_mm,
                    speed_max_mm_s: v,
                },
                &map,
            )
        })
        .collect())
}

/// Builds the demo (deterministic: the same bytes every time).
pub fn build() -> Result<Demo, MissionError> {
    let city = City::generate(&CityConfig::default(), DEMO_CITY_SEED);
    let truth = ckmfly_radio::map::compute(&city, &RadioConfig::default(), DEMO_CITY_SEED);
    let targets = draw_targets(&truth, DEMO_TARGETS, DEMO_CITY_SEED + 1);
    let size_m = city.cols as f64 * city.cell_m;
    let depots = [
        nearest_free(&truth, 30.0, 30.0),
        nearest_free(&truth, size_m - 30.0, size_m - 30.0),
    ];
    let assignment = kmeans::cluster(&targets, &depots);
    let routes: Vec<Route> = depots
        .iter()
        .enumerate()
        .map(|(k, &depot)| {
            let mine: Vec<[f64; 2]> = targets
                .iter()
                .zip(&assignment)
                .filter(|(_, a)| **a == k)
                .map(|(t, _)| *t)
                .collect();
            let order = tsp::order(depot, &mine);
            Route::through_targets(depot, order.iter().map(|&i| mine[i]).collect())
        })
        .collect();
    let fly = FlyGrid::with_clearance(&truth.free_mask(), truth.rows(), truth.cols(), city.cell_m);
    let routes = routes
        .iter()
        .map(|r| expand_with_via_points(&fly, r))
        .collect::<Result<Vec<_>, _>>()?;
    let limits = FlightLimits::default();
    let quality = QualityRange::default();
    let notes = format!(
        "demo: procedural city seed {DEMO_CITY_SEED}, {DEMO_TARGETS} targets, distance-only TSP order, A* via-points"
    );
    let package = build_package(
        &truth,
        &routes,
        &limits,
        &quality,
        None,
        &notes,
        DEMO_CITY_SEED,
    );
    let bytes = package.to_bytes().map_err(|e| MissionError::Package {
        what: "encoding the demo package".into(),
        why: e.to_string(),
    })?;
    let calibration = calibration_observations(&bytes, 4096, 1)?;
    let mlp = FloatMlp::random(&[OBS_LEN, 64, 64, 2], 1);
    let actor = quantise_actor(&mlp, &calibration, WeightFormat::I16RowPairs)?;
    let bench_notes = format!(
        "{notes}; bench actor: random 12-64-64-2 (He init, seed 1), int16 row-pair storage"
    );
    let bench_package = build_package(
        &truth,
        &routes,
        &limits,
        &quality,
        Some(actor),
        &bench_notes,
        DEMO_CITY_SEED,
    );
    Ok(Demo {
        city,
        truth,
        routes,
        package,
        bench_package,
    })
}
