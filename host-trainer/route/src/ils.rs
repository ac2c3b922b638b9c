//! Iterated local search: Or-3opt to a local optimum, then repeatedly a double-bridge kick
//! (A B C D → A C B D, the 4-opt move 3-opt cannot undo) followed by local search from the
//! kicked nodes only; a result no worse than the current tour is accepted. Bounded by a kick
//! count and optionally by wall time, seeded, so a kick budget alone gives the same tour on
//! every machine.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::objective::TourCost;
use crate::three_opt::improve;

/// How long the search may run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Double-bridge kicks.
    pub kicks: usize,
    /// Stop early once this much wall time has passed (None: the kicks alone bound it).
    pub time_limit: Option<Duration>,
}

impl Budget {
    /// `kicks` kicks, no time limit.
    pub fn kicks(kicks: usize) -> Self {
        Budget {
            kicks,
            time_limit: None,
        }
    }
}

/// The best tour found from `start` within `budget`, and its value.
pub fn iterated_local_search(
    cost: &TourCost,
    neighbours: &[Vec<usize>],
    start: Vec<usize>,
    budget: Budget,
    seed: u64,
) -> (f64, Vec<usize>) {
    let started = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut current = start;
    let mut value = improve(cost, neighbours, &mut current, None);
    let n = current.len();
    if n < 8 {
        // Every tour of ≤ 7 nodes is within a few Or-3opt moves; kicks add nothing.
        return (value, current);
    }
    let mut best = (value, current.clone());
    for _ in 0..budget.kicks {
        if budget
            .time_limit
            .is_some_and(|limit| started.elapsed() >= limit)
        {
            break;
        }
        let mut cuts = [0usize; 3];
        loop {
            for c in &mut cuts {
                *c = rng.random_range(1..n);
            }
            cuts.sort_unstable();
            if cuts[0] < cuts[1] && cuts[1] < cuts[2] {
                break;
            }
        }
        let [p1, p2, p3] = cuts;
        let mut kicked = Vec::with_capacity(n);
        kicked.extend_from_slice(&current[..p1]);
        kicked.extend_from_slice(&current[p2..p3]);
        kicked.extend_from_slice(&current[p1..p2]);
        kicked.extend_from_slice(&current[p3..]);
        let touched = [
            current[p1 - 1],
            current[p1],
            current[p2 - 1],
            current[p2],
            current[p3 - 1],
            current[p3 % n],
            current[n - 1],
            current[0],
        ];
        let kicked_value = improve(cost, neighbours, &mut kicked, Some(&touched));
        if kicked_value <= value + 1e-9 {
            current = kicked;
            value = kicked_value;
            if value < best.0 - 1e-9 {
                best = (value, current.clone());
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact;
    use crate::graph::MissionGraph;
    use crate::objective::{Objective, is_permutation};
    use crate::three_opt::{nearest_neighbour, neighbour_lists};

    #[test]
    fn finds_the_optimum_of_small_instances_and_is_deterministic() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut gaps = Vec::new();
        for _ in 0..20 {
            let g = MissionGraph::euclidean(
                (0..12)
                    .map(|_| [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0)])
                    .collect(),
            );
            let cost = TourCost::new(&g, Objective::Distance);
            let lists = neighbour_lists(&cost, 11);
            let start = nearest_neighbour(&cost, 0);
            let (value, tour) =
                iterated_local_search(&cost, &lists, start.clone(), Budget::kicks(200), 1);
            assert!(is_permutation(&tour, 12));
            let again = iterated_local_search(&cost, &lists, start, Budget::kicks(200), 1);
            assert_eq!(again.1, tour);
            let (optimum, _) = exact::solve(&cost).unwrap();
            assert!(value >= optimum - 1e-9);
            gaps.push(value / optimum - 1.0);
        }
        let worst = gaps.iter().copied().fold(0.0, f64::max);
        assert!(worst < 1e-9, "worst gap {worst}");
    }
}
