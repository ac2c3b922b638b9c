//! What a run is set up with and what it scores: [`RunConfig`], [`RunScore`] and the failsafe
//! counts, shared by the flight loop, the runner and the campaigns.

use ckmfly_firmware::{Failsafe, FailsafeFlags};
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
    /// Lowest mean true RSS over any 1 s of the flight, averaged in linear power as a receiver
    /// reports it (dBm; no-fly cells count as no power); the whole flight's mean if it lasted
    /// under 1 s. Unlike [`Self::min_rss_dbm`], one cell crossed in a few ticks cannot set it.
    #[serde(default)]
    pub min_rss_1s_dbm: f64,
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

/// Ticks on which each failsafe of the controller acted (one count per tick and kind), keyed by
/// [`Failsafe`]: a new failsafe in the firmware's table is counted, named and reported with no
/// change here. Serialised as a map from the failsafe's name to its count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FailsafeCounts {
    ticks: [u32; Failsafe::ALL.len()],
}

impl FailsafeCounts {
    /// Adds the failsafes of one command.
    pub fn count(&mut self, flags: FailsafeFlags) {
        for failsafe in flags.iter() {
            if let Some(slot) = self.ticks.get_mut(failsafe as usize) {
                *slot += 1;
            }
        }
    }

    /// Adds another run's counts.
    pub fn add(&mut self, other: &FailsafeCounts) {
        for (mine, theirs) in self.ticks.iter_mut().zip(other.ticks) {
            *mine += theirs;
        }
    }

    /// Ticks on which `failsafe` acted.
    pub fn ticks_of(&self, failsafe: Failsafe) -> u32 {
        self.ticks.get(failsafe as usize).copied().unwrap_or(0)
    }

    /// The counts by name, in report order.
    pub fn named(&self) -> impl Iterator<Item = (&'static str, u32)> + '_ {
        Failsafe::ALL.iter().map(|&f| (f.name(), self.ticks_of(f)))
    }
}

impl Serialize for FailsafeCounts {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(Failsafe::ALL.len()))?;
        for (name, count) in self.named() {
            map.serialize_entry(name, &count)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for FailsafeCounts {
    /// Reads the map back; a name no failsafe has is refused (reports older than a failsafe
    /// simply lack its entry, which counts zero).
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let map = std::collections::BTreeMap::<String, u32>::deserialize(deserializer)?;
        let mut counts = FailsafeCounts::default();
        for (name, count) in map {
            let failsafe = Failsafe::ALL
                .into_iter()
                .find(|f| f.name() == name)
                .ok_or_else(|| serde::de::Error::custom(format!("unknown failsafe '{name}'")))?;
            if let Some(slot) = counts.ticks.get_mut(failsafe as usize) {
                *slot = count;
            }
        }
        Ok(counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_round_trip_by_name_and_refuse_unknown_names() {
        let mut counts = FailsafeCounts::default();
        let mut flags = FailsafeFlags::NONE;
        flags.raise(Failsafe::WindReturn);
        flags.raise(Failsafe::GnssRejected);
        counts.count(flags);
        counts.count(flags);
        let json = serde_json::to_string(&counts).unwrap();
        assert!(json.contains("\"wind_return\":2"), "{json}");
        let back: FailsafeCounts = serde_json::from_str(&json).unwrap();
        assert_eq!(back, counts);
        assert_eq!(back.ticks_of(Failsafe::HoldLand), 0);
        let err = serde_json::from_str::<FailsafeCounts>(r#"{"hold_retrun":1}"#).unwrap_err();
        assert!(
            err.to_string().contains("unknown failsafe 'hold_retrun'"),
            "{err}"
        );
    }
}
