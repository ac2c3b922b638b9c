//! Features the GAT sees.
//!
//! Normalisation (scale- and offset-free, so one network serves any map, cell size or TSPLIB
//! instance):
//! - positions: x̃ = (x − min x)/s, ỹ = (y − min y)/s, s = the larger side of the nodes'
//!   bounding box (m);
//! - distances: d̃_ij = d_ij / s;
//! - links: k̃ = (k − k̄)/20 dB, k̄ the mean link over the instance's edges (shifting every k by
//!   a constant shifts the objective by a constant, so only differences matter); graphs
//!   without a CKM get k̃ = 0;
//! - trade-off: λ̃ = λ·20 dB / s for the bottleneck objective, 0 for distance only. The
//!   normalised objective is then d̃-length − λ̃·min k̃, the real one divided by s plus a constant.

use ckmfly_route::graph::{MissionGraph, bounding_side};
use ckmfly_route::instances::POOL_NODES;
use ckmfly_route::objective::Objective;

use crate::model::{EDGE_FEATURES, FeatureBatch, NODE_FEATURES};

/// dB per unit of k̃.
pub const LINK_SCALE_DB: f64 = 20.0;

/// λ̃ of `objective` on a graph whose nodes span `side_m`.
pub fn normalised_lambda(objective: Objective, side_m: f64) -> f64 {
    match objective {
        Objective::Distance => 0.0,
        Objective::Bottleneck { lambda_m_per_db } | Objective::MeanLink { lambda_m_per_db } => {
            lambda_m_per_db * LINK_SCALE_DB / side_m
        }
    }
}

/// Larger side of the nodes' bounding box (m), at least 1e-9.
pub fn node_side_m(graph: &MissionGraph) -> f64 {
    bounding_side(&graph.points_m).max(1e-9)
}

/// Appends the features of `graph` under `objective` to `batch` (which must hold graphs of the
/// same size).
pub fn push_features(batch: &mut FeatureBatch, graph: &MissionGraph, objective: Objective) {
    let n = graph.len();
    let side = node_side_m(graph);
    let (min_x, min_y) = graph
        .points_m
        .iter()
        .fold((f64::INFINITY, f64::INFINITY), |(x, y), p| {
            (x.min(p[0]), y.min(p[1]))
        });
    let pairs = (n * (n - 1) / 2).max(1) as f64;
    let mean_link = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .map(|(i, j)| graph.link(i, j))
        .sum::<f64>()
        / pairs;
    let k = |v: f64| ((v - mean_link) / LINK_SCALE_DB) as f32;
    for (p, rss) in graph.points_m.iter().zip(&graph.node_rss_dbm) {
        batch.node_features.extend([
            ((p[0] - min_x) / side) as f32,
            ((p[1] - min_y) / side) as f32,
            k(*rss),
        ]);
    }
    for i in 0..n {
        for j in 0..n {
            batch
                .edge_features
                .extend([(graph.dist(i, j) / side) as f32, k(graph.link(i, j))]);
        }
    }
    batch.lambda.push(normalised_lambda(objective, side) as f32);
    batch.batch += 1;
    batch.nodes = n;
}

/// Features of `graphs` (all of one size) under `objectives`.
pub fn feature_batch(graphs: &[MissionGraph], objectives: &[Objective]) -> FeatureBatch {
    let mut batch = FeatureBatch {
        batch: 0,
        nodes: graphs.first().map_or(0, MissionGraph::len),
        node_features: Vec::with_capacity(graphs.len() * POOL_NODES * NODE_FEATURES),
        edge_features: Vec::with_capacity(graphs.len() * POOL_NODES * POOL_NODES * EDGE_FEATURES),
        lambda: Vec::with_capacity(graphs.len()),
    };
    for (g, o) in graphs.iter().zip(objectives) {
        push_features(&mut batch, g, *o);
    }
    batch
}
