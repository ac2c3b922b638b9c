//! Routing solver timings: the default method (ILS, 20·N kicks) on a 25-node cluster, against
//! the 10 ms planning budget per cluster; Or-3opt from nearest neighbour; Held-Karp at 12
//! nodes; the graph over a CKM; the leg fronts and P0 over them for a 2-UAV, 12-target mission
//! on the planning map (aim: ≤ 0.5 s). `cargo bench -p ckmfly-route --bench route`.

use std::hint::black_box;

use ckmfly_radio::procedural::procedural_map;
use ckmfly_route::exact;
use ckmfly_route::graph::MissionGraph;
use ckmfly_route::instances::{draw_points, uniform_instance};
use ckmfly_route::objective::{Objective, TourCost};
use ckmfly_route::p0::P0Form;
use ckmfly_route::plan::{Method, Partition, SolveOptions, route_mission_fronts, solve};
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
    // The demo's mission shape: 2 UAVs from opposite corners, 12 targets.
    let mission = draw_points(&map, 14, 40.0, &mut rng);
    let (starts, targets) = (&mission[..2], &mission[2..]);
    let mut fronts = c.benchmark_group("fronts_p0");
    fronts.sample_size(10);
    for (name, form) in [
        ("budget_10pct", P0Form::Budget { max_detour: 0.10 }),
        (
            "lambda_10",
            P0Form::Lambda {
                lambda_m_per_db: 10.0,
            },
        ),
    ] {
        fronts.bench_function(format!("2uav_12targets/{name}"), |b| {
            b.iter(|| {
                route_mission_fronts(
                    black_box(&map),
                    starts,
                    targets,
                    Partition::Kmeans,
                    form,
                    6.0,
                    &options,
                )
                .expect("front plan")
            })
        });
    }
    fronts.finish();
}

criterion_group!(route, benches);
criterion_main!(route);
