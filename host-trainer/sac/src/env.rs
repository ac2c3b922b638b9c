//! Vectorised training environment over the HIL flight loop.
//!
//! Each slot flies one [`Scenario`] through [`ckmfly_hil::flight::Flight`] with the firmware
//! controller in external-actor mode: every tick the actor flies, the slot hands out the
//! controller's own observation (Q12 over the package's quantised CKM, scaled to f32 by
//! 1/4096, the scale the int8 export assumes) and takes back a normalised action, which the
//! controller turns into a command through the no-fly guard and the envelope, exactly as in
//! flight. Ticks where the actor does not fly (sensor hold during a GNSS dropout) are folded
//! into the transition that precedes them, as are the ticks between decisions
//! ([`ckmfly_firmware::ControllerConfig::actor_period_ticks`]: the action is held, the guard
//! and limits still act every tick), so one transition is one decision.
//!
//! Episode ends:
//! - terminal: the depot is reached (phase Braking), or a leg watchdog hands the leg to the
//!   fallback (the actor's part ends; losing the rest of the progress reward is the cost);
//! - truncated (bootstrapped): the episode time limit.

use crate::error::SacError;
use ckmfly_firmware::control::Phase;
use ckmfly_firmware::{ActionRequest, Mode, Sensors, StepRequest};
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::flight::{ActorSource, Flight, FlightOptions};
use ckmfly_hil::score::RunConfig;
use ckmfly_shared::observation::OBS_LEN;
use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::reward::{RewardConfig, RewardTerms};
use super::scenario::ScenarioPool;

/// Environment settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvConfig {
    /// Parallel slots.
    pub envs: usize,
    /// Episode time limit (s); the episode is truncated, not failed.
    pub episode_time_s: f64,
    /// Disturbance level drawn uniformly in [0, max] per episode (wind direction uniform).
    pub max_disturbance_level: f64,
    /// Reward.
    pub reward: RewardConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            envs: 8,
            episode_time_s: 120.0,
            max_disturbance_level: 1.5,
            reward: RewardConfig::default(),
        }
    }
}

/// One stored step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// Observation the action was chosen on.
    pub obs: [f32; OBS_LEN],
    /// Normalised action in [−1, 1]².
    pub action: [f32; 2],
    /// Reward.
    pub reward: f32,
    /// Observation at the next actor tick (meaningless when `terminal`).
    pub next_obs: [f32; OBS_LEN],
    /// No bootstrapping past this step.
    pub terminal: bool,
}

/// Summary of a finished episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStats {
    /// Undiscounted return.
    pub episode_return: f64,
    /// Control ticks.
    pub ticks: u64,
    /// Reached the depot.
    pub completed: bool,
    /// Leg watchdog fired.
    pub watchdog: bool,
    /// Lowest true RSS flown (dBm).
    pub min_rss_dbm: f64,
    /// Sum of each reward term.
    pub progress: f64,
    /// Sum of the link term.
    pub link: f64,
    /// Sum of the effort term.
    pub effort: f64,
    /// Capture bonuses paid (waypoints, plus one for the depot).
    pub captures: u32,
    /// Waypoints planned.
    pub waypoints: u16,
}

/// Observation as the network sees it: Q12 / 4096.
pub fn obs_to_f32(obs_q12: &[i16; OBS_LEN]) -> [f32; OBS_LEN] {
    obs_q12.map(|q| q as f32 / 4096.0)
}

/// Normalised action → the Q15 the controller takes.
pub fn action_to_q15(action: [f32; 2]) -> [i16; 2] {
    action.map(|a| (a.clamp(-1.0, 1.0) * 32767.0).round() as i16)
}

/// Random disturbances of one episode: level uniform in [0, max], wind direction uniform.
pub fn random_disturbances(max_level: f64, rng: &mut ChaCha8Rng) -> Disturbances {
    let level = rng.random_range(0.0..=max_level.max(0.0));
    let mut d = Disturbances::at_level(level);
    let angle = rng.random_range(0.0..std::f64::consts::TAU);
    let wind = DVec2::from(d.wind_mean_m_s).length();
    d.wind_mean_m_s = [wind * angle.cos(), wind * angle.sin()];
    d
}

struct Slot<'a> {
    flight: Flight<'a>,
    pending: Option<(Sensors, ActionRequest)>,
    stats: EpisodeStats,
    tick_limit: u64,
}

/// Parallel episodes over a scenario pool.
pub struct VecEnv<'a> {
    pool: &'a ScenarioPool,
    config: EnvConfig,
    rng: ChaCha8Rng,
    slots: Vec<Slot<'a>>,
    /// Episodes finished since the last [`Self::take_finished`].
    finished: Vec<EpisodeStats>,
}

impl<'a> VecEnv<'a> {
    /// `config.envs` slots, each on a random scenario.
    pub fn new(pool: &'a ScenarioPool, config: EnvConfig, seed: u64) -> Result<Self, SacError> {
        if pool.scenarios.is_empty() {
            return Err(SacError::Env("the scenario pool is empty".into()));
        }
        if config.envs == 0 {
            return Err(SacError::setting("envs", 0, "must be ≥ 1"));
        }
        let mut env = VecEnv {
            pool,
            config,
            rng: ChaCha8Rng::seed_from_u64(seed),
            slots: Vec::with_capacity(config.envs),
            finished: Vec::new(),
        };
        for _ in 0..config.envs {
            let slot = env.fresh_slot()?;
            env.slots.push(slot);
        }
        Ok(env)
    }

    fn fresh_slot(&mut self) -> Result<Slot<'a>, SacError> {
        loop {
            let index = self.rng.random_range(0..self.pool.scenarios.len());
            let scenario = &self.pool.scenarios[index];
            let package = ckmfly_firmware::parse(&scenario.package).map_err(SacError::Package)?;
            let run = RunConfig {
                // The env enforces its own limit; the flight's is only a backstop.
                max_time_s: self.config.episode_time_s * 4.0,
                seed: self.rng.random(),
                disturbances: random_disturbances(self.config.max_disturbance_level, &mut self.rng),
                ..RunConfig::default()
            };
            let flight = Flight::new(
                &package,
                &self.pool.cities[scenario.city_index].truth,
                &run,
                FlightOptions {
                    actor: ActorSource::External,
                    record_trace: false,
                },
            )?;
            let tick_limit = (self.config.episode_time_s / flight.period_s()).ceil() as u64;
            let mut slot = Slot {
                flight,
                pending: None,
                stats: EpisodeStats {
                    episode_return: 0.0,
                    ticks: 0,
                    completed: false,
                    watchdog: false,
                    min_rss_dbm: f64::INFINITY,
                    progress: 0.0,
                    link: 0.0,
                    effort: 0.0,
                    captures: 0,
                    waypoints: scenario.route.waypoints_m.len() as u16,
                },
                tick_limit,
            };
            // Advance to the first actor tick (a dropout at t = 0 holds first).
            if let Advance::Actor =
                advance(&mut slot, &self.config.reward, &mut RewardTerms::default())
            {
                return Ok(slot);
            }
        }
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Always false (at least one slot).
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The observation each slot waits on.
    pub fn observations(&self) -> Vec<[f32; OBS_LEN]> {
        self.slots
            .iter()
            .map(|s| match &s.pending {
                Some((_, request)) => obs_to_f32(&request.observation_q12),
                None => [0.0; OBS_LEN],
            })
            .collect()
    }

    /// Applies one action per slot; returns one transition per slot (finished slots restart).
    pub fn step(&mut self, actions: &[[f32; 2]]) -> Result<Vec<Transition>, SacError> {
        if actions.len() != self.slots.len() {
            let what = format!("{} actions for {} slots", actions.len(), self.slots.len());
            return Err(SacError::Env(what));
        }
        let mut out = Vec::with_capacity(self.slots.len());
        for (k, &action) in actions.iter().enumerate() {
            let slot = &mut self.slots[k];
            let Some((sensors, request)) = slot.pending.take() else {
                return Err(SacError::Env(format!(
                    "slot {k} has no pending observation"
                )));
            };
            let obs = obs_to_f32(&request.observation_q12);
            let reward_config = self.config.reward;
            let goal_before = current_goal_m(&slot.flight);
            let distance_before = (slot.flight.plant().position_m - goal_before).length();
            let captured_before = slot.flight.controller.captured();
            let command = slot
                .flight
                .controller
                .finish_step(&request, Some(action_to_q15(action)));
            let ticks_before = slot.flight.ticks();
            slot.flight.apply(sensors, command);
            let mut terms = RewardTerms::default();
            let outcome = advance(slot, &reward_config, &mut terms);
            // The effort term is paid per tick the decision was held.
            let held_ticks = slot.flight.ticks().saturating_sub(ticks_before).max(1);
            terms.effort = reward_config.effort_term(action) * held_ticks as f64;
            let distance_after = (slot.flight.plant().position_m - goal_before).length();
            terms.progress = reward_config.progress_per_m * (distance_before - distance_after);
            let mut captures = slot
                .flight
                .controller
                .captured()
                .saturating_sub(captured_before) as u32;
            if matches!(outcome, Advance::MissionDone) {
                captures += 1;
            }
            terms.capture = reward_config.capture_bonus * captures as f64;
            let reward = terms.total();
            let s = &mut slot.stats;
            s.episode_return += reward;
            s.progress += terms.progress;
            s.link += terms.link;
            s.effort += terms.effort;
            s.captures += captures;
            s.ticks = slot.flight.ticks();
            let (next_obs, terminal, restart) = match outcome {
                Advance::Actor => {
                    let next = slot
                        .pending
                        .as_ref()
                        .map(|(_, r)| obs_to_f32(&r.observation_q12))
                        .unwrap_or([0.0; OBS_LEN]);
                    let truncated = slot.flight.ticks() >= slot.tick_limit;
                    (next, false, truncated)
                }
                Advance::MissionDone => {
                    slot.stats.completed = true;
                    ([0.0; OBS_LEN], true, true)
                }
                Advance::Watchdog => {
                    slot.stats.watchdog = true;
                    ([0.0; OBS_LEN], true, true)
                }
                Advance::Ended => ([0.0; OBS_LEN], false, true),
            };
            out.push(Transition {
                obs,
                action,
                reward: reward as f32,
                next_obs,
                terminal,
            });
            if restart || matches!(outcome, Advance::Ended) {
                let mut stats = slot.stats;
                if !stats.min_rss_dbm.is_finite() {
                    stats.min_rss_dbm = f64::NEG_INFINITY;
                }
                self.finished.push(stats);
                self.slots[k] = self.fresh_slot()?;
            }
        }
        Ok(out)
    }

    /// Episodes finished since the last call.
    pub fn take_finished(&mut self) -> Vec<EpisodeStats> {
        std::mem::take(&mut self.finished)
    }
}

/// Where a slot stopped advancing.
enum Advance {
    /// Waiting on the actor (pending set).
    Actor,
    /// Depot reached: the actor's mission is over.
    MissionDone,
    /// A leg watchdog gave the leg to the fallback.
    Watchdog,
    /// The flight's own time limit (a backstop; the env's limit comes first).
    Ended,
}

fn current_goal_m(flight: &Flight<'_>) -> DVec2 {
    let plan = flight.plan();
    let goal = plan
        .waypoint_mm(flight.controller.captured() as usize)
        .unwrap_or(plan.depot_mm);
    DVec2::new(goal[0] as f64, goal[1] as f64) / 1000.0
}

/// Charges the link term of the tick just flown, then runs ticks the actor does not fly
/// (charging them too) until the actor is asked again or the episode's actor part ends.
fn advance(slot: &mut Slot<'_>, reward: &RewardConfig, terms: &mut RewardTerms) -> Advance {
    loop {
        if slot.flight.ticks() > 0 {
            let rss = slot.flight.true_rss_dbm().map(f64::from);
            terms.link += reward.link_term(rss);
            if let Some(r) = rss {
                slot.stats.min_rss_dbm = slot.stats.min_rss_dbm.min(r);
            }
        }
        if slot.flight.finished() {
            return Advance::Ended;
        }
        let sensors = slot.flight.sense();
        match slot.flight.controller.begin_step(&sensors) {
            StepRequest::Action(request) => {
                slot.pending = Some((sensors, request));
                return Advance::Actor;
            }
            StepRequest::Ready(command) => {
                match (command.phase, command.mode) {
                    (Phase::Braking | Phase::Done, _) => return Advance::MissionDone,
                    (_, Mode::Fallback) => return Advance::Watchdog,
                    _ => {}
                }
                slot.flight.apply(sensors, command);
            }
        }
    }
}
