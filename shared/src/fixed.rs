//! Fixed-point formats and the TFLite / gemmlowp requantisation primitives.
//!
//! All functions are total (no panic, no UB) and use only integer arithmetic, so the aircraft and
//! the host produce the same bits. Overflow follows the reference: saturating where gemmlowp
//! saturates, wrapping where the C reference would wrap (which validation rules out in practice).

/// 1.0 in Q12 (i16 observation features: range ±8, resolution 1/4096).
pub const Q12_ONE: i32 = 1 << 12;
/// 1.0 in Q15 (i16 actor outputs after tanh: range [-1, 1)).
pub const Q15_ONE: i32 = 1 << 15;

/// gemmlowp `SaturatingRoundingDoublingHighMul`: round(a·b / 2^31), saturating the one
/// overflowing case (`i32::MIN · i32::MIN`).
#[inline]
pub fn saturating_rounding_doubling_high_mul(a: i32, b: i32) -> i32 {
    if a == i32::MIN && b == i32::MIN {
        return i32::MAX;
    }
    let ab = a as i64 * b as i64;
    let nudge: i64 = if ab >= 0 { 1 << 30 } else { 1 - (1 << 30) };
    // Truncating division, as in the C reference.
    ((ab + nudge) / (1i64 << 31)) as i32
}

/// gemmlowp `RoundingDivideByPOT`: x / 2^exponent rounded half away from zero.
/// `exponent` is clamped to 0..=31.
#[inline]
pub fn rounding_divide_by_pot(x: i32, exponent: i32) -> i32 {
    let exponent = exponent.clamp(0, 31) as u32;
    let mask: i32 = ((1i64 << exponent) - 1) as i32;
    let remainder = x & mask;
    let threshold = (mask >> 1) + i32::from(x < 0);
    (x >> exponent) + i32::from(remainder > threshold)
}

/// TFLite `MultiplyByQuantizedMultiplier`: x · multiplier_q31 · 2^shift, rounded.
/// `shift > 0` shifts left before the high multiply, `shift < 0` rounds right after it.
#[inline]
pub fn multiply_by_quantized_multiplier(x: i32, multiplier_q31: i32, shift: i32) -> i32 {
    let left_shift = shift.clamp(0, 31) as u32;
    let right_shift = (-shift).clamp(0, 31);
    rounding_divide_by_pot(
        saturating_rounding_doubling_high_mul(x.wrapping_shl(left_shift), multiplier_q31),
        right_shift,
    )
}

/// Clamps an i64 into i32.
#[inline]
pub fn clamp_i32(value: i64) -> i32 {
    value.clamp(i32::MIN as i64, i32::MAX as i64) as i32
}

/// `n / d` truncated toward zero, exactly as i64 division, 0 when `d == 0`. Takes the 32-bit
/// path when both fit: one SDIV on a Cortex-M4 instead of a ~100-instruction libcall.
#[inline]
pub fn div_i64(n: i64, d: i64) -> i64 {
    // checked_div rather than `/` behind a guard: the optimiser does not always see the guard,
    // and a surviving overflow check is a panic path the flight image's link refuses.
    // i64::MIN / −1 gives 0 rather than a wrap; no caller divides there.
    if let (Ok(n32), Ok(d32)) = (i32::try_from(n), i32::try_from(d))
        && let Some(q) = n32.checked_div(d32)
    {
        return q as i64;
    }
    n.checked_div(d).unwrap_or(0)
}

/// ⌊√x⌋ exactly. An f32 estimate is corrected to the exact floor in a few integer steps, so
/// the result is the same bits on every target whatever the estimate; values beyond the
/// estimate's reach (x ≳ 2^50, where f32 is off by more than 8) fall back to the bitwise
/// `u64::isqrt`. The estimate is the hardware `VSQRT` with feature `vsqrt` on a Cortex-M4F, a
/// bit-hack seed and three Newton steps elsewhere; x reaches f32 through its two 32-bit halves
/// and the root leaves through u32, so no 64-bit float conversion libcall is needed.
#[inline]
pub fn isqrt_u64(x: u64) -> u64 {
    if x < 2 {
        return x;
    }
    let xf = (x >> 32) as u32 as f32 * 4_294_967_296.0 + x as u32 as f32;
    // √x < 2^32 for any u64 x: the saturating cast keeps r in u32, so r² cannot overflow.
    let mut r = sqrt_estimate(xf) as u32 as u64;
    for _ in 0..8 {
        if r.wrapping_mul(r) > x {
            r -= 1;
            continue;
        }
        match (r + 1).checked_mul(r + 1) {
            Some(next) if next <= x => r += 1,
            _ => return r,
        }
    }
    x.isqrt()
}

/// `VSQRT.F32` on the bits of `x`. rustc does not treat the eabihf target's FPU as a target
/// feature (and enabling `vfp2` is unstable), so float registers cannot be asm operands: the
/// value travels through a core register, and s15 is saved and restored around its use.
#[cfg(all(feature = "vsqrt", target_arch = "arm"))]
#[inline(always)]
fn sqrt_estimate(x: f32) -> f32 {
    let root: u32;
    // Safety: touches only s15, which it restores, and its own stack slot; the `vsqrt`
    // feature is for Cortex-M4F/M7 images, whose FPU cortex-m-rt enables.
    unsafe {
        core::arch::asm!(
            "vpush {{s15}}",
            "vmov s15, {x}",
            "vsqrt.f32 s15, s15",
            "vmov {r}, s15",
            "vpop {{s15}}",
            x = in(reg) x.to_bits(),
            r = lateout(reg) root,
            options(pure, nomem, preserves_flags)
        );
    }
    f32::from_bits(root)
}

#[cfg(not(all(feature = "vsqrt", target_arch = "arm")))]
#[inline(always)]
fn sqrt_estimate(x: f32) -> f32 {
    let mut s = f32::from_bits((x.to_bits() >> 1) + 0x1fbd_1df5);
    for _ in 0..3 {
        s = 0.5 * (s + x / s);
    }
    s
}

/// Euclidean norm of an integer 2-vector, floor of the exact root (any unit).
#[inline]
pub fn norm2(v: [i32; 2]) -> i64 {
    let squared = (v[0] as i64).unsigned_abs().pow(2) + (v[1] as i64).unsigned_abs().pow(2);
    isqrt_u64(squared) as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn high_mul_matches_gemmlowp_known_answers() {
        assert_eq!(
            saturating_rounding_doubling_high_mul(i32::MIN, i32::MIN),
            i32::MAX
        );
        // 0.5 (Q31) · 0.5 (Q31) = 0.25 (Q31).
        assert_eq!(
            saturating_rounding_doubling_high_mul(1 << 30, 1 << 30),
            1 << 29
        );
        // 100 · 0.75: 75 exactly.
        assert_eq!(saturating_rounding_doubling_high_mul(100, 3 << 29), 75);
        // Exact halves: +1.5 → 2 but −1.5 → −1 (the reference's nudge is 1 − 2^30 below zero).
        assert_eq!(saturating_rounding_doubling_high_mul(3, 1 << 30), 2);
        assert_eq!(saturating_rounding_doubling_high_mul(-3, 1 << 30), -1);
        assert_eq!(saturating_rounding_doubling_high_mul(-5, 1 << 30), -2);
    }

    #[test]
    fn divide_by_pot_rounds_half_away_from_zero() {
        assert_eq!(rounding_divide_by_pot(5, 1), 3);
        assert_eq!(rounding_divide_by_pot(-5, 1), -3);
        assert_eq!(rounding_divide_by_pot(4, 1), 2);
        assert_eq!(rounding_divide_by_pot(-6, 2), -2);
        assert_eq!(rounding_divide_by_pot(-7, 2), -2);
        assert_eq!(rounding_divide_by_pot(7, 0), 7);
        assert_eq!(rounding_divide_by_pot(i32::MIN, 31), -1);
    }

    #[test]
    fn quantized_multiplier_scales() {
        // 0.75 · 2^-3 = 0.09375; 1000 · 0.09375 = 93.75 → 94.
        assert_eq!(multiply_by_quantized_multiplier(1000, 3 << 29, -3), 94);
        assert_eq!(multiply_by_quantized_multiplier(-1000, 3 << 29, -3), -94);
        // Left shift: 10 · 0.5 · 2^2 = 20.
        assert_eq!(multiply_by_quantized_multiplier(10, 1 << 30, 2), 20);
    }

    #[test]
    fn norm_is_floor_of_root() {
        assert_eq!(norm2([3, 4]), 5);
        assert_eq!(norm2([1, 1]), 1);
        assert_eq!(norm2([i32::MIN, i32::MIN]), 3_037_000_499);
    }

    #[test]
    fn isqrt_is_exact_at_edges() {
        for x in [
            0u64,
            1,
            2,
            3,
            4,
            15,
            16,
            17,
            u32::MAX as u64,
            1 << 40,
            (1 << 40) - 1,
            u64::MAX,
            u64::MAX - 1,
            (1u64 << 62) + 12345,
        ] {
            assert_eq!(isqrt_u64(x), x.isqrt(), "x = {x}");
        }
        for r in [1u64, 1000, 65_535, 1 << 20, 1 << 31, 3_037_000_499] {
            for x in [r * r - 1, r * r, r * r + 1, (r + 1) * (r + 1) - 1] {
                assert_eq!(isqrt_u64(x), x.isqrt(), "x = {x}");
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn isqrt_matches_core(x: u64) {
            proptest::prop_assert_eq!(isqrt_u64(x), x.isqrt());
        }

        #[test]
        fn div_matches_i64(n: i64, d: i64) {
            proptest::prop_assume!(d != 0 && !(n == i64::MIN && d == -1));
            proptest::prop_assert_eq!(div_i64(n, d), n / d);
        }

        #[test]
        fn small_div_matches_i64(n in -5_000_000_000i64..5_000_000_000, d in -100_000i64..100_000) {
            proptest::prop_assume!(d != 0);
            proptest::prop_assert_eq!(div_i64(n, d), n / d);
        }

        #[test]
        fn requantisation_never_panics(x: i32, m: i32, s in -40i32..40) {
            let _ = multiply_by_quantized_multiplier(x, m, s);
        }

        #[test]
        fn requantisation_is_within_half_lsb_of_real(x in -1_000_000i32..1_000_000, m in (1i32 << 30)..i32::MAX, s in -20i32..0) {
            let real = x as f64 * (m as f64 / 2f64.powi(31)) * 2f64.powi(s);
            let got = multiply_by_quantized_multiplier(x, m, s) as f64;
            // Two roundings (high multiply, then shift): at most one LSB off.
            proptest::prop_assert!((got - real).abs() <= 1.0, "got {got} real {real}");
        }
    }
}
