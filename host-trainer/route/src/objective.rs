//! What a tour costs. A tour is a cyclic order of all nodes of a [`MissionGraph`]; missions
//! rotate it to start at the depot (node 0). With L the flown length (m), k_e the worst RSS of
//! edge e (dBm), E the number of edges (= nodes) and λ in m/dB:
//!
//! - `Distance`: L.
//! - `Bottleneck`: L − λ·min_e k_e, the paper's problem P0 at routing level (q_m = the worst link
//!   of the tour).
//! - `MeanLink`: L − λ·(1/E)·Σ_e k_e, the additive per-edge variant (an ordinary TSP on the
//!   weights d_e − (λ/E)·k_e).
//!
//! Every solver minimises [`TourCost`], which holds all three as additive weights plus a
//! bottleneck weight.

use serde::{Deserialize, Serialize};

use crate::graph::MissionGraph;

/// The routing objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Objective {
    /// Tour length (m).
    Distance,
    /// Tour length − λ·(worst link of the tour) (λ in m/dB).
    Bottleneck {
        /// Metres of flight one dB of worst-link RSS is worth.
        lambda_m_per_db: f64,
    },
    /// Tour length − λ·(mean over edges of each edge's worst link) (λ in m/dB).
    MeanLink {
        /// Metres of flight one dB of mean edge RSS is worth.
        lambda_m_per_db: f64,
    },
}

/// The objectives by name, as a mission file or the command line gives them (λ apart).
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
pub enum ObjectiveKind {
    /// P0: tour length − λ·(worst link of the tour).
    Bottleneck,
    /// Tour length − λ·(mean over edges of each edge's worst link).
    MeanLink,
    /// Tour length alone.
    Distance,
}

impl Objective {
    /// The objective `kind` with λ = `lambda_m_per_db` (m/dB; ignored by `Distance`).
    pub fn of(kind: ObjectiveKind, lambda_m_per_db: f64) -> Objective {
        match kind {
            ObjectiveKind::Bottleneck => Objective::Bottleneck { lambda_m_per_db },
            ObjectiveKind::MeanLink => Objective::MeanLink { lambda_m_per_db },
            ObjectiveKind::Distance => Objective::Distance,
        }
    }

    /// The default communication-aware objective: P0 with λ = 10 m/dB.
    pub const DEFAULT: Objective = Objective::Bottleneck {
        lambda_m_per_db: 10.0,
    };

    /// Short name for tables ("distance", "P0 λ=10", "mean-link λ=10").
    pub fn label(&self) -> String {
        match self {
            Objective::Distance => "distance".into(),
            Objective::Bottleneck { lambda_m_per_db } => format!("P0 λ={lambda_m_per_db} m/dB"),
            Objective::MeanLink { lambda_m_per_db } => {
                format!("mean-link λ={lambda_m_per_db} m/dB")
            }
        }
    }

    /// λ of the bottleneck term (0 for the others).
    pub fn bottleneck_lambda(&self) -> f64 {
        match self {
            Objective::Bottleneck { lambda_m_per_db } => *lambda_m_per_db,
            _ => 0.0,
        }
    }
}

/// Length, worst link and objective value of one tour.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TourScore {
    /// Flown length (m).
    pub length_m: f64,
    /// Worst RSS over the tour's edges (dBm).
    pub worst_link_dbm: f64,
    /// Mean over edges of each edge's worst RSS (dBm).
    pub mean_link_dbm: f64,
    /// The objective's value (m).
    pub value: f64,
}

/// An objective compiled onto one graph: cost(tour) = Σ_e w_e − λ_b·min_e k_e.
#[derive(Debug, Clone)]
pub struct TourCost {
    /// Nodes.
    pub n: usize,
    /// Additive edge weights w_ij (m), row-major.
    pub weight: Vec<f64>,
    /// Edge worst links k_ij (dBm), row-major.
    pub link: Vec<f64>,
    /// Bottleneck weight λ_b (m/dB); 0 makes the cost additive.
    pub lambda_bottleneck: f64,
    objective: Objective,
    dist: Vec<f64>,
}

impl TourCost {
    /// `objective` over `graph`.
    pub fn new(graph: &MissionGraph, objective: Objective) -> Self {
        let n = graph.len();
        let per_edge = match objective {
            Objective::MeanLink { lambda_m_per_db } => lambda_m_per_db / n.max(1) as f64,
            _ => 0.0,
        };
        let weight = graph
            .dist_m
            .iter()
            .zip(&graph.link_dbm)
            .map(|(d, k)| d - per_edge * k)
            .collect();
        TourCost {
            n,
            weight,
            link: graph.link_dbm.clone(),
            lambda_bottleneck: objective.bottleneck_lambda(),
            objective,
            dist: graph.dist_m.clone(),
        }
    }

    /// The objective this cost was compiled from.
    pub fn objective(&self) -> Objective {
        self.objective
    }

    /// w_ij.
    pub fn w(&self, i: usize, j: usize) -> f64 {
        self.weight[i * self.n + j]
    }

    /// k_ij.
    pub fn k(&self, i: usize, j: usize) -> f64 {
        self.link[i * self.n + j]
    }

    /// d_ij (m).
    pub fn d(&self, i: usize, j: usize) -> f64 {
        self.dist[i * self.n + j]
    }

    /// Whether the bottleneck term is active.
    pub fn has_bottleneck(&self) -> bool {
        self.lambda_bottleneck != 0.0
    }

    /// The objective's value of the cyclic `tour` (m).
    pub fn value(&self, tour: &[usize]) -> f64 {
        self.score(tour).value
    }

    /// Length, worst link and value of the cyclic `tour`.
    pub fn score(&self, tour: &[usize]) -> TourScore {
        let edges = || (0..tour.len()).map(|i| (tour[i], tour[(i + 1) % tour.len()]));
        let length_m: f64 = edges().map(|(a, b)| self.d(a, b)).sum();
        let additive: f64 = edges().map(|(a, b)| self.w(a, b)).sum();
        let worst = edges()
            .map(|(a, b)| self.k(a, b))
            .fold(f64::INFINITY, f64::min);
        let worst_link_dbm = if tour.len() < 2 { f64::NAN } else { worst };
        let mean_link_dbm =
            edges().map(|(a, b)| self.k(a, b)).sum::<f64>() / tour.len().max(1) as f64;
        let value = if self.has_bottleneck() && tour.len() >= 2 {
            additive - self.lambda_bottleneck * worst
        } else {
            additive
        };
        TourScore {
            length_m,
            worst_link_dbm,
            mean_link_dbm,
            value,
        }
    }
}

/// `tour` rotated so that `start` comes first (unchanged if `start` is absent).
pub fn rotate_to(tour: &[usize], start: usize) -> Vec<usize> {
    match tour.iter().position(|&v| v == start) {
        Some(k) => tour[k..].iter().chain(&tour[..k]).copied().collect(),
        None => tour.to_vec(),
    }
}

/// Whether `tour` visits each of 0..n exactly once.
pub fn is_permutation(tour: &[usize], n: usize) -> bool {
    let mut seen = vec![false; n];
    tour.len() == n
        && tour
            .iter()
            .all(|&v| v < n && !std::mem::replace(&mut seen[v], true))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_with_links() -> MissionGraph {
        // Unit square 0-1-2-3 (10 m sides), diagonals 14.14 m; the edge 1–2 has a weak link.
        let mut g =
            MissionGraph::euclidean(vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]);
        g.link_dbm = vec![-60.0; 16];
        g.link_dbm[4 + 2] = -90.0;
        g.link_dbm[2 * 4 + 1] = -90.0;
        g
    }

    #[test]
    fn each_objective_by_hand() {
        let g = square_with_links();
        let tour = [0, 1, 2, 3];
        let d = TourCost::new(&g, Objective::Distance).score(&tour);
        assert!((d.length_m - 40.0).abs() < 1e-9 && (d.value - 40.0).abs() < 1e-9);
        assert_eq!(d.worst_link_dbm, -90.0);
        assert!((d.mean_link_dbm - (-67.5)).abs() < 1e-9);
        let b = TourCost::new(
            &g,
            Objective::Bottleneck {
                lambda_m_per_db: 2.0,
            },
        )
        .score(&tour);
        assert!((b.value - (40.0 + 180.0)).abs() < 1e-9);
        let m = TourCost::new(
            &g,
            Objective::MeanLink {
                lambda_m_per_db: 2.0,
            },
        )
        .score(&tour);
        assert!((m.value - (40.0 + 2.0 * 67.5)).abs() < 1e-9, "{}", m.value);
    }

    #[test]
    fn rotation_and_permutation_checks() {
        assert_eq!(rotate_to(&[3, 1, 0, 2], 0), vec![0, 2, 3, 1]);
        assert!(is_permutation(&[2, 0, 1], 3));
        assert!(!is_permutation(&[2, 2, 1], 3));
        assert!(!is_permutation(&[0, 1], 3));
    }
}
