use burn::tensor::Device;
use ckmfly_package::quantise::FloatMlp;
use ckmfly_sac::model::SacModelConfig;
use ckmfly_sac::scenario::{ScenarioConfig, ScenarioPool};
use ckmfly_sac::training::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

#[test]
fn scalar_adam_descends_a_quadratic() {
    let mut adam = ScalarAdam::default();
    let mut x = 5.0;
    for _ in 0..2000 {
        x = adam.step(x, 2.0 * (x - 1.5), 0.05);
    }
    assert!((x - 1.5).abs() < 1e-2, "{x}");
}

/// An open field (no buildings, uniform −70 dBm), 240 m square, one target 40–90 m from
/// the depot: the one-waypoint task.
fn open_field_pool(missions: usize, seed: u64) -> ScenarioPool {
    use ckmfly_radio::map::RadioMap;
    use ckmfly_route::astar::FlyGrid;
    use ckmfly_sac::scenario::{CityMaps, Scenario, mission_package};
    use ckmfly_shared::grid::GridSpec;
    let truth = RadioMap {
        grid: GridSpec::square_cells(0, 0, 30, 30, 8_000),
        rss_dbm: vec![-70.0; 900],
    };
    let fly = FlyGrid {
        rows: 30,
        cols: 30,
        cell_m: 8.0,
        clear: vec![true; 900],
    };
    let city = CityMaps { seed, truth, fly };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let config = ScenarioConfig::default();
    let scenarios = (0..missions)
        .map(|_| {
            let depot = [rng.random_range(80.0..160.0), rng.random_range(80.0..160.0)];
            let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let r: f64 = rng.random_range(40.0..90.0);
            let target = [depot[0] + r * angle.cos(), depot[1] + r * angle.sin()];
            let (route, package) =
                mission_package(&city, depot, &[target], &config, &city.truth, "open field")
                    .unwrap();
            Scenario {
                city_seed: seed,
                city_index: 0,
                route,
                targets_m: vec![target],
                package,
            }
        })
        .collect();
    ScenarioPool {
        cities: vec![city],
        scenarios,
    }
}

/// A tiny SAC run on the one-waypoint task learns to fly its legs itself: untrained, the
/// leg watchdog hands most of every flight to the fallback; trained, the actor flies
/// nearly all of it and completes every validation mission.
#[test]
fn tiny_sac_learns_to_reach_one_waypoint() {
    let dir = std::env::temp_dir().join(format!("ckmfly-sac-tiny-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut config = SacConfig {
        critic_hidden: 64,
        transitions: 6_000,
        warmup: 1_000,
        updates_per_step: 4,
        batch: 128,
        buffer: 20_000,
        eval_every: 3_000,
        seed: 3,
        ..SacConfig::default()
    };
    config.env.envs = 4;
    config.env.max_disturbance_level = 0.0;
    config.env.episode_time_s = 60.0;
    let (train_pool, validation_pool) = (open_field_pool(16, 1), open_field_pool(6, 2));
    let device = Device::flex();
    let untrained = ckmfly_nn::seeded::init_seeded(&device, config.seed, || {
        SacModelConfig::new().actor(&device)
    })
    .to_float_mlp()
    .unwrap();
    let (_, _, _, untrained_share) = validate(&untrained, &validation_pool, 1).unwrap();
    let log = train_on(
        &config,
        &dir,
        false,
        (&train_pool, &validation_pool),
        |_, _| {},
    )
    .unwrap();
    let last = log.curve.last().copied().unwrap();
    assert_eq!(log.transitions, 6_000);
    assert!(
        last.validation_completion == 1.0 && last.validation_actor_share > 0.95,
        "trained: {last:?}; untrained share {untrained_share:.2}"
    );
    assert!(
        untrained_share < 0.8,
        "untrained share {untrained_share:.2}"
    );
    // The artifacts a run promises.
    for file in [
        "config.json",
        "training.json",
        "actor.safetensors",
        "actor_float.json",
        "learning_curve.png",
        "resume/critic.bpk",
        "resume/buffer.bin",
    ] {
        assert!(dir.join(file).exists(), "{file} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run stopped at a checkpoint and resumed ends with the same actor, bit for bit, as one
/// that never stopped; the resumed run's log continues the straight run's curve.
#[test]
fn a_resumed_run_continues_exactly() {
    let scratch = |name: &str| {
        let d = std::env::temp_dir().join(format!("ckmfly-sac-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    };
    let mut config = SacConfig {
        critic_hidden: 16,
        actor_hidden: 16,
        transitions: 240,
        warmup: 80,
        updates_per_step: 1,
        batch: 32,
        buffer: 1_000,
        eval_every: 120,
        seed: 5,
        ..SacConfig::default()
    };
    config.env.envs = 2;
    config.env.max_disturbance_level = 0.5;
    config.env.episode_time_s = 20.0;
    let (train_pool, validation_pool) = (open_field_pool(4, 1), open_field_pool(1, 2));
    let pools = (&train_pool, &validation_pool);
    let (straight, split) = (scratch("straight"), scratch("split"));
    let first_half = SacConfig {
        transitions: 120,
        ..config.clone()
    };
    // One thread: burn's parallel reductions then sum in one order whatever else the test
    // binary runs beside (with a shared pool they may not, run to run).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let resumed = pool.install(|| {
        train_on(&config, &straight, false, pools, |_, _| {}).unwrap();
        train_on(&first_half, &split, false, pools, |_, _| {}).unwrap();
        train_on(&config, &split, true, pools, |_, _| {}).unwrap()
    });
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(
        read(&straight, "resume/buffer.bin"),
        read(&split, "resume/buffer.bin")
    );
    let actor = |d: &Path| -> FloatMlp {
        let model = SacModelConfig::new().with_actor_hidden(16);
        load_module(model.actor(&Device::flex()), &d.join("resume/actor.bpk"))
            .unwrap()
            .to_float_mlp()
            .unwrap()
    };
    // The same random stream position, temperature and Adam moments.
    let scalars = |d: &Path| -> ResumeScalars {
        serde_json::from_slice(&read(d, "resume/state.json")).unwrap()
    };
    let (s, r) = (scalars(&straight), scalars(&split));
    assert_eq!(s, r);
    assert_eq!(actor(&straight), actor(&split));
    let straight_log: SacLog = serde_json::from_slice(&read(&straight, "training.json")).unwrap();
    assert_eq!(resumed.transitions, straight_log.transitions);
    assert_eq!(resumed.updates, straight_log.updates);
    assert_eq!(resumed.curve.len(), 2);
    for d in [straight, split] {
        let _ = std::fs::remove_dir_all(d);
    }
}
