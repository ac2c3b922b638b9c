//! What a run is set up with and what it scores: [`RunConfig`], [`RunScore`] and the failsafe
//! counts, shared by the flight loop, the runner and the campaigns.

use ckmfly_firmware::FailsafeFlags;
use serde::{Deserialize, Serialize};

use crate::disturbance::Disturbances;
use crate::plant::PlantParams;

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
    /// Captured every inspection target, reached the depot and stopped within the time limit.
    pub completed: bool,
    /// Waypoints captured.
    pub waypoints_captured: u16,
    /// Waypoints planned.
    pub waypoints_planned: u16,
    /// Inspection targets captured (via-points not counted).
    #[serde(default)]
    pub targets_captured: u16,
    /// Inspection targets planned.
    #[serde(default)]
    pub targets_planned: u16,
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
    /// Waypoints the controller skipped (deadline passed).
    #[serde(default)]
    pub waypoints_skipped: u16,
    /// The flight ended in a failsafe landing away from the depot.
    #[serde(default)]
    pub landed_away: bool,
    /// Energy drawn from the battery (Wh).
    #[serde(default)]
    pub energy_used_wh: f64,
    /// Ticks on which each failsafe acted.
    #[serde(default)]
    pub failsafes: FailsafeCounts,
}

/// Ticks on which each failsafe of the controller acted (one count per tick and kind).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FailsafeCounts {
    /// Hold lasted long enough to abandon the waypoints.
    pub hold_return: u32,
    /// Hold lasted long enough to land.
    pub hold_land: u32,
    /// Waypoints skipped.
    pub waypoint_skipped: u32,
    /// GNSS fixes rejected by the consistency gate.
    pub gnss_rejected: u32,
    /// Low-battery returns.
    pub low_battery_return: u32,
    /// Critical-battery landings.
    pub low_battery_land: u32,
    /// Return leg past its deadline: landing.
    pub return_timeout_land: u32,
}

/// Every failsafe flag with its name, in report order: the one table the counts use.
const FAILSAFE_KINDS: [(u8, &str); 7] = [
    (FailsafeFlags::HOLD_RETURN, "hold_return"),
    (FailsafeFlags::HOLD_LAND, "hold_land"),
    (FailsafeFlags::WAYPOINT_SKIPPED, "waypoint_skipped"),
    (FailsafeFlags::GNSS_REJECTED, "gnss_rejected"),
    (FailsafeFlags::LOW_BATTERY_RETURN, "low_battery_return"),
    (FailsafeFlags::LOW_BATTERY_LAND, "low_battery_land"),
    (FailsafeFlags::RETURN_TIMEOUT_LAND, "return_timeout_land"),
];

impl FailsafeCounts {
    /// The counters in the order of [`FAILSAFE_KINDS`].
    fn counters_mut(&mut self) -> [&mut u32; 7] {
        [
            &mut self.hold_return,
            &mut self.hold_land,
            &mut self.waypoint_skipped,
            &mut self.gnss_rejected,
            &mut self.low_battery_return,
            &mut self.low_battery_land,
            &mut self.return_timeout_land,
        ]
    }

    fn counters(&self) -> [u32; 7] {
        [
            self.hold_return,
            self.hold_land,
            self.waypoint_skipped,
            self.gnss_rejected,
            self.low_battery_return,
            self.low_battery_land,
            self.return_timeout_land,
        ]
    }

    /// Adds the failsafes of one command.
    pub fn count(&mut self, flags: FailsafeFlags) {
        for ((bit, _), counter) in FAILSAFE_KINDS.iter().zip(self.counters_mut()) {
            if flags.0 & bit != 0 {
                *counter += 1;
            }
        }
    }

    /// Adds another run's counts.
    pub fn add(&mut self, other: &FailsafeCounts) {
        for (counter, more) in self.counters_mut().into_iter().zip(other.counters()) {
            *counter += more;
        }
    }

    /// Ticks on which the failsafe `flag` (one [`FailsafeFlags`] bit) acted.
    pub fn ticks_of(&self, flag: u8) -> u32 {
        FAILSAFE_KINDS
            .iter()
            .zip(self.counters())
            .find(|((bit, _), _)| *bit == flag)
            .map_or(0, |(_, count)| count)
    }

    /// Report name of the failsafe `flag` ("" for a value that is not one flag).
    pub fn name_of(flag: u8) -> &'static str {
        FAILSAFE_KINDS
            .iter()
            .find(|(bit, _)| *bit == flag)
            .map_or("", |(_, name)| name)
    }

    /// The counts by name, in a fixed order.
    pub fn named(&self) -> [(&'static str, u32); 7] {
        let counts = self.counters();
        std::array::from_fn(|k| (FAILSAFE_KINDS[k].1, counts[k]))
    }
}
