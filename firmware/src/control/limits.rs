//! Envelope protection: acceleration norm, speed limit, geofence. Integer, total.

use ckmfly_shared::fixed::{clamp_i32, div_i64, norm2};

/// Which limits changed the command (bit set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LimitFlags(pub u8);

impl LimitFlags {
    /// ‖a‖ was clamped to a_max.
    pub const ACCEL: u8 = 1;
    /// The command was reshaped so the predicted speed stays ≤ ξ_max.
    pub const SPEED: u8 = 2;
    /// The geofence overrode an axis (braking before the edge, or pushing back inside).
    pub const GEOFENCE: u8 = 4;
    /// A no-fly cell lay within the stopping distance ahead: braking along −v.
    pub const NO_FLY: u8 = 8;
}

/// Scales `v` so that its norm is at most `limit` (limit ≥ 0).
pub fn clamp_norm(v: [i32; 2], limit: i32) -> ([i32; 2], bool) {
    let n = norm2(v);
    if n <= limit as i64 || n == 0 {
        return (v, false);
    }
    let scale = |c: i32| div_i64(c as i64 * limit as i64, n) as i32;
    ([scale(v[0]), scale(v[1])], true)
}

/// Area the UAV must stay in, with the margin it keeps from the edges (mm).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fence {
    /// Low corner (mm).
    pub min_mm: [i32; 2],
    /// High corner, exclusive (mm).
    pub max_mm: [i32; 2],
    /// Distance kept from the edges (mm).
    pub margin_mm: i32,
    /// Time from command to effect (control period + actuator lag + latency) the braking
    /// distance must cover at the current speed (µs).
    pub reaction_us: u32,
    /// Per axis, the deceleration the disturbance takes from a_max (mm/s², ≥ 0): the stop is
    /// sized for what is left (never below a_max / 8, where the wind failsafe has long acted).
    pub authority_loss_mm_s2: [i32; 2],
    /// Position error a moving stop allows for beyond the margin (mm): it ends this much
    /// short of the inner edge, so a GNSS error of that size does not carry the aircraft
    /// past the margin. Holding still near the edge is not affected.
    pub uncertainty_mm: i32,
}

/// Largest speed and acceleration the products below see (2^24 mm/s, mm/s²) and longest
/// reaction time (10 s): with these clamps every product stays below 2^60 for any input, and
/// they are far beyond what validated packages and sensors give, so they never change a
/// command in flight.
const RATE_CLAMP: i64 = 1 << 24;
const REACTION_CLAMP_US: i64 = 10_000_000;

/// Applies, in order: geofence braking, speed limit on the predicted velocity, ‖a‖ ≤ a_max.
/// Units: mm, mm/s, mm/s², period in µs. Total: no overflow for any input.
pub fn apply_limits(
    accel_mm_s2: [i32; 2],
    position_mm: [i32; 2],
    velocity_mm_s: [i32; 2],
    fence: &Fence,
    speed_max_mm_s: i32,
    accel_max_mm_s2: i32,
    period_us: u32,
) -> ([i32; 2], LimitFlags) {
    let mut flags = 0u8;
    let mut a = accel_mm_s2;
    let a_max = (accel_max_mm_s2 as i64).clamp(1, RATE_CLAMP);
    let reaction_us = (fence.reaction_us as i64).min(REACTION_CLAMP_US);
    // Geofence, per axis: brake at a_max once the stopping distance reaches the inner edge.
    let axes = position_mm
        .iter()
        .zip(&velocity_mm_s)
        .zip(fence.min_mm.iter().zip(&fence.max_mm))
        .zip(a.iter_mut());
    let mut overridden = 0u8;
    for (axis, (((&p, &v), (&min, &max)), slot)) in axes.enumerate() {
        let (p, v) = (p as i64, (v as i64).clamp(-RATE_CLAMP, RATE_CLAMP));
        let loss = fence
            .authority_loss_mm_s2
            .get(axis)
            .map_or(0, |&l| (l as i64).clamp(0, RATE_CLAMP));
        // Sized for 1/√2 of what is left (181/256): when both axes brake at once the norm
        // clamp splits a_max between them, and a stop sized for the full value overran the
        // fence at a corner.
        let brake = ((a_max - loss) * 181 / 256).max(a_max / 8).max(1);
        let lo = min as i64 + fence.margin_mm as i64;
        let hi = max as i64 - fence.margin_mm as i64;
        // Stopping distance |v|·t_react + v²/(2·a_brake) reaches the edge
        // ⇔ v² ≥ 2·a_brake·(room − |v|·t_react). |room| < 2^34, so 2·a_max·room < 2^59.
        // In whole milliseconds: the product then fits 32 bits and the division is one SDIV.
        let reaction_mm = div_i64(v.abs() * (reaction_us / 1_000), 1_000);
        let uncertainty = (fence.uncertainty_mm as i64).clamp(0, RATE_CLAMP);
        let reaches = |room: i64| v * v >= 2 * brake * (room - reaction_mm - uncertainty);
        let override_accel = if p < lo || (v < 0 && reaches(p - lo)) {
            Some(a_max) // outside the low edge, or about to cross it: push back in / brake
        } else if p > hi || (v > 0 && reaches(hi - p)) {
            Some(-a_max)
        } else {
            None
        };
        if let Some(value) = override_accel {
            *slot = value as i32;
            flags |= LimitFlags::GEOFENCE;
            overridden |= 1 << axis;
        }
    }
    // A fence brake is at full a_max on its axis: the other axis yields, so the final norm
    // clamp cannot weaken the brake.
    match overridden {
        0b01 => a[1] = 0,
        0b10 => a[0] = 0,
        _ => {}
    }
    // Speed: if v + a·dt would exceed ξ_max, aim at the velocity of norm ξ_max instead.
    let dt_us = (period_us as i64).clamp(1, REACTION_CLAMP_US);
    let predicted = [
        clamp_i32(velocity_mm_s[0] as i64 + div_i64(a[0] as i64 * dt_us, 1_000_000)),
        clamp_i32(velocity_mm_s[1] as i64 + div_i64(a[1] as i64 * dt_us, 1_000_000)),
    ];
    let (allowed, limited) = clamp_norm(predicted, speed_max_mm_s.max(0));
    if limited {
        // Δv / dt; a multiply when the period divides a second (20 Hz, 50 Hz, ...), so the
        // common case needs no 64-bit division.
        let whole_hz = 1_000_000 % dt_us == 0;
        let per_second = |dv: i64| {
            if whole_hz {
                clamp_i32(dv * (1_000_000 / dt_us))
            } else {
                clamp_i32(div_i64(dv * 1_000_000, dt_us))
            }
        };
        a = [
            per_second(allowed[0] as i64 - velocity_mm_s[0] as i64),
            per_second(allowed[1] as i64 - velocity_mm_s[1] as i64),
        ];
        flags |= LimitFlags::SPEED;
    }
    let (a, clamped) = clamp_norm(a, a_max as i32);
    if clamped {
        flags |= LimitFlags::ACCEL;
    }
    (a, LimitFlags(flags))
}

#[cfg(test)]
mod tests {
    use super::*;

    const FENCE: Fence = Fence {
        min_mm: [0, 0],
        max_mm: [100_000, 100_000],
        margin_mm: 5_000,
        reaction_us: 0,
        authority_loss_mm_s2: [0, 0],
        uncertainty_mm: 0,
    };

    #[test]
    fn extreme_corners_do_not_overflow() {
        // Before the clamps: 2·a_max·room with a_max ≈ 2^31 and room ≈ 2^32 overflowed i64,
        // and a wrapped product could decide the wrong way at the fence.
        let corners = [i32::MIN, -1, 0, 1, i32::MAX];
        let wide = Fence {
            min_mm: [i32::MIN; 2],
            max_mm: [i32::MAX; 2],
            margin_mm: i32::MIN,
            reaction_us: u32::MAX,
            authority_loss_mm_s2: [i32::MAX, i32::MIN],
            uncertainty_mm: i32::MAX,
        };
        for &x in &corners {
            for &y in &corners {
                for &amax in &[1, i32::MAX] {
                    let (out, _) =
                        apply_limits([x, y], [x, y], [y, x], &wide, i32::MAX, amax, u32::MAX);
                    assert!(norm2(out) <= amax as i64);
                }
            }
        }
        // Near the high edge at 16 km/s the fence still brakes.
        let (out, flags) = apply_limits(
            [0, 0],
            [99_000, 50_000],
            [i32::MAX, 0],
            &FENCE,
            i32::MAX,
            i32::MAX,
            50_000,
        );
        assert!(out[0] < 0);
        assert_ne!(flags.0 & LimitFlags::GEOFENCE, 0);
    }

    #[test]
    fn clamps_acceleration_norm() {
        let (a, f) = apply_limits(
            [3_000, 4_000],
            [50_000; 2],
            [0; 2],
            &FENCE,
            10_000,
            2_500,
            50_000,
        );
        assert_eq!(a, [1_500, 2_000]);
        assert_eq!(f.0, LimitFlags::ACCEL);
    }

    #[test]
    fn speed_limit_reshapes_command() {
        // At 10 m/s already, pushing further: the command must not increase speed.
        let (a, f) = apply_limits(
            [2_000, 0],
            [50_000; 2],
            [10_000, 0],
            &FENCE,
            10_000,
            3_000,
            100_000,
        );
        assert_eq!(a, [0, 0]);
        assert_ne!(f.0 & LimitFlags::SPEED, 0);
    }

    #[test]
    fn geofence_brake_keeps_full_authority() {
        // Braking east at the edge while the law asks for 3 m/s² north: the brake stays 2 m/s².
        let (a, _) = apply_limits(
            [0, 3_000],
            [85_000, 50_000],
            [8_000, 0],
            &FENCE,
            10_000,
            2_000,
            50_000,
        );
        assert_eq!(a, [-2_000, 0]);
    }

    #[test]
    fn geofence_brakes_before_the_edge() {
        // 8 m/s east, 10 m from the inner edge; stopping distance at 2 m/s² = 16 m → brake.
        let (a, f) = apply_limits(
            [1_000, 0],
            [85_000, 50_000],
            [8_000, 0],
            &FENCE,
            10_000,
            2_000,
            50_000,
        );
        assert_eq!(a, [-2_000, 0]);
        assert_ne!(f.0 & LimitFlags::GEOFENCE, 0);
    }

    #[test]
    fn geofence_counts_the_reaction_distance() {
        // 8 m/s east, 25 m from the inner edge, stops sized for a_max/√2 = 1.41 m/s²:
        // v²/2a = 22.6 m alone is clear, but 0.6 s of reaction adds 4.8 m → brake.
        let late = Fence {
            reaction_us: 600_000,
            ..FENCE
        };
        let (a, _) = apply_limits(
            [1_000, 0],
            [70_000, 50_000],
            [8_000, 0],
            &FENCE,
            10_000,
            2_000,
            50_000,
        );
        assert_eq!(a, [1_000, 0]);
        let (a, f) = apply_limits(
            [1_000, 0],
            [70_000, 50_000],
            [8_000, 0],
            &late,
            10_000,
            2_000,
            50_000,
        );
        assert_eq!(a, [-2_000, 0]);
        assert_ne!(f.0 & LimitFlags::GEOFENCE, 0);
    }

    #[test]
    fn geofence_brakes_earlier_when_the_wind_takes_authority() {
        // 8 m/s east, 25 m from the inner edge with a_max 2 m/s² (stops sized for 1/√2 of
        // it): 22.6 m to stop is clear; with 0.5 m/s² taken by a tailwind the stop needs
        // 30.2 m → brake now.
        let windy = Fence {
            authority_loss_mm_s2: [500, 0],
            ..FENCE
        };
        let fly = |fence: &Fence| {
            apply_limits(
                [1_000, 0],
                [70_000, 50_000],
                [8_000, 0],
                fence,
                10_000,
                2_000,
                50_000,
            )
            .0
        };
        assert_eq!(fly(&FENCE), [1_000, 0]);
        assert_eq!(fly(&windy), [-2_000, 0]);
    }

    #[test]
    fn geofence_pushes_back_inside() {
        let (a, _) = apply_limits(
            [0, 0],
            [-1_000, 50_000],
            [0, 0],
            &FENCE,
            10_000,
            2_000,
            50_000,
        );
        assert_eq!(a, [2_000, 0]);
    }

    proptest::proptest! {
        #[test]
        fn output_always_within_a_max(a: [i32; 2], p: [i32; 2], v in proptest::array::uniform2(-200_000i32..200_000), vmax in 1i32..100_000, amax in 1i32..100_000, period in 1_000u32..1_000_000) {
            let (out, _) = apply_limits(a, p, v, &FENCE, vmax, amax, period);
            proptest::prop_assert!(norm2(out) <= amax as i64);
        }

        /// Any input at all, corners included: no overflow (tests run with overflow checks),
        /// and the output within a_max whenever a_max is positive.
        #[test]
        fn total_for_any_input(a: [i32; 2], p: [i32; 2], v: [i32; 2], min: [i32; 2], max: [i32; 2], margin: i32, reaction: u32, vmax: i32, amax: i32, period: u32, loss: [i32; 2]) {
            let fence = Fence { min_mm: min, max_mm: max, margin_mm: margin, reaction_us: reaction, authority_loss_mm_s2: loss, uncertainty_mm: margin };
            let (out, _) = apply_limits(a, p, v, &fence, vmax, amax, period);
            proptest::prop_assert!(norm2(out) <= (amax as i64).max(1));
        }
    }
}
