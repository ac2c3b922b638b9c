//! The settings of the evaluation commands and the demo as flags: clap's side of the library
//! settings structs, each converted once into its library type.

use std::path::PathBuf;

use ckmfly_ckm::build::CompletionMethod;
use ckmfly_eval::plan_eval::{PlanEvalSettings, PlanSplit, PlannerMap};
use ckmfly_eval::route_eval::RouteEvalSettings;
use ckmfly_eval_maps::ckm_eval::{CkmEvalSettings, Split};
use ckmfly_fronts::p0::P0Form;
use ckmfly_mission::demo::DemoSettings;
use ckmfly_route::objective::ObjectiveKind;

use crate::choice::choice;

/// What `eval-ckm` evaluates and where it writes.
#[derive(Debug, Clone, clap::Args)]
pub struct CkmEvalArgs {
    /// Diffusion model folder (skipped when missing).
    #[arg(long, default_value = "models/ckm-diffusion")]
    pub diffusion: PathBuf,
    /// Regression UNet folder (skipped when missing).
    #[arg(long, default_value = "models/ckm-regression")]
    pub regression: PathBuf,
    /// Held-out procedural cities (seeds from 1,000,000).
    #[arg(long, default_value_t = 6)]
    pub test_maps: usize,
    /// Folder of ray-traced `.npy` maps (8 m cells).
    #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
    pub fixtures: PathBuf,
    /// Score on the ray-traced maps as the ray tracer wrote them, speckle and all, instead of
    /// the de-speckled truth (to measure what de-speckling changes).
    #[arg(long)]
    pub raw_truth: bool,
    /// Observed fractions of the free cells.
    #[arg(long, value_delimiter = ',', default_value = "0.01,0.05,0.1")]
    pub coverages: Vec<f64>,
    /// Diffusion samples averaged per map.
    #[arg(long, default_value_t = 8)]
    pub samples: usize,
    /// Maps for the DDIM-20 vs DDPM-1000 comparison (5 % random cells).
    #[arg(long, default_value_t = 4)]
    pub ddpm_maps: usize,
    /// Report folder (ckm_eval.json, ckm_eval.md, ckm_figure.png).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Geometry model folder (skipped when missing).
    #[arg(long, default_value = "models/ckm-geo2")]
    pub geo: PathBuf,
    /// Which maps: `test` (held-out seeds from 1,000,000 and every fixture scene) or
    /// `validation` (seeds from 500,000 and the selection scene only), where choices are made.
    #[arg(long, value_parser = choice::<Split>(), default_value_t = Split::Test)]
    pub split: Split,
    /// The fixture scene that design choices are made on; the others only report.
    #[arg(long, default_value = ckmfly_ckm::calibrate::SELECTION_SCENE)]
    pub selection_scene: String,
    /// Range of the per-map measurement noise σ, LOW,HIGH dB (`0,0` with `--gnss-sigma-m 0`
    /// for exact measurements, the earlier tables' setting).
    #[arg(long, value_delimiter = ',', num_args = 2, default_values_t = [1.0, 3.0])]
    pub noise_db: Vec<f64>,
    /// GNSS error per axis (m, 1 σ).
    #[arg(long, default_value_t = 1.5)]
    pub gnss_sigma_m: f64,
}

impl From<CkmEvalArgs> for CkmEvalSettings {
    fn from(a: CkmEvalArgs) -> Self {
        CkmEvalSettings {
            diffusion: a.diffusion,
            regression: a.regression,
            test_maps: a.test_maps,
            fixtures: a.fixtures,
            coverages: a.coverages,
            samples: a.samples,
            ddpm_maps: a.ddpm_maps,
            out: a.out,
            geo: a.geo,
            split: a.split,
            selection_scene: a.selection_scene,
            noise_db: a.noise_db,
            gnss_sigma_m: a.gnss_sigma_m,
            truth: truth_of(a.raw_truth),
        }
    }
}

/// What `eval-route` evaluates and where it writes.
#[derive(Debug, Clone, clap::Args)]
pub struct RouteEvalArgs {
    /// GAT weights (GAT rows are skipped when missing) [default: the shipped models/route-gat].
    #[arg(long)]
    pub gat_model: Option<PathBuf>,
    /// Uniform instances per size.
    #[arg(long, default_value_t = 100)]
    pub instances: usize,
    /// Sizes (nodes, the depot one of them) solved exactly; at most 14.
    #[arg(long, value_delimiter = ',', default_value = "8,10,12")]
    pub exact_sizes: Vec<usize>,
    /// Larger sizes, measured against long ILS runs.
    #[arg(long, value_delimiter = ',', default_value = "20,25,50,100")]
    pub large_sizes: Vec<usize>,
    /// Kicks per node of the reference ILS on the large sizes.
    #[arg(long, default_value_t = 200)]
    pub reference_kicks_per_node: usize,
    /// Held-out procedural cities (seeds from 1,000,000) for the CKM objective.
    #[arg(long, default_value_t = 20)]
    pub ckm_maps: usize,
    /// Missions per map on the CKM objective.
    #[arg(long, default_value_t = 5)]
    pub missions_per_map: usize,
    /// Nodes (targets + depot) per CKM mission, solved exactly.
    #[arg(long, default_value_t = 11)]
    pub ckm_nodes: usize,
    /// λ of the communication-aware objectives (m/dB).
    #[arg(long, default_value_t = 10.0)]
    pub lambda: f64,
    /// Folder of ray-traced `.npy` maps (8 m cells).
    #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
    pub fixtures: PathBuf,
    /// Folder of TSPLIB `.tsp` files whose COMMENT gives the optimal length.
    #[arg(long, default_value = "host-trainer/tests/fixtures/tsplib")]
    pub tsplib: PathBuf,
    /// Report folder.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
}

impl From<RouteEvalArgs> for RouteEvalSettings {
    fn from(a: RouteEvalArgs) -> Self {
        RouteEvalSettings {
            gat_model: a.gat_model,
            instances: a.instances,
            exact_sizes: a.exact_sizes,
            large_sizes: a.large_sizes,
            reference_kicks_per_node: a.reference_kicks_per_node,
            ckm_maps: a.ckm_maps,
            missions_per_map: a.missions_per_map,
            ckm_nodes: a.ckm_nodes,
            lambda: a.lambda,
            fixtures: a.fixtures,
            tsplib: a.tsplib,
            out: a.out,
        }
    }
}

/// Settings of `ckmfly eval-plan`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlanEvalArgs {
    /// Missions on procedural cities (one city each; held-out seeds from 3,000,000, or
    /// validation seeds with --split validation).
    #[arg(long, default_value_t = 50)]
    pub missions: usize,
    /// Folder of ray-traced `.npy` maps (64 × 64, 8 m cells; heights in `heights/`); skipped
    /// when missing or on the validation split.
    #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
    pub fixtures: PathBuf,
    /// Score on the ray-traced maps as the ray tracer wrote them, speckle and all, instead of
    /// the de-speckled truth (to measure what de-speckling changes).
    #[arg(long)]
    pub raw_truth: bool,
    /// Ray-traced maps flown on the validation split beside its cities (the corpus's
    /// validation split, `corpus/raytraced/validation`, for choices and calibrations that
    /// must see ray-traced cities); refused on the test split.
    #[arg(long)]
    pub validation_fixtures: Option<PathBuf>,
    /// Missions per fixture map.
    #[arg(long, default_value_t = 5)]
    pub missions_per_fixture: usize,
    /// Targets per mission.
    #[arg(long, default_value_t = 10)]
    pub targets: usize,
    /// Trained actor folder (`actor_float.json`, from `ckmfly train-sac`) [default: the shipped
    /// models/sac].
    #[arg(long)]
    pub actor: Option<PathBuf>,
    /// Disturbance level of every flight (multiple of the nominal profile).
    #[arg(long, default_value_t = 1.0)]
    pub level: f64,
    /// Outage threshold q_min (dBm).
    #[arg(long, default_value_t = -95.0)]
    pub q_min_dbm: f64,
    /// The planner's CKM: survey (two days of survey logs, completed; the lower bound) or
    /// truth-noise (the true map plus independent cell noise).
    #[arg(long, value_parser = choice::<PlannerMap>(), default_value_t = PlannerMap::Survey)]
    pub planner_map: PlannerMap,
    /// Noise of the planner's CKM in the truth-noise setting (dB per cell).
    #[arg(long, default_value_t = 2.0)]
    pub ckm_noise_db: f64,
    /// Completion of the survey setting.
    #[arg(long, value_parser = choice::<CompletionMethod>(), default_value_t = CompletionMethod::Auto)]
    pub completion: CompletionMethod,
    /// Survey legs per receiver per day (two receivers, two days).
    #[arg(long, default_value_t = 4)]
    pub survey_legs: usize,
    /// Confidence of the calibrated lower bound the survey setting plans on.
    #[arg(long, default_value_t = 0.95)]
    pub confidence: f64,
    /// Plan on mean − z·spread instead, uncalibrated (survey setting).
    #[arg(long, conflicts_with = "confidence")]
    pub z: Option<f32>,
    /// The front planner's length budget as a fraction of the shortest tour (the budget form
    /// of P0); give --lambda for the λ form instead.
    #[arg(long, conflicts_with = "lambda")]
    pub max_detour: Option<f64>,
    /// λ of the front planner's P0 (m/dB).
    #[arg(long)]
    pub lambda: Option<f64>,
    /// Scenario P0 (the robust row): the quantile of a tour's worst link over the draws that
    /// ranks the candidates, in (0, 1).
    #[arg(long, default_value_t = ckmfly_fronts::p0::ScenarioRule::DEFAULT.quantile)]
    pub scenario_quantile: f64,
    /// Scenario P0's no-regret α: a detour must not lose to the shortest tour on more than
    /// this share of the draws, in [0, 1).
    #[arg(long, default_value_t = ckmfly_fronts::p0::ScenarioRule::DEFAULT.regret_alpha)]
    pub scenario_alpha: f64,
    /// Joint draws of the map per mission (0: no robust plan, the row repeats the proposed).
    #[arg(long, default_value_t = 32)]
    pub scenario_draws: usize,
    /// Correlation range of the draws' errors (cells).
    #[arg(long, default_value_t = ckmfly_ckm::draws::DEFAULT_RANGE_CELLS)]
    pub draw_range_cells: f64,
    /// The draws' per-cell score distribution.
    #[arg(long, value_parser = choice::<ckmfly_ckm::draws::Marginal>(), default_value_t = ckmfly_ckm::draws::Marginal::Empirical)]
    pub draw_marginal: ckmfly_ckm::draws::Marginal,
    /// Which cities: test (held-out cities and every fixture) or validation (choices).
    #[arg(long, value_parser = choice::<PlanSplit>(), default_value_t = PlanSplit::Test)]
    pub split: PlanSplit,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/eval_plan")]
    pub out: PathBuf,
    /// Format of the figures: png, or svg for papers and slides.
    #[arg(long, value_parser = choice::<ckmfly_report::render::FigureFormat>(), default_value_t = ckmfly_report::render::FigureFormat::Png)]
    pub figure_format: ckmfly_report::render::FigureFormat,
    /// Also write every mission's proposed plan flown by the SAC actor as a package
    /// (`<map>_<seed>.ckmf`) and each map's truth (`<map>_truth.npy`) here, for
    /// `ckmfly export-adversaries --base` and `ckmfly-hil faults --truth`.
    #[arg(long)]
    pub packages_out: Option<PathBuf>,
}

/// The ray-traced truth a `--raw-truth` flag asks for.
fn truth_of(raw_truth: bool) -> ckmfly_radio::speckle::Truth {
    if raw_truth {
        ckmfly_radio::speckle::Truth::Raw
    } else {
        ckmfly_radio::speckle::Truth::Despeckled
    }
}

impl TryFrom<PlanEvalArgs> for PlanEvalSettings {
    type Error = anyhow::Error;
    fn try_from(a: PlanEvalArgs) -> anyhow::Result<Self> {
        use anyhow::Context;
        let form =
            P0Form::from_options(a.max_detour, a.lambda).context("--max-detour / --lambda")?;
        Ok(PlanEvalSettings {
            missions: a.missions,
            fixtures: a.fixtures,
            truth: truth_of(a.raw_truth),
            validation_fixtures: a.validation_fixtures,
            missions_per_fixture: a.missions_per_fixture,
            targets: a.targets,
            actor: a.actor,
            level: a.level,
            q_min_dbm: a.q_min_dbm,
            planner_map: a.planner_map,
            ckm_noise_db: a.ckm_noise_db,
            completion: a.completion,
            survey_legs: a.survey_legs,
            confidence: a.confidence,
            z: a.z,
            form,
            scenario: ckmfly_eval::plan_eval::ScenarioSettings {
                rule: ckmfly_fronts::p0::ScenarioRule {
                    quantile: a.scenario_quantile,
                    regret_alpha: a.scenario_alpha,
                },
                draws: a.scenario_draws,
                range_cells: a.draw_range_cells,
                marginal: a.draw_marginal,
            },
            split: a.split,
            seed: a.seed,
            out: a.out,
            figure_format: a.figure_format,
            packages_out: a.packages_out,
        })
    }
}

/// Settings of `ckmfly demo`.
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Output folder (logs, mission file, CKM, packages, flight logs, figures, report).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Procedural city seed [default: the demo city, which training and selection never saw].
    #[arg(long, default_value_t = ckmfly_mission::assets::DEMO_CITY_SEED)]
    pub city_seed: u64,
    /// Inspection targets.
    #[arg(long, default_value_t = 12)]
    pub targets: usize,
    /// Survey legs per receiver per day (two receivers, two days).
    #[arg(long, default_value_t = 4)]
    pub survey_legs: usize,
    /// HIL runs per UAV per disturbance level.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Disturbance levels (multiples of the nominal profile).
    #[arg(long, value_delimiter = ',', default_value = "0.5,1,1.5")]
    pub levels: Vec<f64>,
    /// Completion method of the CKM: auto (the geometry model over the city's heights and
    /// station), or any other (diffusion: the data alone, the earlier default).
    #[arg(long, value_parser = choice::<CompletionMethod>(), default_value_t = CompletionMethod::Auto)]
    pub method: CompletionMethod,
    /// Diffusion samples.
    #[arg(long, default_value_t = 8)]
    pub samples: usize,
    /// Training folder of the completion model [default: models/ckm-diffusion or
    /// models/ckm-regression].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Trained actor folder, flown in the comparison's SAC row [default: the shipped
    /// models/sac].
    #[arg(long)]
    pub actor: Option<PathBuf>,
    /// Objective of the proposed order: bottleneck (P0), mean-link or distance.
    #[arg(long, value_parser = choice::<ObjectiveKind>(), default_value_t = ObjectiveKind::Bottleneck)]
    pub objective: ObjectiveKind,
    /// λ of the objective (m/dB).
    #[arg(long, default_value_t = 10.0)]
    pub lambda_m_per_db: f64,
    /// RSS noise of the aircraft's radio (dB).
    #[arg(long, default_value_t = 2.0)]
    pub rss_noise_db: f64,
    /// Outage threshold (dBm).
    #[arg(long, default_value_t = -95.0)]
    pub q_min_dbm: f64,
    /// Replace an existing output folder that is not a previous demo's (a previous demo's
    /// output is always replaced).
    #[arg(long)]
    pub force: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Format of the figures: png, or svg for papers and slides.
    #[arg(long, value_parser = choice::<ckmfly_report::render::FigureFormat>(), default_value_t = ckmfly_report::render::FigureFormat::Png)]
    pub figure_format: ckmfly_report::render::FigureFormat,
    /// Sign the planned packages with this operator key (`ckmfly keygen`).
    #[arg(long)]
    pub sign_key: Option<PathBuf>,
    /// Length of the active survey flight each UAV flies before the surveyed plan (m).
    #[arg(long, default_value_t = 1_000.0)]
    pub survey_budget_m: f64,
}

impl From<DemoArgs> for DemoSettings {
    fn from(a: DemoArgs) -> Self {
        DemoSettings {
            out: a.out,
            city_seed: a.city_seed,
            targets: a.targets,
            survey_legs: a.survey_legs,
            runs: a.runs,
            levels: a.levels,
            method: a.method,
            samples: a.samples,
            model: a.model,
            actor: a.actor,
            objective: a.objective,
            lambda_m_per_db: a.lambda_m_per_db,
            rss_noise_db: a.rss_noise_db,
            q_min_dbm: a.q_min_dbm,
            force: a.force,
            quiet: a.quiet,
            figure_format: a.figure_format,
            sign_key: a.sign_key,
            survey_budget_m: a.survey_budget_m,
        }
    }
}

/// `ckmfly eval-survey`.
#[derive(clap::Args)]
pub struct SurveyEvalArgs {
    /// Missions on procedural cities (held-out seeds from 3,000,500, or validation seeds from
    /// 2,501,500 with --split validation).
    #[arg(long, default_value_t = 30)]
    pub missions: usize,
    /// Folder of ray-traced `.npy` maps; skipped when missing or on the validation split.
    #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
    pub fixtures: PathBuf,
    /// Missions per fixture map.
    #[arg(long, default_value_t = 3)]
    pub missions_per_fixture: usize,
    /// Targets per mission.
    #[arg(long, default_value_t = 10)]
    pub targets: usize,
    /// Survey flight length per UAV, depot to depot (m).
    #[arg(long, default_value_t = 1_000.0)]
    pub budget_m: f64,
    /// Side of the active survey's site blocks (cells).
    #[arg(long, default_value_t = 3)]
    pub block_cells: usize,
    /// Disturbance level of every flight.
    #[arg(long, default_value_t = 1.0)]
    pub level: f64,
    /// Confidence of the calibrated lower bound.
    #[arg(long, default_value_t = 0.95)]
    pub confidence: f64,
    /// Which cities: test (held-out cities and every fixture) or validation (choices).
    #[arg(long, value_parser = choice::<PlanSplit>(), default_value_t = PlanSplit::Test)]
    pub split: PlanSplit,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/eval_survey")]
    pub out: PathBuf,
}

impl From<SurveyEvalArgs> for ckmfly_eval::survey_eval::SurveyEvalSettings {
    fn from(a: SurveyEvalArgs) -> Self {
        ckmfly_eval::survey_eval::SurveyEvalSettings {
            missions: a.missions,
            fixtures: a.fixtures,
            missions_per_fixture: a.missions_per_fixture,
            targets: a.targets,
            budget_m: a.budget_m,
            block_cells: a.block_cells,
            level: a.level,
            confidence: a.confidence,
            form: ckmfly_fronts::p0::P0Form::DEFAULT,
            split: a.split,
            seed: a.seed,
            out: a.out,
        }
    }
}
