//! Simulated measurement flights: a receiver flies straight legs through waypoints at constant
//! speed and logs the map's RSS plus Gaussian measurement noise at a fixed rate. No-fly /
//! unknown cells yield no sample (the receiver cannot be there, or no value exists).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::log::Measurement;
use ckmfly_radio::map::RadioMap;

/// How a survey flight samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyConfig {
    /// Ground speed (m/s).
    pub speed_m_s: f64,
    /// Time between samples (s).
    pub sample_period_s: f64,
    /// Measurement noise standard deviation (dB).
    pub noise_db: f64,
    /// Receiver id written to the log.
    pub receiver: u32,
}

impl Default for SurveyConfig {
    fn default() -> Self {
        SurveyConfig {
            speed_m_s: 8.0,
            sample_period_s: 0.5,
            noise_db: 1.0,
            receiver: 0,
        }
    }
}

/// Samples `map` along the polyline `path_m` (m), starting at `t0_s`.
pub fn fly_survey(
    map: &RadioMap,
    path_m: &[[f64; 2]],
    config: &SurveyConfig,
    t0_s: f64,
    seed: u64,
) -> Vec<Measurement> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, config.noise_db.max(0.0))
        .unwrap_or_else(|_| Normal::new(0.0, 0.0).expect("σ = 0 is valid"));
    let step_m = (config.speed_m_s * config.sample_period_s).max(1e-3);
    let cell_m = map.grid.cell_x_mm() as f64 / 1000.0;
    let mut out = Vec::new();
    let mut t = t0_s;
    for leg in path_m.windows(2) {
        let (a, b) = (leg[0], leg[1]);
        let length = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let samples = (length / step_m).floor() as usize;
        for k in 0..samples {
            let f = k as f64 * step_m / length.max(1e-9);
            let (x, y) = (a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f);
            let (row, col) = ((y / cell_m).floor(), (x / cell_m).floor());
            if row >= 0.0 && col >= 0.0 {
                let rss = map.at(row as usize, col as usize);
                if rss.is_finite() {
                    out.push(Measurement {
                        time_s: t,
                        receiver: config.receiver,
                        x_m: x,
                        y_m: y,
                        rss_dbm: rss as f64 + noise.sample(&mut rng),
                    });
                }
            }
            t += config.sample_period_s;
        }
    }
    out
}

/// `receivers` survey flights at once, each along `legs` straight legs between uniformly drawn
/// points of the map's area, with `noise_db` of measurement noise, merged in time order.
pub fn random_survey(
    map: &RadioMap,
    receivers: u32,
    legs: usize,
    noise_db: f64,
    t0_s: f64,
    seed: u64,
) -> Vec<Measurement> {
    use rand::Rng;
    let size_m = [
        map.cols() as f64 * map.grid.cell_x_mm() as f64 / 1000.0,
        map.rows() as f64 * map.grid.cell_y_mm() as f64 / 1000.0,
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut samples = Vec::new();
    for receiver in 0..receivers {
        let path: Vec<[f64; 2]> = (0..=legs)
            .map(|_| {
                [
                    rng.random_range(0.0..size_m[0]),
                    rng.random_range(0.0..size_m[1]),
                ]
            })
            .collect();
        let config = SurveyConfig {
            noise_db,
            receiver,
            ..SurveyConfig::default()
        };
        samples.extend(fly_survey(map, &path, &config, t0_s, rng.random()));
    }
    samples.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    samples
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accumulate::Accumulator;
    use ckmfly_radio::city::{City, CityConfig};
    use ckmfly_radio::map::RadioConfig;

    #[test]
    fn accumulated_survey_recovers_the_map_where_flown() {
        let city = City::generate(&CityConfig::default(), 77);
        let map = ckmfly_radio::map::compute(&city, &RadioConfig::default(), 77);
        // A lawnmower pattern over the south half.
        let path: Vec<[f64; 2]> = (0..8)
            .flat_map(|k| {
                let y = 20.0 + 30.0 * k as f64;
                if k % 2 == 0 {
                    [[10.0, y], [500.0, y]]
                } else {
                    [[500.0, y], [10.0, y]]
                }
            })
            .collect();
        let log = fly_survey(
            &map,
            &path,
            &SurveyConfig {
                noise_db: 2.0,
                ..SurveyConfig::default()
            },
            0.0,
            1,
        );
        assert!(log.len() > 400);
        assert!(log.windows(2).all(|w| w[1].time_s > w[0].time_s));
        let mut acc = Accumulator::new(map.grid);
        acc.add(&log);
        let k = acc.k_raw();
        let (mut err2, mut n, mut samples) = (0.0, 0, 0u32);
        for (i, (&kr, &truth)) in k.iter().zip(&map.rss_dbm).enumerate() {
            if acc.count[i] > 0 {
                assert!(truth.is_finite(), "sample in a no-fly cell");
                err2 += (kr - truth) as f64 * (kr - truth) as f64 * acc.count[i] as f64;
                samples += acc.count[i];
                n += 1;
            }
        }
        // A cell's mean of c samples errs with variance σ²/c, so c·err²/σ² averages to 1.
        let normalised = err2 / n as f64 / 4.0;
        assert!(
            n > 100 && samples > 400 && (0.75..1.25).contains(&normalised),
            "cells {n}, normalised {normalised}"
        );
        assert!(acc.coverage() > 0.05 && acc.coverage() < 0.3);
    }
}
