//! The leg fronts and P0 over them for a 2-UAV, 12-target mission on a procedural planning map
//! (aim: ≤ 0.5 s). `cargo bench -p ckmfly-fronts --bench fronts`.

use std::hint::black_box;

use ckmfly_fronts::mission::route_mission_fronts;
use ckmfly_fronts::p0::P0Form;
use ckmfly_radio::procedural::procedural_map;
use ckmfly_route::instances::{draw_points, uniform_instance};
use ckmfly_route::plan::{Partition, SolveOptions};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn benches(c: &mut Criterion) {
    // The draws of `ckmfly-route`'s bench before its mission, so the mission is the one the
    // timings in BENCHMARKS.md were taken on.
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    let _ = (
        uniform_instance(25, &mut rng),
        uniform_instance(12, &mut rng),
    );
    let map = procedural_map(1_000_003);
    let _ = draw_points(&map, 25, 24.0, &mut rng);
    let options = SolveOptions {
        time_limit: None,
        ..SolveOptions::default()
    };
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

criterion_group!(fronts, benches);
criterion_main!(fronts);
