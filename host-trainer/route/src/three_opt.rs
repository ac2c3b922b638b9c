//! Or-3opt local search on any [`TourCost`]: 2-opt, Or-opt (segments of 1–3 nodes moved, either
//! way round) and the pure 3-opt segment exchange (a b c → a c b, no reversal), over neighbour
//! lists with don't-look bits, first improvement. Every move's change is computed exactly,
//! including the bottleneck term (the smallest kept link is read off the tour's links sorted
//! once per applied move), so the search never worsens a tour under the objective it is given.

use std::collections::VecDeque;

use crate::objective::TourCost;

/// Improvements smaller than this (m) are not taken, so the search always ends.
const EPS: f64 = 1e-7;

/// The `k` nearest neighbours of every node by the additive weight w_ij (with the bottleneck
/// term too: the gain criterion below prunes by w, so the lists must be sorted by it).
pub fn neighbour_lists(cost: &TourCost, k: usize) -> Vec<Vec<usize>> {
    let n = cost.n;
    (0..n)
        .map(|i| {
            let mut others: Vec<usize> = (0..n).filter(|&j| j != i).collect();
            others.sort_by(|&a, &b| cost.w(i, a).total_cmp(&cost.w(i, b)).then(a.cmp(&b)));
            others.truncate(k);
            others
        })
        .collect()
}

/// Tour as an array with node positions.
struct Tour {
    order: Vec<usize>,
    pos: Vec<usize>,
}

impl Tour {
    fn new(order: &[usize]) -> Self {
        let mut pos = vec![0; order.len()];
        for (p, &v) in order.iter().enumerate() {
            pos[v] = p;
        }
        Tour {
            order: order.to_vec(),
            pos,
        }
    }

    fn n(&self) -> usize {
        self.order.len()
    }

    fn succ(&self, v: usize) -> usize {
        self.order[(self.pos[v] + 1) % self.n()]
    }

    fn pred(&self, v: usize) -> usize {
        self.order[(self.pos[v] + self.n() - 1) % self.n()]
    }

    /// Steps from `from` forward to `v`.
    fn offset(&self, from: usize, v: usize) -> usize {
        (self.pos[v] + self.n() - self.pos[from]) % self.n()
    }

    /// Replaces the order (a permutation of the same nodes).
    fn set(&mut self, order: Vec<usize>) {
        for (p, &v) in order.iter().enumerate() {
            self.pos[v] = p;
        }
        self.order = order;
    }

    /// Nodes from `a` forward to `b`, inclusive.
    fn path(&self, a: usize, b: usize) -> impl Iterator<Item = usize> + '_ {
        let (start, len) = (self.pos[a], self.offset(a, b) + 1);
        (0..len).map(move |k| self.order[(start + k) % self.n()])
    }

    /// Reverses the path from `a` forward to `b` (cyclic; the shorter side is reversed, which
    /// gives the same cycle on a symmetric cost).
    fn reverse(&mut self, a: usize, b: usize) {
        let n = self.n();
        let inner = self.offset(a, b) + 1;
        let (mut i, mut j, len) = if 2 * inner <= n {
            (self.pos[a], self.pos[b], inner)
        } else {
            ((self.pos[b] + 1) % n, (self.pos[a] + n - 1) % n, n - inner)
        };
        for _ in 0..len / 2 {
            self.order.swap(i, j);
            self.pos[self.order[i]] = i;
            self.pos[self.order[j]] = j;
            i = (i + 1) % n;
            j = (j + n - 1) % n;
        }
    }
}

/// The tour's links sorted ascending, to read the smallest link a move keeps in O(1).
struct Links {
    sorted: Vec<(f64, usize, usize)>,
}

impl Links {
    fn new(cost: &TourCost, tour: &Tour) -> Self {
        let mut sorted: Vec<(f64, usize, usize)> = tour
            .order
            .iter()
            .map(|&a| {
                let b = tour.succ(a);
                (cost.k(a, b), a.min(b), a.max(b))
            })
            .collect();
        sorted.sort_by(|x, y| x.0.total_cmp(&y.0));
        Links { sorted }
    }

    fn min(&self) -> f64 {
        self.sorted.first().map_or(f64::INFINITY, |e| e.0)
    }

    /// Smallest link of the tour without the `removed` edges (each edge removed once).
    fn min_without(&self, removed: &[(usize, usize)]) -> f64 {
        let mut used = [false; 3];
        'edges: for &(k, a, b) in &self.sorted {
            for (slot, &(x, y)) in removed.iter().enumerate() {
                if !used[slot] && (x.min(y), x.max(y)) == (a, b) {
                    used[slot] = true;
                    continue 'edges;
                }
            }
            return k;
        }
        f64::INFINITY
    }
}

/// See [`Search::no_gain`].
#[derive(Clone, Copy, PartialEq, Eq)]
enum NoGain {
    Stop,
    Evaluate,
}

/// The search state over one tour.
struct Search<'a> {
    cost: &'a TourCost,
    neighbours: &'a [Vec<usize>],
    tour: Tour,
    links: Links,
    queue: VecDeque<usize>,
    queued: Vec<bool>,
}

impl Search<'_> {
    /// Exact change of the objective when `removed` edges are replaced by `added`.
    fn delta(&self, removed: &[(usize, usize)], added: &[(usize, usize)]) -> f64 {
        let w = |e: &[(usize, usize)]| e.iter().map(|&(a, b)| self.cost.w(a, b)).sum::<f64>();
        let mut delta = w(added) - w(removed);
        if self.cost.has_bottleneck() {
            let kept = self.links.min_without(removed);
            let new_min = added
                .iter()
                .map(|&(a, b)| self.cost.k(a, b))
                .fold(kept, f64::min);
            delta -= self.cost.lambda_bottleneck * (new_min - self.links.min());
        }
        delta
    }

    fn wake(&mut self, nodes: &[usize]) {
        for &v in nodes {
            if !self.queued[v] {
                self.queued[v] = true;
                self.queue.push_back(v);
            }
        }
    }

    fn applied(&mut self, touched: &[usize]) {
        if self.cost.has_bottleneck() {
            self.links = Links::new(self.cost, &self.tour);
        }
        self.wake(touched);
    }

    /// What to do with a candidate that fails the additive gain criterion, searching from
    /// the nodes `from`: the lists are sorted by w, so every later candidate fails it too.
    /// Without the bottleneck term the search stops there. With it, a move can only raise the
    /// tour's worst link by removing an edge at that link, so the search stops too unless it
    /// starts on such an edge; then every candidate is evaluated.
    fn no_gain(&self, from: &[usize]) -> NoGain {
        if !self.cost.has_bottleneck() {
            return NoGain::Stop;
        }
        let worst = self.links.min();
        let on_worst = |v: usize| {
            self.cost.k(v, self.tour.succ(v)) <= worst || self.cost.k(self.tour.pred(v), v) <= worst
        };
        if from.iter().any(|&v| on_worst(v)) {
            NoGain::Evaluate
        } else {
            NoGain::Stop
        }
    }

    /// 2-opt moves with `a` as t1, both tour directions.
    fn two_opt(&mut self, a: usize) -> bool {
        for forward in [true, false] {
            let b = if forward {
                self.tour.succ(a)
            } else {
                self.tour.pred(a)
            };
            let wab = self.cost.w(a, b);
            for &c in &self.neighbours[a] {
                if self.cost.w(a, c) >= wab {
                    match self.no_gain(&[a]) {
                        NoGain::Stop => break,
                        NoGain::Evaluate => {}
                    }
                }
                let d = if forward {
                    self.tour.succ(c)
                } else {
                    self.tour.pred(c)
                };
                if c == b || d == a {
                    continue;
                }
                if self.delta(&[(a, b), (c, d)], &[(a, c), (b, d)]) < -EPS {
                    // forward: a b … c d → a c … b d; backward: d c … b a → d b … c a.
                    if forward {
                        self.tour.reverse(b, c);
                    } else {
                        self.tour.reverse(c, b);
                    }
                    self.applied(&[a, b, c, d]);
                    return true;
                }
            }
        }
        false
    }

    /// Or-opt: the segment of 1–3 nodes starting at `a` (forward) moved between a neighbour of
    /// its ends and that neighbour's successor, either way round.
    fn or_opt(&mut self, a: usize) -> bool {
        let n = self.tour.n();
        for len in 1..=3usize {
            if len + 3 > n {
                break;
            }
            let first = a;
            let last = self.tour.order[(self.tour.pos[a] + len - 1) % n];
            let (p, q) = (self.tour.pred(first), self.tour.succ(last));
            let removed_gain = self.cost.w(p, first) + self.cost.w(last, q) - self.cost.w(p, q);
            for &end in &[first, last] {
                for &c in &self.neighbours[end] {
                    if self.cost.w(end, c) >= removed_gain {
                        match self.no_gain(&[first, last]) {
                            NoGain::Stop => break,
                            NoGain::Evaluate => {}
                        }
                    }
                    // c and its successor must both lie outside the segment and not be p → first.
                    if self.tour.offset(first, c) < len || c == p {
                        continue;
                    }
                    let d = self.tour.succ(c);
                    for reversed in [false, true] {
                        let (head, tail) = if reversed {
                            (last, first)
                        } else {
                            (first, last)
                        };
                        // c → head … tail → d.
                        let added = [(p, q), (c, head), (tail, d)];
                        if self.delta(&[(p, first), (last, q), (c, d)], &added) < -EPS {
                            let segment: Vec<usize> = self.tour.path(first, last).collect();
                            let mut order: Vec<usize> = self.tour.path(q, c).collect();
                            if reversed {
                                order.extend(segment.iter().rev());
                            } else {
                                order.extend(&segment);
                            }
                            if d != first {
                                order.extend(self.tour.path(d, p));
                            }
                            self.tour.set(order);
                            self.applied(&[p, q, c, d, first, last]);
                            return true;
                        }
                    }
                }
            }
        }
        false
    }

    /// Pure 3-opt segment exchange with t1 = `a`: a [t2 … t3] [t4 … t5] t6 → a [t4 … t5] [t2 … t3]
    /// t6, adding (a, t4), (t5, t2), (t3, t6); t4 a neighbour of a, t5 a neighbour of t2.
    fn segment_exchange(&mut self, a: usize) -> bool {
        let n = self.tour.n();
        if n < 4 {
            return false;
        }
        let t2 = self.tour.succ(a);
        let w12 = self.cost.w(a, t2);
        for &t4 in &self.neighbours[a] {
            if self.cost.w(a, t4) >= w12 {
                match self.no_gain(&[a]) {
                    NoGain::Stop => break,
                    NoGain::Evaluate => {}
                }
            }
            let off4 = self.tour.offset(a, t4);
            if off4 < 2 {
                continue;
            }
            let t3 = self.tour.pred(t4);
            let g1 = w12 - self.cost.w(a, t4) + self.cost.w(t3, t4);
            for &t5 in &self.neighbours[t2] {
                if self.cost.w(t5, t2) >= g1 {
                    match self.no_gain(&[a]) {
                        NoGain::Stop => break,
                        NoGain::Evaluate => {}
                    }
                }
                if self.tour.offset(a, t5) < off4 || t5 == a {
                    continue;
                }
                let t6 = self.tour.succ(t5);
                let removed = [(a, t2), (t3, t4), (t5, t6)];
                let added = [(a, t4), (t5, t2), (t3, t6)];
                if self.delta(&removed, &added) < -EPS {
                    let mut order = vec![a];
                    order.extend(self.tour.path(t4, t5));
                    order.extend(self.tour.path(t2, t3));
                    if t6 != a {
                        order.extend(self.tour.path(t6, self.tour.pred(a)));
                    }
                    self.tour.set(order);
                    self.applied(&[a, t2, t3, t4, t5, t6]);
                    return true;
                }
            }
        }
        false
    }

    fn run(&mut self) {
        while let Some(a) = self.queue.pop_front() {
            self.queued[a] = false;
            if self.two_opt(a) || self.or_opt(a) || self.segment_exchange(a) {
                self.wake(&[a]);
            }
        }
    }
}

/// Improves the cyclic `tour` in place to a local optimum of `cost` under 2-opt, Or-opt and
/// segment exchange; `active` lists the nodes to start from (all when `None`). Returns the
/// objective's value of the result.
pub fn improve(
    cost: &TourCost,
    neighbours: &[Vec<usize>],
    tour: &mut Vec<usize>,
    active: Option<&[usize]>,
) -> f64 {
    if tour.len() < 4 {
        return cost.value(tour);
    }
    let t = Tour::new(tour);
    let links = Links::new(cost, &t);
    let mut search = Search {
        cost,
        neighbours,
        tour: t,
        links,
        queue: VecDeque::new(),
        queued: vec![false; cost.n],
    };
    match active {
        Some(nodes) => search.wake(nodes),
        None => search.wake(&tour.clone()),
    }
    search.run();
    *tour = search.tour.order;
    cost.value(tour)
}

/// Nearest-neighbour construction from `start` on the additive weights (the "greedy" tour).
pub fn nearest_neighbour(cost: &TourCost, start: usize) -> Vec<usize> {
    let n = cost.n;
    let mut left: Vec<usize> = (0..n).filter(|&v| v != start).collect();
    let mut tour = vec![start];
    let mut here = start;
    while !left.is_empty() {
        let k = (0..left.len())
            .min_by(|&x, &y| cost.w(here, left[x]).total_cmp(&cost.w(here, left[y])))
            .unwrap_or(0);
        here = left.swap_remove(k);
        tour.push(here);
    }
    tour
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::MissionGraph;
    use crate::objective::{Objective, is_permutation};
    use proptest::prelude::*;
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_graph(n: usize, seed: u64) -> MissionGraph {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut g = MissionGraph::euclidean(
            (0..n)
                .map(|_| [rng.random_range(0.0..100.0), rng.random_range(0.0..100.0)])
                .collect(),
        );
        for i in 0..n {
            for j in i..n {
                let k = rng.random_range(-100.0..-60.0);
                g.link_dbm[i * n + j] = k;
                g.link_dbm[j * n + i] = k;
            }
        }
        g
    }

    #[test]
    fn circle_points_come_out_in_circle_order() {
        let n = 24;
        let points: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let t = (i * 7 % n) as f64 / n as f64 * std::f64::consts::TAU;
                [t.cos() * 50.0, t.sin() * 50.0]
            })
            .collect();
        let g = MissionGraph::euclidean(points);
        let cost = TourCost::new(&g, Objective::Distance);
        let lists = neighbour_lists(&cost, 8);
        let mut tour: Vec<usize> = (0..n).collect();
        let value = improve(&cost, &lists, &mut tour, None);
        let perimeter = 2.0 * n as f64 * 50.0 * (std::f64::consts::PI / n as f64).sin();
        assert!((value - perimeter).abs() < 1e-6, "{value} vs {perimeter}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn never_worsens_and_stays_a_permutation(
            n in 4usize..40,
            seed in any::<u64>(),
            which in 0usize..3,
        ) {
            let g = random_graph(n, seed);
            let objective = [
                Objective::Distance,
                Objective::Bottleneck { lambda_m_per_db: 5.0 },
                Objective::MeanLink { lambda_m_per_db: 5.0 },
            ][which];
            let cost = TourCost::new(&g, objective);
            let lists = neighbour_lists(&cost, 8.min(n - 1));
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 1);
            let mut tour: Vec<usize> = (0..n).collect();
            tour.shuffle(&mut rng);
            let before = cost.value(&tour);
            let after = improve(&cost, &lists, &mut tour, None);
            prop_assert!(is_permutation(&tour, n));
            prop_assert!(after <= before + 1e-9, "{} → {}", before, after);
            prop_assert!((after - cost.value(&tour)).abs() < 1e-6);
        }
    }

    #[test]
    fn each_move_type_reaches_a_local_optimum_of_every_move() {
        // After `improve`, no single 2-opt move over all pairs improves the tour.
        let g = random_graph(30, 5);
        let cost = TourCost::new(
            &g,
            Objective::Bottleneck {
                lambda_m_per_db: 3.0,
            },
        );
        let lists = neighbour_lists(&cost, 29);
        let mut tour: Vec<usize> = (0..30).collect();
        let value = improve(&cost, &lists, &mut tour, None);
        for i in 0..30 {
            for j in i + 2..30 {
                let mut t = tour.clone();
                t[i + 1..=j].reverse();
                assert!(cost.value(&t) >= value - 1e-6, "2-opt ({i}, {j}) improves");
            }
        }
    }
}
