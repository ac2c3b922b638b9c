//! Packages with known content for the firmware's tests.
#![allow(dead_code)]

use ckmfly_shared::grid::GridSpec;
use ckmfly_shared::owned::{OwnedActor, OwnedCkm, OwnedLayer, OwnedPackage, OwnedUavPlan};
use ckmfly_shared::schema::{Activation, GeoOrigin, WaypointKind, WeightFormat};

/// A hand-built PD actor: a = tanh(4·((g − p)_units − v_units/21) / 32) per axis, in int8 units.
/// Observation indices: p̃ 0..2, ξ̃ 2..4, g̃ 4..6.
pub fn pd_actor(format: WeightFormat) -> OwnedActor {
    let mut w1 = vec![0i8; 4 * 12];
    // Rows: (ûx)+, (−ûx)+, (ûy)+, (−ûy)+ toward the goal, each with velocity damping.
    for (row, axis, sign) in [(0usize, 0usize, 1i8), (1, 0, -1), (2, 1, 1), (3, 1, -1)] {
        w1[row * 12 + 4 + axis] = 64 * sign; // direction to the goal
        w1[row * 12 + 2 + axis] = -3 * sign; // velocity
    }
    let w2 = vec![64, -64, 0, 0, 0, 0, 64, -64];
    let lut = (0..256)
        .map(|i| {
            let q = i as f64 - 128.0;
            ((q / 32.0).tanh() * 32768.0)
                .round()
                .clamp(-32768.0, 32767.0) as i16
        })
        .collect();
    OwnedActor {
        // Q12 → int8: × 1/32 = 0.5 · 2^-4.
        input_multipliers: vec![1 << 30; 12],
        input_shifts: vec![-4; 12],
        layers: vec![
            OwnedLayer {
                inputs: 12,
                outputs: 4,
                weight_format: format,
                weights: w1,
                biases: vec![0; 4],
                multipliers: vec![1 << 30; 4],
                shifts: vec![-5; 4], // 1/64
                activation: Activation::Relu,
            },
            OwnedLayer {
                inputs: 4,
                outputs: 2,
                weight_format: format,
                weights: w2,
                biases: vec![0; 2],
                multipliers: vec![1 << 30; 2],
                shifts: vec![-3; 2], // 4/64
                activation: Activation::Linear,
            },
        ],
        tanh_lut_q15: lut,
    }
}

/// 64 × 64 cells of 8 m, RSS falling from −50 dBm in the south-west corner, no-fly block in the
/// middle; one UAV with three waypoints.
pub fn package(actor: Option<OwnedActor>) -> OwnedPackage {
    let grid = GridSpec::square_cells(0, 0, 64, 64, 8_000);
    let mut codes = vec![0u8; 64 * 64];
    for row in 0..64 {
        for col in 0..64 {
            let code = 200 - (row + col) as i32 * 3 / 2;
            codes[row * 64 + col] = code.clamp(0, 254) as u8;
            if (28..34).contains(&row) && (28..34).contains(&col) {
                codes[row * 64 + col] = 255;
            }
        }
    }
    OwnedPackage {
        uavs: vec![OwnedUavPlan {
            depot_mm: [20_000, 20_000],
            waypoints_mm: vec![[400_000, 100_000], [300_000, 400_000], [100_000, 300_000]],
            waypoint_kinds: vec![WaypointKind::Target; 3],
            altitude_mm: 40_000,
            capture_radius_mm: 6_000,
            speed_max_mm_s: 10_000,
            accel_max_mm_s2: 3_000,
            control_period_us: 50_000,
        }],
        ckm: OwnedCkm {
            grid,
            tile_rows: 16,
            tile_cols: 16,
            dbm_offset_cdb: -15_000,
            dbm_step_cdb: 50,
            quality_floor_cdb: -11_000,
            quality_ceil_cdb: -6_000,
            codes_row_major: codes,
        },
        actor,
        origin: GeoOrigin {
            lat_e7: 488_566_000,
            lon_e7: 23_522_000,
            alt_mm: 35_000,
        },
        producer: "firmware-tests".into(),
        notes: "known content".into(),
        seed: 7,
        created_unix_s: 0,
    }
}
