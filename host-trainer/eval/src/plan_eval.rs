//! `ckmfly eval-plan`: the paper's comparison, scored the way a user judges a plan. Every method
//! plans one mission, flies it through the same firmware controller and HIL plant (the same
//! disturbance seed per mission for every method) and is scored on the true map.
//!
//! Every mission: a map (held-out procedural city, or a ray-traced fixture map), depots (the
//! corner pair on even missions, random launch sites in the clear region on odd ones), 10
//! targets, K-means partition, and the planner's CKM:
//! - `survey` (default): what the product sees. Two days of simulated survey flights (as in the
//!   demo) are accumulated and completed (`auto`: the geometry model with the city's heights
//!   and stations, else diffusion), and the planners plan on the lower confidence bound;
//! - `truth-noise`: the true map plus independent cell noise, a kinder second setting.
//!
//! The methods are the entries of [`PlanMethod`]; method 1 is the baseline every paired
//! difference is taken against. The oracle is P0 over the leg fronts of the *true* map (the
//! same capture disks, clearance and continuous thresholds as the planner): the best planned
//! worst link any order and any paths reach within a given tour length.
//!
//! Per mission and method: whole-flight minimum (the HIL's, per simulation step), transit
//! minimum (outside the capture disks and the depot disk), the forced floor F (the least, over
//! the depot and the targets, of the best clear cell within the capture radius: what every
//! trajectory must touch), the achievable bound (the oracle within the proposed plan's
//! length), the share of headroom captured, time and distance below −90 / −95 / −100 dBm,
//! the longest continuous outage below q_min, and the P0 value of the planned tours.

use std::path::{Path, PathBuf};

use anyhow::Context;
use ckmfly_ckm::accumulate::Accumulator;
use ckmfly_ckm::build::{Completer, CompletionMethod, NoNetworks};
use ckmfly_ckm::calibrate::conformal_dir;
use ckmfly_ckm::complete::Sparse;
use ckmfly_ckm::conformal::BoundRule;
use ckmfly_ckm::geometry::{GeoInputs, LinkGeometry};
use ckmfly_ckm::survey::random_survey;
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::score::RunConfig;
use ckmfly_shared::owned::{OwnedActor, OwnedPackage};
use ckmfly_unet::inference::CkmNet;
use ckmfly_unet::{GeometryNetwork, SampledNetwork};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use ckmfly_fronts::fronts::{LegGrid, NodeFronts, target_radius_m};
use ckmfly_fronts::mission::{
    FrontMissionPlan, ScenarioMaps, route_mission_fronts, route_mission_scenario,
};
use ckmfly_fronts::p0::{self, P0Form, ScenarioRule};
use ckmfly_fronts::promise::{CalibrationWorld, PathCalibrations, TourCells, TourLink};
use ckmfly_mission::score::MissionResult;
use ckmfly_package::build::{FlightLimits, QualityRange, build_package};
use ckmfly_package::quantise::FloatMlp;
use ckmfly_radio::files::write_atomic;
use ckmfly_radio::map::RadioMap;
use ckmfly_radio::speckle::Truth;
use ckmfly_report::plan_figure::Bar;
use ckmfly_report::stats::{Interval, interval, mean_ci95};
use ckmfly_route::astar::FlyGrid;
use ckmfly_route::comm_astar::{LinkCost, expand_tour};
use ckmfly_route::graph::{MissionGraph, fly_grid};
use ckmfly_route::instances::largest_clear_region;
use ckmfly_route::legs::{Route, expand_with_via_points};
use ckmfly_route::objective::{Objective, TourCost};
use ckmfly_route::plan::{Method, MissionPlan, Partition, SolveOptions, route_mission};
use ckmfly_route::targets::{draw_targets, nearest_free};
use ckmfly_route::three_opt::nearest_neighbour;
use ckmfly_sac::policy::{Pilot, fly, load_actor};
use ckmfly_sac::scenario::noisy_ckm;
use ckmfly_sac::{TEST_SEED_BASE, VALIDATION_SEED_BASE};

/// The planner's CKM.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum PlannerMap {
    /// Two days of survey logs, accumulated and completed; the lower confidence bound.
    Survey,
    /// The true map plus independent cell noise.
    TruthNoise,
}

/// Which cities the procedural missions fly.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum PlanSplit {
    /// Held-out cities (seeds from 3,000,000) and every fixture map: what the tables report.
    Test,
    /// Validation cities (seeds from 2,500,000), no fixtures: where choices are made.
    Validation,
}

/// How the robust method draws and chooses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScenarioSettings {
    /// The choice among the candidate tours.
    pub rule: ScenarioRule,
    /// Joint draws of the map per mission.
    pub draws: usize,
    /// Correlation range of the draws' errors (cells).
    pub range_cells: f64,
    /// The draws' per-cell score distribution.
    #[serde(default = "empirical")]
    pub marginal: ckmfly_ckm::draws::Marginal,
}

fn empirical() -> ckmfly_ckm::draws::Marginal {
    ckmfly_ckm::draws::Marginal::Empirical
}

impl Default for ScenarioSettings {
    fn default() -> Self {
        ScenarioSettings {
            rule: ScenarioRule::DEFAULT,
            draws: 32,
            range_cells: ckmfly_ckm::draws::DEFAULT_RANGE_CELLS,
            marginal: ckmfly_ckm::draws::Marginal::Empirical,
        }
    }
}

/// Settings of `ckmfly eval-plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanEvalSettings {
    /// Missions on procedural cities (one city each).
    pub missions: usize,
    /// Folder of ray-traced `.npy` maps (64 × 64, 8 m cells; heights in `heights/`); skipped
    /// when missing or on the validation split.
    pub fixtures: PathBuf,
    /// How the ray-traced maps' truth is taken (de-speckled unless measuring the raw one).
    #[serde(default)]
    pub truth: Truth,
    /// Ray-traced maps flown on the validation split beside its cities (refused on the test
    /// split, whose fixtures are `fixtures`).
    #[serde(default)]
    pub validation_fixtures: Option<PathBuf>,
    /// Missions per fixture map.
    pub missions_per_fixture: usize,
    /// Targets per mission.
    pub targets: usize,
    /// Trained actor folder (`actor_float.json`, from `ckmfly train-sac`); `None`: the shipped
    /// `models/sac`.
    #[serde(default)]
    pub actor: Option<PathBuf>,
    /// Disturbance level of every flight (multiple of the nominal profile).
    pub level: f64,
    /// Outage threshold q_min (dBm): outage time, the longest outage, the CKM-cost A*.
    pub q_min_dbm: f64,
    /// The planner's CKM.
    pub planner_map: PlannerMap,
    /// Noise of the planner's CKM in the truth-noise setting (dB per cell).
    pub ckm_noise_db: f64,
    /// Completion of the survey setting.
    pub completion: CompletionMethod,
    /// Survey legs per receiver per day (two receivers, two days, as the demo).
    pub survey_legs: usize,
    /// Confidence of the calibrated lower bound the survey setting plans on.
    pub confidence: f64,
    /// Plan on mean − z·spread instead, uncalibrated (survey setting).
    pub z: Option<f32>,
    /// The front planner's P0.
    pub form: P0Form,
    /// Scenario P0 of the robust method (survey setting).
    pub scenario: ScenarioSettings,
    /// Which cities.
    pub split: PlanSplit,
    /// Seed.
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
    /// Format of the figures.
    pub figure_format: ckmfly_report::render::FigureFormat,
    /// Where to write each mission's proposed-plan SAC package and each map's truth (none: not
    /// written).
    #[serde(default)]
    pub packages_out: Option<PathBuf>,
}

impl Default for PlanEvalSettings {
    fn default() -> Self {
        PlanEvalSettings {
            missions: 50,
            fixtures: "host-trainer/tests/fixtures/raytraced".into(),
            truth: Truth::Despeckled,
            validation_fixtures: None,
            missions_per_fixture: 5,
            targets: 10,
            actor: None,
            level: 1.0,
            q_min_dbm: -95.0,
            planner_map: PlannerMap::Survey,
            ckm_noise_db: 2.0,
            completion: CompletionMethod::Auto,
            survey_legs: 4,
            confidence: 0.95,
            z: None,
            form: P0Form::DEFAULT,
            scenario: ScenarioSettings::default(),
            split: PlanSplit::Test,
            seed: 1,
            out: "out/eval_plan".into(),
            figure_format: ckmfly_report::render::FigureFormat::Png,
            packages_out: None,
        }
    }
}

/// Who flies the legs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FlightLaw {
    /// The firmware's proportional law along the waypoints (the package carries no actor).
    Proportional,
    /// The int8 SAC actor in the firmware.
    Sac,
}

/// A way to plan and fly a mission: one row of every table. Adding a baseline is one variant
/// here, its label, its flight law and its routes in [`PlanMethod::routes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum PlanMethod {
    /// 1: distance-only order, shortest A* legs, the proportional law (the baseline).
    DistanceP,
    /// 2: the same order and legs flown by the SAC actor.
    DistanceSac,
    /// 3: the distance-only order, legs by A* on a CKM cost grid, the proportional law.
    CostAstarP,
    /// 4: a random order, shortest legs, SAC.
    RandomSac,
    /// 5: nearest-unvisited order made up front, SAC: a stand-in for the paper's joint SAC
    /// (one agent choosing the next target while it flies), which is not trained yet.
    NearestSac,
    /// The communication-aware order (P0 bottleneck objective, ILS) with shortest legs and
    /// the proportional law: what the order alone buys.
    OrderOnlyP,
    /// 6: proposed: P0 over the leg fronts (order and corridors), the proportional law.
    Proposed,
    /// The proposed plan flown by SAC.
    ProposedSac,
    /// Scenario P0 on joint draws of the survey's CKM (candidates from the fronts on the bound
    /// and the mean, chosen by a low quantile of the tour's worst link with the no-regret
    /// rule), the proportional law; on the truth-noise setting, which has no draws, the
    /// proposed plan.
    Robust,
    /// The proposed planner again after the proposed flight's RSS logs (the firmware's ring,
    /// 2 dB radio noise) are folded into the survey's CKM, flown by the proportional law: what
    /// a user who flies once and plans again gets (survey setting; the proposed plan itself on
    /// truth-noise).
    Replanned,
}

impl PlanMethod {
    /// Every method, in the tables' order.
    pub const ALL: [PlanMethod; 10] = [
        PlanMethod::DistanceP,
        PlanMethod::DistanceSac,
        PlanMethod::CostAstarP,
        PlanMethod::RandomSac,
        PlanMethod::NearestSac,
        PlanMethod::OrderOnlyP,
        PlanMethod::Proposed,
        PlanMethod::ProposedSac,
        PlanMethod::Robust,
        PlanMethod::Replanned,
    ];
    /// The method every other is paired against.
    pub const BASELINE: PlanMethod = PlanMethod::DistanceP;

    /// The row label of the tables.
    pub fn label(self) -> &'static str {
        match self {
            PlanMethod::DistanceP => "1 distance TSP + P-controller",
            PlanMethod::DistanceSac => "2 distance TSP + SAC",
            PlanMethod::CostAstarP => "3 TSP + CKM-cost A* + P-controller",
            PlanMethod::RandomSac => "4 random order + SAC",
            PlanMethod::NearestSac => "5 nearest-unvisited + SAC (stand-in for joint SAC)",
            PlanMethod::OrderOnlyP => "comm-aware order, shortest legs + P-controller",
            PlanMethod::Proposed => "6 P0 over leg fronts + P-controller (proposed)",
            PlanMethod::ProposedSac => "P0 over leg fronts + SAC",
            PlanMethod::Robust => "scenario P0 on joint draws + P-controller",
            PlanMethod::Replanned => "proposed, re-planned after one flight's RSS logs",
        }
    }

    /// Who flies it.
    pub fn law(self) -> FlightLaw {
        match self {
            PlanMethod::DistanceP
            | PlanMethod::CostAstarP
            | PlanMethod::OrderOnlyP
            | PlanMethod::Proposed
            | PlanMethod::Robust
            | PlanMethod::Replanned => FlightLaw::Proportional,
            _ => FlightLaw::Sac,
        }
    }
}

/// Flight figures a user judges a plan by (one mission, all UAVs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightMetrics {
    /// The mission's outcome as the HIL scores it (success, distance, whole-flight minimum…).
    pub result: MissionResult,
    /// Lowest true RSS outside the capture disks and the depot disk (dBm).
    pub transit_min_dbm: f64,
    /// Time and distance flown below each of [`BELOW_DBM`] (all UAVs).
    pub below: [Below; 3],
    /// Longest continuous stretch below q_min (s).
    pub longest_outage_s: f64,
    /// The planned tours' P0 value on the planning map, Σ L − λ·min B (m; λ of the lambda
    /// form, else 10 m/dB).
    pub p0_value_m: f64,
    /// Where the lowest true RSS of the flight was met, per control tick (m).
    pub worst_at_m: [f64; 2],
    /// Its distance from the planned polyline (m): tracking error where it matters.
    pub worst_off_plan_m: f64,
    /// Its distance from the nearest mission node (depot or target) (m).
    pub worst_from_node_m: f64,
    /// Each UAV's whole-flight minimum of the true RSS (dBm), in the order of the routes.
    #[serde(default)]
    pub uav_min_rss_dbm: Vec<f64>,
}

/// The thresholds of [`FlightMetrics::below`] (dBm).
pub const BELOW_DBM: [f64; 3] = [-90.0, -95.0, -100.0];

/// What a flight spent below one RSS threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Below {
    /// The threshold (dBm).
    pub threshold_dbm: f64,
    /// Time below it (s).
    pub time_s: f64,
    /// Distance flown below it (m).
    pub distance_m: f64,
}

impl Below {
    /// Nothing yet below each of [`BELOW_DBM`].
    fn none() -> [Below; 3] {
        BELOW_DBM.map(|threshold_dbm| Below {
            threshold_dbm,
            time_s: 0.0,
            distance_m: 0.0,
        })
    }
}

/// A method's time below one threshold, over a map set's missions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeBelow {
    /// The threshold (dBm).
    pub threshold_dbm: f64,
    /// Time below it per mission (s).
    pub time_s: Interval,
}

/// One method's row of `eval_plan.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodRow {
    /// Map set.
    pub map_set: String,
    /// Method.
    pub method: String,
    /// Missions.
    pub missions: usize,
    /// Fraction of missions flown to completion.
    pub success_rate: Interval,
    /// Total distance (m).
    pub distance_m: Interval,
    /// Whole-flight minimum true RSS (dBm).
    pub min_rss_dbm: Interval,
    /// Lowest 1 s mean of the flown RSS, averaged in linear power (dBm): a minimum one
    /// ray-tracer cell cannot set.
    #[serde(default)]
    pub min_rss_1s_dbm: Interval,
    /// The 1 s minimum minus method 1's, per mission (dB, t interval).
    #[serde(default)]
    pub min_rss_1s_gain_db: Interval,
    /// Transit minimum (dBm).
    pub transit_min_dbm: Interval,
    /// Time below each of [`BELOW_DBM`] (s).
    pub time_below: [TimeBelow; 3],
    /// Longest outage below q_min (s).
    pub longest_outage_s: Interval,
    /// Distance over method 1's, per mission.
    pub distance_ratio_to_1: Interval,
    /// Whole-flight minimum minus method 1's, per mission (dB, t interval).
    pub min_rss_gain_db: Interval,
    /// The lowest per-mission gain over method 1 (dB): how far below the baseline it can end.
    pub worst_gain_db: f64,
    /// Share of the headroom captured, (min − baseline) / (bound − baseline), over the
    /// missions with headroom.
    pub headroom_share: Interval,
    /// Geofence exits + no-fly entries, all missions.
    pub safety_events: u32,
}

/// What bounds the missions of one map set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoundRow {
    /// Map set.
    pub map_set: String,
    /// Forced floor F on the true map (dBm).
    pub forced_floor_dbm: Interval,
    /// The oracle's best planned worst link within the planner's length budget (dBm): the
    /// achievable bound the headroom is measured to.
    pub bound_dbm: Interval,
    /// The same within the proposed plan's own tour lengths (dBm).
    pub bound_at_length_dbm: Interval,
    /// Bound minus the baseline's flown minimum (dB).
    pub headroom_db: Interval,
    /// Missions with less than 1 dB of headroom (reported apart in the gains).
    pub no_headroom_share: f64,
    /// The proposed method's flown minimum minus the bound at its own length (dB; ≤ 0 up to
    /// the flight).
    pub proposed_gap_to_bound_db: Interval,
    /// The proposed plan's planned worst link on the planning map minus its flown minimum on
    /// the truth (dB): what the map's errors cost.
    pub planned_minus_flown_db: Interval,
    /// Scenario P0's stated 95 % bound minus the robust method's flown minimum (dB; NaN
    /// without draws).
    #[serde(default)]
    pub robust_promised_minus_flown_db: Interval,
    /// Share of missions whose flown minimum holds scenario P0's stated 95 % bound (NaN
    /// without draws).
    #[serde(default)]
    pub robust_promise_held: f64,
    /// The proposed plan's path-level statement minus each UAV tour's flown minimum (dB; NaN
    /// without a path calibration).
    #[serde(default)]
    pub path_stated_minus_flown_db: Interval,
    /// Share of the proposed plan's UAV tours whose flown minimum holds their path-level
    /// statement (NaN without a path calibration).
    #[serde(default)]
    pub path_statement_held: f64,
    /// The proposed plan's UAV tours with a statement.
    #[serde(default)]
    pub path_tours: usize,
    /// Share of the re-planned plan's UAV tours (after one flight's logs) holding theirs.
    #[serde(default)]
    pub replanned_statement_held: f64,
    /// The re-planned plan's UAV tours with a statement.
    #[serde(default)]
    pub replanned_tours: usize,
}

/// Per-mission gains over method 1 as a distribution: the tails a mean hides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TailRow {
    /// Map set.
    pub map_set: String,
    /// Method.
    pub method: String,
    /// 5, 25, 50, 75 and 95 % quantiles of the gain (dB).
    pub quantiles_db: [f64; 5],
    /// Share of missions more than 1 dB below method 1.
    pub below_1db: f64,
    /// Share more than 3 dB below.
    pub below_3db: f64,
    /// The worst mission: gain (dB), map and seed.
    pub worst: (f64, String, u64),
}

/// int8 against the float actor on the same seeds (the proposed plan).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParityRow {
    /// Map set.
    pub map_set: String,
    /// |d_int8 − d_f32| / d_f32 per mission.
    pub distance_rel_diff: Interval,
    /// |minRSS_int8 − minRSS_f32| per mission (dB).
    pub min_rss_abs_diff_db: Interval,
    /// Float actor's success rate.
    pub float_success_rate: Interval,
}

/// One mission's figures, kept for inspection (`missions.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionRecord {
    /// Map set.
    pub map_set: String,
    /// Map.
    pub map: String,
    /// Seed.
    pub seed: u64,
    /// Depots drawn at random (else the corner pair).
    pub random_depots: bool,
    /// Forced floor (dBm).
    pub forced_floor_dbm: f64,
    /// Oracle bound within the planner's budget (dBm).
    pub bound_dbm: f64,
    /// Oracle bound within the proposed plan's lengths (dBm).
    pub bound_at_length_dbm: f64,
    /// The proposed plan's planned worst link (dBm, planning map).
    pub proposed_planned_dbm: f64,
    /// Scenario P0's stated 95 % bound on the mission's worst link, from the joint draws (dBm;
    /// None without draws).
    #[serde(default)]
    pub robust_promised_dbm: Option<f64>,
    /// Per method, in [`PlanMethod::ALL`] order.
    pub methods: Vec<(PlanMethod, FlightMetrics)>,
    /// What the planning maps said of each UAV tour's worst link, beside what it flew
    /// ([`TOUR_METHODS`]; survey setting only): the path-level calibration's data.
    #[serde(default)]
    pub tours: Vec<TourRecord>,
}

/// One UAV tour's predicted worst link on the survey's mean and bound, and its flown minimum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TourRecord {
    /// Method.
    pub method: PlanMethod,
    /// UAV.
    pub uav: usize,
    /// The planning maps' view of the tour (the cells it crosses).
    pub link: TourLink,
    /// The corridor around the planned tour the cells below were taken within (m): the
    /// crossed cells, then those a drift of up to this far off the plan would enter. Runs
    /// written before it hold the crossed cells only (0).
    #[serde(default)]
    pub corridor_m: f64,
    /// Each cell's distance from the planned tour (m; 0 where it crosses; empty in runs
    /// written before the corridor).
    #[serde(default)]
    pub cells_off_path_m: Vec<f32>,
    /// The completed mean on each of those cells, in flying order (dBm).
    pub cells_mean_dbm: Vec<f32>,
    /// The per-cell bound's half-width there (dB; 0 on measured cells).
    pub cells_half_width_db: Vec<f32>,
    /// The truth the flight is scored on, there (dBm; None on a cell the truth has no value):
    /// where a statement failed, which cells the map had wrong. Empty in runs written before
    /// it was recorded.
    #[serde(default)]
    pub cells_truth_dbm: Vec<Option<f32>>,
    /// Flown whole-flight minimum on the truth (dBm).
    pub flown_min_dbm: f64,
    /// The tour's path-level statement of its worst link (dBm; None without a path
    /// calibration for the completion method).
    #[serde(default)]
    pub stated_dbm: Option<f64>,
}

/// How far around each planned tour its cells are recorded (m): half a cell of 8 m, past the
/// cross-track error of 9 in 10 flights' worst points (1.2–1.4 m on the validation runs) and
/// the 4 m the corridor is chosen among (`calibrate-path-bound --corridor-m`).
pub const RECORDED_CORRIDOR_M: f64 = 4.0;

/// The methods whose tours are recorded for the path-level statement.
pub const TOUR_METHODS: [PlanMethod; 4] = [
    PlanMethod::DistanceP,
    PlanMethod::Proposed,
    PlanMethod::Robust,
    PlanMethod::Replanned,
];

/// The plans the product states: the front planner's on the two-day survey and on the survey
/// with one flight's logs (the masks `plan` sees before and after a flight).
pub const STATED_METHODS: [PlanMethod; 2] = [PlanMethod::Proposed, PlanMethod::Replanned];

/// Everything `eval-plan` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanEvalReport {
    /// Settings.
    pub settings: PlanEvalSettings,
    /// Per map set and method.
    pub rows: Vec<MethodRow>,
    /// What bounds the missions, per map set.
    pub bounds: Vec<BoundRow>,
    /// Parity per map set.
    pub parity: Vec<ParityRow>,
    /// The per-mission gains' tails, per map set and planner.
    #[serde(default)]
    pub tails: Vec<TailRow>,
    /// The folder each completion method's weights and calibrations were read from (the
    /// shipped ones): what a calibration from this run belongs to.
    #[serde(default)]
    pub completion_dirs: Vec<(CompletionMethod, PathBuf)>,
    /// Wall time (s).
    pub elapsed_s: f64,
}

/// A map to plan missions on, with what an operator knows of its geometry.
pub struct EvalMap {
    pub name: String,
    pub truth: RadioMap,
    pub geometry: Option<LinkGeometry>,
}

fn procedural_maps(seed_base: u64, count: usize) -> Vec<EvalMap> {
    (0..count as u64)
        .map(|i| {
            let seed = seed_base + i;
            let city = ckmfly_radio::city::City::generate(
                &ckmfly_radio::city::CityConfig::default(),
                seed,
            );
            let radio = ckmfly_radio::map::RadioConfig::default();
            let truth = ckmfly_radio::map::compute(&city, &radio, seed);
            EvalMap {
                name: format!("city {seed}"),
                truth,
                geometry: Some(LinkGeometry {
                    city,
                    altitude_m: radio.altitude_m,
                }),
            }
        })
        .collect()
}

fn fixture_maps(dir: &Path, truth: Truth) -> anyhow::Result<Vec<EvalMap>> {
    ckmfly_ckm::cases::load_fixtures(dir, truth)?
        .into_iter()
        .map(|f| {
            anyhow::ensure!(
                f.map.rows() == 64 && f.map.cols() == 64,
                "{}: expected a 64 × 64 map, got {} × {}",
                dir.join(&f.name).display(),
                f.map.rows(),
                f.map.cols()
            );
            Ok(EvalMap {
                name: f.name,
                truth: f.map,
                geometry: f.geometry,
            })
        })
        .collect()
}

/// The completion models and their bounds, loaded once.
pub struct Models {
    diffusion: Option<CkmNet>,
    geo: Option<CkmNet>,
    /// The bound rule of each method the survey setting resolves to.
    bounds: Vec<(CompletionMethod, BoundRule)>,
    /// The path-level calibrations beside each of those methods' bounds, where they exist.
    paths: Vec<(CompletionMethod, PathCalibrations)>,
    /// The folder each of those methods' calibrations were read from.
    dirs: Vec<(CompletionMethod, PathBuf)>,
}

impl Models {
    /// The path-level calibrations of the method `settings` resolves to on `map`, if any.
    fn paths_for(&self, settings: &PlanEvalSettings, map: &EvalMap) -> Option<&PathCalibrations> {
        let method = settings.completion.resolve(map.geometry.is_some());
        self.paths
            .iter()
            .find(|(m, _)| *m == method)
            .map(|(_, p)| p)
    }

    pub fn load(settings: &PlanEvalSettings) -> anyhow::Result<Self> {
        if settings.planner_map == PlannerMap::TruthNoise {
            return Ok(Models {
                diffusion: None,
                geo: None,
                bounds: Vec::new(),
                paths: Vec::new(),
                dirs: Vec::new(),
            });
        }
        let resolved: Vec<CompletionMethod> = match settings.completion {
            CompletionMethod::Auto => vec![CompletionMethod::GeoUnet, CompletionMethod::Diffusion],
            m => vec![m],
        };
        let bounds = resolved
            .into_iter()
            .map(|m| -> anyhow::Result<(CompletionMethod, BoundRule)> {
                let rule = match settings.z {
                    Some(z) => BoundRule::Sigma(z),
                    None => BoundRule::calibrated(
                        m,
                        &conformal_dir(m, None),
                        (64, 64, 8.0),
                        ckmfly_types::Confidence::new(settings.confidence)?,
                    )?,
                };
                Ok((m, rule))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let dirs: Vec<(CompletionMethod, PathBuf)> = bounds
            .iter()
            .map(|(m, _)| (*m, conformal_dir(*m, None)))
            .collect();
        let mut paths = Vec::new();
        for (m, dir) in &dirs {
            if let Some(p) = PathCalibrations::load(dir)? {
                paths.push((*m, p));
            }
        }
        let load = |m: CompletionMethod| -> anyhow::Result<Option<CkmNet>> {
            match m.default_model_dir() {
                Some(dir) => Ok(Some(CkmNet::load(&ckmfly_radio::shipped::find(dir)?)?)),
                None => Ok(None),
            }
        };
        let (diffusion, geo) = match settings.completion {
            CompletionMethod::Auto => (
                load(CompletionMethod::Diffusion)?,
                load(CompletionMethod::GeoUnet)?,
            ),
            CompletionMethod::GeoUnet => (None, load(CompletionMethod::GeoUnet)?),
            m => (load(m)?, None),
        };
        Ok(Models {
            diffusion,
            geo,
            bounds,
            paths,
            dirs,
        })
    }

    /// The completer of `method` (resolved against the geometry) for `map`.
    fn completer(
        &self,
        method: CompletionMethod,
        geometry: Option<&LinkGeometry>,
    ) -> anyhow::Result<Completer> {
        let method = method.resolve(geometry.is_some());
        let net = |n: &Option<CkmNet>| n.clone().context("model not loaded");
        Ok(match method {
            CompletionMethod::GeoUnet => Completer::Network(Box::new(GeometryNetwork::new(
                net(&self.geo)?,
                GeoInputs::new(geometry.context("geo-unet needs geometry")?),
            )?)),
            CompletionMethod::Diffusion | CompletionMethod::Regression => Completer::Network(
                Box::new(SampledNetwork::shipped(net(&self.diffusion)?, 8, 0)),
            ),
            other => Completer::for_method(other, None, 8, 0, geometry, &NoNetworks)?,
        })
    }
}

/// What the survey setting's planner knows: the survey's accumulated measurements, the completed
/// mean and joint draws of the map.
type SurveyCkm = (Accumulator, RadioMap, Vec<RadioMap>);

/// The planner's CKM for one mission, and (survey setting) the accumulated measurements it was
/// completed from with the completed mean.
fn planning_map(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    models: &Models,
    rng: &mut ChaCha8Rng,
) -> anyhow::Result<(RadioMap, Option<SurveyCkm>)> {
    let truth = &map.truth;
    if settings.planner_map == PlannerMap::TruthNoise {
        return Ok((noisy_ckm(truth, settings.ckm_noise_db, rng), None));
    }
    // The demo's survey: two receivers, two days, 1 dB of measurement noise.
    let mut accumulator = Accumulator::new(truth.grid);
    for t0_s in [0.0, 86_400.0] {
        accumulator.add(&random_survey(
            truth,
            2,
            settings.survey_legs,
            1.0,
            t0_s,
            rng.random(),
        ));
    }
    let (mean, lower, draws) = complete_with_draws(
        map,
        settings,
        models,
        &accumulator,
        settings.scenario.draws,
        rng.random(),
    )?;
    Ok((lower, Some((accumulator, mean, draws))))
}

/// The CKM completed from `accumulator`: its mean and its lower bound (NaN = no-fly).
pub fn complete_with_mean(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    models: &Models,
    accumulator: &Accumulator,
) -> anyhow::Result<(RadioMap, RadioMap)> {
    let (mean, lower, _) = complete_with_draws(map, settings, models, accumulator, 0, 0)?;
    Ok((mean, lower))
}

/// [`complete_with_mean`] and `draws` joint draws of the map given the data
/// ([`ckmfly_ckm::draws`], seeded `seed`; none when the bound is not calibrated).
pub fn complete_with_draws(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    models: &Models,
    accumulator: &Accumulator,
    draws: usize,
    seed: u64,
) -> anyhow::Result<(RadioMap, RadioMap, Vec<RadioMap>)> {
    let truth = &map.truth;
    let k_raw = accumulator.k_raw();
    let free = truth.free_mask();
    let done = models
        .completer(settings.completion, map.geometry.as_ref())?
        .complete(&Sparse {
            rows: truth.rows(),
            cols: truth.cols(),
            observed_dbm: &k_raw,
            fill: &free,
        })?;
    let method = settings.completion.resolve(map.geometry.is_some());
    let rule = &models
        .bounds
        .iter()
        .find(|(m, _)| *m == method)
        .with_context(|| format!("no bound for {method}"))?
        .1;
    let observed: Vec<bool> = k_raw.iter().map(|v| v.is_finite()).collect();
    let lower = rule.lower(
        &done.mean_dbm,
        &done.std_db,
        &observed,
        (truth.rows(), truth.cols()),
    )?;
    let masked = |values: Vec<f32>| RadioMap {
        grid: truth.grid,
        rss_dbm: values
            .into_iter()
            .zip(&free)
            .map(|(v, &f)| if f { v } else { f32::NAN })
            .collect(),
    };
    let joint = match rule {
        BoundRule::Calibrated { conformal, .. } if draws > 0 => ckmfly_ckm::draws::JointDraws::new(
            &done.mean_dbm,
            &done.std_db,
            &observed,
            (truth.rows(), truth.cols()),
            conformal,
            settings.scenario.range_cells,
        )?
        .draws(draws, seed)
        .into_iter()
        .map(masked)
        .collect(),
        _ => Vec::new(),
    };
    Ok((masked(done.mean_dbm), masked(lower), joint))
}

/// One mission as the planners see it.
pub struct Mission {
    pub ckm: RadioMap,
    /// The survey's accumulated measurements (survey setting).
    pub accumulator: Option<Accumulator>,
    /// The mean of their completion, whose lower bound is `ckm` (survey setting).
    pub survey_mean: Option<RadioMap>,
    pub depots: [[f64; 2]; 2],
    pub fly: FlyGrid,
    random_depots: bool,
    pub targets: Vec<[f64; 2]>,
    pub distance_plan: MissionPlan,
    comm_plan: MissionPlan,
    pub front_plan: FrontMissionPlan,
    /// Scenario P0's plan (the proposed plan where there are no draws).
    pub robust_plan: FrontMissionPlan,
}

/// A random free launch site of the region, at least 24 m from the edges.
fn random_site(region: &RadioMap, rng: &mut ChaCha8Rng) -> [f64; 2] {
    let cell = region.grid.cell_x_mm() as f64 / 1000.0;
    for _ in 0..10_000 {
        let (r, c) = (
            rng.random_range(3..region.rows() - 3),
            rng.random_range(3..region.cols() - 3),
        );
        if region.at(r, c).is_finite() {
            return [(c as f64 + 0.5) * cell, (r as f64 + 0.5) * cell];
        }
    }
    nearest_free(region, 30.0, 30.0)
}

/// The HIL settings every flight of the mission of `mission_seed` is flown under: the
/// disturbances at `level`, outage counted below `q_min_dbm`.
pub fn mission_run(mission_seed: u64, level: f64, q_min_dbm: f64) -> RunConfig {
    RunConfig {
        seed: mission_seed,
        disturbances: Disturbances::at_level(level),
        outage_threshold_dbm: q_min_dbm as f32,
        ..RunConfig::default()
    }
}

/// The router's options for every plan of the mission of `mission_seed`: no time limit, 20
/// kicks per node, so the plans depend on the seed alone.
pub fn mission_options(mission_seed: u64) -> SolveOptions<'static> {
    SolveOptions {
        time_limit: None,
        kicks_per_node: 20,
        seed: mission_seed,
        ..SolveOptions::default()
    }
}

/// The two depots on the flyable `region`: random sites at least 100 m apart (given 100
/// tries), or the free cells nearest two opposite corners, 30 m in, of a map `size_m` wide.
fn draw_depots(
    region: &RadioMap,
    random_depots: bool,
    size_m: f64,
    rng: &mut ChaCha8Rng,
) -> [[f64; 2]; 2] {
    if random_depots {
        let first = random_site(region, rng);
        let mut second = random_site(region, rng);
        for _ in 0..100 {
            if (second[0] - first[0]).hypot(second[1] - first[1]) >= 100.0 {
                break;
            }
            second = random_site(region, rng);
        }
        [first, second]
    } else {
        [
            nearest_free(region, 30.0, 30.0),
            nearest_free(region, size_m - 30.0, size_m - 30.0),
        ]
    }
}

/// Draws the mission of `mission_seed` on `map`: the planning CKM, depots, and targets every
/// planner can route (a draw with a target in a pocket no depot reaches is drawn again, the same
/// for every method).
pub fn draw_mission(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    models: &Models,
    rng: &mut ChaCha8Rng,
    (mission_seed, random_depots): (u64, bool),
) -> anyhow::Result<Mission> {
    let truth = &map.truth;
    let (ckm, survey) = planning_map(map, settings, models, rng)?;
    let (accumulator, survey_mean, draws) = match survey {
        Some((a, m, d)) => (Some(a), Some(m), d),
        None => (None, None, Vec::new()),
    };
    let size_m = truth.cols() as f64 * truth.grid.cell_x_mm() as f64 / 1000.0;
    // Depots and targets on the largest connected region the leg planner can fly (fixture maps
    // at 25 m have walled-in pockets).
    let fly: FlyGrid = fly_grid(&ckm);
    let mut drawable = RadioMap {
        grid: ckm.grid,
        rss_dbm: vec![f32::NAN; ckm.rss_dbm.len()],
    };
    for i in largest_clear_region(&fly) {
        drawable.rss_dbm[i] = ckm.rss_dbm[i];
    }
    let depots = draw_depots(&drawable, random_depots, size_m, rng);
    let options = mission_options(mission_seed);
    let capture_m = FlightLimits::default().capture_radius_m;
    let route = |targets: &[[f64; 2]], objective, method| {
        route_mission(
            &ckm,
            &depots,
            targets,
            Partition::Kmeans,
            objective,
            method,
            &options,
        )
    };
    for _ in 0..20 {
        let targets = draw_targets(&drawable, settings.targets, rng.random());
        if targets.len() != settings.targets {
            continue;
        }
        let plans = route(&targets, Objective::Distance, Method::DistanceOnly).and_then(|d| {
            let c = route(&targets, Objective::DEFAULT, Method::Ils)?;
            let f = route_mission_fronts(
                &ckm,
                &depots,
                &targets,
                Partition::Kmeans,
                settings.form,
                capture_m,
                &options,
            )?;
            // `run` refuses draws with the λ form, so a budget is there whenever draws are.
            let r = match (&survey_mean, settings.form) {
                (Some(mean), P0Form::Budget { max_detour }) if !draws.is_empty() => {
                    route_mission_scenario(
                        &ckm,
                        &ScenarioMaps {
                            mean,
                            draws: &draws,
                            rule: settings.scenario.rule,
                        },
                        &depots,
                        &targets,
                        Partition::Kmeans,
                        max_detour,
                        capture_m,
                        &options,
                    )?
                }
                _ => f.clone(),
            };
            Ok((d, c, f, r))
        });
        if let Ok((distance_plan, comm_plan, front_plan, robust_plan)) = plans {
            return Ok(Mission {
                ckm,
                accumulator,
                survey_mean,
                depots,
                fly,
                random_depots,
                targets,
                distance_plan,
                comm_plan,
                front_plan,
                robust_plan,
            });
        }
    }
    anyhow::bail!(
        "{}: no plannable set of {} targets in 20 draws",
        map.name,
        settings.targets
    )
}

pub fn routes_of(plan: &MissionPlan) -> Vec<Route> {
    plan.uavs
        .iter()
        .map(|u| Route::through_targets(u.depot_m, u.targets_m.clone()))
        .collect()
}

impl PlanMethod {
    /// Where `self` sits in [`PlanMethod::ALL`] (every method is there).
    fn index(self) -> usize {
        PlanMethod::ALL
            .iter()
            .position(|m| *m == self)
            .unwrap_or_else(|| unreachable!("PlanMethod::ALL holds every method"))
    }

    /// The routes `self` flies on `mission` (via-points included); `rng` shuffles the random
    /// order.
    fn routes(
        self,
        mission: &Mission,
        settings: &PlanEvalSettings,
        rng: &mut ChaCha8Rng,
    ) -> anyhow::Result<Vec<Route>> {
        let distance_routes = routes_of(&mission.distance_plan);
        let with_via = |routes: Vec<Route>| -> anyhow::Result<Vec<Route>> {
            routes
                .iter()
                .map(|r| Ok(expand_with_via_points(&mission.fly, r)?))
                .collect()
        };
        match self {
            PlanMethod::DistanceP | PlanMethod::DistanceSac => with_via(distance_routes),
            PlanMethod::CostAstarP => distance_routes
                .iter()
                .map(|r| {
                    let (waypoints_m, is_target) = expand_tour(
                        &mission.fly,
                        &mission.ckm,
                        LinkCost {
                            q_min_dbm: settings.q_min_dbm,
                            ..LinkCost::default()
                        },
                        r.depot_m,
                        &r.waypoints_m,
                    )?;
                    Ok(Route {
                        depot_m: r.depot_m,
                        waypoints_m,
                        is_target,
                    })
                })
                .collect(),
            PlanMethod::RandomSac => with_via(
                distance_routes
                    .iter()
                    .map(|r| {
                        let mut w = r.waypoints_m.clone();
                        w.shuffle(rng);
                        Route::through_targets(r.depot_m, w)
                    })
                    .collect(),
            ),
            PlanMethod::NearestSac => with_via(
                distance_routes
                    .iter()
                    .map(|r| {
                        let mut points = vec![r.depot_m];
                        points.extend_from_slice(&r.waypoints_m);
                        let graph = MissionGraph::euclidean(points);
                        let order =
                            nearest_neighbour(&TourCost::new(&graph, Objective::Distance), 0);
                        Route::through_targets(
                            r.depot_m,
                            order[1..].iter().map(|&v| r.waypoints_m[v - 1]).collect(),
                        )
                    })
                    .collect(),
            ),
            PlanMethod::OrderOnlyP => with_via(routes_of(&mission.comm_plan)),
            PlanMethod::Proposed | PlanMethod::ProposedSac | PlanMethod::Replanned => {
                Ok(mission.front_plan.routes())
            }
            PlanMethod::Robust => Ok(mission.robust_plan.routes()),
        }
    }
}

/// The true RSS at `p_m` (dBm; −∞ in a no-fly or unknown cell or off the map).
fn rss_at(truth: &RadioMap, p_m: [f64; 2]) -> f64 {
    truth
        .rss_at_mm(
            (p_m[0] * 1000.0).round() as i32,
            (p_m[1] * 1000.0).round() as i32,
        )
        .map_or(f64::NEG_INFINITY, |v| v as f64)
}

/// The flight figures of one UAV's trajectory (one position per control tick).
struct TrackFigures {
    worst_dbm: f64,
    worst_at_m: [f64; 2],
    worst_off_plan_m: f64,
    worst_from_node_m: f64,
    transit_min_dbm: f64,
    below: [Below; 3],
    longest_outage_s: f64,
}

fn track_figures(
    truth: &RadioMap,
    trajectory_m: &[[f64; 2]],
    route: &Route,
    (capture_m, tick_s, q_min_dbm): (f64, f64, f64),
) -> TrackFigures {
    let near = |p: [f64; 2]| {
        std::iter::once(&route.depot_m)
            .chain(route.targets_m().iter())
            .any(|n| (p[0] - n[0]).hypot(p[1] - n[1]) < capture_m)
    };
    let planned = route.closed_polyline_m();
    let off_plan = |p: [f64; 2]| {
        planned
            .windows(2)
            .map(|w| point_segment_m(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min)
    };
    let from_node = |p: [f64; 2]| {
        std::iter::once(&route.depot_m)
            .chain(route.targets_m().iter())
            .map(|n| (p[0] - n[0]).hypot(p[1] - n[1]))
            .fold(f64::INFINITY, f64::min)
    };
    let mut f = TrackFigures {
        worst_dbm: f64::INFINITY,
        worst_at_m: [f64::NAN; 2],
        worst_off_plan_m: f64::NAN,
        worst_from_node_m: f64::NAN,
        transit_min_dbm: f64::INFINITY,
        below: Below::none(),
        longest_outage_s: 0.0,
    };
    let mut outage_s: f64 = 0.0;
    for (k, &p) in trajectory_m.iter().enumerate() {
        let rss = rss_at(truth, p);
        if rss < f.worst_dbm {
            f.worst_dbm = rss;
            f.worst_at_m = p;
        }
        if !near(p) {
            f.transit_min_dbm = f.transit_min_dbm.min(rss);
        }
        let step_m = trajectory_m
            .get(k + 1)
            .map_or(0.0, |q| (q[0] - p[0]).hypot(q[1] - p[1]));
        for b in f.below.iter_mut().filter(|b| rss < b.threshold_dbm) {
            b.time_s += tick_s;
            b.distance_m += step_m;
        }
        outage_s = if rss < q_min_dbm {
            outage_s + tick_s
        } else {
            0.0
        };
        f.longest_outage_s = f.longest_outage_s.max(outage_s);
    }
    if f.worst_at_m[0].is_finite() {
        f.worst_off_plan_m = off_plan(f.worst_at_m);
        f.worst_from_node_m = from_node(f.worst_at_m);
    }
    f
}

/// Distance from `p` to the segment `a → b` (m).
fn point_segment_m(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let dd = d[0] * d[0] + d[1] * d[1];
    let t = if dd > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * d[0]).hypot(p[1] - a[1] - t * d[1])
}

/// Flies every UAV of `package` on `truth` with `pilot` and returns the mission's figures and
/// the trajectories.
pub fn flights(
    package: &[u8],
    truth: &RadioMap,
    routes: &[Route],
    run: &RunConfig,
    pilot: Pilot<'_>,
    q_min_dbm: f64,
) -> anyhow::Result<(FlightMetrics, Vec<Vec<[f64; 2]>>)> {
    let limits = FlightLimits::default();
    let mut scores = Vec::with_capacity(routes.len());
    let mut paths = Vec::new();
    let mut m = FlightMetrics {
        result: MissionResult::from_scores(&[]),
        transit_min_dbm: f64::INFINITY,
        below: Below::none(),
        longest_outage_s: 0.0,
        p0_value_m: 0.0,
        worst_at_m: [f64::NAN; 2],
        worst_off_plan_m: f64::NAN,
        worst_from_node_m: f64::NAN,
        uav_min_rss_dbm: Vec::with_capacity(routes.len()),
    };
    let mut worst = f64::INFINITY;
    for (uav, route) in routes.iter().enumerate() {
        let flown = fly(package, truth, &RunConfig { uav, ..*run }, pilot, false)?;
        let t = track_figures(
            truth,
            &flown.trajectory_m,
            route,
            (limits.capture_radius_m, limits.control_period_s, q_min_dbm),
        );
        m.transit_min_dbm = m.transit_min_dbm.min(t.transit_min_dbm);
        for (total, uav) in m.below.iter_mut().zip(&t.below) {
            total.time_s += uav.time_s;
            total.distance_m += uav.distance_m;
        }
        m.longest_outage_s = m.longest_outage_s.max(t.longest_outage_s);
        if t.worst_dbm < worst {
            worst = t.worst_dbm;
            m.worst_at_m = t.worst_at_m;
            m.worst_off_plan_m = t.worst_off_plan_m;
            m.worst_from_node_m = t.worst_from_node_m;
        }
        m.uav_min_rss_dbm.push(flown.score.min_rss_dbm);
        scores.push(flown.score);
        paths.push(flown.trajectory_m);
    }
    m.result = MissionResult::from_scores(&scores);
    Ok((m, paths))
}

/// The planned tours' P0 value on the planning map: Σ length − λ·(least leg bottleneck).
fn p0_value(routes: &[Route], ckm: &RadioMap, lambda_m_per_db: f64) -> f64 {
    let grid = LegGrid::new(
        ckm,
        target_radius_m(FlightLimits::default().capture_radius_m),
    );
    let mut length = 0.0;
    let mut worst = f64::INFINITY;
    for r in routes {
        let points = r.closed_polyline_m();
        // Leg by leg: from a stop (depot or target) through the via-points to the next stop;
        // the depot is flown to its centre, targets to the edge of their disks.
        let end = |k: usize, p: [f64; 2]| {
            if k == 0 || k + 1 == points.len() {
                (p, 0.0)
            } else {
                grid.target(p)
            }
        };
        let mut leg = vec![points[0]];
        let mut start = end(0, points[0]);
        for (k, &p) in points.iter().enumerate().skip(1) {
            leg.push(p);
            let stop = k + 1 == points.len() || r.is_target.get(k - 1).copied().unwrap_or(true);
            if stop {
                length += leg
                    .windows(2)
                    .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                    .sum::<f64>();
                let finish = end(k, p);
                worst = worst.min(grid.leg_bottleneck(&leg, [start, finish]));
                leg = vec![p];
                start = finish;
            }
        }
    }
    length - lambda_m_per_db * worst
}

/// What the oracle says of one mission (dBm).
struct OracleBounds {
    /// The best worst link within the proposed plan's tour lengths.
    at_length: f64,
    /// The best worst link within the planner's allowed length (1 + max_detour times the
    /// truth's shortest tour; the proposed lengths for the λ form).
    at_budget: f64,
    /// The forced floor of the nodes.
    floor: f64,
}

/// The best worst link any order and any paths reach on `truth`, per UAV (the partition
/// fixed), within the proposed plan's lengths and within the planner's budget, and the forced
/// floor of the nodes.
fn oracle(
    truth: &RadioMap,
    plan: &FrontMissionPlan,
    capture_m: f64,
) -> anyhow::Result<OracleBounds> {
    let grid = LegGrid::new(truth, target_radius_m(capture_m));
    let (mut at_length, mut at_budget, mut floor) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for u in &plan.uavs {
        let mut nodes = vec![u.route.depot_m];
        nodes.extend_from_slice(&u.route.targets_m);
        // The depot is flown from and to its centre; a target within its capture radius.
        floor = floor.min(grid.forced_floor_dbm(u.route.depot_m, 0.0));
        for &n in &u.route.targets_m {
            floor = floor.min(grid.forced_floor_dbm(n, capture_m));
        }
        let fronts = NodeFronts::build(&grid, &nodes)?;
        let shortest = p0::solve(&fronts, P0Form::Budget { max_detour: 0.0 }, None, 0)?;
        // The length the proposed UAV flies, as a detour over the truth's shortest tour.
        let detour = (u.route.score.length_m / shortest.length_m - 1.0).max(0.0);
        let best = p0::solve(&fronts, P0Form::Budget { max_detour: detour }, None, 0)?;
        at_length = at_length.min(best.bottleneck_dbm);
        let budget = match plan.form {
            P0Form::Budget { max_detour } => max_detour.max(detour),
            P0Form::Lambda { .. } => detour,
        };
        let best = p0::solve(&fronts, P0Form::Budget { max_detour: budget }, None, 0)?;
        at_budget = at_budget.min(best.bottleneck_dbm);
    }
    Ok(OracleBounds {
        at_length,
        at_budget,
        floor,
    })
}

/// The proposed planner's routes after the proposed flight: every UAV flies the proposed
/// `package` once (nominal seed) with the onboard RSS ring on, the rings' records join the
/// survey's measurements, the CKM is completed again and the same planner plans the same
/// mission on it. On truth-noise (no survey) the proposed routes are returned.
fn replan(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    models: &Models,
    mission: &Mission,
    package: &[u8],
    run: &RunConfig,
    mission_seed: u64,
) -> anyhow::Result<(Vec<Route>, Option<PlanningMaps>)> {
    let Some(survey) = &mission.accumulator else {
        return Ok((mission.front_plan.routes(), None));
    };
    let mut accumulator = survey.clone();
    for uav in 0..mission.front_plan.uavs.len() {
        let flown =
            ckmfly_hil::runner::run_logged(package, &map.truth, &RunConfig { uav, ..*run }, 2.0)?;
        let log = ckmfly_shared::rsslog::RssLog::parse(&flown.rss_log)
            .map_err(|e| anyhow::anyhow!("the flight's RSS log: {e}"))?;
        for r in log.records() {
            accumulator.add_mean(r.cell as usize, r.rss_cdbm as f64 / 100.0, r.samples as u32);
        }
    }
    let (mean, ckm) = complete_with_mean(map, settings, models, &accumulator)?;
    let targets: Vec<[f64; 2]> = mission.targets.clone();
    let options = mission_options(mission_seed);
    let plan = route_mission_fronts(
        &ckm,
        &mission.depots,
        &targets,
        Partition::Kmeans,
        settings.form,
        FlightLimits::default().capture_radius_m,
        &options,
    )?;
    Ok((plan.routes(), Some(PlanningMaps { mean, lower: ckm })))
}

/// The completed mean and the per-cell bound a plan was made on.
struct PlanningMaps {
    mean: RadioMap,
    lower: RadioMap,
}

/// Per-mission outcome of every method, with the mission's bounds.
struct MissionOutcome {
    record: MissionRecord,
    /// The proposed plan flown by the float actor (parity).
    float_proposed: MissionResult,
    /// The package of the proposed plan flown by the int8 SAC actor, as the HIL flew it.
    proposed_sac_package: OwnedPackage,
}

impl MissionOutcome {
    fn metrics(&self, method: PlanMethod) -> &FlightMetrics {
        &self
            .record
            .methods
            .iter()
            .find(|(m, _)| *m == method)
            .unwrap_or_else(|| unreachable!("every method is flown"))
            .1
    }
}

/// The plan's planned mission minimum: the least worst link over its UAVs (dBm).
pub fn planned_minimum_dbm(plan: &FrontMissionPlan) -> f64 {
    plan.uavs
        .iter()
        .map(|u| u.route.score.worst_link_dbm)
        .fold(f64::INFINITY, f64::min)
}

/// Plans `map`'s mission of `mission_seed` with every method, flies each, and scores the
/// oracle; `figure` draws every method's trajectories.
fn evaluate_mission(
    map: &EvalMap,
    settings: &PlanEvalSettings,
    (actor, mlp, models): (&OwnedActor, &FloatMlp, &Models),
    (map_set, mission_seed, random_depots): (&str, u64, bool),
    figure: Option<&Path>,
) -> anyhow::Result<MissionOutcome> {
    let mut rng = ChaCha8Rng::seed_from_u64(mission_seed);
    let mission = draw_mission(
        map,
        settings,
        models,
        &mut rng,
        (mission_seed, random_depots),
    )?;
    let mut routes: Vec<Vec<Route>> = PlanMethod::ALL
        .iter()
        .map(|m| m.routes(&mission, settings, &mut rng))
        .collect::<anyhow::Result<_>>()?;
    let package = |routes: &[Route], law: FlightLaw| {
        package_bytes(
            &mission.ckm,
            routes,
            (law == FlightLaw::Sac).then_some(actor),
            "eval-plan",
            mission_seed,
        )
    };
    let run = mission_run(mission_seed, settings.level, settings.q_min_dbm);
    let lambda = reported_lambda(settings.form);
    let mut trajectories: Vec<Vec<Vec<[f64; 2]>>> = Vec::new();
    let mut methods = Vec::new();
    let mut float_proposed = None;
    let mut replanned_maps = None;
    for (k, method) in PlanMethod::ALL.iter().enumerate() {
        if *method == PlanMethod::Replanned {
            let proposed = PlanMethod::Proposed.index();
            (routes[k], replanned_maps) = replan(
                map,
                settings,
                models,
                &mission,
                &package(&routes[proposed], FlightLaw::Proportional)?,
                &run,
                mission_seed,
            )?;
        }
        let routes = &routes[k];
        let bytes = package(routes, method.law())?;
        let fly = |pilot| flights(&bytes, &map.truth, routes, &run, pilot, settings.q_min_dbm);
        let (mut metrics, paths) = fly(Pilot::Onboard)?;
        metrics.p0_value_m = p0_value(routes, &mission.ckm, lambda);
        if *method == PlanMethod::ProposedSac {
            // The same package with the float actor: the int8 export's parity.
            float_proposed = Some(fly(Pilot::Float(mlp))?.0.result);
        }
        methods.push((*method, metrics));
        trajectories.push(paths);
    }
    if let Some(path) = figure {
        let names: Vec<String> = methods.iter().map(|(m, _)| m.label().to_string()).collect();
        let (truth, targets) = (&map.truth, &mission.targets);
        ckmfly_report::plan_figure::trajectories(path, truth, &names, &trajectories, targets)?;
    }
    let proposed_sac_package = sac_package(
        &mission.ckm,
        &routes[PlanMethod::ProposedSac.index()],
        actor,
        mission_seed,
    );
    let capture_m = FlightLimits::default().capture_radius_m;
    let bounds = oracle(&map.truth, &mission.front_plan, capture_m)?;
    let paths = models.paths_for(settings, map);
    let stating = paths.map(|p| (p, crate::path_bound::world_of(map_set)));
    let tours = tour_records(
        &mission,
        &map.truth,
        replanned_maps.as_ref(),
        &routes,
        &methods,
        stating,
    )?;
    Ok(MissionOutcome {
        record: MissionRecord {
            map_set: map_set.into(),
            map: map.name.clone(),
            seed: mission_seed,
            random_depots: mission.random_depots,
            forced_floor_dbm: bounds.floor,
            bound_dbm: bounds.at_budget,
            bound_at_length_dbm: bounds.at_length,
            proposed_planned_dbm: planned_minimum_dbm(&mission.front_plan),
            robust_promised_dbm: mission.robust_plan.promised_minimum_dbm(0.95),
            tours,
            methods,
        },
        float_proposed: float_proposed.context("the proposed plan was flown by SAC")?,
        proposed_sac_package,
    })
}

/// The λ a plan's P0 value is reported at: the λ form's own, else 10 m/dB.
fn reported_lambda(form: P0Form) -> f64 {
    match form {
        P0Form::Lambda { lambda_m_per_db } => lambda_m_per_db,
        P0Form::Budget { .. } => 10.0,
    }
}

/// The package of `routes` over `ckm` at the default limits, flown by `actor`.
fn sac_package(ckm: &RadioMap, routes: &[Route], actor: &OwnedActor, seed: u64) -> OwnedPackage {
    let limits = FlightLimits::default();
    let quality = QualityRange::default();
    build_package(
        ckm,
        routes,
        &limits,
        &quality,
        Some(actor.clone()),
        "eval-plan",
        seed,
    )
}

/// Each [`TOUR_METHODS`] UAV tour's predicted worst link on the survey's mean and bound,
/// beside its flown minimum (none on the truth-noise setting, which has no mean).
fn tour_records(
    mission: &Mission,
    truth: &RadioMap,
    replanned: Option<&PlanningMaps>,
    routes: &[Vec<Route>],
    methods: &[(PlanMethod, FlightMetrics)],
    path: Option<(&PathCalibrations, CalibrationWorld)>,
) -> anyhow::Result<Vec<TourRecord>> {
    let Some(mean) = &mission.survey_mean else {
        return Ok(Vec::new());
    };
    let mut records = Vec::new();
    for method in TOUR_METHODS {
        // The re-planned tours were planned on the survey's CKM with the flight's logs.
        let (mean, lower) = match (method, replanned) {
            (PlanMethod::Replanned, Some(maps)) => (&maps.mean, &maps.lower),
            (PlanMethod::Replanned, None) => continue,
            _ => (mean, &mission.ckm),
        };
        let flown = &methods[method.index()].1.uav_min_rss_dbm;
        for (uav, route) in routes[method.index()].iter().enumerate() {
            let tour = TourCells::within(mean, lower, route, RECORDED_CORRIDOR_M)?;
            records.push(TourRecord {
                method,
                uav,
                link: tour.crossed().link(),
                corridor_m: RECORDED_CORRIDOR_M,
                cells_off_path_m: tour.cells.iter().map(|c| c.off_path_m as f32).collect(),
                cells_mean_dbm: tour.cells.iter().map(|c| c.mean_dbm as f32).collect(),
                cells_half_width_db: tour.cells.iter().map(|c| c.half_width_db as f32).collect(),
                cells_truth_dbm: tour.cells.iter().map(|c| truth_at(truth, c.at_m)).collect(),
                flown_min_dbm: flown[uav],
                stated_dbm: path
                    .and_then(|(p, world)| p.get(world, crate::path_bound::mask_of(method)))
                    .map(|p| p.promise(&tour).bound_dbm),
            });
        }
    }
    Ok(records)
}

/// The truth at the cell whose centre is `at_m` (metres from the grid's low corner).
fn truth_at(truth: &RadioMap, at_m: [f64; 2]) -> Option<f32> {
    let cell_m = truth.grid.cell_x_mm() as f64 / 1000.0;
    let (r, c) = ((at_m[1] / cell_m) as usize, (at_m[0] / cell_m) as usize);
    let v = truth.at(r, c);
    v.is_finite().then_some(v)
}

/// The encoded package of `routes` over `ckm` at the default limits, flown by `actor` (else the
/// proportional law).
pub fn package_bytes(
    ckm: &RadioMap,
    routes: &[Route],
    actor: Option<&OwnedActor>,
    notes: &str,
    seed: u64,
) -> anyhow::Result<Vec<u8>> {
    build_package(
        ckm,
        routes,
        &FlightLimits::default(),
        &QualityRange::default(),
        actor.cloned(),
        notes,
        seed,
    )
    .to_bytes()
    .map_err(|e| anyhow::anyhow!("encoding package: {e}"))
}

/// Mean and t interval of `values` as an [`Interval`].
fn t_interval(values: &[f64]) -> Interval {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let (mean, ci95) = mean_ci95(&v);
    Interval {
        mean,
        ci95: if v.len() == 1 { 0.0 } else { ci95 },
    }
}

/// The methods whose tails are reported: the planners on the survey's map.
const TAIL_METHODS: [PlanMethod; 3] = [
    PlanMethod::Proposed,
    PlanMethod::Robust,
    PlanMethod::Replanned,
];

fn tails(set: &str, outcomes: &[MissionOutcome]) -> Vec<TailRow> {
    if outcomes.is_empty() {
        return Vec::new();
    }
    TAIL_METHODS
        .iter()
        .map(|&m| {
            let gains: Vec<f64> = outcomes
                .iter()
                .map(|o| {
                    let flown = |k: PlanMethod| o.metrics(k).result.min_rss_dbm;
                    flown(m) - flown(PlanMethod::BASELINE)
                })
                .collect();
            let share = |below: f64| {
                gains.iter().filter(|&&g| g < below).count() as f64 / gains.len() as f64
            };
            let (worst, o) = gains
                .iter()
                .zip(outcomes)
                .min_by(|a, b| a.0.total_cmp(b.0))
                .unwrap_or_else(|| unreachable!("outcomes is not empty"));
            TailRow {
                map_set: set.into(),
                method: m.label().into(),
                quantiles_db: [0.05, 0.25, 0.5, 0.75, 0.95].map(|q| p0::lower_quantile(&gains, q)),
                below_1db: share(-1.0),
                below_3db: share(-3.0),
                worst: (*worst, o.record.map.clone(), o.record.seed),
            }
        })
        .collect()
}

fn summarise(set: &str, outcomes: &[MissionOutcome]) -> (Vec<MethodRow>, BoundRow, ParityRow) {
    let per_mission =
        |f: &dyn Fn(&MissionOutcome) -> f64| -> Vec<f64> { outcomes.iter().map(f).collect() };
    let base = |o: &MissionOutcome| o.metrics(PlanMethod::BASELINE).result.min_rss_dbm;
    let headroom = |o: &MissionOutcome| o.record.bound_dbm - base(o);
    let with_headroom: Vec<&MissionOutcome> =
        outcomes.iter().filter(|o| headroom(o) >= 1.0).collect();
    let rows = PlanMethod::ALL
        .iter()
        .map(|&m| {
            let col =
                |f: &dyn Fn(&FlightMetrics) -> f64| interval(&per_mission(&|o| f(o.metrics(m))));
            let gains = per_mission(&|o| o.metrics(m).result.min_rss_dbm - base(o));
            MethodRow {
                map_set: set.into(),
                method: m.label().into(),
                missions: outcomes.len(),
                success_rate: col(&|r| r.result.success as u8 as f64),
                distance_m: col(&|r| r.result.distance_m),
                min_rss_dbm: col(&|r| r.result.min_rss_dbm),
                min_rss_1s_dbm: col(&|r| r.result.min_rss_1s_dbm),
                min_rss_1s_gain_db: t_interval(&per_mission(&|o| {
                    o.metrics(m).result.min_rss_1s_dbm
                        - o.metrics(PlanMethod::BASELINE).result.min_rss_1s_dbm
                })),
                transit_min_dbm: col(&|r| r.transit_min_dbm),
                time_below: std::array::from_fn(|j| TimeBelow {
                    threshold_dbm: BELOW_DBM[j],
                    time_s: col(&|r| r.below[j].time_s),
                }),
                longest_outage_s: col(&|r| r.longest_outage_s),
                distance_ratio_to_1: interval(&per_mission(&|o| {
                    o.metrics(m).result.distance_m
                        / o.metrics(PlanMethod::BASELINE).result.distance_m
                })),
                min_rss_gain_db: t_interval(&gains),
                worst_gain_db: gains
                    .iter()
                    .copied()
                    .filter(|g| g.is_finite())
                    .fold(f64::INFINITY, f64::min),
                headroom_share: interval(
                    &with_headroom
                        .iter()
                        .map(|o| (o.metrics(m).result.min_rss_dbm - base(o)) / headroom(o))
                        .collect::<Vec<_>>(),
                ),
                safety_events: outcomes
                    .iter()
                    .map(|o| o.metrics(m).result.safety_events)
                    .sum(),
            }
        })
        .collect();
    let bounds = bound_row(set, outcomes);
    let parity = parity_row(set, outcomes);
    (rows, bounds, parity)
}

/// What bounds a map set's missions, and how the plans' statements held on them.
fn bound_row(set: &str, outcomes: &[MissionOutcome]) -> BoundRow {
    let per_mission =
        |f: &dyn Fn(&MissionOutcome) -> f64| -> Vec<f64> { outcomes.iter().map(f).collect() };
    let base = |o: &MissionOutcome| o.metrics(PlanMethod::BASELINE).result.min_rss_dbm;
    let headroom = |o: &MissionOutcome| o.record.bound_dbm - base(o);
    let with_headroom = outcomes.iter().filter(|o| headroom(o) >= 1.0).count();
    let proposed = |o: &MissionOutcome| o.metrics(PlanMethod::Proposed).result;
    let stated_minus_flown = |method: PlanMethod| -> Vec<f64> {
        outcomes
            .iter()
            .flat_map(|o| &o.record.tours)
            .filter(|t| t.method == method)
            .filter_map(|t| t.stated_dbm.map(|s| s - t.flown_min_dbm))
            .collect()
    };
    let held = |d: &[f64]| d.iter().filter(|d| **d <= 0.0).count() as f64 / d.len() as f64;
    let (proposed_gaps, replanned_gaps) = (
        stated_minus_flown(PlanMethod::Proposed),
        stated_minus_flown(PlanMethod::Replanned),
    );
    BoundRow {
        map_set: set.into(),
        forced_floor_dbm: interval(&per_mission(&|o| o.record.forced_floor_dbm)),
        bound_dbm: interval(&per_mission(&|o| o.record.bound_dbm)),
        bound_at_length_dbm: interval(&per_mission(&|o| o.record.bound_at_length_dbm)),
        headroom_db: interval(&per_mission(&headroom)),
        no_headroom_share: (outcomes.len() - with_headroom) as f64 / outcomes.len().max(1) as f64,
        proposed_gap_to_bound_db: interval(&per_mission(&|o| {
            proposed(o).min_rss_dbm - o.record.bound_at_length_dbm
        })),
        planned_minus_flown_db: interval(&per_mission(&|o| {
            o.record.proposed_planned_dbm - proposed(o).min_rss_dbm
        })),
        robust_promised_minus_flown_db: interval(&per_mission(&|o| {
            o.record.robust_promised_dbm.unwrap_or(f64::NAN)
                - o.metrics(PlanMethod::Robust).result.min_rss_dbm
        })),
        robust_promise_held: {
            let promised: Vec<bool> = outcomes
                .iter()
                .filter_map(|o| {
                    let flown = o.metrics(PlanMethod::Robust).result.min_rss_dbm;
                    o.record.robust_promised_dbm.map(|p| flown >= p)
                })
                .collect();
            promised.iter().filter(|h| **h).count() as f64 / promised.len() as f64
        },
        path_stated_minus_flown_db: interval(&proposed_gaps),
        path_statement_held: held(&proposed_gaps),
        path_tours: proposed_gaps.len(),
        replanned_statement_held: held(&replanned_gaps),
        replanned_tours: replanned_gaps.len(),
    }
}

/// int8 against the float actor on the proposed plan, over a map set's missions.
fn parity_row(set: &str, outcomes: &[MissionOutcome]) -> ParityRow {
    let per_mission =
        |f: &dyn Fn(&MissionOutcome) -> f64| -> Vec<f64> { outcomes.iter().map(f).collect() };
    let sac = |o: &MissionOutcome| o.metrics(PlanMethod::ProposedSac).result;
    ParityRow {
        map_set: set.into(),
        distance_rel_diff: interval(&per_mission(&|o| {
            (sac(o).distance_m - o.float_proposed.distance_m).abs() / o.float_proposed.distance_m
        })),
        min_rss_abs_diff_db: interval(&per_mission(&|o| {
            (sac(o).min_rss_dbm - o.float_proposed.min_rss_dbm).abs()
        })),
        float_success_rate: interval(&per_mission(&|o| o.float_proposed.success as u8 as f64)),
    }
}

fn markdown(report: &PlanEvalReport) -> String {
    let mut s = String::new();
    let f = |i: &Interval, d: usize| format!("{:.*} ± {:.*}", d, i.mean, d, i.ci95);
    s.push_str(&format!(
        "Planner's map: {}; P0: {:?}; {} targets; disturbance level {}; q_min {} dBm.\n\n",
        report.settings.planner_map,
        report.settings.form,
        report.settings.targets,
        report.settings.level,
        report.settings.q_min_dbm
    ));
    s.push_str(&format!("| map set | method | missions | success | distance (m) | ratio to 1 | min RSS (dBm) | gain vs 1 (dB, 95 % CI) | worst gain (dB) | headroom share | 1 s min RSS (dBm) | 1 s gain vs 1 (dB) | transit min (dBm) | time < −{} (s) | longest outage (s) | safety |\n", -BELOW_DBM[1]));
    s.push_str(
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in &report.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.map_set,
            r.method,
            r.missions,
            f(&r.success_rate, 2),
            f(&r.distance_m, 0),
            f(&r.distance_ratio_to_1, 3),
            f(&r.min_rss_dbm, 1),
            f(&r.min_rss_gain_db, 1),
            r.worst_gain_db,
            f(&r.headroom_share, 2),
            f(&r.min_rss_1s_dbm, 1),
            f(&r.min_rss_1s_gain_db, 1),
            f(&r.transit_min_dbm, 1),
            f(&r.time_below[1].time_s, 1),
            f(&r.longest_outage_s, 1),
            r.safety_events
        ));
    }
    s.push_str("\n| map set | forced floor F (dBm) | oracle bound within the budget (dBm) | oracle bound at the proposed length (dBm) | headroom over method 1 (dB) | missions without headroom (< 1 dB) | proposed − bound at its length (dB) | proposed planned − flown (dB) |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for b in &report.bounds {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.2} | {} | {} |\n",
            b.map_set,
            f(&b.forced_floor_dbm, 1),
            f(&b.bound_dbm, 1),
            f(&b.bound_at_length_dbm, 1),
            f(&b.headroom_db, 1),
            b.no_headroom_share,
            f(&b.proposed_gap_to_bound_db, 1),
            f(&b.planned_minus_flown_db, 1)
        ));
    }
    s.push_str("\n| map set | scenario P0's stated 95 % bound − flown (dB) | missions holding it | proposed plan's path-level statement − flown, per UAV tour (dB) | UAV tours holding it | re-planned tours holding theirs |\n| --- | --- | --- | --- | --- | --- |\n");
    for b in &report.bounds {
        s.push_str(&format!(
            "| {} | {} | {:.2} | {} | {:.3} of {} | {:.3} of {} |\n",
            b.map_set,
            f(&b.robust_promised_minus_flown_db, 1),
            b.robust_promise_held,
            f(&b.path_stated_minus_flown_db, 1),
            b.path_statement_held,
            b.path_tours,
            b.replanned_statement_held,
            b.replanned_tours
        ));
    }
    s.push_str("\n| map set | method | gain vs 1, quantiles 5 / 25 / 50 / 75 / 95 % (dB) | below −1 dB | below −3 dB | worst mission (dB, map, seed) |\n| --- | --- | --- | --- | --- | --- |\n");
    for t in &report.tails {
        let q = t.quantiles_db.map(|v| format!("{v:+.1}")).join(" / ");
        s.push_str(&format!(
            "| {} | {} | {q} | {:.2} | {:.2} | {:+.1}, {}, {} |\n",
            t.map_set, t.method, t.below_1db, t.below_3db, t.worst.0, t.worst.1, t.worst.2
        ));
    }
    s.push_str("\n| map set | SAC on the fronts, int8 vs f32 distance (rel.) | int8 vs f32 min RSS (dB) | f32 success |\n| --- | --- | --- | --- |\n");
    for p in &report.parity {
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            p.map_set,
            f(&p.distance_rel_diff, 4),
            f(&p.min_rss_abs_diff_db, 2),
            f(&p.float_success_rate, 2)
        ));
    }
    s
}

/// Name of the map set of the ray-traced fixtures.
const FIXTURE_SET: &str = "ray-traced fixtures";
/// Name of the map set of the ray-traced validation maps.
const VALIDATION_FIXTURE_SET: &str = "ray-traced (validation)";

/// Writes the mission's proposed plan flown by the trained SAC actor (`sac.ckmf`) and by every
/// adversary of the fault campaign (`ckmfly_mission::adversaries`, with `models/adversarial`
/// when present), and the map's truth (`truth.npy`), to `dir/<map>_<seed>/`: missions on real
/// geometry for `ckmfly-hil faults`.
fn write_mission_packages(
    dir: &Path,
    map: &EvalMap,
    seed: u64,
    sac: &OwnedPackage,
) -> anyhow::Result<()> {
    let stem: String = map
        .name
        .trim_end_matches(".npy")
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let folder = dir.join(format!("{stem}_{seed}"));
    let adversarial = Path::new(ckmfly_mission::adversaries::ADVERSARIAL_SAC_DIR);
    ckmfly_mission::adversaries::export_with_base(
        sac,
        &folder,
        adversarial.is_dir().then_some(adversarial),
    )?;
    let bytes = sac
        .to_bytes()
        .map_err(|e| anyhow::anyhow!("encoding the SAC package: {e}"))?;
    write_atomic(&folder.join("sac.ckmf"), &bytes)?;
    Ok(ckmfly_radio::npy::save_rss_npy(
        &folder.join("truth.npy"),
        &map.truth,
    )?)
}

/// Runs the comparison and writes `eval_plan.json`, `eval_plan.md`, `missions.json` and the
/// figures.
/// A map set of an evaluation: its maps and the missions flown over them.
pub struct MapSet {
    /// The set's name in the reports ("test", "validation", the fixtures').
    pub name: String,
    /// Its maps.
    pub maps: Vec<EvalMap>,
    /// Its missions: (index into `maps`, mission seed).
    pub missions: Vec<(usize, u64)>,
}

/// The map sets of `settings.split`: one mission per procedural city (seeds from the split's
/// base in `city_bases`, test then validation), and on the test split `missions_per_fixture`
/// per ray-traced map; mission seeds are `settings.seed` times the set's multiplier plus the
/// mission's index.
pub fn map_sets(
    settings: &PlanEvalSettings,
    city_bases: (u64, u64),
    seed_multipliers: (u64, u64),
) -> anyhow::Result<Vec<MapSet>> {
    let mut sets: Vec<MapSet> = Vec::new();
    let (seed_base, set_name) = match settings.split {
        PlanSplit::Test => (city_bases.0, "procedural (held-out)"),
        PlanSplit::Validation => (city_bases.1, "procedural (validation)"),
    };
    let procedural = procedural_maps(seed_base, settings.missions);
    let missions = (0..procedural.len())
        .map(|i| (i, settings.seed * seed_multipliers.0 + i as u64))
        .collect();
    sets.push(MapSet {
        name: set_name.into(),
        maps: procedural,
        missions,
    });
    let fixtures = match (settings.split, &settings.validation_fixtures) {
        (PlanSplit::Test, None) => Some((&settings.fixtures, FIXTURE_SET)),
        (PlanSplit::Validation, Some(dir)) => Some((dir, VALIDATION_FIXTURE_SET)),
        (PlanSplit::Test, Some(dir)) => anyhow::bail!(
            "--validation-fixtures {}: ray-traced validation maps are flown on the validation \
             split only (the test split flies --fixtures)",
            dir.display()
        ),
        (PlanSplit::Validation, None) => None,
    };
    if let Some((dir, name)) = fixtures.filter(|(dir, _)| dir.exists()) {
        let maps = fixture_maps(dir, settings.truth)?;
        let missions = (0..maps.len())
            .flat_map(|i| {
                (0..settings.missions_per_fixture)
                    .map(move |k| (i, settings.seed * seed_multipliers.1 + (i * 100 + k) as u64))
            })
            .collect();
        sets.push(MapSet {
            name: name.into(),
            maps,
            missions,
        });
    }
    Ok(sets)
}

/// Settings `run` refuses before any mission: checked here, not per mission, because a failed
/// plan inside the mission loop is taken for an unplannable draw of targets and redrawn, which
/// would hide the reason.
fn check_settings(settings: &PlanEvalSettings) -> anyhow::Result<()> {
    settings.scenario.rule.validate()?;
    anyhow::ensure!(
        settings.planner_map == PlannerMap::TruthNoise
            || settings.scenario.draws == 0
            || matches!(settings.form, P0Form::Budget { .. }),
        "scenario P0 (the robust row) plans within a length budget: give --max-detour, or --scenario-draws 0 with --lambda"
    );
    anyhow::ensure!(
        settings.scenario.range_cells.is_finite() && settings.scenario.range_cells > 0.0,
        "--draw-range-cells must be a positive number of cells, not {}",
        settings.scenario.range_cells
    );
    Ok(())
}

/// The demo mission with the trained int8 actor, for `ckmfly-hil campaign`, as
/// `out/demo_sac.ckmf`.
fn write_demo_package(actor: &OwnedActor, out: &Path) -> anyhow::Result<()> {
    let demo = ckmfly_mission::assets::build()?;
    let demo_package = build_package(
        &demo.truth,
        &demo.routes,
        &FlightLimits::default(),
        &QualityRange::default(),
        Some(actor.clone()),
        "demo mission with the trained SAC actor (eval-plan)",
        ckmfly_mission::assets::DEMO_CITY_SEED,
    )
    .to_bytes()
    .map_err(|e| anyhow::anyhow!("encoding the demo package: {e}"))?;
    Ok(write_atomic(&out.join("demo_sac.ckmf"), &demo_package)?)
}

/// The rows' distance and flown minimum as bars, the proposed method highlighted.
fn draw_bars(report: &PlanEvalReport, settings: &PlanEvalSettings) -> anyhow::Result<()> {
    let bars: Vec<Bar> = report
        .rows
        .iter()
        .map(|r| Bar {
            map_set: &r.map_set,
            method: &r.method,
            distance_m: r.distance_m,
            min_rss_dbm: r.min_rss_dbm,
            highlight: r.method == PlanMethod::Proposed.label(),
        })
        .collect();
    let path = settings.figure_format.file(&settings.out, "bars");
    Ok(ckmfly_report::plan_figure::bars(&path, &bars)?)
}

pub fn run(settings: &PlanEvalSettings) -> anyhow::Result<PlanEvalReport> {
    let started = std::time::Instant::now();
    check_settings(settings)?;
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    let actor_dir = ckmfly_sac::policy::actor_dir(settings.actor.as_deref())?;
    let (mlp, actor) = load_actor(&actor_dir, settings.seed)?;
    let models = Models::load(settings)?;
    write_demo_package(&actor, &settings.out)?;
    let sets = map_sets(
        settings,
        (TEST_SEED_BASE, VALIDATION_SEED_BASE + 1_000),
        (1_000_003, 7_000_003),
    )?;
    let total: usize = sets.iter().map(|s| s.missions.len()).sum();
    let bar = indicatif::ProgressBar::new(total as u64);
    let mut report = PlanEvalReport {
        settings: settings.clone(),
        rows: Vec::new(),
        bounds: Vec::new(),
        parity: Vec::new(),
        tails: Vec::new(),
        completion_dirs: models.dirs.clone(),
        elapsed_s: 0.0,
    };
    let mut records = Vec::new();
    for (
        set_index,
        MapSet {
            name,
            maps,
            missions,
        },
    ) in sets.iter().enumerate()
    {
        if missions.is_empty() {
            continue;
        }
        let mut outcomes = Vec::new();
        for (k, &(map_index, seed)) in missions.iter().enumerate() {
            let map = &maps[map_index];
            let figure = (k == 0).then(|| {
                settings
                    .figure_format
                    .file(&settings.out, &format!("trajectories_{set_index}"))
            });
            outcomes.push(
                evaluate_mission(
                    map,
                    settings,
                    (&actor, &mlp, &models),
                    (name, seed, k % 2 == 1),
                    figure.as_deref(),
                )
                .with_context(|| format!("{name}: mission {k} on {}", map.name))?,
            );
            // The first mission on each ray-traced map, for the fault campaign.
            if let (Some(dir), Some(outcome)) = (&settings.packages_out, outcomes.last())
                && name == FIXTURE_SET
                && k % settings.missions_per_fixture.max(1) == 0
            {
                write_mission_packages(dir, map, seed, &outcome.proposed_sac_package)?;
            }
            bar.inc(1);
        }
        let (rows, bounds, parity) = summarise(name, &outcomes);
        report.rows.extend(rows);
        report.bounds.push(bounds);
        report.parity.push(parity);
        report.tails.extend(tails(name, &outcomes));
        records.extend(outcomes.into_iter().map(|o| o.record));
    }
    bar.finish();
    report.elapsed_s = started.elapsed().as_secs_f64();
    write_atomic(
        &settings.out.join("eval_plan.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write_atomic(
        &settings.out.join("missions.json"),
        serde_json::to_string_pretty(&records)?.as_bytes(),
    )?;
    write_atomic(
        &settings.out.join("eval_plan.md"),
        markdown(&report).as_bytes(),
    )?;
    draw_bars(&report, settings)?;
    let curve = actor_dir.join("learning_curve.png");
    if curve.exists() {
        std::fs::copy(&curve, settings.out.join("learning_curve.png"))
            .context("copying the learning curve")?;
    }
    Ok(report)
}
