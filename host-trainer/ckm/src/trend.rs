//! What a radio engineer tries first when the city is known: a physical trend from the
//! geometry (distance to the base station and line of sight through the surface heights) fitted
//! to the measurements, plus ordinary kriging of what the trend leaves.
//!
//! Trend per cell, from the station that serves it (the nearest in line of sight, else the
//! nearest): RSS ≈ a_LoS·[LoS] + a_NLoS·[NLoS] + b·10·log10(d_3D / 1 m), fitted by least squares
//! on the observed cells with a weak ridge pulling b toward −2.2 (22 dB per decade, the 3GPP
//! UMa aerial LoS slope) so a narrow range of observed distances cannot tip it. The residuals
//! at the observed cells are kriged ([`OrdinaryKriging`]) and added back.

use crate::complete::{Completion, OrdinaryKriging, Sparse};
use crate::geometry::{CellLink, GeoInputs};

/// [`TrendKriging`] bound to one grid's geometry: a [`Completion`] like the others.
pub struct GeometryTrend {
    /// The method.
    pub trend: TrendKriging,
    /// Features of every cell of the grid it completes.
    pub links: Vec<CellLink>,
}

impl Completion for GeometryTrend {
    fn name(&self) -> &'static str {
        self.trend.name()
    }
    fn complete(&self, sparse: &Sparse<'_>) -> Vec<f32> {
        if self.links.len() != sparse.observed_dbm.len() {
            // Another grid: the geometry does not apply.
            return self.trend.kriging.complete(sparse);
        }
        self.trend.complete(sparse, &self.links)
    }
    fn complete_with_std(&self, sparse: &Sparse<'_>) -> (Vec<f32>, Vec<f32>) {
        if self.links.len() != sparse.observed_dbm.len() {
            return self.trend.kriging.kriging_with_std(sparse);
        }
        let parts = self.trend.complete_parts(sparse, &self.links);
        (parts.estimate_dbm, parts.std_db)
    }
}

/// Trend from the geometry plus kriged residuals.
pub struct TrendKriging {
    /// Kriging of the residuals.
    pub kriging: OrdinaryKriging,
}

/// The fitted trend: intercepts for LoS and NLoS (dBm) and the slope per 10·log10(d) (dB/dB).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trend {
    /// Intercept in line of sight.
    pub los_dbm: f64,
    /// Intercept without.
    pub nlos_dbm: f64,
    /// Slope.
    pub slope: f64,
}

impl Trend {
    /// The trend at a cell.
    pub fn at(&self, link: &CellLink) -> f64 {
        let a = if link.los {
            self.los_dbm
        } else {
            self.nlos_dbm
        };
        a + self.slope * link.log_distance_db
    }

    /// Least squares on (features, RSS) with a ridge of weight `n·RIDGE` toward slope −2.2; a
    /// class with fewer than 3 samples shares the other's intercept minus a fixed 15 dB (LoS
    /// missing: plus).
    pub fn fit(samples: &[(CellLink, f64)]) -> Trend {
        const PRIOR_SLOPE: f64 = -2.2;
        const RIDGE: f64 = 0.05;
        const NLOS_OFFSET_DB: f64 = 15.0;
        let n_los = samples.iter().filter(|(l, _)| l.los).count();
        let n_nlos = samples.len() - n_los;
        // Normal equations of [los, nlos, x]; with a class missing it is merged into the other.
        let merge = n_los < 3 || n_nlos < 3;
        let mut ata = [[0.0f64; 3]; 3];
        let mut atb = [0.0f64; 3];
        for (link, y) in samples {
            let (mut y, x) = (*y, link.log_distance_db);
            let class = if merge {
                // Shift the minority class onto the majority's intercept.
                if n_los >= n_nlos {
                    if !link.los {
                        y += NLOS_OFFSET_DB;
                    }
                    0
                } else {
                    if link.los {
                        y -= NLOS_OFFSET_DB;
                    }
                    1
                }
            } else if link.los {
                0
            } else {
                1
            };
            let row = [
                f64::from(u8::from(class == 0)),
                f64::from(u8::from(class == 1)),
                x,
            ];
            for i in 0..3 {
                for j in 0..3 {
                    ata[i][j] += row[i] * row[j];
                }
                atb[i] += row[i] * y;
            }
        }
        let lambda = RIDGE * samples.len().max(1) as f64 * 100.0;
        ata[2][2] += lambda;
        atb[2] += lambda * PRIOR_SLOPE;
        // An intercept with no sample is pinned by a unit ridge at zero (replaced below).
        for (i, row) in ata.iter_mut().enumerate().take(2) {
            if row[i] == 0.0 {
                row[i] = 1.0;
            }
        }
        let m = nalgebra::Matrix3::from_fn(|i, j| ata[i][j]);
        let b = nalgebra::Vector3::from_column_slice(&atb);
        let x = m
            .lu()
            .solve(&b)
            .unwrap_or(nalgebra::Vector3::new(-60.0, -75.0, PRIOR_SLOPE));
        let (mut los, mut nlos, slope) = (x[0], x[1], x[2]);
        if merge {
            if n_los >= n_nlos {
                nlos = los - NLOS_OFFSET_DB;
            } else {
                los = nlos + NLOS_OFFSET_DB;
            }
        }
        Trend {
            los_dbm: los,
            nlos_dbm: nlos,
            slope,
        }
    }
}

impl TrendKriging {
    /// Short name for tables.
    pub fn name(&self) -> &'static str {
        "trend+kriging"
    }

    /// Completes `sparse` with the geometry's features (`links`, from
    /// [`LinkGeometry::cell_links`]).
    pub fn complete(&self, sparse: &Sparse<'_>, links: &[CellLink]) -> Vec<f32> {
        self.complete_parts(sparse, links).estimate_dbm
    }

    /// [`TrendKriging::complete`] with the fitted trend on every cell beside the estimate (the
    /// learned geometry model takes both).
    pub fn complete_parts(&self, sparse: &Sparse<'_>, links: &[CellLink]) -> TrendParts {
        let samples: Vec<(CellLink, f64)> = sparse
            .observed_dbm
            .iter()
            .zip(links)
            .filter(|(v, _)| v.is_finite())
            .map(|(&v, &l)| (l, v as f64))
            .collect();
        if samples.is_empty() {
            let (estimate_dbm, std_db) = self.kriging.kriging_with_std(sparse);
            return TrendParts {
                trend_dbm: estimate_dbm.clone(),
                estimate_dbm,
                std_db,
            };
        }
        let trend = Trend::fit(&samples);
        let residual: Vec<f32> = sparse
            .observed_dbm
            .iter()
            .zip(links)
            .map(|(&v, l)| {
                if v.is_finite() {
                    (v as f64 - trend.at(l)) as f32
                } else {
                    f32::NAN
                }
            })
            .collect();
        let (kriged, std_db) = self.kriging.kriging_with_std(&Sparse {
            observed_dbm: &residual,
            ..*sparse
        });
        let estimate_dbm = kriged
            .iter()
            .zip(links)
            .zip(sparse.observed_dbm)
            .map(|((&r, l), &observed)| {
                if observed.is_finite() {
                    observed
                } else if r.is_finite() {
                    (trend.at(l) + r as f64) as f32
                } else {
                    f32::NAN
                }
            })
            .collect();
        TrendParts {
            estimate_dbm,
            trend_dbm: links.iter().map(|l| trend.at(l) as f32).collect(),
            std_db,
        }
    }
}

impl crate::complete::GeoCompletion for TrendKriging {
    fn name(&self) -> &'static str {
        TrendKriging::name(self)
    }
    fn complete(&self, sparse: &Sparse<'_>, inputs: &GeoInputs) -> Vec<f32> {
        TrendKriging::complete(self, sparse, &inputs.links)
    }
}

/// What [`TrendKriging::complete_parts`] returns.
pub struct TrendParts {
    /// Trend plus kriged residuals; the measurements on observed cells; NaN off the fill mask.
    pub estimate_dbm: Vec<f32>,
    /// The fitted trend alone on every cell (dBm).
    pub trend_dbm: Vec<f32>,
    /// The residual kriging's standard deviation (dB): the spread of the estimate.
    pub std_db: Vec<f32>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::complete::rmse_unobserved;
    use crate::geometry::LinkGeometry;
    use ckmfly_radio::city::{BaseStation, City};
    use ckmfly_radio::map::RadioMap;
    use ckmfly_shared::grid::GridSpec;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A 32 × 32 city of 8 m cells with one tall block and one station at (40, 40, 30) m.
    fn geometry() -> LinkGeometry {
        let (rows, cols) = (32u16, 32u16);
        let mut heights = vec![0.0f32; 32 * 32];
        for r in 12..18 {
            for c in 12..18 {
                heights[r * 32 + c] = 60.0;
            }
        }
        LinkGeometry {
            city: City {
                rows,
                cols,
                cell_m: 8.0,
                heights_m: heights,
                base_stations: vec![BaseStation {
                    position_m: [40.0, 40.0],
                    height_m: 30.0,
                    power_dbm: 30.0,
                    frequency_ghz: 3.5,
                }],
            },
            altitude_m: 40.0,
        }
    }

    #[test]
    fn the_block_shadows_the_cells_behind_it() {
        let links = geometry().cell_links();
        // In front of the block (near the station) in LoS, diagonally behind it not.
        assert!(links[5 * 32 + 5].los);
        assert!(!links[22 * 32 + 22].los);
        // Across the open side, in LoS.
        assert!(links[5 * 32 + 28].los);
    }

    #[test]
    fn a_map_made_of_trend_and_noise_is_recovered_and_beats_plain_kriging() {
        let geo = geometry();
        let links = geo.cell_links();
        let truth = Trend {
            los_dbm: -35.0,
            nlos_dbm: -52.0,
            slope: -2.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let building = |i: usize| geo.city.heights_m[i] > geo.altitude_m as f32;
        let values: Vec<f32> = (0..32 * 32)
            .map(|i| {
                if building(i) {
                    f32::NAN
                } else {
                    (truth.at(&links[i]) + rng.random_range(-1.0..1.0)) as f32
                }
            })
            .collect();
        let map = RadioMap {
            grid: GridSpec::square_cells(0, 0, 32, 32, 8_000),
            rss_dbm: values.clone(),
        };
        let fill: Vec<bool> = values.iter().map(|v| v.is_finite()).collect();
        // 5 % of the free cells observed.
        let observed: Vec<f32> = values
            .iter()
            .map(|&v| {
                if v.is_finite() && rng.random_bool(0.05) {
                    v
                } else {
                    f32::NAN
                }
            })
            .collect();
        let sparse = Sparse {
            rows: 32,
            cols: 32,
            observed_dbm: &observed,
            fill: &fill,
        };
        let samples: Vec<(CellLink, f64)> = observed
            .iter()
            .zip(&links)
            .filter(|(v, _)| v.is_finite())
            .map(|(&v, &l)| (l, v as f64))
            .collect();
        let fitted = Trend::fit(&samples);
        assert!(
            (fitted.los_dbm - fitted.nlos_dbm - 17.0).abs() < 3.0,
            "{fitted:?}"
        );
        assert!((fitted.slope + 2.0).abs() < 0.3, "{fitted:?}");
        let kriging = OrdinaryKriging { max_points: 600 };
        let with_trend = TrendKriging {
            kriging: OrdinaryKriging { max_points: 600 },
        }
        .complete(&sparse, &links);
        let (e_trend, e_plain) = (
            rmse_unobserved(&with_trend, &map, &sparse),
            rmse_unobserved(&kriging.complete(&sparse), &map, &sparse),
        );
        // The shadow edge is sharp in the truth and smooth in a kriged map.
        assert!(
            e_trend < 1.5 && e_trend < 0.5 * e_plain,
            "{e_trend} vs {e_plain}"
        );
    }
}
