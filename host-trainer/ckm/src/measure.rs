//! Measurements as a UAV takes them: each observed cell's value is the mean of a few RSS
//! samples taken where the aircraft really was, binned at the cell its GNSS fix reported.
//!
//! - Noise and fast fading on the cell mean: Gaussian, σ drawn once per map uniformly in
//!   `noise_db` (a receiver and a fading environment per flight day).
//! - GNSS error: the true position is the reported cell's centre, plus a uniform offset within
//!   the cell, plus a Gaussian error of `gnss_sigma_m` per axis; the value is the true map's at
//!   that position (the reported cell's own where that position is no-fly or off the grid).

use crate::error::CkmError;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use ckmfly_radio::map::RadioMap;

/// How far measurements are from the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeasurementNoise {
    /// Range of the per-map noise σ on a cell's value (dB); `[0, 0]` for exact values.
    pub noise_db: [f64; 2],
    /// GNSS horizontal error per axis (m, 1 σ).
    pub gnss_sigma_m: f64,
}

impl MeasurementNoise {
    /// Exact values at the exact cells (the paper's setting and the earlier tables).
    pub const EXACT: MeasurementNoise = MeasurementNoise {
        noise_db: [0.0, 0.0],
        gnss_sigma_m: 0.0,
    };

    /// A UAV's: σ 1–3 dB on the cell mean, 1.5 m GNSS error per axis (a single-frequency
    /// receiver with SBAS).
    pub const UAV: MeasurementNoise = MeasurementNoise {
        noise_db: [1.0, 3.0],
        gnss_sigma_m: 1.5,
    };

    /// Whether this is [`MeasurementNoise::EXACT`].
    pub fn is_exact(&self) -> bool {
        self.noise_db[1] <= 0.0 && self.gnss_sigma_m <= 0.0
    }

    /// Checks the ranges, naming the bad one.
    pub fn validate(&self) -> Result<(), CkmError> {
        let [lo, hi] = self.noise_db;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 20.0) {
            let value = format!("{lo}..{hi} dB");
            return Err(CkmError::setting(
                "measurement noise",
                value,
                "need 0 ≤ low ≤ high ≤ 20",
            ));
        }
        let gnss = self.gnss_sigma_m;
        if !(gnss.is_finite() && (0.0..=50.0).contains(&gnss)) {
            return Err(CkmError::setting(
                "GNSS error",
                format!("{gnss} m"),
                "need 0..=50 m",
            ));
        }
        Ok(())
    }

    /// The measured values of the `observed` cells of `truth` (NaN elsewhere).
    pub fn measure(&self, truth: &RadioMap, observed: &[bool], rng: &mut impl Rng) -> Vec<f32> {
        let [lo, hi] = self.noise_db;
        let sigma_db = if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        };
        let cell_x_m = truth.grid.cell_x_mm() as f64 / 1000.0;
        let cell_y_m = truth.grid.cell_y_mm() as f64 / 1000.0;
        let (rows, cols) = (truth.rows(), truth.cols());
        let gnss = Normal::new(0.0, self.gnss_sigma_m.max(0.0)).ok();
        let noise = Normal::new(0.0, sigma_db.max(0.0)).ok();
        observed
            .iter()
            .enumerate()
            .map(|(i, &seen)| {
                let own = truth.rss_dbm[i];
                if !seen || !own.is_finite() {
                    return f32::NAN;
                }
                let mut value = own;
                if self.gnss_sigma_m > 0.0
                    && let Some(gnss) = gnss
                {
                    let (r, c) = ((i / cols) as f64, (i % cols) as f64);
                    let x = (c + rng.random_range(0.0..1.0)) * cell_x_m + gnss.sample(rng);
                    let y = (r + rng.random_range(0.0..1.0)) * cell_y_m + gnss.sample(rng);
                    let (tr, tc) = ((y / cell_y_m).floor(), (x / cell_x_m).floor());
                    if (0.0..rows as f64).contains(&tr) && (0.0..cols as f64).contains(&tc) {
                        let there = truth.rss_dbm[tr as usize * cols + tc as usize];
                        if there.is_finite() {
                            value = there;
                        }
                    }
                }
                if let Some(noise) = noise
                    && sigma_db > 0.0
                {
                    value += noise.sample(rng) as f32;
                }
                value
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_shared::grid::GridSpec;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A 32 × 32 map of 8 m cells whose value is its column (dB), one no-fly cell.
    fn ramp() -> RadioMap {
        let mut rss: Vec<f32> = (0..32 * 32).map(|i| (i % 32) as f32).collect();
        rss[5 * 32 + 5] = f32::NAN;
        RadioMap {
            grid: GridSpec::square_cells(0, 0, 32, 32, 8_000),
            rss_dbm: rss,
        }
    }

    #[test]
    fn exact_measurements_are_the_truth() {
        let map = ramp();
        let observed = vec![true; 32 * 32];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let got = MeasurementNoise::EXACT.measure(&map, &observed, &mut rng);
        for (g, t) in got.iter().zip(&map.rss_dbm) {
            assert!(g == t || (g.is_nan() && t.is_nan()));
        }
    }

    #[test]
    fn noise_has_the_drawn_sigma_and_gnss_error_moves_values_to_neighbours() {
        let map = ramp();
        let observed = vec![true; 32 * 32];
        // Noise only, σ fixed at 2 dB: the error's RMS is 2 dB and its mean 0.
        let noise = MeasurementNoise {
            noise_db: [2.0, 2.0],
            gnss_sigma_m: 0.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let errors: Vec<f64> = noise
            .measure(&map, &observed, &mut rng)
            .iter()
            .zip(&map.rss_dbm)
            .filter(|(g, _)| g.is_finite())
            .map(|(g, t)| (g - t) as f64)
            .collect();
        let n = errors.len() as f64;
        let mean = errors.iter().sum::<f64>() / n;
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        assert!(
            mean.abs() < 0.15 && (rms - 2.0).abs() < 0.15,
            "{mean} {rms}"
        );
        // GNSS only, 4 m σ on 8 m cells: values come from the own or a neighbouring column
        // (integers), and a good share from a neighbour.
        let gnss = MeasurementNoise {
            noise_db: [0.0, 0.0],
            gnss_sigma_m: 4.0,
        };
        let got = gnss.measure(&map, &observed, &mut rng);
        let moved = got
            .iter()
            .zip(&map.rss_dbm)
            .filter(|(g, t)| g.is_finite() && g != t)
            .inspect(|(g, t)| assert!((**g - **t).abs() <= 3.0 && g.fract() == 0.0))
            .count();
        assert!((150..700).contains(&moved), "{moved} of 1023 moved");
        // The no-fly cell stays unmeasured.
        assert!(got[5 * 32 + 5].is_nan());
    }

    #[test]
    fn bad_ranges_are_refused_by_name() {
        let e = MeasurementNoise {
            noise_db: [3.0, 1.0],
            gnss_sigma_m: 0.0,
        }
        .validate()
        .unwrap_err();
        assert!(
            matches!(&e, CkmError::Setting { name: "measurement noise", value, .. } if value == "3..1 dB"),
            "{e}"
        );
        assert!(MeasurementNoise::UAV.validate().is_ok());
    }
}
