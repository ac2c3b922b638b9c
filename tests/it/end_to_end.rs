//! The whole chain at a tiny size, as a user runs it: `ckmfly demo` (city → survey logs →
//! accumulated CKM → diffusion completion → K-means → order → SAC actor → packages → HIL →
//! flight RSS logs → re-plan), then every package it wrote loaded by the firmware and flown to
//! completion in the HIL harness on the true map; and `ckmfly plan`'s refusals, each naming
//! what is wrong and writing nothing.

use std::path::{Path, PathBuf};

use ckmfly_ckm::build::CkmState;
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::map::RadioMap;
use ckmfly_hil::runner::run;
use ckmfly_hil::score::RunConfig;
use ckmfly_mission::MissionError;
use ckmfly_mission::config::PlanConfig;
use ckmfly_mission::demo::{DemoSettings, run as run_demo, table};
use ckmfly_mission::plan::plan;
use ckmfly_shared::rsslog::RssLog;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ckmfly-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The workspace root: the shipped weights are named from there, as the README runs them.
#[test]
fn the_demo_chain_writes_packages_the_firmware_flies_to_completion() {
    let dir = scratch("demo");
    let out = dir.join("demo");
    let settings = DemoSettings {
        out: out.clone(),
        city_seed: ckmfly_mission::assets::DEMO_CITY_SEED,
        targets: 4,
        survey_legs: 2,
        runs: 1,
        levels: vec![0.5],
        // The default: the geometry model over the city's heights and station.
        method: ckmfly_ckm::build::CompletionMethod::Auto,
        samples: 2,
        model: None,
        // The shipped actor, found by the shipped-model search.
        actor: None,
        objective: ckmfly_route::objective::ObjectiveKind::Bottleneck,
        lambda_m_per_db: 10.0,
        rss_noise_db: 2.0,
        q_min_dbm: -95.0,
        force: false,
        quiet: true,
        figure_format: Default::default(),
        sign_key: None,
        survey_budget_m: 400.0,
    };
    let report = run_demo(&settings).unwrap();
    // The mission file carries the city's geometry, so `plan --config` completes as the demo did.
    let mission = ckmfly_mission::config::PlanConfig::load(&out.join("mission.toml")).unwrap();
    assert_eq!(
        mission.ckm.heights.as_deref(),
        Some(out.join("heights.npy").as_path())
    );
    assert!(!mission.ckm.stations_m.is_empty());
    assert!(out.join("heights.npy").is_file());
    assert_eq!(report.rows.len(), 6);
    for row in &report.rows {
        assert_eq!(row.missions, 1, "{row:?}");
        assert_eq!(row.safety_events, 0, "{row:?}");
    }
    // The flight's logs added samples and the map stayed a map.
    assert!(report.flight_log_samples > 100, "{report:?}");
    assert!(report.map_after.coverage > report.map_before.coverage);
    assert!(report.map_before.rmse_db.is_finite() && report.map_before.rmse_db < 20.0);
    // Every plan from logs states each UAV's worst link beside what it flew; the shipped
    // geometry model has a path-level calibration, so each has a bound under its prediction.
    assert_eq!(report.promises.len(), 4 * 2, "{:?}", report.promises);
    for p in &report.promises {
        let bound = p.stated_dbm.expect("the shipped model's path calibration");
        assert!(bound <= p.predicted_min_dbm, "{p:?}");
        assert_eq!(p.confidence, Some(0.95));
        assert_eq!(p.flights, 1);
        assert!(p.flights_holding <= p.flights);
        assert_eq!(p.lowest_flown_dbm, p.flown_min_dbm.mean);
    }
    assert!(table(&report).contains("stated bound (dBm)"));
    // The plans after a flight's logs are stated by the after-flight calibration.
    for (plan_dir, mask) in [
        ("plan", "survey"),
        ("plan_after_flight", "after-flight"),
        ("plan_after_survey", "after-flight"),
    ] {
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join(plan_dir).join("plan.json")).unwrap())
                .unwrap();
        assert_eq!(summary["uavs"][0]["promise"]["mask"], mask, "{plan_dir}");
    }

    let truth_bytes = std::fs::read(out.join("truth.npy")).unwrap();
    let mut flown = 0;
    for plan_dir in [
        "plan",
        "plan_after_flight",
        "plan_baseline",
        "plan_after_survey",
    ] {
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join(plan_dir).join("plan.json")).unwrap())
                .unwrap();
        let uavs = summary["uavs"].as_array().unwrap().len();
        assert_eq!(uavs, 2, "{plan_dir}");
        for k in 0..uavs {
            let uav_dir = out.join(plan_dir).join(format!("uav{k}"));
            let bytes = std::fs::read(uav_dir.join("package.bin")).unwrap();
            let package = ckmfly_firmware::parse(&bytes).unwrap();
            assert_eq!(package.uav_count(), 1, "one package per aircraft");
            // The proportional law flies every written plan along its via-points.
            assert!(package.actor().is_none(), "{plan_dir}");
            if plan_dir != "plan_baseline" {
                assert!(
                    summary["uavs"][k]["fronts"].is_object(),
                    "{plan_dir}: planned over the leg fronts"
                );
            }
            for file in [
                "package.hex",
                &format!("uav{k}.plan"),
                &format!("uav{k}.waypoints"),
            ] {
                assert!(
                    uav_dir.join(file).is_file(),
                    "{}",
                    uav_dir.join(file).display()
                );
            }
            let truth = RadioMap::from_npy_bytes(&truth_bytes, package.grid()).unwrap();
            let config = RunConfig {
                seed: 3,
                disturbances: Disturbances::at_level(0.5),
                ..RunConfig::default()
            };
            let s = run(&bytes, &truth, &config).unwrap().score;
            assert!(s.completed, "{plan_dir} UAV {k}: {s:?}");
            assert_eq!(s.targets_captured, s.targets_planned);
            assert_eq!((s.geofence_exits, s.no_fly_entries), (0, 0), "{s:?}");
            flown += 1;
        }
    }
    assert_eq!(flown, 8);
    // The survey flights: one package per UAV that the firmware parses, and their RSS logs,
    // which the surveyed plan folded in.
    let survey: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("survey/survey.json")).unwrap()).unwrap();
    for k in 0..2 {
        let bytes = std::fs::read(out.join(format!("survey/uav{k}/package.bin"))).unwrap();
        ckmfly_firmware::parse(&bytes).unwrap();
        assert!(survey["uavs"][k]["length_m"].as_f64().unwrap() <= 400.0);
        assert!(out.join(format!("survey_flights/uav{k}.ckrl")).is_file());
    }
    let after_survey: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("plan_after_survey/plan.json")).unwrap())
            .unwrap();
    let logs = after_survey["config"]["ckm"]["logs"].as_array().unwrap();
    assert!(
        logs.iter()
            .any(|l| l.as_str().unwrap().contains("survey_flights/uav1.ckrl")),
        "{logs:?}"
    );

    // The aircraft's RSS logs are valid flight logs of the packages flown, and the planner's
    // state takes them (on the package grid) exactly once.
    let proposed = std::fs::read(out.join("plan/uav0/package.bin")).unwrap();
    let proposed = ckmfly_firmware::parse(&proposed).unwrap();
    let log_path = out.join("flights/uav0.ckrl");
    let log_bytes = std::fs::read(&log_path).unwrap();
    let log = RssLog::parse(&log_bytes).unwrap();
    assert_eq!(log.header.package_crc, proposed.header().payload_crc);
    let mut state = CkmState::new(proposed.grid());
    let added = state.add_log(&log_path).unwrap();
    assert_eq!(
        added,
        log.records().map(|r| r.samples as usize).sum::<usize>()
    );
    assert!(state.add_log(&log_path).is_err(), "a log counts once");
    // The same log on another grid is refused, naming both grids.
    let mut other = CkmState::new(ckmfly_shared::grid::GridSpec::square_cells(
        0, 0, 32, 32, 8_000,
    ));
    let err = other.add_log(&log_path).unwrap_err();
    assert!(
        matches!(&err, ckmfly_ckm::CkmError::FlightLog { path, why } if path.ends_with("uav0.ckrl") && why.contains("32×32")),
        "{err}"
    );

    // The mission file the demo wrote is the demo: read back as `ckmfly plan --config` reads
    // it, it plans `plan/` again byte for byte (packages, exports, CKM grids, plan.json), with
    // no actor on board, as plan.json says.
    let again = PlanConfig::load(&out.join("mission.toml")).unwrap();
    assert_eq!(again.starts_m.len(), 2);
    assert!(again.actor.as_os_str().is_empty(), "{:?}", again.actor);
    let actor = ckmfly_mission::plan::load_mission_actor(&again).unwrap();
    let replanned = ckmfly_mission::plan::plan(&again, actor.as_ref()).unwrap();
    let files = replanned.files(&out.join("replan")).unwrap();
    let mut written: Vec<PathBuf> = walk(&out.join("plan"));
    written.sort();
    let mut names: Vec<PathBuf> = files.iter().map(|(p, _)| p.clone()).collect();
    names.sort();
    assert_eq!(names, written);
    for (name, bytes) in &files {
        let demo = std::fs::read(out.join("plan").join(name)).unwrap();
        assert!(
            demo == *bytes,
            "plan/{} differs from its re-plan",
            name.display()
        );
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("plan/plan.json")).unwrap()).unwrap();
    assert_eq!(summary["actor"], false);
    assert_eq!(summary["config"]["actor"], "");
    assert_eq!(summary["config"]["ckm"]["heights"], "../heights.npy");
    assert_eq!(summary["config"]["targets"], "../targets.csv");
    // Without --force the demo replaces its own earlier output, and nothing else.
    let other = dir.join("not-a-demo");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), b"keep").unwrap();
    let err = run_demo(&DemoSettings {
        out: other.clone(),
        ..settings.clone()
    })
    .unwrap_err();
    assert!(
        matches!(&err, MissionError::Demo(why) if why.contains("--force")),
        "{err}"
    );
    assert_eq!(std::fs::read(other.join("notes.txt")).unwrap(), b"keep");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every file under `dir`, relative to it.
fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                files.push(path.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    files
}

/// Targets, starts and origin of the small test missions (the `[ckm]` table follows).
const MISSION_HEAD: &str = r#"targets = "targets.csv"
starts_m = [[12, 12], [116, 116]]
actor = ""

[origin]
lat_deg = 48.85
lon_deg = 2.35

"#;

/// A mission file over a small planning map, every field valid.
fn valid_mission(dir: &Path) -> String {
    // 16 × 16 cells of 8 m, RSS falling with distance from the corner, a 4 × 4 building.
    let mut values = Vec::new();
    for r in 0..16 {
        for c in 0..16 {
            let building = (6..10).contains(&r) && (6..10).contains(&c);
            values.push(if building {
                f32::NAN
            } else {
                -60.0 - (r + c) as f32
            });
        }
    }
    let map = ckmfly_radio::map::RadioMap {
        grid: ckmfly_shared::grid::GridSpec::square_cells(0, 0, 16, 16, 8_000),
        rss_dbm: values,
    };
    ckmfly_radio::npy::save_rss_npy(&dir.join("ckm.npy"), &map).unwrap();
    std::fs::write(
        dir.join("targets.csv"),
        "x_m,y_m\n20,100\n100,20\n110,110\n",
    )
    .unwrap();
    format!("{MISSION_HEAD}[ckm]\ncompleted = \"ckm.npy\"\n")
}

#[test]
fn plan_refuses_bad_input_by_name_and_writes_nothing() {
    let dir = scratch("plan");
    let good = valid_mission(&dir);
    let mission = dir.join("mission.toml");
    std::fs::write(&mission, &good).unwrap();
    let config = PlanConfig::load(&mission).unwrap();
    let planned = plan(&config, None).unwrap();
    assert_eq!(planned.packages.len(), 2);
    for bytes in &planned.packages {
        let p = ckmfly_firmware::parse(bytes).unwrap();
        // The origin is the mission's, not a default.
        assert_eq!(p.payload().origin.lat_e7, 488_500_000);
    }
    let files = planned.files(&dir.join("plan")).unwrap();
    assert!(
        files
            .iter()
            .any(|(p, _)| p == Path::new("uav1/package.hex"))
    );

    let refusal = |text: &str| -> MissionError {
        std::fs::write(&mission, text).unwrap();
        match PlanConfig::load(&mission).and_then(|c| plan(&c, None).map(|_| ())) {
            Ok(()) => panic!("accepted:\n{text}"),
            Err(e) => e,
        }
    };
    // The field a refusal names, wherever it arose.
    let field_of = |e: &MissionError| match e.root() {
        MissionError::MissionField { source, .. } | MissionError::Field(source) => {
            Some(source.field.clone())
        }
        _ => None,
    };
    // An unknown field: the file and the line.
    let err = refusal(&good.replace("actor = \"\"", "actor = \"\"\nspeed = 3"));
    assert!(
        matches!(&err, MissionError::MissionSyntax { path, why } if *path == mission && why.contains("line 4") && why.contains("speed")),
        "{err}"
    );
    // A limit beyond what the aircraft accepts: the field and its value.
    let err = refusal(&format!("{good}\n[limits]\nspeed_max_m_s = 55.0\n"));
    assert_eq!(
        field_of(&err).as_deref(),
        Some("limits.speed_max_m_s"),
        "{err}"
    );
    assert!(
        err.to_string().contains("limits.speed_max_m_s = 55"),
        "{err}"
    );
    // A start inside the building: which start, and the cell.
    let err = refusal(&good.replace("[116, 116]", "[60, 60]"));
    assert_eq!(field_of(&err).as_deref(), Some("starts_m[1]"), "{err}");
    assert!(err.to_string().contains("no-fly"), "{err}");
    // A bad targets row: the file and its line.
    std::fs::write(dir.join("targets.csv"), "x_m,y_m\n20,100\n100,north\n").unwrap();
    let err = refusal(&good);
    assert!(
        matches!(err.root(), MissionError::Route(ckmfly_route::RouteError::Targets { path, problem: ckmfly_route::error::TargetsProblem::NotANumber { at, .. } })
            if path.ends_with("targets.csv") && at == "line 3"),
        "{err}"
    );
    std::fs::write(dir.join("targets.csv"), "x_m,y_m\n20,100\n500,20\n").unwrap();
    let err = refusal(&good);
    let field = field_of(&err).unwrap_or_default();
    assert!(field.starts_with("target 2 (line 3 of"), "{err}");
    assert!(err.to_string().contains("outside the CKM area"), "{err}");
    // The CKM and logs together, or neither.
    let err = refusal(&good.replace("completed = \"ckm.npy\"", ""));
    assert_eq!(field_of(&err).as_deref(), Some("ckm"), "{err}");
    // None of it wrote an output folder.
    let entries: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        entries
            .iter()
            .all(|e| ["mission.toml", "targets.csv", "ckm.npy"].contains(&e.as_str())),
        "{entries:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A measurement log (CSV) of the free cells of the 16 × 16 map `valid_mission` wrote that
/// `keep` picks (by row-major index), one sample at each cell's centre.
fn write_measurements(
    map: &ckmfly_radio::map::RadioMap,
    path: &Path,
    keep: impl Fn(usize) -> bool,
) {
    let mut csv = String::from("time_s,receiver,x_m,y_m,rss_dbm\n");
    for (i, v) in map.rss_dbm.iter().enumerate() {
        if v.is_finite() && keep(i) {
            let (r, c) = (i / 16, i % 16);
            csv += &format!(
                "{i},0,{},{},{v}\n",
                c as f64 * 8.0 + 4.0,
                r as f64 * 8.0 + 4.0
            );
        }
    }
    std::fs::write(path, csv).unwrap();
}

#[test]
fn plan_completes_logs_with_the_city_geometry() {
    let dir = scratch("trend");
    valid_mission(&dir);
    // The survey: every fourth free cell of the map `valid_mission` wrote, as a measurement log.
    let map = ckmfly_radio::npy::load_rss_npy(&dir.join("ckm.npy"), 8.0).unwrap();
    write_measurements(&map, &dir.join("survey.csv"), |i| i % 4 == 0);
    let heights = ckmfly_radio::map::RadioMap {
        grid: map.grid,
        rss_dbm: map
            .rss_dbm
            .iter()
            .map(|v| if v.is_finite() { 0.0 } else { 60.0 })
            .collect(),
    };
    ckmfly_radio::npy::save_rss_npy(&dir.join("heights.npy"), &heights).unwrap();
    let mission = MISSION_HEAD.to_string()
        + r#"[ckm]
logs = ["survey.csv"]
free_from = "ckm.npy"
method = "trend-kriging"
heights = "heights.npy"
stations_m = [[4, 4, 30]]
"#;
    let path = dir.join("mission.toml");
    std::fs::write(&path, &mission).unwrap();
    let planned = plan(&PlanConfig::load(&path).unwrap(), None).unwrap();
    let built = planned.built.as_ref().unwrap();
    // The trend+kriging mean on the unobserved free cells is close to the map it sampled.
    let (mut se, mut n) = (0.0, 0);
    for ((m, t), k) in built
        .mean
        .rss_dbm
        .iter()
        .zip(&map.rss_dbm)
        .zip(&built.k_raw.rss_dbm)
    {
        if t.is_finite() && !k.is_finite() {
            se += ((m - t) as f64).powi(2);
            n += 1;
        }
    }
    assert!(
        n > 100 && (se / n as f64).sqrt() < 2.0,
        "RMSE {}",
        (se / n as f64).sqrt()
    );
    assert_eq!(planned.packages.len(), 2);
    // Each tour states its predicted worst link and where; trend+kriging has no path-level
    // calibration, so there is no bound and plan.json says what was relaxed.
    for (u, route) in planned.summary.uavs.iter().zip(&planned.routes) {
        let p = u
            .promise
            .as_ref()
            .expect("a plan from logs states its tours");
        let link = &p.predicted;
        assert!(link.cells > 0 && link.predicted_min_dbm >= link.bound_min_dbm);
        assert!(link.predicted_at.leg <= route.waypoints_m.len());
        let tour_m: f64 = route
            .closed_polyline_m()
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum();
        assert!((0.0..=tour_m).contains(&link.predicted_at.along_m));
        assert_eq!((p.bound_dbm, p.confidence), (None, None));
        assert_eq!(p.mask, ckmfly_fronts::promise::LogMask::Survey);
        assert!(
            p.relaxed
                .as_deref()
                .unwrap()
                .contains("calibrate-path-bound")
        );
    }
    // Without the stations the method is refused by name.
    std::fs::write(&path, mission.replace("stations_m = [[4, 4, 30]]\n", "")).unwrap();
    let err = PlanConfig::load(&path).unwrap_err();
    assert!(
        matches!(&err, MissionError::MissionField { source, .. } if source.field == "ckm.method" && source.problem.contains("ckm.stations_m")),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `survey-plan` as a user runs it: the mission file's logs → the next survey flight per UAV,
/// packages the firmware parses and flies to completion, whose RSS logs `build-ckm` (the CKM
/// state) folds and `plan` then plans on; its bad input refused by name.
#[test]
fn survey_plan_packages_fly_and_their_logs_fold_into_the_next_plan() {
    use ckmfly_mission::survey::{SurveyPattern, SurveyRequest, survey_plan};
    let dir = scratch("survey");
    valid_mission(&dir);
    let map = ckmfly_radio::npy::load_rss_npy(&dir.join("ckm.npy"), 8.0).unwrap();
    // Measurements on the southern rows only: the north is what a survey can still learn.
    write_measurements(&map, &dir.join("survey.csv"), |i| i % 3 == 0 && i / 16 < 5);
    let mission = MISSION_HEAD.to_string()
        + "[ckm]\nlogs = [\"survey.csv\"]\nfree_from = \"ckm.npy\"\nmethod = \"kriging\"\n";
    let path = dir.join("mission.toml");
    std::fs::write(&path, &mission).unwrap();
    let config = PlanConfig::load(&path).unwrap();
    let budget_m = 300.0;
    let planned = survey_plan(&config, &SurveyRequest::active(budget_m)).unwrap();
    assert_eq!(planned.packages.len(), 2);
    let truth_bytes = ckmfly_radio::npy::rss_npy_bytes(&map);
    let mut state = CkmState::new(map.grid);
    let before = state.add_log(&dir.join("survey.csv")).unwrap();
    let mut logs = vec!["survey.csv".to_string()];
    for (k, (bytes, flight)) in planned.packages.iter().zip(&planned.flights).enumerate() {
        assert!(
            flight.length_m <= budget_m && flight.length_m > 0.0,
            "{}",
            flight.length_m
        );
        assert!(
            flight.value_db > 0.0,
            "UAV {k} passes over no open interval"
        );
        let package = ckmfly_firmware::parse(bytes).unwrap();
        let truth = RadioMap::from_npy_bytes(&truth_bytes, package.grid()).unwrap();
        let flown = ckmfly_hil::runner::run_logged(
            bytes,
            &truth,
            &RunConfig {
                seed: 5,
                disturbances: Disturbances::at_level(0.5),
                ..RunConfig::default()
            },
            2.0,
        )
        .unwrap();
        let s = &flown.score;
        assert!(
            s.completed && s.targets_captured == s.targets_planned,
            "UAV {k}: {s:?}"
        );
        assert_eq!((s.geofence_exits, s.no_fly_entries), (0, 0), "{s:?}");
        let name = format!("uav{k}.ckrl");
        std::fs::write(dir.join(&name), &flown.rss_log).unwrap();
        assert!(state.add_log(&dir.join(&name)).unwrap() > 0);
        logs.push(name);
    }
    assert!(
        state.accumulator.coverage() > 0.0
            && state.accumulator.mask().iter().filter(|&&m| m).count() > before.min(1)
    );
    // The files an operator flashes and loads, written whole.
    let files = planned.files(&dir.join("survey")).unwrap();
    for name in [
        "survey.json",
        "ckm/lower.npy",
        "uav1/package.hex",
        "uav0/uav0.plan",
    ] {
        assert!(files.iter().any(|(p, _)| p == Path::new(name)), "{name}");
    }
    // The next plan takes the survey flights' logs.
    let with_flights = mission.replace("logs = [\"survey.csv\"]", &format!("logs = {logs:?}"));
    std::fs::write(&path, &with_flights).unwrap();
    let next = plan(&PlanConfig::load(&path).unwrap(), None).unwrap();
    let built = next.built.as_ref().unwrap();
    assert!(
        built.samples > before,
        "{} samples against {before}",
        built.samples
    );
    // Bad input, by name.
    use ckmfly_mission::survey::SurveyError;
    let refused = |request: SurveyRequest| match survey_plan(&config, &request) {
        Ok(_) => panic!("accepted {request:?}"),
        Err(e) => match e.root() {
            MissionError::Survey(refusal) => refusal.clone(),
            _ => panic!("{e}"),
        },
    };
    let err = refused(SurveyRequest::active(10.0));
    assert!(matches!(err, SurveyError::BudgetTooShort { .. }), "{err}");
    let err = refused(SurveyRequest::active(-1.0));
    assert!(matches!(err, SurveyError::BadBudget { .. }), "{err}");
    // Longer than one battery flies: refused before anything is completed, with the numbers.
    let err = refused(SurveyRequest::active(100_000.0));
    assert!(
        matches!(err, SurveyError::BeyondEndurance { endurance_m, battery_wh, .. } if endurance_m.round() == 18667.0 && battery_wh == 150.0),
        "{err}"
    );
    let completed = PlanConfig::load(&{
        std::fs::write(&path, valid_mission(&dir)).unwrap();
        path.clone()
    })
    .unwrap();
    let err = match survey_plan(
        &completed,
        &SurveyRequest {
            pattern: SurveyPattern::LawnMower,
            ..SurveyRequest::active(budget_m)
        },
    ) {
        Ok(_) => panic!("planned a survey over a completed CKM"),
        Err(e) => e,
    };
    assert!(
        matches!(
            err.root(),
            MissionError::Survey(ckmfly_mission::survey::SurveyError::NeedsLogs)
        ),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
