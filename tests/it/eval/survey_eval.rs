use ckmfly_eval::survey_eval::*;
use ckmfly_mission::survey::SurveyPattern;
use ckmfly_types::stats::Interval;

fn outcome(pattern: SurveyPattern, min_rss_dbm: f64) -> PatternOutcome {
    PatternOutcome {
        pattern,
        flights: 1,
        survey_m: 1_000.0,
        survey_flown_m: 950.0,
        value_db: 10.0,
        new_cells: 50,
        min_rss_dbm,
        min_rss_1s_dbm: min_rss_dbm + 0.5,
        planned_dbm: min_rss_dbm + 1.0,
        distance_m: 2_000.0,
        success: true,
        safety_events: 0,
    }
}

fn record(seed: u64, base: f64, none: f64, [a, l, r]: [f64; 3]) -> SurveyMissionRecord {
    SurveyMissionRecord {
        map_set: "set".into(),
        map: format!("map {seed}"),
        seed,
        distance_only_dbm: base,
        no_survey_dbm: none,
        no_survey_1s_dbm: none + 0.5,
        no_survey_distance_m: 2_000.0,
        patterns: vec![
            outcome(SurveyPattern::Active, a),
            outcome(SurveyPattern::LawnMower, l),
            outcome(SurveyPattern::RandomLegs, r),
        ],
    }
}

/// Every paired column is the mean of the per-mission differences, and the worst column
/// their least; the lawn-mower row is zero against itself.
#[test]
fn the_summary_pairs_each_pattern_with_its_baselines_mission_by_mission() {
    let records = [
        record(1, -95.0, -94.0, [-90.0, -93.0, -94.0]),
        record(2, -90.0, -90.0, [-91.0, -90.0, -89.0]),
        record(3, -100.0, -98.0, [-94.0, -97.0, -99.0]),
    ];
    let rows = summarise("set", &records);
    let row = |name: &str| rows.iter().find(|r| r.survey == name).unwrap();
    let active = row("active");
    assert!((active.gain_vs_lawn_mower.mean - (3.0 - 1.0 + 3.0) / 3.0).abs() < 1e-9);
    assert!((active.worst_vs_lawn_mower - -1.0).abs() < 1e-9);
    assert!((active.gain_vs_no_survey.mean - (4.0 - 1.0 + 4.0) / 3.0).abs() < 1e-9);
    assert!((active.gain_vs_distance.mean - (5.0 - 1.0 + 6.0) / 3.0).abs() < 1e-9);
    assert!((active.min_rss_dbm.mean - -275.0 / 3.0).abs() < 1e-9);
    // The 1 s window minimum is averaged over the same missions (0.5 dB above each here).
    assert!((active.min_rss_1s_dbm.mean - (-275.0 / 3.0 + 0.5)).abs() < 1e-9);
    assert!((row("no further survey").min_rss_1s_dbm.mean - (-282.0 / 3.0 + 0.5)).abs() < 1e-9);
    assert!(
        active.min_rss_dbm.ci95 > 0.0,
        "a t interval over three missions"
    );
    let lawn = row("lawn-mower");
    assert_eq!(
        (lawn.gain_vs_lawn_mower, lawn.worst_vs_lawn_mower),
        (Interval::default(), 0.0)
    );
    assert!(
        (row("no further survey").gain_vs_lawn_mower.mean - (-1.0 + 0.0 - 1.0) / 3.0).abs() < 1e-9
    );
    assert_eq!(
        (active.survey_planned_m, active.survey_flown_m),
        (1_000.0, 950.0)
    );
    assert_eq!(active.missions, 3);
    let md = markdown(&SurveyEvalReport {
        settings: SurveyEvalSettings::default(),
        rows,
        skipped: vec![SkippedMission {
            map_set: "set".into(),
            map: "walled".into(),
            seed: 9,
            reason: "UAV 2: no survey site is reachable".into(),
        }],
        elapsed_s: 1.0,
    });
    assert_eq!(md.lines().filter(|l| l.starts_with("| set |")).count(), 4);
    assert!(md.contains("1 missions skipped"), "{md}");
    assert!(
        md.contains("- set / walled (seed 9): UAV 2: no survey site"),
        "{md}"
    );
}

#[test]
fn only_the_survey_planner_s_named_refusals_skip_a_mission() {
    use ckmfly_mission::MissionError;
    use ckmfly_mission::error::Within;
    use ckmfly_mission::survey::SurveyError;
    // As survey_plan returns it: inside the step it arose in, then the driver's context.
    let refusal = Err::<(), _>(MissionError::from(SurveyError::NothingToSurvey { uav: 1 }))
        .within("the lawn-mower survey")
        .unwrap_err();
    let wrapped = anyhow::Error::from(refusal).context("mission 20");
    assert_eq!(
        survey_refusal(&wrapped),
        Some(&SurveyError::NothingToSurvey { uav: 1 })
    );
    let other = anyhow::anyhow!("the completion failed").context("mission 3");
    assert!(survey_refusal(&other).is_none());
}
