//! Seeded procedural city: street grid, buildings on the blocks, base stations.

use ckmfly_shared::grid::GridSpec;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, LogNormal};
use serde::{Deserialize, Serialize};

/// A base station.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BaseStation {
    /// Position (m, local frame).
    pub position_m: [f64; 2],
    /// Antenna height above ground (m).
    pub height_m: f64,
    /// Transmit power (dBm, EIRP of an isotropic antenna).
    pub power_dbm: f64,
    /// Carrier frequency (GHz).
    pub frequency_ghz: f64,
}

/// How to draw a city.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CityConfig {
    /// Rows (y cells).
    pub rows: u16,
    /// Columns (x cells).
    pub cols: u16,
    /// Cell size (m).
    pub cell_m: f64,
    /// Block pitch: street + block (cells).
    pub block_cells: u16,
    /// Street width (cells).
    pub street_cells: u16,
    /// Median building height (m).
    pub median_height_m: f64,
    /// Log-normal spread of heights (σ of ln h).
    pub height_log_sigma: f64,
    /// Probability a lot is left open (square, park).
    pub open_lot_probability: f64,
    /// Number of base stations.
    pub base_stations: u8,
    /// Base-station antenna height (m).
    pub bs_height_m: f64,
    /// Base-station power (dBm).
    pub bs_power_dbm: f64,
    /// Carrier (GHz).
    pub frequency_ghz: f64,
}

impl Default for CityConfig {
    fn default() -> Self {
        CityConfig {
            rows: 64,
            cols: 64,
            cell_m: 8.0,
            block_cells: 9,
            street_cells: 2,
            median_height_m: 20.0,
            height_log_sigma: 0.55,
            open_lot_probability: 0.12,
            base_stations: 1,
            bs_height_m: 25.0,
            bs_power_dbm: 30.0,
            frequency_ghz: 3.5,
        }
    }
}

/// A city: building heights on the grid (0 = street or open) and its base stations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct City {
    /// Rows.
    pub rows: u16,
    /// Columns.
    pub cols: u16,
    /// Cell size (m).
    pub cell_m: f64,
    /// Building height per cell, row-major (m).
    pub heights_m: Vec<f32>,
    /// Base stations.
    pub base_stations: Vec<BaseStation>,
}

impl City {
    /// Draws a city from `seed`.
    pub fn generate(config: &CityConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (rows, cols) = (config.rows as usize, config.cols as usize);
        let mut heights = vec![0.0f32; rows * cols];
        let pitch = config.block_cells.max(config.street_cells + 2) as usize;
        let street = config.street_cells as usize;
        let heights_dist = LogNormal::new(config.median_height_m.ln(), config.height_log_sigma)
            .unwrap_or_else(|_| LogNormal::new(3.0, 0.5).expect("constant parameters are valid"));
        // Each block is split into 1–3 lots along each axis; each lot is one building.
        let offset = (rng.random_range(0..pitch), rng.random_range(0..pitch));
        let block_start = |i: usize, o: usize| i * pitch + street + o;
        for by in 0..=rows / pitch {
            for bx in 0..=cols / pitch {
                let (y0, x0) = (
                    block_start(by, offset.0) as isize - pitch as isize,
                    block_start(bx, offset.1) as isize - pitch as isize,
                );
                let size = (pitch - street) as isize;
                let splits_y = rng.random_range(1..=2i64) as isize;
                let splits_x = rng.random_range(1..=3i64) as isize;
                for ly in 0..splits_y {
                    for lx in 0..splits_x {
                        let open = rng.random_bool(config.open_lot_probability);
                        let height = heights_dist.sample(&mut rng).min(120.0) as f32;
                        let (ya, yb) = (y0 + size * ly / splits_y, y0 + size * (ly + 1) / splits_y);
                        let (xa, xb) = (x0 + size * lx / splits_x, x0 + size * (lx + 1) / splits_x);
                        for y in ya.max(0)..yb.min(rows as isize) {
                            for x in xa.max(0)..xb.min(cols as isize) {
                                heights[y as usize * cols + x as usize] =
                                    if open { 0.0 } else { height };
                            }
                        }
                    }
                }
            }
        }
        let size_m = [cols as f64 * config.cell_m, rows as f64 * config.cell_m];
        let base_stations = (0..config.base_stations)
            .map(|_| BaseStation {
                position_m: [
                    rng.random_range(0.2..0.8) * size_m[0],
                    rng.random_range(0.2..0.8) * size_m[1],
                ],
                height_m: config.bs_height_m,
                power_dbm: config.bs_power_dbm,
                frequency_ghz: config.frequency_ghz,
            })
            .collect();
        City {
            rows: config.rows,
            cols: config.cols,
            cell_m: config.cell_m,
            heights_m: heights,
            base_stations,
        }
    }

    /// Building height at cell (row, col) (m); 0 outside the grid.
    pub fn height(&self, row: isize, col: isize) -> f32 {
        if row < 0 || col < 0 || row >= self.rows as isize || col >= self.cols as isize {
            return 0.0;
        }
        self.heights_m
            .get(row as usize * self.cols as usize + col as usize)
            .copied()
            .unwrap_or(0.0)
    }

    /// Building height under a point (m).
    pub fn height_at_m(&self, x_m: f64, y_m: f64) -> f32 {
        self.height(
            (y_m / self.cell_m).floor() as isize,
            (x_m / self.cell_m).floor() as isize,
        )
    }

    /// The grid in millimetres, low corner at the origin.
    pub fn grid(&self) -> GridSpec {
        GridSpec::square_cells(
            0,
            0,
            self.rows,
            self.cols,
            (self.cell_m * 1000.0).round() as i32,
        )
    }

    /// No-fly mask at altitude `altitude_m`: buildings at or above it.
    pub fn no_fly(&self, altitude_m: f64) -> Vec<bool> {
        self.heights_m
            .iter()
            .map(|&h| h as f64 >= altitude_m)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_city_and_streets_exist() {
        let config = CityConfig::default();
        let a = City::generate(&config, 3);
        assert_eq!(a, City::generate(&config, 3));
        assert_ne!(a, City::generate(&config, 4));
        let built =
            a.heights_m.iter().filter(|&&h| h > 0.0).count() as f64 / a.heights_m.len() as f64;
        assert!((0.3..0.8).contains(&built), "built fraction {built}");
        let tall = a.no_fly(40.0).iter().filter(|&&b| b).count();
        assert!(
            tall > 0 && tall < a.heights_m.len() / 4,
            "{tall} no-fly cells"
        );
    }

    #[test]
    fn any_size_works() {
        let config = CityConfig {
            rows: 17,
            cols: 40,
            cell_m: 5.0,
            ..CityConfig::default()
        };
        let city = City::generate(&config, 1);
        assert_eq!(city.heights_m.len(), 17 * 40);
        assert_eq!(city.grid().cols, 40);
    }
}
