//! Flight-grade hardening: packages an attacker would write (CRCs recomputed after editing),
//! arithmetic at the corners of the bounds, the no-fly guard under adversarial commands, and
//! every failsafe. Each case here was accepted, overflowed or misflew before the hardening.

use crate::common;

use ckmfly_firmware::bounds;
use ckmfly_firmware::control::Phase;
use ckmfly_firmware::{
    Command, Controller, ControllerConfig, Failsafe, GridProblem, Mode, PackageError, PlanProblem,
    PointProblem, Sensors, parse,
};
use ckmfly_shared::fixed::norm2;
use ckmfly_shared::grid::GridSpec;
use ckmfly_shared::header::{HEADER_LEN, Header};
use ckmfly_shared::owned::OwnedPackage;
use ckmfly_shared::schema::{NO_FLY_CODE, WaypointKind, WeightFormat};

fn rejects(patch: impl Fn(&mut OwnedPackage)) -> PackageError {
    let mut owned = common::package(Some(common::pd_actor(WeightFormat::I8)));
    patch(&mut owned);
    parse(&owned.to_bytes().unwrap()).unwrap_err()
}

fn plan(problem: PlanProblem) -> PackageError {
    PackageError::BadUavPlan { uav: 0, problem }
}

#[test]
fn overflowing_grid_and_limits_are_refused() {
    // The attack of the issue: a 2 × 2 grid spanning ±2.1e9 mm and a_max ≈ 1.55e9 mm/s²
    // overflowed 2·a_max·d in the fallback (then isqrt panicked) and the fence test.
    let huge = GridSpec {
        x_min_mm: -2_100_000_000,
        y_min_mm: -2_100_000_000,
        x_max_mm: 2_100_000_000,
        y_max_mm: 2_100_000_000,
        rows: 2,
        cols: 2,
    };
    let err = rejects(|p| {
        p.ckm.grid = huge;
        p.ckm.tile_rows = 1;
        p.ckm.tile_cols = 1;
        p.ckm.codes_row_major = vec![100; 4];
        p.uavs[0].accel_max_mm_s2 = 1_550_000_000;
    });
    assert_eq!(err, PackageError::BadGrid(GridProblem::CoordinateRange));
    assert_eq!(
        rejects(|p| p.uavs[0].accel_max_mm_s2 = 1_550_000_000),
        plan(PlanProblem::AccelMax)
    );
    assert_eq!(
        rejects(|p| p.uavs[0].speed_max_mm_s = i32::MAX),
        plan(PlanProblem::SpeedMax)
    );
    assert_eq!(
        rejects(|p| p.uavs[0].capture_radius_mm = i32::MAX),
        plan(PlanProblem::CaptureRadius)
    );
    assert_eq!(
        rejects(|p| p.uavs[0].altitude_mm = -5),
        plan(PlanProblem::Altitude)
    );
}

#[test]
fn a_span_beyond_i32_no_longer_gives_a_negative_cell() {
    // 4.2e9 mm over one cell: the i64 quotient cast to i32 was negative, so the fence and the
    // look-ahead pointed backwards. It now saturates, and the parser refuses the grid.
    let g = GridSpec {
        x_min_mm: -2_100_000_000,
        y_min_mm: 0,
        x_max_mm: 2_100_000_000,
        y_max_mm: 8_000,
        rows: 2,
        cols: 2,
    };
    assert!(g.cell_x_mm() > 0);
    assert_eq!(g.cell_x_mm(), i32::MAX);
    let err = rejects(|p| {
        p.ckm.grid = GridSpec {
            x_min_mm: -400_000_000,
            x_max_mm: 400_000_000,
            ..p.ckm.grid
        };
    });
    assert_eq!(err, PackageError::BadGrid(GridProblem::CellSize));
    let err = rejects(|p| {
        p.ckm.grid = GridSpec::square_cells(0, 0, 64, 64, 50);
    });
    assert_eq!(err, PackageError::BadGrid(GridProblem::CellSize));
}

#[test]
fn points_in_no_fly_cells_or_the_fence_margin_are_refused() {
    // The no-fly block of the test map covers rows and columns 28..34 (8 m cells).
    assert_eq!(
        rejects(|p| p.uavs[0].waypoints_mm[1] = [250_000, 250_000]),
        plan(PlanProblem::Waypoint {
            index: 1,
            problem: PointProblem::NoFly
        })
    );
    assert_eq!(
        rejects(|p| p.uavs[0].depot_mm = [250_000, 250_000]),
        plan(PlanProblem::Depot(PointProblem::NoFly))
    );
    let margin = bounds::POINT_CLEARANCE_MM;
    assert_eq!(
        rejects(|p| p.uavs[0].waypoints_mm[0] = [margin - 1, 100_000]),
        plan(PlanProblem::Waypoint {
            index: 0,
            problem: PointProblem::InFenceMargin
        })
    );
    assert_eq!(
        rejects(|p| p.uavs[0].waypoints_mm[0] = [512_000 - margin + 1, 100_000]),
        plan(PlanProblem::Waypoint {
            index: 0,
            problem: PointProblem::InFenceMargin
        })
    );
    // Exactly at the clearance is accepted.
    let mut owned = common::package(None);
    owned.uavs[0].waypoints_mm[0] = [margin, 512_000 - margin];
    assert!(parse(&owned.to_bytes().unwrap()).is_ok());
}

#[test]
fn tanh_tables_that_are_not_squashing_functions_are_refused() {
    let cases: [fn(&mut Vec<i16>); 3] = [
        |t| t.swap(10, 200),                                         // not monotone
        |t| t.iter_mut().for_each(|v| *v = v.saturating_add(4_000)), // pushes at zero output
        |t| t.iter_mut().for_each(|v| *v = -*v),                     // inverted
    ];
    for (i, corrupt) in cases.iter().enumerate() {
        let err = rejects(|p| corrupt(&mut p.actor.as_mut().unwrap().tanh_lut_q15));
        assert_eq!(err, PackageError::BadTanhTable, "case {i}");
    }
}

#[test]
fn ckm_scale_out_of_bounds_is_refused() {
    assert_eq!(
        rejects(|p| p.ckm.dbm_offset_cdb = i32::MIN),
        PackageError::BadQuantisation
    );
    assert_eq!(
        rejects(|p| p.ckm.dbm_step_cdb = u16::MAX),
        PackageError::BadQuantisation
    );
    assert_eq!(
        rejects(|p| p.ckm.quality_ceil_cdb = i32::MAX),
        PackageError::BadQuantisation
    );
}

#[test]
fn a_bad_controller_config_is_refused() {
    let bytes = common::package(None).to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let configs = [
        ControllerConfig {
            reaction_us: u32::MAX,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            geofence_margin_mm: bounds::POINT_CLEARANCE_MM + 1,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            velocity_gain_q12: 0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            actor_period_ticks: 0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            battery_land_mwh: 20_000,
            battery_reserve_mwh: 10_000,
            ..ControllerConfig::default()
        },
    ];
    for (i, config) in configs.into_iter().enumerate() {
        assert!(
            matches!(
                Controller::new(&package, 0, config),
                Err(ckmfly_firmware::SetupError::Config(_))
            ),
            "case {i}"
        );
    }
}

/// First-order actuator lag (80 ms) on a point mass at the control period, 10 substeps: close
/// to the HIL plant, without its disturbances.
struct Sim {
    p_m: [f64; 2],
    v_m_s: [f64; 2],
    a_m_s2: [f64; 2],
    now_us: u64,
    /// Disturbance acceleration (wind) added to the actuators' (m/s²).
    drift_m_s2: [f64; 2],
}

impl Sim {
    fn at(p_m: [f64; 2]) -> Self {
        Sim {
            p_m,
            v_m_s: [0.0; 2],
            a_m_s2: [0.0; 2],
            now_us: 0,
            drift_m_s2: [0.0; 2],
        }
    }

    fn sensors(&self) -> Sensors {
        Sensors {
            now_us: self.now_us,
            fix_time_us: self.now_us,
            fix_valid: true,
            position_m: [self.p_m[0] as f32, self.p_m[1] as f32],
            velocity_m_s: [self.v_m_s[0] as f32, self.v_m_s[1] as f32],
            battery_mwh: None,
        }
    }

    fn apply(&mut self, command: &Command, period_us: u64) {
        let dt = period_us as f64 * 1e-6 / 10.0;
        for _ in 0..10 {
            for k in 0..2 {
                let target = command.accel_mm_s2[k] as f64 / 1000.0;
                self.a_m_s2[k] += (target - self.a_m_s2[k]) * (dt / 0.08).min(1.0);
                self.v_m_s[k] += (self.a_m_s2[k] + self.drift_m_s2[k]) * dt;
                self.p_m[k] += self.v_m_s[k] * dt;
            }
        }
        self.now_us += period_us;
    }
}

fn no_fly_at(owned: &OwnedPackage, p_m: [f64; 2]) -> bool {
    let g = owned.ckm.grid;
    let (x, y) = ((p_m[0] * 1000.0) as i32, (p_m[1] * 1000.0) as i32);
    let (row, col) = (g.row_of(y) as usize, g.col_of(x) as usize);
    owned.ckm.codes_row_major[row * g.cols as usize + col] == NO_FLY_CODE
}

/// An actor that always commands a fixed direction at full a_max (its output layer saturates):
/// the worst case for the guard.
fn pushing_actor(direction: [i8; 2]) -> ckmfly_shared::owned::OwnedActor {
    let mut actor = common::pd_actor(WeightFormat::I8);
    let last = actor.layers.last_mut().unwrap();
    last.weights.iter_mut().for_each(|w| *w = 0);
    last.biases = vec![direction[0] as i32 * 100_000, direction[1] as i32 * 100_000];
    actor
}

#[test]
fn the_no_fly_guard_stops_an_actor_that_pushes_into_a_building() {
    // From every side of the block and the diagonals, at full a_max toward it.
    let starts = [
        ([150.0, 250.0], [1, 0]),
        ([350.0, 250.0], [-1, 0]),
        ([250.0, 150.0], [0, 1]),
        ([250.0, 350.0], [0, -1]),
        ([150.0, 150.0], [1, 1]),
        ([350.0, 160.0], [-1, 1]),
        ([150.0, 200.0], [1, 1]),
    ];
    for (start, direction) in starts {
        let mut owned = common::package(Some(pushing_actor(direction)));
        owned.uavs[0].depot_mm = [(start[0] * 1000.0) as i32, (start[1] * 1000.0) as i32];
        // A goal behind the block keeps the actor flying (it never captures it).
        owned.uavs[0].waypoints_mm = vec![[
            (500.0 - start[0] * 0.9) as i32 * 1000,
            (500.0 - start[1] * 0.9) as i32 * 1000,
        ]];
        owned.uavs[0].waypoint_kinds = vec![WaypointKind::Target];
        let bytes = owned.to_bytes().unwrap();
        let package = parse(&bytes).unwrap();
        let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
        let mut sim = Sim::at(start);
        let mut guarded = 0;
        for tick in 0..2_000 {
            let command = controller.step(&sim.sensors());
            if command.limits.0 & ckmfly_firmware::control::LimitFlags::NO_FLY != 0 {
                guarded += 1;
            }
            sim.apply(&command, 50_000);
            assert!(
                !no_fly_at(&owned, sim.p_m),
                "entered the block from {start:?} at tick {tick}: {:?}",
                sim.p_m
            );
        }
        assert!(guarded > 0, "guard never acted from {start:?}");
    }
}

#[test]
fn the_no_fly_guard_holds_against_erratic_commands() {
    // Saturated commands that flip direction every decision, near the block, many seeds.
    let mut state = 99u32;
    for seed in 0..40 {
        let mut owned = common::package(None);
        let angle = seed as f64 * 0.7;
        let start = [250.0 + 60.0 * angle.cos(), 250.0 + 60.0 * angle.sin()];
        owned.uavs[0].depot_mm = [(start[0] * 1000.0) as i32, (start[1] * 1000.0) as i32];
        let bytes = owned.to_bytes().unwrap();
        let package = parse(&bytes).unwrap();
        let mut controller =
            Controller::with_external_actor(&package, 0, ControllerConfig::default()).unwrap();
        let mut sim = Sim::at(start);
        for tick in 0..1_500 {
            let command = match controller.begin_step(&sim.sensors()) {
                ckmfly_firmware::StepRequest::Ready(c) => c,
                ckmfly_firmware::StepRequest::Action(request) => {
                    state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    let a = [(state >> 16) as i16, (state & 0xFFFF) as i16];
                    controller.finish_step(&request, Some(a.map(|v| v.signum() * 32_767)))
                }
            };
            sim.apply(&command, 50_000);
            assert!(
                !no_fly_at(&owned, sim.p_m),
                "seed {seed} entered the block at tick {tick}: {:?}",
                sim.p_m
            );
        }
    }
}

/// Flies the test package with the fallback through `sensors_at`, a hook that may corrupt
/// the sensors of a tick; returns every command.
fn fly_with(
    owned: &OwnedPackage,
    ticks: u32,
    mut sensors_at: impl FnMut(u32, Sensors) -> Sensors,
) -> Vec<Command> {
    let bytes = owned.to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
    let depot = owned.uavs[0].depot_mm;
    let mut sim = Sim::at([depot[0] as f64 / 1000.0, depot[1] as f64 / 1000.0]);
    let mut commands = Vec::new();
    for tick in 0..ticks {
        let command = controller.step(&sensors_at(tick, sim.sensors()));
        sim.apply(&command, 50_000);
        commands.push(command);
        if matches!(command.phase, Phase::Done) {
            break;
        }
        if command.phase == Phase::Land && norm2(command.accel_mm_s2) == 0 {
            break;
        }
    }
    commands
}

fn raised(commands: &[Command], failsafe: Failsafe) -> Option<usize> {
    commands.iter().position(|c| c.failsafe.contains(failsafe))
}

#[test]
fn a_long_hold_returns_home_and_a_longer_one_lands() {
    let owned = common::package(None);
    let config = ControllerConfig::default();
    let ticks_of = |us: u32| (us / 50_000) as usize;
    // Fix lost from tick 400 for 8 s, then back: the waypoints are abandoned, home is reached.
    let lost = 400..400 + ticks_of(8_000_000) as u32;
    let commands = fly_with(&owned, 12_000, |tick, mut s| {
        if lost.contains(&tick) {
            s.fix_valid = false;
        }
        s
    });
    let at = raised(&commands, Failsafe::HoldReturn).expect("hold return raised");
    assert_eq!(at, 400 + ticks_of(config.hold_return_us));
    assert!(commands[at..].iter().all(|c| c.phase != Phase::Transit));
    let last = commands.last().unwrap();
    assert_eq!(last.phase, Phase::Done);
    assert!(
        last.target < 3,
        "abandoned waypoints: target {}",
        last.target
    );
    // Lost for good: it lands after hold_land_us.
    let commands = fly_with(&owned, 3_000, |tick, mut s| {
        if tick >= 400 {
            s.fix_valid = false;
        }
        s
    });
    let land = raised(&commands, Failsafe::HoldLand).expect("hold land raised");
    assert_eq!(land, 400 + ticks_of(config.hold_land_us));
    assert!(
        commands[land..]
            .iter()
            .all(|c| c.phase == Phase::Land && c.mode == Mode::Hold)
    );
}

#[test]
fn an_unreachable_waypoint_is_skipped_and_reported() {
    // A flyable cell walled in by no-fly cells: the guard keeps the aircraft out, so the
    // waypoint cannot be captured; before, the aircraft hovered at the wall forever.
    let mut owned = common::package(None);
    let cols = 64;
    for row in 9..14 {
        for col in 40..45 {
            owned.ckm.codes_row_major[row * cols + col] = NO_FLY_CODE;
        }
    }
    owned.ckm.codes_row_major[11 * cols + 42] = 120;
    owned.uavs[0].waypoints_mm = vec![[42 * 8_000 + 4_000, 11 * 8_000 + 4_000], [300_000, 400_000]];
    owned.uavs[0].waypoint_kinds = vec![WaypointKind::Target; 2];
    let commands = fly_with(&owned, 20_000, |_, s| s);
    let skip = raised(&commands, Failsafe::WaypointSkipped).expect("skip raised");
    assert_eq!(commands[skip].target, 1);
    let last = commands.last().unwrap();
    assert_eq!(last.phase, Phase::Done);
    assert_eq!(last.skipped, 1);
}

#[test]
fn a_return_leg_that_cannot_be_flown_in_time_lands() {
    // Wind picks up after the last capture: 2.99 of the 3 m/s² go into holding against it, so
    // the way home crawls past its deadline and the aircraft lands instead of hovering.
    let mut owned = common::package(None);
    owned.uavs[0].waypoints_mm = vec![[20_000, 220_000]];
    owned.uavs[0].waypoint_kinds = vec![WaypointKind::Target];
    let bytes = owned.to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
    let mut sim = Sim::at([20.0, 20.0]);
    let mut commands = Vec::new();
    for _ in 0..20_000 {
        let command = controller.step(&sim.sensors());
        if command.phase == Phase::Return {
            sim.drift_m_s2 = [0.0, 2.99];
        }
        sim.apply(&command, 50_000);
        commands.push(command);
        if matches!(command.phase, Phase::Done | Phase::Land) {
            break;
        }
    }
    let land = raised(&commands, Failsafe::ReturnTimeoutLand).expect("return timeout");
    assert_eq!(commands[land].phase, Phase::Land);
    assert_eq!(controller.captured(), 1);
}

#[test]
fn a_gnss_jump_is_rejected_then_accepted_if_it_persists() {
    let owned = common::package(None);
    // One tick jumps 40 m: rejected, the controller holds for that tick.
    let commands = fly_with(&owned, 600, |tick, mut s| {
        if tick == 300 {
            s.position_m[0] += 40.0;
        }
        s
    });
    assert_eq!(raised(&commands, Failsafe::GnssRejected), Some(300));
    assert_eq!(commands[300].mode, Mode::Hold);
    assert_ne!(commands[301].mode, Mode::Hold);
    // A persistent offset (the receiver was right after all) is accepted after the reset time.
    let commands = fly_with(&owned, 1_000, |tick, mut s| {
        if tick >= 300 {
            s.position_m[1] += 60.0;
        }
        s
    });
    let rejected = commands
        .iter()
        .filter(|c| c.failsafe.contains(Failsafe::GnssRejected))
        .count();
    let reset_ticks = (ControllerConfig::default().gnss_reset_us / 50_000) as usize;
    assert_eq!(rejected, reset_ticks);
    assert_ne!(commands[300 + reset_ticks].mode, Mode::Hold);
}

#[test]
fn low_battery_returns_home_and_critical_battery_lands() {
    let owned = common::package(None);
    // 0.2 Wh per second drawn from 25 Wh: the return starts when the reserve plus the way
    // home no longer fits.
    let commands = fly_with(&owned, 12_000, |tick, mut s| {
        s.battery_mwh = Some(25_000u32.saturating_sub(tick * 10));
        s
    });
    let at = raised(&commands, Failsafe::LowBatteryReturn).expect("return raised");
    assert!(commands[at..].iter().all(|c| c.phase != Phase::Transit));
    assert_eq!(commands.last().unwrap().phase, Phase::Done);
    let commands = fly_with(&owned, 2_000, |_, mut s| {
        s.battery_mwh = Some(ControllerConfig::default().battery_land_mwh - 1);
        s
    });
    assert_eq!(raised(&commands, Failsafe::LowBatteryLand), Some(0));
    assert!(commands.iter().all(|c| c.phase == Phase::Land));
}

/// A package at the corners of every bound: area at +500 km, 100 m cells, 100 km wide,
/// a_max and ξ_max at their maxima, the largest capture radius and period.
fn corner_package() -> OwnedPackage {
    let mut owned = common::package(Some(common::pd_actor(WeightFormat::I16RowPairs)));
    let cell = 100_000;
    let origin = bounds::COORD_ABS_MAX_MM - 64 * cell;
    owned.ckm.grid = GridSpec::square_cells(origin, -bounds::COORD_ABS_MAX_MM, 64, 64, cell);
    let at = |x: i32, y: i32| [origin + x * cell, -bounds::COORD_ABS_MAX_MM + y * cell];
    let plan = &mut owned.uavs[0];
    plan.depot_mm = at(2, 2);
    plan.waypoints_mm = vec![at(50, 12), at(12, 50), at(60, 60)];
    plan.waypoint_kinds = vec![
        WaypointKind::Target,
        WaypointKind::Via,
        WaypointKind::Target,
    ];
    plan.accel_max_mm_s2 = bounds::ACCEL_MAX_MM_S2.1;
    plan.speed_max_mm_s = bounds::SPEED_MAX_MM_S.1;
    plan.capture_radius_mm = bounds::CAPTURE_RADIUS_MM.1;
    plan.control_period_us = bounds::CONTROL_PERIOD_US.1;
    plan.altitude_mm = bounds::ALTITUDE_MM.1;
    owned
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]

    /// Arbitrary sensors (NaN, infinities, stale, jumps, any battery) on the corner package:
    /// tests run with overflow checks, so any overflow would fail here.
    #[test]
    fn corner_package_is_total_under_arbitrary_sensors(
        ticks in proptest::collection::vec((proptest::num::f32::ANY, proptest::num::f32::ANY, proptest::num::f32::ANY, proptest::num::f32::ANY, proptest::bool::ANY, 0u64..3_000_000, proptest::option::of(proptest::num::u32::ANY)), 1..200)
    ) {
        let owned = corner_package();
        let bytes = owned.to_bytes().unwrap();
        let package = parse(&bytes).unwrap();
        let a_max = owned.uavs[0].accel_max_mm_s2 as i64;
        let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
        let origin = owned.ckm.grid.x_min_mm as f32 / 1000.0;
        for (i, (x, y, vx, vy, valid, age, battery)) in ticks.into_iter().enumerate() {
            let now = 5_000_000 + i as u64 * 1_000_000;
            // Half the ticks near the area, so the flight logic (not only the sensor check) runs.
            let (x, y) = if i % 2 == 0 { (origin + x.rem_euclid(6_400.0), -500_000.0 + y.rem_euclid(6_400.0)) } else { (x, y) };
            let s = Sensors { now_us: now, fix_time_us: now - age, fix_valid: valid, position_m: [x, y], velocity_m_s: [vx, vy], battery_mwh: battery };
            let command = controller.step(&s);
            proptest::prop_assert!(norm2(command.accel_mm_s2) <= a_max);
        }
    }
}

/// Replaces the payload of `bytes` after `edit`, recomputing both CRCs: what an attacker with
/// the format spec can produce.
fn resign(payload: &[u8]) -> Vec<u8> {
    let mut out = Header::for_payload(payload).to_bytes().to_vec();
    out.extend_from_slice(payload);
    out
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(400))]

    /// Mutated, re-signed packages: every one the parser accepts is flown for 300 ticks with
    /// arbitrary sensors, and every command is within the package's a_max.
    #[test]
    fn every_accepted_mutation_flies_within_its_envelope(
        edits in proptest::collection::vec((0usize..100_000, proptest::num::u8::ANY), 1..6),
        sensors in proptest::collection::vec((-50.0f32..600.0, -50.0f32..600.0, -40.0f32..40.0, -40.0f32..40.0, 0u8..10), 300),
    ) {
        let bytes = common::package(Some(common::pd_actor(WeightFormat::I16))).to_bytes().unwrap();
        let mut payload = bytes[HEADER_LEN..].to_vec();
        for (at, value) in edits {
            let at = at % payload.len();
            payload[at] = value;
        }
        let mutated = resign(&payload);
        let Ok(package) = parse(&mutated) else { return Ok(()) };
        for uav in 0..package.uav_count() {
            let a_max = package.plan(uav).unwrap().accel_max_mm_s2 as i64;
            let mut controller = Controller::new(&package, uav, ControllerConfig::default()).unwrap();
            for (i, &(x, y, vx, vy, kind)) in sensors.iter().enumerate() {
                let now = i as u64 * 50_000;
                let mut s = Sensors { now_us: now, fix_time_us: now, fix_valid: true, position_m: [x, y], velocity_m_s: [vx, vy], battery_mwh: Some(50_000) };
                match kind {
                    0 => s.position_m[0] = f32::NAN,
                    1 => s.fix_time_us = now.saturating_sub(1_000_000),
                    2 => s.fix_valid = false,
                    _ => {}
                }
                let command = controller.step(&s);
                proptest::prop_assert!(norm2(command.accel_mm_s2) <= a_max);
            }
        }
    }
}

#[test]
fn via_points_are_flown_but_only_targets_count() {
    let mut owned = common::package(None);
    owned.uavs[0].waypoint_kinds = vec![
        WaypointKind::Target,
        WaypointKind::Via,
        WaypointKind::Target,
    ];
    let bytes = owned.to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    assert_eq!(package.plan(0).unwrap().target_count(), 2);
    let mut controller = Controller::new(&package, 0, ControllerConfig::default()).unwrap();
    let mut sim = Sim::at([20.0, 20.0]);
    for _ in 0..8_000 {
        let command = controller.step(&sim.sensors());
        sim.apply(&command, 50_000);
        if command.phase == Phase::Done {
            break;
        }
    }
    assert_eq!(controller.phase(), Phase::Done);
    assert_eq!(
        (controller.captured(), controller.targets_captured()),
        (3, 2)
    );
    // A waypoint without a kind is refused by the parser.
    let mut payload_edit = owned.clone();
    payload_edit.uavs[0].waypoint_kinds.pop();
    assert_eq!(
        parse(&payload_edit.to_bytes().unwrap()).unwrap_err(),
        plan(PlanProblem::WaypointKinds)
    );
}

/// Flies depot (150, 100) → W0 (150, 150) → W1 (350, 150) m past the test package's building
/// (224–272 m on both axes); once W0 is captured the aircraft is displaced to (180, 300), where
/// the straight line to W1 crosses the building (a strayed actor, or a gust). Returns the
/// controller's captured targets and skips, and whether it ever entered the building.
fn fly_displaced(config: ControllerConfig) -> (u16, u16, bool) {
    let mut owned = common::package(None);
    owned.uavs[0].depot_mm = [150_000, 100_000];
    owned.uavs[0].waypoints_mm = vec![[150_000, 150_000], [350_000, 150_000]];
    owned.uavs[0].waypoint_kinds = vec![WaypointKind::Target; 2];
    let bytes = owned.to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let mut controller = Controller::new(&package, 0, config).unwrap();
    let mut sim = Sim::at([150.0, 100.0]);
    let (mut displaced, mut entered) = (false, false);
    for _ in 0..12_000 {
        let command = controller.step(&sim.sensors());
        sim.apply(&command, 50_000);
        if !displaced && controller.captured() == 1 {
            displaced = true;
            sim.p_m = [180.0, 300.0];
            sim.v_m_s = [0.0; 2];
        }
        entered |= no_fly_at(&owned, sim.p_m);
        if matches!(command.phase, Phase::Done | Phase::Land) {
            break;
        }
    }
    (controller.targets_captured(), controller.skipped(), entered)
}

#[test]
fn an_aircraft_held_at_a_building_rejoins_its_leg_instead_of_waiting_for_the_skip() {
    // Without the rejoin (its timeout beyond the flight), the guard holds the aircraft at the
    // building's face until the leg deadline skips the target.
    let never = ControllerConfig {
        rejoin_after_guard_us: 600_000_000,
        ..ControllerConfig::default()
    };
    let (captured, skipped, entered) = fly_displaced(never);
    assert_eq!((captured, skipped, entered), (1, 1, false));
    // With it, the aircraft flies back to W0 and the planned leg from there to W1.
    let (captured, skipped, entered) = fly_displaced(ControllerConfig::default());
    assert_eq!((captured, skipped, entered), (2, 0, false));
}
