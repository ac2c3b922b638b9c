//! The random instances routing is trained and evaluated on: pools of free, clear points over
//! procedural cities, sub-graphs with a random depot and symmetry, uniform instances, and the
//! largest clear region of a map (where a point can reach every other).
//!
//! Training instances come from procedural cities of seeds 0..train_maps: a pool of graphs of
//! [`POOL_NODES`] free, clear points each, from which every instance picks a random depot and
//! targets (the sub-graph keeps the flown lengths and links) and a random symmetry of the square.
//! The GAT's features of a graph are `ckmfly_gat::features`.

use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::astar::FlyGrid;
use crate::error::RouteError;
use crate::graph::{MissionGraph, fly_grid};
use crate::objective::Objective;
use ckmfly_radio::map::RadioMap;
use ckmfly_radio::procedural::procedural_map;

/// Points per pooled graph.
pub const POOL_NODES: usize = 41;
/// Validation cities (baseline updates, design choices) start at this seed.
pub const VALIDATION_SEED_BASE: u64 = 500_000;
/// Held-out cities for reported numbers start at this seed.
pub const TEST_SEED_BASE: u64 = 1_000_000;

/// Clear cells (one cell from any no-fly cell) of the largest 4-connected clear region: every
/// pair of them is joined by an A* path (its diagonal steps need both side cells clear).
pub fn largest_clear_region(fly: &FlyGrid) -> Vec<usize> {
    let (rows, cols) = (fly.rows, fly.cols);
    let mut label = vec![usize::MAX; rows * cols];
    let mut best: Vec<usize> = Vec::new();
    for seed in 0..rows * cols {
        if !fly.clear[seed] || label[seed] != usize::MAX {
            continue;
        }
        let mut region = vec![seed];
        label[seed] = seed;
        let mut k = 0;
        while k < region.len() {
            let i = region[k];
            k += 1;
            let (r, c) = (i / cols, i % cols);
            let mut visit = |j: usize| {
                if fly.clear[j] && label[j] == usize::MAX {
                    label[j] = seed;
                    region.push(j);
                }
            };
            if r > 0 {
                visit(i - cols);
            }
            if r + 1 < rows {
                visit(i + cols);
            }
            if c > 0 {
                visit(i - 1);
            }
            if c + 1 < cols {
                visit(i + 1);
            }
        }
        if region.len() > best.len() {
            best = region;
        }
    }
    best.sort_unstable();
    best
}

/// `count` cell centres (m) of the largest clear region, at least `spacing_m` apart; fewer if
/// the region has no room.
pub fn draw_points(
    map: &RadioMap,
    count: usize,
    spacing_m: f64,
    rng: &mut impl Rng,
) -> Vec<[f64; 2]> {
    let fly = fly_grid(map);
    let cell = fly.cell_m;
    let clear = largest_clear_region(&fly);
    let mut out: Vec<[f64; 2]> = Vec::new();
    for _ in 0..count * 200 {
        if out.len() == count || clear.is_empty() {
            break;
        }
        let i = clear[rng.random_range(0..clear.len())];
        let p = [
            ((i % fly.cols) as f64 + 0.5) * cell,
            ((i / fly.cols) as f64 + 0.5) * cell,
        ];
        if out
            .iter()
            .all(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() >= spacing_m)
        {
            out.push(p);
        }
    }
    out
}

/// A graph of `count` random points over `map` (the first is the depot), redrawn until every
/// pair is joined by a clear path.
pub fn random_ckm_graph(
    map: &RadioMap,
    count: usize,
    rng: &mut impl Rng,
) -> Result<MissionGraph, RouteError> {
    let fly = fly_grid(map);
    for _ in 0..20 {
        let points = draw_points(map, count, 16.0, rng);
        if points.len() < count {
            break;
        }
        if let Ok(g) = MissionGraph::over_ckm_with(map, &fly, points[0], &points[1..]) {
            return Ok(g);
        }
    }
    Err(RouteError::NoRoom { count })
}

/// Pool of training graphs over procedural cities `seeds`.
pub fn graph_pool(
    seeds: std::ops::Range<u64>,
    per_map: usize,
    seed: u64,
) -> Result<Vec<MissionGraph>, RouteError> {
    let mut pool = Vec::new();
    for city in seeds {
        let map = procedural_map(city);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ city.wrapping_mul(0x9E37_79B9));
        for _ in 0..per_map {
            pool.push(random_ckm_graph(&map, POOL_NODES, &mut rng)?);
        }
    }
    Ok(pool)
}

/// One of the 8 symmetries of the square applied to the positions (lengths and links stay).
pub fn transformed(graph: &MissionGraph, symmetry: usize) -> MissionGraph {
    let mut g = graph.clone();
    for p in &mut g.points_m {
        let [x, y] = *p;
        let (x, y) = if symmetry & 4 != 0 { (y, x) } else { (x, y) };
        let x = if symmetry & 1 != 0 { -x } else { x };
        let y = if symmetry & 2 != 0 { -y } else { y };
        *p = [x, y];
    }
    g
}

/// A random training instance of `nodes` nodes from `pool`: random depot and targets, random
/// symmetry.
pub fn sample_instance(pool: &[MissionGraph], nodes: usize, rng: &mut impl Rng) -> MissionGraph {
    let g = &pool[rng.random_range(0..pool.len())];
    let picked: Vec<usize> = sample(rng, g.len(), nodes.min(g.len())).into_vec();
    transformed(&g.subgraph(&picked), rng.random_range(0..8))
}

/// The objective of a training instance: distance only a quarter of the time, otherwise P0
/// with λ uniform in [2, 20] m/dB.
pub fn sample_objective(rng: &mut impl Rng) -> Objective {
    if rng.random_bool(0.25) {
        Objective::Distance
    } else {
        Objective::Bottleneck {
            lambda_m_per_db: rng.random_range(2.0..20.0),
        }
    }
}

/// Uniform random Euclidean instance in the unit square (the classic TSP benchmark).
pub fn uniform_instance(nodes: usize, rng: &mut impl Rng) -> MissionGraph {
    MissionGraph::euclidean(
        (0..nodes)
            .map(|_| [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0)])
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::TourCost;

    #[test]
    fn pooled_instances_are_flyable_subgraphs() {
        let pool = graph_pool(0..1, 1, 0).unwrap();
        assert_eq!(pool[0].len(), POOL_NODES);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let g = sample_instance(&pool, 11, &mut rng);
        assert_eq!(g.len(), 11);
        assert!(g.dist_m.iter().all(|d| d.is_finite()));
        assert!(g.link_dbm.iter().all(|k| k.is_finite() && *k < 0.0));
        // Symmetries keep every tour's cost.
        let cost = TourCost::new(&g, Objective::DEFAULT);
        let cost_t = TourCost::new(&transformed(&g, 5), Objective::DEFAULT);
        let tour: Vec<usize> = (0..11).collect();
        assert_eq!(cost.value(&tour), cost_t.value(&tour));
    }
}
