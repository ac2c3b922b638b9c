use ckmfly_gat::features::*;
use ckmfly_route::graph::MissionGraph;
use ckmfly_route::objective::Objective;

#[test]
fn normalised_features_scale_out() {
    // The same graph at 1 m and at 100 m gives the same features.
    let small = MissionGraph::euclidean(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 0.5]]);
    let mut big = MissionGraph::euclidean(vec![[0.0, 0.0], [100.0, 0.0], [100.0, 50.0]]);
    for v in big.link_dbm.iter_mut().chain(&mut big.node_rss_dbm) {
        *v -= 70.0;
    }
    let o = |g: &MissionGraph| Objective::Bottleneck {
        lambda_m_per_db: node_side_m(g),
    };
    let a = feature_batch(std::slice::from_ref(&small), &[o(&small)]);
    let b = feature_batch(std::slice::from_ref(&big), &[o(&big)]);
    for (x, y) in a.edge_features.iter().zip(&b.edge_features) {
        assert!((x - y).abs() < 1e-6);
    }
    assert_eq!(a.node_features, b.node_features);
    assert!((a.lambda[0] - 20.0).abs() < 1e-6 && (b.lambda[0] - 20.0).abs() < 1e-6);
}
