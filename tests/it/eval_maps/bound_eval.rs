use ckmfly_eval_maps::bound_eval::*;

#[test]
fn pearson_by_hand() {
    let pairs = [(1.0, 2.0), (2.0, 4.0), (3.0, 6.0)];
    assert!((pearson(&pairs) - 1.0).abs() < 1e-12);
    let anti = [(1.0, 3.0), (2.0, 2.0), (3.0, 1.0)];
    assert!((pearson(&anti) + 1.0).abs() < 1e-12);
    // A constant spread has no correlation to report.
    assert!(pearson(&[(1.0, 1.0), (2.0, 1.0)]).is_nan());
}
