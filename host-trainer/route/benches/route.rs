//! Routing solver timings: the default method (ILS, 20·N kicks) on a 25-node cluster, against
//! the 10 ms planning budget per cluster; Or-3opt from nearest neighbour; Held-Karp at 12
//! nodes; the graph over a CKM (the leg fronts and P0 are `ckmfly-fronts`' bench).
//! `cargo bench -p ckmfly-route --bench route`.

use std::hint::black_box;

use ckmfly_radio::procedural::procedural_map;
use ckmfly_route::exact;
use ckmfly_route::graph::MissionGraph;
use ckmfly_route::instances::{draw_points, uniform_instance};
use ckmfly_route::objective::{Objective, TourCost};
use ckmfly_route::plan::{Method, SolveOptions, solve};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn benches(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    let uniform25 = uniform_instance(25, &mut rng);
    let uniform12 = uniform_instance(12, &mut rng);
    let map = procedural_map(1_000_003);
    let points = draw_points(&map, 25, 24.0, &mut rng);
    let ckm25 = MissionGraph::over_ckm(&map, points[0], &points[1..]).expect("graph over the CKM");
    let options = SolveOptions {
        time_limit: None,
        ..SolveOptions::default()
    };
    c.bench_function("ils_default/uniform_25_distance", |b| {
        b.iter(|| {
            solve(
                black_box(&uniform25),
                Objective::Distance,
                Method::Ils,
                &options,
            )
        })
    });
    c.bench_function("ils_default/ckm_25_p0", |b| {
        b.iter(|| solve(black_box(&ckm25), Objective::DEFAULT, Method::Ils, &options))
    });
    c.bench_function("greedy_3opt/ckm_25_p0", |b| {
        b.iter(|| {
            solve(
                black_box(&ckm25),
                Objective::DEFAULT,
                Method::Greedy,
                &options,
            )
        })
    });
    c.bench_function("held_karp/uniform_12", |b| {
        b.iter(|| exact::solve(&TourCost::new(black_box(&uniform12), Objective::Distance)))
    });
    c.bench_function("graph/ckm_25_nodes", |b| {
        b.iter(|| MissionGraph::over_ckm(black_box(&map), points[0], &points[1..]))
    });
}

criterion_group!(route, benches);
criterion_main!(route);
