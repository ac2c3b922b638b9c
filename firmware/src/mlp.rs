//! Quantised actor inference, TFLite-Micro / CMSIS-NN int8 convention with zero points 0.
//!
//! Per layer and output channel `o`:
//! `acc = bias[o] + Σ_i w[o][i] · x[i]` (i32), `y = MultiplyByQuantizedMultiplier(acc, m[o], s[o])`,
//! clamped to [0, 127] (ReLU) or [−128, 127] (output layer). The output layer's int8 values go
//! through the package's 256-entry tanh table to Q15. Inputs: each Q12 observation feature is
//! requantised to int8 with its own multiplier and shift. Integer arithmetic only, so every target
//! gives the same bits. With the `dsp` feature on a Cortex-M4/M7, row-pair layers run an
//! SMLAD kernel that produces the same bits as the portable one (checked under QEMU in CI).

use ckmfly_shared::fixed::multiply_by_quantized_multiplier;
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::schema::{Activation, Actor, Layer, MAX_LAYER_WIDTH, WeightFormat};

/// Activations between layers: int8 values held in i16 lanes, 8-byte aligned so the DSP
/// kernel can load four at a time with LDRD.
#[derive(Clone, Copy)]
#[repr(C, align(8))]
struct Activations([i16; MAX_LAYER_WIDTH]);

/// A validated actor, borrowed from the package.
#[derive(Debug, Clone)]
pub struct QuantisedActor<'a> {
    actor: Actor<'a>,
}

/// Element `index` of a validated i32 array (the parser checked the lengths: 0 is unreachable).
#[inline]
fn i32_le(bytes: &[u8], index: usize) -> i32 {
    ckmfly_shared::le::i32_element(bytes, index).unwrap_or(0)
}

#[inline(always)]
fn i16_le(pair: &[u8; 2]) -> i32 {
    i16::from_le_bytes(*pair) as i32
}

// The kernels below iterate with `as_chunks::<N>()` (compile-time chunk sizes) and checked
// `get` rather than `chunks_exact(n)` zipped: an outlined `Zip::new` over `ChunksExact` keeps a
// division-by-zero panic path for a runtime chunk size, which the flight image's link-time
// no-panic proof refuses.

/// Σ w·x over one contiguous row (i32, wrapping as the hardware does; validation bounds it
/// far from overflow).
#[inline]
fn dot_row(format: WeightFormat, row: &[u8], input: &[i16]) -> i32 {
    match format {
        WeightFormat::I8 => row.iter().zip(input).fold(0i32, |acc, (&w, &x)| {
            acc.wrapping_add((w as i8 as i32) * x as i32)
        }),
        _ => row
            .as_chunks::<2>()
            .0
            .iter()
            .zip(input)
            .fold(0i32, |acc, (w, &x)| acc.wrapping_add(i16_le(w) * x as i32)),
    }
}

/// Σ w·x for the two rows of a row pair in [`WeightFormat::I16RowPairs`] layout (portable).
#[inline]
fn dot_row_pair_portable(blocks: &[u8], input: &[i16], acc: [i32; 2]) -> [i32; 2] {
    let dot4 = |row: &[[u8; 2]], x: &[i16; 4]| {
        row.iter()
            .zip(x)
            .fold(0i32, |s, (w, &x)| s.wrapping_add(i16_le(w) * x as i32))
    };
    blocks
        .as_chunks::<2>()
        .0
        .as_chunks::<8>()
        .0
        .iter()
        .zip(input.as_chunks::<4>().0)
        .fold(acc, |[a0, a1], (block, x)| {
            let (r0, r1) = block.split_at(4);
            [a0.wrapping_add(dot4(r0, x)), a1.wrapping_add(dot4(r1, x))]
        })
}

/// True when the SMLAD kernel may run every row pair of a layer: inputs a whole number of
/// 4-lane blocks, and weights and inputs 4-byte aligned. Checked once per layer: each row
/// pair's weights then start `4 · inputs` bytes (a multiple of 4) after the layer's.
#[cfg(all(feature = "dsp", target_arch = "arm"))]
#[inline]
fn kernel_ready(weights: &[u8], input: &[i16]) -> bool {
    !input.is_empty()
        && input.len().is_multiple_of(4)
        && (weights.as_ptr() as usize).is_multiple_of(4)
        && (input.as_ptr() as usize).is_multiple_of(4)
}

#[cfg(not(all(feature = "dsp", target_arch = "arm")))]
#[inline]
fn kernel_ready(_weights: &[u8], _input: &[i16]) -> bool {
    false
}

#[cfg(all(feature = "dsp", target_arch = "arm"))]
#[inline]
fn dot_row_pair(blocks: &[u8], input: &[i16], acc: [i32; 2], kernel: bool) -> [i32; 2] {
    let count = input.len() / 4;
    if kernel && blocks.len() == 16 * count {
        // Safety: `blocks` holds `count` 16-byte blocks and `input` `4 · count` i16, both
        // 4-byte aligned (`kernel_ready` on the layer), as `dsp::dot_row_pair` requires.
        unsafe { dsp::dot_row_pair(blocks.as_ptr(), input.as_ptr(), count, acc) }
    } else {
        dot_row_pair_portable(blocks, input, acc)
    }
}

#[cfg(not(all(feature = "dsp", target_arch = "arm")))]
#[inline]
fn dot_row_pair(blocks: &[u8], input: &[i16], acc: [i32; 2], _kernel: bool) -> [i32; 2] {
    dot_row_pair_portable(blocks, input, acc)
}

#[cfg(all(feature = "dsp", target_arch = "arm"))]
mod dsp {
    /// Two-row SMLAD dot product over [`ckmfly_shared::schema::WeightFormat::I16RowPairs`]
    /// blocks: per block, one LDRD (4 inputs), one LDM (4 weight pairs), four SMLAD.
    /// Wraps on overflow exactly like the portable kernel (SMLAD only sets the Q flag).
    ///
    /// # Safety
    /// `weights` must point to `blocks ≥ 1` readable 16-byte blocks and `input` to
    /// `4 · blocks` readable i16; both must be 4-byte aligned (LDM / LDRD fault otherwise).
    #[inline]
    pub unsafe fn dot_row_pair(
        weights: *const u8,
        input: *const i16,
        blocks: usize,
        acc: [i32; 2],
    ) -> [i32; 2] {
        let [mut a0, mut a1] = acc;
        // Safety: the caller guarantees the pointers cover `blocks` blocks and are aligned;
        // the loop reads exactly that much and writes only registers.
        unsafe {
            core::arch::asm!(
                // Odd block first, then pairs of blocks.
                "tst {n}, #1",
                "beq 3f",
                "ldrd {x0}, {x1}, [{px}], #8",
                "ldm {pw}!, {{r2, r3, r4, r5}}",
                "smlad {a0}, r2, {x0}, {a0}",
                "smlad {a0}, r3, {x1}, {a0}",
                "smlad {a1}, r4, {x0}, {a1}",
                "smlad {a1}, r5, {x1}, {a1}",
                "3:",
                "lsrs {n}, {n}, #1",
                "beq 4f",
                "2:",
                "ldrd {x0}, {x1}, [{px}], #8",
                "ldm {pw}!, {{r2, r3, r4, r5}}",
                "smlad {a0}, r2, {x0}, {a0}",
                "smlad {a0}, r3, {x1}, {a0}",
                "smlad {a1}, r4, {x0}, {a1}",
                "smlad {a1}, r5, {x1}, {a1}",
                "ldrd {x0}, {x1}, [{px}], #8",
                "ldm {pw}!, {{r2, r3, r4, r5}}",
                "smlad {a0}, r2, {x0}, {a0}",
                "smlad {a0}, r3, {x1}, {a0}",
                "smlad {a1}, r4, {x0}, {a1}",
                "smlad {a1}, r5, {x1}, {a1}",
                "subs {n}, {n}, #1",
                "bne 2b",
                "4:",
                n = inout(reg) blocks => _,
                px = inout(reg) input => _,
                pw = inout(reg) weights => _,
                a0 = inout(reg) a0,
                a1 = inout(reg) a1,
                x0 = out(reg) _,
                x1 = out(reg) _,
                out("r2") _,
                out("r3") _,
                out("r4") _,
                out("r5") _,
                options(pure, readonly, nostack),
            );
        }
        [a0, a1]
    }
}

/// Little-endian i32 from 4 bytes.
#[inline(always)]
fn le32(chunk: &[u8; 4]) -> i32 {
    i32::from_le_bytes(*chunk)
}

/// `MultiplyByQuantizedMultiplier` for parameters the parser validated (multiplier 0 or in
/// [2^30, 2^31), shift in [−31, 30]): without the reference's range clamps and its
/// `i32::MIN · i32::MIN` case, which cannot occur there. Equal to
/// [`multiply_by_quantized_multiplier`] on that domain (property test below).
#[inline(always)]
pub fn requantise_validated(acc: i32, multiplier_q31: i32, shift: i32) -> i32 {
    let (x, right) = if shift > 0 {
        (acc.wrapping_shl(shift as u32), 0u32)
    } else {
        (acc, shift.unsigned_abs())
    };
    let ab = x as i64 * multiplier_q31 as i64;
    // gemmlowp: (ab + nudge) / 2^31 truncated toward zero, nudge = 2^30 (ab ≥ 0) or 1 − 2^30.
    // For ab < 0 that truncation is ⌈(ab + 1 − 2^30) / 2^31⌉ = ⌊(ab + 2^30) / 2^31⌋, the same
    // floor as for ab ≥ 0: one branch-free arithmetic shift (the product cannot reach the
    // reference's i32::MIN · i32::MIN case on the validated domain).
    let high = ((ab + (1 << 30)) >> 31) as i32;
    // 32-bit mask: 1 << 31 wraps to i32::MIN, and MIN − 1 is the 31-bit mask.
    let mask = (1u32 << right).wrapping_sub(1) as i32;
    let remainder = high & mask;
    let threshold = (mask >> 1) + i32::from(high < 0);
    (high >> right) + i32::from(remainder > threshold)
}

/// Requantises and clamps: ReLU layers to [0, 127], the linear output layer to [−128, 127].
#[inline(always)]
fn requantise<const RELU: bool>(acc: i32, multiplier: &[u8; 4], shift: u8) -> i16 {
    let y = requantise_validated(acc, le32(multiplier), shift as i8 as i32);
    if RELU {
        y.clamp(0, 127) as i16
    } else {
        y.clamp(-128, 127) as i16
    }
}

/// Row-pair layer: one SMLAD (or portable) pass per pair of output channels.
#[inline(always)]
fn run_row_pairs<const RELU: bool>(layer: &Layer<'_>, input: &[i16], output: &mut [i16]) {
    let pair_bytes = 4 * input.len();
    let kernel = kernel_ready(layer.weights, input);
    let channels = layer
        .biases
        .as_chunks::<8>()
        .0
        .iter()
        .zip(layer.multipliers.as_chunks::<8>().0)
        .zip(layer.shifts.as_chunks::<2>().0)
        .zip(output.as_chunks_mut::<2>().0)
        .enumerate();
    for (pair, (((bias, multiplier), shift), out)) in channels {
        let start = pair * pair_bytes;
        let Some(blocks) = layer.weights.get(start..start + pair_bytes) else {
            return;
        };
        let ([b0, b1], [m0, m1]) = (bias.as_chunks::<4>().0, multiplier.as_chunks::<4>().0) else {
            return;
        };
        let acc = dot_row_pair(blocks, input, [le32(b0), le32(b1)], kernel);
        let ([o0, o1], [s0, s1]) = (out, shift);
        *o0 = requantise::<RELU>(acc[0], m0, *s0);
        *o1 = requantise::<RELU>(acc[1], m1, *s1);
    }
}

/// Row-major layer (I8 or I16): one dot product per output channel.
#[inline(always)]
fn run_rows<const RELU: bool>(layer: &Layer<'_>, input: &[i16], output: &mut [i16]) {
    let format = layer.weight_format;
    let row_bytes = input.len() * format.bytes();
    let channels = layer
        .biases
        .as_chunks::<4>()
        .0
        .iter()
        .zip(layer.multipliers.as_chunks::<4>().0)
        .zip(layer.shifts)
        .zip(output.iter_mut())
        .enumerate();
    for (o, (((bias, multiplier), &shift), out)) in channels {
        let start = o * row_bytes;
        let Some(row) = layer.weights.get(start..start + row_bytes) else {
            return;
        };
        let acc = le32(bias).wrapping_add(dot_row(format, row, input));
        *out = requantise::<RELU>(acc, multiplier, shift);
    }
}

fn run_layer(layer: &Layer<'_>, input: &Activations, output: &mut Activations) {
    let input = input.0.get(..layer.inputs as usize).unwrap_or(&[]);
    let output = &mut output.0;
    match (layer.weight_format, layer.activation) {
        (WeightFormat::I16RowPairs, Activation::Relu) => {
            run_row_pairs::<true>(layer, input, output)
        }
        (WeightFormat::I16RowPairs, Activation::Linear) => {
            run_row_pairs::<false>(layer, input, output)
        }
        (_, Activation::Relu) => run_rows::<true>(layer, input, output),
        (_, Activation::Linear) => run_rows::<false>(layer, input, output),
    }
}

impl<'a> QuantisedActor<'a> {
    /// Wraps an actor that [`crate::parse`] validated (only the parser holds such actors).
    pub(crate) fn new(actor: Actor<'a>) -> Self {
        QuantisedActor { actor }
    }

    /// Int8 input of each Q12 observation feature (exposed for the host's calibration checks).
    pub fn quantise_input(&self, obs_q12: &[i16; OBS_LEN]) -> [i8; OBS_LEN] {
        let mut out = [0i8; OBS_LEN];
        for (feature, (o, &x)) in out.iter_mut().zip(obs_q12).enumerate() {
            let shift = self.actor.input_shifts.get(feature).copied().unwrap_or(0) as i8 as i32;
            let m = i32_le(self.actor.input_multipliers, feature);
            *o = multiply_by_quantized_multiplier(x as i32, m, shift).clamp(-128, 127) as i8;
        }
        out
    }

    /// Output layer's int8 values (pre-tanh) for an observation.
    pub fn infer_pre_tanh(&self, obs_q12: &[i16; OBS_LEN]) -> [i8; 2] {
        let mut buffers = [Activations([0; MAX_LAYER_WIDTH]); 2];
        let [a, b] = &mut buffers;
        for (slot, &q) in a.0.iter_mut().zip(self.quantise_input(obs_q12).iter()) {
            *slot = q as i16;
        }
        // Ping-pong between the two buffers by reference: no 256-byte copies per layer.
        let (mut src, mut dst) = (a, b);
        for layer in self.actor.layers.iter() {
            run_layer(layer, src, dst);
            core::mem::swap(&mut src, &mut dst);
        }
        [src.0[0] as i8, src.0[1] as i8]
    }

    /// Action in Q15, each component in [−1, 1): tanh of the output layer through the table.
    pub fn infer(&self, obs_q12: &[i16; OBS_LEN]) -> [i16; 2] {
        let pre = self.infer_pre_tanh(obs_q12);
        pre.map(|q| {
            let at = (q as i32 + 128) as usize * 2;
            ckmfly_shared::le::i16_at(self.actor.tanh_lut_q15, at).unwrap_or(0)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(20_000))]
        #[test]
        fn validated_requantisation_equals_the_reference(acc: i32, m in (1i32 << 30)..=i32::MAX, shift in -31i32..=30) {
            proptest::prop_assert_eq!(requantise_validated(acc, m, shift), multiply_by_quantized_multiplier(acc, m, shift));
        }

        #[test]
        fn validated_requantisation_equals_the_reference_near_halves(high in -100_000i32..100_000, right in 0i32..=31) {
            // Accumulators whose product lands on exact halves: the rounding edge cases.
            let m = 1i32 << 30;
            for acc in [2 * high, 2 * high + 1, 2 * high - 1] {
                proptest::prop_assert_eq!(requantise_validated(acc, m, -right), multiply_by_quantized_multiplier(acc, m, -right));
            }
            proptest::prop_assert_eq!(requantise_validated(high, 0, -right), 0);
        }
    }
}
