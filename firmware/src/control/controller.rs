//! The control-rate state machine.

use ckmfly_shared::fixed::{Q12_ONE, clamp_i32, div_i64, isqrt_u64, norm2};
use ckmfly_shared::observation::{self, OBS_LEN, ObservationInputs};
use ckmfly_shared::schema::{UavPlan, WaypointKind};

use super::limits::{Fence, LimitFlags, apply_limits, clamp_norm};
use super::sensors::{Fix, Sensors};
use crate::bounds;
use crate::ckm::CkmMap;
use crate::mlp::QuantisedActor;
use crate::package::FlightPackage;

/// Largest speed any product in the guard and the limits sees (mm/s): 16 km/s, far above
/// anything validated sensors report, so the clamp never changes a real command.
pub(crate) const SPEED_CLAMP_MM_S: i32 = 1 << 24;
/// Speed at which the no-fly guard backs away from a blocked direction (mm/s).
const GUARD_RETREAT_MM_S: i64 = 500;
/// Gain of the guard's velocity hold (1/s).
const GUARD_GAIN_PER_S: i64 = 8;
/// The guard counts as holding the aircraft back when it fired within this long (µs): it
/// alternates with the law pushing toward the building, so it does not fire every tick.
const GUARD_RECENT_US: u64 = 1_000_000;
/// Longest gap between two GNSS fixes the consistency gate extrapolates over (ms).
const GNSS_GATE_HORIZON_MS: i64 = 10_000;

/// Tunables that are the aircraft's, not the mission's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerConfig {
    /// A fix older than this is stale → hold (µs).
    pub sensor_timeout_us: u32,
    /// No progress toward the goal for this long → fallback for the rest of the leg (µs).
    pub progress_timeout_us: u32,
    /// Distance gain that counts as progress (mm).
    pub progress_min_mm: i32,
    /// A leg may take at most twice its straight-line time at ξ_max plus this slack before the
    /// fallback takes over (µs): catches a policy that dithers while making some progress.
    pub leg_slack_us: u32,
    /// Distance kept from the geofence edges (mm).
    pub geofence_margin_mm: i32,
    /// Command-to-effect time the braking distance must cover: one control period plus
    /// actuator lag and latency, with margin (µs).
    pub reaction_us: u32,
    /// Below this speed at the depot the mission is done (mm/s).
    pub stop_speed_mm_s: i32,
    /// Fallback outer loop: desired velocity per metre of error (1/s, Q12).
    pub position_gain_q12: i32,
    /// Fallback inner loop and braking: acceleration per velocity error (1/s, Q12).
    pub velocity_gain_q12: i32,
    /// The actor decides every this many control ticks and its action is held in between
    /// (guard, limits, capture and watchdogs still run every tick); a new leg decides at once.
    /// At 20 Hz one tick changes the velocity by 0.15 m/s at most, too little for SAC's critic
    /// to tell actions apart; four ticks (5 Hz) is what the shipped actor was trained at.
    pub actor_period_ticks: u8,
    /// A waypoint still not captured this long after its leg deadline (when the fallback took
    /// over) is skipped and reported; on the return leg the aircraft lands instead (µs).
    pub skip_after_deadline_us: u32,
    /// Sensor hold lasting this long abandons the remaining waypoints: once the fix is back
    /// the aircraft returns to the depot (µs).
    pub hold_return_us: u32,
    /// Sensor hold lasting this long lands the aircraft where it is (µs).
    pub hold_land_us: u32,
    /// GNSS consistency gate: a fix farther than this from the position predicted by the last
    /// accepted fix is rejected (mm), plus the distance [`Self::gnss_gate_accel_mm_s2`] and
    /// a_max explain over the time between the fixes.
    pub gnss_gate_mm: u32,
    /// Acceleration beyond a_max the gate allows for (wind, gusts, drag) (mm/s²).
    pub gnss_gate_accel_mm_s2: u32,
    /// Fixes rejected for this long are accepted again (the estimator's reset) (µs).
    pub gnss_reset_us: u32,
    /// Power drawn on the way home (mW), for the low-battery return.
    pub return_power_mw: u32,
    /// Energy kept in reserve at the depot (mWh): the return starts when the battery holds
    /// less than this plus the energy of the flight home at ξ_max / 2.
    pub battery_reserve_mwh: u32,
    /// Below this the aircraft lands where it is (mWh).
    pub battery_land_mwh: u32,
    /// No progress toward the goal for this long while the no-fly guard keeps firing means the
    /// straight line to the goal crosses a building (the aircraft strayed from its planned
    /// leg): it flies back to the leg's start, whose line to the goal was planned clear, and
    /// flies the leg again on the proportional law, once per leg (µs).
    pub rejoin_after_guard_us: u32,
}

/// Why a [`ControllerConfig`] was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigProblem {
    /// A timeout is zero or beyond 10 minutes.
    Timeout,
    /// The geofence margin exceeds the clearance every validated point keeps from the edges
    /// ([`bounds::POINT_CLEARANCE_MM`]) or is negative.
    GeofenceMargin,
    /// A gain is not in (0, 16] (Q12).
    Gain,
    /// `actor_period_ticks` is zero.
    ActorPeriod,
    /// Progress, stop speed, GNSS gate or energy figures out of range.
    Threshold,
}

/// Why a [`Controller`] could not be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetupError {
    /// The package has no UAV of that index.
    NoSuchUav,
    /// The configuration is out of range.
    Config(ConfigProblem),
}

impl core::fmt::Display for SetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SetupError::NoSuchUav => f.write_str("the package has no UAV of that index"),
            SetupError::Config(p) => write!(f, "controller configuration: {p}"),
        }
    }
}

impl core::error::Error for SetupError {}

impl core::fmt::Display for ConfigProblem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ConfigProblem::Timeout => "a timeout is zero or beyond 10 minutes",
            ConfigProblem::GeofenceMargin => {
                "geofence margin negative or beyond the points' clearance"
            }
            ConfigProblem::Gain => "a gain outside (0, 16]",
            ConfigProblem::ActorPeriod => "actor_period_ticks is zero",
            ConfigProblem::Threshold => {
                "a progress, stop-speed, GNSS-gate or energy figure out of range"
            }
        })
    }
}

impl core::error::Error for ConfigProblem {}

impl ControllerConfig {
    /// Checks every field against the range the controller's arithmetic is proven for.
    pub fn validate(&self) -> Result<(), ConfigProblem> {
        const TEN_MINUTES_US: u32 = 600_000_000;
        let timeouts = [
            self.sensor_timeout_us,
            self.progress_timeout_us,
            self.leg_slack_us,
            self.reaction_us,
            self.skip_after_deadline_us,
            self.hold_return_us,
            self.hold_land_us,
            self.gnss_reset_us,
            self.rejoin_after_guard_us,
        ];
        if timeouts.iter().any(|&t| t == 0 || t > TEN_MINUTES_US) {
            return Err(ConfigProblem::Timeout);
        }
        if !(0..=bounds::POINT_CLEARANCE_MM).contains(&self.geofence_margin_mm) {
            return Err(ConfigProblem::GeofenceMargin);
        }
        let gain = 1..=16 * Q12_ONE;
        if !gain.contains(&self.position_gain_q12) || !gain.contains(&self.velocity_gain_q12) {
            return Err(ConfigProblem::Gain);
        }
        if self.actor_period_ticks == 0 {
            return Err(ConfigProblem::ActorPeriod);
        }
        let thresholds_ok = (0..=1_000_000).contains(&self.progress_min_mm)
            && (0..=10_000).contains(&self.stop_speed_mm_s)
            && self.gnss_gate_mm <= 1_000_000
            && self.gnss_gate_accel_mm_s2 <= 100_000
            && self.return_power_mw <= 100_000_000
            && self.battery_land_mwh <= self.battery_reserve_mwh
            && self.battery_reserve_mwh <= 100_000_000;
        if !thresholds_ok {
            return Err(ConfigProblem::Threshold);
        }
        Ok(())
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            sensor_timeout_us: 300_000,
            progress_timeout_us: 8_000_000,
            progress_min_mm: 2_000,
            leg_slack_us: 20_000_000,
            geofence_margin_mm: 3_000,
            reaction_us: 400_000,
            stop_speed_mm_s: 150,
            // 0.5 /s and 2 /s: a critically damped cascade (inner four times the outer).
            position_gain_q12: Q12_ONE / 2,
            velocity_gain_q12: 2 * Q12_ONE,
            actor_period_ticks: 4,
            skip_after_deadline_us: 30_000_000,
            // Longer than any dropout the fault campaign injects (2 s), shorter than the time
            // a multirotor drifts far on dead reckoning.
            hold_return_us: 5_000_000,
            hold_land_us: 20_000_000,
            // 12 m covers 4σ of a 2 m receiver per axis; 6 m/s² covers gusts and drag.
            gnss_gate_mm: 12_000,
            gnss_gate_accel_mm_s2: 6_000,
            gnss_reset_us: 2_000_000,
            // A 2 kg multirotor in forward flight; 10 Wh kept at the depot.
            return_power_mw: 250_000,
            battery_reserve_mwh: 10_000,
            battery_land_mwh: 3_000,
            rejoin_after_guard_us: 3_000_000,
        }
    }
}

/// Mission phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Flying to waypoint `target`.
    Transit,
    /// All waypoints captured: flying back to the depot.
    Return,
    /// At the depot, braking to zero velocity.
    Braking,
    /// Stopped at the depot; holding.
    Done,
    /// Failsafe landing where it is (battery critical, sensor hold too long, or the way home
    /// not found in time): horizontal brake while the autopilot descends. Terminal.
    Land,
}

/// Failsafes that acted this tick (bit set; see the constants).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FailsafeFlags(pub u8);

impl FailsafeFlags {
    /// Sensor hold lasted [`ControllerConfig::hold_return_us`]: the waypoints are abandoned.
    pub const HOLD_RETURN: u8 = 1;
    /// Sensor hold lasted [`ControllerConfig::hold_land_us`]: landing.
    pub const HOLD_LAND: u8 = 2;
    /// The current waypoint was skipped (deadline passed).
    pub const WAYPOINT_SKIPPED: u8 = 4;
    /// The GNSS fix jumped beyond what the dynamics allow and was rejected.
    pub const GNSS_REJECTED: u8 = 8;
    /// Battery low: returning to the depot.
    pub const LOW_BATTERY_RETURN: u8 = 16;
    /// Battery critical: landing.
    pub const LOW_BATTERY_LAND: u8 = 32;
    /// The return leg passed its deadline: landing.
    pub const RETURN_TIMEOUT_LAND: u8 = 64;
}

/// Which law produced the command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The quantised SAC actor.
    Actor,
    /// Proportional fallback (no actor, or the progress watchdog fired).
    Fallback,
    /// Sensors invalid or stale: braking on the dead-reckoned velocity.
    Hold,
    /// Position hold at the depot.
    Brake,
}

/// What a step needs from the actor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionRequest {
    /// The actor's input, built over the package's CKM (Q12).
    pub observation_q12: [i16; OBS_LEN],
    position_mm: [i32; 2],
    velocity_mm_s: [i32; 2],
    goal_mm: [i32; 2],
}

/// Result of [`Controller::begin_step`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepRequest {
    /// No actor decision this tick (hold, fallback, braking): the command.
    Ready(Command),
    /// The actor flies this tick: pass its action to [`Controller::finish_step`].
    Action(ActionRequest),
}

/// Output of one control step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Command {
    /// Horizontal acceleration command (mm/s²), ‖a‖ ≤ a_max.
    pub accel_mm_s2: [i32; 2],
    /// Law that produced it.
    pub mode: Mode,
    /// Phase after this step.
    pub phase: Phase,
    /// Current waypoint index (= waypoint count once returning).
    pub target: u16,
    /// Limits that shaped the command.
    pub limits: LimitFlags,
    /// Failsafes that acted this tick.
    pub failsafe: FailsafeFlags,
    /// Waypoints skipped so far.
    pub skipped: u16,
}

/// One UAV's controller over a validated package.
#[derive(Debug, Clone)]
pub struct Controller<'a> {
    plan: UavPlan<'a>,
    map: CkmMap<'a>,
    actor: Option<QuantisedActor<'a>>,
    config: ControllerConfig,
    fence: Fence,
    phase: Phase,
    target: u16,
    velocity_estimate_mm_s: [i32; 2],
    best_distance_mm: i64,
    best_distance_time_us: u64,
    leg_deadline_us: u64,
    leg_started: bool,
    leg_fallback: bool,
    external_actor: bool,
    held_action_q15: Option<[i16; 2]>,
    ticks_since_decision: u8,
    captured: u16,
    targets_captured: u16,
    skipped: u16,
    /// During an early return: the flown waypoint being retraced (none: straight to the depot).
    retrace: Option<u16>,
    hold_since_us: Option<u64>,
    last_fix: Option<(u64, Fix)>,
    rejected_since_us: Option<u64>,
    /// Failsafes raised during this tick, reported in its command.
    events: u8,
    /// Energy of the flight home per mm at ξ_max / 2 and `return_power_mw` (Q16 mWh).
    home_energy_q16_mwh_per_mm: i64,
    /// Clock of the current tick (µs).
    now_us: u64,
    /// When the no-fly guard last shaped a command during this leg.
    last_guard_us: Option<u64>,
    /// Flying back to the current leg's start (see [`ControllerConfig::rejoin_after_guard_us`]).
    rejoin_mm: Option<[i32; 2]>,
    /// The current leg was rejoined once already.
    rejoined_this_leg: bool,
    /// Where the current leg starts on the planned path: the waypoint captured last (the
    /// depot first). `None` after a skip or on an early return, whose legs retrace the path.
    leg_start_mm: Option<[i32; 2]>,
}

/// ‖b − a‖ (mm), the difference saturated into i32 per axis.
fn distance_mm(a: [i32; 2], b: [i32; 2]) -> i64 {
    norm2([
        clamp_i32(b[0] as i64 - a[0] as i64),
        clamp_i32(b[1] as i64 - a[1] as i64),
    ])
}

fn scale_q12(value: i64, gain_q12: i32) -> i64 {
    value * gain_q12 as i64 / Q12_ONE as i64
}

impl<'a> Controller<'a> {
    /// Controller for UAV `uav` of a validated package.
    pub fn new(
        package: &FlightPackage<'a>,
        uav: usize,
        config: ControllerConfig,
    ) -> Result<Self, SetupError> {
        config.validate().map_err(SetupError::Config)?;
        let plan = *package.plan(uav).ok_or(SetupError::NoSuchUav)?;
        let grid = package.grid();
        let phase = if plan.waypoint_count() == 0 {
            Phase::Return
        } else {
            Phase::Transit
        };
        Ok(Controller {
            plan,
            map: package.ckm(),
            actor: package.actor(),
            config,
            fence: Fence {
                min_mm: [grid.x_min_mm, grid.y_min_mm],
                max_mm: [grid.x_end_mm(), grid.y_end_mm()],
                margin_mm: config.geofence_margin_mm,
                reaction_us: config.reaction_us,
            },
            phase,
            target: 0,
            velocity_estimate_mm_s: [0, 0],
            best_distance_mm: i64::MAX,
            best_distance_time_us: 0,
            leg_deadline_us: 0,
            leg_started: false,
            leg_fallback: false,
            external_actor: false,
            held_action_q15: None,
            ticks_since_decision: 0,
            captured: 0,
            targets_captured: 0,
            skipped: 0,
            retrace: None,
            hold_since_us: None,
            last_fix: None,
            rejected_since_us: None,
            events: 0,
            now_us: 0,
            last_guard_us: None,
            rejoin_mm: None,
            rejoined_this_leg: false,
            leg_start_mm: (phase == Phase::Transit).then_some(plan.depot_mm),
            // mW · (2 / ξ_max) s/mm / 3600 s/h = mWh per mm; × 2^16.
            home_energy_q16_mwh_per_mm: div_i64(
                config.return_power_mw as i64 * 2 * 65_536,
                plan.speed_max_mm_s.max(1) as i64 * 3_600,
            ),
        })
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Waypoints captured so far (skipped ones not counted).
    pub fn captured(&self) -> u16 {
        self.captured
    }

    /// Inspection targets captured so far (via-points not counted).
    pub fn targets_captured(&self) -> u16 {
        self.targets_captured
    }

    /// Waypoints skipped so far (deadline passed).
    pub fn skipped(&self) -> u16 {
        self.skipped
    }

    /// True when the package carries an actor.
    pub fn has_actor(&self) -> bool {
        self.actor.is_some()
    }

    fn goal_mm(&self) -> [i32; 2] {
        if let Some(start) = self.rejoin_mm {
            return start;
        }
        match self.phase {
            Phase::Transit => self
                .plan
                .waypoint_mm(self.target as usize)
                .unwrap_or(self.plan.depot_mm),
            Phase::Return => self
                .retrace
                .and_then(|index| self.plan.waypoint_mm(index as usize))
                .unwrap_or(self.plan.depot_mm),
            _ => self.plan.depot_mm,
        }
    }

    fn start_leg(&mut self) {
        self.leg_started = false;
        self.leg_fallback = false;
        self.held_action_q15 = None;
        self.last_guard_us = None;
        self.rejoin_mm = None;
        self.rejoined_this_leg = false;
    }

    /// Bookkeeping after a command: when the guard fired.
    fn track_guard(&mut self, command: Command) -> Command {
        if command.limits.0 & LimitFlags::NO_FLY != 0 {
            self.last_guard_us = Some(self.now_us);
        }
        command
    }

    /// Stuck at a building: no progress for [`ControllerConfig::rejoin_after_guard_us`] with the
    /// guard firing within the last second → back to the leg's start (once per leg).
    fn check_rejoin(&mut self, now_us: u64) {
        let window_us = self.config.rejoin_after_guard_us as u64;
        let guard_recent = self
            .last_guard_us
            .is_some_and(|t| now_us.saturating_sub(t) <= GUARD_RECENT_US);
        let stalled = now_us.saturating_sub(self.best_distance_time_us) >= window_us;
        if guard_recent
            && stalled
            && self.rejoin_mm.is_none()
            && !self.rejoined_this_leg
            && let Some(start) = self.leg_start_mm
        {
            self.rejoin_mm = Some(start);
            self.rejoined_this_leg = true;
            // The way back gets its own deadline and progress watchdog.
            self.leg_started = false;
            self.held_action_q15 = None;
        }
    }

    /// Cascaded P law toward `goal`: speed ≤ ξ_max and ≤ √(2·a_max·d) so it arrives without
    /// overshoot; then acceleration from the velocity error.
    fn fallback_accel(
        &self,
        position_mm: [i32; 2],
        velocity_mm_s: [i32; 2],
        goal_mm: [i32; 2],
    ) -> [i32; 2] {
        let error = [
            clamp_i32(goal_mm[0] as i64 - position_mm[0] as i64),
            clamp_i32(goal_mm[1] as i64 - position_mm[1] as i64),
        ];
        let distance = norm2(error);
        // Validated a_max ≤ 20 m/s² and distance ≤ 2^32 mm: the product stays below 2^48.
        let arrival_speed =
            isqrt_u64((2 * self.plan.accel_max_mm_s2.max(0) as i64 * distance) as u64) as i64;
        let speed_cap = arrival_speed.min(self.plan.speed_max_mm_s as i64) as i32;
        let desired = clamp_norm(
            [
                clamp_i32(scale_q12(error[0] as i64, self.config.position_gain_q12)),
                clamp_i32(scale_q12(error[1] as i64, self.config.position_gain_q12)),
            ],
            speed_cap,
        )
        .0;
        let axis = |d: i32, v: i32| {
            clamp_i32(scale_q12(
                d as i64 - v as i64,
                self.config.velocity_gain_q12,
            ))
        };
        [
            axis(desired[0], velocity_mm_s[0]),
            axis(desired[1], velocity_mm_s[1]),
        ]
    }

    /// Braking command when a no-fly cell lies ahead within the stopping distance. "Ahead" is
    /// along the current velocity v and along the velocity the command would reach after the
    /// reaction time (v + a·t_react), so a command that turns toward a building is caught before
    /// it acts; reach = |u|·t_react + |u|²/(2·a_max) + one cell, and every cell on each ray is
    /// checked ([`CkmMap::segment_blocked`]). The brake is a velocity hold at full a_max toward
    /// a slow retreat from the blocked direction, so wind cannot creep the aircraft in.
    fn no_fly_guard(
        &self,
        position_mm: [i32; 2],
        velocity_mm_s: [i32; 2],
        command_mm_s2: [i32; 2],
    ) -> Option<[i32; 2]> {
        let reaction_us = self.config.reaction_us as i64;
        // Speeds clamped to ±2^24 mm/s and the reach to 2^31 mm keep every product below 2^56.
        let predict = |v: i32, a: i32| {
            (v as i64 + div_i64(a as i64 * reaction_us, 1_000_000))
                .clamp(-(SPEED_CLAMP_MM_S as i64), SPEED_CLAMP_MM_S as i64) as i32
        };
        let predicted = [
            predict(velocity_mm_s[0], command_mm_s2[0]),
            predict(velocity_mm_s[1], command_mm_s2[1]),
        ];
        let a_max = self.plan.accel_max_mm_s2.max(1) as i64;
        let grid = self.map.grid();
        let cell = grid.cell_x_mm().max(grid.cell_y_mm()) as i64;
        // The path over the reaction time bends from the current velocity toward the
        // predicted one: walk the cells along both rays, each to its own stopping reach.
        let blocked_along = |u: [i32; 2]| {
            let speed = norm2(u);
            if speed == 0 {
                return false;
            }
            // Reaction in whole milliseconds: the product fits 32 bits (one SDIV, no libcall).
            let reach = (div_i64(speed * (reaction_us / 1_000), 1_000)
                + div_i64(speed * speed, 2 * a_max)
                + cell)
                .min(i32::MAX as i64);
            let end = [
                clamp_i32(position_mm[0] as i64 + div_i64(u[0] as i64 * reach, speed)),
                clamp_i32(position_mm[1] as i64 + div_i64(u[1] as i64 * reach, speed)),
            ];
            self.map.segment_blocked(position_mm, end)
        };
        let current = velocity_mm_s.map(|v| v.clamp(-SPEED_CLAMP_MM_S, SPEED_CLAMP_MM_S));
        let away = if blocked_along(predicted) {
            predicted
        } else if blocked_along(current) {
            current
        } else {
            return None;
        };
        // Velocity hold toward a slow retreat from the blocked direction, with a high gain so
        // it saturates at a_max when moving. A hold at zero alone let wind drift the aircraft
        // into the wall at a_drift / gain (0.1 m/s in 7 m/s wind) while it hovered there.
        let speed = norm2(away).max(1);
        let retreat = away.map(|u| div_i64(-(u as i64) * GUARD_RETREAT_MM_S, speed));
        let hold = [
            clamp_i32((retreat[0] - velocity_mm_s[0] as i64) * GUARD_GAIN_PER_S),
            clamp_i32((retreat[1] - velocity_mm_s[1] as i64) * GUARD_GAIN_PER_S),
        ];
        Some(clamp_norm(hold, a_max as i32).0)
    }

    fn brake_accel(&self, velocity_mm_s: [i32; 2]) -> [i32; 2] {
        velocity_mm_s.map(|v| clamp_i32(scale_q12(-(v as i64), self.config.velocity_gain_q12)))
    }

    /// One control step. Call once per control period.
    pub fn step(&mut self, sensors: &Sensors) -> Command {
        match self.begin_step(sensors) {
            StepRequest::Ready(command) => command,
            StepRequest::Action(request) => self.finish_onboard(&request),
        }
    }

    /// [`Self::finish_step`] with the onboard int8 actor (the fallback when there is none).
    pub fn finish_onboard(&mut self, request: &ActionRequest) -> Command {
        let action_q15 = self
            .actor
            .as_ref()
            .map(|a| a.infer(&request.observation_q12));
        self.finish_step(request, action_q15)
    }

    /// A controller whose actor runs outside it (host training, parity checks): every tick the
    /// actor would fly, [`Self::begin_step`] returns the observation and [`Self::finish_step`]
    /// takes the action. Same capture, watchdogs, guard and limits as flight.
    pub fn with_external_actor(
        package: &FlightPackage<'a>,
        uav: usize,
        config: ControllerConfig,
    ) -> Result<Self, SetupError> {
        let mut controller = Self::new(package, uav, config)?;
        controller.actor = None;
        controller.external_actor = true;
        Ok(controller)
    }

    /// First half of a step: sensors, failsafes, capture, phase and watchdogs. Returns the
    /// command when no actor decision is needed, or the actor's observation otherwise.
    pub fn begin_step(&mut self, sensors: &Sensors) -> StepRequest {
        self.events = 0;
        let now_us = sensors.now_us;
        self.now_us = now_us;
        let period_us = self.plan.control_period_us;
        let fix = sensors
            .validated(self.config.sensor_timeout_us)
            .and_then(|fix| self.gate(fix, sensors.fix_time_us, now_us));
        let Some(fix) = fix else {
            return StepRequest::Ready(self.hold(now_us, period_us));
        };
        self.hold_since_us = None;
        let (p, v) = (fix.position_mm, fix.velocity_mm_s);
        self.velocity_estimate_mm_s = v;
        if let Some(energy_mwh) = sensors.battery_mwh {
            self.check_battery(energy_mwh, p);
        }
        let distance = |goal: [i32; 2]| distance_mm(p, goal);
        let radius = self.plan.capture_radius_mm as i64;
        // Capture and phase changes (one per tick: bounded work).
        match self.phase {
            // Back at the leg's start: fly the leg again on the proportional law, whose
            // straight line from here was planned clear.
            Phase::Transit | Phase::Return
                if self
                    .rejoin_mm
                    .is_some_and(|start| distance(start) <= radius) =>
            {
                self.rejoin_mm = None;
                self.leg_started = false;
                self.leg_fallback = true;
                self.held_action_q15 = None;
            }
            Phase::Transit if distance(self.goal_mm()) <= radius => {
                self.captured = self.captured.saturating_add(1);
                if self.plan.waypoint_kind(self.target as usize) == Some(WaypointKind::Target) {
                    self.targets_captured = self.targets_captured.saturating_add(1);
                }
                self.advance_waypoint();
            }
            // An early return retraces the waypoints already flown (the planned, flyable path).
            Phase::Return if self.retrace.is_some() && distance(self.goal_mm()) <= radius => {
                self.retrace = self.retrace.and_then(|index| index.checked_sub(1));
                self.start_leg();
                self.leg_start_mm = None;
            }
            Phase::Return if self.retrace.is_none() && distance(self.plan.depot_mm) <= radius => {
                self.phase = Phase::Braking
            }
            Phase::Braking if norm2(v) <= self.config.stop_speed_mm_s as i64 => {
                self.phase = Phase::Done
            }
            _ => {}
        }
        let goal = self.goal_mm();
        // Progress watchdog for the current leg, then the skip (or land) deadline.
        let d = distance(goal);
        if !self.leg_started {
            self.leg_started = true;
            self.best_distance_mm = d;
            self.best_distance_time_us = now_us;
            let straight_us =
                div_i64(2 * d * 1_000_000, self.plan.speed_max_mm_s.max(1) as i64).max(0) as u64;
            self.leg_deadline_us = now_us
                .saturating_add(straight_us)
                .saturating_add(self.config.leg_slack_us as u64);
        } else if now_us > self.leg_deadline_us {
            self.leg_fallback = true;
            let give_up_us = self
                .leg_deadline_us
                .saturating_add(self.config.skip_after_deadline_us as u64);
            if now_us > give_up_us {
                match self.phase {
                    Phase::Transit => {
                        self.skipped = self.skipped.saturating_add(1);
                        self.events |= FailsafeFlags::WAYPOINT_SKIPPED;
                        self.advance_waypoint();
                        // The skipped waypoint may be unreachable: no rejoin to it.
                        self.leg_start_mm = None;
                    }
                    Phase::Return => self.land(FailsafeFlags::RETURN_TIMEOUT_LAND),
                    _ => {}
                }
            }
        } else if d + (self.config.progress_min_mm as i64) <= self.best_distance_mm {
            self.best_distance_mm = d;
            self.best_distance_time_us = now_us;
        } else if now_us.saturating_sub(self.best_distance_time_us)
            > self.config.progress_timeout_us as u64
        {
            self.leg_fallback = true;
        }
        if matches!(self.phase, Phase::Transit | Phase::Return) {
            self.check_rejoin(now_us);
        }
        let goal = self.goal_mm();
        let request = ActionRequest {
            observation_q12: [0; OBS_LEN],
            position_mm: p,
            velocity_mm_s: v,
            goal_mm: goal,
        };
        let flying = matches!(self.phase, Phase::Transit | Phase::Return);
        let has_actor = self.actor.is_some() || self.external_actor;
        if flying && has_actor && !self.leg_fallback {
            // Between decisions the held action flies (through the guard and limits).
            if let Some(held) = self.held_action_q15
                && self.ticks_since_decision.saturating_add(1) < self.config.actor_period_ticks
            {
                self.ticks_since_decision = self.ticks_since_decision.saturating_add(1);
                let command = self.command(&request, Some(held));
                return StepRequest::Ready(self.track_guard(command));
            }
            let observation_q12 = observation::build(
                &ObservationInputs {
                    position_mm: p,
                    velocity_mm_s: v,
                    goal_mm: goal,
                    speed_max_mm_s: self.plan.speed_max_mm_s,
                },
                &self.map,
            );
            StepRequest::Action(ActionRequest {
                observation_q12,
                ..request
            })
        } else {
            StepRequest::Ready(self.finish_step(&request, None))
        }
    }

    /// Next waypoint (after a capture or a skip), or the return once none is left.
    fn advance_waypoint(&mut self) {
        self.leg_start_mm = self.plan.waypoint_mm(self.target as usize);
        self.target = self.target.saturating_add(1);
        if self.target as usize >= self.plan.waypoint_count() {
            self.phase = Phase::Return;
        }
        self.start_leg();
    }

    /// Abandons the remaining waypoints and flies home.
    /// The way home is the planned path flown backwards: the straight line may cross buildings,
    /// which the guard would then stop the aircraft at until it lands.
    fn return_home(&mut self, event: u8) {
        if self.phase == Phase::Transit {
            self.phase = Phase::Return;
            self.retrace = self.target.checked_sub(1);
            self.events |= event;
            self.start_leg();
            self.leg_start_mm = None;
        }
    }

    /// Lands where it is (terminal), unless already stopped at the depot.
    fn land(&mut self, event: u8) {
        if !matches!(self.phase, Phase::Done | Phase::Land) {
            self.phase = Phase::Land;
            self.events |= event;
        }
    }

    /// Low-battery return and landing. The flight home is costed at ξ_max / 2 from here.
    fn check_battery(&mut self, energy_mwh: u32, position_mm: [i32; 2]) {
        if energy_mwh < self.config.battery_land_mwh {
            self.land(FailsafeFlags::LOW_BATTERY_LAND);
            return;
        }
        let home_mm = distance_mm(position_mm, self.plan.depot_mm);
        // Energy per mm home, precomputed (Q16 mWh/mm): no 64-bit division per tick; the
        // product saturates only far outside the bounds.
        let needed_mwh = (home_mm.saturating_mul(self.home_energy_q16_mwh_per_mm) >> 16)
            + self.config.battery_reserve_mwh as i64;
        if (energy_mwh as i64) < needed_mwh {
            self.return_home(FailsafeFlags::LOW_BATTERY_RETURN);
        }
    }

    /// GNSS consistency: a fix farther from the last accepted fix's prediction than the
    /// dynamics allow is rejected (`None`), until rejections last
    /// [`ControllerConfig::gnss_reset_us`], when the new fix is taken as the truth.
    fn gate(&mut self, fix: Fix, fix_time_us: u64, now_us: u64) -> Option<Fix> {
        if let Some((last_time_us, last)) = self.last_fix {
            let dt_ms = (fix_time_us.saturating_sub(last_time_us) / 1_000)
                .min(GNSS_GATE_HORIZON_MS as u64) as i64;
            // |p| ≤ 1e9 mm, |v| ≤ 2e5 mm/s, dt ≤ 1e4 ms, a ≤ 1.3e5 mm/s²: all below 2^44.
            let predicted = |p: i32, v: i32| p as i64 + div_i64(v as i64 * dt_ms, 1_000);
            let error = [
                clamp_i32(
                    fix.position_mm[0] as i64
                        - predicted(last.position_mm[0], last.velocity_mm_s[0]),
                ),
                clamp_i32(
                    fix.position_mm[1] as i64
                        - predicted(last.position_mm[1], last.velocity_mm_s[1]),
                ),
            ];
            let accel = self.plan.accel_max_mm_s2 as i64 + self.config.gnss_gate_accel_mm_s2 as i64;
            let allowed =
                self.config.gnss_gate_mm as i64 + div_i64(accel * dt_ms * dt_ms, 2_000_000);
            if norm2(error) > allowed {
                let since = *self.rejected_since_us.get_or_insert(now_us);
                if now_us.saturating_sub(since) < self.config.gnss_reset_us as u64 {
                    self.events |= FailsafeFlags::GNSS_REJECTED;
                    return None;
                }
            }
        }
        self.rejected_since_us = None;
        self.last_fix = Some((fix_time_us, fix));
        Some(fix)
    }

    /// Second half of a step: the actor's decision (Q15, [−1, 1] of a_max per axis, held for
    /// [`ControllerConfig::actor_period_ticks`]), or `None` for the proportional law, through
    /// the no-fly guard and the envelope.
    pub fn finish_step(
        &mut self,
        request: &ActionRequest,
        action_q15: Option<[i16; 2]>,
    ) -> Command {
        if action_q15.is_some() {
            self.held_action_q15 = action_q15;
            self.ticks_since_decision = 0;
        }
        let command = self.command(request, action_q15);
        self.track_guard(command)
    }

    fn command(&self, request: &ActionRequest, action_q15: Option<[i16; 2]>) -> Command {
        let (p, v, goal) = (request.position_mm, request.velocity_mm_s, request.goal_mm);
        let a_max = self.plan.accel_max_mm_s2 as i64;
        let (raw, mode) = match (self.phase, action_q15) {
            (Phase::Transit | Phase::Return, Some(action)) if !self.leg_fallback => (
                action.map(|a| clamp_i32((a as i64 * a_max) >> 15)),
                Mode::Actor,
            ),
            (Phase::Transit | Phase::Return, _) => {
                (self.fallback_accel(p, v, goal), Mode::Fallback)
            }
            (Phase::Braking | Phase::Done, _) => (self.fallback_accel(p, v, goal), Mode::Brake),
            (Phase::Land, _) => (self.brake_accel(v), Mode::Brake),
        };
        // Last line of defence: whatever the law, never fly into a no-fly cell.
        let guard = match self.phase {
            Phase::Transit | Phase::Return => self.no_fly_guard(p, v, raw),
            Phase::Braking | Phase::Done | Phase::Land => None,
        };
        let raw = guard.unwrap_or(raw);
        let (accel, mut limits) = apply_limits(
            raw,
            p,
            v,
            &self.fence,
            self.plan.speed_max_mm_s,
            self.plan.accel_max_mm_s2,
            self.plan.control_period_us,
        );
        if guard.is_some() {
            limits.0 |= LimitFlags::NO_FLY;
        }
        Command {
            accel_mm_s2: accel,
            mode,
            phase: self.phase,
            target: self.target,
            limits,
            failsafe: FailsafeFlags(self.events),
            skipped: self.skipped,
        }
    }

    /// Safe hold: brake on the last good velocity, propagated with the commands sent since.
    /// A hold that lasts abandons the waypoints, then lands.
    fn hold(&mut self, now_us: u64, period_us: u32) -> Command {
        let since = *self.hold_since_us.get_or_insert(now_us);
        let held_us = now_us.saturating_sub(since);
        if held_us >= self.config.hold_land_us as u64 {
            self.land(FailsafeFlags::HOLD_LAND);
        } else if held_us >= self.config.hold_return_us as u64 {
            self.return_home(FailsafeFlags::HOLD_RETURN);
        }
        let (accel, clamped) = clamp_norm(
            self.brake_accel(self.velocity_estimate_mm_s),
            self.plan.accel_max_mm_s2,
        );
        for (v, a) in self.velocity_estimate_mm_s.iter_mut().zip(accel) {
            *v = clamp_i32(*v as i64 + div_i64(a as i64 * period_us as i64, 1_000_000));
        }
        // Time spent holding is not a lack of progress, nor time lost on the leg; the actor
        // decides afresh after it.
        self.best_distance_time_us = now_us;
        self.leg_deadline_us = self.leg_deadline_us.saturating_add(period_us as u64);
        self.held_action_q15 = None;
        Command {
            accel_mm_s2: accel,
            mode: Mode::Hold,
            phase: self.phase,
            target: self.target,
            limits: LimitFlags(if clamped { LimitFlags::ACCEL } else { 0 }),
            failsafe: FailsafeFlags(self.events),
            skipped: self.skipped,
        }
    }
}
