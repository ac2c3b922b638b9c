//! Host timings of the flight code (the same code the aircraft runs; instruction counts on the
//! Cortex-M4 come from the QEMU target check). `cargo bench -p ckmfly-hil --bench control_step`.

use ckmfly_firmware::{Controller, ControllerConfig, Sensors, parse};
use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};

const DEMO: &[u8] = include_bytes!("../assets/demo.ckmf");
const BENCH: &[u8] = include_bytes!("../assets/bench_actor.ckmf");

fn sensors(t: u64) -> Sensors {
    Sensors {
        now_us: t,
        fix_time_us: t,
        fix_valid: true,
        position_m: [120.0, 200.0],
        velocity_m_s: [3.0, -1.0],
        battery_mwh: Some(100_000),
    }
}

fn benches(c: &mut Criterion) {
    c.bench_function("parse/bench_package_16kB", |b| {
        b.iter(|| parse(black_box(BENCH)).is_ok())
    });
    let bench = parse(BENCH).expect("shipped bench package parses");
    let actor = bench.actor().expect("bench package has an actor");
    let obs = [
        1000i16, 2000, 300, -200, 3000, 1500, 900, 2500, 2400, 2300, 2000, 1800,
    ];
    c.bench_function("infer/12-64-64-2", |b| {
        b.iter(|| actor.infer(black_box(&obs)))
    });
    // A fresh controller per iteration: a static bench position would otherwise trip the
    // progress watchdog and time the fallback instead of the actor.
    let fresh = || Controller::new(&bench, 0, ControllerConfig::default()).expect("UAV 0");
    c.bench_function("step/actor", |b| {
        b.iter_batched(
            fresh,
            |mut controller| controller.step(black_box(&sensors(50_000))),
            BatchSize::SmallInput,
        )
    });
    let mut t = 0u64;
    let demo = parse(DEMO).expect("shipped demo package parses");
    let mut fallback = Controller::new(&demo, 0, ControllerConfig::default()).expect("UAV 0");
    c.bench_function("step/fallback", |b| {
        b.iter(|| {
            t += 50_000;
            fallback.step(black_box(&sensors(t)))
        })
    });
}

criterion_group!(control, benches);
criterion_main!(control);
