//! The embedded default scenario: a procedural city, 12 inspection targets, 2 UAVs.
//! `ckmfly export-demo` writes its package, its true map and a bench package to
//! `hil-sim/assets/`; the HIL harness flies them by default.

use anyhow::Context;
use ckmfly_shared::observation::{self, OBS_LEN, ObservationInputs};
use ckmfly_shared::owned::OwnedPackage;
use ckmfly_shared::schema::WeightFormat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::export::package::{FlightLimits, QualityRange, Route, build_package};
use crate::export::quantise::{FloatMlp, quantise_actor};
use crate::radio::city::{City, CityConfig};
use crate::radio::map::{RadioConfig, RadioMap};
use crate::route::astar::FlyGrid;
use crate::route::{kmeans, tsp};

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

/// Centre of the free cell nearest to (x, y) m.
pub fn nearest_free(map: &RadioMap, x_m: f64, y_m: f64) -> [f64; 2] {
    let cell = map.grid.cell_x_mm() as f64 / 1000.0;
    let mut best = ([x_m, y_m], f64::INFINITY);
    for r in 0..map.rows() {
        for c in 0..map.cols() {
            if map.at(r, c).is_finite() {
                let p = [(c as f64 + 0.5) * cell, (r as f64 + 0.5) * cell];
                let d = (p[0] - x_m).powi(2) + (p[1] - y_m).powi(2);
                if d < best.1 {
                    best = (p, d);
                }
            }
        }
    }
    best.0
}

/// Targets at free cell centres, at least 40 m apart and 24 m from the edges.
pub fn draw_targets(map: &RadioMap, count: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cell = map.grid.cell_x_mm() as f64 / 1000.0;
    let mut out: Vec<[f64; 2]> = Vec::new();
    for _ in 0..100_000 {
        if out.len() == count {
            break;
        }
        let (r, c) = (
            rng.random_range(3..map.rows() - 3),
            rng.random_range(3..map.cols() - 3),
        );
        if !map.at(r, c).is_finite() {
            continue;
        }
        let p = [(c as f64 + 0.5) * cell, (r as f64 + 0.5) * cell];
        if out
            .iter()
            .all(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() >= 40.0)
        {
            out.push(p);
        }
    }
    out
}

/// Observations from random states over the package's CKM (for calibration).
pub fn calibration_observations(
    package_bytes: &[u8],
    count: usize,
    seed: u64,
) -> anyhow::Result<Vec<[i16; OBS_LEN]>> {
    let package = ckmfly_firmware::parse(package_bytes)
        .map_err(|e| anyhow::anyhow!("package rejected: {e:?}"))?;
    let map = package.ckm();
    let g = package.grid();
    let plan = package.plan(0).context("package has no UAV")?;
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

/// Expands a closed tour into the waypoints the aircraft flies: A* via-points on every leg
/// (depot → targets → depot), the final depot left out (the controller returns there itself).
pub fn expand_with_via_points(grid: &FlyGrid, route: &Route) -> anyhow::Result<Route> {
    let mut stops = vec![route.depot_m];
    stops.extend(route.waypoints_m.iter().copied());
    stops.push(route.depot_m);
    let mut waypoints = Vec::new();
    let mut is_target = Vec::new();
    for leg in stops.windows(2) {
        let via = grid
            .plan(leg[0], leg[1])
            .with_context(|| format!("no clear path from {:?} to {:?}", leg[0], leg[1]))?;
        // Every leg ends at its stop: the last point is the target, the rest via-points.
        is_target.extend((0..via.len()).map(|k| k + 1 == via.len()));
        waypoints.extend(via);
    }
    waypoints.pop();
    is_target.pop();
    Ok(Route {
        depot_m: route.depot_m,
        waypoints_m: waypoints,
        is_target,
    })
}

/// Builds the demo (deterministic: the same bytes every time).
pub fn build() -> anyhow::Result<Demo> {
    let city = City::generate(&CityConfig::default(), DEMO_CITY_SEED);
    let truth = RadioMap::compute(&city, &RadioConfig::default(), DEMO_CITY_SEED);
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
        .collect::<anyhow::Result<Vec<_>>>()?;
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
    let bytes = package
        .to_bytes()
        .map_err(|e| anyhow::anyhow!("encoding demo package: {e:?}"))?;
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
