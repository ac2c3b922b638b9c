use ckmfly_ckm::geometry::{CellLink, GeoInputs};
use ckmfly_eval_maps::map_stats::*;
use ckmfly_radio::map::RadioMap;
use ckmfly_shared::grid::GridSpec;

/// 4 × 4 map, 1 m cells: the left two columns in shadow, one no-fly cell, RSS = the trend
/// exactly (LoS −50, NLoS −70 at equal distance), so the residual is 0.
#[test]
fn statistics_by_hand() {
    let los = |i: usize| i % 4 >= 2;
    let mut rss: Vec<f32> = (0..16)
        .map(|i| if los(i) { -50.0 } else { -70.0 })
        .collect();
    let links = (0..16)
        .map(|i| CellLink {
            log_distance_db: 20.0,
            los: los(i),
            knife_edge_db: 0.0,
        })
        .collect();
    rss[15] = f32::NAN;
    let map = RadioMap {
        grid: GridSpec::square_cells(0, 0, 4, 4, 1000),
        rss_dbm: rss,
    };
    let inputs = GeoInputs {
        links,
        height_above_altitude_m: vec![0.0; 16],
    };
    let s = map_stats(&map, &inputs);
    assert!((s.no_fly_fraction - 1.0 / 16.0).abs() < 1e-12);
    assert!((s.los_fraction - 7.0 / 15.0).abs() < 1e-12);
    // Rows: 4 runs of 2 cells; columns: 2 runs of 4 → 16 cells in 6 runs.
    assert!((s.shadow_run_m - 16.0 / 6.0).abs() < 1e-12, "{s:?}");
    assert!(s.trend_residual_db < 1e-6, "{s:?}");
    // Adjacent free pairs: rows 3 × 3 + 1 × 2 = 11, of which 4 cross the shadow edge (20 dB);
    // columns 4 × 3 − 1 = 11, none crossing → √(4·400 / 22).
    assert!(
        (s.neighbour_rms_db - (1600.0f64 / 22.0).sqrt()).abs() < 1e-9,
        "{s:?}"
    );
    // Lag 2: rows 2 × 3 + 1 × 1 = 7 pairs, 3 + 1 crossing... all row pairs at lag 2 cross
    // (columns 0→2 and 1→3), 7 of them; columns 4 × 2 − 1 = 7, none: msd(2) = 7·400 / 14.
    let msd1 = 1600.0 / 22.0;
    let msd2 = 2800.0 / 14.0;
    assert!(
        (s.nugget_db - (msd1 - msd2 / 2.0f64).max(0.0).sqrt()).abs() < 1e-9,
        "{s:?}"
    );
    // 8 values at −70, 7 at −50: σ = 20·√(8·7)/15.
    assert!((s.rss_std_db - 20.0 * 56f64.sqrt() / 15.0).abs() < 1e-9);
}
