//! Time accumulation (paper §III-A): S_t = S_{t−1} + Σ_r R_{t,r} δ_r^t, C_t = C_{t−1} + Σ_r δ_r^t,
//! M_t = [C_t > 0], K_raw = S_t / C_t where M_t. δ selects the cell (g_x, g_y) of each sample
//! through the shared grid mapping, so host and aircraft agree on which cell a point is in.
//! Incremental: each log updates S and C without re-reading older logs.

use ckmfly_shared::grid::GridSpec;

use crate::log::Measurement;

/// Running sums of a time-accumulated CKM.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Accumulator {
    /// Grid.
    pub grid: GridSpec,
    /// S: sum of RSS per cell (dBm).
    pub sum_dbm: Vec<f64>,
    /// C: number of samples per cell.
    pub count: Vec<u32>,
}

impl Accumulator {
    /// Empty maps on `grid`.
    pub fn new(grid: GridSpec) -> Self {
        let n = grid.rows as usize * grid.cols as usize;
        Accumulator {
            grid,
            sum_dbm: vec![0.0; n],
            count: vec![0; n],
        }
    }

    /// Cell index of a point (m), by g_x / g_y on millimetres.
    pub fn cell_of(&self, x_m: f64, y_m: f64) -> usize {
        let to_mm = |v: f64| (v * 1000.0).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
        self.grid.row_of(to_mm(y_m)) as usize * self.grid.cols as usize
            + self.grid.col_of(to_mm(x_m)) as usize
    }

    /// Adds one time step's samples (all receivers).
    pub fn add(&mut self, samples: &[Measurement]) {
        for m in samples {
            let i = self.cell_of(m.x_m, m.y_m);
            if let (Some(s), Some(c)) = (self.sum_dbm.get_mut(i), self.count.get_mut(i)) {
                *s += m.rss_dbm;
                *c += 1;
            }
        }
    }

    /// Adds `samples` measurements of mean `mean_dbm` to cell `cell` (an aircraft's cell visit);
    /// a cell off the grid is ignored.
    pub fn add_mean(&mut self, cell: usize, mean_dbm: f64, samples: u32) {
        if let (Some(s), Some(c)) = (self.sum_dbm.get_mut(cell), self.count.get_mut(cell)) {
            *s += mean_dbm * samples as f64;
            *c += samples;
        }
    }

    /// M: observed cells.
    pub fn mask(&self) -> Vec<bool> {
        self.count.iter().map(|&c| c > 0).collect()
    }

    /// K_raw: mean RSS where observed, NaN elsewhere (dBm).
    pub fn k_raw(&self) -> Vec<f32> {
        self.sum_dbm
            .iter()
            .zip(&self.count)
            .map(|(&s, &c)| {
                if c > 0 {
                    (s / c as f64) as f32
                } else {
                    f32::NAN
                }
            })
            .collect()
    }

    /// Fraction of cells observed.
    pub fn coverage(&self) -> f64 {
        self.count.iter().filter(|&&c| c > 0).count() as f64 / self.count.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(t: f64, x: f64, y: f64, rss: f64) -> Measurement {
        Measurement {
            time_s: t,
            receiver: 0,
            x_m: x,
            y_m: y,
            rss_dbm: rss,
        }
    }

    #[test]
    fn equations_by_hand() {
        // 4 × 4 cells of 10 m.
        let mut acc = Accumulator::new(GridSpec::square_cells(0, 0, 4, 4, 10_000));
        acc.add(&[
            m(0.0, 5.0, 5.0, -70.0),
            m(0.0, 9.9, 1.0, -80.0),
            m(0.0, 35.0, 15.0, -90.0),
        ]);
        acc.add(&[m(1.0, 1.0, 1.0, -60.0)]);
        // Cell (0,0): S = −210, C = 3 → K = −70. Cell (row 1, col 3): −90.
        assert_eq!(acc.sum_dbm[0], -210.0);
        assert_eq!(acc.count[0], 3);
        assert_eq!(acc.k_raw()[0], -70.0);
        assert_eq!(acc.k_raw()[4 + 3], -90.0);
        assert!(acc.k_raw()[1].is_nan());
        assert_eq!(acc.mask().iter().filter(|&&b| b).count(), 2);
        assert_eq!(acc.coverage(), 2.0 / 16.0);
    }

    #[test]
    fn incremental_equals_batch() {
        let samples: Vec<Measurement> = (0..100)
            .map(|k| {
                m(
                    k as f64,
                    (k * 7 % 40) as f64,
                    (k * 13 % 40) as f64,
                    -60.0 - k as f64 * 0.3,
                )
            })
            .collect();
        let grid = GridSpec::square_cells(0, 0, 4, 4, 10_000);
        let mut batch = Accumulator::new(grid);
        batch.add(&samples);
        let mut incremental = Accumulator::new(grid);
        for chunk in samples.chunks(7) {
            incremental.add(chunk);
        }
        assert_eq!(batch.count, incremental.count);
        for (a, b) in batch.sum_dbm.iter().zip(&incremental.sum_dbm) {
            assert!((a - b).abs() < 1e-9);
        }
    }
}
