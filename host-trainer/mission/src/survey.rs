//! `ckmfly survey-plan`: the next survey flight, chosen for the mission it serves.
//!
//! The mission is planned twice on the current CKM: on its lower confidence bound (what the
//! planner would fly now) and on the mirrored upper bound, mean + (mean − lower) (what it could
//! fly if every unmeasured cell were as good as the data allows). A cell decides the mission
//! when it lies on one of those corridors and the bound leaves it unproven: its value is the
//! part of the interval [lower, min(upper, q)] still open, with q the optimistic tour's worst
//! link. Measuring such cells is what lets the next plan prove a better corridor, or drop one
//! that only looked good. The flight is a greedy orienteering tour from the UAV's depot through
//! blocks of those cells, best value per metre of detour first, within the length budget, every
//! leg planned by the leg planner (one cell clear of buildings).
//!
//! The lawn-mower and random-leg patterns over the same UAV's mission area, cut to the same
//! budget, are the baselines `eval-survey` compares it against.

use std::collections::HashMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use ckmfly_radio::map::RadioMap;

use crate::error::{MissionError, Within};
use ckmfly_fronts::fronts::target_radius_m;
use ckmfly_fronts::mission::{FrontMissionPlan, UavFrontRoute, route_mission_fronts};
use ckmfly_fronts::p0::P0Form;
use ckmfly_route::RouteError;
use ckmfly_route::astar::FlyGrid;
use ckmfly_route::graph::{distance, fly_grid};
use ckmfly_route::legs::{Route, expand_with_via_points};
use ckmfly_route::plan::{Partition, SolveOptions};
use ckmfly_route::supercover::supercover;

/// How a survey flight is laid out.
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
pub enum SurveyPattern {
    /// Through the cells that decide the mission's corridors (see the module's text).
    Active,
    /// Back-and-forth lanes over the UAV's mission area, as many as the budget allows.
    LawnMower,
    /// Legs between random flyable points of the UAV's mission area.
    RandomLegs,
}

/// What a survey plan is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyRequest {
    /// Flight length per UAV, depot to depot (m).
    pub budget_m: f64,
    /// How the flight is laid out.
    pub pattern: SurveyPattern,
    /// Side of the blocks of cells a site stands for (cells).
    pub block_cells: usize,
    /// Seed of the random-leg pattern.
    pub seed: u64,
}

impl SurveyRequest {
    /// The active survey with `budget_m` per UAV.
    pub fn active(budget_m: f64) -> Self {
        SurveyRequest {
            budget_m,
            pattern: SurveyPattern::Active,
            block_cells: 3,
            seed: 0,
        }
    }
}

/// What the current CKM says: its mean and lower bound on one grid (dBm, NaN = no-fly), and
/// which cells were measured.
#[derive(Debug, Clone, Copy)]
pub struct CkmView<'a> {
    /// Completed mean.
    pub mean: &'a RadioMap,
    /// Lower confidence bound.
    pub lower: &'a RadioMap,
    /// Cells with a measurement (row-major).
    pub observed: &'a [bool],
}

/// The mission a survey serves.
#[derive(Debug, Clone, Copy)]
pub struct SurveyMission<'a> {
    /// UAV depots (m).
    pub depots_m: &'a [[f64; 2]],
    /// Inspection targets (m).
    pub targets_m: &'a [[f64; 2]],
    /// Partition of the targets between the UAVs.
    pub partition: Partition,
    /// The front planner's P0.
    pub form: P0Form,
    /// Capture radius (m).
    pub capture_radius_m: f64,
}

/// One UAV's survey flight.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SurveyFlight {
    /// The flight: depot, then the sites as required waypoints and the leg planner's
    /// via-points between them; it ends back at the depot.
    pub route: Route,
    /// Flown length, depot to depot (m).
    pub length_m: f64,
    /// Sites visited, in order (m).
    pub sites_m: Vec<[f64; 2]>,
    /// Open interval the flight passes over: Σ over the cells it flies over of what the
    /// mission's corridors leave open there (dB·cells), counted alike for every pattern.
    pub value_db: f64,
    /// What the mission's corridors leave open in all: the most any flight could pass over.
    pub open_db: f64,
}

/// Survey flights for every UAV of `mission` (in the order of its depots).
pub fn plan_survey(
    ckm: CkmView<'_>,
    mission: SurveyMission<'_>,
    request: &SurveyRequest,
    options: &SolveOptions<'_>,
) -> Result<Vec<SurveyFlight>, MissionError> {
    plan_survey_reporting(
        ckm,
        mission,
        request,
        options,
        &indicatif::ProgressBar::hidden(),
    )
}

/// [`plan_survey`], advancing `progress` by one step per corridor plan and per UAV's
/// orienteering (its length grows by the steps this takes), the message saying which.
pub fn plan_survey_reporting(
    ckm: CkmView<'_>,
    mission: SurveyMission<'_>,
    request: &SurveyRequest,
    options: &SolveOptions<'_>,
    progress: &indicatif::ProgressBar,
) -> Result<Vec<SurveyFlight>, MissionError> {
    let (rows, cols) = survey_grid(&ckm, request)?;
    let plan = |map: &RadioMap, what: &str| -> Result<FrontMissionPlan, MissionError> {
        route_mission_fronts(
            map,
            mission.depots_m,
            mission.targets_m,
            mission.partition,
            mission.form,
            mission.capture_radius_m,
            options,
        )
        .within_with(|| format!("planning the mission on the {what}"))
    };
    let fly = fly_grid(ckm.lower);
    let cell_m = fly.cell_m;
    // What the flight is planned against; after each round the cells flown so far count as
    // measured at the mean (their interval closed), so the next round looks for the next
    // corridor that is still unproven.
    let mut lower = ckm.lower.clone();
    let mut upper = mirrored_upper(ckm.mean, ckm.lower);
    let mut observed = ckm.observed.to_vec();
    let mut tours: Vec<Tour<'_>> = mission
        .depots_m
        .iter()
        .map(|&d| Tour::new(&fly, d))
        .collect();
    let mut first_values: Vec<Vec<f64>> = Vec::new();
    let mut areas = Vec::new();
    let uavs = mission.depots_m.len() as u64;
    let rounds = survey_rounds(request.pattern, uavs, progress);
    for round in 0..rounds {
        progress.set_message(format!("round {}: the mission's corridors", round + 1));
        let pessimistic = plan(&lower, "lower bound")?;
        progress.inc(1);
        let optimistic = plan(&upper, "upper bound")?;
        progress.inc(1);
        progress.set_message(format!("round {}: survey sites", round + 1));
        let mut added = false;
        for (k, tour) in tours.iter_mut().enumerate() {
            let view = CkmView {
                mean: ckm.mean,
                lower: &lower,
                observed: &observed,
            };
            let value = corridor_value(
                view,
                &upper,
                [&pessimistic.uavs[k], &optimistic.uavs[k]],
                target_radius_m(mission.capture_radius_m),
            );
            if round == 0 {
                areas.push(mission_area(&nodes_of(&pessimistic, k), cell_m, rows, cols));
            }
            added |= add_sites(
                tour,
                request,
                &value,
                first_values.get(k).map(Vec::as_slice),
                areas[k],
                k,
            );
            if round == 0 {
                first_values.push(value);
            }
            progress.inc(1);
        }
        // The other layouts fly one round and leave nothing to read the closed intervals; the
        // active one's last round closes them for the left-budget phase below.
        if !added || request.pattern != SurveyPattern::Active {
            // The rounds not flown are steps not taken.
            progress.set_length(
                progress
                    .length()
                    .unwrap_or(0)
                    .saturating_sub((rounds - round - 1) as u64 * (2 + uavs)),
            );
            break;
        }
        close_flown_cells(&tours, ckm.mean, &mut lower, &mut upper, &mut observed)?;
    }
    if request.pattern == SurveyPattern::Active {
        spend_left_budget(
            &mut tours,
            &areas,
            &first_values,
            (&lower, &upper, &observed),
            request,
            progress,
        );
    }
    flights_of(tours, first_values, request.budget_m, cell_m, (rows, cols))
}

/// The CKM's grid (rows, columns) once the budget is a positive length and the mean, bound
/// and measured cells lie on one grid.
fn survey_grid(ckm: &CkmView<'_>, request: &SurveyRequest) -> Result<(usize, usize), MissionError> {
    if !(request.budget_m.is_finite() && request.budget_m > 0.0) {
        let budget_m = request.budget_m;
        return Err(SurveyError::BadBudget { budget_m }.into());
    }
    let (rows, cols) = (ckm.lower.rows(), ckm.lower.cols());
    if ckm.mean.rss_dbm.len() != rows * cols || ckm.observed.len() != rows * cols {
        return Err(SurveyError::NotOneGrid.into());
    }
    Ok((rows, cols))
}

/// Rounds `pattern` plans (the active survey several, the others one), with the progress
/// bar's length grown by the steps they and the active survey's last phase take.
fn survey_rounds(pattern: SurveyPattern, uavs: u64, progress: &indicatif::ProgressBar) -> usize {
    let (rounds, leftover_steps) = if pattern == SurveyPattern::Active {
        (ACTIVE_ROUNDS, 2 * uavs)
    } else {
        (1, 0)
    };
    progress.inc_length(rounds as u64 * (2 + uavs) + leftover_steps);
    rounds
}

/// One UAV's sites for one round by the request's pattern; whether any was added.
fn add_sites(
    tour: &mut Tour<'_>,
    request: &SurveyRequest,
    value: &[f64],
    first_value: Option<&[f64]>,
    area: (usize, usize, usize, usize),
    k: usize,
) -> bool {
    let sites_before = tour.sites.len();
    match request.pattern {
        SurveyPattern::Active => tour.orienteer(
            value,
            first_value,
            request.block_cells.max(1),
            request.budget_m,
        ),
        SurveyPattern::LawnMower => tour.lawn_mower(area, request.budget_m),
        SurveyPattern::RandomLegs => {
            tour.random_legs(area, request.budget_m, request.seed.wrapping_add(k as u64))
        }
    }
    tour.sites.len() > sites_before
}

/// The active survey's last phase, on the (lower, upper, measured) map the rounds left.
fn spend_left_budget(
    tours: &mut [Tour<'_>],
    areas: &[(usize, usize, usize, usize)],
    first_values: &[Vec<f64>],
    (lower, upper, observed): (&RadioMap, &RadioMap, &[bool]),
    request: &SurveyRequest,
    progress: &indicatif::ProgressBar,
) {
    let (rows, cols) = (lower.rows(), lower.cols());
    // What the budget leaves once no corridor is open: the widest intervals of the UAV's
    // mission area, then of the whole map (a UAV whose corridors are all proven still
    // learns the map its next mission flies).
    let whole_map = (0, rows - 1, 0, cols - 1);
    progress.set_message("the budget left: the widest intervals");
    for (k, tour) in tours.iter_mut().enumerate() {
        for (r0, r1, c0, c1) in [areas[k], whole_map] {
            let width = open_interval_widths(lower, upper, observed, (r0, r1, c0, c1));
            tour.orienteer(
                &width,
                Some(&first_values[k]),
                request.block_cells.max(1),
                request.budget_m,
            );
            progress.inc(1);
        }
    }
}

/// After a round: the cells the tours fly count as measured at the mean, their interval closed.
fn close_flown_cells(
    tours: &[Tour<'_>],
    mean: &RadioMap,
    lower: &mut RadioMap,
    upper: &mut RadioMap,
    observed: &mut [bool],
) -> Result<(), MissionError> {
    for tour in tours {
        for i in tour.cells_flown()? {
            // Closed at the lower bound instead (so the next round seeks another corridor
            // rather than trusting the mean): no better on validation (+1.2 dB either way).
            let m = mean.rss_dbm[i];
            if m.is_finite() {
                (lower.rss_dbm[i], upper.rss_dbm[i], observed[i]) = (m, m, true);
            }
        }
    }
    Ok(())
}

/// Each cell's open interval width (dB) inside `area` (rows r0..=r1, columns c0..=c1): upper −
/// lower on unmeasured cells with both bounds, 0 elsewhere.
fn open_interval_widths(
    lower: &RadioMap,
    upper: &RadioMap,
    observed: &[bool],
    (r0, r1, c0, c1): (usize, usize, usize, usize),
) -> Vec<f64> {
    let cols = lower.cols();
    (0..lower.rss_dbm.len())
        .map(|i| {
            let (r, c) = (i / cols, i % cols);
            let inside = (r0..=r1).contains(&r) && (c0..=c1).contains(&c);
            let (l, u) = (lower.rss_dbm[i] as f64, upper.rss_dbm[i] as f64);
            if inside && !observed[i] && l.is_finite() && u.is_finite() {
                (u - l).max(0.0)
            } else {
                0.0
            }
        })
        .collect()
}

/// The flights of the planned tours, with what each passes of its first round's corridor
/// value; a UAV with no site is a [`SurveyError`].
fn flights_of(
    tours: Vec<Tour<'_>>,
    first_values: Vec<Vec<f64>>,
    budget_m: f64,
    cell_m: f64,
    (rows, cols): (usize, usize),
) -> Result<Vec<SurveyFlight>, MissionError> {
    let mut flights = Vec::with_capacity(tours.len());
    for (k, (mut tour, value)) in tours.into_iter().zip(first_values).enumerate() {
        if tour.sites.is_empty() {
            return Err(tour.no_flight_error(k + 1, budget_m).into());
        }
        let route = tour.route()?;
        flights.push(SurveyFlight {
            length_m: tour.length_m(),
            sites_m: tour.sites.clone(),
            value_db: passed_value(&route, &value, cell_m, rows, cols),
            open_db: value.iter().sum(),
            route,
        });
    }
    Ok(flights)
}

/// Why no survey flight could be planned for a mission (the cases an evaluation skips a
/// mission for, rather than stopping).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SurveyError {
    /// Every site tried fits no flight of this length.
    #[error(
        "UAV {uav}: the survey budget {budget_m:.0} m is shorter than the way out to the nearest \
         survey site and back ({needed_m:.0} m)"
    )]
    BudgetTooShort {
        /// UAV, from 1.
        uav: usize,
        /// The budget asked for (m).
        budget_m: f64,
        /// The shortest flight out to a site and back (m).
        needed_m: f64,
    },
    /// Sites were tried, and none has a clear path to and from the depot.
    #[error(
        "UAV {uav}: no survey site is reachable from the depot at ({x:.0}, {y:.0}) m: none of the \
         {tried} sites tried has a clear path there and back (the depot is walled in by \
         buildings or no-fly cells)",
        x = depot_m[0],
        y = depot_m[1]
    )]
    NoSiteReachable {
        /// UAV, from 1.
        uav: usize,
        /// Its depot (m).
        depot_m: [f64; 2],
        /// Sites tried.
        tried: usize,
    },
    /// Nothing left that a flight could measure: every cell the pattern would visit is
    /// measured already or no-fly.
    #[error("UAV {uav}: no survey site: every cell the survey could visit is measured or no-fly")]
    NothingToSurvey {
        /// UAV, from 1.
        uav: usize,
    },
    /// A budget that is no positive length.
    #[error("survey budget {budget_m} m: expected a positive length")]
    BadBudget {
        /// The budget asked for (m).
        budget_m: f64,
    },
    /// The CKM's mean, bound and measured cells on different grids.
    #[error("the CKM's mean, lower bound and measured cells are not on one grid")]
    NotOneGrid,
    /// A mission whose CKM is given completed, without the logs the bound needs.
    #[error(
        "ckm: survey-plan needs the measurement logs (`logs`): a completed CKM carries no bound \
         to find the cells that decide the mission"
    )]
    NeedsLogs,
    /// Longer than the aircraft's battery can fly.
    #[error(
        "survey budget {budget_m:.0} m: beyond the aircraft's endurance, {endurance_m:.0} m in \
         still air ({battery_wh} Wh battery less the firmware's {reserve_wh} Wh reserve, at the \
         best speed up to limits.speed_max_m_s); a longer survey is several flights"
    )]
    BeyondEndurance {
        /// The budget asked for (m).
        budget_m: f64,
        /// The farthest the aircraft flies on its battery (m).
        endurance_m: f64,
        /// Battery (Wh).
        battery_wh: f64,
        /// Reserve kept for landing (Wh).
        reserve_wh: f64,
    },
}

/// Rounds of the active survey: corridors planned again after each round's flight.
const ACTIVE_ROUNDS: usize = 4;

/// A UAV's depot and its targets, as the plan assigned them.
fn nodes_of(plan: &FrontMissionPlan, k: usize) -> Vec<[f64; 2]> {
    std::iter::once(plan.uavs[k].route.depot_m)
        .chain(plan.uavs[k].route.targets_m.iter().copied())
        .collect()
}

/// Per cell, the open interval of the corridors it lies on (0 elsewhere, in a target's disk,
/// and on measured cells); the optimistic corridor's worst link caps each interval.
fn corridor_value(
    ckm: CkmView<'_>,
    upper: &RadioMap,
    [pessimistic, optimistic]: [&UavFrontRoute; 2],
    exempt_m: f64,
) -> Vec<f64> {
    let (rows, cols) = (ckm.lower.rows(), ckm.lower.cols());
    let cell_m = ckm.lower.grid.cell_x_mm() as f64 / 1000.0;
    let ceiling_dbm = optimistic.route.score.worst_link_dbm;
    let targets = &pessimistic.route.targets_m;
    let mut value = vec![0.0f64; rows * cols];
    for uav in [pessimistic, optimistic] {
        let corridor = Route {
            depot_m: uav.route.depot_m,
            waypoints_m: uav.waypoints_m.clone(),
            is_target: uav.is_target.clone(),
        };
        for i in cells_of_polyline(&corridor.closed_polyline_m(), cell_m, rows, cols) {
            let centre = [
                ((i % cols) as f64 + 0.5) * cell_m,
                ((i / cols) as f64 + 0.5) * cell_m,
            ];
            // The leg model does not count a target's capture disk: nor does the survey.
            if !targets.iter().any(|n| distance(*n, centre) < exempt_m) {
                value[i] = open_interval_db(ckm, upper, i, ceiling_dbm);
            }
        }
    }
    value
}

/// mean + (mean − lower): the upper bound at the lower bound's level, mirrored (NaN stays).
/// Half as optimistic, mean + (mean − lower)/2, flew the same on validation (+1.6 dB over the
/// lawn-mower survey either way).
pub fn mirrored_upper(mean: &RadioMap, lower: &RadioMap) -> RadioMap {
    RadioMap {
        grid: lower.grid,
        rss_dbm: mean
            .rss_dbm
            .iter()
            .zip(&lower.rss_dbm)
            .map(|(&m, &l)| {
                if l.is_finite() {
                    m + (m - l).max(0.0)
                } else {
                    l
                }
            })
            .collect(),
    }
}

/// The part of cell `i`'s interval that decides a corridor: [lower, min(upper, ceiling)], the
/// ceiling being the optimistic corridor's worst link (no corridor needs more). Tried on
/// validation and not kept: only the part above the worst link the plan proves now (+1.0
/// against +1.4 dB over the lawn-mower survey).
fn open_interval_db(ckm: CkmView<'_>, upper: &RadioMap, i: usize, ceiling_dbm: f64) -> f64 {
    let (l, u) = (ckm.lower.rss_dbm[i] as f64, upper.rss_dbm[i] as f64);
    if ckm.observed[i] || !l.is_finite() || !u.is_finite() {
        return 0.0;
    }
    (u.min(ceiling_dbm) - l).max(0.0)
}

/// Cells (row-major) the polyline `points_m` passes over, segment by segment (a cell where two
/// segments meet appears twice).
fn cells_of_polyline(points_m: &[[f64; 2]], cell_m: f64, rows: usize, cols: usize) -> Vec<usize> {
    let to_cells = |p: [f64; 2]| [p[0] / cell_m, p[1] / cell_m];
    points_m
        .windows(2)
        .flat_map(|w| supercover(to_cells(w[0]), to_cells(w[1]), rows, cols))
        .map(|(r, c)| r * cols + c)
        .collect()
}

/// Σ value over the distinct cells `route` flies over.
fn passed_value(route: &Route, value: &[f64], cell_m: f64, rows: usize, cols: usize) -> f64 {
    let mut seen = vec![false; rows * cols];
    cells_of_polyline(&route.closed_polyline_m(), cell_m, rows, cols)
        .into_iter()
        .filter(|&i| !std::mem::replace(&mut seen[i], true))
        .map(|i| value[i])
        .sum()
}

/// The bounding box of a UAV's depot and targets, one cell wider each side, in cells
/// (row_min, row_max, col_min, col_max), inclusive.
fn mission_area(
    nodes: &[[f64; 2]],
    cell_m: f64,
    rows: usize,
    cols: usize,
) -> (usize, usize, usize, usize) {
    let cell = |v: f64, n: usize| ((v / cell_m).floor().max(0.0) as usize).min(n - 1);
    let (mut r0, mut r1, mut c0, mut c1) = (rows - 1, 0, cols - 1, 0);
    for p in nodes {
        let (r, c) = (cell(p[1], rows), cell(p[0], cols));
        (r0, r1, c0, c1) = (r0.min(r), r1.max(r), c0.min(c), c1.max(c));
    }
    (
        r0.saturating_sub(1),
        (r1 + 1).min(rows - 1),
        c0.saturating_sub(1),
        (c1 + 1).min(cols - 1),
    )
}

/// What became of a point a pattern tried to append.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Append {
    /// Appended.
    Added,
    /// The tour is already in its cell: nothing to add.
    Here,
    /// No clear path to it or from it home.
    Unreachable,
    /// It does not fit what the budget leaves.
    OverBudget,
}

/// The value an insertion is charged for the cells it stops flying over.
#[derive(Debug, Clone, Copy)]
enum Kept<'a> {
    /// The phase's own value: traded against the gain.
    Own(&'a [f64]),
    /// An earlier phase's value: a later phase may lose none of it.
    Earlier(&'a [f64]),
}

impl<'a> Kept<'a> {
    fn value(self) -> &'a [f64] {
        match self {
            Kept::Own(v) | Kept::Earlier(v) => v,
        }
    }
}

/// A grid cell (row, column).
type Cell = (usize, usize);

/// A planned leg: its length and the cells it passes over.
struct Leg {
    length_m: f64,
    cells: Vec<usize>,
}

/// A closed tour from the depot through sites, every leg planned on the fly grid.
pub struct Tour<'g> {
    fly: &'g FlyGrid,
    depot_m: [f64; 2],
    sites: Vec<[f64; 2]>,
    /// Legs (`None`: no clear path), cached by the cells of their ends.
    legs: HashMap<(Cell, Cell), Option<std::rc::Rc<Leg>>>,
    /// The shortest way out to a site and back that was tried and did not fit (m).
    shortest_refused_m: f64,
    /// Candidate sites tried at all.
    sites_tried: usize,
}

impl<'g> Tour<'g> {
    /// The survey sites in flying order (m).
    pub fn sites(&self) -> &[[f64; 2]] {
        &self.sites
    }

    /// An empty tour of `fly` from and back to `depot_m`.
    pub fn new(fly: &'g FlyGrid, depot_m: [f64; 2]) -> Self {
        Tour {
            fly,
            depot_m,
            sites: Vec::new(),
            legs: HashMap::new(),
            shortest_refused_m: f64::INFINITY,
            sites_tried: 0,
        }
    }

    /// The planned leg a → b, `None` when no clear path exists.
    fn leg(&mut self, a_m: [f64; 2], b_m: [f64; 2]) -> Option<std::rc::Rc<Leg>> {
        let key = (self.fly.cell_of(a_m), self.fly.cell_of(b_m));
        let fly = self.fly;
        self.legs
            .entry(key)
            .or_insert_with(|| {
                let mut points = vec![a_m];
                points.extend(fly.plan(a_m, b_m)?);
                let length_m = points.windows(2).map(|w| distance(w[0], w[1])).sum();
                let mut cells = cells_of_polyline(&points, fly.cell_m, fly.rows, fly.cols);
                cells.sort_unstable();
                cells.dedup();
                Some(std::rc::Rc::new(Leg { length_m, cells }))
            })
            .clone()
    }

    /// Length of the planned leg a → b (m), `None` when no clear path exists.
    fn leg_m(&mut self, a_m: [f64; 2], b_m: [f64; 2]) -> Option<f64> {
        self.leg(a_m, b_m).map(|l| l.length_m)
    }

    /// Per cell, how many of the tour's legs fly over it.
    fn leg_counts(&mut self) -> Vec<u16> {
        let mut counts = vec![0u16; self.fly.rows * self.fly.cols];
        let points = self.closed();
        for w in points.windows(2) {
            if let Some(leg) = self.leg(w[0], w[1]) {
                for &i in &leg.cells {
                    counts[i] = counts[i].saturating_add(1);
                }
            }
        }
        counts
    }

    /// The tour's points: depot, sites, depot.
    fn closed(&self) -> Vec<[f64; 2]> {
        let mut points = vec![self.depot_m];
        points.extend_from_slice(&self.sites);
        points.push(self.depot_m);
        points
    }

    fn length_m(&mut self) -> f64 {
        self.closed_length_m(&self.sites.clone())
    }

    /// Length of the closed tour depot → `sites` → depot (m; ∞ when a leg has no clear path).
    fn closed_length_m(&mut self, sites: &[[f64; 2]]) -> f64 {
        let mut points = vec![self.depot_m];
        points.extend_from_slice(sites);
        points.push(self.depot_m);
        points
            .windows(2)
            .map(|w| self.leg_m(w[0], w[1]).unwrap_or(f64::INFINITY))
            .sum()
    }

    fn shortest_out_and_back_m(&self) -> f64 {
        self.shortest_refused_m
    }

    /// The best place to insert `site`, worth `gain` (dB·cells): the position whose net gain
    /// per metre of detour is highest, net of the [`Kept`] value only the replaced leg flew
    /// over (an insertion replaces the leg a → b by a → site → b, which may no longer pass
    /// cells an earlier step flew for). Returns (position in `sites`, added length in m, net gain per
    /// metre), or `None` when no position has clear legs, fits `budget_left_m` and beats
    /// `beat_per_m`. Planned legs are never shorter than the straight line, so the straight
    /// detour bounds each position's from below: positions are planned in that order, and the
    /// search stops once even that bound cannot fit or beat the best found.
    fn best_insertion(
        &mut self,
        site: [f64; 2],
        gain: f64,
        kept: Kept<'_>,
        counts: &[u16],
        beat_per_m: f64,
        budget_left_m: f64,
    ) -> Option<(usize, f64, f64)> {
        let points = self.closed();
        let mut bounds: Vec<(f64, usize)> = Vec::with_capacity(points.len());
        for (k, w) in points.windows(2).enumerate() {
            let Some(ab) = self.leg_m(w[0], w[1]) else {
                continue;
            };
            bounds.push((distance(w[0], site) + distance(site, w[1]) - ab, k));
        }
        bounds.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut best: Option<(usize, f64, f64)> = None;
        for (bound, k) in bounds {
            let to_beat = best.map_or(beat_per_m, |(.., r)| r);
            if gain / bound.max(1.0) <= to_beat || bound > budget_left_m {
                if self.sites.is_empty() && bound > budget_left_m {
                    self.shortest_refused_m = self.shortest_refused_m.min(bound);
                }
                break;
            }
            let (a_m, b_m) = (points[k], points[k + 1]);
            let (Some(to), Some(from), Some(old)) =
                (self.leg(a_m, site), self.leg(site, b_m), self.leg(a_m, b_m))
            else {
                continue;
            };
            let added = to.length_m + from.length_m - old.length_m;
            if added > budget_left_m {
                if self.sites.is_empty() {
                    self.shortest_refused_m = self.shortest_refused_m.min(added);
                }
                continue;
            }
            let lost: f64 = old
                .cells
                .iter()
                .filter(|&&i| {
                    counts[i] == 1
                        && to.cells.binary_search(&i).is_err()
                        && from.cells.binary_search(&i).is_err()
                })
                .map(|&i| kept.value()[i])
                .sum();
            if lost > 0.0 && matches!(kept, Kept::Earlier(_)) {
                // A later phase spends what the budget leaves; it does not trade the
                // corridors' value it was given for its own.
                continue;
            }
            let per_m = (gain - lost) / added.max(1.0);
            if gain > lost && per_m > to_beat {
                best = Some((k, added, per_m));
            }
        }
        best
    }

    /// Greedy orienteering over blocks of `value`: each step inserts the block whose still
    /// unflown value per metre of detour is largest and fits the budget. The cells the tour
    /// flies over count as measured; an insertion is charged the value it stops flying over:
    /// of `value` itself, or, in a later phase, of the `earlier` phase's value (which it may
    /// not lose at all), so a later phase does not undo what an earlier one flew for.
    pub fn orienteer(
        &mut self,
        value: &[f64],
        earlier: Option<&[f64]>,
        block: usize,
        budget_m: f64,
    ) {
        let kept = earlier.map_or(Kept::Own(value), Kept::Earlier);
        let (cols, cell_m) = (self.fly.cols, self.fly.cell_m);
        let mut length_m = self.length_m();
        loop {
            let counts = self.leg_counts();
            // Per block: its value the tour does not fly over yet, and the clear cell holding
            // the most of it.
            let mut blocks: HashMap<(usize, usize), (f64, usize, f64)> = HashMap::new();
            for (i, (&v, &n)) in value.iter().zip(&counts).enumerate() {
                let centre = [
                    ((i % cols) as f64 + 0.5) * cell_m,
                    ((i / cols) as f64 + 0.5) * cell_m,
                ];
                // The aircraft measures around its depot anyway, on the ground and at take-off.
                if n > 0
                    || v <= 0.0
                    || !self.fly.clear[i]
                    || distance(centre, self.depot_m) < 2.0 * cell_m
                {
                    continue;
                }
                let entry = blocks
                    .entry((i / cols / block, i % cols / block))
                    .or_insert((0.0, i, 0.0));
                entry.0 += v;
                if v > entry.2 {
                    (entry.1, entry.2) = (i, v);
                }
            }
            let mut best: Option<(f64, usize, [f64; 2], f64)> = None;
            let mut candidates: Vec<(f64, usize)> =
                blocks.values().map(|&(total, i, _)| (total, i)).collect();
            candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            for (total, i) in candidates {
                let site = [
                    ((i % cols) as f64 + 0.5) * cell_m,
                    ((i / cols) as f64 + 0.5) * cell_m,
                ];
                // A block worth less per metre than the best so far at zero detour cannot win.
                let to_beat = best.map_or(0.0, |(per_m, ..)| per_m);
                if total <= to_beat {
                    break;
                }
                self.sites_tried += 1;
                let Some((at, added, per_m)) =
                    self.best_insertion(site, total, kept, &counts, to_beat, budget_m - length_m)
                else {
                    continue;
                };
                best = Some((per_m, at, site, added));
            }
            let Some((_, at, site, added)) = best else {
                return;
            };
            self.sites.insert(at, site);
            length_m += added;
        }
    }

    /// Appends `site` when the tour still closes within the budget.
    fn try_append(&mut self, site: [f64; 2], length_m: &mut f64, budget_m: f64) -> Append {
        let last = self.sites.last().copied().unwrap_or(self.depot_m);
        let cell = self.fly.cell_of(site);
        if cell == self.fly.cell_of(last) || cell == self.fly.cell_of(self.depot_m) {
            // Already there (or where the flight ends): a second waypoint in the same cell is
            // a zero-length leg.
            return Append::Here;
        }
        self.sites_tried += 1;
        let (Some(go), Some(back), Some(old_back)) = (
            self.leg_m(last, site),
            self.leg_m(site, self.depot_m),
            self.leg_m(last, self.depot_m),
        ) else {
            return Append::Unreachable;
        };
        let added = go + back - old_back;
        if *length_m + added > budget_m {
            if self.sites.is_empty() {
                self.shortest_refused_m = self.shortest_refused_m.min(go + back);
            }
            return Append::OverBudget;
        }
        self.sites.push(site);
        *length_m += added;
        Append::Added
    }

    /// Why this tour got no site: the budget, no clear path to any site tried, or nothing to
    /// try.
    pub fn no_flight_error(&self, uav: usize, budget_m: f64) -> SurveyError {
        let needed_m = self.shortest_out_and_back_m();
        if needed_m.is_finite() {
            SurveyError::BudgetTooShort {
                uav,
                budget_m,
                needed_m,
            }
        } else if self.sites_tried == 0 {
            SurveyError::NothingToSurvey { uav }
        } else {
            SurveyError::NoSiteReachable {
                uav,
                depot_m: self.depot_m,
                tried: self.sites_tried,
            }
        }
    }

    /// The nearest clear cell's centre to `p_m` within the area, if any.
    fn snap(&self, p_m: [f64; 2], area: (usize, usize, usize, usize)) -> Option<[f64; 2]> {
        let (r0, r1, c0, c1) = area;
        let cell_m = self.fly.cell_m;
        let mut best: Option<(f64, [f64; 2])> = None;
        for r in r0..=r1 {
            for c in c0..=c1 {
                if !self.fly.clear[r * self.fly.cols + c] {
                    continue;
                }
                let centre = [(c as f64 + 0.5) * cell_m, (r as f64 + 0.5) * cell_m];
                let d = distance(centre, p_m);
                if best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, centre));
                }
            }
        }
        best.map(|(_, p)| p)
    }

    /// Lanes along x over the area, entered at the corner nearest the depot: the first lane
    /// count whose whole pattern is longer than the budget, cut where the way home would no
    /// longer fit (lanes hold a point every two cells, so the cut is fine).
    fn lawn_mower(&mut self, area: (usize, usize, usize, usize), budget_m: f64) {
        let (r0, r1, c0, c1) = area;
        let cell_m = self.fly.cell_m;
        let centre = |cell: usize| (cell as f64 + 0.5) * cell_m;
        let lanes_max = (r1 - r0 + 1).max(2);
        let pattern = |tour: &Tour<'_>, lanes: usize, flip_x: bool, flip_y: bool| {
            let mut points: Vec<[f64; 2]> = Vec::new();
            for j in 0..lanes {
                let jj = if flip_y { lanes - 1 - j } else { j };
                let y = centre(r0) + (centre(r1) - centre(r0)) * jj as f64 / (lanes - 1) as f64;
                let forward = (j % 2 == 0) != flip_x;
                let steps: Vec<usize> = (c0..=c1).step_by(2).chain([c1]).collect();
                let xs: Vec<f64> = if forward {
                    steps.iter().map(|&c| centre(c)).collect()
                } else {
                    steps.iter().rev().map(|&c| centre(c)).collect()
                };
                for x in xs {
                    if let Some(s) = tour.snap([x, y], area)
                        && points.last() != Some(&s)
                    {
                        points.push(s);
                    }
                }
            }
            points
        };
        let depot_m = self.depot_m;
        let entry = |points: &[[f64; 2]]| {
            points
                .first()
                .map_or(f64::INFINITY, |p| distance(*p, depot_m))
        };
        let oriented = |tour: &Tour<'_>, lanes: usize| -> Vec<[f64; 2]> {
            [(false, false), (true, false), (false, true), (true, true)]
                .into_iter()
                .map(|(fx, fy)| pattern(tour, lanes, fx, fy))
                .min_by(|a, b| entry(a).total_cmp(&entry(b)))
                .unwrap_or_default()
        };
        // The densest pattern that fits whole, or the first that does not, cut at the budget,
        // so the flight uses its budget like the other layouts.
        // Points in a pocket the aircraft cannot reach are left out of the pattern (and so of
        // its length).
        let depot_m = self.depot_m;
        let reachable = |tour: &mut Tour<'_>, points: Vec<[f64; 2]>| -> Vec<[f64; 2]> {
            points
                .into_iter()
                .filter(|&p| tour.leg_m(depot_m, p).is_some())
                .collect()
        };
        let first = oriented(self, 2);
        let mut chosen = reachable(self, first);
        for lanes in 3..=lanes_max {
            let pattern = oriented(self, lanes);
            chosen = reachable(self, pattern);
            if self.closed_length_m(&chosen) > budget_m {
                break;
            }
        }
        let mut length_m = self.length_m();
        for p in chosen {
            match self.try_append(p, &mut length_m, budget_m) {
                Append::Added | Append::Here => {}
                // A point in a pocket the aircraft cannot reach: the lane goes on past it.
                Append::Unreachable => continue,
                Append::OverBudget => break,
            }
        }
    }

    /// Cells the tour's planned legs pass over (row-major indices).
    fn cells_flown(&self) -> Result<Vec<usize>, MissionError> {
        let (rows, cols, cell_m) = (self.fly.rows, self.fly.cols, self.fly.cell_m);
        Ok(cells_of_polyline(
            &self.route()?.closed_polyline_m(),
            cell_m,
            rows,
            cols,
        ))
    }

    /// Legs between uniformly drawn clear points of the area until one no longer fits (20
    /// draws are tried for it before the flight turns home).
    fn random_legs(&mut self, area: (usize, usize, usize, usize), budget_m: f64, seed: u64) {
        let (r0, r1, c0, c1) = area;
        let (cols, cell_m) = (self.fly.cols, self.fly.cell_m);
        // Draws land on clear cells only; an area without one would never end.
        let any_clear = (r0..=r1).any(|r| (c0..=c1).any(|c| self.fly.clear[r * cols + c]));
        if !any_clear {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut length_m = self.length_m();
        let mut misses = 0;
        while misses < 20 {
            let (r, c) = (rng.random_range(r0..=r1), rng.random_range(c0..=c1));
            if !self.fly.clear[r * cols + c] {
                continue;
            }
            let p = [(c as f64 + 0.5) * cell_m, (r as f64 + 0.5) * cell_m];
            match self.try_append(p, &mut length_m, budget_m) {
                Append::Added => misses = 0,
                Append::Here | Append::Unreachable | Append::OverBudget => misses += 1,
            }
        }
    }

    /// The flight as a route: sites required, the leg planner's via-points between them.
    fn route(&self) -> Result<Route, RouteError> {
        expand_with_via_points(
            self.fly,
            &Route::through_targets(self.depot_m, self.sites.clone()),
        )
    }
}

/// One UAV's part of `survey.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SurveyUavSummary {
    /// Depot (m).
    pub depot_m: [f64; 2],
    /// Planned length, depot to depot (m).
    pub length_m: f64,
    /// Sites, in flying order (m).
    pub sites_m: Vec<[f64; 2]>,
    /// Waypoints flown (sites and via-points).
    pub waypoints: usize,
    /// Open interval of the mission's corridors the flight passes over (dB·cells).
    pub value_db: f64,
    /// What the mission's corridors leave open in all (dB·cells).
    pub open_db: f64,
    /// Package size (bytes).
    pub package_bytes: usize,
    /// Payload CRC-32 of the package (what its flight RSS log names).
    pub package_crc: String,
    /// The signed package's sequence number and validity window, if signed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signed: Option<crate::plan::SignedSummary>,
}

/// `survey.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SurveySummary {
    /// The mission file as resolved.
    pub config: crate::config::PlanConfig,
    /// Length budget per UAV (m).
    pub budget_m: f64,
    /// Layout.
    pub pattern: SurveyPattern,
    /// The bound the corridors were planned on.
    pub planning_map: String,
    /// Fraction of cells the logs observed.
    pub coverage: f64,
    /// Samples the logs held.
    pub samples: usize,
    /// Per UAV.
    pub uavs: Vec<SurveyUavSummary>,
}

/// Everything `survey-plan` produces, before it is written.
pub struct PlannedSurvey {
    /// The CKM the survey was planned on (and the packages carry).
    pub built: crate::plan::BuiltCkm,
    /// Per UAV: the survey flight.
    pub flights: Vec<SurveyFlight>,
    /// Per UAV: its validated package (the proportional law flies it).
    pub packages: Vec<Vec<u8>>,
    /// `survey.json`.
    pub summary: SurveySummary,
}

/// `ckmfly survey-plan`: the mission file's logs accumulated and completed as `plan` does,
/// then the next survey flight of `request` for each UAV, packaged for the aircraft. The
/// flight's RSS log (`.ckrl`) goes back into the mission's `ckm.logs`.
pub fn survey_plan(
    config: &crate::config::PlanConfig,
    request: &SurveyRequest,
) -> Result<PlannedSurvey, MissionError> {
    survey_plan_reporting(config, request, &indicatif::ProgressBar::hidden())
}

/// What survey-plan refuses before the (slow) completion: an invalid mission file, a budget
/// that is no positive length or beyond the battery's endurance, a CKM given without its logs.
fn check_survey_request(
    config: &crate::config::PlanConfig,
    request: &SurveyRequest,
) -> Result<(), MissionError> {
    config.validate()?;
    if !(request.budget_m.is_finite() && request.budget_m > 0.0) {
        let budget_m = request.budget_m;
        return Err(SurveyError::BadBudget { budget_m }.into());
    }
    let endurance_m = config.limits.endurance_m();
    if request.budget_m > endurance_m {
        return Err(SurveyError::BeyondEndurance {
            budget_m: request.budget_m,
            endurance_m,
            battery_wh: config.limits.battery_wh,
            reserve_wh: crate::config::LimitsConfig::reserve_wh(),
        }
        .into());
    }
    if config.ckm.logs.is_empty() || config.ckm.completed.is_some() {
        return Err(SurveyError::NeedsLogs.into());
    }
    Ok(())
}

/// [`survey_plan`] with its progress on `progress`: the completion, then the survey's steps.
pub fn survey_plan_reporting(
    config: &crate::config::PlanConfig,
    request: &SurveyRequest,
    progress: &indicatif::ProgressBar,
) -> Result<PlannedSurvey, MissionError> {
    check_survey_request(config, request)?;
    let targets = ckmfly_route::targets::read_targets_located(&config.targets).within("targets")?;
    let area = crate::plan::flyable_area(&config.ckm)?;
    crate::plan::check_points(config, &targets, &area)?;
    progress.inc_length(1);
    progress.set_message("completing the CKM");
    let (lower, built, label) =
        crate::plan::planning_ckm(&config.ckm, area, config.limits.altitude_m)?;
    progress.inc(1);
    let built = built.ok_or(SurveyError::NeedsLogs)?;
    let observed: Vec<bool> = built.k_raw.rss_dbm.iter().map(|v| v.is_finite()).collect();
    let targets_m: Vec<[f64; 2]> = targets.iter().map(|(p, _)| *p).collect();
    let options = SolveOptions {
        time_limit: Some(std::time::Duration::from_millis(
            config.routing.time_limit_ms,
        )),
        seed: config.routing.seed,
        ..SolveOptions::default()
    };
    let flights = plan_survey_reporting(
        CkmView {
            mean: &built.mean,
            lower: &lower,
            observed: &observed,
        },
        SurveyMission {
            depots_m: &config.starts_m,
            targets_m: &targets_m,
            partition: config.routing.partition,
            form: config.routing.p0_form(),
            capture_radius_m: config.limits.capture_radius_m,
        },
        request,
        &options,
        progress,
    )
    .within_with(|| format!("targets of {}", config.targets.display()))?;
    let signer = crate::plan::signer(config)?;
    let mut packages = Vec::new();
    let mut uavs = Vec::new();
    for (k, flight) in flights.iter().enumerate() {
        let notes = format!(
            "ckmfly survey-plan: UAV {k} of {}, {} survey, {:.0} m, planned on the {label}",
            flights.len(),
            request.pattern,
            flight.length_m
        );
        let (bytes, crc, stamp) = crate::plan::package_route(
            config,
            &lower,
            &flight.route,
            None,
            &notes,
            signer.as_ref(),
        )
        .within_with(|| format!("UAV {k}"))?;
        uavs.push(SurveyUavSummary {
            depot_m: flight.route.depot_m,
            length_m: flight.length_m,
            sites_m: flight.sites_m.clone(),
            waypoints: flight.route.waypoints_m.len(),
            value_db: flight.value_db,
            open_db: flight.open_db,
            package_bytes: bytes.len(),
            package_crc: format!("{crc:08x}"),
            signed: stamp.as_ref().map(crate::plan::SignedSummary::of),
        });
        packages.push(bytes);
    }
    let summary = SurveySummary {
        config: config.clone(),
        budget_m: request.budget_m,
        pattern: request.pattern,
        planning_map: label,
        coverage: built.coverage,
        samples: built.samples,
        uavs,
    };
    Ok(PlannedSurvey {
        built,
        flights,
        packages,
        summary,
    })
}

impl PlannedSurvey {
    /// Every output file, relative to the output folder: `survey.json`, the CKM grids (`ckm/`)
    /// and per UAV `uav{k}/` with package.bin, package.hex, uav{k}.plan and uav{k}.waypoints.
    /// `survey.json` names the mission's files relative to `out`, the folder they go to.
    pub fn files(
        &self,
        out: &std::path::Path,
    ) -> Result<Vec<(std::path::PathBuf, Vec<u8>)>, MissionError> {
        use std::path::{Path, PathBuf};
        let mut summary = self.summary.clone();
        summary.config = summary.config.relative_to(out);
        let mut files = vec![(
            PathBuf::from("survey.json"),
            ckmfly_types::file::json_pretty(&summary).into_bytes(),
        )];
        let b = &self.built;
        for (name, map) in [
            ("k_raw.npy", &b.k_raw),
            ("mean.npy", &b.mean),
            ("std.npy", &b.std),
            ("lower.npy", &b.lower),
        ] {
            files.push((
                Path::new("ckm").join(name),
                ckmfly_radio::npy::rss_npy_bytes(map),
            ));
        }
        let c = &self.summary.config;
        let options = ckmfly_operator::export::ExportOptions {
            flash_address: c.flash_address,
            target: c.flash_target,
            autopilot: c.autopilot,
        };
        for (k, bytes) in self.packages.iter().enumerate() {
            let dir = PathBuf::from(format!("uav{k}"));
            for (name, data) in
                ckmfly_operator::export::export_files(bytes, &options, |_| format!("uav{k}"))?
            {
                files.push((dir.join(name), data));
            }
        }
        Ok(files)
    }
}
