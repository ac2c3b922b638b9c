use super::map;
use ckmfly_fronts::fronts::*;
use ckmfly_radio::map::RadioMap;

/// 12 × 12 cells of 1 m at −60 dBm with a weak band (−100) across rows 4..=7 except a
/// strong gap far to the right: the straight leg crosses the band, the detour keeps −60.
fn banded() -> RadioMap {
    let mut rss = vec![-60.0f32; 144];
    for r in 4..8 {
        for c in 0..9 {
            rss[r * 12 + c] = -100.0;
        }
    }
    map(12, 12, 1000, rss)
}

#[test]
fn a_front_trades_length_for_link_and_keeps_only_pareto_paths() {
    let m = banded();
    let grid = LegGrid::new(&m, 0.0);
    let (a, b) = ([2.5, 1.5], [2.5, 10.5]);
    let front = grid.front(a, b);
    assert_eq!(front.len(), 2, "{front:#?}");
    assert_eq!(front[0].bottleneck_dbm, -100.0);
    assert!((front[0].length_m - 9.0).abs() < 1e-9);
    assert_eq!(front[1].bottleneck_dbm, -60.0);
    assert!(front[1].length_m > front[0].length_m + 6.0);
    // Every path's recorded bottleneck is what its cells hold.
    for p in &front {
        assert_eq!(grid.path_bottleneck(&p.points_m), p.bottleneck_dbm);
        assert_eq!(p.points_m.first(), Some(&a));
        assert_eq!(p.points_m.last(), Some(&b));
    }
}

#[test]
fn the_capture_disks_are_not_flown() {
    // A single weak cell beside the target: inside the disk of r = 1.6 m it does not count.
    let mut rss = vec![-60.0f32; 100];
    rss[5 * 10 + 4] = -110.0;
    let m = map(10, 10, 1000, rss);
    let (a, b) = ([1.5, 5.5], [5.5, 5.5]);
    let (g0, g1) = (LegGrid::new(&m, 0.0), LegGrid::new(&m, 1.6));
    let without = g0
        .shortest_above([g0.target(a), g0.target(b)], f64::NEG_INFINITY)
        .unwrap();
    assert_eq!(without.bottleneck_dbm, -110.0);
    let with = g1
        .shortest_above([g1.target(a), g1.target(b)], f64::NEG_INFINITY)
        .unwrap();
    assert_eq!(with.bottleneck_dbm, -60.0);
    assert!((with.length_m - 4.0).abs() < 1e-9);
}

/// Every simple 8-connected cell path between two cells of a tiny map, scored like the
/// grid search (no shortening): (length in cells, bottleneck), by enumeration.
pub(crate) fn all_simple_paths(grid: &LegGrid<'_>, a: [f64; 2], b: [f64; 2]) -> Vec<(f64, f64)> {
    let (rows, cols) = grid.shape();
    let (start, goal) = (grid.cell_of(a), grid.cell_of(b));
    let mut out = Vec::new();
    let mut stack = vec![(vec![start], 0.0f64)];
    while let Some((cells, length)) = stack.pop() {
        let last = *cells.last().unwrap();
        if last == goal {
            let mut points: Vec<[f64; 2]> = cells.iter().map(|&c| grid.centre(c)).collect();
            points[0] = a;
            *points.last_mut().unwrap() = b;
            out.push((length, grid.path_bottleneck(&points)));
            continue;
        }
        let (r, c) = ((last / cols) as isize, (last % cols) as isize);
        for dr in -1..=1isize {
            for dc in -1..=1isize {
                let (nr, nc) = (r + dr, c + dc);
                if (dr, dc) == (0, 0)
                    || nr < 0
                    || nc < 0
                    || nr >= rows as isize
                    || nc >= cols as isize
                {
                    continue;
                }
                let j = nr as usize * cols + nc as usize;
                if cells.contains(&j) {
                    continue;
                }
                let step = if dr != 0 && dc != 0 {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                let mut next = cells.clone();
                next.push(j);
                stack.push((next, length + step));
            }
        }
    }
    out
}

/// The exact Pareto front of [`all_simple_paths`].
fn brute_force_front(grid: &LegGrid<'_>, a: [f64; 2], b: [f64; 2]) -> Vec<(f64, f64)> {
    let out = all_simple_paths(grid, a, b);
    // Pareto: drop (L, B) when another has L' ≤ L and B' ≥ B, one strictly.
    let mut front: Vec<(f64, f64)> = out
        .iter()
        .copied()
        .filter(|&(_, b)| b > f64::NEG_INFINITY)
        .filter(|&(l, b)| {
            !out.iter()
                .any(|&(l2, b2)| l2 <= l + 1e-9 && b2 >= b && (l2 < l - 1e-9 || b2 > b))
        })
        .collect();
    front.sort_by(|x, y| x.1.total_cmp(&y.1));
    front.dedup_by(|x, y| (x.0 - y.0).abs() < 1e-9 && x.1 == y.1);
    front
}

#[test]
fn the_grid_front_equals_brute_force_on_small_maps() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for trial in 0..12 {
        let rss: Vec<f32> = (0..12)
            .map(|_| -60.0 - rng.random_range(0..6) as f32 * 5.0)
            .collect();
        let m = map(3, 4, 1000, rss);
        let grid = LegGrid::new(&m, 0.0);
        let (a, b) = ([0.5, 0.5], [3.5, 2.5]);
        let want = brute_force_front(&grid, a, b);
        // The grid search's front (no shortening): the scan over raw grid paths.
        let mut got = Vec::new();
        let mut floor = f64::NEG_INFINITY;
        let ends = [grid.target(a), grid.target(b)];
        while let Some(points) = grid.grid_path(ends, floor) {
            let length: f64 = points
                .windows(2)
                .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                .sum();
            let bottleneck = grid.path_bottleneck(&points);
            got.push(LegPath {
                points_m: points,
                length_m: length,
                bottleneck_dbm: bottleneck,
            });
            floor = bottleneck;
        }
        let got: Vec<(f64, f64)> = pareto(got)
            .iter()
            .map(|p| (p.length_m, p.bottleneck_dbm))
            .collect();
        assert_eq!(got.len(), want.len(), "trial {trial}: {got:?} vs {want:?}");
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g.0 - w.0).abs() < 1e-9 && g.1 == w.1,
                "trial {trial}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn the_forced_floor_is_the_best_cell_the_capture_disk_reaches() {
    let mut rss = vec![-90.0f32; 100];
    rss[5 * 10 + 6] = -70.0; // east neighbour of (5, 5)
    rss[3 * 10 + 5] = -50.0; // two rows south: beyond r = 6 m of 8 m cells? (1 m cells here)
    let m = map(10, 10, 1000, rss);
    let n = [5.5, 5.5];
    let grid = LegGrid::new(&m, 0.0);
    assert_eq!(grid.forced_floor_dbm(n, 0.0), -90.0);
    assert_eq!(grid.forced_floor_dbm(n, 0.75), -70.0);
    assert_eq!(grid.forced_floor_dbm(n, 1.6), -50.0);
}

#[test]
fn shortening_never_lengthens_and_keeps_the_threshold() {
    let m = banded();
    let grid = LegGrid::new(&m, 0.5);
    let (a, b) = ([1.5, 1.5], [1.5, 10.5]);
    let ends = [grid.target(a), grid.target(b)];
    let raw = grid.grid_path(ends, -80.0).unwrap();
    let short = grid.shorten(&raw, ends, -80.0);
    let len = |p: &[[f64; 2]]| -> f64 {
        p.windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    };
    assert!(len(&short) <= len(&raw) + 1e-9);
    assert!(grid.path_bottleneck(&short) > -80.0);
    assert!(short.len() < raw.len());
}

#[test]
fn node_fronts_orient_and_answer_thresholds() {
    let m = banded();
    let grid = LegGrid::new(&m, 0.0);
    // Node 0 is the depot (radius 0), as for the targets here.
    let nodes = [[2.5, 1.5], [2.5, 10.5], [10.5, 1.5]];
    let f = NodeFronts::build(&grid, &nodes).unwrap();
    let back = f.shortest_at_least(1, 0, -60.0).unwrap();
    assert_eq!(back.points_m.first(), Some(&nodes[1]));
    assert_eq!(back.points_m.last(), Some(&nodes[0]));
    assert!(f.length_at_least(0, 1, -50.0).is_infinite());
    let q = f.thresholds();
    assert!(q.contains(&-100.0) && q.contains(&-60.0));
    assert!(q.windows(2).all(|w| w[0] < w[1]));
}
