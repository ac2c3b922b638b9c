//! The paper's reward, per control tick:
//! r = λ1·Δd_prog − λ2·max(0, q_min − q_t) − λ3·‖a‖ + bonus on capture,
//! with Δd_prog the true distance gained toward the current goal (m), q_t the true RSS at the
//! true position (dBm; a no-fly or unknown cell counts as [`NO_FLY_RSS_DBM`]) and a the
//! normalised action the actor asked for.

use crate::error::SacError;
use serde::{Deserialize, Serialize};

/// RSS charged in a no-fly or unknown cell (dBm).
pub const NO_FLY_RSS_DBM: f64 = -150.0;

/// Reward weights (the `--reward` config file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// λ1: reward per metre of progress toward the goal.
    pub progress_per_m: f64,
    /// λ2: penalty per dB below q_min, per tick.
    pub link_penalty_per_db: f64,
    /// q_min (dBm).
    pub q_min_dbm: f64,
    /// λ3: penalty per unit of normalised action norm, per tick.
    pub effort_penalty: f64,
    /// Bonus per captured waypoint (and for reaching the depot).
    pub capture_bonus: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            progress_per_m: 1.0,
            link_penalty_per_db: 0.05,
            q_min_dbm: -95.0,
            effort_penalty: 0.02,
            capture_bonus: 5.0,
        }
    }
}

/// The reward terms of one tick, kept apart for logging and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    /// λ1·Δd_prog.
    pub progress: f64,
    /// −λ2·max(0, q_min − q_t).
    pub link: f64,
    /// −λ3·‖a‖.
    pub effort: f64,
    /// Capture bonus.
    pub capture: f64,
}

impl RewardTerms {
    /// Sum of the terms.
    pub fn total(&self) -> f64 {
        self.progress + self.link + self.effort + self.capture
    }
}

impl RewardConfig {
    /// Loads a JSON reward file; unknown fields and non-finite weights are errors.
    pub fn load(path: &std::path::Path) -> Result<Self, SacError> {
        let config: RewardConfig = ckmfly_types::file::read_json(path, "reward config")?;
        let fields = [
            ("progress_per_m", config.progress_per_m),
            ("link_penalty_per_db", config.link_penalty_per_db),
            ("q_min_dbm", config.q_min_dbm),
            ("effort_penalty", config.effort_penalty),
            ("capture_bonus", config.capture_bonus),
        ];
        for (field, value) in fields {
            if !value.is_finite() {
                let path = path.to_path_buf();
                return Err(SacError::Reward { path, field });
            }
        }
        Ok(config)
    }

    /// Terms of one tick: `distance_before_m` / `distance_after_m` to the tick's goal,
    /// `rss_dbm` at the true position after the tick (`None` = no-fly), `action` the actor's
    /// normalised action, `captures` waypoints (or the depot) reached at the tick's end.
    pub fn terms(
        &self,
        distance_before_m: f64,
        distance_after_m: f64,
        rss_dbm: Option<f64>,
        action: [f32; 2],
        captures: u32,
    ) -> RewardTerms {
        RewardTerms {
            progress: self.progress_per_m * (distance_before_m - distance_after_m),
            link: self.link_term(rss_dbm),
            effort: self.effort_term(action),
            capture: self.capture_bonus * captures as f64,
        }
    }

    /// −λ2·max(0, q_min − q) for one tick at RSS `rss_dbm` (`None` = no-fly).
    pub fn link_term(&self, rss_dbm: Option<f64>) -> f64 {
        let q = rss_dbm.unwrap_or(NO_FLY_RSS_DBM);
        -self.link_penalty_per_db * (self.q_min_dbm - q).max(0.0)
    }

    /// −λ3·‖a‖ for one tick of normalised action `action`.
    pub fn effort_term(&self, action: [f32; 2]) -> f64 {
        -self.effort_penalty * ((action[0] as f64).powi(2) + (action[1] as f64).powi(2)).sqrt()
    }
}
