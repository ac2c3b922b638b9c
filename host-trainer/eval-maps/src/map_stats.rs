//! How alike two sets of maps are: the statistics `eval-ckm` compares between the procedural
//! cities and each ray-traced scene, so a gap between what training sees and real geometry is
//! measured, not guessed.

use serde::{Deserialize, Serialize};

use ckmfly_ckm::geometry::{CellLink, GeoInputs};
use ckmfly_ckm::trend::Trend;
use ckmfly_radio::map::RadioMap;

/// Statistics of one map with its geometry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapStats {
    /// Cells that are no-fly (inside buildings at flight altitude, or unreached).
    pub no_fly_fraction: f64,
    /// Free cells in line of sight of their serving station.
    pub los_fraction: f64,
    /// Standard deviation of the RSS over free cells (dB).
    pub rss_std_db: f64,
    /// Mean length of the runs of consecutive free NLoS cells along rows and columns (m): how
    /// long the shadows are.
    pub shadow_run_m: f64,
    /// RMS of what the physical trend (fitted on every free cell) leaves (dB): the share of the
    /// map that distance and line of sight do not explain.
    pub trend_residual_db: f64,
    /// RMS difference between the RSS of adjacent free cells (dB): the map's roughness at one
    /// cell, what even a perfect smooth interpolator misses next to a measurement.
    pub neighbour_rms_db: f64,
    /// The map's own nugget, √max(0, 2γ(1) − γ(2)) from its semivariogram γ at lags of 1 and 2
    /// cells along the axes (dB): the cell-scale variation no interpolator can predict from
    /// neighbours (ray-tracer speckle, multipath), a floor under any method's RMSE.
    pub nugget_db: f64,
}

/// Statistics of `map` given its geometry's features.
pub fn map_stats(map: &RadioMap, inputs: &GeoInputs) -> MapStats {
    let (rows, cols) = (map.rows(), map.cols());
    let free = map.free_mask();
    let n_free = free.iter().filter(|f| **f).count().max(1) as f64;
    let links = &inputs.links;
    let los = (0..rows * cols)
        .filter(|&i| free[i] && links[i].los)
        .count() as f64;
    let values: Vec<f64> = map
        .rss_dbm
        .iter()
        .filter(|v| v.is_finite())
        .map(|&v| v as f64)
        .collect();
    let mean = values.iter().sum::<f64>() / n_free;
    let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n_free).sqrt();
    // Runs of free NLoS cells along both axes.
    let (mut runs, mut run_cells) = (0usize, 0usize);
    let mut scan = |cells: &mut dyn Iterator<Item = usize>| {
        let mut current = 0usize;
        for i in cells.chain(std::iter::once(usize::MAX)) {
            let shadowed = i != usize::MAX && free[i] && !links[i].los;
            if shadowed {
                current += 1;
            } else if current > 0 {
                runs += 1;
                run_cells += current;
                current = 0;
            }
        }
    };
    for r in 0..rows {
        scan(&mut (0..cols).map(|c| r * cols + c));
    }
    for c in 0..cols {
        scan(&mut (0..rows).map(|r| r * cols + c));
    }
    let cell_m = map.grid.cell_x_mm() as f64 / 1000.0;
    let samples: Vec<(CellLink, f64)> = (0..rows * cols)
        .filter(|&i| free[i])
        .map(|i| (links[i], map.rss_dbm[i] as f64))
        .collect();
    let trend = Trend::fit(&samples);
    let residual = (samples
        .iter()
        .map(|(l, y)| (y - trend.at(l)).powi(2))
        .sum::<f64>()
        / n_free)
        .sqrt();
    // Mean squared difference of free cell pairs `lag` cells apart along rows and columns.
    let mean_square_difference = |lag: usize| -> f64 {
        let (mut d2, mut pairs) = (0.0f64, 0usize);
        for r in 0..rows {
            for c in 0..cols {
                let i = r * cols + c;
                for j in [
                    (c + lag < cols).then(|| i + lag),
                    (r + lag < rows).then(|| i + lag * cols),
                ]
                .into_iter()
                .flatten()
                {
                    if free[i] && free[j] {
                        d2 += (map.rss_dbm[i] as f64 - map.rss_dbm[j] as f64).powi(2);
                        pairs += 1;
                    }
                }
            }
        }
        d2 / pairs.max(1) as f64
    };
    let (msd1, msd2) = (mean_square_difference(1), mean_square_difference(2));
    MapStats {
        neighbour_rms_db: msd1.sqrt(),
        // γ(h) = msd(h) / 2, so 2γ(1) − γ(2) = msd(1) − msd(2) / 2.
        nugget_db: (msd1 - msd2 / 2.0).max(0.0).sqrt(),
        no_fly_fraction: 1.0 - n_free / (rows * cols) as f64,
        los_fraction: los / n_free,
        rss_std_db: std,
        shadow_run_m: if runs > 0 {
            run_cells as f64 / runs as f64 * cell_m
        } else {
            0.0
        },
        trend_residual_db: residual,
    }
}

/// Mean of each statistic over `stats`.
pub fn mean_stats(stats: &[MapStats]) -> MapStats {
    let n = stats.len().max(1) as f64;
    let avg = |f: fn(&MapStats) -> f64| stats.iter().map(f).sum::<f64>() / n;
    MapStats {
        no_fly_fraction: avg(|s| s.no_fly_fraction),
        los_fraction: avg(|s| s.los_fraction),
        rss_std_db: avg(|s| s.rss_std_db),
        shadow_run_m: avg(|s| s.shadow_run_m),
        trend_residual_db: avg(|s| s.trend_residual_db),
        neighbour_rms_db: avg(|s| s.neighbour_rms_db),
        nugget_db: avg(|s| s.nugget_db),
    }
}
