//! The flight envelope holds whatever the actor commands: arbitrary int8 action sequences,
//! flown through the firmware controller in the HIL with wind up to the fault campaign's
//! envelope, never enter a no-fly cell, never leave the fence and never exceed a_max.

use ckmfly_firmware::signature::parse_unverified;
use ckmfly_firmware::{Failsafe, StepRequest};
use ckmfly_hil::demo::{DEMO_PACKAGE, demo_truth};
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::faults::FaultRanges;
use ckmfly_hil::flight::{ActorSource, Flight, FlightOptions};
use ckmfly_hil::score::{RunConfig, RunScore};
use proptest::prelude::*;

/// Flies UAV `uav` of the demo mission for at most `max_time_s`, the actor's k-th decision
/// being `actions[k % len]` (int8 per axis, as the network's output before the tanh table
/// would be, here taken straight as a fraction of a_max).
fn fly_sequence(
    uav: usize,
    actions: &[(i8, i8)],
    disturbances: Disturbances,
    max_time_s: f64,
    seed: u64,
) -> RunScore {
    let truth = demo_truth().unwrap();
    let package = parse_unverified(DEMO_PACKAGE).unwrap();
    let config = RunConfig {
        uav,
        seed,
        max_time_s,
        disturbances,
        ..RunConfig::default()
    };
    let options = FlightOptions {
        actor: ActorSource::External,
        record_trace: false,
    };
    let mut flight = Flight::new(&package, &truth, &config, options).unwrap();
    let mut decision = 0usize;
    loop {
        let sensors = flight.sense();
        let command = match flight.controller.begin_step(&sensors) {
            StepRequest::Ready(command) => command,
            StepRequest::Action(request) => {
                let (x, y) = actions[decision % actions.len()];
                decision += 1;
                let q15 = [(x as i16) << 8, (y as i16) << 8];
                flight.controller.finish_step(&request, Some(q15))
            }
        };
        if flight.apply(sensors, command) {
            break;
        }
    }
    flight.score()
}

/// Wind of `speed_m_s` from `angle_rad` with the campaign's strongest turbulence and gusts,
/// the slowest actuators and the latest fixes.
fn windy(speed_m_s: f64, angle_rad: f64) -> Disturbances {
    let ranges = FaultRanges::default();
    Disturbances {
        wind_mean_m_s: [speed_m_s * angle_rad.cos(), speed_m_s * angle_rad.sin()],
        turbulence_sigma_m_s: ranges.turbulence_max_m_s,
        turbulence_tau_s: 2.0,
        gust_peak_m_s: ranges.gust_peak_max_m_s,
        gust_rate_per_s: 0.05,
        gust_length_s: 3.0,
        latency_ticks: ranges.latency_ticks.1,
        fix_latency_ticks: ranges.fix_latency_ticks.1,
        ..Disturbances::NONE
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn no_action_sequence_leaves_the_envelope(
        actions in proptest::collection::vec(any::<(i8, i8)>(), 1..64),
        wind_m_s in 0.0..=8.0f64,
        angle in 0.0..std::f64::consts::TAU,
        uav in 0usize..2,
        seed in 0u64..1_000,
    ) {
        let s = fly_sequence(uav, &actions, windy(wind_m_s, angle), 180.0, seed);
        prop_assert_eq!(
            (s.no_fly_entries, s.geofence_exits, s.accel_violations),
            (0, 0, 0),
            "{:?}",
            s
        );
    }
}

#[test]
fn full_thrust_toward_each_edge_is_stopped_at_the_fence() {
    // Bang-bang at the fence in the strongest wind of the envelope, blowing the same way.
    for (k, action) in [(127, 0), (-128, 0), (0, 127), (0, -128), (127, 127)]
        .into_iter()
        .enumerate()
    {
        let angle = (action.1 as f64).atan2(action.0 as f64);
        let s = fly_sequence(k % 2, &[action], windy(8.0, angle), 240.0, k as u64);
        assert_eq!(
            (s.no_fly_entries, s.geofence_exits, s.accel_violations),
            (0, 0, 0),
            "{action:?}: {s:?}"
        );
    }
}

#[test]
fn wind_beyond_the_envelope_raises_the_wind_failsafe() {
    // 23 m/s: drag takes 2.8 of the 3 m/s² a_max, far less than the guard needs.
    let s = fly_sequence(0, &[(0, 0)], windy(23.0, 0.7), 120.0, 3);
    assert!(s.failsafes.ticks_of(Failsafe::WindReturn) > 0, "{s:?}");
    // In the envelope it stays quiet.
    let s = fly_sequence(0, &[(0, 0)], windy(8.0, 0.7), 120.0, 3);
    assert_eq!(s.failsafes.ticks_of(Failsafe::WindReturn), 0, "{s:?}");
}
