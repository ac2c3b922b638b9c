use ckmfly_eval::plan_eval::*;
use ckmfly_package::quantise::FloatMlp;
use ckmfly_shared::observation::OBS_LEN;

/// The whole comparison at a tiny size, with an untrained actor, on truth + noise (no
/// model needed): every method flies, the proportional-law methods stay safe, the oracle
/// bounds the planned plans, every file is written.
#[test]
fn tiny_comparison_runs_end_to_end() {
    let dir = std::env::temp_dir().join(format!("ckmfly-eval-plan-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("actor")).unwrap();
    let mlp = FloatMlp::random(&[OBS_LEN, 16, 16, 2], 2);
    std::fs::write(
        dir.join("actor/actor_float.json"),
        serde_json::to_string(&mlp).unwrap(),
    )
    .unwrap();
    let settings = PlanEvalSettings {
        missions: 2,
        fixtures: dir.join("no-fixtures"),
        missions_per_fixture: 1,
        targets: 4,
        actor: Some(dir.join("actor")),
        level: 0.5,
        planner_map: PlannerMap::TruthNoise,
        seed: 5,
        out: dir.join("out"),
        ..PlanEvalSettings::default()
    };
    let report = run(&settings).unwrap();
    assert_eq!(report.rows.len(), PlanMethod::ALL.len());
    for (row, method) in report.rows.iter().zip(PlanMethod::ALL) {
        assert_eq!(row.missions, 2);
        assert!(row.distance_m.mean > 100.0, "{row:?}");
        if method.law() == FlightLaw::Proportional {
            assert_eq!(row.success_rate.mean, 1.0, "{row:?}");
            assert_eq!(row.safety_events, 0, "{row:?}");
        }
    }
    assert!((report.rows[0].distance_ratio_to_1.mean - 1.0).abs() < 1e-12);
    assert_eq!(report.rows[0].min_rss_gain_db.mean, 0.0);
    let b = &report.bounds[0];
    assert!(b.bound_dbm.mean.is_finite() && b.forced_floor_dbm.mean.is_finite());
    // No plan keeps a better planned worst link than the bound... on the truth; the
    // forced floor caps the bound.
    assert!(b.bound_dbm.mean <= b.forced_floor_dbm.mean + 1e-9);
    for file in [
        "eval_plan.json",
        "eval_plan.md",
        "missions.json",
        "bars.png",
        "trajectories_0.png",
        "demo_sac.ckmf",
    ] {
        assert!(settings.out.join(file).exists(), "{file} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
