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
//!    [`ckmfly_route::comm_astar`]), the fallback controller;
//! 4. a random order, A* via-points, SAC;
//! 5. **stand-in** for the paper's joint SAC (one agent choosing among the unvisited targets
//!    while it flies): the target choice is "nearest unvisited" made up front, flown by SAC. No
//!    joint agent is trained; the row is there so the table has the paper's shape, and says so;
//! 6. proposed: the communication-aware order (P0 bottleneck objective, ILS), A* via-points,
//!    SAC.
//!
//! Oracle: [`ckmfly_route::oracle`] on the same partition and the true map; reported as the
//! best threshold reachable within method 6's flown length, and the gap to its minimum RSS.
//! Parity: method 6 also flown by the float actor on the same seeds. The methods are the
//! entries of [`PlanMethod`].

use std::path::{Path, PathBuf};

use anyhow::Context;
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::score::RunConfig;
use ckmfly_shared::owned::OwnedActor;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use ckmfly_mission::score::MissionResult;
use ckmfly_package::build::{FlightLimits, QualityRange, build_package};
use ckmfly_package::quantise::FloatMlp;
use ckmfly_radio::files::write_atomic;
use ckmfly_radio::map::RadioMap;
use ckmfly_report::plan_figure::Bar;
use ckmfly_report::stats::{Interval, interval};
use ckmfly_route::astar::FlyGrid;
use ckmfly_route::comm_astar::{LinkCost, expand_tour};
use ckmfly_route::gat::data::largest_clear_region;
use ckmfly_route::graph::{MissionGraph, fly_grid};
use ckmfly_route::legs::Route;
use ckmfly_route::legs::expand_with_via_points;
use ckmfly_route::objective::{Objective, TourCost};
use ckmfly_route::oracle::{FrontPoint, best_threshold_within, front};
use ckmfly_route::plan::{Method, MissionPlan, Partition, SolveOptions, route_mission};
use ckmfly_route::targets::{draw_targets, nearest_free};
use ckmfly_route::three_opt::nearest_neighbour;
use ckmfly_sac::TEST_SEED_BASE;
use ckmfly_sac::policy::{Pilot, fly, load_actor};
use ckmfly_sac::scenario::{CityMaps, noisy_ckm};

/// Settings of `ckmfly eval-plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanEvalSettings {
    /// Missions on held-out procedural cities (one city each, seeds from 3,000,000).
    pub missions: usize,
    /// Folder of ray-traced `.npy` maps (64 × 64, 8 m cells); skipped when missing.
    pub fixtures: PathBuf,
    /// Missions per fixture map.
    pub missions_per_fixture: usize,
    /// Targets per mission.
    pub targets: usize,
    /// Trained actor folder (`actor_float.json`, from `ckmfly train-sac`).
    pub actor: PathBuf,
    /// Disturbance level of every flight (multiple of the nominal profile).
    pub level: f64,
    /// Outage threshold q_min (dBm).
    pub q_min_dbm: f64,
    /// Noise of the planner's CKM against the true map (dB per cell).
    pub ckm_noise_db: f64,
    /// Seed.
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
}

impl Default for PlanEvalSettings {
    fn default() -> Self {
        PlanEvalSettings {
            missions: 50,
            fixtures: "host-trainer/tests/fixtures/raytraced".into(),
            missions_per_fixture: 5,
            targets: 10,
            actor: "models/sac".into(),
            level: 1.0,
            q_min_dbm: -95.0,
            ckm_noise_db: 2.0,
            seed: 1,
            out: "out/eval_plan".into(),
        }
    }
}

/// A way to plan and fly a mission: one row of every table. Adding a baseline is one variant
/// here, its label, its flier and its routes in [`PlanMethod::routes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum PlanMethod {
    /// 1: distance-only order, A* via-points, the proportional (fallback) controller.
    DistanceP,
    /// 2: the same order and via-points flown by the SAC actor.
    DistanceSac,
    /// 3: the distance-only order, legs by A* on a CKM cost grid, the fallback controller.
    CostAstarP,
    /// 4: a random order, A* via-points, SAC.
    RandomSac,
    /// 5: nearest-unvisited order made up front, SAC (a stand-in for the paper's joint SAC).
    NearestSac,
    /// 6: the communication-aware order (P0 bottleneck objective, ILS), A* via-points, SAC.
    Proposed,
}

impl PlanMethod {
    /// Every method, in the tables' order.
    pub const ALL: [PlanMethod; 6] = [
        PlanMethod::DistanceP,
        PlanMethod::DistanceSac,
        PlanMethod::CostAstarP,
        PlanMethod::RandomSac,
        PlanMethod::NearestSac,
        PlanMethod::Proposed,
    ];
    /// The method every other is paired against (ratios, the oracle's second column).
    pub const BASELINE: PlanMethod = PlanMethod::DistanceP;

    /// The row label of the tables.
    pub fn label(self) -> &'static str {
        match self {
            PlanMethod::DistanceP => "1 distance TSP + P-controller",
            PlanMethod::DistanceSac => "2 distance TSP + SAC",
            PlanMethod::CostAstarP => "3 TSP + CKM-cost A* + P-controller",
            PlanMethod::RandomSac => "4 random order + SAC",
            PlanMethod::NearestSac => "5 nearest-unvisited + SAC (stand-in for joint SAC)",
            PlanMethod::Proposed => "6 comm-aware order + SAC (proposed)",
        }
    }

    /// Whether the package carries the SAC actor (else the proportional fallback flies).
    fn flies_sac(self) -> bool {
        !matches!(self, PlanMethod::DistanceP | PlanMethod::CostAstarP)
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

/// A map to plan missions on; flights are scored on its truth.
struct EvalMap {
    name: String,
    truth: RadioMap,
}

impl EvalMap {
    fn new(name: String, truth: RadioMap) -> Self {
        EvalMap { name, truth }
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
            let truth = ckmfly_radio::npy::load_rss_npy(&p, 8.0)?;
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

fn routes_of(plan: &MissionPlan) -> Vec<Route> {
    plan.uavs
        .iter()
        .map(|u| Route::through_targets(u.depot_m, u.targets_m.clone()))
        .collect()
}

fn flights(
    package: &[u8],
    truth: &RadioMap,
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
    /// One result per [`PlanMethod::ALL`] entry, in that order.
    results: Vec<(PlanMethod, MissionResult)>,
    /// The proposed method flown by the float actor on the same seeds.
    float_proposed: MissionResult,
    /// The oracle's best threshold within the proposed method's flown length (+ slack).
    oracle_at_proposed: f64,
    /// The same within the baseline's flown length.
    oracle_at_baseline: f64,
}

impl MissionOutcome {
    fn result(&self, method: PlanMethod) -> &MissionResult {
        &self
            .results
            .iter()
            .find(|(m, _)| *m == method)
            .unwrap_or_else(|| unreachable!("every method is flown"))
            .1
    }
}

/// One mission as the planners see it: the noisy planning CKM, its flyable grid, the depots,
/// the targets and the two orders (distance-only and communication-aware).
struct Mission {
    ckm: RadioMap,
    fly: FlyGrid,
    depots: [[f64; 2]; 2],
    targets: Vec<[f64; 2]>,
    distance_plan: MissionPlan,
    comm_plan: MissionPlan,
}

/// Draws the mission of `mission_seed` on `map`: the planning CKM, depots near opposite
/// corners of the largest flyable region, and targets both orders can route (a draw with a
/// target in a pocket no depot reaches is drawn again, the same for every method).
fn draw_mission(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    rng: &mut ChaCha8Rng,
    mission_seed: u64,
) -> anyhow::Result<Mission> {
    let truth = &map.truth;
    let ckm = noisy_ckm(truth, settings.ckm_noise_db, rng);
    let size_m = truth.cols() as f64 * truth.grid.cell_x_mm() as f64 / 1000.0;
    // Depots and targets on the largest connected region the leg planner can fly (fixture maps
    // at 25 m have walled-in pockets).
    let fly: FlyGrid = fly_grid(&ckm);
    let mut drawable = RadioMap {
        grid: ckm.grid,
        rss_dbm: vec![f32::NAN; ckm.rss_dbm.len()],
    };
    for i in largest_clear_region(&fly) {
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
    let route = |targets: &[[f64; 2]], objective, method| {
        route_mission(
            &ckm,
            &depots,
            targets,
            Partition::Kmeans,
            objective,
            method,
            &options,
        )
    };
    for _ in 0..20 {
        let targets = draw_targets(&drawable, settings.targets, rng.random());
        if targets.len() != settings.targets {
            continue;
        }
        let plans = route(&targets, Objective::Distance, Method::DistanceOnly)
            .and_then(|d| route(&targets, Objective::DEFAULT, Method::Ils).map(|c| (d, c)));
        if let Ok((distance_plan, comm_plan)) = plans {
            return Ok(Mission {
                ckm,
                fly,
                depots,
                targets,
                distance_plan,
                comm_plan,
            });
        }
    }
    anyhow::bail!(
        "{}: no plannable set of {} targets in 20 draws",
        map.name,
        settings.targets
    )
}

impl PlanMethod {
    /// The routes `self` flies on `mission` (via-points included); `rng` shuffles the random
    /// order.
    fn routes(
        self,
        mission: &Mission,
        settings: &PlanEvalSettings,
        rng: &mut ChaCha8Rng,
    ) -> anyhow::Result<Vec<Route>> {
        let distance_routes = routes_of(&mission.distance_plan);
        let with_via = |routes: Vec<Route>| -> anyhow::Result<Vec<Route>> {
            routes
                .iter()
                .map(|r| expand_with_via_points(&mission.fly, r))
                .collect()
        };
        match self {
            PlanMethod::DistanceP | PlanMethod::DistanceSac => with_via(distance_routes),
            PlanMethod::CostAstarP => distance_routes
                .iter()
                .map(|r| {
                    let (waypoints_m, is_target) = expand_tour(
                        &mission.fly,
                        &mission.ckm,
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
                .collect(),
            PlanMethod::RandomSac => with_via(
                distance_routes
                    .iter()
                    .map(|r| {
                        let mut w = r.waypoints_m.clone();
                        w.shuffle(rng);
                        Route::through_targets(r.depot_m, w)
                    })
                    .collect(),
            ),
            PlanMethod::NearestSac => with_via(
                distance_routes
                    .iter()
                    .map(|r| {
                        let mut points = vec![r.depot_m];
                        points.extend_from_slice(&r.waypoints_m);
                        let graph = MissionGraph::euclidean(points);
                        let order =
                            nearest_neighbour(&TourCost::new(&graph, Objective::Distance), 0);
                        Route::through_targets(
                            r.depot_m,
                            order[1..].iter().map(|&v| r.waypoints_m[v - 1]).collect(),
                        )
                    })
                    .collect(),
            ),
            PlanMethod::Proposed => with_via(routes_of(&mission.comm_plan)),
        }
    }
}

/// Plans `map`'s mission of `mission_seed` with every method, flies each through the firmware
/// and the HIL plant, and scores the oracle; `figure` draws every method's trajectories.
fn evaluate_mission(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    (actor, mlp): (&OwnedActor, &FloatMlp),
    mission_seed: u64,
    figure: Option<&Path>,
) -> anyhow::Result<MissionOutcome> {
    let mut rng = ChaCha8Rng::seed_from_u64(mission_seed);
    let mission = draw_mission(map, settings, &mut rng, mission_seed)?;
    // Routes in method order: the random order's shuffle draws from the mission's stream.
    let routes: Vec<Vec<Route>> = PlanMethod::ALL
        .iter()
        .map(|m| m.routes(&mission, settings, &mut rng))
        .collect::<anyhow::Result<_>>()?;
    let limits = FlightLimits::default();
    let package = |routes: &[Route], with_actor: bool| -> anyhow::Result<Vec<u8>> {
        build_package(
            &mission.ckm,
            routes,
            &limits,
            &QualityRange::default(),
            with_actor.then(|| actor.clone()),
            "eval-plan",
            mission_seed,
        )
        .to_bytes()
        .map_err(|e| anyhow::anyhow!("encoding package: {e}"))
    };
    let run = RunConfig {
        seed: mission_seed,
        disturbances: Disturbances::at_level(settings.level),
        outage_threshold_dbm: settings.q_min_dbm as f32,
        ..RunConfig::default()
    };
    let uavs = mission.depots.len();
    let mut trajectories: Vec<Vec<Vec<[f64; 2]>>> = Vec::new();
    let mut results = Vec::new();
    let mut proposed_package = Vec::new();
    for (method, routes) in PlanMethod::ALL.iter().zip(&routes) {
        let bytes = package(routes, method.flies_sac())?;
        let mut paths = Vec::new();
        let result = flights(
            &bytes,
            &map.truth,
            uavs,
            &run,
            Pilot::Onboard,
            Some(&mut paths),
        )?;
        results.push((*method, result));
        trajectories.push(paths);
        if *method == PlanMethod::Proposed {
            proposed_package = bytes;
        }
    }
    let float_proposed = flights(
        &proposed_package,
        &map.truth,
        uavs,
        &run,
        Pilot::Float(mlp),
        None,
    )?;
    if let Some(path) = figure {
        ckmfly_report::plan_figure::trajectories(
            path,
            &map.truth,
            &trajectories,
            &mission.targets,
        )?;
    }
    let tours: Vec<([f64; 2], Vec<[f64; 2]>)> = mission
        .comm_plan
        .uavs
        .iter()
        .map(|u| (u.depot_m, u.targets_m.clone()))
        .collect();
    let thresholds: Vec<f64> = (0..=70).map(|k| -125.0 + k as f64).collect();
    let oracle: Vec<FrontPoint> = front(&map.truth, &tours, &thresholds);
    // The aircraft only has to come within the capture radius of each target; the oracle's
    // tours go to the target cells. Compare at the flown length plus that slack (2r per target).
    let slack_m = 2.0 * limits.capture_radius_m * mission.targets.len() as f64;
    let mut outcome = MissionOutcome {
        results,
        float_proposed,
        oracle_at_proposed: 0.0,
        oracle_at_baseline: 0.0,
    };
    outcome.oracle_at_proposed = best_threshold_within(
        &oracle,
        outcome.result(PlanMethod::Proposed).distance_m + slack_m,
    );
    outcome.oracle_at_baseline = best_threshold_within(
        &oracle,
        outcome.result(PlanMethod::BASELINE).distance_m + slack_m,
    );
    Ok(outcome)
}

fn summarise(set: &str, outcomes: &[MissionOutcome]) -> (Vec<MethodRow>, OracleRow, ParityRow) {
    let per_mission = |f: &dyn Fn(&MissionOutcome) -> f64| -> Interval {
        interval(&outcomes.iter().map(f).collect::<Vec<_>>())
    };
    let rows = PlanMethod::ALL
        .iter()
        .map(|&m| {
            let col = |f: &dyn Fn(&MissionResult) -> f64| per_mission(&|o| f(o.result(m)));
            MethodRow {
                map_set: set.into(),
                method: m.label().into(),
                missions: outcomes.len(),
                success_rate: col(&|r| r.success as u8 as f64),
                distance_m: col(&|r| r.distance_m),
                min_rss_dbm: col(&|r| r.min_rss_dbm),
                outage_fraction: col(&|r| r.outage_fraction),
                mission_time_s: col(&|r| r.mission_time_s),
                distance_ratio_to_1: per_mission(&|o| {
                    o.result(m).distance_m / o.result(PlanMethod::BASELINE).distance_m
                }),
                safety_events: outcomes.iter().map(|o| o.result(m).safety_events).sum(),
            }
        })
        .collect();
    let proposed = |o: &MissionOutcome| *o.result(PlanMethod::Proposed);
    let oracle = OracleRow {
        map_set: set.into(),
        threshold_at_proposed_length_dbm: per_mission(&|o| o.oracle_at_proposed),
        defined_fraction: outcomes
            .iter()
            .filter(|o| o.oracle_at_proposed.is_finite())
            .count() as f64
            / outcomes.len().max(1) as f64,
        gap_to_proposed_db: per_mission(&|o| o.oracle_at_proposed - proposed(o).min_rss_dbm),
        threshold_at_distance_length_dbm: per_mission(&|o| o.oracle_at_baseline),
    };
    let parity = ParityRow {
        map_set: set.into(),
        distance_rel_diff: per_mission(&|o| {
            (proposed(o).distance_m - o.float_proposed.distance_m).abs()
                / o.float_proposed.distance_m
        }),
        min_rss_abs_diff_db: per_mission(&|o| {
            (proposed(o).min_rss_dbm - o.float_proposed.min_rss_dbm).abs()
        }),
        float_success_rate: per_mission(&|o| o.float_proposed.success as u8 as f64),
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
    let demo = ckmfly_mission::assets::build()?;
    let demo_package = build_package(
        &demo.truth,
        &demo.routes,
        &FlightLimits::default(),
        &QualityRange::default(),
        Some(actor.clone()),
        "demo mission with the trained SAC actor (eval-plan)",
        ckmfly_mission::assets::DEMO_CITY_SEED,
    )
    .to_bytes()
    .map_err(|e| anyhow::anyhow!("encoding the demo package: {e}"))?;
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
                evaluate_mission(map, settings, (&actor, &mlp), seed, figure.as_deref())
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
    let bars: Vec<Bar> = report
        .rows
        .iter()
        .map(|r| Bar {
            map_set: &r.map_set,
            distance_m: r.distance_m,
            min_rss_dbm: r.min_rss_dbm,
            highlight: r.method == PlanMethod::Proposed.label(),
        })
        .collect();
    ckmfly_report::plan_figure::bars(&settings.out.join("bars.png"), &bars)?;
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
    use ckmfly_shared::observation::OBS_LEN;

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
        assert_eq!(report.rows.len(), PlanMethod::ALL.len());
        for row in &report.rows {
            assert_eq!(row.missions, 1);
            assert!(row.distance_m.mean > 100.0, "{row:?}");
        }
        // The fallback methods complete the mission and never leave the safe set.
        for k in PlanMethod::ALL
            .iter()
            .enumerate()
            .filter(|(_, m)| !m.flies_sac())
            .map(|(k, _)| k)
        {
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
