//! Exact optima for small graphs, the reference every gap is measured against.
//!
//! - Held-Karp dynamic programming over subsets (O(2^n·n²)) on the additive weights, for up to
//!   [`MAX_EXACT_NODES`] nodes.
//! - The bottleneck objective Σw − λ·min k exactly: for each distinct link value q (the
//!   candidate worst link), the shortest tour using only edges with k ≥ q (Held-Karp on the
//!   thresholded graph); the optimum is min_q L*(q) − λ·q. Thresholds are visited from the
//!   highest down and the scan stops once the unconstrained length bounds every lower q.

use crate::error::RouteError;

use crate::objective::TourCost;

/// Largest graph (depot included) Held-Karp solves: 13 targets + depot.
pub const MAX_EXACT_NODES: usize = 14;

/// Shortest tour from node 0 on `weight(i, j)` with `allowed(i, j)` edges only; `None` when no
/// tour uses allowed edges alone.
fn held_karp(
    n: usize,
    weight: impl Fn(usize, usize) -> f64,
    allowed: impl Fn(usize, usize) -> bool,
) -> Option<(f64, Vec<usize>)> {
    if n <= 1 {
        return Some((0.0, (0..n).collect()));
    }
    let m = n - 1; // nodes 1..n as bits 0..m
    let full = (1usize << m) - 1;
    let w = |i: usize, j: usize| {
        if allowed(i, j) {
            weight(i, j)
        } else {
            f64::INFINITY
        }
    };
    // best[mask * m + j]: shortest path 0 → (all of mask) ending at node j+1 (j in mask).
    let mut best = vec![f64::INFINITY; (full + 1) * m];
    let mut parent = vec![u8::MAX; (full + 1) * m];
    for j in 0..m {
        best[(1 << j) * m + j] = w(0, j + 1);
    }
    for mask in 1..=full {
        for j in 0..m {
            if mask & (1 << j) == 0 {
                continue;
            }
            let here = best[mask * m + j];
            if !here.is_finite() {
                continue;
            }
            let mut rest = full & !mask;
            while rest != 0 {
                let k = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                let next = mask | (1 << k);
                let value = here + w(j + 1, k + 1);
                if value < best[next * m + k] {
                    best[next * m + k] = value;
                    parent[next * m + k] = j as u8;
                }
            }
        }
    }
    let (last, length) = (0..m)
        .map(|j| (j, best[full * m + j] + w(j + 1, 0)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    if !length.is_finite() {
        return None;
    }
    let mut tour = Vec::with_capacity(n);
    let (mut mask, mut j) = (full, last);
    loop {
        tour.push(j + 1);
        let p = parent[mask * m + j];
        mask &= !(1 << j);
        if p == u8::MAX {
            break;
        }
        j = p as usize;
    }
    tour.push(0);
    tour.reverse();
    Some((length, tour))
}

/// The optimal tour of `cost` (starting at node 0) and its value.
pub fn solve(cost: &TourCost) -> Result<(f64, Vec<usize>), RouteError> {
    let n = cost.n;
    if n > MAX_EXACT_NODES {
        return Err(RouteError::TooManyForExact {
            max: MAX_EXACT_NODES - 1,
            targets: n - 1,
        });
    }
    if n < 2 {
        return Ok((0.0, (0..n).collect()));
    }
    let w = |i: usize, j: usize| cost.w(i, j);
    let Some((free_length, free_tour)) = held_karp(n, w, |_, _| true) else {
        return Err(RouteError::NoNodes);
    };
    if !cost.has_bottleneck() {
        return Ok((free_length, free_tour));
    }
    let lambda = cost.lambda_bottleneck;
    let mut best = (cost.value(&free_tour), free_tour);
    let mut thresholds: Vec<f64> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .map(|(i, j)| cost.k(i, j))
        .collect();
    thresholds.sort_by(|a, b| b.total_cmp(a));
    thresholds.dedup();
    for q in thresholds {
        // Scanning q downwards, the tours first met at q have worst link exactly q (higher ones
        // were met before), so they cost at least free_length − λ·q: once that bound reaches
        // the best value, no lower threshold can improve it.
        if lambda > 0.0 && free_length - lambda * q >= best.0 {
            break;
        }
        if let Some((length, tour)) = held_karp(n, w, |i, j| cost.k(i, j) >= q) {
            let value = length - lambda * cost.score(&tour).worst_link_dbm;
            debug_assert!(value <= length - lambda * q + 1e-9);
            if value < best.0 {
                best = (value, tour);
            }
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::MissionGraph;
    use crate::objective::{Objective, is_permutation};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn permutations(items: &mut Vec<usize>, k: usize, visit: &mut impl FnMut(&[usize])) {
        if k == items.len() {
            visit(items);
            return;
        }
        for i in k..items.len() {
            items.swap(k, i);
            permutations(items, k + 1, visit);
            items.swap(k, i);
        }
    }

    fn brute_force(cost: &TourCost) -> f64 {
        let mut rest: Vec<usize> = (1..cost.n).collect();
        let mut best = f64::INFINITY;
        permutations(&mut rest, 0, &mut |p| {
            let mut tour = vec![0];
            tour.extend_from_slice(p);
            best = best.min(cost.value(&tour));
        });
        best
    }

    fn random_graph(n: usize, rng: &mut ChaCha8Rng) -> MissionGraph {
        let mut g = MissionGraph::euclidean(
            (0..n)
                .map(|_| [rng.random_range(0.0..100.0), rng.random_range(0.0..100.0)])
                .collect(),
        );
        for i in 0..n {
            for j in i + 1..n {
                // Few distinct values, so thresholds tie as CKM cells do.
                let k = -60.0 - 5.0 * rng.random_range(0..8) as f64;
                g.link_dbm[i * n + j] = k;
                g.link_dbm[j * n + i] = k;
            }
        }
        g
    }

    #[test]
    fn held_karp_and_thresholds_match_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in 2..=8 {
            for _ in 0..6 {
                let g = random_graph(n, &mut rng);
                for objective in [
                    Objective::Distance,
                    Objective::Bottleneck {
                        lambda_m_per_db: 4.0,
                    },
                    Objective::Bottleneck {
                        lambda_m_per_db: 40.0,
                    },
                    Objective::MeanLink {
                        lambda_m_per_db: 4.0,
                    },
                ] {
                    let cost = TourCost::new(&g, objective);
                    let (value, tour) = solve(&cost).unwrap();
                    assert!(is_permutation(&tour, n) && tour[0] == 0);
                    assert!((value - cost.value(&tour)).abs() < 1e-9);
                    let truth = brute_force(&cost);
                    assert!(
                        (value - truth).abs() < 1e-9,
                        "n {n} {objective:?}: {value} vs {truth}"
                    );
                }
            }
        }
    }

    #[test]
    fn refuses_graphs_past_its_size() {
        let g = MissionGraph::euclidean(vec![[0.0, 0.0]; MAX_EXACT_NODES + 1]);
        assert!(solve(&TourCost::new(&g, Objective::Distance)).is_err());
    }
}
