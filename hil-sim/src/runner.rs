//! One closed-loop run of the firmware controller.

use std::collections::VecDeque;

use anyhow::{Context, bail};
use ckmfly_firmware::{
    Command, Controller, ControllerConfig, Mode, Sensors, control::Phase, parse,
};
use glam::DVec2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::disturbance::{Disturbances, Gnss, Wind};
use crate::plant::{Plant, PlantParams};
use crate::trace::TraceTick;
use crate::truth::TruthMap;

/// Settings of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// UAV index in the package.
    pub uav: usize,
    /// Simulation steps per control period.
    pub substeps: u32,
    /// Give up after this long (s).
    pub max_time_s: f64,
    /// RSS below this is an outage (dBm).
    pub outage_threshold_dbm: f32,
    /// Seed of every random draw in the run.
    pub seed: u64,
    /// Vehicle.
    pub plant: PlantParams,
    /// Disturbances.
    pub disturbances: Disturbances,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            uav: 0,
            substeps: 10,
            max_time_s: 900.0,
            outage_threshold_dbm: -100.0,
            seed: 0,
            plant: PlantParams::default(),
            disturbances: Disturbances::NONE,
        }
    }
}

/// Scores of one run, on the true map and the true trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunScore {
    /// Reached the depot and stopped within the time limit.
    pub completed: bool,
    /// Waypoints captured.
    pub waypoints_captured: u16,
    /// Waypoints planned.
    pub waypoints_planned: u16,
    /// Flown path length (m).
    pub path_length_m: f64,
    /// Time to completion, or the time limit (s).
    pub mission_time_s: f64,
    /// Lowest true RSS along the flown path (dBm); no-fly cells count as −∞ and are counted apart.
    pub min_rss_dbm: f64,
    /// Fraction of time with true RSS below the threshold (or in an unknown cell).
    pub outage_fraction: f64,
    /// Highest true speed (m/s).
    pub max_speed_m_s: f64,
    /// Highest commanded acceleration (m/s²).
    pub max_command_accel_m_s2: f64,
    /// Control ticks with true speed above ξ_max by more than 10 % (wind can push past it).
    pub speed_violation_ticks: u32,
    /// Commands above a_max (must be 0: the firmware clamps).
    pub accel_violations: u32,
    /// Times the vehicle left the geofence.
    pub geofence_exits: u32,
    /// Times the vehicle entered a no-fly (or unknown) cell.
    pub no_fly_entries: u32,
    /// Control ticks flown by the actor.
    pub actor_ticks: u32,
    /// Control ticks flown by the fallback.
    pub fallback_ticks: u32,
    /// Control ticks in sensor hold.
    pub hold_ticks: u32,
}

/// A run's score and its recorded trace (sensor input and command output each tick).
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Scores.
    pub score: RunScore,
    /// Per-tick record.
    pub trace: Vec<TraceTick>,
}

/// Flies UAV `config.uav` of `package_bytes` over `truth` in closed loop.
pub fn run(
    package_bytes: &[u8],
    truth: &TruthMap,
    config: &RunConfig,
) -> anyhow::Result<RunOutput> {
    let package =
        parse(package_bytes).map_err(|e| anyhow::anyhow!("flight package rejected: {e:?}"))?;
    if package.payload.ckm.grid != truth.grid {
        bail!("truth map grid differs from the package's CKM grid");
    }
    let plan = *package
        .payload
        .mission
        .uavs
        .get(config.uav)
        .with_context(|| format!("package has no UAV {}", config.uav))?;
    let mut controller = Controller::new(&package, config.uav, ControllerConfig::default())
        .context("controller for that UAV")?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let d = &config.disturbances;
    let mut wind = Wind::new(d, &mut rng);
    let mut gnss = Gnss::new(d);
    let depot = DVec2::new(plan.depot_mm[0] as f64, plan.depot_mm[1] as f64) / 1000.0;
    let mut plant = Plant::at_rest(depot, config.plant);
    let period_s = plan.control_period_us as f64 * 1e-6;
    let dt_s = period_s / config.substeps.max(1) as f64;
    let max_ticks = (config.max_time_s / period_s).ceil() as u64;
    let speed_max = plan.speed_max_mm_s as f64 / 1000.0;
    let a_max_mm = plan.accel_max_mm_s2 as i64;
    let grid = truth.grid;
    let inside = |p: DVec2| {
        let mm = p * 1000.0;
        mm.x >= grid.x_min_mm as f64
            && mm.x < grid.x_end_mm() as f64
            && mm.y >= grid.y_min_mm as f64
            && mm.y < grid.y_end_mm() as f64
    };
    let rss_at =
        |p: DVec2| truth.rss_at_mm((p.x * 1000.0).round() as i32, (p.y * 1000.0).round() as i32);

    let mut latency: VecDeque<DVec2> =
        std::iter::repeat_n(DVec2::ZERO, d.latency_ticks as usize).collect();
    let mut trace = Vec::new();
    let mut score = RunScore {
        completed: false,
        waypoints_captured: 0,
        waypoints_planned: plan.waypoint_count() as u16,
        path_length_m: 0.0,
        mission_time_s: config.max_time_s,
        min_rss_dbm: f64::INFINITY,
        outage_fraction: 0.0,
        max_speed_m_s: 0.0,
        max_command_accel_m_s2: 0.0,
        speed_violation_ticks: 0,
        accel_violations: 0,
        geofence_exits: 0,
        no_fly_entries: 0,
        actor_ticks: 0,
        fallback_ticks: 0,
        hold_ticks: 0,
    };
    let (mut outage_s, mut was_inside, mut was_free) =
        (0.0, true, rss_at(plant.position_m).is_some());
    for tick in 0..max_ticks {
        let now_us = tick * plan.control_period_us as u64;
        let fix = gnss.sample(now_us, plant.position_m, plant.velocity_m_s, &mut rng);
        let sensors = Sensors {
            now_us,
            fix_time_us: fix.time_us,
            fix_valid: fix.valid,
            position_m: [fix.position_m.x as f32, fix.position_m.y as f32],
            velocity_m_s: [fix.velocity_m_s.x as f32, fix.velocity_m_s.y as f32],
        };
        let command: Command = controller.step(&sensors);
        trace.push(TraceTick { sensors, command });
        match command.mode {
            Mode::Actor => score.actor_ticks += 1,
            Mode::Fallback => score.fallback_ticks += 1,
            Mode::Hold => score.hold_ticks += 1,
            Mode::Brake => {}
        }
        let a = command.accel_mm_s2;
        let a_norm_mm = ckmfly_shared::fixed::norm2(a);
        if a_norm_mm > a_max_mm {
            score.accel_violations += 1;
        }
        score.max_command_accel_m_s2 = score.max_command_accel_m_s2.max(a_norm_mm as f64 / 1000.0);
        if command.phase == Phase::Done {
            score.completed = true;
            score.mission_time_s = now_us as f64 * 1e-6;
            break;
        }
        latency.push_back(DVec2::new(a[0] as f64, a[1] as f64) / 1000.0);
        let applied = latency.pop_front().unwrap_or(DVec2::ZERO);
        for _ in 0..config.substeps.max(1) {
            let w = wind.step(dt_s, &mut rng);
            let before = plant.position_m;
            plant.step(applied, w, dt_s);
            score.path_length_m += (plant.position_m - before).length();
            let speed = plant.velocity_m_s.length();
            score.max_speed_m_s = score.max_speed_m_s.max(speed);
            let now_inside = inside(plant.position_m);
            if was_inside && !now_inside {
                score.geofence_exits += 1;
            }
            was_inside = now_inside;
            match rss_at(plant.position_m) {
                Some(rss) => {
                    score.min_rss_dbm = score.min_rss_dbm.min(rss as f64);
                    if rss < config.outage_threshold_dbm {
                        outage_s += dt_s;
                    }
                    was_free = true;
                }
                None => {
                    outage_s += dt_s;
                    if was_free {
                        score.no_fly_entries += 1;
                    }
                    was_free = false;
                }
            }
        }
        if plant.velocity_m_s.length() > speed_max * 1.1 {
            score.speed_violation_ticks += 1;
        }
    }
    score.waypoints_captured = controller.captured().min(score.waypoints_planned);
    let flown_s = trace.len() as f64 * period_s;
    score.outage_fraction = if flown_s > 0.0 {
        (outage_s / flown_s).min(1.0)
    } else {
        0.0
    };
    if !score.min_rss_dbm.is_finite() {
        score.min_rss_dbm = f64::NEG_INFINITY;
    }
    Ok(RunOutput { score, trace })
}
