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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_p0_form_out_of_range_is_refused_by_name() {
        assert_eq!(P0Form::from_options(None, None), Ok(P0Form::DEFAULT));
        assert_eq!(
            P0Form::from_options(Some(0.1), Some(5.0)),
            Ok(P0Form::Budget { max_detour: 0.1 })
        );
        assert_eq!(
            P0Form::from_options(None, Some(5.0)),
            Ok(P0Form::Lambda {
                lambda_m_per_db: 5.0
            })
        );
        for bad in [-0.01, 2.01, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                P0Form::budget(bad),
                Err(P0FormError::MaxDetour(v)) if v.to_bits() == bad.to_bits()
            ));
        }
        for bad in [-1.0, 1.0e5, f64::NAN] {
            assert!(matches!(P0Form::lambda(bad), Err(P0FormError::Lambda(_))));
        }
        assert!(P0Form::budget(2.0).is_ok() && P0Form::budget(0.0).is_ok());
    }
    use crate::fronts::LegGrid;
    use ckmfly_radio::map::RadioMap;
    use ckmfly_shared::grid::GridSpec;
    use rand::{Rng, SeedableRng};

    /// A random map of 1 m cells with weak patches, and `n` nodes on it.
    fn instance(seed: u64, n: usize) -> (RadioMap, Vec<[f64; 2]>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (rows, cols) = (10usize, 10usize);
        let rss: Vec<f32> = (0..rows * cols)
            .map(|_| -60.0 - rng.random_range(0..5) as f32 * 8.0)
            .collect();
        let map = RadioMap {
            grid: GridSpec::square_cells(0, 0, rows as u16, cols as u16, 1000),
            rss_dbm: rss,
        };
        let mut nodes: Vec<[f64; 2]> = Vec::new();
        while nodes.len() < n {
            let p = [
                rng.random_range(0..cols) as f64 + 0.5,
                rng.random_range(0..rows) as f64 + 0.5,
            ];
            if !nodes.contains(&p) {
                nodes.push(p);
            }
        }
        (map, nodes)
    }

    /// Every order (depot first) × every front path per leg, scored directly.
    fn enumerate(fronts: &NodeFronts, form: P0Form) -> (f64, f64, f64) {
        let n = fronts.len();
        let mut rest: Vec<usize> = (1..n).collect();
        let mut orders = Vec::new();
        permute(&mut rest, 0, &mut orders);
        // The shortest tour over shortest legs.
        let leg_choices = |order: &[usize]| -> Vec<Vec<(f64, f64)>> {
            (0..n)
                .map(|k| {
                    fronts
                        .front(order[k], order[(k + 1) % n])
                        .iter()
                        .map(|p| (p.length_m, p.bottleneck_dbm))
                        .collect()
                })
                .collect()
        };
        let mut tours: Vec<(f64, f64)> = Vec::new();
        for rest in &orders {
            let mut order = vec![0];
            order.extend_from_slice(rest);
            // Every combination of one path per leg.
            let choices = leg_choices(&order);
            let mut combos: Vec<(f64, f64)> = vec![(0.0, f64::INFINITY)];
            for leg in &choices {
                combos = combos
                    .iter()
                    .flat_map(|&(l, b)| leg.iter().map(move |&(ll, bb)| (l + ll, b.min(bb))))
                    .collect();
            }
            tours.extend(combos);
        }
        let shortest = tours.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
        match form {
            P0Form::Lambda { lambda_m_per_db } => {
                let best = tours
                    .iter()
                    .map(|&(l, b)| l - lambda_m_per_db * b)
                    .fold(f64::INFINITY, f64::min);
                (best, shortest, f64::NAN)
            }
            P0Form::Budget { max_detour } => {
                let best_b = tours
                    .iter()
                    .filter(|t| t.0 <= shortest * (1.0 + max_detour) + 1e-9)
                    .map(|t| t.1)
                    .fold(f64::NEG_INFINITY, f64::max);
                (f64::NAN, shortest, best_b)
            }
        }
    }

    fn permute(items: &mut Vec<usize>, k: usize, out: &mut Vec<Vec<usize>>) {
        if k == items.len() {
            out.push(items.clone());
            return;
        }
        for i in k..items.len() {
            items.swap(k, i);
            permute(items, k + 1, out);
            items.swap(k, i);
        }
    }

    #[test]
    fn the_solve_equals_enumeration_of_every_order_and_every_front_path() {
        for seed in 0..10u64 {
            let n = 3 + (seed as usize % 5); // 3..=7 nodes
            let (map, nodes) = instance(seed, n);
            let grid = LegGrid::new(&map, 0.0);
            let fronts = NodeFronts::build(&grid, &nodes).unwrap();
            for form in [
                P0Form::Lambda {
                    lambda_m_per_db: 0.4,
                },
                P0Form::Lambda {
                    lambda_m_per_db: 2.0,
                },
                P0Form::Budget { max_detour: 0.0 },
                P0Form::Budget { max_detour: 0.25 },
            ] {
                let tour = solve(&fronts, form, None, 0).unwrap();
                let (best_value, shortest, best_b) = enumerate(&fronts, form);
                assert!(
                    (tour.shortest_length_m - shortest).abs() < 1e-6,
                    "seed {seed}"
                );
                match form {
                    P0Form::Lambda { .. } => assert!(
                        (tour.value - best_value).abs() < 1e-6,
                        "seed {seed} {form:?}: {} vs {best_value}",
                        tour.value
                    ),
                    P0Form::Budget { max_detour } => {
                        assert_eq!(tour.bottleneck_dbm, best_b, "seed {seed} {form:?}");
                        assert!(tour.length_m <= shortest * (1.0 + max_detour) + 1e-6);
                    }
                }
                // The legs join the order's nodes in order and close the tour.
                assert_eq!(tour.legs.len(), n);
                for (k, leg) in tour.legs.iter().enumerate() {
                    assert_eq!(leg.points_m[0], nodes[tour.order[k]]);
                    assert_eq!(
                        *leg.points_m.last().unwrap(),
                        nodes[tour.order[(k + 1) % n]]
                    );
                }
            }
        }
    }

    /// With the planning map itself as the only draw and a rule that lets every candidate
    /// compete, scenario P0 reaches the best bottleneck within the budget that enumeration of
    /// every order and every front path finds.
    #[test]
    fn scenario_p0_on_the_map_itself_equals_enumeration() {
        for seed in 0..8u64 {
            let n = 3 + (seed as usize % 4);
            let (map, nodes) = instance(seed, n);
            let grid = LegGrid::new(&map, 0.0);
            let fronts = NodeFronts::build(&grid, &nodes).unwrap();
            let form = P0Form::Budget { max_detour: 0.25 };
            let (_, _, best_b) = enumerate(&fronts, form);
            let lenient = ScenarioRule {
                quantile: 0.5,
                regret_alpha: 0.999,
            };
            let chosen = solve_scenario(
                &[&fronts],
                0.25,
                std::slice::from_ref(&grid),
                lenient,
                None,
                0,
            )
            .unwrap();
            assert_eq!(chosen.draw_minima_dbm, vec![best_b], "seed {seed}");
            assert!(chosen.tour.length_m <= chosen.tour.shortest_length_m * 1.25 + 1e-6);
        }
    }

    /// A planted trap: on the bound the ring around the block is a clear −60 dBm against the
    /// straight street's −90, so P0 on the bound takes the ring; in 7 of 10 draws the ring's
    /// far side is at −120. The shipped no-regret rule (α = 0.3) keeps the straight street; a rule that
    /// tolerates regret takes the ring. Out-of-range rules are refused by name.
    #[test]
    fn the_no_regret_rule_refuses_a_detour_that_is_a_trap() {
        let (rows, cols) = (7usize, 9usize);
        let ring_far_dbm = |far: f32| -> RadioMap {
            let rss = (0..rows * cols)
                .map(|i| {
                    let (r, c) = (i / cols, i % cols);
                    if (c == 0 || c == cols - 1) && r <= 3 {
                        -60.0
                    } else if r == 0 {
                        far
                    } else if r == 3 {
                        -90.0
                    } else {
                        -100.0
                    }
                })
                .collect();
            RadioMap {
                grid: GridSpec::square_cells(0, 0, rows as u16, cols as u16, 1000),
                rss_dbm: rss,
            }
        };
        let bound = ring_far_dbm(-60.0);
        let nodes = [[0.5, 3.5], [8.5, 3.5]];
        let grid = LegGrid::new(&bound, 0.0);
        let fronts = NodeFronts::build(&grid, &nodes).unwrap();
        let on_bound = solve(&fronts, P0Form::Budget { max_detour: 1.5 }, None, 0).unwrap();
        assert_eq!(
            on_bound.bottleneck_dbm, -60.0,
            "P0 on the bound takes the ring"
        );
        let maps: Vec<RadioMap> = (0..10)
            .map(|k| ring_far_dbm(if k < 7 { -120.0 } else { -60.0 }))
            .collect();
        let draws: Vec<LegGrid<'_>> = maps.iter().map(|m| LegGrid::new(m, 0.0)).collect();
        let cautious =
            solve_scenario(&[&fronts], 1.5, &draws, ScenarioRule::DEFAULT, None, 0).unwrap();
        assert_eq!(cautious.tour.length_m, cautious.tour.shortest_length_m);
        assert!(cautious.draw_minima_dbm.iter().all(|&m| m == -90.0));
        let tolerant = ScenarioRule {
            quantile: 0.9,
            regret_alpha: 0.8,
        };
        let bold = solve_scenario(&[&fronts], 1.5, &draws, tolerant, None, 0).unwrap();
        assert!(bold.tour.length_m > bold.tour.shortest_length_m);
        assert_eq!(lower_quantile(&bold.draw_minima_dbm, 0.9), -60.0);
        for (quantile, regret_alpha, named) in
            [(0.0, 0.2, "scenario quantile"), (0.5, 1.0, "no-regret α")]
        {
            let error = solve_scenario(
                &[&fronts],
                1.5,
                &draws,
                ScenarioRule {
                    quantile,
                    regret_alpha,
                },
                None,
                0,
            )
            .unwrap_err();
            assert!(
                matches!(error, RouteError::Setting { name, .. } if name == named),
                "{error}"
            );
        }
    }

    /// Every order × every simple 8-connected cell path per leg on a tiny map: the best worst
    /// link within a length budget by brute force, which the oracle (P0's budget form over the
    /// raw-grid fronts) must equal.
    #[test]
    fn the_oracle_equals_brute_force_over_every_path_of_tiny_missions() {
        for seed in 0..6u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + seed);
            let (rows, cols) = (3usize, 4usize);
            let rss: Vec<f32> = (0..rows * cols)
                .map(|_| -60.0 - rng.random_range(0..5) as f32 * 6.0)
                .collect();
            let map = RadioMap {
                grid: GridSpec::square_cells(0, 0, rows as u16, cols as u16, 1000),
                rss_dbm: rss,
            };
            let nodes: Vec<[f64; 2]> = [[0.5, 0.5], [3.5, 0.5], [1.5, 2.5]].to_vec();
            let grid = LegGrid::new(&map, 0.0).with_shortening(false);
            // Every simple cell path between two nodes: (length, bottleneck).
            let all_paths =
                |a: [f64; 2], b: [f64; 2]| crate::fronts::tests::all_simple_paths(&grid, a, b);
            // Only a leg's non-dominated paths can be in a best tour (length adds, the worst
            // link is a minimum), so each leg's paths are thinned to those before the product.
            let pareto = |paths: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
                paths
                    .iter()
                    .copied()
                    .filter(|&(l, b)| {
                        !paths.iter().any(|&(l2, b2)| {
                            l2 <= l + 1e-12 && b2 >= b && (l2 < l - 1e-12 || b2 > b)
                        })
                    })
                    .collect()
            };
            let legs = [
                pareto(all_paths(nodes[0], nodes[1])),
                pareto(all_paths(nodes[1], nodes[2])),
                pareto(all_paths(nodes[2], nodes[0])),
            ];
            // Three nodes: one cycle (either direction has the same legs).
            let mut tours = Vec::new();
            for &(l0, b0) in &legs[0] {
                for &(l1, b1) in &legs[1] {
                    for &(l2, b2) in &legs[2] {
                        tours.push((l0 + l1 + l2, b0.min(b1).min(b2)));
                    }
                }
            }
            let shortest = tours.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
            let fronts = NodeFronts::build(&grid, &nodes).unwrap();
            for detour in [0.0, 0.2, 0.5, 1.0] {
                let want = tours
                    .iter()
                    .filter(|t| t.0 <= shortest * (1.0 + detour) + 1e-9)
                    .map(|t| t.1)
                    .fold(f64::NEG_INFINITY, f64::max);
                let got = solve(&fronts, P0Form::Budget { max_detour: detour }, None, 0).unwrap();
                assert!(
                    (got.shortest_length_m - shortest).abs() < 1e-9,
                    "seed {seed}"
                );
                assert_eq!(got.bottleneck_dbm, want, "seed {seed} detour {detour}");
            }
        }
    }
}
