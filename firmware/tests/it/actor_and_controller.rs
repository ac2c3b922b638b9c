//! Known-answer actor inference and controller behaviour.

use crate::common;

use ckmfly_firmware::{Controller, ControllerConfig, Mode, Sensors, control::Phase, parse};
use ckmfly_shared::schema::WeightFormat;

#[test]
fn pd_actor_known_answer() {
    let bytes = common::package(Some(common::pd_actor(WeightFormat::I8)))
        .to_bytes()
        .unwrap();
    let package = parse(&bytes).unwrap();
    let actor = package.actor().unwrap();
    let mut obs = [0i16; 12];
    obs[0] = 1024; // p̃x = 0.25
    obs[2] = 2048; // ξ̃x = 0.5
    obs[4] = 3481; // ûx = 0.85
    // Inputs: 1024/32 = 32; 2048/32 = 64; 3481/32 = 108.78 → 109.
    assert_eq!(actor.quantise_input(&obs)[..5], [32, 0, 64, 0, 109]);
    // Row 0: 64·109 − 3·64 = 6784 → /64 = 106; output 64·106/16 = 424 → 127.
    assert_eq!(actor.infer_pre_tanh(&obs), [127, 0]);
    // tanh(127/32) · 32768 = 32744.6 → 32745.
    assert_eq!(actor.infer(&obs), [32745, 0]);
    // Goal nearly abeam (ûx = 2/128): row 0: 128 − 192 < 0 → ReLU 0; row 1: 192 − 128 = 64
    // → 1; output −64/16 = −4: the damping wins.
    obs[4] = 2 * 32;
    assert_eq!(actor.infer_pre_tanh(&obs), [-4, 0]);
}

#[test]
fn every_weight_storage_gives_the_same_bits() {
    let b8 = common::package(Some(common::pd_actor(WeightFormat::I8)))
        .to_bytes()
        .unwrap();
    let b16 = common::package(Some(common::pd_actor(WeightFormat::I16)))
        .to_bytes()
        .unwrap();
    let bp = common::package(Some(common::pd_actor(WeightFormat::I16RowPairs)))
        .to_bytes()
        .unwrap();
    let (p8, p16, pp) = (
        parse(&b8).unwrap(),
        parse(&b16).unwrap(),
        parse(&bp).unwrap(),
    );
    let a8 = p8.actor().unwrap();
    let a16 = p16.actor().unwrap();
    let ap = pp.actor().unwrap();
    // The writer 4-aligns every layer's weights relative to the package start.
    for layer in &pp.payload().actor.as_ref().unwrap().layers {
        assert_eq!(
            (layer.weights.as_ptr() as usize - bp.as_ptr() as usize) % 4,
            0
        );
    }
    let mut state = 12345u32;
    for _ in 0..2000 {
        let mut obs = [0i16; 12];
        for f in obs.iter_mut() {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            *f = (state >> 16) as i16 / 4;
        }
        assert_eq!(a8.infer(&obs), a16.infer(&obs));
        assert_eq!(a8.infer(&obs), ap.infer(&obs));
    }
}

fn sensors(now_us: u64, p_m: [f32; 2], v_m_s: [f32; 2]) -> Sensors {
    Sensors {
        now_us,
        fix_time_us: now_us,
        fix_valid: true,
        position_m: p_m,
        velocity_m_s: v_m_s,
        battery_mwh: None,
    }
}

/// Double integrator at the control period; returns (final phase, ticks, captured).
fn fly(bytes: &[u8], max_ticks: u32) -> (Phase, u32, u16, Vec<Mode>) {
    let package = parse(bytes).unwrap();
    let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
    let (mut p, mut v) = ([20.0f32, 20.0], [0.0f32, 0.0]);
    let dt = 0.05f32;
    let mut modes = Vec::new();
    for tick in 0..max_ticks {
        let cmd = controller.step(&sensors(tick as u64 * 50_000, p, v));
        modes.push(cmd.mode);
        let a = [
            cmd.accel_mm_s2[0] as f32 / 1000.0,
            cmd.accel_mm_s2[1] as f32 / 1000.0,
        ];
        for k in 0..2 {
            p[k] += v[k] * dt + 0.5 * a[k] * dt * dt;
            v[k] += a[k] * dt;
        }
        assert!(
            (v[0] * v[0] + v[1] * v[1]).sqrt() <= 10.0 + 0.01,
            "speed limit at tick {tick}"
        );
        if cmd.phase == Phase::Done {
            return (cmd.phase, tick, controller.captured(), modes);
        }
    }
    (controller.phase(), max_ticks, controller.captured(), modes)
}

#[test]
fn fallback_completes_the_mission_without_an_actor() {
    let bytes = common::package(None).to_bytes().unwrap();
    let (phase, ticks, captured, modes) = fly(&bytes, 6_000);
    assert_eq!(phase, Phase::Done);
    assert_eq!(captured, 3);
    assert!(
        modes
            .iter()
            .all(|m| matches!(m, Mode::Fallback | Mode::Brake))
    );
    // ≈ 1.3 km at ≤ 10 m/s: at least 130 s = 2600 ticks, and well under 300 s.
    assert!((2_600..6_000).contains(&ticks), "{ticks} ticks");
}

#[test]
fn known_actor_flies_the_mission() {
    let bytes = common::package(Some(common::pd_actor(WeightFormat::I16)))
        .to_bytes()
        .unwrap();
    let (phase, _ticks, captured, modes) = fly(&bytes, 8_000);
    assert_eq!(phase, Phase::Done);
    assert_eq!(captured, 3);
    let actor_ticks = modes.iter().filter(|m| **m == Mode::Actor).count();
    assert!(
        actor_ticks > modes.len() / 2,
        "actor flew {actor_ticks} of {} ticks",
        modes.len()
    );
}

#[test]
fn watchdog_falls_back_when_the_actor_makes_no_progress() {
    let mut actor = common::pd_actor(WeightFormat::I8);
    for layer in &mut actor.layers {
        layer.weights.iter_mut().for_each(|w| *w = 0);
    }
    let bytes = common::package(Some(actor)).to_bytes().unwrap();
    let (phase, _, captured, modes) = fly(&bytes, 12_000);
    assert_eq!(modes[0], Mode::Actor);
    // Progress timeout is 8 s = 160 ticks: the fallback takes over and finishes.
    assert_eq!(modes[200], Mode::Fallback);
    assert_eq!((phase, captured), (Phase::Done, 3));
}

#[test]
fn invalid_sensors_hold_and_brake() {
    let bytes = common::package(None).to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
    // On the depot (20, 20) m, where the aircraft powers up.
    let good = controller.step(&sensors(0, [20.0, 20.0], [4.0, 0.0]));
    assert_eq!(good.mode, Mode::Fallback);
    let mut nan = sensors(50_000, [f32::NAN, 20.0], [4.0, 0.0]);
    let held = controller.step(&nan);
    assert_eq!(held.mode, Mode::Hold);
    assert!(held.accel_mm_s2[0] < 0, "brakes against the last velocity");
    nan.position_m[0] = 20.0;
    nan.fix_time_us = 0; // now stale: 400 ms > 300 ms timeout
    nan.now_us = 400_000;
    assert_eq!(controller.step(&nan).mode, Mode::Hold);
    // The dead-reckoned velocity decays: repeated holds brake less and less.
    let mut last = i32::MIN;
    for tick in 0..80u64 {
        nan.now_us = 450_000 + tick * 50_000;
        let a = controller.step(&nan).accel_mm_s2[0];
        assert!(a >= last);
        last = a;
    }
    // Clamped at a_max for ~1.2 s, then exponential at 2 /s: below 0.05 m/s² after 4 s.
    assert!(last > -50, "{last}");
}

#[test]
fn capture_advances_and_no_such_uav_is_none() {
    let bytes = common::package(None).to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    assert!(Controller::new(&package, 1, ControllerConfig::default()).is_err());
    // Powered up inside the first waypoint's capture radius (the depot moved there).
    let mut near_first = common::package(None);
    near_first.uavs[0].depot_mm = [395_000, 97_000];
    let bytes = near_first.to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
    let cmd = controller.step(&sensors(0, [395.0, 97.0], [0.0, 0.0]));
    assert_eq!(cmd.target, 1);
    assert_eq!(cmd.phase, Phase::Transit);
}

#[test]
fn a_first_fix_far_from_the_depot_is_refused_until_the_reset_time() {
    let bytes = common::package(None).to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let config = ControllerConfig::default();
    let mut controller = Controller::new(&package, 0, config).unwrap();
    // A multipath fix 40 m from the depot (20, 20) m while the aircraft stands on it.
    let refused = controller.step(&sensors(0, [60.0, 20.0], [0.0, 0.0]));
    assert_eq!(refused.mode, Mode::Hold);
    assert!(
        refused
            .failsafe
            .contains(ckmfly_firmware::Failsafe::GnssRejected)
    );
    // The true fix is taken at once.
    let taken = controller.step(&sensors(50_000, [20.5, 20.0], [0.0, 0.0]));
    assert_eq!(taken.mode, Mode::Fallback);
    // A controller started elsewhere takes its fixes once they disagree for the reset time.
    let mut elsewhere = Controller::new(&package, 0, config).unwrap();
    let reset_us = config.gnss_reset_us as u64;
    let mut now = 0;
    while now < reset_us {
        assert_eq!(
            elsewhere.step(&sensors(now, [60.0, 20.0], [0.0, 0.0])).mode,
            Mode::Hold
        );
        now += 50_000;
    }
    assert_eq!(
        elsewhere.step(&sensors(now, [60.0, 20.0], [0.0, 0.0])).mode,
        Mode::Fallback
    );
}

proptest::proptest! {
    #[test]
    fn controller_never_panics_and_respects_a_max(
        ticks in proptest::collection::vec((proptest::num::f32::ANY, proptest::num::f32::ANY, -30.0f32..30.0, -30.0f32..30.0, proptest::bool::ANY, 0u64..1_000_000), 1..60)
    ) {
        let bytes = common::package(Some(common::pd_actor(WeightFormat::I8))).to_bytes().unwrap();
        let package = parse(&bytes).unwrap();
        let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
        for (i, (x, y, vx, vy, valid, age)) in ticks.into_iter().enumerate() {
            let now = 1_000_000 + i as u64 * 50_000;
            let s = Sensors { now_us: now, fix_time_us: now - age, fix_valid: valid, position_m: [x, y], velocity_m_s: [vx, vy], battery_mwh: None };
            let cmd = controller.step(&s);
            let n = ckmfly_shared::fixed::norm2(cmd.accel_mm_s2);
            proptest::prop_assert!(n <= 3_000, "‖a‖ = {}", n);
        }
    }
}

#[test]
fn actor_decides_every_period_and_holds_its_action_in_between() {
    use ckmfly_firmware::StepRequest;
    let bytes = common::package(None).to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let config = ControllerConfig::default();
    let period = config.actor_period_ticks as u64;
    assert!(period > 1);
    let mut controller = Controller::with_external_actor(&package, 0, config).unwrap();
    let mut decisions = Vec::new();
    let mut commands = Vec::new();
    for tick in 0..3 * period {
        let s = sensors(tick * 50_000, [20.0, 20.0], [0.0, 0.0]);
        let command = match controller.begin_step(&s) {
            StepRequest::Action(request) => {
                decisions.push(tick);
                // A different action at every decision: the held ticks must repeat it.
                let a = (tick as i16 + 1) * 1000;
                controller.finish_step(&request, Some([a, 0]))
            }
            StepRequest::Ready(command) => command,
        };
        assert_eq!(command.mode, Mode::Actor);
        commands.push(command.accel_mm_s2[0]);
    }
    assert_eq!(decisions, vec![0, period, 2 * period]);
    for (tick, a) in commands.iter().enumerate() {
        let decided_at = tick as u64 / period * period;
        assert_eq!(*a, commands[decided_at as usize], "tick {tick}");
    }
    assert_ne!(commands[0], commands[period as usize]);
}
