//! Seeded disturbances: wind and GNSS.

use glam::DVec2;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Disturbance levels of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Disturbances {
    /// Mean wind (m/s, east, north).
    pub wind_mean_m_s: [f64; 2],
    /// Turbulence standard deviation per axis (m/s).
    pub turbulence_sigma_m_s: f64,
    /// Turbulence correlation time (s).
    pub turbulence_tau_s: f64,
    /// GNSS position noise, standard deviation per axis (m).
    pub gnss_position_sigma_m: f64,
    /// GNSS velocity noise, standard deviation per axis (m/s).
    pub gnss_velocity_sigma_m_s: f64,
    /// Probability per control tick that a dropout starts.
    pub dropout_start_per_tick: f64,
    /// Mean dropout length (control ticks), geometric.
    pub dropout_mean_ticks: f64,
    /// Actuator latency (control ticks).
    pub latency_ticks: u32,
}

impl Disturbances {
    /// No disturbance at all.
    pub const NONE: Disturbances = Disturbances {
        wind_mean_m_s: [0.0, 0.0],
        turbulence_sigma_m_s: 0.0,
        turbulence_tau_s: 2.0,
        gnss_position_sigma_m: 0.0,
        gnss_velocity_sigma_m_s: 0.0,
        dropout_start_per_tick: 0.0,
        dropout_mean_ticks: 1.0,
        latency_ticks: 0,
    };

    /// The profile at level 1: a windy day with a consumer GNSS receiver.
    pub const NOMINAL: Disturbances = Disturbances {
        wind_mean_m_s: [3.0, -1.5],
        turbulence_sigma_m_s: 1.0,
        turbulence_tau_s: 2.0,
        gnss_position_sigma_m: 0.8,
        gnss_velocity_sigma_m_s: 0.1,
        dropout_start_per_tick: 0.002,
        dropout_mean_ticks: 10.0,
        latency_ticks: 2,
    };

    /// [`Self::NOMINAL`] scaled by `level` (0 = none); latency rounds to whole ticks.
    pub fn at_level(level: f64) -> Self {
        let n = Self::NOMINAL;
        Disturbances {
            wind_mean_m_s: [n.wind_mean_m_s[0] * level, n.wind_mean_m_s[1] * level],
            turbulence_sigma_m_s: n.turbulence_sigma_m_s * level,
            turbulence_tau_s: n.turbulence_tau_s,
            gnss_position_sigma_m: n.gnss_position_sigma_m * level,
            gnss_velocity_sigma_m_s: n.gnss_velocity_sigma_m_s * level,
            dropout_start_per_tick: (n.dropout_start_per_tick * level).min(1.0),
            dropout_mean_ticks: n.dropout_mean_ticks,
            latency_ticks: (n.latency_ticks as f64 * level).round() as u32,
        }
    }
}

fn normal<R: Rng>(rng: &mut R) -> f64 {
    StandardNormal.sample(rng)
}

/// Wind: mean plus first-order Gauss–Markov turbulence per axis (exact discretisation).
#[derive(Debug, Clone)]
pub struct Wind {
    mean_m_s: DVec2,
    gust_m_s: DVec2,
    sigma_m_s: f64,
    tau_s: f64,
}

impl Wind {
    /// Wind with the given levels, gust drawn from its stationary distribution.
    pub fn new<R: Rng>(d: &Disturbances, rng: &mut R) -> Self {
        let sigma = d.turbulence_sigma_m_s;
        Wind {
            mean_m_s: DVec2::from(d.wind_mean_m_s),
            gust_m_s: DVec2::new(normal(rng), normal(rng)) * sigma,
            sigma_m_s: sigma,
            tau_s: d.turbulence_tau_s.max(1e-3),
        }
    }

    /// Advances `dt_s` and returns the wind velocity (m/s).
    pub fn step<R: Rng>(&mut self, dt_s: f64, rng: &mut R) -> DVec2 {
        let phi = (-dt_s / self.tau_s).exp();
        let drive = self.sigma_m_s * (1.0 - phi * phi).sqrt();
        self.gust_m_s = self.gust_m_s * phi + DVec2::new(normal(rng), normal(rng)) * drive;
        self.mean_m_s + self.gust_m_s
    }
}

/// GNSS receiver: noisy fixes, Markov dropouts (the fix then goes stale and is flagged invalid).
#[derive(Debug, Clone)]
pub struct Gnss {
    position_sigma_m: f64,
    velocity_sigma_m_s: f64,
    dropout_start: f64,
    dropout_end: f64,
    in_dropout: bool,
    last_fix: Option<(u64, DVec2, DVec2)>,
}

/// One GNSS output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GnssFix {
    /// Time of the fix (µs).
    pub time_us: u64,
    /// Valid flag.
    pub valid: bool,
    /// Position (m).
    pub position_m: DVec2,
    /// Velocity (m/s).
    pub velocity_m_s: DVec2,
}

impl Gnss {
    /// Receiver with the given levels.
    pub fn new(d: &Disturbances) -> Self {
        Gnss {
            position_sigma_m: d.gnss_position_sigma_m,
            velocity_sigma_m_s: d.gnss_velocity_sigma_m_s,
            dropout_start: d.dropout_start_per_tick.clamp(0.0, 1.0),
            dropout_end: (1.0 / d.dropout_mean_ticks.max(1.0)).clamp(0.0, 1.0),
            in_dropout: false,
            last_fix: None,
        }
    }

    /// Fix at time `now_us` of the true state.
    pub fn sample<R: Rng>(
        &mut self,
        now_us: u64,
        position_m: DVec2,
        velocity_m_s: DVec2,
        rng: &mut R,
    ) -> GnssFix {
        self.in_dropout = if self.in_dropout {
            !rng.random_bool(self.dropout_end)
        } else {
            rng.random_bool(self.dropout_start)
        };
        if self.in_dropout {
            let (time_us, p, v) = self.last_fix.unwrap_or((0, position_m, velocity_m_s));
            return GnssFix {
                time_us,
                valid: false,
                position_m: p,
                velocity_m_s: v,
            };
        }
        let p = position_m + DVec2::new(normal(rng), normal(rng)) * self.position_sigma_m;
        let v = velocity_m_s + DVec2::new(normal(rng), normal(rng)) * self.velocity_sigma_m_s;
        self.last_fix = Some((now_us, p, v));
        GnssFix {
            time_us: now_us,
            valid: true,
            position_m: p,
            velocity_m_s: v,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn turbulence_has_the_requested_spread() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let d = Disturbances {
            turbulence_sigma_m_s: 2.0,
            ..Disturbances::NONE
        };
        let mut wind = Wind::new(&d, &mut rng);
        let samples: Vec<f64> = (0..200_000).map(|_| wind.step(0.05, &mut rng).x).collect();
        let var = samples.iter().map(|v| v * v).sum::<f64>() / samples.len() as f64;
        assert!((var.sqrt() - 2.0).abs() < 0.15, "σ = {}", var.sqrt());
    }

    #[test]
    fn dropouts_have_the_requested_rate_and_go_stale() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let d = Disturbances {
            dropout_start_per_tick: 0.01,
            dropout_mean_ticks: 20.0,
            ..Disturbances::NONE
        };
        let mut gnss = Gnss::new(&d);
        let mut invalid = 0;
        for tick in 0..200_000u64 {
            let fix = gnss.sample(tick * 50_000, DVec2::ZERO, DVec2::ZERO, &mut rng);
            if !fix.valid {
                invalid += 1;
                assert!(fix.time_us < tick * 50_000);
            }
        }
        // Stationary fraction in dropout: p / (p + q) = 0.01 / 0.06 ≈ 0.167.
        let fraction = invalid as f64 / 200_000.0;
        assert!((fraction - 0.167).abs() < 0.02, "{fraction}");
    }
}
