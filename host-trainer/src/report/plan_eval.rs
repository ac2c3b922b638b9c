//! `ckmfly eval-plan`: the paper's comparison. Six ways to plan and fly a mission, each flown
//! through the same firmware controller and HIL plant (nominal disturbances, the same seed per
//! mission for every method) and scored on the true map; plus the oracle front.
//!
//! Every mission: a map (held-out procedural city, or a ray-traced fixture map), the planner's
//! CKM (the true map plus 2 dB cell noise, standing in for a completed CKM), 10 targets, two
//! UAVs starting near opposite corners, K-means partition. Methods:
//! 1. distance-only order (nearest neighbour + Or-3opt on length), A* via-points, the
//!    proportional (fallback) controller;
//! 2. the same order and via-points flown by the SAC actor (int8, in the firmware);
//! 3. the distance-only order, legs by A* on a CKM cost grid (length + link penalty, see
//!    [`crate::route::comm_astar`]), the fallback controller;
//! 4. a random order, A* via-points, SAC;
//! 5. **stand-in** for the paper's joint SAC (one agent choosing among the unvisited targets
//!    while it flies): the target choice is "nearest unvisited" made up front, flown by SAC. No
//!    joint agent is trained; the row is there so the table has the paper's shape, and says so;
//! 6. proposed: the communication-aware order (P0 bottleneck objective, ILS), A* via-points,
//!    SAC.
//!
//! Oracle: [`crate::route::oracle`] on the same partition and the true map; reported as the
//! best threshold reachable within method 6's flown length, and the gap to its minimum RSS.
//! Parity: method 6 also flown by the float actor on the same seeds.

use std::path::{Path, PathBuf};

use anyhow::Context;
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::runner::{RunConfig, RunScore};
use ckmfly_hil::truth::TruthMap;
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::owned::OwnedActor;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::export::demo::{draw_targets, expand_with_via_points, nearest_free};
use crate::export::files::write_atomic;
use crate::export::package::{FlightLimits, QualityRange, Route, build_package};
use crate::export::quantise::FloatMlp;
use crate::radio::map::RadioMap;
use crate::route::astar::FlyGrid;
use crate::route::comm_astar::{LinkCost, expand_tour};
use crate::route::gat::data::largest_clear_region;
use crate::route::graph::{MissionGraph, fly_grid};
use crate::route::objective::{Objective, TourCost};
use crate::route::oracle::{FrontPoint, best_threshold_within, front};
use crate::route::plan::{Method, MissionPlan, Partition, SolveOptions, route_mission};
use crate::route::three_opt::nearest_neighbour;
use crate::sac::policy::{Pilot, fly, quantise_from_rollouts};
use crate::sac::scenario::{CityMaps, ScenarioConfig, ScenarioPool, noisy_ckm};
use crate::sac::{TEST_SEED_BASE, VALIDATION_SEED_BASE};

/// Settings of `ckmfly eval-plan`.
#[derive(Debug, Clone, PartialEq, clap::Args, Serialize, Deserialize)]
pub struct PlanEvalSettings {
    /// Missions on held-out procedural cities (one city each, seeds from 3,000,000).
    #[arg(long, default_value_t = 50)]
    pub missions: usize,
    /// Folder of ray-traced `.npy` maps (64 × 64, 8 m cells); skipped when missing.
    #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
    pub fixtures: PathBuf,
    /// Missions per fixture map.
    #[arg(long, default_value_t = 5)]
    pub missions_per_fixture: usize,
    /// Targets per mission.
    #[arg(long, default_value_t = 10)]
    pub targets: usize,
    /// Trained actor folder (`actor_float.json`, from `ckmfly train-sac`).
    #[arg(long, default_value = "models/sac")]
    pub actor: PathBuf,
    /// Disturbance level of every flight (multiple of the nominal profile).
    #[arg(long, default_value_t = 1.0)]
    pub level: f64,
    /// Outage threshold q_min (dBm).
    #[arg(long, default_value_t = -95.0)]
    pub q_min_dbm: f64,
    /// Noise of the planner's CKM against the true map (dB per cell).
    #[arg(long, default_value_t = 2.0)]
    pub ckm_noise_db: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/eval_plan")]
    pub out: PathBuf,
}

/// The methods, in the table's order.
pub const METHODS: [&str; 6] = [
    "1 distance TSP + P-controller",
    "2 distance TSP + SAC",
    "3 TSP + CKM-cost A* + P-controller",
    "4 random order + SAC",
    "5 nearest-unvisited + SAC (stand-in for joint SAC)",
    "6 comm-aware order + SAC (proposed)",
];

/// One method's flight of one mission (all UAVs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MissionResult {
    /// Every UAV completed and captured every waypoint.
    pub success: bool,
    /// Total flown length (m).
    pub distance_m: f64,
    /// Lowest true RSS flown by any UAV (dBm).
    pub min_rss_dbm: f64,
    /// Time-weighted fraction of flight below q_min.
    pub outage_fraction: f64,
    /// Longest UAV flight (s).
    pub mission_time_s: f64,
    /// Geofence exits + no-fly entries.
    pub safety_events: u32,
}

impl MissionResult {
    /// One mission from its UAVs' scores: success needs every UAV complete with every target
    /// captured; distances and safety events add up, the minimum RSS and the time are the
    /// worst UAV's, and the outage fraction is weighted by each UAV's flight time.
    pub fn from_scores(scores: &[RunScore]) -> Self {
        let mut result = MissionResult {
            success: true,
            distance_m: 0.0,
            min_rss_dbm: f64::INFINITY,
            outage_fraction: 0.0,
            mission_time_s: 0.0,
            safety_events: 0,
        };
        let (mut outage_s, mut total_s) = (0.0, 0.0);
        for s in scores {
            result.success &= s.completed && s.targets_captured == s.targets_planned;
            result.distance_m += s.path_length_m;
            result.min_rss_dbm = result.min_rss_dbm.min(s.min_rss_dbm);
            outage_s += s.outage_fraction * s.mission_time_s;
            total_s += s.mission_time_s;
            result.mission_time_s = result.mission_time_s.max(s.mission_time_s);
            result.safety_events += s.geofence_exits + s.no_fly_entries;
        }
        result.outage_fraction = if total_s > 0.0 {
            outage_s / total_s
        } else {
            0.0
        };
        result
    }
}

/// Mean with a normal 95 % interval half-width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Mean.
    pub mean: f64,
    /// 1.96 · s / √n.
    pub ci95: f64,
}

/// Mean and normal 95 % half-width of the finite values.
pub fn interval(values: &[f64]) -> Interval {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let (mean, standard_error) = crate::ckm::evaluate::mean_and_standard_error(&v);
    Interval {
        mean,
        // One value: no spread seen, so no width (NaN with none).
        ci95: match v.len() {
            0 => f64::NAN,
            1 => 0.0,
            _ => 1.96 * standard_error,
        },
    }
}

/// One row of `eval_plan.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodRow {
    /// Map set.
    pub map_set: String,
    /// Method.
    pub method: String,
    /// Missions.
    pub missions: usize,
    /// Fraction of missions flown to completion.
    pub success_rate: Interval,
    /// Total distance (m).
    pub distance_m: Interval,
    /// Minimum true RSS (dBm).
    pub min_rss_dbm: Interval,
    /// Outage fraction.
    pub outage_fraction: Interval,
    /// Mission time (s).
    pub mission_time_s: Interval,
    /// Distance over method 1's, per mission.
    pub distance_ratio_to_1: Interval,
    /// Geofence exits + no-fly entries, all missions.
    pub safety_events: u32,
}

/// Oracle summary of one map set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OracleRow {
    /// Map set.
    pub map_set: String,
    /// Best threshold within method 6's flown length plus the capture slack (dBm), over the
    /// missions where the front reaches that length.
    pub threshold_at_proposed_length_dbm: Interval,
    /// Fraction of missions where it does.
    pub defined_fraction: f64,
    /// That threshold minus method 6's minimum RSS (dB; ≥ 0 up to grid effects).
    pub gap_to_proposed_db: Interval,
    /// Best threshold within method 1's flown length (dBm).
    pub threshold_at_distance_length_dbm: Interval,
}

/// int8 (method 6) against the float actor on the same seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParityRow {
    /// Map set.
    pub map_set: String,
    /// |d_int8 − d_f32| / d_f32 per mission.
    pub distance_rel_diff: Interval,
    /// |minRSS_int8 − minRSS_f32| per mission (dB).
    pub min_rss_abs_diff_db: Interval,
    /// Float actor's success rate.
    pub float_success_rate: Interval,
}

/// Everything `eval-plan` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanEvalReport {
    /// Settings.
    pub settings: PlanEvalSettings,
    /// Per map set and method.
    pub rows: Vec<MethodRow>,
    /// Oracle per map set.
    pub oracle: Vec<OracleRow>,
    /// Parity per map set.
    pub parity: Vec<ParityRow>,
    /// Wall time (s).
    pub elapsed_s: f64,
}

/// A map to plan missions on, with its HIL form for scoring flights.
struct EvalMap {
    name: String,
    truth: RadioMap,
    truth_hil: TruthMap,
}

impl EvalMap {
    fn new(name: String, truth: RadioMap) -> Self {
        let truth_hil = TruthMap {
            grid: truth.grid,
            rss_dbm: truth.rss_dbm.clone(),
        };
        EvalMap {
            name,
            truth,
            truth_hil,
        }
    }
}

fn procedural_maps(count: usize) -> Vec<EvalMap> {
    (0..count as u64)
        .map(|i| {
            let city = CityMaps::generate(TEST_SEED_BASE + i);
            EvalMap::new(format!("city {}", TEST_SEED_BASE + i), city.truth)
        })
        .collect()
}

fn fixture_maps(dir: &Path) -> anyhow::Result<Vec<EvalMap>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "npy"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|p| {
            let truth = crate::radio::npy::load_rss_npy(&p, 8.0)?;
            anyhow::ensure!(
                truth.rows() == 64 && truth.cols() == 64,
                "{}: expected a 64 × 64 map, got {} × {}",
                p.display(),
                truth.rows(),
                truth.cols()
            );
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            Ok(EvalMap::new(name, truth))
        })
        .collect()
}

/// The trained float actor and its int8 export, calibrated on its own flights over
/// validation cities (never the test maps).
pub fn load_actor(dir: &Path, seed: u64) -> anyhow::Result<(FloatMlp, OwnedActor)> {
    let path = dir.join("actor_float.json");
    let mlp: FloatMlp =
        serde_json::from_slice(&std::fs::read(&path).with_context(|| {
            format!("reading {} (train with `ckmfly train-sac`)", path.display())
        })?)
        .with_context(|| format!("parsing {}", path.display()))?;
    let pool = ScenarioPool::build(
        VALIDATION_SEED_BASE..VALIDATION_SEED_BASE + 2,
        &ScenarioConfig {
            missions_per_city: 4,
            ..ScenarioConfig::default()
        },
        seed,
    )?;
    let mut observations: Vec<[i16; OBS_LEN]> = Vec::new();
    for (k, s) in pool.scenarios.iter().enumerate() {
        let run = RunConfig {
            seed: seed + k as u64,
            disturbances: Disturbances::NOMINAL,
            ..RunConfig::default()
        };
        let flown = fly(
            &s.package,
            &pool.truths[s.city_index],
            &run,
            Pilot::Float(&mlp),
            true,
        )?;
        observations.extend(flown.observations_q12);
    }
    let actor = quantise_from_rollouts(&mlp, &observations)?;
    Ok((mlp, actor))
}

fn routes_of(plan: &MissionPlan) -> Vec<Route> {
    plan.uavs
        .iter()
        .map(|u| Route::through_targets(u.depot_m, u.targets_m.clone()))
        .collect()
}

fn flights(
    package: &[u8],
    truth: &TruthMap,
    uavs: usize,
    run: &RunConfig,
    pilot: Pilot<'_>,
    trajectories: Option<&mut Vec<Vec<[f64; 2]>>>,
) -> anyhow::Result<MissionResult> {
    let mut scores = Vec::with_capacity(uavs);
    let mut paths = Vec::new();
    for uav in 0..uavs {
        let flown = fly(package, truth, &RunConfig { uav, ..*run }, pilot, false)?;
        scores.push(flown.score);
        paths.push(flown.trajectory_m);
    }
    let result = MissionResult::from_scores(&scores);
    if let Some(t) = trajectories {
        *t = paths;
    }
    Ok(result)
}

/// Per-mission outcome of every method.
struct MissionOutcome {
    results: [MissionResult; 6],
    float6: MissionResult,
    oracle_at_6: f64,
    oracle_at_1: f64,
}

#[allow(clippy::too_many_arguments)]
fn evaluate_mission(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    actor: &OwnedActor,
    mlp: &FloatMlp,
    mission_seed: u64,
    figure: Option<&Path>,
) -> anyhow::Result<MissionOutcome> {
    let mut rng = ChaCha8Rng::seed_from_u64(mission_seed);
    let truth = &map.truth;
    let ckm = noisy_ckm(truth, settings.ckm_noise_db, &mut rng);
    let size_m = truth.cols() as f64 * truth.grid.cell_x_mm() as f64 / 1000.0;
    // Depots and targets on the largest connected region the leg planner can fly (fixture maps
    // at 25 m have walled-in pockets).
    let fly_ckm: FlyGrid = fly_grid(&ckm);
    let mut drawable = RadioMap {
        grid: ckm.grid,
        rss_dbm: vec![f32::NAN; ckm.rss_dbm.len()],
    };
    for i in largest_clear_region(&fly_ckm) {
        drawable.rss_dbm[i] = ckm.rss_dbm[i];
    }
    let depots = [
        nearest_free(&drawable, 30.0, 30.0),
        nearest_free(&drawable, size_m - 30.0, size_m - 30.0),
    ];
    let options = SolveOptions {
        time_limit: None,
        kicks_per_node: 20,
        seed: mission_seed,
        ..SolveOptions::default()
    };
    // A draw can put a target in a pocket a depot cannot reach: draw again (the same for
    // every method, so the comparison stays paired).
    let mut planned = None;
    for _ in 0..20 {
        let targets = draw_targets(&drawable, settings.targets, rng.random());
        if targets.len() != settings.targets {
            continue;
        }
        let plans = route_mission(
            &ckm,
            &depots,
            &targets,
            Partition::Kmeans,
            Objective::Distance,
            Method::DistanceOnly,
            &options,
        )
        .and_then(|d| {
            route_mission(
                &ckm,
                &depots,
                &targets,
                Partition::Kmeans,
                Objective::DEFAULT,
                Method::Ils,
                &options,
            )
            .map(|c| (d, c))
        });
        if let Ok((d, c)) = plans {
            planned = Some((targets, d, c));
            break;
        }
    }
    let (targets, distance_plan, comm_plan) = planned.with_context(|| {
        format!(
            "{}: no plannable set of {} targets in 20 draws",
            map.name, settings.targets
        )
    })?;
    let with_via = |routes: &[Route]| -> anyhow::Result<Vec<Route>> {
        routes
            .iter()
            .map(|r| expand_with_via_points(&fly_ckm, r))
            .collect()
    };
    let distance_routes = routes_of(&distance_plan);
    let random_routes: Vec<Route> = distance_routes
        .iter()
        .map(|r| {
            let mut w = r.waypoints_m.clone();
            w.shuffle(&mut rng);
            Route::through_targets(r.depot_m, w)
        })
        .collect();
    let nearest_routes: Vec<Route> = distance_routes
        .iter()
        .map(|r| {
            let mut points = vec![r.depot_m];
            points.extend_from_slice(&r.waypoints_m);
            let graph = MissionGraph::euclidean(points);
            let order = nearest_neighbour(&TourCost::new(&graph, Objective::Distance), 0);
            Route::through_targets(
                r.depot_m,
                order[1..].iter().map(|&v| r.waypoints_m[v - 1]).collect(),
            )
        })
        .collect();
    let cost_routes: Vec<Route> = distance_routes
        .iter()
        .map(|r| {
            let (waypoints_m, is_target) = expand_tour(
                &fly_ckm,
                &ckm,
                LinkCost {
                    q_min_dbm: settings.q_min_dbm,
                    ..LinkCost::default()
                },
                r.depot_m,
                &r.waypoints_m,
            )?;
            Ok(Route {
                depot_m: r.depot_m,
                waypoints_m,
                is_target,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let limits = FlightLimits::default();
    let quality = QualityRange::default();
    let package = |routes: &[Route], with_actor: bool| -> anyhow::Result<Vec<u8>> {
        build_package(
            &ckm,
            routes,
            &limits,
            &quality,
            with_actor.then(|| actor.clone()),
            "eval-plan",
            mission_seed,
        )
        .to_bytes()
        .map_err(|e| anyhow::anyhow!("encoding package: {e:?}"))
    };
    let distance_legs = with_via(&distance_routes)?;
    let packages = [
        package(&distance_legs, false)?,
        package(&distance_legs, true)?,
        package(&cost_routes, false)?,
        package(&with_via(&random_routes)?, true)?,
        package(&with_via(&nearest_routes)?, true)?,
        package(&with_via(&routes_of(&comm_plan))?, true)?,
    ];
    let run = RunConfig {
        seed: mission_seed,
        disturbances: Disturbances::at_level(settings.level),
        outage_threshold_dbm: settings.q_min_dbm as f32,
        ..RunConfig::default()
    };
    let mut trajectories: Vec<Vec<Vec<[f64; 2]>>> = vec![Vec::new(); 6];
    let mut results = Vec::with_capacity(6);
    for (k, p) in packages.iter().enumerate() {
        results.push(flights(
            p,
            &map.truth_hil,
            depots.len(),
            &run,
            Pilot::Onboard,
            Some(&mut trajectories[k]),
        )?);
    }
    let float6 = flights(
        &packages[5],
        &map.truth_hil,
        depots.len(),
        &run,
        Pilot::Float(mlp),
        None,
    )?;
    let tours: Vec<([f64; 2], Vec<[f64; 2]>)> = comm_plan
        .uavs
        .iter()
        .map(|u| (u.depot_m, u.targets_m.clone()))
        .collect();
    let thresholds: Vec<f64> = (0..=70).map(|k| -125.0 + k as f64).collect();
    let oracle: Vec<FrontPoint> = front(truth, &tours, &thresholds);
    if let Some(path) = figure {
        crate::report::plan_figure::trajectories(path, truth, &trajectories, &targets)?;
    }
    let results: [MissionResult; 6] = results
        .try_into()
        .map_err(|_| anyhow::anyhow!("six methods"))?;
    // The aircraft only has to come within the capture radius of each target; the oracle's
    // tours go to the target cells. Compare at the flown length plus that slack (2r per target).
    let slack_m = 2.0 * limits.capture_radius_m * targets.len() as f64;
    Ok(MissionOutcome {
        oracle_at_6: best_threshold_within(&oracle, results[5].distance_m + slack_m),
        oracle_at_1: best_threshold_within(&oracle, results[0].distance_m + slack_m),
        results,
        float6,
    })
}

fn summarise(set: &str, outcomes: &[MissionOutcome]) -> (Vec<MethodRow>, OracleRow, ParityRow) {
    let rows = (0..6)
        .map(|m| {
            let col = |f: &dyn Fn(&MissionResult) -> f64| -> Vec<f64> {
                outcomes.iter().map(|o| f(&o.results[m])).collect()
            };
            MethodRow {
                map_set: set.into(),
                method: METHODS[m].into(),
                missions: outcomes.len(),
                success_rate: interval(&col(&|r| r.success as u8 as f64)),
                distance_m: interval(&col(&|r| r.distance_m)),
                min_rss_dbm: interval(&col(&|r| r.min_rss_dbm)),
                outage_fraction: interval(&col(&|r| r.outage_fraction)),
                mission_time_s: interval(&col(&|r| r.mission_time_s)),
                distance_ratio_to_1: interval(
                    &outcomes
                        .iter()
                        .map(|o| o.results[m].distance_m / o.results[0].distance_m)
                        .collect::<Vec<_>>(),
                ),
                safety_events: outcomes.iter().map(|o| o.results[m].safety_events).sum(),
            }
        })
        .collect();
    let oracle = OracleRow {
        map_set: set.into(),
        threshold_at_proposed_length_dbm: interval(
            &outcomes.iter().map(|o| o.oracle_at_6).collect::<Vec<_>>(),
        ),
        defined_fraction: outcomes
            .iter()
            .filter(|o| o.oracle_at_6.is_finite())
            .count() as f64
            / outcomes.len().max(1) as f64,
        gap_to_proposed_db: interval(
            &outcomes
                .iter()
                .map(|o| o.oracle_at_6 - o.results[5].min_rss_dbm)
                .collect::<Vec<_>>(),
        ),
        threshold_at_distance_length_dbm: interval(
            &outcomes.iter().map(|o| o.oracle_at_1).collect::<Vec<_>>(),
        ),
    };
    let parity = ParityRow {
        map_set: set.into(),
        distance_rel_diff: interval(
            &outcomes
                .iter()
                .map(|o| {
                    (o.results[5].distance_m - o.float6.distance_m).abs() / o.float6.distance_m
                })
                .collect::<Vec<_>>(),
        ),
        min_rss_abs_diff_db: interval(
            &outcomes
                .iter()
                .map(|o| (o.results[5].min_rss_dbm - o.float6.min_rss_dbm).abs())
                .collect::<Vec<_>>(),
        ),
        float_success_rate: interval(
            &outcomes
                .iter()
                .map(|o| o.float6.success as u8 as f64)
                .collect::<Vec<_>>(),
        ),
    };
    (rows, oracle, parity)
}

fn markdown(report: &PlanEvalReport) -> String {
    let mut s = String::new();
    let f = |i: &Interval, d: usize| format!("{:.*} ± {:.*}", d, i.mean, d, i.ci95);
    s.push_str("| map set | method | missions | success | distance (m) | ratio to 1 | min RSS (dBm) | −MinRSS | outage | time (s) | safety |\n");
    s.push_str("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for r in &report.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.1} | {} | {} | {} |\n",
            r.map_set,
            r.method,
            r.missions,
            f(&r.success_rate, 2),
            f(&r.distance_m, 0),
            f(&r.distance_ratio_to_1, 3),
            f(&r.min_rss_dbm, 1),
            -r.min_rss_dbm.mean,
            f(&r.outage_fraction, 3),
            f(&r.mission_time_s, 0),
            r.safety_events
        ));
    }
    s.push_str("\n| map set | oracle threshold at method 6's length + 2r/target (dBm) | missions where the front reaches it | gap to method 6's min RSS (dB) | oracle threshold at method 1's length + 2r/target (dBm) |\n| --- | --- | --- | --- | --- |\n");
    for o in &report.oracle {
        s.push_str(&format!(
            "| {} | {} | {:.2} | {} | {} |\n",
            o.map_set,
            f(&o.threshold_at_proposed_length_dbm, 1),
            o.defined_fraction,
            f(&o.gap_to_proposed_db, 1),
            f(&o.threshold_at_distance_length_dbm, 1)
        ));
    }
    s.push_str("\n| map set | int8 vs f32 distance (rel.) | int8 vs f32 min RSS (dB) | f32 success |\n| --- | --- | --- | --- |\n");
    for p in &report.parity {
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            p.map_set,
            f(&p.distance_rel_diff, 4),
            f(&p.min_rss_abs_diff_db, 2),
            f(&p.float_success_rate, 2)
        ));
    }
    s
}

/// Runs the comparison and writes `eval_plan.json`, `eval_plan.md` and the figures.
pub fn run(settings: &PlanEvalSettings) -> anyhow::Result<PlanEvalReport> {
    let started = std::time::Instant::now();
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    let (mlp, actor) = load_actor(&settings.actor, settings.seed)?;
    // The demo mission with the trained int8 actor, for `ckmfly-hil campaign`.
    let demo = crate::export::demo::build()?;
    let demo_package = build_package(
        &demo.truth,
        &demo.routes,
        &FlightLimits::default(),
        &QualityRange::default(),
        Some(actor.clone()),
        "demo mission with the trained SAC actor (eval-plan)",
        crate::export::demo::DEMO_CITY_SEED,
    )
    .to_bytes()
    .map_err(|e| anyhow::anyhow!("encoding the demo package: {e:?}"))?;
    write_atomic(&settings.out.join("demo_sac.ckmf"), &demo_package)?;
    // Per map set: its maps and its missions (map index, seed).
    type MapSet = (String, Vec<EvalMap>, Vec<(usize, u64)>);
    let mut sets: Vec<MapSet> = Vec::new();
    let procedural = procedural_maps(settings.missions);
    let missions = (0..procedural.len())
        .map(|i| (i, settings.seed * 1_000_003 + i as u64))
        .collect();
    sets.push(("procedural (held-out)".into(), procedural, missions));
    if settings.fixtures.exists() {
        let maps = fixture_maps(&settings.fixtures)?;
        let missions = (0..maps.len())
            .flat_map(|i| {
                (0..settings.missions_per_fixture)
                    .map(move |k| (i, settings.seed * 7_000_003 + (i * 100 + k) as u64))
            })
            .collect();
        sets.push(("ray-traced fixtures".into(), maps, missions));
    }
    let total: usize = sets.iter().map(|s| s.2.len()).sum();
    let bar = indicatif::ProgressBar::new(total as u64);
    let mut report = PlanEvalReport {
        settings: settings.clone(),
        rows: Vec::new(),
        oracle: Vec::new(),
        parity: Vec::new(),
        elapsed_s: 0.0,
    };
    for (set_index, (name, maps, missions)) in sets.iter().enumerate() {
        if missions.is_empty() {
            continue;
        }
        let mut outcomes = Vec::new();
        for (k, &(map_index, seed)) in missions.iter().enumerate() {
            let map = &maps[map_index];
            let figure =
                (k == 0).then(|| settings.out.join(format!("trajectories_{set_index}.png")));
            outcomes.push(
                evaluate_mission(map, settings, &actor, &mlp, seed, figure.as_deref())
                    .with_context(|| format!("{name}: mission {k} on {}", map.name))?,
            );
            bar.inc(1);
        }
        let (rows, oracle, parity) = summarise(name, &outcomes);
        report.rows.extend(rows);
        report.oracle.push(oracle);
        report.parity.push(parity);
    }
    bar.finish();
    report.elapsed_s = started.elapsed().as_secs_f64();
    write_atomic(
        &settings.out.join("eval_plan.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write_atomic(
        &settings.out.join("eval_plan.md"),
        markdown(&report).as_bytes(),
    )?;
    crate::report::plan_figure::bars(&settings.out.join("bars.png"), &report.rows)?;
    let curve = settings.actor.join("learning_curve.png");
    if curve.exists() {
        std::fs::copy(&curve, settings.out.join("learning_curve.png"))
            .context("copying the learning curve")?;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole comparison at a tiny size, with an untrained actor: every method flies, the
    /// fallback methods stay safe, the oracle is feasible, every file is written.
    #[test]
    fn tiny_comparison_runs_end_to_end() {
        let dir = std::env::temp_dir().join(format!("ckmfly-eval-plan-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("actor")).unwrap();
        let mlp = FloatMlp::random(&[OBS_LEN, 16, 16, 2], 2);
        std::fs::write(
            dir.join("actor/actor_float.json"),
            serde_json::to_string(&mlp).unwrap(),
        )
        .unwrap();
        let settings = PlanEvalSettings {
            missions: 1,
            fixtures: dir.join("no-fixtures"),
            missions_per_fixture: 1,
            targets: 4,
            actor: dir.join("actor"),
            level: 0.5,
            q_min_dbm: -95.0,
            ckm_noise_db: 2.0,
            seed: 5,
            out: dir.join("out"),
        };
        let report = run(&settings).unwrap();
        assert_eq!(report.rows.len(), 6);
        for row in &report.rows {
            assert_eq!(row.missions, 1);
            assert!(row.distance_m.mean > 100.0, "{row:?}");
        }
        // The fallback methods (1, 3) complete the mission and never leave the safe set.
        for k in [0, 2] {
            assert_eq!(
                report.rows[k].success_rate.mean, 1.0,
                "{:?}",
                report.rows[k]
            );
            assert_eq!(report.rows[k].safety_events, 0);
        }
        assert!((report.rows[0].distance_ratio_to_1.mean - 1.0).abs() < 1e-12);
        assert!(
            report.oracle[0]
                .threshold_at_distance_length_dbm
                .mean
                .is_finite()
        );
        for file in [
            "eval_plan.json",
            "eval_plan.md",
            "bars.png",
            "trajectories_0.png",
            "demo_sac.ckmf",
        ] {
            assert!(settings.out.join(file).exists(), "{file} missing");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
