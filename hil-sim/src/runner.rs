//! One closed-loop run of the firmware controller.

use ckmfly_firmware::parse;
use serde::{Deserialize, Serialize};

use crate::disturbance::Disturbances;
use crate::flight::Flight;
use crate::plant::PlantParams;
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

/// Flies UAV `config.uav` of `package_bytes` over `truth` in closed loop with its onboard
/// actor (or the fallback when it carries none).
pub fn run(
    package_bytes: &[u8],
    truth: &TruthMap,
    config: &RunConfig,
) -> anyhow::Result<RunOutput> {
    let package =
        parse(package_bytes).map_err(|e| anyhow::anyhow!("flight package rejected: {e:?}"))?;
    let mut flight = Flight::new(&package, truth, config, false, true)?;
    loop {
        let sensors = flight.sense();
        let command = flight.controller.step(&sensors);
        if flight.apply(sensors, command) {
            break;
        }
    }
    Ok(RunOutput {
        score: flight.score(),
        trace: flight.into_trace(),
    })
}
