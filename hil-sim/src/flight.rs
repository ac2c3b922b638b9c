//! One closed-loop flight, tick by tick: GNSS → firmware controller → latency → plant → scores.
//!
//! [`crate::runner::run`] drives it with the package's onboard actor; the host trainer drives
//! the same loop with its float actor through [`Controller::begin_step`] /
//! [`Controller::finish_step`], so training, evaluation and HIL share one plant, one set of
//! disturbances and one scoring.

use std::collections::VecDeque;

use ckmfly_firmware::control::Phase;
use ckmfly_firmware::rsslog::RssLogger;
use ckmfly_firmware::{Command, Controller, ControllerConfig, FlightPackage, Mode, Sensors};
use ckmfly_shared::schema::UavPlan;
use glam::DVec2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::disturbance::{Gnss, MULTIPATH_RANGE_M, Wind};
use crate::error::HilError;
use crate::plant::Plant;
use crate::score::{FailsafeCounts, RunConfig, RunScore};

/// Horizontal speed below which a failsafe landing has stopped drifting and touches down (m/s).
const LANDED_SPEED_M_S: f64 = 0.3;
/// A failsafe landing touches down after this long even if wind keeps it drifting (s): the
/// descent from flight altitude at about 1.5 m/s.
const LANDING_TIME_S: f64 = 30.0;
use crate::map::RadioMap;
use crate::trace::TraceTick;

/// Records the onboard RSS ring holds: a 900 s flight at 20 Hz over 8 m cells visits well
/// under 2,000 cells, so a mission's log is never overwritten (48 KiB of aircraft RAM).
pub const RSS_LOG_RECORDS: usize = 4096;

/// The onboard RSS logger of a flight and the radio it reads.
struct RssLogging {
    logger: Box<RssLogger<RSS_LOG_RECORDS>>,
    noise: Normal<f64>,
    // Its own stream, so logging leaves every other draw (and so every score) unchanged.
    rng: ChaCha8Rng,
}

/// Who flies the actor's part of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActorSource {
    /// The package's own int8 actor (or the fallback when it carries none), as in flight.
    Onboard,
    /// The caller: the controller asks for each action ([`Controller::with_external_actor`]),
    /// as the SAC trainer and the float-actor evaluation do.
    External,
}

/// How a [`Flight`] is flown and what it keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlightOptions {
    /// Who flies the actor's part.
    pub actor: ActorSource,
    /// Keep every tick's sensors and command (the trace the Cortex-M4 replay checks).
    pub record_trace: bool,
}

/// A flight in progress.
pub struct Flight<'a> {
    /// The firmware controller, unchanged.
    pub controller: Controller<'a>,
    plan: UavPlan<'a>,
    truth: &'a RadioMap,
    config: RunConfig,
    rng: ChaCha8Rng,
    wind: Wind,
    gnss: Gnss,
    plant: Plant,
    latency: VecDeque<DVec2>,
    period_s: f64,
    dt_s: f64,
    max_ticks: u64,
    tick: u64,
    score: RunScore,
    outage_s: f64,
    window: PowerWindow,
    was_inside: bool,
    was_free: bool,
    finished: bool,
    landing_since_s: Option<f64>,
    trace: Option<Vec<TraceTick>>,
    rss_log: Option<RssLogging>,
}

impl<'a> Flight<'a> {
    /// Flight of UAV `config.uav` of a parsed package over `truth`, flown as `options` say.
    pub fn new(
        package: &FlightPackage<'a>,
        truth: &'a RadioMap,
        config: &RunConfig,
        options: FlightOptions,
    ) -> Result<Self, HilError> {
        if package.grid() != truth.grid {
            return Err(HilError::GridMismatch);
        }
        let plan = *package
            .plan(config.uav)
            .ok_or(HilError::NoUav(config.uav))?;
        let controller = if options.actor == ActorSource::External {
            Controller::with_external_actor(package, config.uav, ControllerConfig::default())
        } else {
            Controller::new(package, config.uav, ControllerConfig::default())
        }
        .map_err(|e| HilError::Controller {
            uav: config.uav,
            why: e.to_string(),
        })?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let d = &config.disturbances;
        let wind = Wind::new(d, &mut rng);
        let mut gnss = Gnss::new(d);
        // Only runs that ask for a bias draw it, so every other run keeps its random stream.
        if d.gnss_bias_sigma_m > 0.0 {
            gnss.draw_bias(&mut rng);
        }
        let depot = DVec2::new(plan.depot_mm[0] as f64, plan.depot_mm[1] as f64) / 1000.0;
        let plant = Plant::at_rest(depot, config.plant);
        let period_s = plan.control_period_us as f64 * 1e-6;
        let dt_s = period_s / config.substeps.max(1) as f64;
        let latency = std::iter::repeat_n(DVec2::ZERO, d.latency_ticks as usize).collect();
        let was_free = truth
            .rss_at_mm(plan.depot_mm[0], plan.depot_mm[1])
            .is_some();
        Ok(Flight {
            controller,
            plan,
            truth,
            config: *config,
            rng,
            wind,
            gnss,
            plant,
            latency,
            period_s,
            dt_s,
            max_ticks: (config.max_time_s / period_s).ceil() as u64,
            tick: 0,
            score: RunScore {
                completed: false,
                waypoints_captured: 0,
                waypoints_planned: plan.waypoint_count() as u16,
                targets_captured: 0,
                targets_planned: plan.target_count() as u16,
                path_length_m: 0.0,
                mission_time_s: config.max_time_s,
                min_rss_dbm: f64::INFINITY,
                min_rss_1s_dbm: f64::INFINITY,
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
                waypoints_skipped: 0,
                landed_away: false,
                energy_used_wh: 0.0,
                failsafes: FailsafeCounts::default(),
            },
            outage_s: 0.0,
            window: PowerWindow::new((1.0 / dt_s).round().max(1.0) as usize),
            was_inside: true,
            was_free,
            finished: false,
            landing_since_s: None,
            trace: options.record_trace.then(Vec::new),
            rss_log: None,
        })
    }

    /// Turns on the firmware's RSS ring: every tick with a valid fix, the radio reports the
    /// true RSS at the true position plus Gaussian noise of `noise_db` (dB), logged at the fix.
    pub fn log_rss(&mut self, package: &FlightPackage<'_>, noise_db: f64) -> Result<(), HilError> {
        let noise = Normal::new(0.0, noise_db)
            .map_err(|e| HilError::RssLog(format!("noise {noise_db} dB: {e}")))?;
        let uav = u8::try_from(self.config.uav)
            .map_err(|_| HilError::RssLog(format!("UAV index {} beyond 255", self.config.uav)))?;
        self.rss_log = Some(RssLogging {
            logger: Box::new(RssLogger::new(package, uav)),
            noise,
            rng: ChaCha8Rng::seed_from_u64(self.config.seed ^ 0x5253_535f_4c4f_4721),
        });
        Ok(())
    }

    /// The flight's RSS log file (header, records, CRC), if logging is on; closes the open
    /// cell visit first.
    pub fn rss_log_bytes(&mut self) -> Option<Result<Vec<u8>, HilError>> {
        let logging = self.rss_log.as_mut()?;
        logging.logger.flush();
        let mut out = vec![0u8; logging.logger.encoded_len()];
        Some(
            logging
                .logger
                .write(&mut out)
                .map(|_| out)
                .map_err(|e| HilError::RssLog(format!("writing the log: {e}"))),
        )
    }

    /// The UAV's plan in the package.
    pub fn plan(&self) -> &UavPlan<'a> {
        &self.plan
    }

    /// True vehicle state.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// True RSS at the true position (dBm); `None` in a no-fly or unknown cell.
    pub fn true_rss_dbm(&self) -> Option<f32> {
        let p = self.plant.position_m * 1000.0;
        self.truth.rss_at_mm(p.x.round() as i32, p.y.round() as i32)
    }

    /// Control ticks flown.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Seconds per control tick.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// True once the mission is done or the time limit is reached.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// True when the time limit (not the mission) ended the flight.
    pub fn timed_out(&self) -> bool {
        self.finished && !self.score.completed
    }

    /// True when a no-fly cell of the truth lies within [`MULTIPATH_RANGE_M`] of the aircraft
    /// (sampled at the position and at half and full range in eight directions).
    fn near_building(&self) -> bool {
        let p = self.plant.position_m;
        let blocked = |q: DVec2| {
            let mm = q * 1000.0;
            self.truth
                .rss_at_mm(mm.x.round() as i32, mm.y.round() as i32)
                .is_none()
        };
        blocked(p)
            || (0..8).any(|k| {
                let angle = k as f64 * std::f64::consts::FRAC_PI_4;
                let u = DVec2::new(angle.cos(), angle.sin());
                blocked(p + u * MULTIPATH_RANGE_M * 0.5) || blocked(p + u * MULTIPATH_RANGE_M)
            })
    }

    /// This tick's sensor input (samples the GNSS: call once per tick).
    pub fn sense(&mut self) -> Sensors {
        let now_us = self.tick * self.plan.control_period_us as u64;
        let near_building =
            self.config.disturbances.multipath_start_per_tick > 0.0 && self.near_building();
        let fix = self.gnss.sample(
            now_us,
            self.plant.position_m,
            self.plant.velocity_m_s,
            near_building,
            self.period_s,
            &mut self.rng,
        );
        Sensors {
            now_us,
            fix_time_us: fix.time_us,
            fix_valid: fix.valid,
            position_m: [fix.position_m.x as f32, fix.position_m.y as f32],
            velocity_m_s: [fix.velocity_m_s.x as f32, fix.velocity_m_s.y as f32],
            battery_mwh: Some((self.plant.battery_wh() * 1000.0).min(u32::MAX as f64 - 1.0) as u32),
        }
    }

    /// Applies the controller's `command` for this tick: latency, plant substeps, scores.
    /// Returns true once the flight is finished.
    pub fn apply(&mut self, sensors: Sensors, command: Command) -> bool {
        if self.finished {
            return true;
        }
        if let Some(trace) = &mut self.trace {
            trace.push(TraceTick { sensors, command });
        }
        self.count_command(&command);
        self.record_rss(&sensors);
        self.tick += 1;
        if self.mission_ended(&sensors, &command) {
            self.finished = true;
            return true;
        }
        let a = command.accel_mm_s2;
        self.latency
            .push_back(DVec2::new(a[0] as f64, a[1] as f64) / 1000.0);
        let applied = self.latency.pop_front().unwrap_or(DVec2::ZERO);
        self.step_plant(applied);
        if self.plant.velocity_m_s.length() > self.plan.speed_max_mm_s as f64 / 1000.0 * 1.1 {
            self.score.speed_violation_ticks += 1;
        }
        if self.tick >= self.max_ticks {
            self.finished = true;
        }
        self.finished
    }

    /// The command's mode, its acceleration against the limit, and its failsafe, in the score.
    fn count_command(&mut self, command: &Command) {
        let score = &mut self.score;
        match command.mode {
            Mode::Actor => score.actor_ticks += 1,
            Mode::Fallback => score.fallback_ticks += 1,
            Mode::Hold => score.hold_ticks += 1,
            Mode::Brake => {}
        }
        let a_norm_mm = ckmfly_shared::fixed::norm2(command.accel_mm_s2);
        if a_norm_mm > self.plan.accel_max_mm_s2 as i64 {
            score.accel_violations += 1;
        }
        score.max_command_accel_m_s2 = score.max_command_accel_m_s2.max(a_norm_mm as f64 / 1000.0);
        score.failsafes.count(command.failsafe);
    }

    /// The firmware's RSS ring, fed the true RSS at the aircraft plus receiver noise, where the
    /// fix is valid.
    fn record_rss(&mut self, sensors: &Sensors) {
        if let Some(logging) = &mut self.rss_log
            && sensors.fix_valid
        {
            let p = self.plant.position_m * 1000.0;
            if let Some(rss) = self.truth.rss_at_mm(p.x.round() as i32, p.y.round() as i32) {
                let measured = rss as f64 + logging.noise.sample(&mut logging.rng);
                let fix_mm = sensors
                    .position_m
                    .map(|v| (v as f64 * 1000.0).round() as i32);
                logging.logger.observe(
                    sensors.now_us,
                    fix_mm,
                    (measured * 100.0).round().clamp(-1e6, 1e6) as i32,
                );
            }
        }
    }

    /// Whether the mission ended this tick: done (completed if every inspection target was
    /// captured: a skipped via-point does not matter, a skipped target does), or landed away
    /// (slow enough, or descending long enough).
    fn mission_ended(&mut self, sensors: &Sensors, command: &Command) -> bool {
        let now_s = sensors.now_us as f64 * 1e-6;
        if command.phase == Phase::Done {
            self.score.completed =
                self.controller.targets_captured() as usize >= self.plan.target_count();
            self.score.mission_time_s = now_s;
            return true;
        }
        if command.phase == Phase::Land {
            let since = *self.landing_since_s.get_or_insert(now_s);
            let descended = now_s - since >= LANDING_TIME_S;
            if self.plant.velocity_m_s.length() < LANDED_SPEED_M_S || descended {
                self.score.landed_away = true;
                self.score.mission_time_s = now_s;
                return true;
            }
        }
        false
    }

    /// The plant's substeps under `applied` acceleration and the wind: path, speed, geofence,
    /// the RSS along the way (minimum, 1 s window, outage) and no-fly entries.
    fn step_plant(&mut self, applied: DVec2) {
        let score = &mut self.score;
        let grid = self.truth.grid;
        let inside = |p: DVec2| {
            let mm = p * 1000.0;
            mm.x >= grid.x_min_mm as f64
                && mm.x < grid.x_end_mm() as f64
                && mm.y >= grid.y_min_mm as f64
                && mm.y < grid.y_end_mm() as f64
        };
        for _ in 0..self.config.substeps.max(1) {
            let w = self.wind.step(self.dt_s, &mut self.rng);
            let before = self.plant.position_m;
            self.plant.step(applied, w, self.dt_s);
            score.path_length_m += (self.plant.position_m - before).length();
            score.max_speed_m_s = score.max_speed_m_s.max(self.plant.velocity_m_s.length());
            let now_inside = inside(self.plant.position_m);
            if self.was_inside && !now_inside {
                score.geofence_exits += 1;
            }
            self.was_inside = now_inside;
            let p = self.plant.position_m * 1000.0;
            match self.truth.rss_at_mm(p.x.round() as i32, p.y.round() as i32) {
                Some(rss) => {
                    score.min_rss_dbm = score.min_rss_dbm.min(rss as f64);
                    self.window.push(10f64.powf(rss as f64 / 10.0));
                    if rss < self.config.outage_threshold_dbm {
                        self.outage_s += self.dt_s;
                    }
                    self.was_free = true;
                }
                None => {
                    self.window.push(0.0);
                    self.outage_s += self.dt_s;
                    if self.was_free {
                        score.no_fly_entries += 1;
                    }
                    self.was_free = false;
                }
            }
        }
    }

    /// Scores so far (final once [`Self::finished`]).
    pub fn score(&self) -> RunScore {
        let mut score = self.score;
        score.waypoints_captured = self.controller.captured().min(score.waypoints_planned);
        score.targets_captured = self
            .controller
            .targets_captured()
            .min(score.targets_planned);
        score.waypoints_skipped = self.controller.skipped();
        score.energy_used_wh = self.plant.energy_used_wh;
        let flown_s = self.tick as f64 * self.period_s;
        score.outage_fraction = if flown_s > 0.0 {
            (self.outage_s / flown_s).min(1.0)
        } else {
            0.0
        };
        if !score.min_rss_dbm.is_finite() {
            score.min_rss_dbm = f64::NEG_INFINITY;
        }
        score.min_rss_1s_dbm = self.window.min_mean_dbm();
        score
    }

    /// The recorded trace (empty unless recording was asked for).
    pub fn into_trace(self) -> Vec<TraceTick> {
        self.trace.unwrap_or_default()
    }
}

/// The lowest mean of a sliding window of power samples (mW), one sample per plant substep.
#[derive(Debug, Clone)]
struct PowerWindow {
    samples: VecDeque<f64>,
    len: usize,
    sum_mw: f64,
    min_mean_mw: f64,
    pushed: u64,
}

impl PowerWindow {
    fn new(len: usize) -> Self {
        PowerWindow {
            samples: VecDeque::with_capacity(len + 1),
            len,
            sum_mw: 0.0,
            min_mean_mw: f64::INFINITY,
            pushed: 0,
        }
    }

    fn push(&mut self, mw: f64) {
        self.samples.push_back(mw);
        self.sum_mw += mw;
        if self.samples.len() > self.len {
            self.sum_mw -= self.samples.pop_front().unwrap_or(0.0);
        }
        self.pushed += 1;
        // The running sum drifts by rounding where strong and weak cells meet: recomputed once
        // per window length.
        if self.pushed.is_multiple_of(self.len as u64) {
            self.sum_mw = self.samples.iter().sum();
        }
        if self.samples.len() == self.len {
            self.min_mean_mw = self.min_mean_mw.min(self.sum_mw.max(0.0) / self.len as f64);
        }
    }

    /// The lowest full-window mean (dBm), or the mean of a flight shorter than one window;
    /// −∞ for no power, NaN before any sample.
    fn min_mean_dbm(&self) -> f64 {
        let mw = if self.min_mean_mw.is_finite() {
            self.min_mean_mw
        } else if !self.samples.is_empty() {
            self.samples.iter().sum::<f64>() / self.samples.len() as f64
        } else {
            return f64::NAN;
        };
        10.0 * mw.log10()
    }
}

#[cfg(test)]
mod window_tests {
    use super::PowerWindow;

    #[test]
    fn the_window_minimum_averages_power_not_decibels_and_ignores_a_short_dip() {
        // 4-sample window: −60 dBm (1e-6 mW) throughout but for one sample of no power.
        let mut w = PowerWindow::new(4);
        for k in 0..20 {
            w.push(if k == 10 { 0.0 } else { 1e-6 });
        }
        // The worst window holds three samples of 1e-6 and one of 0: −61.25 dBm, where a mean
        // of decibels would be −∞ and the whole-flight minimum is −∞ too.
        assert!(
            (w.min_mean_dbm() + 61.249).abs() < 1e-3,
            "{}",
            w.min_mean_dbm()
        );
        let mut short = PowerWindow::new(100);
        short.push(1e-9);
        short.push(1e-9);
        assert!((short.min_mean_dbm() + 90.0).abs() < 1e-9);
        assert!(PowerWindow::new(3).min_mean_dbm().is_nan());
    }
}
