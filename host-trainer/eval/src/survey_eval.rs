//! `ckmfly eval-survey`: what one more survey flight buys the next mission, by the way it is
//! laid out.
//!
//! Every mission is drawn as `eval-plan` draws it in the survey setting (two days of survey
//! logs, accumulated, completed, the calibrated lower bound). Then, for each layout of
//! [`LAYOUTS`] (a pattern of [`SurveyPattern`], in one flight or in two of half the budget,
//! the second planned on the state the first left), each UAV flies the same length budget from
//! its depot through the firmware and the HIL plant (the proportional law; its RSS log with
//! 2 dB of radio noise, as a real flight logs it); the logs are folded into the accumulated state,
//! the CKM is completed again, the proposed planner (P0 over the leg fronts) plans the mission
//! on the new lower bound, and that plan is flown on the true map. Scored: the mission's
//! whole-flight minimum RSS, paired against the lawn-mower survey, against no survey and
//! against the distance-only baseline (method 1 of `eval-plan`).

use std::path::PathBuf;

use anyhow::Context;
use ckmfly_fronts::mission::route_mission_fronts;
use ckmfly_fronts::p0::P0Form;
use ckmfly_hil::score::RunConfig;
use ckmfly_mission::survey::{CkmView, SurveyMission, SurveyPattern, SurveyRequest, plan_survey};
use ckmfly_package::build::FlightLimits;
use ckmfly_radio::files::write_atomic;
use ckmfly_radio::map::RadioMap;
use ckmfly_route::legs::{Route, expand_with_via_points};
use ckmfly_route::plan::{Partition, SolveOptions};
use ckmfly_sac::policy::Pilot;
use ckmfly_sac::{TEST_SEED_BASE, VALIDATION_SEED_BASE};
use ckmfly_types::stats::{Interval, t_interval};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::plan_eval::{
    EvalMap, MapSet, Models, PlanEvalSettings, PlanSplit, complete_with_mean, draw_mission,
    flights, map_sets, mission_options, mission_run, package_bytes, planned_minimum_dbm, routes_of,
};

/// Settings of `ckmfly eval-survey`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyEvalSettings {
    /// Missions on procedural cities (one city each).
    pub missions: usize,
    /// Folder of ray-traced maps (skipped when missing or on the validation split).
    pub fixtures: PathBuf,
    /// Missions per fixture map.
    pub missions_per_fixture: usize,
    /// Targets per mission.
    pub targets: usize,
    /// Survey flight length per UAV, depot to depot (m).
    pub budget_m: f64,
    /// Side of the active survey's site blocks (cells).
    pub block_cells: usize,
    /// Disturbance level of every flight.
    pub level: f64,
    /// Confidence of the calibrated lower bound.
    pub confidence: f64,
    /// The front planner's P0.
    pub form: P0Form,
    /// Which cities.
    pub split: PlanSplit,
    /// Seed.
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
}

impl Default for SurveyEvalSettings {
    fn default() -> Self {
        SurveyEvalSettings {
            missions: 30,
            fixtures: "host-trainer/tests/fixtures/raytraced".into(),
            missions_per_fixture: 3,
            targets: 10,
            budget_m: 1_000.0,
            block_cells: 3,
            level: 1.0,
            confidence: 0.95,
            form: P0Form::DEFAULT,
            split: PlanSplit::Test,
            seed: 1,
            out: "out/eval_survey".into(),
        }
    }
}

/// How the survey budget is flown: a pattern, in one flight or in several of equal length,
/// each planned on the state the flights before it left.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// The pattern of every flight.
    pub pattern: SurveyPattern,
    /// Flights the budget is split into.
    pub flights: usize,
}

impl Layout {
    /// The row label.
    pub fn label(self) -> String {
        if self.flights == 1 {
            self.pattern.to_string()
        } else {
            format!(
                "{}, {} flights of 1/{} the budget, planned again between",
                self.pattern, self.flights, self.flights
            )
        }
    }
}

/// The layouts compared, in the table's order; the lawn-mower is the paired baseline.
pub const LAYOUTS: [Layout; 4] = [
    Layout {
        pattern: SurveyPattern::Active,
        flights: 1,
    },
    Layout {
        pattern: SurveyPattern::Active,
        flights: 2,
    },
    Layout {
        pattern: SurveyPattern::LawnMower,
        flights: 1,
    },
    Layout {
        pattern: SurveyPattern::RandomLegs,
        flights: 1,
    },
];

/// One pattern's survey and the mission flown after it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PatternOutcome {
    /// The pattern.
    pub pattern: SurveyPattern,
    /// Flights the budget was split into.
    #[serde(default = "one")]
    pub flights: usize,
    /// Planned survey length, summed over the UAVs and flights (m).
    pub survey_m: f64,
    /// Flown survey length, summed over the UAVs (m).
    pub survey_flown_m: f64,
    /// Open interval of the mission's corridors the survey flew over (dB·cells).
    pub value_db: f64,
    /// Cells the survey's logs measured for the first time.
    pub new_cells: usize,
    /// The mission after it: whole-flight minimum RSS on the truth (dBm).
    pub min_rss_dbm: f64,
    /// Its minimum over 1 s windows of the flown RSS, averaged in linear power as a receiver
    /// reports it (dBm; NaN in records written before the field).
    #[serde(default = "not_recorded")]
    pub min_rss_1s_dbm: f64,
    /// Its planned worst link on the new lower bound (dBm).
    pub planned_dbm: f64,
    /// Its flown distance (m).
    pub distance_m: f64,
    /// Every UAV of the mission completed.
    pub success: bool,
    /// Safety events of the survey flights and the mission.
    pub safety_events: u32,
}

fn not_recorded() -> f64 {
    f64::NAN
}

fn one() -> usize {
    1
}

/// One mission: the baselines and every pattern.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SurveyMissionRecord {
    /// Map set.
    pub map_set: String,
    /// Map.
    pub map: String,
    /// Mission seed.
    pub seed: u64,
    /// Method 1 (distance-only order, shortest legs, the proportional law): min RSS (dBm).
    pub distance_only_dbm: f64,
    /// The proposed plan without another survey: min RSS (dBm).
    pub no_survey_dbm: f64,
    /// Its 1 s window minimum (dBm; NaN in records written before the field).
    #[serde(default = "not_recorded")]
    pub no_survey_1s_dbm: f64,
    /// Its distance (m).
    pub no_survey_distance_m: f64,
    /// Per pattern.
    pub patterns: Vec<PatternOutcome>,
}

/// One row of the table: a pattern over a map set.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SurveyRow {
    /// Map set.
    pub map_set: String,
    /// "no further survey" or the pattern.
    pub survey: String,
    /// Missions.
    pub missions: usize,
    /// Mean survey length per mission (m), planned.
    pub survey_planned_m: f64,
    /// Mean survey length per mission (m), flown.
    pub survey_flown_m: f64,
    /// Mean open interval flown over (dB·cells).
    pub value_db: f64,
    /// Whole-flight minimum RSS (dBm): mean, 95 % t half-width.
    pub min_rss_dbm: Interval,
    /// Minimum over 1 s windows of the flown RSS (dBm): mean, 95 % t half-width.
    #[serde(default)]
    pub min_rss_1s_dbm: Interval,
    /// Paired gain over method 1 (dB), 95 % t half-width.
    pub gain_vs_distance: Interval,
    /// Paired gain over the proposed plan without another survey (dB), 95 % t half-width.
    pub gain_vs_no_survey: Interval,
    /// Paired gain over the lawn-mower survey (dB), 95 % t half-width.
    pub gain_vs_lawn_mower: Interval,
    /// Worst paired gain over the lawn-mower survey (dB).
    pub worst_vs_lawn_mower: f64,
    /// Distance over method 1's (ratio of means).
    pub distance_ratio: f64,
    /// Share of missions completed.
    pub success: f64,
    /// Safety events in all.
    pub safety_events: u32,
}

/// `eval_survey.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SurveyEvalReport {
    /// Settings.
    pub settings: SurveyEvalSettings,
    /// Table rows.
    pub rows: Vec<SurveyRow>,
    /// Missions left out of the rows because no survey flight could be planned for them.
    #[serde(default)]
    pub skipped: Vec<SkippedMission>,
    /// Wall time (s).
    pub elapsed_s: f64,
}

/// A mission no survey flight could be planned for (the named cases of
/// [`ckmfly_mission::survey::SurveyError`]); every other error stops the run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SkippedMission {
    /// Map set.
    pub map_set: String,
    /// Map.
    pub map: String,
    /// Mission seed.
    pub seed: u64,
    /// Why, as the planner said it.
    pub reason: String,
}

/// The survey planner's named refusal inside `e`, if that is what stopped the mission.
pub fn survey_refusal(e: &anyhow::Error) -> Option<&ckmfly_mission::survey::SurveyError> {
    use ckmfly_mission::MissionError;
    // The planner returns it inside a MissionError (under the steps it arose in).
    e.chain()
        .find_map(|c| match c.downcast_ref::<MissionError>()?.root() {
            MissionError::Survey(refusal) => Some(refusal),
            _ => None,
        })
}

/// Flies each of `uavs` UAVs of a survey `package` over `truth` (2 dB of receiver noise),
/// folds its RSS log into `folded` and adds its metres and safety events to the running totals
/// (in flight order, as the totals were always summed).
fn fly_and_fold(
    package: &[u8],
    truth: &RadioMap,
    uavs: usize,
    run: &RunConfig,
    (folded, flown_m, safety_events): (
        &mut ckmfly_ckm::accumulate::Accumulator,
        &mut f64,
        &mut u32,
    ),
) -> anyhow::Result<()> {
    for uav in 0..uavs {
        let flown =
            ckmfly_hil::runner::run_logged(package, truth, &RunConfig { uav, ..*run }, 2.0)?;
        *flown_m += flown.score.path_length_m;
        *safety_events += flown.score.geofence_exits + flown.score.no_fly_entries;
        let log = ckmfly_shared::rsslog::RssLog::parse(&flown.rss_log)
            .map_err(|e| anyhow::anyhow!("the survey flight's RSS log: {e}"))?;
        for r in log.records() {
            folded.add_mean(r.cell as usize, r.rss_cdbm as f64 / 100.0, r.samples as u32);
        }
    }
    Ok(())
}

/// Cells measured in `after` that were not in `before`.
fn newly_measured(
    before: &ckmfly_ckm::accumulate::Accumulator,
    after: &ckmfly_ckm::accumulate::Accumulator,
) -> usize {
    after
        .mask()
        .iter()
        .zip(&before.mask())
        .filter(|(now, before)| **now && !**before)
        .count()
}

/// What every survey layout of one mission is flown and scored with.
struct LayoutScoring<'a> {
    map: &'a EvalMap,
    settings: &'a SurveyEvalSettings,
    plan_settings: &'a PlanEvalSettings,
    models: &'a Models,
    mission: &'a crate::plan_eval::Mission,
    run: RunConfig,
    options: SolveOptions<'a>,
    seed: u64,
}

impl LayoutScoring<'_> {
    /// The mission flown on `routes`, packaged over `ckm`, with the onboard pilot.
    fn fly(
        &self,
        ckm: &RadioMap,
        routes: &[Route],
    ) -> anyhow::Result<ckmfly_mission::score::MissionResult> {
        let bytes = package_bytes(ckm, routes, None, "eval-survey mission", self.seed)?;
        let (metrics, _) = flights(
            &bytes,
            &self.map.truth,
            routes,
            &self.run,
            Pilot::Onboard,
            self.plan_settings.q_min_dbm,
        )?;
        Ok(metrics.result)
    }

    /// `layout`'s survey flights from the two survey days' state (`accumulator`, its completed
    /// `mean` and `lower` bound, the `observed` cells), each planned on what the last left,
    /// then the mission planned on what they measured and flown.
    fn layout(
        &self,
        layout: Layout,
        accumulator: &ckmfly_ckm::accumulate::Accumulator,
        mean: &RadioMap,
        lower: &RadioMap,
        observed: &[bool],
    ) -> anyhow::Result<PatternOutcome> {
        let limits = FlightLimits::default();
        let pattern = layout.pattern;
        let mut folded = accumulator.clone();
        let (mut mean, mut lower, mut observed) = (mean.clone(), lower.clone(), observed.to_vec());
        let (mut survey_m, mut survey_flown_m, mut value_db, mut safety_events) =
            (0.0, 0.0, 0.0, 0);
        for flight in 0..layout.flights {
            if flight > 0 {
                // The next survey flight is planned on the state the last one left.
                (mean, lower) =
                    complete_with_mean(self.map, self.plan_settings, self.models, &folded)?;
                observed = folded.mask();
            }
            let request = SurveyRequest {
                budget_m: self.settings.budget_m / layout.flights as f64,
                pattern,
                block_cells: self.settings.block_cells,
                seed: self.seed + flight as u64,
            };
            let surveys = plan_survey(
                CkmView {
                    mean: &mean,
                    lower: &lower,
                    observed: &observed,
                },
                SurveyMission {
                    depots_m: &self.mission.depots,
                    targets_m: &self.mission.targets,
                    partition: Partition::Kmeans,
                    form: self.settings.form,
                    capture_radius_m: limits.capture_radius_m,
                },
                &request,
                &self.options,
            )
            .with_context(|| format!("the {} survey", layout.label()))?;
            survey_m += surveys.iter().map(|s| s.length_m).sum::<f64>();
            value_db += surveys.iter().map(|s| s.value_db).sum::<f64>();
            let survey_routes: Vec<Route> = surveys.iter().map(|s| s.route.clone()).collect();
            let survey_package = package_bytes(
                &lower,
                &survey_routes,
                None,
                "eval-survey survey flight",
                self.seed,
            )?;
            fly_and_fold(
                &survey_package,
                &self.map.truth,
                survey_routes.len(),
                &RunConfig {
                    seed: (self.seed ^ 0x5eed) + flight as u64,
                    ..self.run
                },
                (&mut folded, &mut survey_flown_m, &mut safety_events),
            )?;
        }
        let new_cells = newly_measured(accumulator, &folded);
        let (_, new_lower) =
            complete_with_mean(self.map, self.plan_settings, self.models, &folded)?;
        let plan = route_mission_fronts(
            &new_lower,
            &self.mission.depots,
            &self.mission.targets,
            Partition::Kmeans,
            self.settings.form,
            limits.capture_radius_m,
            &self.options,
        )
        .with_context(|| format!("planning after the {} survey", layout.label()))?;
        let result = self.fly(&new_lower, &plan.routes())?;
        Ok(PatternOutcome {
            pattern,
            flights: layout.flights,
            survey_m,
            survey_flown_m,
            value_db,
            new_cells,
            min_rss_dbm: result.min_rss_dbm,
            min_rss_1s_dbm: result.min_rss_1s_dbm,
            planned_dbm: planned_minimum_dbm(&plan),
            distance_m: result.distance_m,
            success: result.success,
            safety_events: safety_events + result.safety_events,
        })
    }
}

fn evaluate_mission(
    map: &EvalMap,
    settings: &SurveyEvalSettings,
    plan_settings: &PlanEvalSettings,
    models: &Models,
    (map_set, mission_seed, random_depots): (&str, u64, bool),
) -> anyhow::Result<SurveyMissionRecord> {
    let mut rng = ChaCha8Rng::seed_from_u64(mission_seed);
    let mission = draw_mission(
        map,
        plan_settings,
        models,
        &mut rng,
        (mission_seed, random_depots),
    )?;
    let accumulator = mission
        .accumulator
        .as_ref()
        .context("the survey setting keeps its measurements")?;
    let mean = mission
        .survey_mean
        .as_ref()
        .context("the survey setting keeps its completed mean")?;
    let lower = &mission.ckm;
    let observed = accumulator.mask();
    let run = mission_run(mission_seed, settings.level, plan_settings.q_min_dbm);
    let options = mission_options(mission_seed);
    let scoring = LayoutScoring {
        map,
        settings,
        plan_settings,
        models,
        mission: &mission,
        run,
        options,
        seed: mission_seed,
    };
    let patterns = LAYOUTS
        .iter()
        .map(|&layout| scoring.layout(layout, accumulator, mean, lower, &observed))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let distance_routes = routes_of(&mission.distance_plan)
        .iter()
        .map(|r| expand_with_via_points(&mission.fly, r))
        .collect::<Result<Vec<_>, _>>()?;
    let distance_only = scoring.fly(&mission.ckm, &distance_routes)?;
    let no_survey = scoring.fly(&mission.ckm, &mission.front_plan.routes())?;
    Ok(SurveyMissionRecord {
        map_set: map_set.into(),
        map: map.name.clone(),
        seed: mission_seed,
        distance_only_dbm: distance_only.min_rss_dbm,
        no_survey_dbm: no_survey.min_rss_dbm,
        no_survey_1s_dbm: no_survey.min_rss_1s_dbm,
        no_survey_distance_m: no_survey.distance_m,
        patterns,
    })
}

pub fn summarise(map_set: &str, records: &[SurveyMissionRecord]) -> Vec<SurveyRow> {
    let outcome = |r: &SurveyMissionRecord, layout: Layout| -> PatternOutcome {
        r.patterns
            .iter()
            .find(|o| o.pattern == layout.pattern && o.flights == layout.flights)
            .cloned()
            .unwrap_or_else(|| unreachable!("every layout is flown"))
    };
    let lawn_mower = Layout {
        pattern: SurveyPattern::LawnMower,
        flights: 1,
    };
    let n = records.len();
    let mut rows = Vec::new();
    let base: Vec<f64> = records.iter().map(|r| r.distance_only_dbm).collect();
    let none: Vec<f64> = records.iter().map(|r| r.no_survey_dbm).collect();
    let lawn: Vec<f64> = records
        .iter()
        .map(|r| outcome(r, lawn_mower).min_rss_dbm)
        .collect();
    let diff = |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x - y).collect() };
    let zero = Interval::default();
    rows.push(SurveyRow {
        map_set: map_set.into(),
        survey: "no further survey".into(),
        missions: n,
        survey_planned_m: 0.0,
        survey_flown_m: 0.0,
        value_db: 0.0,
        min_rss_dbm: t_interval(&none),
        min_rss_1s_dbm: t_interval(
            &records
                .iter()
                .map(|r| r.no_survey_1s_dbm)
                .collect::<Vec<_>>(),
        ),
        gain_vs_distance: t_interval(&diff(&none, &base)),
        gain_vs_no_survey: zero,
        gain_vs_lawn_mower: t_interval(&diff(&none, &lawn)),
        worst_vs_lawn_mower: diff(&none, &lawn).into_iter().fold(f64::INFINITY, f64::min),
        distance_ratio: f64::NAN,
        success: f64::NAN,
        safety_events: 0,
    });
    for layout in LAYOUTS {
        // Only the layouts every record flew (records written before a layout existed lack it).
        if !records.iter().all(|r| {
            r.patterns
                .iter()
                .any(|o| o.pattern == layout.pattern && o.flights == layout.flights)
        }) {
            continue;
        }
        let o: Vec<PatternOutcome> = records.iter().map(|r| outcome(r, layout)).collect();
        let rss: Vec<f64> = o.iter().map(|o| o.min_rss_dbm).collect();
        let mean =
            |f: &dyn Fn(&PatternOutcome) -> f64| o.iter().map(f).sum::<f64>() / n.max(1) as f64;
        let vs_lawn = diff(&rss, &lawn);
        rows.push(SurveyRow {
            map_set: map_set.into(),
            survey: layout.label(),
            missions: n,
            survey_planned_m: mean(&|o| o.survey_m),
            survey_flown_m: mean(&|o| o.survey_flown_m),
            value_db: mean(&|o| o.value_db),
            min_rss_dbm: t_interval(&rss),
            min_rss_1s_dbm: t_interval(&o.iter().map(|o| o.min_rss_1s_dbm).collect::<Vec<_>>()),
            gain_vs_distance: t_interval(&diff(&rss, &base)),
            gain_vs_no_survey: t_interval(&diff(&rss, &none)),
            gain_vs_lawn_mower: t_interval(&vs_lawn),
            worst_vs_lawn_mower: vs_lawn.into_iter().fold(f64::INFINITY, f64::min),
            distance_ratio: mean(&|o| o.distance_m)
                / (records.iter().map(|r| r.no_survey_distance_m).sum::<f64>() / n.max(1) as f64),
            success: mean(&|o| f64::from(u8::from(o.success))),
            safety_events: o.iter().map(|o| o.safety_events).sum(),
        });
    }
    rows
}

pub fn markdown(report: &SurveyEvalReport) -> String {
    let s = &report.settings;
    let mut out = format!(
        "# eval-survey\n\nOne more survey flight of {:.0} m per UAV after two days of survey logs, \
         then the proposed planner on the new calibrated {:.0} % lower bound, flown on the truth \
         (split {}, seed {}, {:.0} s).\n\n",
        s.budget_m,
        s.confidence * 100.0,
        s.split,
        s.seed,
        report.elapsed_s
    );
    out.push_str(
        "| map set | survey | missions | survey m (planned / flown) | open dB·cells flown | min RSS (dBm) | 1 s min RSS (dBm) | gain vs 1 (dB) | gain vs no survey (dB) | gain vs lawn-mower (dB) | worst vs lawn-mower (dB) | distance / no survey | success | safety |\n",
    );
    out.push_str(
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    let pm = |i: Interval| format!("{:+.1} ± {:.1}", i.mean, i.ci95);
    for r in &report.rows {
        out.push_str(&format!(
            "| {} | {} | {} | {:.0} / {:.0} | {:.0} | {:.1} ± {:.1} | {:.1} ± {:.1} | {} | {} | {} | {:+.1} | {:.3} | {:.2} | {} |\n",
            r.map_set,
            r.survey,
            r.missions,
            r.survey_planned_m,
            r.survey_flown_m,
            r.value_db,
            r.min_rss_dbm.mean,
            r.min_rss_dbm.ci95,
            r.min_rss_1s_dbm.mean,
            r.min_rss_1s_dbm.ci95,
            pm(r.gain_vs_distance),
            pm(r.gain_vs_no_survey),
            pm(r.gain_vs_lawn_mower),
            r.worst_vs_lawn_mower,
            r.distance_ratio,
            r.success,
            r.safety_events
        ));
    }
    if !report.skipped.is_empty() {
        out.push_str(&format!(
            "\n{} missions skipped (no survey flight could be planned; not in the rows):\n\n",
            report.skipped.len()
        ));
        for m in &report.skipped {
            out.push_str(&format!(
                "- {} / {} (seed {}): {}\n",
                m.map_set, m.map, m.seed, m.reason
            ));
        }
    }
    out
}

/// Runs the comparison and writes `eval_survey.json`, `missions.json` and `eval_survey.md`.
pub fn run(settings: &SurveyEvalSettings) -> anyhow::Result<SurveyEvalReport> {
    anyhow::ensure!(
        settings.budget_m.is_finite() && settings.budget_m > 0.0,
        "survey budget {} m: expected a positive length",
        settings.budget_m
    );
    let started = std::time::Instant::now();
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    let plan_settings = PlanEvalSettings {
        missions: settings.missions,
        fixtures: settings.fixtures.clone(),
        missions_per_fixture: settings.missions_per_fixture,
        targets: settings.targets,
        level: settings.level,
        confidence: settings.confidence,
        form: settings.form,
        split: settings.split,
        seed: settings.seed,
        out: settings.out.clone(),
        ..PlanEvalSettings::default()
    };
    let models = Models::load(&plan_settings)?;
    // Cities apart from eval-plan's (its test cities start at TEST_SEED_BASE, its validation
    // cities at VALIDATION_SEED_BASE + 1,000), so neither evaluation chooses on the other's.
    let sets = map_sets(
        &plan_settings,
        (TEST_SEED_BASE + 500, VALIDATION_SEED_BASE + 1_500),
        (1_000_033, 7_000_033),
    )?;
    let total: usize = sets.iter().map(|s| s.missions.len()).sum();
    let bar = indicatif::ProgressBar::new(total as u64);
    let mut rows = Vec::new();
    let mut records = Vec::new();
    let mut skipped = Vec::new();
    for MapSet {
        name,
        maps,
        missions,
    } in &sets
    {
        if missions.is_empty() {
            continue;
        }
        let mut set_records = Vec::new();
        for (k, &(map_index, seed)) in missions.iter().enumerate() {
            let map = &maps[map_index];
            match evaluate_mission(
                map,
                settings,
                &plan_settings,
                &models,
                (name, seed, k % 2 == 1),
            ) {
                Ok(record) => set_records.push(record),
                Err(e) if survey_refusal(&e).is_some() => {
                    bar.println(format!(
                        "{name}: mission {k} on {} skipped: {e:#}",
                        map.name
                    ));
                    skipped.push(SkippedMission {
                        map_set: name.to_string(),
                        map: map.name.clone(),
                        seed,
                        reason: format!("{e:#}"),
                    });
                }
                Err(e) => {
                    return Err(e.context(format!("{name}: mission {k} on {}", map.name)));
                }
            }
            bar.inc(1);
        }
        rows.extend(summarise(name, &set_records));
        records.extend(set_records);
    }
    bar.finish();
    let report = SurveyEvalReport {
        settings: settings.clone(),
        rows,
        skipped,
        elapsed_s: started.elapsed().as_secs_f64(),
    };
    write_atomic(
        &settings.out.join("eval_survey.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write_atomic(
        &settings.out.join("missions.json"),
        serde_json::to_string_pretty(&records)?.as_bytes(),
    )?;
    write_atomic(
        &settings.out.join("eval_survey.md"),
        markdown(&report).as_bytes(),
    )?;
    Ok(report)
}
