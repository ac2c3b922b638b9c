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
    /// Slowly varying GNSS bias (first-order Gauss–Markov), standard deviation per axis (m).
    #[serde(default)]
    pub gnss_bias_sigma_m: f64,
    /// Correlation time of the GNSS bias (s).
    #[serde(default = "default_bias_tau_s")]
    pub gnss_bias_tau_s: f64,
    /// Probability per tick that a multipath jump starts while a building is within
    /// [`MULTIPATH_RANGE_M`] of the aircraft.
    #[serde(default)]
    pub multipath_start_per_tick: f64,
    /// Size of a multipath jump (m), in a random direction.
    #[serde(default)]
    pub multipath_jump_m: f64,
    /// Mean multipath episode length (control ticks), geometric.
    #[serde(default = "default_one")]
    pub multipath_mean_ticks: f64,
    /// Age of every fix when it reaches the controller (control ticks).
    #[serde(default)]
    pub fix_latency_ticks: u32,
    /// Peak of discrete (1 − cos) gusts (m/s), in a random direction.
    #[serde(default)]
    pub gust_peak_m_s: f64,
    /// Gusts per second (Poisson).
    #[serde(default)]
    pub gust_rate_per_s: f64,
    /// Length of one gust (s).
    #[serde(default = "default_gust_length_s")]
    pub gust_length_s: f64,
    /// Longest GNSS dropout (control ticks; 0 = unbounded geometric lengths).
    #[serde(default)]
    pub dropout_max_ticks: u32,
    /// Error of the package CKM against the truth (dB): the package reads this much high.
    /// Applied to the package by [`crate::faults::with_ckm_bias`], not by the flight loop.
    #[serde(default)]
    pub ckm_bias_db: f64,
    /// A scheduled GNSS outage: start (s) ...
    #[serde(default)]
    pub forced_dropout_start_s: f64,
    /// ... and length (s; 0 = none).
    #[serde(default)]
    pub forced_dropout_length_s: f64,
}

/// Distance within which a building (no-fly cell) causes multipath (m).
pub const MULTIPATH_RANGE_M: f64 = 15.0;

fn default_bias_tau_s() -> f64 {
    60.0
}

fn default_one() -> f64 {
    1.0
}

fn default_gust_length_s() -> f64 {
    3.0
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
        gnss_bias_sigma_m: 0.0,
        gnss_bias_tau_s: 60.0,
        multipath_start_per_tick: 0.0,
        multipath_jump_m: 0.0,
        multipath_mean_ticks: 1.0,
        fix_latency_ticks: 0,
        gust_peak_m_s: 0.0,
        gust_rate_per_s: 0.0,
        gust_length_s: 3.0,
        dropout_max_ticks: 0,
        ckm_bias_db: 0.0,
        forced_dropout_start_s: 0.0,
        forced_dropout_length_s: 0.0,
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
        ..Self::NONE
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
            ..Self::NONE
        }
    }
}

fn normal<R: Rng>(rng: &mut R) -> f64 {
    StandardNormal.sample(rng)
}

/// Wind: mean plus first-order Gauss–Markov turbulence per axis (exact discretisation), plus
/// discrete 1 − cos gusts arriving as a Poisson process.
#[derive(Debug, Clone)]
pub struct Wind {
    mean_m_s: DVec2,
    gust_m_s: DVec2,
    sigma_m_s: f64,
    tau_s: f64,
    discrete: DiscreteGusts,
}

#[derive(Debug, Clone)]
struct DiscreteGusts {
    peak_m_s: f64,
    rate_per_s: f64,
    length_s: f64,
    /// Direction and time since the start of the gust in progress.
    current: Option<(DVec2, f64)>,
}

impl DiscreteGusts {
    fn step<R: Rng>(&mut self, dt_s: f64, rng: &mut R) -> DVec2 {
        if self.current.is_none()
            && self.peak_m_s > 0.0
            && rng.random_bool((self.rate_per_s * dt_s).clamp(0.0, 1.0))
        {
            let angle = rng.random_range(0.0..std::f64::consts::TAU);
            self.current = Some((DVec2::new(angle.cos(), angle.sin()), 0.0));
        }
        let Some((direction, t)) = self.current else {
            return DVec2::ZERO;
        };
        let length = self.length_s.max(dt_s);
        let speed = 0.5 * self.peak_m_s * (1.0 - (std::f64::consts::TAU * t / length).cos());
        self.current = (t + dt_s < length).then_some((direction, t + dt_s));
        direction * speed
    }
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
            discrete: DiscreteGusts {
                peak_m_s: d.gust_peak_m_s.max(0.0),
                rate_per_s: d.gust_rate_per_s.max(0.0),
                length_s: d.gust_length_s,
                current: None,
            },
        }
    }

    /// Advances `dt_s` and returns the wind velocity (m/s).
    pub fn step<R: Rng>(&mut self, dt_s: f64, rng: &mut R) -> DVec2 {
        let phi = (-dt_s / self.tau_s).exp();
        let drive = self.sigma_m_s * (1.0 - phi * phi).sqrt();
        self.gust_m_s = self.gust_m_s * phi + DVec2::new(normal(rng), normal(rng)) * drive;
        self.mean_m_s + self.gust_m_s + self.discrete.step(dt_s, rng)
    }
}

/// GNSS receiver: white noise on a Gauss–Markov bias, multipath jumps near buildings, Markov
/// dropouts (the fix then goes stale and is flagged invalid, optionally capped in length),
/// and a fixed fix latency (the fix describes the state that many ticks ago).
#[derive(Debug, Clone)]
pub struct Gnss {
    position_sigma_m: f64,
    velocity_sigma_m_s: f64,
    dropout_start: f64,
    dropout_end: f64,
    dropout_max_ticks: u32,
    dropout_ticks: u32,
    in_dropout: bool,
    last_fix: Option<(u64, DVec2, DVec2)>,
    bias_m: DVec2,
    bias_sigma_m: f64,
    bias_tau_s: f64,
    multipath_start: f64,
    multipath_end: f64,
    multipath_jump_m: f64,
    multipath: Option<DVec2>,
    latency_ticks: usize,
    history: std::collections::VecDeque<(u64, DVec2, DVec2)>,
    forced_us: std::ops::Range<u64>,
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
            dropout_max_ticks: d.dropout_max_ticks,
            dropout_ticks: 0,
            in_dropout: false,
            last_fix: None,
            bias_m: DVec2::ZERO,
            bias_sigma_m: d.gnss_bias_sigma_m.max(0.0),
            bias_tau_s: d.gnss_bias_tau_s.max(1e-3),
            multipath_start: d.multipath_start_per_tick.clamp(0.0, 1.0),
            multipath_end: (1.0 / d.multipath_mean_ticks.max(1.0)).clamp(0.0, 1.0),
            multipath_jump_m: d.multipath_jump_m.max(0.0),
            multipath: None,
            latency_ticks: d.fix_latency_ticks as usize,
            history: std::collections::VecDeque::new(),
            forced_us: {
                let start = (d.forced_dropout_start_s.max(0.0) * 1e6) as u64;
                start..start.saturating_add((d.forced_dropout_length_s.max(0.0) * 1e6) as u64)
            },
        }
    }

    /// Starts the bias from its stationary distribution (call once, before the first fix).
    pub fn draw_bias<R: Rng>(&mut self, rng: &mut R) {
        self.bias_m = DVec2::new(normal(rng), normal(rng)) * self.bias_sigma_m;
    }

    /// Fix at time `now_us` of the true state; `near_building` enables multipath, `dt_s` is
    /// the time since the previous sample (drives the bias).
    pub fn sample<R: Rng>(
        &mut self,
        now_us: u64,
        position_m: DVec2,
        velocity_m_s: DVec2,
        near_building: bool,
        dt_s: f64,
        rng: &mut R,
    ) -> GnssFix {
        if self.bias_sigma_m > 0.0 {
            let phi = (-dt_s / self.bias_tau_s).exp();
            let drive = self.bias_sigma_m * (1.0 - phi * phi).sqrt();
            self.bias_m = self.bias_m * phi + DVec2::new(normal(rng), normal(rng)) * drive;
        }
        self.multipath = match self.multipath {
            Some(_) if rng.random_bool(self.multipath_end) => None,
            Some(jump) => Some(jump),
            None if near_building && rng.random_bool(self.multipath_start) => {
                let angle = rng.random_range(0.0..std::f64::consts::TAU);
                Some(DVec2::new(angle.cos(), angle.sin()) * self.multipath_jump_m)
            }
            None => None,
        };
        self.in_dropout = if self.in_dropout {
            let capped = self.dropout_max_ticks > 0 && self.dropout_ticks >= self.dropout_max_ticks;
            !capped && !rng.random_bool(self.dropout_end)
        } else {
            rng.random_bool(self.dropout_start)
        };
        self.dropout_ticks = if self.in_dropout {
            self.dropout_ticks + 1
        } else {
            0
        };
        let in_dropout = self.in_dropout || self.forced_us.contains(&now_us);
        // The fix describes the state `latency_ticks` samples ago, stamped with its own time.
        self.history.push_back((now_us, position_m, velocity_m_s));
        while self.history.len() > self.latency_ticks + 1 {
            self.history.pop_front();
        }
        let (now_us, position_m, velocity_m_s) =
            self.history
                .front()
                .copied()
                .unwrap_or((now_us, position_m, velocity_m_s));
        if in_dropout {
            let (time_us, p, v) = self.last_fix.unwrap_or((0, position_m, velocity_m_s));
            return GnssFix {
                time_us,
                valid: false,
                position_m: p,
                velocity_m_s: v,
            };
        }
        let p = position_m
            + self.bias_m
            + self.multipath.unwrap_or(DVec2::ZERO)
            + DVec2::new(normal(rng), normal(rng)) * self.position_sigma_m;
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
    fn bias_is_slow_and_has_the_requested_spread() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let d = Disturbances {
            gnss_bias_sigma_m: 1.5,
            gnss_bias_tau_s: 30.0,
            ..Disturbances::NONE
        };
        let mut gnss = Gnss::new(&d);
        gnss.draw_bias(&mut rng);
        let xs: Vec<f64> = (0..400_000u64)
            .map(|t| {
                gnss.sample(t * 50_000, DVec2::ZERO, DVec2::ZERO, false, 0.05, &mut rng)
                    .position_m
                    .x
            })
            .collect();
        let var = xs.iter().map(|v| v * v).sum::<f64>() / xs.len() as f64;
        assert!((var.sqrt() - 1.5).abs() < 0.3, "σ = {}", var.sqrt());
        // Correlated: one tick apart the bias barely moves (φ = e^(−0.05/30)).
        let step = xs.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(step.sqrt() < 0.1, "tick-to-tick {}", step.sqrt());
    }

    #[test]
    fn multipath_only_near_buildings_and_latency_delays_the_fix() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let d = Disturbances {
            multipath_start_per_tick: 0.05,
            multipath_jump_m: 30.0,
            multipath_mean_ticks: 5.0,
            fix_latency_ticks: 3,
            ..Disturbances::NONE
        };
        let mut gnss = Gnss::new(&d);
        let far: usize = (0..10_000u64)
            .filter(|&t| {
                let fix = gnss.sample(t * 50_000, DVec2::ZERO, DVec2::ZERO, false, 0.05, &mut rng);
                fix.position_m.length() > 1.0
            })
            .count();
        assert_eq!(far, 0);
        let near: usize = (10_000..20_000u64)
            .filter(|&t| {
                let fix = gnss.sample(t * 50_000, DVec2::ZERO, DVec2::ZERO, true, 0.05, &mut rng);
                (fix.position_m.length() - 30.0).abs() < 1e-9
            })
            .count();
        // Stationary fraction p / (p + q) = 0.05 / 0.25 = 0.2.
        assert!((near as f64 / 10_000.0 - 0.2).abs() < 0.03, "{near}");
        let mut delayed = Gnss::new(&d);
        for t in 0..10u64 {
            let fix = delayed.sample(
                t * 50_000,
                DVec2::new(t as f64, 0.0),
                DVec2::ZERO,
                false,
                0.05,
                &mut rng,
            );
            let lag = t.min(3);
            assert_eq!(fix.time_us, (t - lag) * 50_000);
            assert_eq!(fix.position_m.x, (t - lag) as f64);
        }
    }

    #[test]
    fn dropouts_are_capped_and_gusts_peak() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let d = Disturbances {
            dropout_start_per_tick: 0.05,
            dropout_mean_ticks: 1_000.0,
            dropout_max_ticks: 40,
            gust_peak_m_s: 4.0,
            gust_rate_per_s: 0.2,
            ..Disturbances::NONE
        };
        let mut gnss = Gnss::new(&d);
        let (mut run, mut longest) = (0u32, 0u32);
        for t in 0..100_000u64 {
            if gnss
                .sample(t * 50_000, DVec2::ZERO, DVec2::ZERO, false, 0.05, &mut rng)
                .valid
            {
                run = 0;
            } else {
                run += 1;
                longest = longest.max(run);
            }
        }
        assert_eq!(longest, 40);
        let mut wind = Wind::new(&d, &mut rng);
        let peak = (0..200_000)
            .map(|_| wind.step(0.01, &mut rng).length())
            .fold(0.0, f64::max);
        assert!((peak - 4.0).abs() < 0.01, "{peak}");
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
            let fix = gnss.sample(
                tick * 50_000,
                DVec2::ZERO,
                DVec2::ZERO,
                false,
                0.05,
                &mut rng,
            );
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
