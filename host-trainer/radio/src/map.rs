//! RSS map of a city at the UAV altitude: strongest base station per cell, LoS by ray marching,
//! 3GPP path loss, optional knife-edge diffraction, correlated shadowing. No-fly cells are NaN.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::city::City;
use crate::diffraction::{fresnel_nu, knife_edge_loss_db};
use crate::los::march;
use crate::pathloss::{Link, PathLossModel, SPEED_OF_LIGHT_M_S};
use crate::shadowing::correlated_field;

/// How to compute the map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadioConfig {
    /// UAV altitude (m).
    pub altitude_m: f64,
    /// Path-loss formulas.
    pub model: PathLossModel,
    /// NLoS loss = min(statistical NLoS, LoS + knife-edge loss of the worst edge).
    pub diffraction: bool,
    /// Add correlated shadowing.
    pub shadowing: bool,
}

impl Default for RadioConfig {
    fn default() -> Self {
        RadioConfig {
            altitude_m: 40.0,
            model: PathLossModel::UmaAerial,
            diffraction: true,
            shadowing: true,
        }
    }
}

pub use ckmfly_types::map::RadioMap;

/// Computes the map of `city` (shadowing drawn from `seed`).
pub fn compute(city: &City, config: &RadioConfig, seed: u64) -> RadioMap {
    let (rows, cols) = (city.rows as usize, city.cols as usize);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_5AD0);
    let model = config.model;
    let h = config.altitude_m;
    let fields: Vec<(Vec<f64>, Vec<f64>)> = city
        .base_stations
        .iter()
        .map(|_| {
            if config.shadowing {
                (
                    correlated_field(
                        rows,
                        cols,
                        city.cell_m,
                        model.decorrelation_m(true),
                        &mut rng,
                    ),
                    correlated_field(
                        rows,
                        cols,
                        city.cell_m,
                        model.decorrelation_m(false),
                        &mut rng,
                    ),
                )
            } else {
                (vec![0.0; rows * cols], vec![0.0; rows * cols])
            }
        })
        .collect();
    let no_fly = city.no_fly(h);
    let mut rss = vec![f32::NAN; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let i = r * cols + c;
            if no_fly[i] {
                continue;
            }
            let (x, y) = (
                (c as f64 + 0.5) * city.cell_m,
                (r as f64 + 0.5) * city.cell_m,
            );
            let mut best = f64::NEG_INFINITY;
            for (bs, (los_field, nlos_field)) in city.base_stations.iter().zip(&fields) {
                let d2d = ((x - bs.position_m[0]).powi(2) + (y - bs.position_m[1]).powi(2)).sqrt();
                let link = Link {
                    d2d_m: d2d.max(1.0),
                    h_bs_m: bs.height_m,
                    h_ut_m: h,
                    fc_ghz: bs.frequency_ghz,
                };
                let profile = march(
                    city,
                    [bs.position_m[0], bs.position_m[1], bs.height_m],
                    [x, y, h],
                );
                let (loss, sigma, field) = if profile.los {
                    (
                        model.los_db(&link),
                        model.shadow_sigma_db(true, h),
                        los_field[i],
                    )
                } else {
                    let mut loss = model.nlos_db(&link);
                    if config.diffraction
                        && let Some((edge_m, d1, d2)) = profile.worst_edge
                    {
                        let wavelength = SPEED_OF_LIGHT_M_S / (bs.frequency_ghz * 1e9);
                        let knife = model.los_db(&link)
                            + knife_edge_loss_db(fresnel_nu(edge_m, d1, d2, wavelength));
                        loss = loss.min(knife);
                    }
                    (loss, model.shadow_sigma_db(false, h), nlos_field[i])
                };
                best = best.max(bs.power_dbm - loss + sigma * field);
            }
            rss[i] = best as f32;
        }
    }
    RadioMap {
        grid: city.grid(),
        rss_dbm: rss,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::city::{BaseStation, CityConfig};

    #[test]
    fn map_is_finite_off_buildings_and_nan_on_tall_ones() {
        let city = City::generate(&CityConfig::default(), 11);
        let map = compute(&city, &RadioConfig::default(), 11);
        for (rss, h) in map.rss_dbm.iter().zip(&city.heights_m) {
            assert_eq!(rss.is_finite(), (*h as f64) < 40.0);
            if rss.is_finite() {
                assert!((-160.0..0.0).contains(rss), "{rss}");
            }
        }
    }

    #[test]
    fn shadowed_cell_is_weaker_than_its_los_twin() {
        // 20 × 5 strip of 10 m cells, BS at (5, 25) m at 20 m, a 60 m wall at row 2, column 5.
        // UAV at 40 m: cell (2, 12) is straight behind the wall; from cell (4, 12) the ray passes
        // the wall's column in row 3, clear of it.
        let mut heights = vec![0.0f32; 5 * 20];
        heights[2 * 20 + 5] = 60.0;
        let city = City {
            rows: 5,
            cols: 20,
            cell_m: 10.0,
            heights_m: heights,
            base_stations: vec![BaseStation {
                position_m: [5.0, 25.0],
                height_m: 20.0,
                power_dbm: 30.0,
                frequency_ghz: 3.5,
            }],
        };
        let config = RadioConfig {
            shadowing: false,
            ..RadioConfig::default()
        };
        let map = compute(&city, &config, 0);
        assert!(map.at(2, 5).is_nan(), "60 m building is no-fly at 40 m");
        let (behind, open) = (map.at(2, 12), map.at(4, 12));
        assert!(behind < open - 5.0, "behind {behind} vs open {open}");
        // Without shadowing, LoS cells follow the formula exactly; d2D from (5, 25) to (125, 45).
        let link = Link {
            d2d_m: (120.0f64.powi(2) + 400.0).sqrt(),
            h_bs_m: 20.0,
            h_ut_m: 40.0,
            fc_ghz: 3.5,
        };
        assert!((open as f64 - (30.0 - PathLossModel::UmaAerial.los_db(&link))).abs() < 1e-3);
    }
}
