//! Runtime assurance: how much braking authority the wind leaves, measured in flight.
//!
//! The no-fly guard and the geofence size their stops for the deceleration the aircraft can
//! actually make. Drag toward a strong wind takes part of a_max, and more as the aircraft
//! slows (drag pulls toward the air mass), so a stop planned for the full a_max overshoots:
//! in 7 m/s of tailwind the fence brake of a 3 m/s² aircraft overran its 3 m margin. The
//! observer compares the acceleration the GNSS velocity shows with the command sent a few
//! ticks before (the actuators' latency) and the nominal drag of the current velocity, and
//! low-pass filters what is left: the disturbance the aircraft meets once stopped.

use ckmfly_shared::fixed::{Q12_ONE, clamp_i32, div_i64, norm2};

/// Commands remembered for the observer's delay (ticks); [`ObserverSettings::delay_ticks`] is
/// at most this minus one.
pub const COMMAND_HISTORY: usize = 8;

/// Fix gaps longer than this restart the observer instead of differencing across them (µs).
const MAX_FIX_GAP_US: u64 = 500_000;

/// Largest acceleration the observer carries (mm/s²): 1,000 m/s², far beyond any aircraft, so
/// the clamp only bounds the arithmetic.
const ACCEL_CLAMP_MM_S2: i64 = 1_000_000;

/// How the observer filters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObserverSettings {
    /// Time constant of the low-pass filter (µs).
    pub time_constant_us: u32,
    /// Ticks between a command and its effect on the measured velocity (latency plus lag).
    pub delay_ticks: u8,
    /// Nominal linear drag of the airframe (1/s, Q12): the drag of the current velocity is
    /// added back to estimate the disturbance at rest.
    pub drag_per_s_q12: i32,
}

/// Disturbance observer on commanded against measured acceleration.
#[derive(Debug, Clone)]
pub struct DisturbanceObserver {
    settings: ObserverSettings,
    /// Filtered disturbance at rest, the air mass's push (mm/s²): the filter's state. The
    /// aircraft's own drag is modelled, so the estimate does not lag behind it while the
    /// aircraft speeds up or slows down (a low-pass of the whole disturbance did, by
    /// 0.36 m/s² accelerating at 3 m/s², read as wind).
    rest_mm_s2: [i32; 2],
    /// The disturbance at the last fix's velocity: `rest_mm_s2` less its nominal drag (mm/s²).
    estimate_mm_s2: [i32; 2],
    /// Last fix used: time (µs) and velocity (mm/s).
    last_fix: Option<(u64, [i32; 2])>,
    /// Commands sent, newest at `head` (mm/s²).
    sent_mm_s2: [[i32; 2]; COMMAND_HISTORY],
    head: usize,
}

impl DisturbanceObserver {
    /// An observer that has seen nothing (estimate zero).
    pub fn new(settings: ObserverSettings) -> Self {
        DisturbanceObserver {
            settings,
            rest_mm_s2: [0, 0],
            estimate_mm_s2: [0, 0],
            last_fix: None,
            sent_mm_s2: [[0, 0]; COMMAND_HISTORY],
            head: 0,
        }
    }

    /// Records the command sent this tick.
    pub fn sent(&mut self, accel_mm_s2: [i32; 2]) {
        self.head = (self.head + 1) % COMMAND_HISTORY;
        if let Some(slot) = self.sent_mm_s2.get_mut(self.head) {
            *slot = accel_mm_s2;
        }
    }

    /// Folds in a fix's velocity (mm/s) taken at `fix_time_us`. A fix seen before adds
    /// nothing; a gap beyond 0.5 s restarts the differencing.
    pub fn observe(&mut self, fix_time_us: u64, velocity_mm_s: [i32; 2]) {
        if let Some((dt_us, last_velocity)) = self.fold(fix_time_us, velocity_mm_s) {
            self.update(dt_us, last_velocity, velocity_mm_s);
        }
        let drag = self.drag_mm_s2(self.last_fix.map_or([0, 0], |(_, v)| v));
        for axis in 0..2 {
            if let (Some(e), Some(r), Some(d)) = (
                self.estimate_mm_s2.get_mut(axis),
                self.rest_mm_s2.get(axis),
                drag.get(axis),
            ) {
                *e = clamp_i32(*r as i64 - *d as i64);
            }
        }
    }

    /// Nominal drag of `velocity_mm_s` (mm/s², along the velocity).
    fn drag_mm_s2(&self, velocity_mm_s: [i32; 2]) -> [i32; 2] {
        velocity_mm_s
            .map(|v| clamp_i32(v as i64 * self.settings.drag_per_s_q12 as i64 / Q12_ONE as i64))
    }

    /// Records the fix; returns the interval since the previous one (µs) and its velocity
    /// when the two can be differenced (not for a first fix, a repeated fix or a gap beyond
    /// 0.5 s). Until measured the air is still: the estimate is the drag alone.
    fn fold(&mut self, fix_time_us: u64, velocity_mm_s: [i32; 2]) -> Option<(u64, [i32; 2])> {
        let (last_time_us, last_velocity) = self.last_fix.replace((fix_time_us, velocity_mm_s))?;
        let dt_us = fix_time_us.saturating_sub(last_time_us);
        if dt_us == 0 {
            // The same fix again (fix latency): keep the older time so the next difference
            // spans the real interval.
            self.last_fix = Some((last_time_us, last_velocity));
            return None;
        }
        (dt_us <= MAX_FIX_GAP_US).then_some((dt_us, last_velocity))
    }

    /// One filter step on the acceleration measured over `dt_us` since `last_velocity`.
    fn update(&mut self, dt_us: u64, last_velocity: [i32; 2], velocity_mm_s: [i32; 2]) {
        let dt = dt_us as i64;
        let delay = (self.settings.delay_ticks as usize).min(COMMAND_HISTORY - 1);
        let applied = self
            .sent_mm_s2
            .get((self.head + COMMAND_HISTORY - delay) % COMMAND_HISTORY)
            .copied()
            .unwrap_or([0, 0]);
        let drag = self.drag_mm_s2(velocity_mm_s);
        let tau = (self.settings.time_constant_us as i64).max(dt);
        for axis in 0..2 {
            let (Some(v), Some(v0), Some(a), Some(f), Some(r)) = (
                velocity_mm_s.get(axis),
                last_velocity.get(axis),
                applied.get(axis),
                drag.get(axis),
                self.rest_mm_s2.get_mut(axis),
            ) else {
                continue;
            };
            // |Δv| < 2^25 mm/s, dt ≤ 5·10^5 µs: every product below 2^50.
            let measured = div_i64((*v as i64 - *v0 as i64) * 1_000_000, dt)
                .clamp(-ACCEL_CLAMP_MM_S2, ACCEL_CLAMP_MM_S2);
            // Measured = command + push at rest − own drag.
            let innovation = (measured - *a as i64 - *r as i64 + *f as i64)
                .clamp(-4 * ACCEL_CLAMP_MM_S2, 4 * ACCEL_CLAMP_MM_S2);
            let updated = *r as i64 + div_i64(innovation * dt, tau);
            *r = updated.clamp(-ACCEL_CLAMP_MM_S2, ACCEL_CLAMP_MM_S2) as i32;
        }
    }

    /// Filtered disturbance at the current velocity (mm/s²).
    pub fn estimate_mm_s2(&self) -> [i32; 2] {
        self.estimate_mm_s2
    }

    /// The disturbance once stopped: the estimate plus the nominal drag of `velocity_mm_s`
    /// (drag pulls toward the air mass, so it grows as a tailwind stop slows down).
    pub fn at_rest_mm_s2(&self, velocity_mm_s: [i32; 2]) -> [i32; 2] {
        let drag = |v: i32| v as i64 * self.settings.drag_per_s_q12 as i64 / Q12_ONE as i64;
        [
            clamp_i32(self.estimate_mm_s2[0] as i64 + drag(velocity_mm_s[0])),
            clamp_i32(self.estimate_mm_s2[1] as i64 + drag(velocity_mm_s[1])),
        ]
    }

    /// Per axis, the larger of the two disturbances' magnitudes, now and at rest (mm/s²): what
    /// a stop along that axis must leave aside, whichever way it brakes.
    pub fn axis_loss_mm_s2(&self, velocity_mm_s: [i32; 2]) -> [i32; 2] {
        let rest = self.at_rest_mm_s2(velocity_mm_s);
        [
            self.estimate_mm_s2[0]
                .saturating_abs()
                .max(rest[0].saturating_abs()),
            self.estimate_mm_s2[1]
                .saturating_abs()
                .max(rest[1].saturating_abs()),
        ]
    }

    /// The part of the disturbance pushing along the motion `direction` (mm/s², ≥ 0), now or
    /// at rest, whichever is larger: what a stop along it must leave aside.
    pub fn push_along_mm_s2(&self, direction: [i32; 2], velocity_mm_s: [i32; 2]) -> i32 {
        // Both factors clamped (2^24, 2^20): the dot product stays below 2^46.
        let direction = direction.map(|u| u.clamp(-(1 << 24), 1 << 24));
        let length = norm2(direction);
        if length == 0 {
            return 0;
        }
        let bounded = |d: i32| (d as i64).clamp(-ACCEL_CLAMP_MM_S2, ACCEL_CLAMP_MM_S2);
        let along = |d: [i32; 2]| {
            div_i64(
                bounded(d[0]) * direction[0] as i64 + bounded(d[1]) * direction[1] as i64,
                length,
            )
        };
        let push = along(self.estimate_mm_s2).max(along(self.at_rest_mm_s2(velocity_mm_s)));
        clamp_i32(push.max(0))
    }

    /// The disturbance at velocity `velocity_mm_s` (mm/s²): the one at rest, from the last
    /// fix, less the nominal drag of that velocity. Dead reckoning through a GNSS dropout
    /// uses it, so a hold in wind counters the wind instead of drifting with it.
    pub fn at_velocity_mm_s2(&self, velocity_mm_s: [i32; 2]) -> [i32; 2] {
        let last = self.last_fix.map_or([0, 0], |(_, v)| v);
        let rest = self.at_rest_mm_s2(last);
        let drag = |v: i32| v as i64 * self.settings.drag_per_s_q12 as i64 / Q12_ONE as i64;
        [
            clamp_i32(rest[0] as i64 - drag(velocity_mm_s[0])),
            clamp_i32(rest[1] as i64 - drag(velocity_mm_s[1])),
        ]
    }

    /// Magnitude of the disturbance at rest (mm/s²): what holding position costs.
    pub fn at_rest_norm_mm_s2(&self, velocity_mm_s: [i32; 2]) -> i64 {
        norm2(self.at_rest_mm_s2(velocity_mm_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SETTINGS: ObserverSettings = ObserverSettings {
        time_constant_us: 1_000_000,
        delay_ticks: 0,
        drag_per_s_q12: 492,
    };

    /// A point mass with linear drag toward a steady wind, commanded `command` each tick.
    fn fly(observer: &mut DisturbanceObserver, wind_mm_s: [f64; 2], command: [i32; 2], s: f64) {
        let mut v = [0.0f64; 2];
        let dt = 0.05;
        for tick in 0..(s / dt) as u64 {
            observer.sent(command);
            for axis in 0..2 {
                let drag = 0.12 * (wind_mm_s[axis] - v[axis]);
                v[axis] += (command[axis] as f64 + drag) * dt;
            }
            observer.observe(tick * 50_000, v.map(|x| x.round() as i32));
        }
    }

    #[test]
    fn finds_the_wind_at_rest_under_a_steady_command() {
        let mut observer = DisturbanceObserver::new(SETTINGS);
        // 8 m/s wind along x while commanding 0.5 m/s² along y.
        fly(&mut observer, [8_000.0, 0.0], [0, 500], 20.0);
        let v_y = observer.last_fix.map(|(_, v)| v).unwrap_or_default();
        let rest = observer.at_rest_mm_s2(v_y);
        // 0.12 /s · 8 m/s = 960 mm/s² along x once stopped, none along y.
        assert!((rest[0] - 960).abs() < 60, "{rest:?}");
        assert!(rest[1].abs() < 60, "{rest:?}");
    }

    #[test]
    fn full_thrust_from_rest_and_a_brake_read_as_no_wind() {
        // Still air; the actuators answer 4 ticks late, as the observer assumes. A filter of
        // the whole disturbance lagged the growing drag (0.36 m/s² at 3 m/s²), read as wind.
        let mut observer = DisturbanceObserver::new(ObserverSettings {
            delay_ticks: 4,
            ..SETTINGS
        });
        let (mut v, dt, latency) = (0.0f64, 0.05, 4usize);
        let mut commands = [0i32; 64];
        for (tick, slot) in commands.iter_mut().enumerate() {
            // Full a_max from rest, then a brake: two 3 m/s² steps.
            *slot = if tick < 30 { -3_000 } else { 3_000 };
        }
        for tick in 0..commands.len() {
            observer.sent([commands[tick], 0]);
            let applied = tick.checked_sub(latency).map_or(0, |t| commands[t]) as f64;
            v += (applied - 0.12 * v) * dt;
            observer.observe(tick as u64 * 50_000, [v.round() as i32, 0]);
            let estimate = observer.estimate_mm_s2()[0] + (0.12 * v) as i32;
            // The drag of the velocity is what the still air adds: the wind part stays 0.
            assert!(
                estimate.abs() < 100,
                "tick {tick}: {estimate} mm/s² of phantom wind"
            );
        }
    }

    #[test]
    fn the_push_counts_only_the_component_along_the_motion() {
        let mut observer = DisturbanceObserver::new(SETTINGS);
        fly(&mut observer, [8_000.0, 0.0], [0, 0], 30.0);
        let v = observer.last_fix.map(|(_, v)| v).unwrap_or_default();
        assert!(observer.push_along_mm_s2([1, 0], v) > 800);
        // Flying upwind the wind helps the stop.
        assert_eq!(observer.push_along_mm_s2([-1, 0], v), 0);
    }

    #[test]
    fn total_for_any_input() {
        let mut observer = DisturbanceObserver::new(ObserverSettings {
            time_constant_us: 1,
            delay_ticks: u8::MAX,
            drag_per_s_q12: i32::MAX,
        });
        for (k, v) in [[i32::MAX, i32::MIN], [i32::MIN, i32::MAX], [0, 0]]
            .into_iter()
            .enumerate()
        {
            observer.sent([i32::MIN, i32::MAX]);
            observer.observe(k as u64, v);
            let _ = observer.push_along_mm_s2([i32::MIN, i32::MIN], v);
            let _ = observer.axis_loss_mm_s2(v);
            let _ = observer.at_rest_norm_mm_s2(v);
        }
    }
}
