//! Real ray-traced grids (Sionna RT, see tests/fixtures/raytraced/README.md) load as CKMs.

use std::path::Path;

use ckmfly_ckm::complete::{
    Completion, InverseDistance, NearestNeighbour, Sparse, rmse_unobserved,
};
use ckmfly_radio::npy::{NpyError, load_rss_npy, rss_from_npy_bytes};
use ckmfly_types::map::NpyProblem;

fn fixture(name: &str) -> std::path::PathBuf {
    crate::repo::raytraced_fixtures().join(name)
}

#[test]
fn fixtures_load_with_no_ray_cells_as_unknown() {
    // finite fractions from meta.json: 0.990478515625 and 0.983642578125 of 4096 cells.
    for (name, finite_cells) in [("etoile_1_h40.npy", 4057), ("florence_0_h25.npy", 4029)] {
        let map = load_rss_npy(&fixture(name), 8.0).unwrap();
        assert_eq!((map.grid.rows, map.grid.cols), (64, 64));
        assert_eq!(map.grid.cell_x_mm(), 8_000);
        assert_eq!(
            map.rss_dbm.iter().filter(|v| v.is_finite()).count(),
            finite_cells,
            "{name}"
        );
        assert!(
            map.rss_dbm
                .iter()
                .all(|v| v.is_nan() || (-140.0..-20.0).contains(v))
        );
    }
}

#[test]
fn malformed_npy_is_refused_with_a_reason() {
    let err = rss_from_npy_bytes(b"not numpy", 8.0).unwrap_err();
    assert!(matches!(err, NpyProblem::NotNpy(_)), "{err}");
    let missing = Path::new("/nonexistent/map.npy");
    match load_rss_npy(missing, 8.0).unwrap_err() {
        NpyError::File(e) => assert!(e.is_not_found() && e.path() == missing, "{e}"),
        other => panic!("{other}"),
    }
}

#[test]
fn baselines_on_a_real_map_at_five_percent() {
    let map = load_rss_npy(&fixture("etoile_1_h40.npy"), 8.0).unwrap();
    // Every 20th free cell observed (5 %), deterministic.
    let free: Vec<bool> = map.rss_dbm.iter().map(|v| v.is_finite()).collect();
    let observed: Vec<f32> = map
        .rss_dbm
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            if v.is_finite() && i % 20 == 0 {
                v
            } else {
                f32::NAN
            }
        })
        .collect();
    let sparse = Sparse {
        rows: 64,
        cols: 64,
        observed_dbm: &observed,
        fill: &free,
    };
    let nn = rmse_unobserved(&NearestNeighbour.complete(&sparse), &map, &sparse);
    let idw = rmse_unobserved(
        &InverseDistance { power: 2.0 }.complete(&sparse),
        &map,
        &sparse,
    );
    println!("etoile_1_h40 at 5 %: RMSE nearest {nn:.2} dB, IDW {idw:.2} dB");
    assert!(nn.is_finite() && idw.is_finite() && nn < 20.0 && idw < 20.0);
}
