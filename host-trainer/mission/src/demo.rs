//! `ckmfly demo`, the main job: a procedural city → simulated survey flights on two days →
//! time-accumulated CKM → geometry-aware completion (heights and station) → K-means → P0 over
//! the leg fronts (the order and every leg's corridor, on the lower confidence bound) → one
//! quantised package per UAV, flown by the firmware's proportional law along the corridors'
//! via-points (and, as a second row, by the SAC actor) → HIL Monte-Carlo scored on the *true*
//! map, against the distance-only baseline and the same planner on a perfect map; then one
//! round of learning from the flight: the aircraft's RSS logs are folded into the CKM, which is
//! completed and planned again, and the second mission flown.
//!
//! Everything goes through the paths a user takes: the logs, the mission file and the
//! packages are files in the output folder, planned by [`crate::plan::plan`], flown by the
//! firmware in the HIL harness.

use ckmfly_fronts::promise::CalibrationWorld;
use std::path::{Path, PathBuf};

use ckmfly_hil::campaign::parallel_map;
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::faults::wilson95;
use ckmfly_hil::runner::run_logged;
use ckmfly_hil::score::RunConfig;
use ckmfly_shared::owned::OwnedActor;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::assets::DEMO_CITY_SEED;
use crate::config::{CkmSource, LimitsConfig, OriginConfig, PlanConfig, RoutingConfig};
use crate::error::{FieldError, MissionError};
use crate::plan::{Planned, plan, plan_over};
use crate::score::MissionResult;
use crate::survey::{PlannedSurvey, SurveyRequest, survey_plan};
use ckmfly_ckm::build::CompletionMethod;
use ckmfly_ckm::log::write_log;
use ckmfly_ckm::survey::random_survey;
use ckmfly_radio::city::CityConfig;
use ckmfly_radio::files::{write_atomic, write_folder_atomic};
use ckmfly_radio::map::{RadioConfig, RadioMap};
use ckmfly_radio::npy::save_rss_npy;
use ckmfly_report::demo_figure::DrawnRoute;
use ckmfly_report::stats::{Interval, interval};
use ckmfly_route::graph::fly_grid;
use ckmfly_route::instances::largest_clear_region;
use ckmfly_route::objective::ObjectiveKind;
use ckmfly_route::plan::{Method, Planner};
use ckmfly_route::targets::{draw_targets, nearest_free};
use ckmfly_sac::policy::load_actor;
use ckmfly_types::file::{FileAction, FileResult};

/// Settings of `ckmfly demo`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoSettings {
    /// Output folder (logs, mission file, CKM, packages, flight logs, figures, report).
    pub out: PathBuf,
    /// Procedural city seed (the demo city by default, which training and selection never saw).
    pub city_seed: u64,
    /// Inspection targets.
    pub targets: usize,
    /// Survey legs per receiver per day (two receivers, two days).
    pub survey_legs: usize,
    /// HIL runs per UAV per disturbance level.
    pub runs: usize,
    /// Disturbance levels (multiples of the nominal profile).
    pub levels: Vec<f64>,
    /// Completion method of the CKM.
    pub method: CompletionMethod,
    /// Diffusion samples.
    pub samples: usize,
    /// Training folder of the completion model (None: the method's default folder).
    pub model: Option<PathBuf>,
    /// Trained actor folder flown in the comparison's SAC row (None: the shipped `models/sac`).
    /// The planned packages carry no actor (the proportional law flies them), so neither does
    /// the mission file.
    #[serde(default)]
    pub actor: Option<PathBuf>,
    /// Objective of the proposed order: bottleneck (P0), mean-link or distance.
    pub objective: ObjectiveKind,
    /// λ of the objective (m/dB).
    pub lambda_m_per_db: f64,
    /// RSS noise of the aircraft's radio (dB).
    pub rss_noise_db: f64,
    /// Outage threshold (dBm).
    pub q_min_dbm: f64,
    /// Replace an existing output folder that is not a previous demo's (a previous demo's
    /// output is always replaced).
    pub force: bool,
    /// No progress bars.
    pub quiet: bool,
    /// Format of the figures.
    #[serde(default)]
    pub figure_format: ckmfly_report::render::FigureFormat,
    /// Sign the planned packages with this operator key (`ckmfly keygen`).
    #[serde(default)]
    pub sign_key: Option<PathBuf>,
    /// Length of the active survey flight each UAV flies before the surveyed plan (m).
    #[serde(default = "default_survey_budget_m")]
    pub survey_budget_m: f64,
}

fn default_survey_budget_m() -> f64 {
    1_000.0
}

impl Default for DemoSettings {
    fn default() -> Self {
        DemoSettings {
            out: "out/demo".into(),
            city_seed: DEMO_CITY_SEED,
            targets: 12,
            survey_legs: 4,
            runs: 20,
            levels: vec![0.5, 1.0, 1.5],
            method: CompletionMethod::Auto,
            samples: 8,
            model: None,
            actor: None,
            objective: ObjectiveKind::Bottleneck,
            lambda_m_per_db: 10.0,
            rss_noise_db: 2.0,
            q_min_dbm: -95.0,
            force: false,
            quiet: false,
            figure_format: ckmfly_report::render::FigureFormat::Png,
            sign_key: None,
            survey_budget_m: default_survey_budget_m(),
        }
    }
}

/// One plan flown over every seed and level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoRow {
    /// What was flown.
    pub name: String,
    /// Missions (every UAV of one seed and level).
    pub missions: usize,
    /// Missions where every UAV captured every target and returned.
    pub completed: usize,
    /// Wilson 95 % interval of the completion rate.
    pub completed_ci95: (f64, f64),
    /// Total flown length (m).
    pub distance_m: Interval,
    /// Lowest true RSS of the mission (dBm).
    pub min_rss_dbm: Interval,
    /// Time-weighted fraction below q_min.
    pub outage_fraction: Interval,
    /// Longest UAV flight (s).
    pub mission_time_s: Interval,
    /// Geofence exits + no-fly entries over all runs.
    pub safety_events: u32,
}

/// Map error of a completed CKM against the true map, over the flyable cells.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapError {
    /// Fraction of cells observed.
    pub coverage: f64,
    /// RMSE of the mean over the unobserved free cells (dB).
    pub rmse_db: f64,
    /// Unobserved free cells where the lower bound exceeds the truth (the planner was
    /// optimistic).
    pub lower_above_truth_fraction: f64,
}

/// `demo.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoReport {
    /// Settings.
    pub settings: DemoSettings,
    /// Rows of the comparison table.
    pub rows: Vec<DemoRow>,
    /// CKM before the flight (survey logs only).
    pub map_before: MapError,
    /// CKM after folding in the flight's RSS logs.
    pub map_after: MapError,
    /// Samples the flight logs added.
    pub flight_log_samples: usize,
    /// What each plan from logs stated of each UAV's worst link, beside what it flew.
    #[serde(default)]
    pub promises: Vec<PromiseRow>,
    /// Wall time (s).
    pub elapsed_s: f64,
}

/// The completed CKM against the truth on the cells the planner guessed: free and unobserved
/// (a measured cell keeps its noisy value, so it says nothing of the bound).
fn map_error(built: &crate::plan::BuiltCkm, truth: &RadioMap) -> MapError {
    let (mut se, mut n, mut above) = (0.0, 0usize, 0usize);
    for (((m, l), t), k) in built
        .mean
        .rss_dbm
        .iter()
        .zip(&built.lower.rss_dbm)
        .zip(&truth.rss_dbm)
        .zip(&built.k_raw.rss_dbm)
    {
        if t.is_finite() && m.is_finite() && !k.is_finite() {
            se += ((m - t) as f64).powi(2);
            n += 1;
            above += usize::from(l > t);
        }
    }
    MapError {
        coverage: built.coverage,
        rmse_db: (se / n.max(1) as f64).sqrt(),
        lower_above_truth_fraction: above as f64 / n.max(1) as f64,
    }
}

fn bar(len: u64, what: &str, quiet: bool) -> Result<ProgressBar, MissionError> {
    let bar = ProgressBar::new(len);
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{prefix:>24} [{bar:30}] {pos}/{len} {elapsed:>4} {msg}")
            .map_err(|e| MissionError::Demo(format!("progress style: {e}")))?,
    );
    bar.set_prefix(what.to_string());
    Ok(bar)
}

/// One flight of every UAV of a plan at one seed and level.
#[derive(Debug, Clone)]
struct Mission {
    result: MissionResult,
    /// Each UAV's whole-flight minimum of the true RSS (dBm).
    uav_min_rss_dbm: Vec<f64>,
    trajectories: Vec<Vec<[f64; 2]>>,
    rss_logs: Vec<Vec<u8>>,
}

fn fly_mission(
    packages: &[Vec<u8>],
    truth: &RadioMap,
    run: &RunConfig,
    rss_noise_db: f64,
) -> Result<Mission, MissionError> {
    let (mut scores, mut trajectories, mut rss_logs) = (Vec::new(), Vec::new(), Vec::new());
    for package in packages {
        // One UAV per package: each aircraft is flashed with its own.
        let flown = run_logged(package, truth, &RunConfig { uav: 0, ..*run }, rss_noise_db)?;
        scores.push(flown.score);
        trajectories.push(flown.trajectory_m);
        rss_logs.push(flown.rss_log);
    }
    Ok(Mission {
        result: MissionResult::from_scores(&scores),
        uav_min_rss_dbm: scores.iter().map(|s| s.min_rss_dbm).collect(),
        trajectories,
        rss_logs,
    })
}

/// A plan's flights at every level × seed: the row, the nominal-level seed-0 mission (its
/// trajectories and RSS logs) and each UAV's flown minimum on every flight.
struct Campaign {
    row: DemoRow,
    nominal: Mission,
    uav_min_rss_dbm: Vec<Vec<f64>>,
}

/// Flies `packages` at every level × seed.
fn campaign(
    name: &str,
    packages: &[Vec<u8>],
    truth: &RadioMap,
    settings: &DemoSettings,
    progress: &ProgressBar,
) -> Result<Campaign, MissionError> {
    let jobs: Vec<(f64, u64)> = settings
        .levels
        .iter()
        .flat_map(|&level| (0..settings.runs as u64).map(move |seed| (level, seed)))
        .collect();
    let missions = parallel_map(&jobs, |&(level, seed)| {
        let run = RunConfig {
            seed: 1_000 + seed,
            disturbances: Disturbances::at_level(level),
            outage_threshold_dbm: settings.q_min_dbm as f32,
            ..RunConfig::default()
        };
        let m = fly_mission(packages, truth, &run, settings.rss_noise_db);
        progress.inc(1);
        m
    })?;
    let nominal = jobs
        .iter()
        .position(|&(level, seed)| level == 1.0 && seed == 0)
        .unwrap_or(0);
    let completed = missions.iter().filter(|m| m.result.success).count();
    let pick = |f: fn(&MissionResult) -> f64| {
        interval(&missions.iter().map(|m| f(&m.result)).collect::<Vec<_>>())
    };
    let row = DemoRow {
        name: name.into(),
        missions: missions.len(),
        completed,
        completed_ci95: wilson95(completed, missions.len()),
        distance_m: pick(|m| m.distance_m),
        min_rss_dbm: pick(|m| m.min_rss_dbm),
        outage_fraction: pick(|m| m.outage_fraction),
        mission_time_s: pick(|m| m.mission_time_s),
        safety_events: missions.iter().map(|m| m.result.safety_events).sum(),
    };
    let uav_min_rss_dbm = (0..packages.len())
        .map(|k| missions.iter().map(|m| m.uav_min_rss_dbm[k]).collect())
        .collect();
    let nominal = missions
        .into_iter()
        .nth(nominal)
        .ok_or_else(|| MissionError::Demo("the campaign flew no mission".into()))?;
    Ok(Campaign {
        row,
        nominal,
        uav_min_rss_dbm,
    })
}

/// What a plan stated of one UAV's worst link, beside what it flew.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PromiseRow {
    /// The plan.
    pub plan: String,
    /// UAV.
    pub uav: usize,
    /// Predicted minimum on the completed mean (dBm).
    pub predicted_min_dbm: f64,
    /// The expected (median) worst link (dBm; None without a path calibration).
    pub median_dbm: Option<f64>,
    /// The path-level bound (dBm; None without a path calibration).
    pub stated_dbm: Option<f64>,
    /// Its level.
    pub confidence: Option<f64>,
    /// Flown whole-flight minimum over the flights (dBm).
    pub flown_min_dbm: Interval,
    /// The lowest of them (dBm).
    pub lowest_flown_dbm: f64,
    /// Flights whose minimum stayed at or above the bound.
    pub flights_holding: usize,
    /// Flights.
    pub flights: usize,
}

/// The promise rows of a plan from logs, one per UAV, beside its campaign.
fn promise_rows(plan: &str, planned: &Planned, flown: &Campaign) -> Vec<PromiseRow> {
    planned
        .summary
        .uavs
        .iter()
        .enumerate()
        .filter_map(|(k, u)| {
            let p = u.promise.as_ref()?;
            let minima = flown.uav_min_rss_dbm.get(k)?;
            Some(PromiseRow {
                plan: plan.into(),
                uav: k,
                predicted_min_dbm: p.predicted.predicted_min_dbm,
                median_dbm: p.median_dbm,
                stated_dbm: p.bound_dbm,
                confidence: p.confidence,
                flown_min_dbm: interval(minima),
                lowest_flown_dbm: minima.iter().copied().fold(f64::INFINITY, f64::min),
                flights_holding: p
                    .bound_dbm
                    .map_or(0, |b| minima.iter().filter(|&&m| m >= b).count()),
                flights: minima.len(),
            })
        })
        .collect()
}

/// The comparison table as Markdown.
pub fn table(report: &DemoReport) -> String {
    let mut s = String::from(
        "| plan and flight | missions | completed (95 % CI) | distance (m) | min RSS (dBm) | outage | safety events |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in &report.rows {
        s += &format!(
            "| {} | {} | {:.2} ({:.2}–{:.2}) | {:.0} ± {:.0} | {:.1} ± {:.1} | {:.3} | {} |\n",
            r.name,
            r.missions,
            r.completed as f64 / r.missions.max(1) as f64,
            r.completed_ci95.0,
            r.completed_ci95.1,
            r.distance_m.mean,
            r.distance_m.ci95,
            r.min_rss_dbm.mean,
            r.min_rss_dbm.ci95,
            r.outage_fraction.mean,
            r.safety_events
        );
    }
    let (b, a) = (report.map_before, report.map_after);
    s += &format!(
        "\nCKM against the true map on the unobserved cells: before the flight {:.1} % of cells \
         observed, RMSE {:.2} dB, lower bound above the truth on {:.1} % of the others; after \
         folding in the flight's RSS logs ({} samples) {:.1} %, RMSE {:.2} dB, {:.1} %.\n",
        100.0 * b.coverage,
        b.rmse_db,
        100.0 * b.lower_above_truth_fraction,
        report.flight_log_samples,
        100.0 * a.coverage,
        a.rmse_db,
        100.0 * a.lower_above_truth_fraction
    );
    if !report.promises.is_empty() {
        s += "\nWhat each plan stated of each UAV's worst link, beside what it flew (every level and seed):\n\n\
              | plan | UAV | mean map's minimum (dBm) | expected (dBm) | stated bound (dBm) | flown minimum (dBm) | lowest flown (dBm) | flights at or above the bound |\n\
              | --- | --- | --- | --- | --- | --- | --- | --- |\n";
        for p in &report.promises {
            let (median, stated, holding) = match (p.median_dbm, p.stated_dbm, p.confidence) {
                (Some(m), Some(b), Some(c)) => (
                    format!("{m:.1}"),
                    format!("{b:.1} ({:.0} %)", 100.0 * c),
                    format!("{} of {}", p.flights_holding, p.flights),
                ),
                _ => ("–".into(), "not calibrated".into(), "–".into()),
            };
            s += &format!(
                "| {} | {} | {:.1} | {median} | {stated} | {:.1} ± {:.1} | {:.1} | {holding} |\n",
                p.plan,
                p.uav,
                p.predicted_min_dbm,
                p.flown_min_dbm.mean,
                p.flown_min_dbm.ci95,
                p.lowest_flown_dbm
            );
        }
    }
    s
}

/// A plan's routes as the tours figure draws them.
fn drawn(planned: &Planned) -> Vec<DrawnRoute<'_>> {
    planned
        .routes
        .iter()
        .map(|r| DrawnRoute {
            depot_m: r.depot_m,
            waypoints_m: &r.waypoints_m,
            is_target: &r.is_target,
        })
        .collect()
}

/// True when `dir` holds a demo's report (so re-running the demo may replace it).
fn is_demo_output(dir: &Path) -> bool {
    std::fs::read(dir.join("demo.json"))
        .ok()
        .is_some_and(|bytes| serde_json::from_slice::<DemoReport>(&bytes).is_ok())
}

/// Runs the main job and writes everything into `settings.out` (whole or not at all).
pub fn run(settings: &DemoSettings) -> Result<DemoReport, MissionError> {
    let started = std::time::Instant::now();
    let refuse = |field: &str, problem: &str| Err(FieldError::new(field, problem).into());
    if settings.runs < 1 {
        return refuse("--runs", "must be ≥ 1");
    }
    if settings.targets < 2 {
        return refuse("--targets", "must be ≥ 2");
    }
    if settings.survey_legs < 1 {
        return refuse("--survey-legs", "must be ≥ 1");
    }
    if settings.levels.is_empty() || !settings.levels.iter().all(|l| l.is_finite() && *l >= 0.0) {
        return refuse("--levels", "must be ≥ 0");
    }
    // A previous demo's output is replaced; any other existing folder only with --force.
    if settings.out.exists() && !settings.force && !is_demo_output(&settings.out) {
        return Err(MissionError::Demo(format!(
            "{} exists and is not a demo output; pass --force to replace it",
            settings.out.display()
        )));
    }
    // Work in a staging folder: the mission file and logs are real files the planner reads.
    let work = std::env::temp_dir().join(format!(
        "ckmfly-demo-{}-{}",
        std::process::id(),
        started.elapsed().as_nanos()
    ));
    let _ = std::fs::remove_dir_all(&work);
    let result = run_in(settings, &work, started);
    let _ = std::fs::remove_dir_all(&work);
    result
}

/// The demo city: its true map, what the planner knows without measuring (the buildings) and
/// two days of survey logs, written into `work`.
struct City {
    truth: RadioMap,
    buildings: RadioMap,
    /// The base stations (x, y, z m), as the operator knows them.
    stations_m: Vec<[f64; 3]>,
}

fn survey_city(settings: &DemoSettings, work: &Path) -> Result<City, MissionError> {
    let city = ckmfly_radio::city::City::generate(&CityConfig::default(), settings.city_seed);
    let truth = ckmfly_radio::map::compute(&city, &RadioConfig::default(), settings.city_seed);
    // What the planner knows of the city without measuring: where the buildings are (a
    // surface model); the RSS it must measure.
    let buildings = RadioMap {
        grid: truth.grid,
        rss_dbm: truth
            .rss_dbm
            .iter()
            .map(|v| if v.is_finite() { 0.0 } else { f32::NAN })
            .collect(),
    };
    save_rss_npy(&work.join("buildings_free.npy"), &buildings)?;
    save_rss_npy(&work.join("truth.npy"), &truth)?;
    // The city's geometry as an operator has it (a surface model and the stations it relies
    // on): the geometry-aware completion plans on it.
    let heights = RadioMap {
        grid: truth.grid,
        rss_dbm: city.heights_m.clone(),
    };
    save_rss_npy(&work.join("heights.npy"), &heights)?;
    let stations_m = city
        .base_stations
        .iter()
        .map(|b| [b.position_m[0], b.position_m[1], b.height_m])
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(settings.city_seed);
    for (day, t0_s) in [(1, 0.0), (2, 86_400.0)] {
        let samples = random_survey(&truth, 2, settings.survey_legs, 1.0, t0_s, rng.random());
        write_log(&work.join(format!("logs/day{day}.csv")), &samples)?;
    }
    Ok(City {
        truth,
        buildings,
        stations_m,
    })
}

/// Depots and targets on the largest region the leg planner can fly between (a pocket walled
/// in by buildings has no path in or out), written as `targets.csv` and `mission.toml`; the
/// mission file read back as a user's would be.
fn write_mission(
    settings: &DemoSettings,
    city: &City,
    work: &Path,
) -> Result<(PlanConfig, Vec<[f64; 2]>), MissionError> {
    let (truth, buildings) = (&city.truth, &city.buildings);
    let mut drawable = buildings.clone();
    drawable.rss_dbm.fill(f32::NAN);
    for i in largest_clear_region(&fly_grid(buildings)) {
        drawable.rss_dbm[i] = 0.0;
    }
    let size_m = truth.cols() as f64 * truth.grid.cell_x_mm() as f64 / 1000.0;
    let starts_m = vec![
        nearest_free(&drawable, 30.0, 30.0),
        nearest_free(&drawable, size_m - 30.0, size_m - 30.0),
    ];
    let targets = draw_targets(&drawable, settings.targets, settings.city_seed + 1);
    if targets.len() != settings.targets {
        return Err(MissionError::Demo(format!(
            "the city has room for only {} targets 40 m apart",
            targets.len()
        )));
    }
    let mut csv = String::from("x_m,y_m\n");
    for t in &targets {
        csv += &format!("{},{}\n", t[0], t[1]);
    }
    write_atomic(&work.join("targets.csv"), csv.as_bytes())?;
    let mission = PlanConfig {
        targets: "targets.csv".into(),
        starts_m,
        origin: OriginConfig {
            lat_deg: 48.8738,
            lon_deg: 2.295,
            alt_m: 35.0,
            alt_datum: Default::default(),
        },
        ckm: CkmSource {
            logs: vec!["logs/day1.csv".into(), "logs/day2.csv".into()],
            completed: None,
            free_from: Some("buildings_free.npy".into()),
            rows: truth.grid.rows,
            cols: truth.grid.cols,
            cell_m: truth.grid.cell_x_mm() as f64 / 1000.0,
            method: settings.method,
            heights: Some("heights.npy".into()),
            stations_m: city.stations_m.clone(),
            model: settings
                .model
                .as_ref()
                .map(|m| std::path::absolute(m).file(FileAction::Reading, m))
                .transpose()?,
            samples: settings.samples,
            seed: 0,
            confidence: 0.95,
            z: None,
            // The demo's city is procedural: its tours are stated by the procedural cities'
            // calibration, the world it is exchangeable with.
            path_calibration: CalibrationWorld::Procedural,
        },
        routing: RoutingConfig {
            objective: settings.objective,
            lambda_m_per_db: settings.lambda_m_per_db,
            ..RoutingConfig::default()
        },
        limits: LimitsConfig::default(),
        // The proposed plan is flown by the proportional law: the mission file says so, and
        // `ckmfly plan --config mission.toml` rebuilds `plan/` as the demo wrote it.
        actor: PathBuf::new(),
        flash_address: crate::config::default_flash_address(),
        flash_target: Default::default(),
        autopilot: Default::default(),
        signing: settings
            .sign_key
            .as_ref()
            .map(|key| -> Result<_, MissionError> {
                let absolute = std::path::absolute(key).file(FileAction::Reading, key)?;
                Ok(crate::config::SigningConfig::with_key(absolute))
            })
            .transpose()?,
    };
    write_atomic(
        &work.join("mission.toml"),
        toml::to_string(&mission)
            .expect("a mission file serialises to TOML")
            .as_bytes(),
    )?;
    // The planner reads the mission file as a user's would.
    Ok((PlanConfig::load(&work.join("mission.toml"))?, targets))
}

/// The three plans of the comparison over the same survey: proposed, the distance-only
/// baseline routed on the same completed CKM (no second completion), and the planner given
/// the true map.
struct Plans {
    proposed: Planned,
    proposed_sac: Planned,
    baseline: Planned,
    perfect: Planned,
}

/// The plans of the comparison: the proposed (P0 over the leg fronts, flown by the
/// proportional law), the same corridors with the SAC actor on board, the distance-only
/// baseline and the proposed planner on the true map.
fn plan_all(config: &PlanConfig, actor: &OwnedActor, work: &Path) -> Result<Plans, MissionError> {
    let proposed = plan(config, None)?;
    let proposed_sac = plan_over(
        config,
        proposed.planning_map.clone(),
        proposed.built.clone(),
        proposed.summary.planning_map.clone(),
        Some(actor),
    )?;
    let mut distance_config = config.clone();
    distance_config.routing.planner = Planner::DistanceOnly;
    distance_config.routing.objective = ObjectiveKind::Distance;
    distance_config.routing.method = Method::DistanceOnly;
    let baseline = plan_over(
        &distance_config,
        proposed.planning_map.clone(),
        proposed.built.clone(),
        proposed.summary.planning_map.clone(),
        None,
    )?;
    let mut perfect_config = config.clone();
    perfect_config.ckm.logs.clear();
    perfect_config.ckm.completed = Some(work.join("truth.npy"));
    let perfect = plan(&perfect_config, None)?;
    Ok(Plans {
        proposed,
        proposed_sac,
        baseline,
        perfect,
    })
}

/// Every output file: the work folder's inputs, each plan's files, the flight logs, the
/// figures and the report.
#[allow(clippy::too_many_arguments)]
fn output_files(
    settings: &DemoSettings,
    work: &Path,
    report: &DemoReport,
    city: &City,
    targets: &[[f64; 2]],
    plans: &Plans,
    (learned, survey, after_survey): (&Planned, &PlannedSurvey, &Planned),
    flown: [&Mission; 3],
) -> Result<Vec<(PathBuf, Vec<u8>)>, MissionError> {
    let truth = &city.truth;
    let before = plans
        .proposed
        .built
        .as_ref()
        .ok_or_else(|| MissionError::Demo("the proposed plan was built from logs".into()))?;
    let after = learned
        .built
        .as_ref()
        .ok_or_else(|| MissionError::Demo("the re-plan was built from logs".into()))?;
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for name in [
        "mission.toml",
        "targets.csv",
        "logs/day1.csv",
        "logs/day2.csv",
        "buildings_free.npy",
        "heights.npy",
        "truth.npy",
        "flights/uav0.ckrl",
        "flights/uav1.ckrl",
        "survey_flights/uav0.ckrl",
        "survey_flights/uav1.ckrl",
    ] {
        let path = work.join(name);
        if path.exists() {
            files.push((name.into(), ckmfly_types::file::read(&path)?));
        }
    }
    for (dir, planned) in [
        ("plan", &plans.proposed),
        ("plan_after_flight", learned),
        ("plan_baseline", &plans.baseline),
        ("plan_after_survey", after_survey),
    ] {
        for (name, bytes) in planned.files(&work.join(dir))? {
            files.push((Path::new(dir).join(name), bytes));
        }
    }
    for (name, bytes) in survey.files(&work.join("survey"))? {
        files.push((Path::new("survey").join(name), bytes));
    }
    let figures = work.join("figures");
    std::fs::create_dir_all(&figures).file(FileAction::CreatingFolder, &figures)?;
    let format = settings.figure_format;
    let [ckm_file, tours_file, flown_file] =
        ["ckm", "tours", "trajectories"].map(|stem| format!("{stem}.{}", format.extension()));
    ckmfly_report::demo_figure::ckm_panels(
        &figures.join(&ckm_file),
        truth,
        [&before.k_raw, &before.mean, &after.k_raw, &after.mean],
    )?;
    ckmfly_report::demo_figure::tours(
        &figures.join(&tours_file),
        &before.lower,
        &[
            "distance-only order (baseline)".to_string(),
            "P0 over leg fronts (proposed)".to_string(),
        ],
        &[drawn(&plans.baseline), drawn(&plans.proposed)],
        targets,
    )?;
    ckmfly_report::demo_figure::flown(
        &figures.join(&flown_file),
        truth,
        &[
            "baseline".to_string(),
            "proposed".to_string(),
            "re-planned after one flight".to_string(),
        ],
        &flown.map(|m| &m.trajectories),
        targets,
    )?;
    for name in [&ckm_file, &tours_file, &flown_file] {
        files.push((
            Path::new("figures").join(name),
            ckmfly_types::file::read(&figures.join(name))?,
        ));
    }
    let md = format!(
        "# ckmfly demo\n\nCity seed {}, {} targets, 2 UAVs; {} HIL runs per UAV at disturbance levels {:?}, scored on the true map.\n\n{}",
        settings.city_seed,
        settings.targets,
        settings.runs,
        settings.levels,
        table(report)
    );
    files.push(("demo.md".into(), md.into_bytes()));
    files.push((
        "demo.json".into(),
        ckmfly_types::file::json_pretty(report).into_bytes(),
    ));
    Ok(files)
}

/// `config` with the flown RSS `logs` (one per UAV) written into `folder` and added to its
/// measurement logs: the next mission's input.
fn with_flight_logs(
    config: &PlanConfig,
    logs: &[Vec<u8>],
    folder: &Path,
) -> Result<PlanConfig, MissionError> {
    let mut next = config.clone();
    for (k, bytes) in logs.iter().enumerate() {
        let path = folder.join(format!("uav{k}.ckrl"));
        write_atomic(&path, bytes)?;
        next.ckm.logs.push(path);
    }
    Ok(next)
}

/// One active survey flight per UAV (`survey-plan`), flown at the nominal disturbance level,
/// its RSS logs folded in and the mission planned again: the survey and the plan after it.
fn survey_first(
    settings: &DemoSettings,
    config: &PlanConfig,
    truth: &RadioMap,
    work: &Path,
) -> Result<(PlannedSurvey, Planned), MissionError> {
    let survey = survey_plan(config, &SurveyRequest::active(settings.survey_budget_m))?;
    let survey_run = RunConfig {
        seed: 1_000,
        disturbances: Disturbances::at_level(1.0),
        outage_threshold_dbm: settings.q_min_dbm as f32,
        ..RunConfig::default()
    };
    let surveyed = fly_mission(&survey.packages, truth, &survey_run, settings.rss_noise_db)?;
    let next = with_flight_logs(config, &surveyed.rss_logs, &work.join("survey_flights"))?;
    let after_survey = plan(&next, None)?;
    Ok((survey, after_survey))
}

/// The demo's city, its mission file and targets (m), and the plans the table compares.
type CityAndPlans = (City, PlanConfig, Vec<[f64; 2]>, Plans);

/// The demo's city with its survey logs, its mission file and targets, and the plans the
/// table compares.
fn city_and_plans(settings: &DemoSettings, work: &Path) -> Result<CityAndPlans, MissionError> {
    let step = bar(6, "city and survey", settings.quiet)?;
    let city = survey_city(settings, work)?;
    step.inc(3);
    let (config, targets) = write_mission(settings, &city, work)?;
    step.inc(1);
    step.set_message("loading the SAC actor");
    let actor_dir = ckmfly_sac::policy::actor_dir(settings.actor.as_deref())?;
    let actor: OwnedActor = load_actor(&actor_dir, 0)?.1;
    step.inc(1);
    step.set_message("completing the CKM");
    let plans = plan_all(&config, &actor, work)?;
    step.inc(1);
    step.finish_with_message("planned");
    Ok((city, config, targets, plans))
}

fn run_in(
    settings: &DemoSettings,
    work: &Path,
    started: std::time::Instant,
) -> Result<DemoReport, MissionError> {
    let (city, config, targets, plans) = city_and_plans(settings, work)?;
    let truth = &city.truth;
    let flights_per_plan = (settings.levels.len() * settings.runs) as u64;
    let hil = bar(6 * flights_per_plan, "HIL Monte-Carlo", settings.quiet)?;
    let fly = |name: &str, packages: &[Vec<u8>]| campaign(name, packages, truth, settings, &hil);
    let base = fly(
        "distance-only order, P-controller (baseline)",
        &plans.baseline.packages,
    )?;
    let prop = fly(
        "P0 over leg fronts on the CKM, P-controller (proposed)",
        &plans.proposed.packages,
    )?;
    let sac = fly(
        "the proposed corridors flown by SAC",
        &plans.proposed_sac.packages,
    )?;
    let perfect = fly(
        "P0 over leg fronts on the true map, P-controller (reference)",
        &plans.perfect.packages,
    )?;

    // Learn from the flight: the aircraft's RSS logs join the survey logs as the next
    // mission's input, and the planner runs again.
    hil.set_message("learning from the flight");
    let learned = plan(
        &with_flight_logs(&config, &prop.nominal.rss_logs, &work.join("flights"))?,
        None,
    )?;
    let before = plans
        .proposed
        .built
        .as_ref()
        .ok_or_else(|| MissionError::Demo("the proposed plan was built from logs".into()))?;
    let after = learned
        .built
        .as_ref()
        .ok_or_else(|| MissionError::Demo("the re-plan was built from logs".into()))?;
    let flight_log_samples = after.samples - before.samples;
    let relearned = fly(
        "proposed, re-planned after one flight's RSS logs",
        &learned.packages,
    )?;
    // Or survey first where it matters: one active survey flight per UAV (`survey-plan`), its
    // RSS logs folded in, the mission planned again.
    hil.set_message("survey where it matters");
    let (survey, after_survey) = survey_first(settings, &config, truth, work)?;
    let surveyed = fly(
        &format!(
            "proposed, after one {:.0} m active survey flight per UAV",
            settings.survey_budget_m
        ),
        &after_survey.packages,
    )?;
    hil.finish_with_message("done");

    let promises = [
        ("baseline", &plans.baseline, &base),
        ("proposed", &plans.proposed, &prop),
        ("re-planned after the flight", &learned, &relearned),
        ("after the active survey", &after_survey, &surveyed),
    ]
    .iter()
    .flat_map(|(name, planned, flown)| promise_rows(name, planned, flown))
    .collect();
    let report = DemoReport {
        settings: settings.clone(),
        rows: [&base, &prop, &sac, &relearned, &surveyed, &perfect]
            .iter()
            .map(|c| c.row.clone())
            .collect(),
        map_before: map_error(before, truth),
        map_after: map_error(after, truth),
        flight_log_samples,
        promises,
        elapsed_s: started.elapsed().as_secs_f64(),
    };
    let files = output_files(
        settings,
        work,
        &report,
        &city,
        &targets,
        &plans,
        (&learned, &survey, &after_survey),
        [&base.nominal, &prop.nominal, &relearned.nominal],
    )?;
    let replace = settings.force || is_demo_output(&settings.out);
    write_folder_atomic(&settings.out, &files, replace)?;
    Ok(report)
}
