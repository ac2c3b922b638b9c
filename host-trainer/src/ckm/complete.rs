//! CKM completion from sparse observations: one interface, classical baselines.
//! (The conditional-diffusion model and the regression UNet are not built yet.)

use crate::radio::map::RadioMap;

/// Sparse input: observed values (dBm, NaN where unobserved) and the no-fly mask to skip.
#[derive(Debug, Clone, PartialEq)]
pub struct Sparse<'a> {
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// K_raw: observed RSS (dBm), NaN elsewhere.
    pub observed_dbm: &'a [f32],
    /// Cells to fill (free cells); others stay NaN.
    pub fill: &'a [bool],
}

/// A method that completes a sparse CKM.
pub trait Completion {
    /// Short name for tables.
    fn name(&self) -> &'static str;
    /// Dense map: observed cells keep their values, `fill` cells get estimates, others NaN.
    fn complete(&self, sparse: &Sparse<'_>) -> Vec<f32>;
}

fn observed_points(s: &Sparse<'_>) -> Vec<(f64, f64, f64)> {
    s.observed_dbm
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .map(|(i, &v)| ((i / s.cols) as f64, (i % s.cols) as f64, v as f64))
        .collect()
}

fn fill_with(s: &Sparse<'_>, estimate: impl Fn(f64, f64) -> f64) -> Vec<f32> {
    (0..s.rows * s.cols)
        .map(|i| {
            let v = s.observed_dbm[i];
            if v.is_finite() {
                v
            } else if s.fill[i] {
                estimate((i / s.cols) as f64, (i % s.cols) as f64) as f32
            } else {
                f32::NAN
            }
        })
        .collect()
}

/// Nearest observed cell (Euclidean in cells; ties to the first).
pub struct NearestNeighbour;

impl Completion for NearestNeighbour {
    fn name(&self) -> &'static str {
        "nearest"
    }
    fn complete(&self, s: &Sparse<'_>) -> Vec<f32> {
        let points = observed_points(s);
        fill_with(s, |r, c| {
            points
                .iter()
                .min_by(|a, b| {
                    ((a.0 - r).powi(2) + (a.1 - c).powi(2))
                        .total_cmp(&((b.0 - r).powi(2) + (b.1 - c).powi(2)))
                })
                .map_or(f64::NAN, |p| p.2)
        })
    }
}

/// Inverse-distance weighting, weight 1/d^power over every observed cell.
pub struct InverseDistance {
    /// Exponent (2 is the usual choice).
    pub power: f64,
}

impl Completion for InverseDistance {
    fn name(&self) -> &'static str {
        "idw"
    }
    fn complete(&self, s: &Sparse<'_>) -> Vec<f32> {
        let points = observed_points(s);
        fill_with(s, |r, c| {
            let (mut num, mut den) = (0.0, 0.0);
            for p in &points {
                let w = ((p.0 - r).powi(2) + (p.1 - c).powi(2)).powf(-self.power / 2.0);
                num += w * p.2;
                den += w;
            }
            if den > 0.0 { num / den } else { f64::NAN }
        })
    }
}

/// RMSE (dB) over cells that are free in `truth` and unobserved in `sparse`.
pub fn rmse_unobserved(estimate: &[f32], truth: &RadioMap, sparse: &Sparse<'_>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for ((&e, &t), &o) in estimate.iter().zip(&truth.rss_dbm).zip(sparse.observed_dbm) {
        if t.is_finite() && !o.is_finite() {
            sum += (e as f64 - t as f64).powi(2);
            n += 1;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_shared::grid::GridSpec;

    #[test]
    fn known_answers_on_a_tiny_grid() {
        // 1 × 5: observed −60 at col 0 and −80 at col 4.
        let observed = [-60.0, f32::NAN, f32::NAN, f32::NAN, -80.0];
        let fill = [true; 5];
        let s = Sparse {
            rows: 1,
            cols: 5,
            observed_dbm: &observed,
            fill: &fill,
        };
        assert_eq!(
            NearestNeighbour.complete(&s),
            vec![-60.0, -60.0, -60.0, -80.0, -80.0]
        );
        let idw = InverseDistance { power: 2.0 }.complete(&s);
        // Col 1: weights 1 and 1/9 → (−60 − 80/9) / (10/9) = −62.
        assert!((idw[1] + 62.0).abs() < 1e-4 && (idw[2] + 70.0).abs() < 1e-4);
        let truth = RadioMap {
            grid: GridSpec::square_cells(0, 0, 2, 5, 1000),
            rss_dbm: vec![-60.0, -64.0, -70.0, -76.0, -80.0],
        };
        // Unobserved cols 1..=3: NN errors 4, 10, 4 → RMSE √(132/3).
        let nn = NearestNeighbour.complete(&s);
        assert!((rmse_unobserved(&nn, &truth, &s) - (132.0f64 / 3.0).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn no_fly_cells_stay_unknown() {
        let observed = [-60.0, f32::NAN, f32::NAN];
        let fill = [true, false, true];
        let s = Sparse {
            rows: 1,
            cols: 3,
            observed_dbm: &observed,
            fill: &fill,
        };
        let out = InverseDistance { power: 2.0 }.complete(&s);
        assert!(out[1].is_nan() && out[2] == -60.0);
    }
}
