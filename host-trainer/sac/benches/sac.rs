//! SAC environment throughput: one vectorised step (8 slots, one decision each = 4 control
//! ticks of firmware controller + HIL plant per slot) with random actions, on two training
//! cities. `cargo bench -p ckmfly-sac --bench sac`. Update throughput is measured by the
//! training run itself (`updates_per_s` in models/sac/training.json).

use std::hint::black_box;

use ckmfly_sac::TRAIN_SEED_BASE;
use ckmfly_sac::env::{EnvConfig, VecEnv};
use ckmfly_sac::scenario::{ScenarioConfig, ScenarioPool};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn benches(c: &mut Criterion) {
    let pool = ScenarioPool::build(
        TRAIN_SEED_BASE..TRAIN_SEED_BASE + 2,
        &ScenarioConfig::default(),
        1,
    )
    .expect("scenario pool");
    let mut env = VecEnv::new(&pool, EnvConfig::default(), 2).expect("env");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    c.bench_function("vec_env_step/8_slots_random_actions", |b| {
        b.iter(|| {
            let actions: Vec<[f32; 2]> = (0..env.len())
                .map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)])
                .collect();
            black_box(env.step(&actions).expect("step"))
        })
    });
}

criterion_group!(sac, benches);
criterion_main!(sac);
