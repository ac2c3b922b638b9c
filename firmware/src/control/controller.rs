//! The control-rate state machine.

use ckmfly_shared::fixed::{Q12_ONE, clamp_i32, div_i64, isqrt_u64, norm2};
use ckmfly_shared::observation::{self, OBS_LEN, ObservationInputs};
use ckmfly_shared::schema::{UavPlan, WaypointKind};

use super::assurance::{COMMAND_HISTORY, DisturbanceObserver, ObserverSettings};
use super::limits::{Fence, LimitFlags, apply_limits, clamp_norm};
use super::sensors::{Fix, Sensors};
use crate::bounds;
use crate::ckm::{Cell, CkmMap};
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
    /// Nominal linear drag of the airframe (1/s, Q12): the disturbance observer adds back the
    /// drag of the current velocity to know the wind's pull once stopped.
    pub drag_per_s_q12: i32,
    /// Low-pass time constant of the disturbance observer (µs).
    pub observer_time_constant_us: u32,
    /// Ticks from a command to its effect on the measured velocity (latency plus actuator
    /// lag), below [`COMMAND_HISTORY`].
    pub observer_delay_ticks: u8,
    /// Deceleration kept back beyond the observed disturbance for gusts and turbulence the
    /// low-pass has not seen yet (mm/s²).
    pub guard_accel_margin_mm_s2: i32,
    /// Half-width of the corridor the no-fly guard keeps clear around the stopping path (mm):
    /// covers GNSS error across the motion, so a path that passes a building's corner by less
    /// than this is a path into it.
    pub guard_clearance_mm: i32,
    /// The wind failsafe acts when the authority left once stopped (a_max − disturbance −
    /// margin) stays below this (mm/s²) ...
    pub wind_authority_min_mm_s2: i32,
    /// ... for this long (µs): the waypoints are abandoned and the aircraft flies home along
    /// its flown path.
    pub wind_failsafe_us: u32,
    /// Gain of the position filter the guard and the fence decide on (Q12, per fix): the fix
    /// predicted on the measured velocity, corrected by this share of the innovation. A tenth
    /// at 20 Hz cuts white GNSS noise about fourfold (a 0.5 s time constant).
    pub safety_filter_gain_q12: i32,
    /// A fix farther than this from the safety filter's prediction (mm, per axis) does not
    /// correct it: the filter coasts on the measured velocity, as GNSS velocity is not thrown
    /// by multipath, until the disagreement has lasted [`Self::gnss_reset_us`]. Jumps between
    /// this and [`Self::gnss_gate_mm`] pass the controller's gate; the guard must not follow them.
    pub safety_gate_mm: i32,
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
            self.observer_time_constant_us,
            self.wind_failsafe_us,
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
            && self.battery_reserve_mwh <= 100_000_000
            && (0..=4 * Q12_ONE).contains(&self.drag_per_s_q12)
            && (self.observer_delay_ticks as usize) < COMMAND_HISTORY
            && (0..=100_000).contains(&self.guard_accel_margin_mm_s2)
            && (0..=50_000).contains(&self.guard_clearance_mm)
            && (0..=100_000).contains(&self.wind_authority_min_mm_s2)
            && (1..=Q12_ONE).contains(&self.safety_filter_gain_q12)
            && (0..=1_000_000).contains(&self.safety_gate_mm);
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
            // The HIL airframe's 0.12 /s; a 1 s filter over 20 Hz fixes leaves about
            // 0.2 m/s² of noise from 0.2 m/s of velocity noise.
            drag_per_s_q12: 492,
            observer_time_constant_us: 1_000_000,
            observer_delay_ticks: 4,
            guard_accel_margin_mm_s2: 400,
            guard_clearance_mm: 3_500,
            // A third of a 3 m/s² aircraft: below it the guard's stops grow threefold.
            wind_authority_min_mm_s2: 600,
            wind_failsafe_us: 3_000_000,
            safety_filter_gain_q12: Q12_ONE / 10,
            // 4σ of a 2 m receiver per axis.
            safety_gate_mm: 8_000,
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

/// A failsafe the controller can raise: the one table every report and count follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Failsafe {
    /// Sensor hold lasted [`ControllerConfig::hold_return_us`]: the waypoints are abandoned.
    HoldReturn,
    /// Sensor hold lasted [`ControllerConfig::hold_land_us`]: landing.
    HoldLand,
    /// The current waypoint was skipped (deadline passed).
    WaypointSkipped,
    /// The GNSS fix jumped beyond what the dynamics allow and was rejected.
    GnssRejected,
    /// Battery low: returning to the depot.
    LowBatteryReturn,
    /// Battery critical: landing.
    LowBatteryLand,
    /// The return leg passed its deadline: landing.
    ReturnTimeoutLand,
    /// The wind leaves less braking authority than the guard needs
    /// ([`ControllerConfig::wind_authority_min_mm_s2`]): returning along the flown path.
    WindReturn,
}

impl Failsafe {
    /// Every failsafe, in report order.
    pub const ALL: [Failsafe; 8] = [
        Failsafe::HoldReturn,
        Failsafe::HoldLand,
        Failsafe::WaypointSkipped,
        Failsafe::GnssRejected,
        Failsafe::LowBatteryReturn,
        Failsafe::LowBatteryLand,
        Failsafe::ReturnTimeoutLand,
        Failsafe::WindReturn,
    ];

    /// Its bit in [`FailsafeFlags`].
    pub const fn bit(self) -> u8 {
        1 << self as u8
    }

    /// Report name (snake case).
    pub const fn name(self) -> &'static str {
        match self {
            Failsafe::HoldReturn => "hold_return",
            Failsafe::HoldLand => "hold_land",
            Failsafe::WaypointSkipped => "waypoint_skipped",
            Failsafe::GnssRejected => "gnss_rejected",
            Failsafe::LowBatteryReturn => "low_battery_return",
            Failsafe::LowBatteryLand => "low_battery_land",
            Failsafe::ReturnTimeoutLand => "return_timeout_land",
            Failsafe::WindReturn => "wind_return",
        }
    }
}

/// Failsafes that acted this tick (a set of [`Failsafe`]s, one bit each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FailsafeFlags(pub u8);

impl FailsafeFlags {
    /// The empty set.
    pub const NONE: FailsafeFlags = FailsafeFlags(0);

    /// True when `failsafe` is in the set.
    pub const fn contains(self, failsafe: Failsafe) -> bool {
        self.0 & failsafe.bit() != 0
    }

    /// Adds `failsafe`.
    pub fn raise(&mut self, failsafe: Failsafe) {
        self.0 |= failsafe.bit();
    }

    /// The failsafes in the set, in report order.
    pub fn iter(self) -> impl Iterator<Item = Failsafe> {
        Failsafe::ALL.into_iter().filter(move |&f| self.contains(f))
    }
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
    safety_position_mm: [i32; 2],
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
    events: FailsafeFlags,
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
    /// Disturbance observer (runtime assurance).
    observer: DisturbanceObserver,
    /// Since when the wind leaves less authority than [`ControllerConfig::wind_authority_min_mm_s2`].
    weak_authority_since_us: Option<u64>,
    /// Filtered position the guard and the fence decide on, and the fix time it is for.
    safety_position: Option<(u64, [i32; 2])>,
    /// Since when the fixes disagree with the safety filter beyond [`ControllerConfig::safety_gate_mm`].
    safety_disagree_since_us: Option<u64>,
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
                authority_loss_mm_s2: [0, 0],
                uncertainty_mm: config.guard_clearance_mm,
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
            events: FailsafeFlags::NONE,
            now_us: 0,
            last_guard_us: None,
            rejoin_mm: None,
            rejoined_this_leg: false,
            leg_start_mm: (phase == Phase::Transit).then_some(plan.depot_mm),
            observer: DisturbanceObserver::new(ObserverSettings {
                time_constant_us: config.observer_time_constant_us,
                delay_ticks: config.observer_delay_ticks,
                drag_per_s_q12: config.drag_per_s_q12,
            }),
            weak_authority_since_us: None,
            safety_position: None,
            safety_disagree_since_us: None,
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

    /// Bookkeeping after a command: when the guard fired, and what the observer must know
    /// was sent.
    fn track_guard(&mut self, command: Command) -> Command {
        if command.limits.0 & LimitFlags::NO_FLY != 0 {
            self.last_guard_us = Some(self.now_us);
        }
        self.observer.sent(command.accel_mm_s2);
        command
    }

    /// Position filter of the safety layer: predict on the fix's velocity, correct by a share
    /// of the innovation. An innovation beyond [`ControllerConfig::safety_gate_mm`] is not
    /// taken (multipath): the filter coasts, and corrects again at its gain once the
    /// disagreement has lasted [`ControllerConfig::gnss_reset_us`]. A gap between fixes
    /// (dropout) is bridged on the last velocity and gated the same way, so the first fix
    /// after it cannot drag the filter onto a multipath jump; only a gap longer than
    /// [`ControllerConfig::gnss_reset_us`] restarts it on the fix.
    fn filter_position(&mut self, fix_time_us: u64, fix_mm: [i32; 2], v: [i32; 2]) -> [i32; 2] {
        let filtered = self.filtered_position(fix_time_us, fix_mm, v);
        self.safety_position = Some((fix_time_us, filtered));
        filtered
    }

    /// The safety position at `fix_time_us` given the fix ([`Self::filter_position`]).
    fn filtered_position(&mut self, fix_time_us: u64, fix_mm: [i32; 2], v: [i32; 2]) -> [i32; 2] {
        let reset_us = self.config.gnss_reset_us as u64;
        let Some((time_us, previous)) = self
            .safety_position
            .filter(|&(time_us, _)| fix_time_us.saturating_sub(time_us) <= reset_us)
        else {
            // The first fix, or the first after a gap beyond the reset time: start on it.
            self.safety_disagree_since_us = None;
            return fix_mm;
        };
        // |v| < 2^25 mm/s, dt ≤ 10 min: the product stays below 2^55.
        let dt = fix_time_us.saturating_sub(time_us) as i64;
        let gain = self.config.safety_filter_gain_q12 as i64;
        let predicted = [
            previous[0] as i64 + div_i64(v[0] as i64 * dt, 1_000_000),
            previous[1] as i64 + div_i64(v[1] as i64 * dt, 1_000_000),
        ];
        let innovation = [
            fix_mm[0] as i64 - predicted[0],
            fix_mm[1] as i64 - predicted[1],
        ];
        let jump = innovation[0]
            .unsigned_abs()
            .max(innovation[1].unsigned_abs());
        let corrected = [
            clamp_i32(predicted[0] + innovation[0] * gain / Q12_ONE as i64),
            clamp_i32(predicted[1] + innovation[1] * gain / Q12_ONE as i64),
        ];
        if jump <= self.config.safety_gate_mm as u64 {
            self.safety_disagree_since_us = None;
            return corrected;
        }
        // A lasting disagreement is the filter's error: it converges on the fixes at its own
        // gain again (a jump to one fix took a multipath fix for the truth and sat 10 m off,
        // outside the fence).
        let since = *self.safety_disagree_since_us.get_or_insert(fix_time_us);
        if fix_time_us.saturating_sub(since) >= reset_us {
            corrected
        } else {
            [clamp_i32(predicted[0]), clamp_i32(predicted[1])]
        }
    }

    /// The filtered position the guard and the fence decide on (mm), once a fix was taken.
    pub fn safety_position_mm(&self) -> Option<[i32; 2]> {
        self.safety_position.map(|(_, p)| p)
    }

    /// The disturbance the observer sees (mm/s²), filtered, at the current velocity.
    pub fn disturbance_mm_s2(&self) -> [i32; 2] {
        self.observer.estimate_mm_s2()
    }

    /// Wind failsafe: the authority left once stopped stayed below the guard's need for
    /// [`ControllerConfig::wind_failsafe_us`] → home along the flown path.
    fn check_wind(&mut self, velocity_mm_s: [i32; 2], now_us: u64) {
        let left = self.plan.accel_max_mm_s2 as i64
            - self.observer.at_rest_norm_mm_s2(velocity_mm_s)
            - self.config.guard_accel_margin_mm_s2 as i64;
        if left >= self.config.wind_authority_min_mm_s2 as i64 {
            self.weak_authority_since_us = None;
            return;
        }
        let since = *self.weak_authority_since_us.get_or_insert(now_us);
        if now_us.saturating_sub(since) >= self.config.wind_failsafe_us as u64 {
            self.return_home(Failsafe::WindReturn);
        }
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
        // Wind feed-forward: the observed push at rest (the air mass's, not the aircraft's own
        // drag) is countered, so a crosswind does not blow the aircraft off its leg by
        // a_wind / velocity gain (10 m in 7 m/s wind, into walls the guard then stops it at).
        let wind = self.observer.at_rest_mm_s2(velocity_mm_s);
        let axis = |d: i32, v: i32, w: i32| {
            clamp_i32(scale_q12(d as i64 - v as i64, self.config.velocity_gain_q12) - w as i64)
        };
        [
            axis(desired[0], velocity_mm_s[0], wind[0]),
            axis(desired[1], velocity_mm_s[1], wind[1]),
        ]
    }

    /// Deceleration a stop along `direction` can count on (mm/s²): a_max less the
    /// disturbance pushing along it (now or once stopped, the larger) and the gust margin,
    /// never below a_max / 8 (the wind failsafe acts long before).
    fn brake_authority_mm_s2(&self, direction: [i32; 2], velocity_mm_s: [i32; 2]) -> i64 {
        let a_max = self.plan.accel_max_mm_s2.max(1) as i64;
        let push = self.observer.push_along_mm_s2(direction, velocity_mm_s) as i64
            + self.config.guard_accel_margin_mm_s2 as i64;
        (a_max - push).max(a_max / 8).max(1)
    }

    /// True when the corridor swept moving at `u` (mm/s) from `position_mm` until stopped
    /// touches a no-fly cell: reach = |u|·t_react + |u|²/(2·a_brake) + one cell, a_brake
    /// from [`Self::brake_authority_mm_s2`], and the corridor is the centre line plus two lines
    /// [`ControllerConfig::guard_clearance_mm`] to either side (every cell each passes through
    /// is checked, [`CkmMap::segment_blocked`]; a cell reaching into the corridor crosses one
    /// of its edges, as the clearance is below a cell).
    fn corridor_blocked(&self, position_mm: [i32; 2], u: [i32; 2], v: [i32; 2]) -> bool {
        let Some((end, offset)) = self.corridor(position_mm, u, v) else {
            return false;
        };
        self.map.segment_blocked(position_mm, end)
            || self.side_line_blocked(position_mm, end, offset, 1)
            || self.side_line_blocked(position_mm, end, offset, -1)
    }

    /// The corridor's centre-line end and its clearance offset (the unit normal (−u_y, u_x)
    /// times the clearance), `None` at rest.
    fn corridor(
        &self,
        position_mm: [i32; 2],
        u: [i32; 2],
        v: [i32; 2],
    ) -> Option<([i32; 2], [i64; 2])> {
        let speed = norm2(u);
        if speed == 0 {
            return None;
        }
        let reaction_ms = self.config.reaction_us as i64 / 1_000;
        let brake = self.brake_authority_mm_s2(u, v);
        let grid = self.map.grid();
        let cell = grid.cell_x_mm().max(grid.cell_y_mm()) as i64;
        // Speeds clamped to ±2^24 mm/s and the reach to 2^31 mm keep every product below 2^56;
        // the reaction in whole milliseconds keeps the first product in 32 bits (one SDIV).
        let reach =
            (div_i64(speed * reaction_ms, 1_000) + div_i64(speed * speed, 2 * brake) + cell)
                .min(i32::MAX as i64);
        let along = |axis: i32, length: i64| div_i64(axis as i64 * length, speed);
        let end = [
            clamp_i32(position_mm[0] as i64 + along(u[0], reach)),
            clamp_i32(position_mm[1] as i64 + along(u[1], reach)),
        ];
        let clearance = self.config.guard_clearance_mm as i64;
        Some((end, [-along(u[1], clearance), along(u[0], clearance)]))
    }

    /// Whether the corridor's side line on `sign`'s side of the motion touches a no-fly cell.
    fn side_line_blocked(
        &self,
        position_mm: [i32; 2],
        end: [i32; 2],
        offset: [i64; 2],
        sign: i64,
    ) -> bool {
        let shifted = |point: [i32; 2]| {
            [
                clamp_i32(point[0] as i64 + sign * offset[0]),
                clamp_i32(point[1] as i64 + sign * offset[1]),
            ]
        };
        self.map.segment_blocked(shifted(position_mm), shifted(end))
    }

    /// Which lines of the corridor swept moving at `u` touch a no-fly cell, as
    /// [`Self::corridor_blocked`] judges it: `None` when clear, else the sidestep that
    /// regains the clearance (zero when the centre line or both sides are blocked). Walks
    /// each line once, for the guard's check and its sidestep candidate together.
    fn corridor_sidestep(
        &self,
        position_mm: [i32; 2],
        u: [i32; 2],
        v: [i32; 2],
    ) -> Option<[i32; 2]> {
        let (end, offset) = self.corridor(position_mm, u, v)?;
        if self.map.segment_blocked(position_mm, end) {
            return Some([0, 0]);
        }
        let sign = match (
            self.side_line_blocked(position_mm, end, offset, 1),
            self.side_line_blocked(position_mm, end, offset, -1),
        ) {
            (false, false) => return None,
            (true, false) => -1,
            (false, true) => 1,
            (true, true) => return Some([0, 0]),
        };
        // Half a_max sideways, away from the building that blocks one side line only: how
        // an aircraft blown off its leg toward a wall regains the clearance to pass it
        // instead of waiting at it.
        let clearance = (self.config.guard_clearance_mm as i64).max(1);
        let half = (self.plan.accel_max_mm_s2.max(1) / 2) as i64;
        Some(offset.map(|o| clamp_i32(div_i64(sign * o * half, clearance))))
    }

    /// Velocity after the reaction time under `command_mm_s2` (mm/s), clamped.
    fn predicted_velocity(&self, velocity_mm_s: [i32; 2], command_mm_s2: [i32; 2]) -> [i32; 2] {
        let reaction_us = self.config.reaction_us as i64;
        let predict = |v: i32, a: i32| {
            (v as i64 + div_i64(a as i64 * reaction_us, 1_000_000))
                .clamp(-(SPEED_CLAMP_MM_S as i64), SPEED_CLAMP_MM_S as i64) as i32
        };
        [
            predict(velocity_mm_s[0], command_mm_s2[0]),
            predict(velocity_mm_s[1], command_mm_s2[1]),
        ]
    }

    /// The safety filter (simplex): `None` when `command_mm_s2` is safe, else the command
    /// that replaces it.
    ///
    /// Safe means the corridor swept from the velocity the command reaches after the reaction
    /// time, until stopped, is clear ([`Self::corridor_blocked`]). An unsafe command is
    /// replaced by the nearest safe one of: the command with its push along the motion
    /// turned into a stop (it keeps the sideways part, so the aircraft slides along the
    /// building instead of stopping at it), that slide with a sidestep away from a building
    /// that blocks one side of the corridor only, the proportional law toward the goal, and
    /// a stop. The stop is safe whenever the current corridor is clear, so a safe command
    /// always exists then; when the current corridor is already blocked the aircraft must
    /// stop now: a velocity hold at full a_max toward a slow retreat from the blocked
    /// direction, so wind cannot creep it in.
    fn no_fly_guard(
        &self,
        position_mm: [i32; 2],
        velocity_mm_s: [i32; 2],
        command_mm_s2: [i32; 2],
        goal_mm: [i32; 2],
    ) -> Option<[i32; 2]> {
        let v = velocity_mm_s.map(|c| c.clamp(-SPEED_CLAMP_MM_S, SPEED_CLAMP_MM_S));
        if self.corridor_blocked(position_mm, v, v) {
            return Some(self.retreat(position_mm, v));
        }
        let predicted = self.predicted_velocity(v, command_mm_s2);
        let side = self.corridor_sidestep(position_mm, predicted, v)?;
        let a_max = self.plan.accel_max_mm_s2.max(1);
        let stop = clamp_norm(self.brake_accel(v), a_max).0;
        let slide = self.slide(command_mm_s2, v, stop);
        let candidates = [
            slide,
            clamp_norm(
                [
                    clamp_i32(slide[0] as i64 + side[0] as i64),
                    clamp_i32(slide[1] as i64 + side[1] as i64),
                ],
                a_max,
            )
            .0,
            clamp_norm(self.fallback_accel(position_mm, v, goal_mm), a_max).0,
            stop,
        ];
        let gap = |c: [i32; 2]| {
            norm2([
                clamp_i32(c[0] as i64 - command_mm_s2[0] as i64),
                clamp_i32(c[1] as i64 - command_mm_s2[1] as i64),
            ])
        };
        // Nearest first, the first safe one wins.
        let mut ranked = candidates.map(|c| (gap(c), c));
        ranked.sort_unstable_by_key(|&(g, _)| g);
        ranked
            .iter()
            .map(|&(_, c)| c)
            .find(|&c| !self.corridor_blocked(position_mm, self.predicted_velocity(v, c), v))
            .or(Some(stop))
    }

    /// `command_mm_s2` with its component along the motion replaced by the stop's: the
    /// sideways part kept, the push toward the blocked direction removed.
    fn slide(&self, command_mm_s2: [i32; 2], velocity_mm_s: [i32; 2], stop: [i32; 2]) -> [i32; 2] {
        let speed = norm2(velocity_mm_s);
        if speed == 0 {
            return stop;
        }
        // Components along the unit motion direction; |a| ≤ 2^31, |v| ≤ 2^24: products < 2^56.
        let along = |a: [i32; 2]| {
            div_i64(
                a[0] as i64 * velocity_mm_s[0] as i64 + a[1] as i64 * velocity_mm_s[1] as i64,
                speed,
            )
        };
        let (command_along, stop_along) = (along(command_mm_s2), along(stop));
        let change = stop_along - command_along;
        let slid = [
            clamp_i32(command_mm_s2[0] as i64 + div_i64(change * velocity_mm_s[0] as i64, speed)),
            clamp_i32(command_mm_s2[1] as i64 + div_i64(change * velocity_mm_s[1] as i64, speed)),
        ];
        clamp_norm(slid, self.plan.accel_max_mm_s2.max(1)).0
    }

    /// Velocity hold toward a slow retreat from the buildings within one cell (the sum of
    /// the directions, of eight, in which a point one cell away is no-fly), or from the motion
    /// when none is that close, with a high gain so it saturates at a_max when moving. A hold
    /// at zero alone let wind drift the aircraft into the wall at a_drift / gain (0.1 m/s in
    /// 7 m/s wind); a retreat from the motion alone turned with the velocity's noise at low
    /// speed and circled into a building's corner.
    fn retreat(&self, position_mm: [i32; 2], velocity_mm_s: [i32; 2]) -> [i32; 2] {
        let grid = self.map.grid();
        let (cx, cy) = (grid.cell_x_mm() as i64, grid.cell_y_mm() as i64);
        let mut toward = [0i64; 2];
        for (dx, dy) in [
            (1, 0),
            (1, 1),
            (0, 1),
            (-1, 1),
            (-1, 0),
            (-1, -1),
            (0, -1),
            (1, -1),
        ] {
            let x = clamp_i32(position_mm[0] as i64 + dx * cx);
            let y = clamp_i32(position_mm[1] as i64 + dy * cy);
            if matches!(self.map.cell_at(x, y), Cell::NoFly) {
                toward[0] += dx;
                toward[1] += dy;
            }
        }
        let away = if toward == [0, 0] {
            velocity_mm_s
        } else {
            [toward[0] as i32, toward[1] as i32]
        };
        let speed = norm2(away).max(1);
        let retreat = away.map(|u| div_i64(-(u as i64) * GUARD_RETREAT_MM_S, speed));
        let hold = [
            clamp_i32((retreat[0] - velocity_mm_s[0] as i64) * GUARD_GAIN_PER_S),
            clamp_i32((retreat[1] - velocity_mm_s[1] as i64) * GUARD_GAIN_PER_S),
        ];
        clamp_norm(hold, self.plan.accel_max_mm_s2.max(1)).0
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

    /// Capture and phase changes at position `p` and velocity `v` (one per tick: bounded
    /// work).
    fn capture_and_advance(&mut self, p: [i32; 2], v: [i32; 2]) {
        let distance = |goal: [i32; 2]| distance_mm(p, goal);
        let radius = self.plan.capture_radius_mm as i64;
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
    }

    /// The current leg's progress watchdog at distance `d` (mm) from its goal: the leg's
    /// deadline set at its start; past it the proportional law, then the skip (or, returning,
    /// the landing); no progress for too long, the proportional law.
    fn watch_progress(&mut self, d: i64, now_us: u64) {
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
                        self.events.raise(Failsafe::WaypointSkipped);
                        self.advance_waypoint();
                        // The skipped waypoint may be unreachable: no rejoin to it.
                        self.leg_start_mm = None;
                    }
                    Phase::Return => self.land(Failsafe::ReturnTimeoutLand),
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
    }

    /// First half of a step: sensors, failsafes, capture, phase and watchdogs. Returns the
    /// command when no actor decision is needed, or the actor's observation otherwise.
    pub fn begin_step(&mut self, sensors: &Sensors) -> StepRequest {
        self.events = FailsafeFlags::NONE;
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
        self.observer.observe(sensors.fix_time_us, v);
        self.check_wind(v, now_us);
        let safe_p = self.filter_position(sensors.fix_time_us, p, v);
        if let Some(energy_mwh) = sensors.battery_mwh {
            self.check_battery(energy_mwh, p);
        }
        self.capture_and_advance(p, v);
        let goal = self.goal_mm();
        // Progress watchdog for the current leg, then the skip (or land) deadline.
        self.watch_progress(distance_mm(p, goal), now_us);
        if matches!(self.phase, Phase::Transit | Phase::Return) {
            self.check_rejoin(now_us);
        }
        let goal = self.goal_mm();
        let request = ActionRequest {
            observation_q12: [0; OBS_LEN],
            position_mm: p,
            safety_position_mm: safe_p,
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
    fn return_home(&mut self, event: Failsafe) {
        if self.phase == Phase::Transit {
            self.phase = Phase::Return;
            self.retrace = self.target.checked_sub(1);
            self.events.raise(event);
            self.start_leg();
            self.leg_start_mm = None;
        }
    }

    /// Lands where it is (terminal), unless already stopped at the depot.
    fn land(&mut self, event: Failsafe) {
        if !matches!(self.phase, Phase::Done | Phase::Land) {
            self.phase = Phase::Land;
            self.events.raise(event);
        }
    }

    /// Low-battery return and landing. The flight home is costed at ξ_max / 2 from here.
    fn check_battery(&mut self, energy_mwh: u32, position_mm: [i32; 2]) {
        if energy_mwh < self.config.battery_land_mwh {
            self.land(Failsafe::LowBatteryLand);
            return;
        }
        let home_mm = distance_mm(position_mm, self.plan.depot_mm);
        // Energy per mm home, precomputed (Q16 mWh/mm): no 64-bit division per tick; the
        // product saturates only far outside the bounds.
        let needed_mwh = (home_mm.saturating_mul(self.home_energy_q16_mwh_per_mm) >> 16)
            + self.config.battery_reserve_mwh as i64;
        if (energy_mwh as i64) < needed_mwh {
            self.return_home(Failsafe::LowBatteryReturn);
        }
    }

    /// GNSS consistency: a fix farther from the last accepted fix's prediction than the
    /// dynamics allow is rejected (`None`), until rejections last
    /// [`ControllerConfig::gnss_reset_us`], when the new fix is taken as the truth.
    fn gate(&mut self, fix: Fix, fix_time_us: u64, now_us: u64) -> Option<Fix> {
        // Before its first fix the aircraft stands on its depot, at rest: that is the first
        // reference (a pre-arm consistency check). A first fix 38 m off by multipath, beside
        // the building next to a depot, taken for the reference kept the guard and the fence
        // acting on a position 35 m from the aircraft while the wind blew it into the wall.
        // A controller started elsewhere accepts its fixes after `gnss_reset_us`.
        let depot = Fix {
            position_mm: self.plan.depot_mm,
            velocity_mm_s: [0, 0],
        };
        let (last_time_us, last) = self.last_fix.unwrap_or((fix_time_us, depot));
        let dt_ms = (fix_time_us.saturating_sub(last_time_us) / 1_000)
            .min(GNSS_GATE_HORIZON_MS as u64) as i64;
        // |p| ≤ 1e9 mm, |v| ≤ 2e5 mm/s, dt ≤ 1e4 ms, a ≤ 1.3e5 mm/s²: all below 2^44.
        let predicted = |p: i32, v: i32| p as i64 + div_i64(v as i64 * dt_ms, 1_000);
        let error = [
            clamp_i32(
                fix.position_mm[0] as i64 - predicted(last.position_mm[0], last.velocity_mm_s[0]),
            ),
            clamp_i32(
                fix.position_mm[1] as i64 - predicted(last.position_mm[1], last.velocity_mm_s[1]),
            ),
        ];
        let accel = self.plan.accel_max_mm_s2 as i64 + self.config.gnss_gate_accel_mm_s2 as i64;
        let allowed = self.config.gnss_gate_mm as i64 + div_i64(accel * dt_ms * dt_ms, 2_000_000);
        // A first fix inside a building is impossible too, however near the depot (a
        // multipath fix 23 m into the building beside one sent the guard's retreat toward
        // its wall).
        let first_inside_building = self.last_fix.is_none()
            && matches!(
                self.map.cell_at(fix.position_mm[0], fix.position_mm[1]),
                Cell::NoFly
            );
        if first_inside_building || norm2(error) > allowed {
            let since = *self.rejected_since_us.get_or_insert(now_us);
            if now_us.saturating_sub(since) < self.config.gnss_reset_us as u64 {
                self.events.raise(Failsafe::GnssRejected);
                return None;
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
        // The guard and the fence decide on the filtered position.
        let safe_p = request.safety_position_mm;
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
        // The guard judges the command as the aircraft will get it: clamped to a_max (a raw
        // proportional command can be many times a_max and its prediction would overshoot).
        let raw = clamp_norm(raw, self.plan.accel_max_mm_s2.max(1)).0;
        // Last line of defence: whatever the law, never fly into a no-fly cell.
        // Two hypotheses of where the aircraft is when they disagree by more than the
        // corridor's clearance: the filtered position (right through multipath on the fix) and
        // the fix (right after a multipath episode the filter restarted on). The command must
        // be safe from both, so the second check judges what the first let through.
        let gap_mm = distance_mm(p, safe_p);
        let disagree = gap_mm > self.config.guard_clearance_mm as i64;
        // In every phase: the position hold at a depot beside a building swung into its
        // corner, and a failsafe landing drifts with the wind.
        let guard = {
            let first = self.no_fly_guard(safe_p, v, raw, goal);
            let second = if disagree {
                self.no_fly_guard(p, v, first.unwrap_or(raw), goal)
            } else {
                None
            };
            second.or(first)
        };
        let raw = guard.unwrap_or(raw);
        // The fence's stops, like the guard's, are sized for the authority the wind leaves.
        let margin = self.config.guard_accel_margin_mm_s2;
        let loss = self.observer.axis_loss_mm_s2(v);
        let fence = Fence {
            authority_loss_mm_s2: loss.map(|l| l.saturating_add(margin)),
            ..self.fence
        };
        let limit = |command: [i32; 2], position: [i32; 2]| {
            apply_limits(
                command,
                position,
                v,
                &fence,
                self.plan.speed_max_mm_s,
                self.plan.accel_max_mm_s2,
                self.plan.control_period_us,
            )
        };
        let (mut accel, mut limits) = limit(raw, safe_p);
        if disagree {
            let (again, more) = limit(accel, p);
            accel = again;
            limits.0 |= more.0;
        }
        // The fence's push answers to the guard too: on a position 16 m off after a dropout
        // (outside the fence) it drove the aircraft at full thrust into the building beside
        // it. A stop is safe from the buildings whenever the current corridor is clear.
        let mut guarded = guard.is_some();
        if accel != raw {
            let unsafe_from = |position: [i32; 2]| {
                self.corridor_blocked(position, self.predicted_velocity(v, accel), v)
            };
            if unsafe_from(safe_p) || (disagree && unsafe_from(p)) {
                // A stop that holds against the wind: a plain brake left the aircraft to
                // drift downwind across the fence it was stopped at.
                let brake = self.brake_accel(v);
                let wind = self.observer.at_rest_mm_s2(v);
                accel = clamp_norm(
                    [
                        clamp_i32(brake[0] as i64 - wind[0] as i64),
                        clamp_i32(brake[1] as i64 - wind[1] as i64),
                    ],
                    self.plan.accel_max_mm_s2.max(1),
                )
                .0;
                guarded = true;
            }
        }
        if guarded {
            limits.0 |= LimitFlags::NO_FLY;
        }
        Command {
            accel_mm_s2: accel,
            mode,
            phase: self.phase,
            target: self.target,
            limits,
            failsafe: self.events,
            skipped: self.skipped,
        }
    }

    /// Safe hold: brake on the last good velocity, propagated with the commands sent since.
    /// A hold that lasts abandons the waypoints, then lands.
    fn hold(&mut self, now_us: u64, period_us: u32) -> Command {
        let since = *self.hold_since_us.get_or_insert(now_us);
        let held_us = now_us.saturating_sub(since);
        if held_us >= self.config.hold_land_us as u64 {
            self.land(Failsafe::HoldLand);
        } else if held_us >= self.config.hold_return_us as u64 {
            self.return_home(Failsafe::HoldReturn);
        }
        // Brake on the dead-reckoned velocity and counter the observed wind, so the hold
        // stays put instead of drifting downwind (2.4 m/s toward the fence in a 2 s dropout
        // in 7 m/s of wind before); the estimate propagates with both. The wind estimate
        // ages: its weight falls to zero over `hold_return_us`, so an estimate off by
        // 0.3 m/s² does not integrate into a long drift.
        let remaining_us = (self.config.hold_return_us as u64).saturating_sub(held_us) as i64;
        let weight_q12 = div_i64(
            remaining_us * Q12_ONE as i64,
            (self.config.hold_return_us as i64).max(1),
        );
        let disturbance = self
            .observer
            .at_velocity_mm_s2(self.velocity_estimate_mm_s)
            .map(|d| clamp_i32(d as i64 * weight_q12 / Q12_ONE as i64));
        let brake = self.brake_accel(self.velocity_estimate_mm_s);
        let (accel, clamped) = clamp_norm(
            [
                clamp_i32(brake[0] as i64 - disturbance[0] as i64),
                clamp_i32(brake[1] as i64 - disturbance[1] as i64),
            ],
            self.plan.accel_max_mm_s2,
        );
        for ((v, a), d) in self
            .velocity_estimate_mm_s
            .iter_mut()
            .zip(accel)
            .zip(disturbance)
        {
            let total = a as i64 + d as i64;
            *v = clamp_i32(*v as i64 + div_i64(total * period_us as i64, 1_000_000));
        }
        // Time spent holding is not a lack of progress, nor time lost on the leg; the actor
        // decides afresh after it.
        self.best_distance_time_us = now_us;
        self.leg_deadline_us = self.leg_deadline_us.saturating_add(period_us as u64);
        self.held_action_q15 = None;
        self.observer.sent(accel);
        Command {
            accel_mm_s2: accel,
            mode: Mode::Hold,
            phase: self.phase,
            target: self.target,
            limits: LimitFlags(if clamped { LimitFlags::ACCEL } else { 0 }),
            failsafe: self.events,
            skipped: self.skipped,
        }
    }
}
