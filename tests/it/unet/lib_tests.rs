use crate::repo::model as shipped;
use ckmfly_ckm::CkmError;
use ckmfly_ckm::build::{CompletionMethod, CompletionNetworks, NetworkCompletion};
use ckmfly_ckm::complete::Sparse;
use ckmfly_ckm::geo_pool::procedural_map_with_geometry;
use ckmfly_radio::procedural::Cities;
use ckmfly_unet::*;
use inference::CkmNet;

#[test]
fn the_geometry_method_takes_only_a_geometry_model() {
    let (map, inputs) = procedural_map_with_geometry(Cities::Varied, 3);
    let regression = CkmNet::load(&shipped("ckm-regression")).unwrap();
    let err = GeometryNetwork::new(regression, inputs.clone())
        .err()
        .unwrap();
    assert!(
        matches!(&err, UnetError::Objective { found, .. } if found == "Regression"),
        "{err}"
    );
    // The shipped geometry model completes the map it is given, with a spread.
    let geo = GeometryNetwork::new(CkmNet::load(&shipped("ckm-geo")).unwrap(), inputs).unwrap();
    let (rows, cols) = (usize::from(map.grid.rows), usize::from(map.grid.cols));
    let n = rows * cols;
    let mut observed = vec![f32::NAN; n];
    for i in (0..n).step_by(17).filter(|&i| map.rss_dbm[i].is_finite()) {
        observed[i] = map.rss_dbm[i];
    }
    let fill = map.free_mask();
    let done = geo
        .complete(&Sparse {
            rows,
            cols,
            observed_dbm: &observed,
            fill: &fill,
        })
        .unwrap();
    assert_eq!((done.mean_dbm.len(), done.std_db.len()), (n, n));
    assert!((0..n).all(|i| done.mean_dbm[i].is_finite() == fill[i]));
    assert!(done.std_db.iter().any(|&s| s > 0.0));
    // Networks hands the geometry model out only with the city's geometry.
    let err = Networks
        .load(CompletionMethod::GeoUnet, &shipped("ckm-geo"), 1, 0, None)
        .err()
        .unwrap();
    assert!(
        matches!(&err, CkmError::NeedsGeometry { method } if method == "geo-unet"),
        "{err}"
    );
}
