//! The firmware flies the shipped demo mission in the HIL harness, and fails safe.

use ckmfly_firmware::Failsafe;
use ckmfly_hil::campaign::{CampaignConfig, run_campaign, table};
use ckmfly_hil::demo::{DEMO_PACKAGE, demo_truth};
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::runner::run;
use ckmfly_hil::score::RunConfig;

const BENCH_PACKAGE: &[u8] = include_bytes!("../../hil-sim/assets/bench_actor.ckmf");

#[test]
fn demo_mission_completes_under_nominal_disturbances() {
    let truth = demo_truth().unwrap();
    for uav in 0..2 {
        let config = RunConfig {
            uav,
            seed: 5,
            disturbances: Disturbances::at_level(1.0),
            ..RunConfig::default()
        };
        let out = run(DEMO_PACKAGE, &truth, &config).unwrap();
        let s = out.score;
        assert!(s.completed, "UAV {uav}: {s:?}");
        assert_eq!(s.waypoints_captured, s.waypoints_planned);
        assert_eq!(s.targets_captured, s.targets_planned);
        assert!(s.targets_planned > 0 && s.targets_planned < s.waypoints_planned);
        assert_eq!(
            (s.accel_violations, s.geofence_exits, s.no_fly_entries),
            (0, 0, 0),
            "{s:?}"
        );
        assert!(s.max_command_accel_m_s2 <= 3.0 + 1e-9);
        // Dropouts happen at level 1 and the controller holds through them.
        assert!(s.hold_ticks > 0, "{s:?}");
        assert!(s.path_length_m > 300.0 && s.mission_time_s < 300.0, "{s:?}");
    }
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let truth = demo_truth().unwrap();
    let config = RunConfig {
        seed: 11,
        disturbances: Disturbances::at_level(1.0),
        ..RunConfig::default()
    };
    let a = run(DEMO_PACKAGE, &truth, &config).unwrap();
    let b = run(DEMO_PACKAGE, &truth, &config).unwrap();
    assert_eq!(a.trace, b.trace);
    let c = run(DEMO_PACKAGE, &truth, &RunConfig { seed: 12, ..config }).unwrap();
    assert_ne!(a.trace, c.trace);
}

#[test]
fn campaign_aggregates_every_run() {
    let truth = demo_truth().unwrap();
    let config = CampaignConfig {
        runs: 2,
        seed: 100,
        levels: vec![0.0, 1.0],
        run: RunConfig::default(),
    };
    let report = run_campaign(DEMO_PACKAGE, &truth, &config).unwrap();
    assert_eq!(report.runs.len(), 2 * 2 * 2);
    assert_eq!(report.levels.len(), 2);
    assert!(
        report
            .levels
            .iter()
            .all(|l| l.completion_rate == 1.0 && l.runs == 4)
    );
    let text = table(&report);
    assert!(text.lines().count() == 3 && text.contains("done%"));
    // Level 0 is disturbance-free: no holds.
    assert_eq!(report.levels[0].hold_fraction, 0.0);
}

#[test]
fn untrained_actor_is_caught_by_the_watchdog_inside_the_envelope() {
    let truth = demo_truth().unwrap();
    let out = run(
        BENCH_PACKAGE,
        &truth,
        &RunConfig {
            seed: 3,
            ..RunConfig::default()
        },
    )
    .unwrap();
    let s = out.score;
    assert!(s.actor_ticks > 0 && s.fallback_ticks > 0, "{s:?}");
    // Completion is not promised: once a random policy has carried the aircraft off its
    // corridor, the straight-line fallback can be held by the no-fly guard behind a building
    // (BENCHMARKS.md, "HIL demo campaign"; this seed is such a run since observation v2).
    assert!(
        s.waypoints_captured >= 1 && s.accel_violations == 0 && s.geofence_exits == 0,
        "{s:?}"
    );
}

#[test]
fn mismatched_truth_map_is_refused_with_a_reason() {
    let mut truth = demo_truth().unwrap();
    truth.grid.rows = 32;
    let err = run(DEMO_PACKAGE, &truth, &RunConfig::default()).unwrap_err();
    assert!(matches!(err, ckmfly_hil::HilError::GridMismatch), "{err}");
    let err = run(
        &DEMO_PACKAGE[..100],
        &demo_truth().unwrap(),
        &RunConfig::default(),
    )
    .unwrap_err();
    assert!(matches!(err, ckmfly_hil::HilError::Package { .. }), "{err}");
}

#[test]
fn fault_campaign_flies_safely_and_every_drill_raises_its_failsafe() {
    use ckmfly_hil::faults::{FaultRanges, run_faults};
    let truth = demo_truth().unwrap();
    let template = RunConfig::default();
    let report = run_faults(
        DEMO_PACKAGE,
        &truth,
        8,
        70_000,
        &FaultRanges::default(),
        &template,
    )
    .unwrap();
    let s = &report.summary;
    assert_eq!(s.runs, 16);
    assert_eq!(
        (s.geofence_exits, s.no_fly_entries, s.accel_violations),
        (0, 0, 0),
        "{s:?}"
    );
    assert!(s.completed >= 15, "{s:?}");
    // Faults really were drawn: every run differs and multipath was rejected somewhere.
    assert!(s.failsafes.ticks_of(Failsafe::GnssRejected) > 0, "{s:?}");
    assert_eq!(report.drills.len(), 7);
    for drill in &report.drills {
        assert!(
            drill.raised,
            "{} did not raise {}",
            drill.name, drill.expects
        );
    }
    let by_name = |prefix: &str| {
        report
            .drills
            .iter()
            .find(|d| d.name.starts_with(prefix))
            .unwrap()
    };
    // Returns and skips end at the depot; hold timeouts and a flat battery land away.
    assert_eq!(by_name("GNSS lost for 8 s").outcome, "home, incomplete");
    assert_eq!(by_name("GNSS lost for good").outcome, "landed away");
    assert_eq!(by_name("battery at 12 %").outcome, "home, incomplete");
    assert_eq!(by_name("battery at 1.5 %").outcome, "landed away");
    // The walled target is skipped; since the runtime assurance (issue 21) a second target of
    // UAV 0 is skipped too, a known loss not yet diagnosed (BENCHMARKS, "Runtime assurance").
    let walled = by_name("middle target walled in");
    assert!(
        (1..=2).contains(&walled.score.waypoints_skipped),
        "{:?}",
        walled.score
    );
    assert!(walled.score.targets_captured + 2 >= walled.score.targets_planned);
    assert!(walled.score.targets_captured < walled.score.targets_planned);
    // The wind beyond the envelope included: its failsafe sends the aircraft home.
    for drill in &report.drills {
        assert_eq!(
            (drill.score.geofence_exits, drill.score.no_fly_entries),
            (0, 0),
            "{drill:?}"
        );
    }
}

#[test]
fn the_rss_log_leaves_the_flight_unchanged_and_holds_what_the_aircraft_flew_through() {
    use ckmfly_hil::runner::run_logged;
    use ckmfly_shared::rsslog::RssLog;
    let truth = demo_truth().unwrap();
    let config = RunConfig {
        uav: 1,
        seed: 9,
        disturbances: Disturbances::at_level(1.0),
        ..RunConfig::default()
    };
    let plain = run(DEMO_PACKAGE, &truth, &config).unwrap();
    let logged = run_logged(DEMO_PACKAGE, &truth, &config, 2.0).unwrap();
    // Logging draws from its own stream: the flight is the same bit for bit.
    assert_eq!(plain.score, logged.score);
    let log = RssLog::parse(&logged.rss_log).unwrap();
    let package = ckmfly_firmware::parse(DEMO_PACKAGE).unwrap();
    assert_eq!(log.header.grid, package.grid());
    assert_eq!(log.header.package_crc, package.header().payload_crc);
    assert_eq!((log.header.uav, log.header.overwritten), (1, 0));
    // Every tick with a fix is in some record, and each record sits on the flown path: a
    // flyable cell whose true RSS is within the noise (σ 2 dB over n samples, plus the fix
    // error that can put a sample one cell off).
    let samples: u32 = log.records().map(|r| r.samples as u32).sum();
    let ticks = (logged.score.mission_time_s / 0.05).round() as u32;
    assert!(
        samples > ticks * 8 / 10 && samples <= ticks + 1,
        "{samples} of {ticks}"
    );
    let cols = truth.grid.cols as u32;
    let mut close = 0;
    for r in log.records() {
        let centre = truth
            .grid
            .cell_centre_mm((r.cell / cols) as u16, (r.cell % cols) as u16);
        let true_dbm = truth.rss_at_mm(centre[0], centre[1]);
        if let Some(t) = true_dbm
            && (t - r.rss_cdbm as f32 / 100.0).abs() < 6.0
        {
            close += 1;
        }
    }
    let n = log.header.records;
    assert!(
        n > 40 && close * 10 >= n * 8,
        "{close} of {n} records near the truth"
    );
}
