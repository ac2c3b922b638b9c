//! Second-order point mass: actuator lag on the commanded acceleration, a thrust/tilt limit on
//! what the actuators achieve, linear drag toward the air mass, and a battery drained by a
//! simple multirotor power model. State in metres and seconds (f64).

use glam::DVec2;

/// Vehicle parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlantParams {
    /// First-order lag of achieved on commanded acceleration (s).
    pub actuator_tau_s: f64,
    /// Linear drag coefficient toward the wind velocity (1/s).
    pub drag_per_s: f64,
    /// Largest tilt (deg): the actuators achieve at most g·tan(tilt) horizontally.
    #[serde(default = "default_tilt_deg")]
    pub max_tilt_deg: f64,
    /// Power in hover (W).
    #[serde(default = "default_hover_w")]
    pub hover_power_w: f64,
    /// Extra power per (m/s)² of airspeed (W·s²/m²).
    #[serde(default = "default_airspeed_w")]
    pub airspeed_power_w_s2_m2: f64,
    /// Extra power per m/s² of achieved acceleration (W·s²/m).
    #[serde(default = "default_accel_w")]
    pub accel_power_w_s2_m: f64,
    /// Battery capacity (Wh).
    #[serde(default = "default_capacity_wh")]
    pub battery_capacity_wh: f64,
    /// Charge at take-off, fraction of the capacity.
    #[serde(default = "default_initial_fraction")]
    pub battery_initial_fraction: f64,
}

fn default_tilt_deg() -> f64 {
    35.0
}
fn default_hover_w() -> f64 {
    180.0
}
fn default_airspeed_w() -> f64 {
    0.9
}
fn default_accel_w() -> f64 {
    15.0
}
fn default_capacity_wh() -> f64 {
    150.0
}
fn default_initial_fraction() -> f64 {
    1.0
}

/// Standard gravity (m/s²).
pub const GRAVITY_M_S2: f64 = 9.806_65;

impl PlantParams {
    /// The farthest the aircraft flies in still air on `usable_wh` at a steady speed of at
    /// most `speed_max_m_s` (m): range = E·v / P(v) with P(v) = hover + k·v², best at
    /// v* = √(hover / k) (or the speed limit below it). An upper bound on any flight: turns,
    /// captures and wind only cost more.
    pub fn still_air_range_m(&self, usable_wh: f64, speed_max_m_s: f64) -> f64 {
        let k = self.airspeed_power_w_s2_m2;
        let best = if k > 0.0 {
            (self.hover_power_w / k).sqrt()
        } else {
            f64::INFINITY
        };
        let v = best.min(speed_max_m_s).max(0.0);
        let power_w = self.hover_power_w + k * v * v;
        if power_w <= 0.0 {
            return f64::INFINITY;
        }
        usable_wh.max(0.0) * 3600.0 * v / power_w
    }
}

impl Default for PlantParams {
    fn default() -> Self {
        PlantParams {
            actuator_tau_s: 0.08,
            drag_per_s: 0.12,
            max_tilt_deg: default_tilt_deg(),
            hover_power_w: default_hover_w(),
            airspeed_power_w_s2_m2: default_airspeed_w(),
            accel_power_w_s2_m: default_accel_w(),
            battery_capacity_wh: default_capacity_wh(),
            battery_initial_fraction: default_initial_fraction(),
        }
    }
}

/// Vehicle state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    /// Position (m).
    pub position_m: DVec2,
    /// Velocity (m/s).
    pub velocity_m_s: DVec2,
    /// Achieved acceleration from the actuators (m/s²).
    pub accel_m_s2: DVec2,
    /// Parameters.
    pub params: PlantParams,
    /// Energy drawn since take-off (Wh).
    pub energy_used_wh: f64,
}

impl Plant {
    /// At rest at `position_m`.
    pub fn at_rest(position_m: DVec2, params: PlantParams) -> Self {
        Plant {
            position_m,
            velocity_m_s: DVec2::ZERO,
            accel_m_s2: DVec2::ZERO,
            params,
            energy_used_wh: 0.0,
        }
    }

    /// Energy left in the battery (Wh), never below zero.
    pub fn battery_wh(&self) -> f64 {
        (self.params.battery_capacity_wh * self.params.battery_initial_fraction
            - self.energy_used_wh)
            .max(0.0)
    }

    /// Advances `dt_s` with commanded acceleration `command_m_s2` and wind `wind_m_s`
    /// (semi-implicit Euler; dt ≪ τ). Returns the total acceleration applied (m/s²).
    pub fn step(&mut self, command_m_s2: DVec2, wind_m_s: DVec2, dt_s: f64) -> DVec2 {
        let lag = (dt_s / self.params.actuator_tau_s.max(dt_s)).min(1.0);
        self.accel_m_s2 += (command_m_s2 - self.accel_m_s2) * lag;
        let thrust_limit =
            GRAVITY_M_S2 * self.params.max_tilt_deg.clamp(0.0, 89.0).to_radians().tan();
        self.accel_m_s2 = self.accel_m_s2.clamp_length_max(thrust_limit);
        let airspeed = (self.velocity_m_s - wind_m_s).length();
        let power_w = self.params.hover_power_w
            + self.params.airspeed_power_w_s2_m2 * airspeed * airspeed
            + self.params.accel_power_w_s2_m * self.accel_m_s2.length();
        self.energy_used_wh += power_w * dt_s / 3600.0;
        let total = self.accel_m_s2 + (wind_m_s - self.velocity_m_s) * self.params.drag_per_s;
        self.velocity_m_s += total * dt_s;
        self.position_m += self.velocity_m_s * dt_s;
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_command_without_drag_matches_kinematics() {
        let mut plant = Plant::at_rest(
            DVec2::ZERO,
            PlantParams {
                actuator_tau_s: 1e-9,
                drag_per_s: 0.0,
                ..PlantParams::default()
            },
        );
        for _ in 0..1000 {
            plant.step(DVec2::new(2.0, 0.0), DVec2::ZERO, 0.001);
        }
        // v = a·t = 2 m/s; x = a·t²/2 = 1 m (semi-implicit Euler: + a·dt·t/2).
        assert!((plant.velocity_m_s.x - 2.0).abs() < 1e-9);
        assert!((plant.position_m.x - 1.001).abs() < 1e-6);
    }

    #[test]
    fn drag_drives_velocity_to_wind() {
        let mut plant = Plant::at_rest(DVec2::ZERO, PlantParams::default());
        for _ in 0..200_000 {
            plant.step(DVec2::ZERO, DVec2::new(3.0, -1.0), 0.001);
        }
        assert!((plant.velocity_m_s - DVec2::new(3.0, -1.0)).length() < 1e-3);
    }

    #[test]
    fn actuator_lag_reaches_63_percent_after_tau() {
        let mut plant = Plant::at_rest(
            DVec2::ZERO,
            PlantParams {
                actuator_tau_s: 0.1,
                drag_per_s: 0.0,
                ..PlantParams::default()
            },
        );
        for _ in 0..100 {
            plant.step(DVec2::new(1.0, 0.0), DVec2::ZERO, 0.001);
        }
        assert!((plant.accel_m_s2.x - (1.0 - (-1.0f64).exp())).abs() < 0.01);
    }

    #[test]
    fn tilt_limits_the_achieved_acceleration() {
        let mut plant = Plant::at_rest(
            DVec2::ZERO,
            PlantParams {
                actuator_tau_s: 1e-9,
                drag_per_s: 0.0,
                max_tilt_deg: 45.0,
                ..PlantParams::default()
            },
        );
        plant.step(DVec2::new(30.0, 0.0), DVec2::ZERO, 0.001);
        assert!((plant.accel_m_s2.x - GRAVITY_M_S2).abs() < 1e-9);
    }

    #[test]
    fn the_still_air_range_is_the_best_steady_speed_s() {
        let p = PlantParams::default();
        // 180 W hover, 0.9 W·s²/m²: best at √200 ≈ 14.1 m/s, so a 10 m/s limit binds.
        let range = p.still_air_range_m(140.0, 10.0);
        assert!(
            (range - 140.0 * 3600.0 * 10.0 / 270.0).abs() < 1e-6,
            "{range}"
        );
        // No speed on the grid of steady speeds up to the limit goes farther.
        for v in (1..=100).map(|k| k as f64 * 0.1) {
            let power_w = p.hover_power_w + p.airspeed_power_w_s2_m2 * v * v;
            assert!(140.0 * 3600.0 * v / power_w <= range + 1e-6, "{v} m/s");
        }
        let unlimited = p.still_air_range_m(140.0, 100.0);
        let v_best = (p.hover_power_w / p.airspeed_power_w_s2_m2).sqrt();
        assert!((unlimited - 140.0 * 3600.0 * v_best / 360.0).abs() < 1e-6);
        assert_eq!(p.still_air_range_m(-1.0, 10.0), 0.0);
    }

    #[test]
    fn hover_drains_the_battery_at_hover_power() {
        let mut plant = Plant::at_rest(DVec2::ZERO, PlantParams::default());
        for _ in 0..36_000 {
            plant.step(DVec2::ZERO, DVec2::ZERO, 0.1);
        }
        // One hour at 180 W.
        assert!((plant.energy_used_wh - 180.0).abs() < 1e-6);
        assert_eq!(plant.battery_wh(), 0.0);
    }
}
