//! The control-rate state machine.

use ckmfly_shared::fixed::{Q12_ONE, clamp_i32, div_i64, norm2};
use ckmfly_shared::observation::{self, OBS_LEN, ObservationInputs};
use ckmfly_shared::schema::UavPlan;

use super::limits::{Fence, LimitFlags, apply_limits, clamp_norm};
use super::sensors::Sensors;
use crate::ckm::{Cell, CkmMap};

/// Points checked along the velocity by the no-fly guard.
const NO_FLY_SAMPLES: i64 = 8;
use crate::mlp::QuantisedActor;
use crate::package::FlightPackage;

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
}

fn scale_q12(value: i64, gain_q12: i32) -> i64 {
    value * gain_q12 as i64 / Q12_ONE as i64
}

impl<'a> Controller<'a> {
    /// Controller for UAV `uav` of the package, or `None` when the package has no such UAV.
    pub fn new(package: &FlightPackage<'a>, uav: usize, config: ControllerConfig) -> Option<Self> {
        let plan = *package.payload.mission.uavs.get(uav)?;
        let grid = package.payload.ckm.grid;
        let phase = if plan.waypoint_count() == 0 {
            Phase::Return
        } else {
            Phase::Transit
        };
        Some(Controller {
            plan,
            map: CkmMap::new(package.payload.ckm),
            actor: package.payload.actor.clone().map(QuantisedActor::new),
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
        })
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Waypoints captured so far.
    pub fn captured(&self) -> u16 {
        self.target
    }

    /// True when the package carries an actor.
    pub fn has_actor(&self) -> bool {
        self.actor.is_some()
    }

    fn goal_mm(&self) -> [i32; 2] {
        match self.phase {
            Phase::Transit => self
                .plan
                .waypoint_mm(self.target as usize)
                .unwrap_or(self.plan.depot_mm),
            _ => self.plan.depot_mm,
        }
    }

    fn start_leg(&mut self) {
        self.leg_started = false;
        self.leg_fallback = false;
        self.held_action_q15 = None;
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
        let arrival_speed = (2 * self.plan.accel_max_mm_s2.max(0) as i64 * distance).isqrt();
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
    /// along the velocity the command would reach after the reaction time (v + a·t_react), so
    /// a command that turns toward a building is caught before it acts; reach =
    /// |u|·t_react + |u|²/(2·a_max) + one cell, sampled at [`NO_FLY_SAMPLES`] points.
    /// The brake is a velocity hold at zero (it also cancels wind drift), at full a_max.
    fn no_fly_guard(
        &self,
        position_mm: [i32; 2],
        velocity_mm_s: [i32; 2],
        command_mm_s2: [i32; 2],
    ) -> Option<[i32; 2]> {
        let reaction_us = self.config.reaction_us as i64;
        let predicted = [
            clamp_i32(
                velocity_mm_s[0] as i64 + div_i64(command_mm_s2[0] as i64 * reaction_us, 1_000_000),
            ),
            clamp_i32(
                velocity_mm_s[1] as i64 + div_i64(command_mm_s2[1] as i64 * reaction_us, 1_000_000),
            ),
        ];
        let speed = norm2(predicted);
        if speed == 0 {
            return None;
        }
        let a_max = self.plan.accel_max_mm_s2.max(1);
        let grid = self.map.grid();
        let cell = grid.cell_x_mm().max(grid.cell_y_mm()) as i64;
        let reach = div_i64(speed * reaction_us, 1_000_000)
            + div_i64(speed * speed, 2 * a_max as i64)
            + cell;
        let blocked = (1..=NO_FLY_SAMPLES).any(|k| {
            let along = div_i64(reach * k, NO_FLY_SAMPLES);
            let x = position_mm[0] as i64 + div_i64(predicted[0] as i64 * along, speed);
            let y = position_mm[1] as i64 + div_i64(predicted[1] as i64 * along, speed);
            self.map.cell_at(clamp_i32(x), clamp_i32(y)) == Cell::NoFly
        });
        // Velocity hold with a high gain, so it saturates at a_max when moving.
        let hold = velocity_mm_s.map(|v| clamp_i32(-(v as i64) * 8));
        blocked.then(|| clamp_norm(hold, a_max).0)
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
    ) -> Option<Self> {
        let mut controller = Self::new(package, uav, config)?;
        controller.actor = None;
        controller.external_actor = true;
        Some(controller)
    }

    /// First half of a step: sensors, capture, phase and watchdogs. Returns the command when no
    /// actor decision is needed, or the actor's observation otherwise.
    pub fn begin_step(&mut self, sensors: &Sensors) -> StepRequest {
        let period_us = self.plan.control_period_us;
        let Some(fix) = sensors.validated(self.config.sensor_timeout_us) else {
            return StepRequest::Ready(self.hold(sensors.now_us, period_us));
        };
        let (p, v) = (fix.position_mm, fix.velocity_mm_s);
        self.velocity_estimate_mm_s = v;
        let distance = |goal: [i32; 2]| {
            norm2([
                clamp_i32(goal[0] as i64 - p[0] as i64),
                clamp_i32(goal[1] as i64 - p[1] as i64),
            ])
        };
        let radius = self.plan.capture_radius_mm as i64;
        // Capture and phase changes (one per tick: bounded work).
        match self.phase {
            Phase::Transit if distance(self.goal_mm()) <= radius => {
                self.target = self.target.saturating_add(1);
                if self.target as usize >= self.plan.waypoint_count() {
                    self.phase = Phase::Return;
                }
                self.start_leg();
            }
            Phase::Return if distance(self.plan.depot_mm) <= radius => self.phase = Phase::Braking,
            Phase::Braking if norm2(v) <= self.config.stop_speed_mm_s as i64 => {
                self.phase = Phase::Done
            }
            _ => {}
        }
        let goal = self.goal_mm();
        // Progress watchdog for the current leg.
        let d = distance(goal);
        if !self.leg_started {
            self.leg_started = true;
            self.best_distance_mm = d;
            self.best_distance_time_us = sensors.now_us;
            let straight_us =
                div_i64(2 * d * 1_000_000, self.plan.speed_max_mm_s.max(1) as i64).max(0) as u64;
            self.leg_deadline_us = sensors
                .now_us
                .saturating_add(straight_us)
                .saturating_add(self.config.leg_slack_us as u64);
        } else if sensors.now_us > self.leg_deadline_us {
            self.leg_fallback = true;
        } else if d + (self.config.progress_min_mm as i64) <= self.best_distance_mm {
            self.best_distance_mm = d;
            self.best_distance_time_us = sensors.now_us;
        } else if sensors.now_us.saturating_sub(self.best_distance_time_us)
            > self.config.progress_timeout_us as u64
        {
            self.leg_fallback = true;
        }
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
                return StepRequest::Ready(self.command(&request, Some(held)));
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
        self.command(request, action_q15)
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
        };
        // Last line of defence: whatever the law, never fly into a no-fly cell.
        let guard = match self.phase {
            Phase::Transit | Phase::Return => self.no_fly_guard(p, v, raw),
            Phase::Braking | Phase::Done => None,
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
        }
    }

    /// Safe hold: brake on the last good velocity, propagated with the commands sent since.
    fn hold(&mut self, now_us: u64, period_us: u32) -> Command {
        let (accel, clamped) = clamp_norm(
            self.brake_accel(self.velocity_estimate_mm_s),
            self.plan.accel_max_mm_s2,
        );
        for (v, a) in self.velocity_estimate_mm_s.iter_mut().zip(accel) {
            *v = clamp_i32(*v as i64 + div_i64(a as i64 * period_us as i64, 1_000_000));
        }
        // Time spent holding is not a lack of progress; the actor decides afresh after it.
        self.best_distance_time_us = now_us;
        self.held_action_q15 = None;
        Command {
            accel_mm_s2: accel,
            mode: Mode::Hold,
            phase: self.phase,
            target: self.target,
            limits: LimitFlags(if clamped { LimitFlags::ACCEL } else { 0 }),
        }
    }
}
