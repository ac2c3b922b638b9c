//! Second-order point mass: actuator lag on the commanded acceleration, linear drag toward the
//! air mass. State in metres and seconds (f64).

use glam::DVec2;

/// Vehicle parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlantParams {
    /// First-order lag of achieved on commanded acceleration (s).
    pub actuator_tau_s: f64,
    /// Linear drag coefficient toward the wind velocity (1/s).
    pub drag_per_s: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        PlantParams {
            actuator_tau_s: 0.08,
            drag_per_s: 0.12,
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
}

impl Plant {
    /// At rest at `position_m`.
    pub fn at_rest(position_m: DVec2, params: PlantParams) -> Self {
        Plant {
            position_m,
            velocity_m_s: DVec2::ZERO,
            accel_m_s2: DVec2::ZERO,
            params,
        }
    }

    /// Advances `dt_s` with commanded acceleration `command_m_s2` and wind `wind_m_s`
    /// (semi-implicit Euler; dt ≪ τ). Returns the total acceleration applied (m/s²).
    pub fn step(&mut self, command_m_s2: DVec2, wind_m_s: DVec2, dt_s: f64) -> DVec2 {
        let lag = (dt_s / self.params.actuator_tau_s.max(dt_s)).min(1.0);
        self.accel_m_s2 += (command_m_s2 - self.accel_m_s2) * lag;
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
            },
        );
        for _ in 0..100 {
            plant.step(DVec2::new(1.0, 0.0), DVec2::ZERO, 0.001);
        }
        assert!((plant.accel_m_s2.x - (1.0 - (-1.0f64).exp())).abs() < 0.01);
    }
}
