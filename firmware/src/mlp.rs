//! Quantised actor inference, TFLite-Micro / CMSIS-NN int8 convention with zero points 0.
//!
//! Per layer and output channel `o`:
//! `acc = bias[o] + Σ_i w[o][i] · x[i]` (i32), `y = MultiplyByQuantizedMultiplier(acc, m[o], s[o])`,
//! clamped to [0, 127] (ReLU) or [−128, 127] (output layer). The output layer's int8 values go
//! through the package's 256-entry tanh table to Q15. Inputs: each Q12 observation feature is
//! requantised to int8 with its own multiplier and shift. Integer arithmetic only, so every target
//! gives the same bits; the optional `dsp` feature computes the same dot products with SMLAD.

use ckmfly_shared::fixed::multiply_by_quantized_multiplier;
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::schema::{Activation, Actor, Layer, MAX_LAYER_WIDTH, WeightFormat};

/// Activations between layers: int8 values held in i16 lanes (SMLAD-ready).
type Activations = [i16; MAX_LAYER_WIDTH];

/// A validated actor, borrowed from the package.
#[derive(Debug, Clone)]
pub struct QuantisedActor<'a> {
    actor: Actor<'a>,
}

#[inline]
fn i32_le(bytes: &[u8], index: usize) -> i32 {
    let at = index * 4;
    match bytes.get(at..at + 4) {
        Some(&[a, b, c, d]) => i32::from_le_bytes([a, b, c, d]),
        _ => 0,
    }
}

/// Dot product of one weight row with the input (i32, wrapping as the hardware does;
/// validation bounds it far from overflow).
#[inline]
fn dot(format: WeightFormat, row: &[u8], input: &[i16]) -> i32 {
    match format {
        WeightFormat::I8 => row
            .iter()
            .zip(input)
            .fold(0i32, |acc, (&w, &x)| acc.wrapping_add((w as i8 as i32) * x as i32)),
        WeightFormat::I16 => dot_i16(row, input),
    }
}

#[cfg(not(all(feature = "dsp", target_arch = "arm", target_feature = "dsp")))]
#[inline]
fn dot_i16(row: &[u8], input: &[i16]) -> i32 {
    row.chunks_exact(2).zip(input).fold(0i32, |acc, (w, &x)| {
        let w = match w {
            &[lo, hi] => i16::from_le_bytes([lo, hi]),
            _ => 0,
        };
        acc.wrapping_add(w as i32 * x as i32)
    })
}

#[cfg(all(feature = "dsp", target_arch = "arm", target_feature = "dsp"))]
#[inline]
fn dot_i16(row: &[u8], input: &[i16]) -> i32 {
    crate::mlp::dsp::dot_i16(row, input)
}

#[cfg(all(feature = "dsp", target_arch = "arm", target_feature = "dsp"))]
mod dsp;

fn run_layer(layer: &Layer<'_>, input: &Activations, output: &mut Activations) {
    let inputs = layer.inputs as usize;
    let row_bytes = inputs * layer.weight_format.bytes();
    let (lo, hi) = match layer.activation {
        Activation::Relu => (0, 127),
        Activation::Linear => (-128, 127),
    };
    let input = input.get(..inputs).unwrap_or(&[]);
    let rows = layer.weights.chunks_exact(row_bytes.max(1));
    for (channel, (row, out)) in rows.zip(output.iter_mut()).enumerate().take(layer.outputs as usize) {
        let acc = i32_le(layer.biases, channel).wrapping_add(dot(layer.weight_format, row, input));
        let shift = layer.shifts.get(channel).copied().unwrap_or(0) as i8 as i32;
        let scaled = multiply_by_quantized_multiplier(acc, i32_le(layer.multipliers, channel), shift);
        *out = scaled.clamp(lo, hi) as i16;
    }
}

impl<'a> QuantisedActor<'a> {
    /// Wraps an actor that [`crate::parse`] validated.
    pub fn new(actor: Actor<'a>) -> Self {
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
        let mut a: Activations = [0; MAX_LAYER_WIDTH];
        let mut b: Activations = [0; MAX_LAYER_WIDTH];
        for (slot, &q) in a.iter_mut().zip(self.quantise_input(obs_q12).iter()) {
            *slot = q as i16;
        }
        for layer in self.actor.layers.iter() {
            run_layer(layer, &a, &mut b);
            core::mem::swap(&mut a, &mut b);
        }
        [a[0] as i8, a[1] as i8]
    }

    /// Action in Q15, each component in [−1, 1): tanh of the output layer through the table.
    pub fn infer(&self, obs_q12: &[i16; OBS_LEN]) -> [i16; 2] {
        let pre = self.infer_pre_tanh(obs_q12);
        pre.map(|q| {
            let at = (q as i32 + 128) as usize * 2;
            match self.actor.tanh_lut_q15.get(at..at + 2) {
                Some(&[lo, hi]) => i16::from_le_bytes([lo, hi]),
                _ => 0,
            }
        })
    }
}
