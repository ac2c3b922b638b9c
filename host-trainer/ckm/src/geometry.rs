//! What an operator knows of a map's geometry (surface heights per cell, the base stations) and
//! the per-cell link features derived from it once per map: the serving station, line of sight at
//! flight altitude, log distance and the knife-edge shadow depth. The trend, the geometry model and
//! the map statistics all read these.

use std::path::Path;

use crate::error::CkmError;
use ckmfly_radio::city::{BaseStation, City};
use ckmfly_radio::diffraction::{fresnel_nu, knife_edge_loss_db};
use ckmfly_radio::los::march;
use ckmfly_radio::pathloss::SPEED_OF_LIGHT_M_S;

/// What an operator knows of a map's geometry: surface heights per cell and the stations.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkGeometry {
    /// Heights (m, row-major) and base stations (x, y in the map's frame; `height_m` in the
    /// heights' frame).
    pub city: City,
    /// Flight altitude in the heights' frame (m).
    pub altitude_m: f64,
}

/// Per-cell features of the trend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellLink {
    /// 10·log10(d_3D / 1 m) to the serving station.
    pub log_distance_db: f64,
    /// Line of sight to it.
    pub los: bool,
    /// Knife-edge loss of the worst edge on the ray to it (dB, ITU-R P.526; 0 with clearance):
    /// how deep the shadow is, which the binary `los` cannot say. Used by the learned models,
    /// not by the trend.
    pub knife_edge_db: f64,
}

/// Carrier assumed when a station's frequency is not known (the fixtures' 3.5 GHz).
const DEFAULT_FREQUENCY_GHZ: f64 = 3.5;

impl LinkGeometry {
    /// A ray-traced fixture's geometry: `heights/<file>` and `tx_local_m` from `meta.json` in
    /// the fixtures folder.
    pub fn load_fixture(dir: &Path, file: &str) -> Result<Self, CkmError> {
        let meta_path = dir.join("meta.json");
        let meta: Vec<serde_json::Value> =
            ckmfly_types::file::read_json(&meta_path, "fixtures' metadata")?;
        let fixture = |what: String| CkmError::Fixture {
            path: meta_path.clone(),
            what,
        };
        let entry = meta
            .iter()
            .find(|m| m["file"] == file)
            .ok_or_else(|| fixture(format!("no entry for {file}")))?;
        let number = |v: &serde_json::Value, what: &str| {
            v.as_f64()
                .ok_or_else(|| fixture(format!("{file}: `{what}` is not a number")))
        };
        let tx = &entry["tx_local_m"];
        let station = [
            number(&tx[0], "tx_local_m[0]")?,
            number(&tx[1], "tx_local_m[1]")?,
            number(&tx[2], "tx_local_m[2]")?,
        ];
        let altitude_m = number(&entry["alt"], "alt")?;
        let cell_m = number(&entry["cell"], "cell")?;
        let heights_file = entry["heights_file"]
            .as_str()
            .ok_or_else(|| fixture(format!("{file}: no `heights_file`")))?;
        let heights_path = dir.join(heights_file);
        let heights = ckmfly_radio::npy::load_rss_npy(&heights_path, cell_m)?;
        if !heights.rss_dbm.iter().all(|h| h.is_finite()) {
            return Err(CkmError::Fixture {
                path: heights_path,
                what: "heights must be finite".into(),
            });
        }
        Ok(LinkGeometry {
            city: City {
                rows: heights.grid.rows,
                cols: heights.grid.cols,
                cell_m,
                heights_m: heights.rss_dbm,
                base_stations: vec![BaseStation {
                    position_m: [station[0], station[1]],
                    height_m: station[2],
                    power_dbm: 30.0,
                    frequency_ghz: 3.5,
                }],
            },
            altitude_m,
        })
    }

    /// The trend's features of every cell.
    pub fn cell_links(&self) -> Vec<CellLink> {
        let c = &self.city;
        let (rows, cols) = (c.rows as usize, c.cols as usize);
        (0..rows * cols)
            .map(|i| {
                let (r, k) = ((i / cols) as f64, (i % cols) as f64);
                let to = [(k + 0.5) * c.cell_m, (r + 0.5) * c.cell_m, self.altitude_m];
                let mut best: Option<CellLink> = None;
                for bs in &c.base_stations {
                    let from = [bs.position_m[0], bs.position_m[1], bs.height_m];
                    let d3d = ((to[0] - from[0]).powi(2)
                        + (to[1] - from[1]).powi(2)
                        + (to[2] - from[2]).powi(2))
                    .sqrt()
                    .max(1.0);
                    let profile = march(c, from, to);
                    let ghz = if bs.frequency_ghz > 0.0 {
                        bs.frequency_ghz
                    } else {
                        DEFAULT_FREQUENCY_GHZ
                    };
                    let wavelength_m = SPEED_OF_LIGHT_M_S / (ghz * 1e9);
                    let knife_edge_db = profile.worst_edge.map_or(0.0, |(h, d1, d2)| {
                        knife_edge_loss_db(fresnel_nu(h, d1, d2, wavelength_m))
                    });
                    let link = CellLink {
                        log_distance_db: 10.0 * d3d.log10(),
                        los: profile.los,
                        knife_edge_db,
                    };
                    // Serving station: line of sight first, then the nearest.
                    let better = best.is_none_or(|b| {
                        (link.los, -link.log_distance_db) > (b.los, -b.log_distance_db)
                    });
                    if better {
                        best = Some(link);
                    }
                }
                best.unwrap_or(CellLink {
                    log_distance_db: 0.0,
                    los: false,
                    knife_edge_db: 0.0,
                })
            })
            .collect()
    }
}

impl LinkGeometry {
    /// Geometry from a height raster file (`.npy`, `cell_m` cells) that must lie on `grid`.
    pub fn load(
        heights_path: &Path,
        grid: ckmfly_shared::grid::GridSpec,
        cell_m: f64,
        stations_m: &[[f64; 3]],
        altitude_m: f64,
    ) -> Result<Self, CkmError> {
        let heights = ckmfly_radio::npy::load_rss_npy(heights_path, cell_m)?;
        if heights.grid != grid {
            return Err(CkmError::GridMismatch {
                path: heights_path.to_path_buf(),
                found: format!("is a {}×{} raster", heights.grid.rows, heights.grid.cols),
                expected: format!("has a {}×{} CKM grid", grid.rows, grid.cols),
            });
        }
        Self::from_heights(&heights, stations_m, altitude_m)
    }

    /// Geometry from a surface-height raster on the CKM grid (m, the frame of the stations'
    /// heights and the flight altitude) and the stations (x, y, z m).
    pub fn from_heights(
        heights: &ckmfly_radio::map::RadioMap,
        stations_m: &[[f64; 3]],
        altitude_m: f64,
    ) -> Result<Self, CkmError> {
        if stations_m.is_empty() {
            return Err(CkmError::Geometry("no base station given"));
        }
        if !heights.rss_dbm.iter().all(|h| h.is_finite()) {
            return Err(CkmError::Geometry(
                "the height raster must be finite everywhere",
            ));
        }
        Ok(LinkGeometry {
            city: City {
                rows: heights.grid.rows,
                cols: heights.grid.cols,
                cell_m: heights.grid.cell_x_mm() as f64 / 1000.0,
                heights_m: heights.rss_dbm.clone(),
                base_stations: stations_m
                    .iter()
                    .map(|s| BaseStation {
                        position_m: [s[0], s[1]],
                        height_m: s[2],
                        power_dbm: 0.0,
                        frequency_ghz: 0.0,
                    })
                    .collect(),
            },
            altitude_m,
        })
    }
}

/// The per-cell geometry of one grid, computed once per map.
#[derive(Debug, Clone)]
pub struct GeoInputs {
    /// Trend features (serving station, line of sight, distance, shadow depth).
    pub links: Vec<CellLink>,
    /// Surface height minus the flight altitude (m).
    pub height_above_altitude_m: Vec<f32>,
}

impl GeoInputs {
    /// Features of `geometry`'s grid.
    pub fn new(geometry: &LinkGeometry) -> Self {
        GeoInputs {
            links: geometry.cell_links(),
            height_above_altitude_m: geometry
                .city
                .heights_m
                .iter()
                .map(|h| h - geometry.altitude_m as f32)
                .collect(),
        }
    }

    /// The static channels 4–7 of the geometry model (`4 · n` values).
    pub fn static_channels(&self) -> Vec<f32> {
        let los = self.links.iter().map(|l| f32::from(u8::from(l.los)));
        let distance = self
            .links
            .iter()
            .map(|l| ((l.log_distance_db - 25.0) / 5.0) as f32);
        let shadow = self.links.iter().map(|l| (l.knife_edge_db / 20.0) as f32);
        let height = self
            .height_above_altitude_m
            .iter()
            .map(|h| (h / 20.0).clamp(-2.0, 2.0));
        los.chain(distance).chain(shadow).chain(height).collect()
    }
}
