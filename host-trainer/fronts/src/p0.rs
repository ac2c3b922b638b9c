//! P0 over the leg fronts: the order of the targets and the path of every leg, solved together.
//!
//! The paper's P0 minimises L − λ·q, where L is the tour length and q the worst link along the
//! whole flight. With the fronts of [`crate::fronts`] it is solved exactly in q: for a
//! threshold q, each pair of nodes is joined by its shortest path whose bottleneck is at least
//! q, and the shortest tour over those lengths, L(q), is a travelling-salesman problem (Held-Karp
//! up to [`MAX_EXACT_NODES`] nodes, iterated local search beyond). L(q) only changes at the
//! bottleneck values some front reaches, so those are the only thresholds tried. Two forms:
//! - [`P0Form::Lambda`]: the tour with the least L − λ·B, B its planned bottleneck (≥ q);
//! - [`P0Form::Budget`]: the best B whose tour is at most `1 + max_detour` times the shortest
//!   tour L(−∞) (the distance-only tour over the same legs), what an operator asks for.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::fronts::{LegGrid, LegPath, NodeFronts};
use ckmfly_route::RouteError;
use ckmfly_route::exact::{self, MAX_EXACT_NODES};
use ckmfly_route::graph::MissionGraph;
use ckmfly_route::ils::{Budget, iterated_local_search};
use ckmfly_route::objective::{Objective, TourCost, rotate_to};
use ckmfly_route::three_opt::{nearest_neighbour, neighbour_lists};

/// What the solve trades.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum P0Form {
    /// Minimise L − λ·B (λ in m/dB).
    Lambda {
        /// Metres of flight one dB of worst link is worth.
        lambda_m_per_db: f64,
    },
    /// Maximise B with L ≤ (1 + `max_detour`)·L(−∞).
    Budget {
        /// Allowed extra length as a fraction of the shortest tour (0.10: at most 10 % longer).
        max_detour: f64,
    },
}

impl P0Form {
    /// The shipped choice: the budget form with 20 % (BENCHMARKS.md, "Planning over leg
    /// fronts": chosen on 40 validation cities, survey and truth-noise maps; 0.10, 0.20, 0.30
    /// and 0.50 tried, the flown minimum saturates at 0.20, whose flights stay 2–4 % longer
    /// than the distance-only ones).
    pub const DEFAULT: P0Form = P0Form::Budget { max_detour: 0.20 };

    /// Allowed `max_detour`: a budget below the shortest tour cannot be flown, and one beyond
    /// three times its length is no inspection plan.
    pub const MAX_DETOUR_RANGE: std::ops::RangeInclusive<f64> = 0.0..=2.0;

    /// Allowed λ (m/dB).
    pub const LAMBDA_RANGE_M_PER_DB: std::ops::RangeInclusive<f64> = 0.0..=1.0e4;

    /// The budget form, refused outside [`Self::MAX_DETOUR_RANGE`].
    pub fn budget(max_detour: f64) -> Result<P0Form, P0FormError> {
        P0Form::Budget { max_detour }.checked()
    }

    /// The λ form, refused outside [`Self::LAMBDA_RANGE_M_PER_DB`].
    pub fn lambda(lambda_m_per_db: f64) -> Result<P0Form, P0FormError> {
        P0Form::Lambda { lambda_m_per_db }.checked()
    }

    /// From the two optional settings every front planner takes (`plan`, `route`,
    /// `eval-plan`): the budget form when `max_detour` is given, else the λ form when
    /// `lambda_m_per_db` is, else [`Self::DEFAULT`]; each range checked.
    pub fn from_options(
        max_detour: Option<f64>,
        lambda_m_per_db: Option<f64>,
    ) -> Result<P0Form, P0FormError> {
        match (max_detour, lambda_m_per_db) {
            (Some(max_detour), _) => Self::budget(max_detour),
            (None, Some(lambda)) => Self::lambda(lambda),
            (None, None) => Ok(Self::DEFAULT),
        }
    }

    /// `self` if its parameter lies in its range.
    pub fn checked(self) -> Result<P0Form, P0FormError> {
        match self {
            P0Form::Budget { max_detour } if !Self::MAX_DETOUR_RANGE.contains(&max_detour) => {
                Err(P0FormError::MaxDetour(max_detour))
            }
            P0Form::Lambda { lambda_m_per_db }
                if !Self::LAMBDA_RANGE_M_PER_DB.contains(&lambda_m_per_db) =>
            {
                Err(P0FormError::Lambda(lambda_m_per_db))
            }
            form => Ok(form),
        }
    }
}

/// A P0 setting outside its range (NaN included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum P0FormError {
    /// `max_detour` outside [`P0Form::MAX_DETOUR_RANGE`].
    MaxDetour(f64),
    /// λ outside [`P0Form::LAMBDA_RANGE_M_PER_DB`].
    Lambda(f64),
}

impl P0FormError {
    /// The setting's name.
    pub fn setting(&self) -> &'static str {
        match self {
            P0FormError::MaxDetour(_) => "max_detour",
            P0FormError::Lambda(_) => "lambda_m_per_db",
        }
    }

    /// The value refused.
    pub fn value(&self) -> f64 {
        match *self {
            P0FormError::MaxDetour(v) | P0FormError::Lambda(v) => v,
        }
    }

    /// The range it must lie in.
    pub fn rule(&self) -> &'static str {
        match self {
            P0FormError::MaxDetour(_) => {
                "must lie in 0..=2 (a budget below the shortest tour cannot be flown)"
            }
            P0FormError::Lambda(_) => "must lie in 0..=10000 m/dB",
        }
    }
}

impl std::fmt::Display for P0FormError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {}: {}", self.setting(), self.value(), self.rule())
    }
}

impl std::error::Error for P0FormError {}

/// One UAV's tour from the solve.
#[derive(Debug, Clone, PartialEq)]
pub struct P0Tour {
    /// Node order, starting at the depot (node 0), each node once.
    pub order: Vec<usize>,
    /// The legs in flying order: `order[k] → order[k + 1]`, the last back to the depot.
    pub legs: Vec<LegPath>,
    /// Tour length (m).
    pub length_m: f64,
    /// Planned worst link of the tour: the least bottleneck of its legs (dBm).
    pub bottleneck_dbm: f64,
    /// The threshold the chosen tour was solved at (dBm; −∞ for the shortest tour).
    pub threshold_dbm: f64,
    /// The shortest tour's length L(−∞) over the same legs (m).
    pub shortest_length_m: f64,
    /// The shortest tour's bottleneck (dBm).
    pub shortest_bottleneck_dbm: f64,
    /// L − λ·B for the λ form (λ = 0 for the budget form: then the length).
    pub value: f64,
    /// Thresholds solved.
    pub thresholds_tried: usize,
}

/// The shortest tour over the node pairs' shortest paths at or above `q_dbm`: the order and
/// its length (+∞ when some node cannot be joined at that threshold).
fn tour_at(
    fronts: &NodeFronts,
    q_dbm: f64,
    time_limit: Option<Duration>,
    seed: u64,
) -> (Vec<usize>, f64) {
    let n = fronts.len();
    if n <= 1 {
        return ((0..n).collect(), 0.0);
    }
    let mut dist = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            if i != j {
                dist[i * n + j] = fronts.length_at_least(i, j, q_dbm);
            }
        }
    }
    if n <= 3 {
        let order: Vec<usize> = (0..n).collect();
        let length = (0..n)
            .map(|k| dist[order[k] * n + order[(k + 1) % n]])
            .sum();
        return (order, length);
    }
    // An unreachable pair is a very long edge for the solvers, checked after.
    let big = 1.0e12;
    let finite: Vec<f64> = dist
        .iter()
        .map(|&d| if d.is_finite() { d } else { big })
        .collect();
    let Ok(graph) = MissionGraph::from_distances(fronts.nodes_m.clone(), finite) else {
        return ((0..n).collect(), f64::INFINITY);
    };
    let cost = TourCost::new(&graph, Objective::Distance);
    let tour = if n <= MAX_EXACT_NODES {
        match exact::solve(&cost) {
            Ok((_, tour)) => tour,
            Err(_) => return ((0..n).collect(), f64::INFINITY),
        }
    } else {
        let lists = neighbour_lists(&cost, n.saturating_sub(1).min(12));
        let budget = Budget {
            kicks: 20 * n,
            time_limit,
        };
        iterated_local_search(&cost, &lists, nearest_neighbour(&cost, 0), budget, seed).1
    };
    let order = rotate_to(&tour, 0);
    let length: f64 = (0..n)
        .map(|k| dist[order[k] * n + order[(k + 1) % n]])
        .sum();
    (order, length)
}

/// The tour's legs at threshold `q_dbm` and their least bottleneck.
fn legs_of(fronts: &NodeFronts, order: &[usize], q_dbm: f64) -> Option<(Vec<LegPath>, f64)> {
    let n = order.len();
    if n < 2 {
        return Some((Vec::new(), f64::INFINITY));
    }
    let legs: Vec<LegPath> = (0..n)
        .map(|k| fronts.shortest_at_least(order[k], order[(k + 1) % n], q_dbm))
        .collect::<Option<_>>()?;
    let bottleneck = legs
        .iter()
        .map(|l| l.bottleneck_dbm)
        .fold(f64::INFINITY, f64::min);
    Some((legs, bottleneck))
}

/// Solves P0 over `fronts` (node 0 the depot) in `form`; `time_limit` and `seed` bound the
/// local search beyond [`MAX_EXACT_NODES`] nodes. Fails when the nodes cannot be toured at all.
pub fn solve(
    fronts: &NodeFronts,
    form: P0Form,
    time_limit: Option<Duration>,
    seed: u64,
) -> Result<P0Tour, RouteError> {
    if fronts.is_empty() {
        return Err(RouteError::NoNodes);
    }
    let (shortest_order, shortest_length_m) = tour_at(fronts, f64::NEG_INFINITY, time_limit, seed);
    let no_path = || RouteError::NoPath {
        from: "a node of the tour".into(),
        to: "another".into(),
    };
    if !shortest_length_m.is_finite() {
        return Err(no_path());
    }
    let (_, shortest_bottleneck_dbm) =
        legs_of(fronts, &shortest_order, f64::NEG_INFINITY).ok_or_else(no_path)?;
    let mut thresholds = vec![f64::NEG_INFINITY];
    thresholds.extend(fronts.thresholds().into_iter().filter(|q| q.is_finite()));
    let lambda = match form {
        P0Form::Lambda { lambda_m_per_db } => lambda_m_per_db,
        P0Form::Budget { .. } => 0.0,
    };
    let budget_m = match form {
        P0Form::Budget { max_detour } => shortest_length_m * (1.0 + max_detour.max(0.0)),
        P0Form::Lambda { .. } => f64::INFINITY,
    };
    // Best so far: (key to minimise, order, q, length, bottleneck).
    let mut best: Option<(f64, Vec<usize>, f64, f64, f64)> = None;
    let mut tried = 0;
    let mut consider = |order: Vec<usize>, q: f64, length: f64| {
        let Some((_, b)) = legs_of(fronts, &order, q) else {
            return;
        };
        if length > budget_m + 1e-9 {
            return;
        }
        let b_term = if b.is_finite() { b } else { q };
        let key = match form {
            // Higher bottleneck first, then shorter.
            P0Form::Budget { .. } => -b_term * 1.0e6 + length,
            P0Form::Lambda { .. } => length - lambda * b_term,
        };
        if best.as_ref().is_none_or(|(k, ..)| key < *k - 1e-9) {
            best = Some((key, order, q, length, b));
        }
    };
    match form {
        P0Form::Budget { .. } if fronts.len() <= MAX_EXACT_NODES => {
            // L(q) is non-decreasing in q with the exact solver: binary search the largest
            // threshold whose shortest tour fits the budget.
            let (mut lo, mut hi) = (0usize, thresholds.len() - 1);
            consider(shortest_order.clone(), f64::NEG_INFINITY, shortest_length_m);
            tried += 1;
            while lo < hi {
                let mid = (lo + hi).div_ceil(2);
                let (order, length) = tour_at(fronts, thresholds[mid], time_limit, seed);
                tried += 1;
                if length <= budget_m + 1e-9 {
                    consider(order, thresholds[mid], length);
                    lo = mid;
                } else {
                    hi = mid - 1;
                }
            }
        }
        _ => {
            for &q in &thresholds {
                let (order, length) = tour_at(fronts, q, time_limit, seed);
                tried += 1;
                if length.is_finite() {
                    consider(order, q, length);
                } else {
                    // Every higher threshold is infeasible too.
                    break;
                }
            }
        }
    }
    let (_, order, threshold_dbm, length_m, _) = best.ok_or(RouteError::NoTourInBudget)?;
    let (legs, bottleneck_dbm) = legs_of(fronts, &order, threshold_dbm).ok_or_else(no_path)?;
    let b_term = if bottleneck_dbm.is_finite() {
        bottleneck_dbm
    } else {
        threshold_dbm
    };
    Ok(P0Tour {
        order,
        legs,
        length_m,
        bottleneck_dbm,
        threshold_dbm,
        shortest_length_m,
        shortest_bottleneck_dbm,
        value: length_m - lambda * b_term,
        thresholds_tried: tried,
    })
}

/// Scenario P0: the tour chosen on joint draws of the map, not on a per-cell bound.
///
/// Candidates are the tours P0 finds at the thresholds of one or more sets of fronts (on the
/// bound and on the mean), within the length budget. Each candidate's worst link is measured on
/// every draw; the plan is the candidate whose `quantile`-quantile of that worst link is
/// highest, among those at least as good as the shortest tour on `1 − regret_alpha` of the
/// draws (the no-regret rule: a detour is taken only where it is likely to pay), ties to the
/// shorter. The shortest tour always qualifies, so the rule never leaves a mission unplanned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScenarioRule {
    /// The quantile of the worst link over the draws that ranks candidates, in (0, 1).
    pub quantile: f64,
    /// A detour must beat the shortest tour on at least 1 − this share of the draws, in [0, 1).
    pub regret_alpha: f64,
}

impl ScenarioRule {
    /// The shipped rule, chosen on 40 validation cities among ten (quantile, α, range)
    /// settings (BENCHMARKS.md, "Scenario P0 on joint draws").
    pub const DEFAULT: ScenarioRule = ScenarioRule {
        quantile: 0.5,
        regret_alpha: 0.3,
    };

    /// Refuses a rule out of range, by name.
    pub fn validate(&self) -> Result<(), RouteError> {
        if !(self.quantile > 0.0 && self.quantile < 1.0) {
            return Err(RouteError::Setting {
                name: "scenario quantile",
                value: self.quantile,
                rule: "must lie in (0, 1)",
            });
        }
        if !(0.0..1.0).contains(&self.regret_alpha) {
            return Err(RouteError::Setting {
                name: "no-regret α",
                value: self.regret_alpha,
                rule: "must lie in [0, 1)",
            });
        }
        Ok(())
    }
}

/// What scenario P0 chose and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioTour {
    /// The chosen tour (its bottleneck as planned on the fronts' map it came from).
    pub tour: P0Tour,
    /// Its worst link on each draw (dBm).
    pub draw_minima_dbm: Vec<f64>,
    /// The shortest tour's worst link on each draw (dBm).
    pub shortest_draw_minima_dbm: Vec<f64>,
    /// Distinct candidates scored.
    pub candidates: usize,
}

/// A scored candidate of scenario P0.
struct Scored {
    /// The quantile of its worst link over the draws (dBm).
    score: f64,
    length_m: f64,
    order: Vec<usize>,
    threshold_dbm: f64,
    legs: Vec<LegPath>,
    /// The least planned bottleneck of its legs (dBm).
    bottleneck_dbm: f64,
    draw_minima_dbm: Vec<f64>,
}

impl Scored {
    /// Whether a candidate of `score` and `length_m` beats this one: a higher quantile, or the
    /// same (within 1e-9 dB) and shorter.
    fn is_beaten_by(&self, score: f64, length_m: f64) -> bool {
        score > self.score + 1e-9
            || ((score - self.score).abs() <= 1e-9 && length_m < self.length_m - 1e-9)
    }
}

/// Most thresholds tried per set of fronts: spread evenly over the feasible ones.
const SCENARIO_THRESHOLDS: usize = 48;

/// The candidate tours of `fronts` within `budget_m`: the shortest, then P0's tour at up to
/// [`SCENARIO_THRESHOLDS`] thresholds, as (order, threshold, length).
fn candidate_tours(
    fronts: &NodeFronts,
    budget_m: f64,
    time_limit: Option<Duration>,
    seed: u64,
) -> Vec<(Vec<usize>, f64, f64)> {
    let thresholds: Vec<f64> = fronts
        .thresholds()
        .into_iter()
        .filter(|q| q.is_finite())
        .collect();
    let stride = thresholds.len().div_ceil(SCENARIO_THRESHOLDS).max(1);
    let mut out = Vec::new();
    let (order, length) = tour_at(fronts, f64::NEG_INFINITY, time_limit, seed);
    if length <= budget_m + 1e-9 {
        out.push((order, f64::NEG_INFINITY, length));
    }
    for q in thresholds.iter().step_by(stride) {
        let (order, length) = tour_at(fronts, *q, time_limit, seed);
        if !length.is_finite() {
            break;
        }
        if length <= budget_m + 1e-9 {
            out.push((order, *q, length));
        }
    }
    out
}

/// The worst link of `legs` (flown in `order` over `nodes_m`, node 0 the depot) on `grid`.
fn tour_minimum_on(
    grid: &LegGrid<'_>,
    nodes_m: &[[f64; 2]],
    order: &[usize],
    legs: &[LegPath],
) -> f64 {
    let n = order.len();
    legs.iter()
        .enumerate()
        .map(|(k, leg)| {
            let ends = [order[k], order[(k + 1) % n]].map(|i| grid.node_end(nodes_m, i));
            grid.leg_bottleneck(&leg.points_m, ends)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The `quantile`-quantile of `values` (the lower order statistic at rank ⌊q·n⌋).
pub fn lower_quantile(values: &[f64], quantile: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted
        .get(((quantile * sorted.len() as f64) as usize).min(sorted.len().saturating_sub(1)))
        .copied()
        .unwrap_or(f64::NEG_INFINITY)
}

/// The first of `sets` once the scenario's inputs are checked: a valid rule, at least one draw,
/// a finite detour ≥ 0, fronts over the same nodes.
fn scenario_inputs<'f>(
    sets: &[&'f NodeFronts],
    max_detour: f64,
    draws: &[LegGrid<'_>],
    rule: ScenarioRule,
) -> Result<&'f NodeFronts, RouteError> {
    rule.validate()?;
    if draws.is_empty() {
        return Err(RouteError::Scenario("needs at least one draw of the map"));
    }
    if !(max_detour.is_finite() && max_detour >= 0.0) {
        return Err(RouteError::Setting {
            name: "allowed detour",
            value: max_detour,
            rule: "must be ≥ 0",
        });
    }
    let first = *sets
        .first()
        .ok_or(RouteError::Scenario("no fronts to plan on"))?;
    if !sets.iter().all(|f| f.nodes_m == first.nodes_m) {
        return Err(RouteError::Scenario(
            "the fronts were built over different nodes",
        ));
    }
    Ok(first)
}

/// The no-regret rule: a candidate's tour minimum is at least the shortest tour's in at least
/// 1 − `alpha` of the draws.
fn no_regret(minima_dbm: &[f64], shortest_minima_dbm: &[f64], alpha: f64) -> bool {
    let not_worse = minima_dbm
        .iter()
        .zip(shortest_minima_dbm)
        .filter(|(a, b)| a >= b)
        .count() as f64
        / minima_dbm.len() as f64;
    not_worse >= 1.0 - alpha - 1e-12
}

/// Scenario P0 over the fronts `sets` (each on its own planning map, all over the same nodes,
/// node 0 the depot) with at most `max_detour` extra length over the shortest tour, judged on
/// the `draws` grids under `rule`.
pub fn solve_scenario(
    sets: &[&NodeFronts],
    max_detour: f64,
    draws: &[LegGrid<'_>],
    rule: ScenarioRule,
    time_limit: Option<Duration>,
    seed: u64,
) -> Result<ScenarioTour, RouteError> {
    let first = scenario_inputs(sets, max_detour, draws, rule)?;
    let shortest = solve(first, P0Form::Budget { max_detour: 0.0 }, time_limit, seed)?;
    let budget_m = shortest.length_m * (1.0 + max_detour);
    let nodes = &first.nodes_m;
    let minima = |order: &[usize], legs: &[LegPath]| -> Vec<f64> {
        draws
            .iter()
            .map(|g| tour_minimum_on(g, nodes, order, legs))
            .collect()
    };
    let shortest_minima = minima(&shortest.order, &shortest.legs);
    let mut best: Option<Scored> = None;
    let mut seen: Vec<Vec<Vec<[f64; 2]>>> = Vec::new();
    for fronts in sets {
        for (order, q, length) in candidate_tours(fronts, budget_m, time_limit, seed) {
            let Some((legs, bottleneck_dbm)) = legs_of(fronts, &order, q) else {
                continue;
            };
            let key: Vec<Vec<[f64; 2]>> = legs.iter().map(|l| l.points_m.clone()).collect();
            if seen.contains(&key) {
                continue;
            }
            seen.push(key);
            let m = minima(&order, &legs);
            if !no_regret(&m, &shortest_minima, rule.regret_alpha) {
                continue;
            }
            let score = lower_quantile(&m, rule.quantile);
            if best.as_ref().is_none_or(|b| b.is_beaten_by(score, length)) {
                best = Some(Scored {
                    score,
                    length_m: length,
                    order,
                    threshold_dbm: q,
                    legs,
                    bottleneck_dbm,
                    draw_minima_dbm: m,
                });
            }
        }
    }
    let candidates = seen.len();
    let Some(Scored {
        length_m,
        order,
        threshold_dbm,
        legs,
        bottleneck_dbm,
        draw_minima_dbm,
        ..
    }) = best
    else {
        // Only when the budget admitted nothing at all: the shortest tour is the plan.
        return Ok(ScenarioTour {
            draw_minima_dbm: shortest_minima.clone(),
            shortest_draw_minima_dbm: shortest_minima,
            tour: shortest,
            candidates,
        });
    };
    Ok(ScenarioTour {
        tour: P0Tour {
            order,
            legs,
            length_m,
            bottleneck_dbm,
            threshold_dbm,
            shortest_length_m: shortest.length_m,
            shortest_bottleneck_dbm: shortest.bottleneck_dbm,
            value: length_m,
            thresholds_tried: candidates,
        },
        draw_minima_dbm,
        shortest_draw_minima_dbm: shortest_minima,
        candidates,
    })
}
