//! Actor input layout: the paper's 8 state features plus CKM look-ahead, all Q12 `i16`.
//!
//! | index | feature | definition |
//! | --- | --- | --- |
//! | 0, 1 | p̃x, p̃y | (p − area min) / area extent, in [0, 1] |
//! | 2, 3 | ξ̃x, ξ̃y | v / ξ_max, clamped to [−2, 2] |
//! | 4, 5 | ûx, ûy | unit vector from p to the goal (0 at the goal) |
//! | 6 | d̃ | ‖g − p‖ / [`GOAL_DISTANCE_SCALE_MM`], clamped to [0, 2] |
//! | 7 | q_norm | CKM quality at p, in [0, 1] (0 for no-fly) |
//! | 8, 9 | look-ahead | quality at p + u·L and p + u·2L, u = unit vector to the goal |
//! | 10, 11 | look-aside | quality at p + u⊥·L (left) and p − u⊥·L (right) |
//!
//! L = [`LOOKAHEAD_CELLS`] cells of the map. The same function builds it in training and in
//! flight, on integer millimetres, so both see the same bits.
//!
//! Layout v2 (schema text `obs=12 q12 v2`): v1 gave the goal as an absolute position
//! normalised like p̃ and the distance over the area diagonal. The actor then had to subtract
//! two features to find its way, and after int8 quantisation (1/127 of a 512 m area ≈ 4 m per
//! step) it could not resolve the last metres before a 6 m capture radius. v2 gives the
//! direction and a distance in metres that resolves 0.8 m in int8; SAC trained on v1 did not
//! learn goal-directed flight within 40,000 transitions (see BENCHMARKS.md, "SAC").

use crate::fixed::{Q12_ONE, div_i64, norm2};
use crate::grid::GridSpec;

/// Number of observation features.
pub const OBS_LEN: usize = 12;
/// Distance to the goal at which d̃ = 1 (mm); d̃ saturates at 2 (100 m), beyond the
/// braking distance of any validated limits.
pub const GOAL_DISTANCE_SCALE_MM: i64 = 50_000;
/// Look-ahead distance in cells of the CKM.
pub const LOOKAHEAD_CELLS: i32 = 2;

/// A map that answers link quality at a point.
pub trait QualityMap {
    /// The map's grid.
    fn grid(&self) -> GridSpec;
    /// Quality in Q12, in [0, 4096] (0 = at or below floor, or no-fly), at (x, y) mm.
    fn quality_q12(&self, x_mm: i32, y_mm: i32) -> i16;
}

/// Kinematic state and goal the observation is built from (local frame, mm and mm/s).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObservationInputs {
    /// UAV position (mm).
    pub position_mm: [i32; 2],
    /// UAV velocity (mm/s).
    pub velocity_mm_s: [i32; 2],
    /// Current goal (waypoint or depot) (mm).
    pub goal_mm: [i32; 2],
    /// Speed limit ξ_max (mm/s), > 0.
    pub speed_max_mm_s: i32,
}

fn ratio_q12(numerator: i64, denominator: i64, lo: i64, hi: i64) -> i16 {
    if denominator <= 0 {
        return 0;
    }
    div_i64(numerator * Q12_ONE as i64, denominator).clamp(lo, hi) as i16
}

/// Builds the Q12 observation vector.
pub fn build<M: QualityMap>(inputs: &ObservationInputs, map: &M) -> [i16; OBS_LEN] {
    let grid = map.grid();
    let extent = [
        grid.x_end_mm() as i64 - grid.x_min_mm as i64,
        grid.y_end_mm() as i64 - grid.y_min_mm as i64,
    ];
    let origin = [grid.x_min_mm as i64, grid.y_min_mm as i64];
    let one = Q12_ONE as i64;
    let [px, py] = inputs.position_mm;
    let [gx, gy] = inputs.goal_mm;
    let to_goal = [
        (gx as i64 - px as i64).clamp(i32::MIN as i64, i32::MAX as i64) as i32,
        (gy as i64 - py as i64).clamp(i32::MIN as i64, i32::MAX as i64) as i32,
    ];
    let distance_mm = norm2(to_goal);
    // Unit vector to the goal in Q12 (zero at the goal).
    let unit_q12 = if distance_mm > 0 {
        [
            div_i64(to_goal[0] as i64 * one, distance_mm),
            div_i64(to_goal[1] as i64 * one, distance_mm),
        ]
    } else {
        [0, 0]
    };
    let step_mm = [
        LOOKAHEAD_CELLS as i64 * grid.cell_x_mm() as i64,
        LOOKAHEAD_CELLS as i64 * grid.cell_y_mm() as i64,
    ];
    let sample = |ux: i64, uy: i64, cells: i64| -> i16 {
        // Q12 unit × mm: an arithmetic shift is floor division by 4096 (same bits everywhere).
        let x = px as i64 + ((ux * step_mm[0] * cells) >> 12);
        let y = py as i64 + ((uy * step_mm[1] * cells) >> 12);
        map.quality_q12(
            x.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            y.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
        )
    };
    let v_max = inputs.speed_max_mm_s as i64;
    [
        ratio_q12(px as i64 - origin[0], extent[0], -one, 2 * one),
        ratio_q12(py as i64 - origin[1], extent[1], -one, 2 * one),
        ratio_q12(inputs.velocity_mm_s[0] as i64, v_max, -2 * one, 2 * one),
        ratio_q12(inputs.velocity_mm_s[1] as i64, v_max, -2 * one, 2 * one),
        unit_q12[0].clamp(-one, one) as i16,
        unit_q12[1].clamp(-one, one) as i16,
        ratio_q12(distance_mm, GOAL_DISTANCE_SCALE_MM, 0, 2 * one),
        map.quality_q12(px, py),
        sample(unit_q12[0], unit_q12[1], 1),
        sample(unit_q12[0], unit_q12[1], 2),
        sample(-unit_q12[1], unit_q12[0], 1),
        sample(unit_q12[1], -unit_q12[0], 1),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Quality = column index · 100 (Q12), so samples reveal where they were taken.
    struct ColumnMap(GridSpec);
    impl QualityMap for ColumnMap {
        fn grid(&self) -> GridSpec {
            self.0
        }
        fn quality_q12(&self, x_mm: i32, _y_mm: i32) -> i16 {
            self.0.col_of(x_mm) as i16 * 100
        }
    }

    #[test]
    fn features_by_hand() {
        // 10 × 10 cells of 10 m: area 0..100 m.
        let map = ColumnMap(GridSpec::square_cells(0, 0, 10, 10, 10_000));
        let inputs = ObservationInputs {
            position_mm: [25_000, 50_000],
            velocity_mm_s: [5_000, -10_000],
            goal_mm: [85_000, 50_000],
            speed_max_mm_s: 10_000,
        };
        let obs = build(&inputs, &map);
        assert_eq!(obs[0], 1024); // 25 / 100
        assert_eq!(obs[1], 2048);
        assert_eq!(obs[2], 2048); // 0.5
        assert_eq!(obs[3], -4096);
        assert_eq!(obs[4], 4096); // due east
        assert_eq!(obs[5], 0);
        assert_eq!(obs[6], 4915); // 60 m / 50 m = 1.2
        assert_eq!(obs[7], 200); // column 2
        assert_eq!(obs[8], 400); // 20 m east: column 4
        assert_eq!(obs[9], 600); // 40 m east: column 6
        assert_eq!(obs[10], 200); // north: same column
        assert_eq!(obs[11], 200);
    }

    #[test]
    fn direction_and_distance_near_the_goal() {
        let map = ColumnMap(GridSpec::square_cells(0, 0, 10, 10, 10_000));
        let inputs = ObservationInputs {
            position_mm: [50_000, 50_000],
            velocity_mm_s: [0, 0],
            goal_mm: [53_000, 46_000], // 3 m east, 4 m south: 5 m
            speed_max_mm_s: 10_000,
        };
        let obs = build(&inputs, &map);
        assert_eq!(obs[4], 2457); // 0.6 · 4096 = 2457.6, truncated
        assert_eq!(obs[5], -3276); // −0.8 · 4096 = −3276.8, truncated toward zero
        assert_eq!(obs[6] as i64, 5_000 * 4096 / 50_000); // 0.1
    }

    #[test]
    fn at_goal_samples_in_place_and_never_divides_by_zero() {
        let map = ColumnMap(GridSpec::square_cells(0, 0, 10, 10, 10_000));
        let inputs = ObservationInputs {
            position_mm: [55_000, 55_000],
            velocity_mm_s: [0, 0],
            goal_mm: [55_000, 55_000],
            speed_max_mm_s: 0,
        };
        let obs = build(&inputs, &map);
        assert_eq!(obs[6], 0);
        assert_eq!(&obs[7..], &[500; 5]);
        assert_eq!(obs[2], 0);
    }

    proptest::proptest! {
        #[test]
        fn never_panics_on_any_input(p: [i32; 2], v: [i32; 2], g: [i32; 2], vmax: i32) {
            let map = ColumnMap(GridSpec::square_cells(-5_000, 7_000, 16, 32, 4_000));
            let obs = build(&ObservationInputs { position_mm: p, velocity_mm_s: v, goal_mm: g, speed_max_mm_s: vmax }, &map);
            proptest::prop_assert!(obs.iter().all(|&f| (-8192..=8192).contains(&(f as i32))));
        }
    }
}
