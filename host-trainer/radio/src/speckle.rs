//! Monte-Carlo speckle of ray-traced maps: what it is, how much of a map it is, and the step that
//! removes it from a truth before anything is trained or scored on it.
//!
//! A ray tracer that shoots a finite number of rays leaves isolated cells far below their
//! neighbours (a handful of rays, or one weak path, reached them), some at −150 dBm. No map and no
//! planner can know them, and a flight's minimum over ~200 cells lands on one of them more often
//! than not, so a score on the raw map measures the ray tracer, not the plan. More rays alone do
//! not cure it (4 M and 32 M rays leave 0.56 % and 0.54 % of such cells on one map).
//!
//! - A *speckle cell* is a finite cell more than [`SPECKLE_DB`] below the median of its finite
//!   4-neighbours (at least two of them).
//! - A *hole* is a cell no ray reached (−∞/NaN) outside any building, whose four neighbours all
//!   have values: a cell the tracer missed by chance, not a shadow.
//! - [`despeckle`]: every speckle cell and hole is replaced by the linear-power mean of its
//!   finite 4-neighbours, in passes over the map as it was before the pass, until no more than
//!   [`TARGET_FRACTION`] of the finite cells are speckle (at most [`MAX_PASSES`] passes).
//!   Cells inside buildings are never filled.

/// A cell this far below its neighbours' median (dB) is speckle.
pub const SPECKLE_DB: f32 = 20.0;

/// The speckle share [`despeckle`] stops at.
pub const TARGET_FRACTION: f64 = 0.001;

/// Passes [`despeckle`] makes at most.
pub const MAX_PASSES: usize = 8;

/// How much of a map is speckle.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SpeckleStats {
    /// Finite cells.
    pub finite_cells: usize,
    /// Speckle cells among them.
    pub speckle_cells: usize,
    /// Holes (unreached cells outside buildings with four valued neighbours).
    pub holes: usize,
}

impl SpeckleStats {
    /// Speckle cells as a share of the finite cells.
    pub fn fraction(&self) -> f64 {
        if self.finite_cells == 0 {
            0.0
        } else {
            self.speckle_cells as f64 / self.finite_cells as f64
        }
    }
}

fn neighbours(rows: usize, cols: usize, i: usize) -> impl Iterator<Item = usize> {
    let (r, c) = (i / cols, i % cols);
    [
        (r > 0).then(|| i - cols),
        (r + 1 < rows).then(|| i + cols),
        (c > 0).then(|| i - 1),
        (c + 1 < cols).then(|| i + 1),
    ]
    .into_iter()
    .flatten()
}

fn finite_neighbours(rss_dbm: &[f32], rows: usize, cols: usize, i: usize) -> ([f32; 4], usize) {
    let mut v = [0.0f32; 4];
    let mut n = 0;
    for j in neighbours(rows, cols, i) {
        if rss_dbm[j].is_finite() {
            v[n] = rss_dbm[j];
            n += 1;
        }
    }
    (v, n)
}

fn median(v: &mut [f32]) -> f32 {
    v.sort_by(f32::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Whether cell `i` is speckle (see the module's definition).
pub fn is_speckle(rss_dbm: &[f32], rows: usize, cols: usize, i: usize) -> bool {
    if !rss_dbm[i].is_finite() {
        return false;
    }
    let (mut v, n) = finite_neighbours(rss_dbm, rows, cols, i);
    n >= 2 && rss_dbm[i] < median(&mut v[..n]) - SPECKLE_DB
}

fn is_hole(rss_dbm: &[f32], rows: usize, cols: usize, i: usize, blocked: Option<&[bool]>) -> bool {
    !rss_dbm[i].is_finite()
        && !blocked.is_some_and(|b| b[i])
        && neighbours(rows, cols, i).count() == 4
        && neighbours(rows, cols, i).all(|j| rss_dbm[j].is_finite())
}

/// Speckle and holes of a row-major `rows × cols` map (dBm; −∞/NaN = no value). `blocked`
/// marks cells inside buildings at flight altitude (never holes).
pub fn measure(
    rss_dbm: &[f32],
    rows: usize,
    cols: usize,
    blocked: Option<&[bool]>,
) -> SpeckleStats {
    assert_eq!(
        rss_dbm.len(),
        rows * cols,
        "map of {} cells is not {rows} × {cols}",
        rss_dbm.len()
    );
    let mut s = SpeckleStats::default();
    for i in 0..rss_dbm.len() {
        if rss_dbm[i].is_finite() {
            s.finite_cells += 1;
            s.speckle_cells += usize::from(is_speckle(rss_dbm, rows, cols, i));
        } else {
            s.holes += usize::from(is_hole(rss_dbm, rows, cols, i, blocked));
        }
    }
    s
}

/// What [`despeckle`] did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DespeckleReport {
    /// Before.
    pub before: SpeckleStats,
    /// After.
    pub after: SpeckleStats,
    /// Cells replaced (speckle and holes, over all passes).
    pub replaced_cells: usize,
    /// Passes made.
    pub passes: usize,
}

fn power_mean_dbm(v: &[f32]) -> f32 {
    let mw: f64 = v.iter().map(|d| 10f64.powf(*d as f64 / 10.0)).sum::<f64>() / v.len() as f64;
    (10.0 * mw.log10()) as f32
}

/// Removes speckle and holes in place (see the module's definition) and says what it did.
pub fn despeckle(
    rss_dbm: &mut [f32],
    rows: usize,
    cols: usize,
    blocked: Option<&[bool]>,
) -> DespeckleReport {
    let before = measure(rss_dbm, rows, cols, blocked);
    let mut replaced_cells = 0;
    let mut passes = 0;
    let mut now = before;
    while passes < MAX_PASSES && (now.fraction() > TARGET_FRACTION || now.holes > 0) {
        let snapshot = rss_dbm.to_vec();
        let mut changed = 0;
        for (i, cell) in rss_dbm.iter_mut().enumerate() {
            if is_speckle(&snapshot, rows, cols, i) || is_hole(&snapshot, rows, cols, i, blocked) {
                let (v, n) = finite_neighbours(&snapshot, rows, cols, i);
                *cell = power_mean_dbm(&v[..n]);
                changed += 1;
            }
        }
        passes += 1;
        replaced_cells += changed;
        now = measure(rss_dbm, rows, cols, blocked);
        if changed == 0 {
            break;
        }
    }
    DespeckleReport {
        before,
        after: now,
        replaced_cells,
        passes,
    }
}

/// How the truth of a ray-traced map is taken for training and scoring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Truth {
    /// Speckle and holes removed by [`despeckle`] (the default: what a map can know).
    #[default]
    Despeckled,
    /// As the ray tracer wrote it (to measure what de-speckling changes).
    Raw,
}

/// [`despeckle`] over a [`RadioMap`]'s grid.
pub fn despeckle_map(map: &mut crate::RadioMap, blocked: Option<&[bool]>) -> DespeckleReport {
    let (rows, cols) = (map.rows(), map.cols());
    despeckle(&mut map.rss_dbm, rows, cols, blocked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A smooth map: −60 dBm falling 0.3 dB per cell from the corner, ±2 dB of cell noise.
    fn smooth(rows: usize, cols: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..rows * cols)
            .map(|i| -60.0 - 0.3 * ((i / cols) + (i % cols)) as f32 + rng.random_range(-2.0..2.0))
            .collect()
    }

    #[test]
    fn planted_speckle_is_found_cell_for_cell_and_a_smooth_map_has_none() {
        let (rows, cols) = (32, 32);
        let mut map = smooth(rows, cols, 1);
        assert_eq!(measure(&map, rows, cols, None).speckle_cells, 0);
        let planted = [5 * cols + 5, 10 * cols + 20, 31 * cols + 31, 7];
        for &i in &planted {
            map[i] -= 40.0;
        }
        map[3 * cols + 3] -= 15.0; // 15 dB down: not speckle
        let found: Vec<usize> = (0..map.len())
            .filter(|&i| is_speckle(&map, rows, cols, i))
            .collect();
        let mut want = planted.to_vec();
        want.sort();
        assert_eq!(found, want, "corner and edge cells count too");
        let s = measure(&map, rows, cols, None);
        assert_eq!((s.finite_cells, s.speckle_cells), (1024, 4));
    }

    #[test]
    fn despeckling_restores_planted_cells_to_their_neighbourhood_and_leaves_the_rest_alone() {
        let (rows, cols) = (32, 32);
        let clean = smooth(rows, cols, 2);
        let mut map = clean.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut planted = Vec::new();
        // 3 % speckle, some of it in adjacent pairs, down to −150 dBm.
        while planted.len() < 30 {
            let i = rng.random_range(0..rows * cols);
            if !planted.contains(&i) {
                planted.push(i);
                map[i] = rng.random_range(-150.0..-110.0);
            }
        }
        // Two holes: one a chance miss between valued cells, one inside a building.
        let (hole, building) = (12 * cols + 12, 20 * cols + 20);
        map[hole] = f32::NEG_INFINITY;
        map[building] = f32::NEG_INFINITY;
        let mut blocked = vec![false; rows * cols];
        blocked[building] = true;
        let report = despeckle(&mut map, rows, cols, Some(&blocked));
        assert!(
            report.before.fraction() > 0.025 && report.before.holes == 1,
            "{report:?}"
        );
        assert!(report.after.fraction() <= TARGET_FRACTION, "{report:?}");
        assert_eq!(report.after.holes, 0);
        for &i in planted.iter().chain([&hole]) {
            assert!(
                (map[i] - clean[i]).abs() < 6.0,
                "cell {i}: {} against {}",
                map[i],
                clean[i]
            );
        }
        assert!(
            map[building] == f32::NEG_INFINITY,
            "building cells are never filled"
        );
        let untouched =
            (0..map.len()).filter(|i| !planted.contains(i) && *i != hole && *i != building);
        for i in untouched {
            assert_eq!(map[i], clean[i], "cell {i} was not speckle");
        }
    }

    #[test]
    fn the_power_mean_is_that_of_milliwatts() {
        assert!((power_mean_dbm(&[-60.0, -60.0]) + 60.0).abs() < 1e-5);
        // 1 nW and 0 W (≈ −∞): half of 1 nW = −63.01 dBm.
        assert!((power_mean_dbm(&[-60.0, -200.0]) + 63.0103).abs() < 1e-3);
    }
}
