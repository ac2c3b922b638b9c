//! Synthetic training data: procedural cities (seeded; training and evaluation seeds never
//! overlap), sparse observations as random cells or along simulated survey flights.

use rand::Rng;

use crate::accumulate::Accumulator;
use crate::survey::{SurveyConfig, fly_survey};
use ckmfly_radio::map::RadioMap;

/// Normalisation: value = (dBm − centre) / scale.
pub const RSS_CENTRE_DBM: f32 = -85.0;
/// Normalisation scale (dB).
pub const RSS_SCALE_DB: f32 = 25.0;
/// First seed of the evaluation cities; training uses seeds below it.
pub const EVAL_SEED_BASE: u64 = 1_000_000;
/// First seed of the validation cities (spread calibration): above any training seed, below
/// the evaluation ones.
pub const VALIDATION_SEED_BASE: u64 = 500_000;

/// dBm → network units.
pub fn normalise(dbm: f32) -> f32 {
    (dbm - RSS_CENTRE_DBM) / RSS_SCALE_DB
}

/// Network units → dBm.
pub fn denormalise(value: f32) -> f32 {
    value * RSS_SCALE_DB + RSS_CENTRE_DBM
}

/// How observations are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum MaskKind {
    /// Independent random free cells.
    Random,
    /// Cells along random survey flights (straight legs between random points).
    Path,
}

/// Observed-cell mask with about `coverage` of the free cells observed.
pub fn draw_mask<R: Rng>(map: &RadioMap, coverage: f64, kind: MaskKind, rng: &mut R) -> Vec<bool> {
    let free = map.free_mask();
    match kind {
        MaskKind::Random => free
            .iter()
            .map(|&f| f && rng.random_bool(coverage.clamp(0.0, 1.0)))
            .collect(),
        MaskKind::Path => {
            let size = [
                map.cols() as f64 * map.grid.cell_x_mm() as f64 / 1000.0,
                map.rows() as f64 * map.grid.cell_y_mm() as f64 / 1000.0,
            ];
            let free_count = free.iter().filter(|f| **f).count().max(1) as f64;
            let mut acc = Accumulator::new(map.grid);
            let mut here = [
                rng.random_range(0.0..size[0]),
                rng.random_range(0.0..size[1]),
            ];
            // Each leg adds cells; bounded so a tiny free area cannot loop forever.
            for leg in 0..400 {
                if acc.count.iter().filter(|&&c| c > 0).count() as f64 / free_count >= coverage {
                    break;
                }
                let next = [
                    rng.random_range(0.0..size[0]),
                    rng.random_range(0.0..size[1]),
                ];
                let config = SurveyConfig {
                    noise_db: 0.0,
                    sample_period_s: 0.25,
                    ..SurveyConfig::default()
                };
                acc.add(&fly_survey(map, &[here, next], &config, 0.0, leg));
                here = next;
            }
            acc.mask()
        }
    }
}

/// Network condition channels for one map: sparse (normalised, 0 where unobserved), observed
/// mask, free mask, each `rows · cols`, concatenated.
pub fn condition(map_dbm: &[f32], observed: &[bool], free: &[bool]) -> Vec<f32> {
    let sparse = map_dbm.iter().zip(observed).map(|(&v, &o)| {
        if o && v.is_finite() {
            normalise(v)
        } else {
            0.0
        }
    });
    let m = observed.iter().map(|&o| f32::from(u8::from(o)));
    let f = free.iter().map(|&f| f32::from(u8::from(f)));
    sparse.chain(m).chain(f).collect()
}

/// Cell of the input that symmetry `k` moves to cell `i` of a row-major `n × n` grid.
fn dihedral_source(i: usize, n: usize, k: u8) -> usize {
    let (r, c) = (i / n, i % n);
    let (r, c) = if k & 4 != 0 { (c, r) } else { (r, c) };
    let r = if k & 1 != 0 { n - 1 - r } else { r };
    let c = if k & 2 != 0 { n - 1 - c } else { c };
    r * n + c
}

/// One of the 8 symmetries of the square applied to a row-major `n × n` grid.
pub fn dihedral<T: Copy>(values: &[T], n: usize, k: u8) -> Vec<T> {
    (0..n * n)
        .map(|i| values[dihedral_source(i, n, k)])
        .collect()
}

/// Undoes [`dihedral`]: adds `turned` (a grid under symmetry `k`) back in the original
/// orientation onto `sum`.
pub fn add_undihedral(turned: &[f32], n: usize, k: u8, sum: &mut [f32]) {
    for (i, v) in turned.iter().enumerate().take(n * n) {
        sum[dihedral_source(i, n, k)] += v;
    }
}

/// A training batch in network layout.
pub struct Batch {
    /// Batch size.
    pub size: usize,
    /// Clean maps, normalised, no-fly = 0: `[b, 1, h, w]` flattened.
    pub x0: Vec<f32>,
    /// Condition channels `[b, condition_channels, h, w]` flattened.
    pub condition: Vec<f32>,
    /// Loss weights `[b, 1, h, w]` flattened (free cells; free unobserved for the geometry model).
    pub free: Vec<f32>,
    /// Channels of `condition` (3: sparse, observed, free; the geometry model's 9).
    pub condition_channels: usize,
}

/// Draws a batch: random map of `maps`, random symmetry, coverage in [0.5 %, 12 %], 70 %
/// random-cell and 30 % flight-path masks. Maps must be square.
pub fn draw_batch<R: Rng>(maps: &[RadioMap], size: usize, rng: &mut R) -> Batch {
    let (mut x0, mut cond, mut free_w) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..size {
        let map = &maps[rng.random_range(0..maps.len())];
        let n = map.rows();
        let k = rng.random_range(0..8u8);
        let rss = dihedral(&map.rss_dbm, n, k);
        let rotated = RadioMap {
            grid: map.grid,
            rss_dbm: rss,
        };
        let free = rotated.free_mask();
        let kind = if rng.random_bool(0.7) {
            MaskKind::Random
        } else {
            MaskKind::Path
        };
        let coverage = rng.random_range(0.005..0.12);
        let observed = draw_mask(&rotated, coverage, kind, rng);
        x0.extend(
            rotated
                .rss_dbm
                .iter()
                .map(|&v| if v.is_finite() { normalise(v) } else { 0.0 }),
        );
        cond.extend(condition(&rotated.rss_dbm, &observed, &free));
        free_w.extend(free.iter().map(|&f| f32::from(u8::from(f))));
    }
    Batch {
        size,
        x0,
        condition: cond,
        free: free_w,
        condition_channels: 3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_radio::procedural::procedural_map;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn dihedral_group_is_a_bijection_and_k0_is_identity() {
        let values: Vec<u32> = (0..16).collect();
        assert_eq!(dihedral(&values, 4, 0), values);
        for k in 0..8 {
            let mut out = dihedral(&values, 4, k);
            out.sort();
            assert_eq!(out, values);
        }
        // Transpose: (r, c) → (c, r).
        assert_eq!(dihedral(&values, 4, 4)[1], 4);
    }

    #[test]
    fn add_undihedral_inverts_every_symmetry() {
        let n = 5;
        let values: Vec<f32> = (0..n * n).map(|v| v as f32 * 1.5 - 7.0).collect();
        for k in 0..8 {
            let turned = dihedral(&values, n, k);
            if k != 0 {
                assert_ne!(turned, values, "symmetry {k} moved nothing");
            }
            let mut back = vec![0.0; n * n];
            add_undihedral(&turned, n, k, &mut back);
            assert_eq!(back, values, "symmetry {k}");
        }
    }

    #[test]
    fn masks_hit_their_coverage_and_only_free_cells() {
        let map = procedural_map(3);
        let free = map.free_mask();
        let free_n = free.iter().filter(|f| **f).count() as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for kind in [MaskKind::Random, MaskKind::Path] {
            let m = draw_mask(&map, 0.05, kind, &mut rng);
            let n = m.iter().filter(|o| **o).count() as f64;
            assert!(m.iter().zip(&free).all(|(o, f)| !o || *f));
            assert!(
                (0.03..0.09).contains(&(n / free_n)),
                "{kind:?}: {}",
                n / free_n
            );
        }
    }

    #[test]
    fn normalisation_round_trips() {
        for v in [-140.0f32, -85.0, -30.0] {
            assert!((denormalise(normalise(v)) - v).abs() < 1e-4);
        }
    }
}
