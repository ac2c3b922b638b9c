//! Splitting targets between UAVs: K-means over target positions, one cluster per UAV, the
//! centroids seeded at the UAVs' start positions, so cluster k is flown by UAV k from its own
//! depot. No random initialisation is involved, so the result is a function of the inputs alone.
//!
//! Hand-written rather than linfa-clustering: the balanced variant needs its own assignment step
//! (a min-cost flow with cluster capacities, which linfa does not offer), the plain variant then
//! is the same Lloyd loop with the nearest-centroid step, and both run on a few hundred 2-D
//! points, where ndarray and linfa's dependency tree would cost more build time than the loop.

/// Lloyd rounds at most.
const MAX_ROUNDS: usize = 100;

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn nearest_assignment(targets_m: &[[f64; 2]], centres: &[[f64; 2]]) -> Vec<usize> {
    targets_m
        .iter()
        .map(|t| {
            (0..centres.len())
                .min_by(|&a, &b| dist2(*t, centres[a]).total_cmp(&dist2(*t, centres[b])))
                .unwrap_or(0)
        })
        .collect()
}

fn lloyd(
    targets_m: &[[f64; 2]],
    starts_m: &[[f64; 2]],
    assign: impl Fn(&[[f64; 2]]) -> Vec<usize>,
) -> Vec<usize> {
    if starts_m.is_empty() {
        return vec![0; targets_m.len()];
    }
    let mut centres = starts_m.to_vec();
    let mut assignment = vec![usize::MAX; targets_m.len()];
    for _ in 0..MAX_ROUNDS {
        let next = assign(&centres);
        if next == assignment {
            break;
        }
        assignment = next;
        for (k, centre) in centres.iter_mut().enumerate() {
            let (mut sum, mut n) = ([0.0, 0.0], 0usize);
            for (t, _) in targets_m.iter().zip(&assignment).filter(|(_, a)| **a == k) {
                sum = [sum[0] + t[0], sum[1] + t[1]];
                n += 1;
            }
            // An empty cluster keeps its centre (its UAV then stays home).
            if n > 0 {
                *centre = [sum[0] / n as f64, sum[1] / n as f64];
            }
        }
    }
    assignment
}

/// Cluster index of every target (m): plain K-means, nearest centroid.
pub fn cluster(targets_m: &[[f64; 2]], starts_m: &[[f64; 2]]) -> Vec<usize> {
    lloyd(targets_m, starts_m, |centres| {
        nearest_assignment(targets_m, centres)
    })
}

/// Cluster index of every target (m) with cluster sizes within ±1 (⌊N/K⌋ or ⌈N/K⌉): each
/// assignment step is the minimum total squared distance under those sizes.
pub fn cluster_balanced(targets_m: &[[f64; 2]], starts_m: &[[f64; 2]]) -> Vec<usize> {
    lloyd(targets_m, starts_m, |centres| {
        balanced_assignment(targets_m, centres)
    })
}

/// Min-cost flow: source → target (1) → cluster (cost d²) → sink, each cluster taking ⌊N/K⌋
/// and N mod K of them one more through a shared "extra" node.
fn balanced_assignment(targets_m: &[[f64; 2]], centres: &[[f64; 2]]) -> Vec<usize> {
    let (n, k) = (targets_m.len(), centres.len());
    let (base, extra) = (n / k, n % k);
    // Nodes: 0 source, 1..=n targets, n+1..=n+k clusters, n+k+1 extra, n+k+2 sink.
    let (source, extra_node, sink) = (0, n + k + 1, n + k + 2);
    let mut flow = Flow::new(n + k + 3);
    for (i, t) in targets_m.iter().enumerate() {
        flow.edge(source, 1 + i, 1, 0.0);
        for (c, centre) in centres.iter().enumerate() {
            flow.edge(1 + i, n + 1 + c, 1, dist2(*t, *centre));
        }
    }
    for c in 0..k {
        flow.edge(n + 1 + c, sink, base as i64, 0.0);
        flow.edge(n + 1 + c, extra_node, 1, 0.0);
    }
    flow.edge(extra_node, sink, extra as i64, 0.0);
    flow.run(source, sink);
    (0..n)
        .map(|i| {
            flow.out[1 + i]
                .iter()
                .map(|&e| &flow.edges[e])
                .find(|e| e.to > n && e.to <= n + k && e.cap == 0)
                .map_or(0, |e| e.to - n - 1)
        })
        .collect()
}

struct FlowEdge {
    to: usize,
    cap: i64,
    cost: f64,
}

/// Successive shortest paths (Bellman-Ford, so negative residual costs are fine).
struct Flow {
    edges: Vec<FlowEdge>,
    out: Vec<Vec<usize>>,
}

impl Flow {
    fn new(nodes: usize) -> Self {
        Flow {
            edges: Vec::new(),
            out: vec![Vec::new(); nodes],
        }
    }

    fn edge(&mut self, from: usize, to: usize, cap: i64, cost: f64) {
        self.out[from].push(self.edges.len());
        self.edges.push(FlowEdge { to, cap, cost });
        self.out[to].push(self.edges.len());
        self.edges.push(FlowEdge {
            to: from,
            cap: 0,
            cost: -cost,
        });
    }

    fn run(&mut self, source: usize, sink: usize) {
        let nodes = self.out.len();
        loop {
            let mut dist = vec![f64::INFINITY; nodes];
            let mut via = vec![usize::MAX; nodes];
            dist[source] = 0.0;
            for _ in 0..nodes {
                let mut changed = false;
                for v in 0..nodes {
                    if !dist[v].is_finite() {
                        continue;
                    }
                    for &e in &self.out[v] {
                        let edge = &self.edges[e];
                        if edge.cap > 0 && dist[v] + edge.cost < dist[edge.to] - 1e-12 {
                            dist[edge.to] = dist[v] + edge.cost;
                            via[edge.to] = e;
                            changed = true;
                        }
                    }
                }
                if !changed {
                    break;
                }
            }
            if !dist[sink].is_finite() {
                return;
            }
            let mut v = sink;
            while v != source {
                let e = via[v];
                self.edges[e].cap -= 1;
                self.edges[e ^ 1].cap += 1;
                v = self.edges[e ^ 1].to;
            }
        }
    }
}

/// Members of cluster `k`, in input order.
pub fn members(targets_m: &[[f64; 2]], assignment: &[usize], k: usize) -> Vec<[f64; 2]> {
    targets_m
        .iter()
        .zip(assignment)
        .filter(|(_, a)| **a == k)
        .map(|(t, _)| *t)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn two_obvious_groups() {
        let targets = [
            [0.0, 0.0],
            [1.0, 1.0],
            [0.5, 0.0],
            [100.0, 100.0],
            [101.0, 99.0],
        ];
        let a = cluster(&targets, &[[90.0, 90.0], [10.0, 10.0]]);
        assert_eq!(a, vec![1, 1, 1, 0, 0]);
    }

    fn random_targets(n: usize, seed: u64) -> Vec<[f64; 2]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Lopsided: most targets near the first depot.
        (0..n)
            .map(|i| {
                let spread = if i % 4 == 0 { 500.0 } else { 150.0 };
                [rng.random_range(0.0..spread), rng.random_range(0.0..spread)]
            })
            .collect()
    }

    #[test]
    fn deterministic_and_cluster_k_belongs_to_start_k() {
        let targets = random_targets(40, 1);
        let starts = [[0.0, 0.0], [500.0, 500.0], [0.0, 500.0]];
        let a = cluster(&targets, &starts);
        assert_eq!(a, cluster(&targets, &starts));
        let b = cluster_balanced(&targets, &starts);
        assert_eq!(b, cluster_balanced(&targets, &starts));
        // The target nearest each start lands in that start's cluster.
        for (k, s) in starts.iter().enumerate() {
            let nearest = (0..targets.len())
                .min_by(|&x, &y| dist2(targets[x], *s).total_cmp(&dist2(targets[y], *s)))
                .unwrap();
            assert_eq!(a[nearest], k);
        }
    }

    #[test]
    fn balanced_sizes_differ_by_at_most_one() {
        for (n, k, seed) in [(40, 3, 1), (13, 2, 2), (25, 4, 3), (7, 3, 4), (2, 3, 5)] {
            let targets = random_targets(n, seed);
            let starts: Vec<[f64; 2]> = (0..k).map(|i| [100.0 * i as f64, 0.0]).collect();
            let plain = cluster(&targets, &starts);
            let balanced = cluster_balanced(&targets, &starts);
            let sizes = |a: &[usize]| {
                (0..k)
                    .map(|c| a.iter().filter(|x| **x == c).count())
                    .collect::<Vec<_>>()
            };
            let s = sizes(&balanced);
            assert_eq!(s.iter().sum::<usize>(), n);
            assert!(
                s.iter().max().unwrap() - s.iter().min().unwrap() <= 1,
                "{s:?}"
            );
            if n == 40 {
                let p = sizes(&plain);
                assert!(
                    p.iter().max().unwrap() - p.iter().min().unwrap() > 1,
                    "plain {p:?} is already balanced"
                );
            }
        }
    }
}
