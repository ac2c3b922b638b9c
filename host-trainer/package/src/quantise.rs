//! Quantisation: CKM → u8 codes, float actor → int8 (CMSIS-NN convention, zero points 0).
//!
//! Actor scheme: each observation feature i gets its own int8 scale s_i (max |x_i| on the
//! calibration set / 127), folded into layer 1's per-channel weight scales; hidden activations
//! get one scale per layer (max after ReLU / 127); the output layer's scale covers the
//! pre-tanh range up to ±[`PRE_TANH_RANGE`]; requantisation multipliers are Q31 + shift.

use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::owned::{OwnedActor, OwnedLayer};
use ckmfly_shared::schema::{Activation, NO_FLY_CODE, WeightFormat};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Pre-tanh values beyond ±4 saturate tanh to within 7e-4 of ±1: the output scale stops there.
pub const PRE_TANH_RANGE: f32 = 4.0;

/// u8 CKM coding: dBm = offset + code · step; 255 = no-fly / unknown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CkmCoding {
    /// dBm of code 0 (centi-dB).
    pub offset_cdb: i32,
    /// dB per code (centi-dB).
    pub step_cdb: u16,
}

impl Default for CkmCoding {
    /// −150 dBm to −23 dBm in 0.5 dB steps.
    fn default() -> Self {
        CkmCoding {
            offset_cdb: -15_000,
            step_cdb: 50,
        }
    }
}

impl CkmCoding {
    /// Code of an RSS value (dBm), rounded and clamped to 0..=254; non-finite → no-fly.
    pub fn encode(&self, rss_dbm: f32) -> u8 {
        if !rss_dbm.is_finite() {
            return NO_FLY_CODE;
        }
        let code =
            ((rss_dbm as f64 * 100.0 - self.offset_cdb as f64) / self.step_cdb as f64).round();
        code.clamp(0.0, (NO_FLY_CODE - 1) as f64) as u8
    }

    /// RSS of a code (dBm); NaN for no-fly.
    pub fn decode(&self, code: u8) -> f32 {
        if code == NO_FLY_CODE {
            return f32::NAN;
        }
        (self.offset_cdb as f64 + code as f64 * self.step_cdb as f64) as f32 / 100.0
    }
}

/// One dense layer in f32: `weights` is `outputs × inputs`, row-major.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloatLayer {
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// Weights, row-major.
    pub weights: Vec<f32>,
    /// Biases.
    pub biases: Vec<f32>,
}

/// The float actor mean network: ReLU hidden layers, linear output, tanh applied by `forward`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloatMlp {
    /// Layers.
    pub layers: Vec<FloatLayer>,
}

impl FloatMlp {
    /// He-initialised network of the given widths (`[12, 64, 64, 2]`), seeded.
    pub fn random(widths: &[usize], seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let layers = widths
            .windows(2)
            .map(|w| {
                let (inputs, outputs) = (w[0], w[1]);
                let normal = Normal::new(0.0, (2.0 / inputs as f64).sqrt())
                    .unwrap_or_else(|_| Normal::new(0.0, 0.1).expect("valid"));
                FloatLayer {
                    inputs,
                    outputs,
                    weights: (0..inputs * outputs)
                        .map(|_| normal.sample(&mut rng) as f32)
                        .collect(),
                    biases: (0..outputs)
                        .map(|_| normal.sample(&mut rng) as f32 * 0.1)
                        .collect(),
                }
            })
            .collect();
        FloatMlp { layers }
    }

    /// Activations of every layer (after ReLU for hidden layers; pre-tanh for the last).
    /// # Shapes
    /// `input: [inputs of layer 0]` → one vector per layer.
    pub fn activations(&self, input: &[f32]) -> Vec<Vec<f32>> {
        let mut out = Vec::with_capacity(self.layers.len());
        let mut x = input.to_vec();
        for (k, layer) in self.layers.iter().enumerate() {
            let last = k + 1 == self.layers.len();
            let y: Vec<f32> = (0..layer.outputs)
                .map(|o| {
                    let row = &layer.weights[o * layer.inputs..(o + 1) * layer.inputs];
                    let v = layer.biases[o] + row.iter().zip(&x).map(|(w, x)| w * x).sum::<f32>();
                    if last { v } else { v.max(0.0) }
                })
                .collect();
            out.push(y.clone());
            x = y;
        }
        out
    }

    /// Action tanh(f(x)).
    pub fn forward(&self, input: &[f32]) -> Vec<f32> {
        self.activations(input)
            .pop()
            .unwrap_or_default()
            .into_iter()
            .map(f32::tanh)
            .collect()
    }
}

/// TFLite `QuantizeMultiplier`: `real = m · 2^(shift − 31)` with m ∈ [2^30, 2^31); 0 for 0.
pub fn quantize_multiplier(real: f64) -> (i32, i8) {
    if real <= 0.0 || !real.is_finite() {
        return (0, 0);
    }
    let mut shift = 0i32;
    let mut q = real;
    while q >= 1.0 {
        q /= 2.0;
        shift += 1;
    }
    while q < 0.5 {
        q *= 2.0;
        shift -= 1;
    }
    let mut m = (q * (1u64 << 31) as f64).round() as i64;
    if m == 1i64 << 31 {
        m /= 2;
        shift += 1;
    }
    if shift < -31 {
        return (0, 0);
    }
    (m as i32, shift.min(30) as i8)
}

fn max_abs(values: impl Iterator<Item = f32>) -> f32 {
    values.fold(0.0f32, |m, v| m.max(v.abs()))
}

/// Why an actor cannot be quantised.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum QuantiseError {
    /// The network has no layers.
    #[error("actor has no layers")]
    NoLayers,
    /// The first layer does not take the observation.
    #[error("first layer takes {inputs} inputs, observation has {OBS_LEN}")]
    InputWidth {
        /// The first layer's inputs.
        inputs: usize,
    },
    /// The last layer does not give the two actions.
    #[error("last layer has {outputs} outputs; the actor gives 2 (velocity x, y)")]
    OutputWidth {
        /// The last layer's outputs.
        outputs: usize,
    },
    /// No observations to calibrate the input scales on.
    #[error("calibration set is empty")]
    EmptyCalibration,
}

/// Quantises `mlp` using calibration observations (Q12). Fails on a width mismatch.
pub fn quantise_actor(
    mlp: &FloatMlp,
    calibration_q12: &[[i16; OBS_LEN]],
    format: WeightFormat,
) -> Result<OwnedActor, QuantiseError> {
    let (Some(first), Some(last)) = (mlp.layers.first(), mlp.layers.last()) else {
        return Err(QuantiseError::NoLayers);
    };
    if first.inputs != OBS_LEN {
        return Err(QuantiseError::InputWidth {
            inputs: first.inputs,
        });
    }
    if last.outputs != 2 {
        return Err(QuantiseError::OutputWidth {
            outputs: last.outputs,
        });
    }
    if calibration_q12.is_empty() {
        return Err(QuantiseError::EmptyCalibration);
    }
    let real: Vec<Vec<f32>> = calibration_q12
        .iter()
        .map(|o| o.iter().map(|&q| q as f32 / 4096.0).collect())
        .collect();
    // Per-feature input scales.
    let input_scale: Vec<f32> = (0..OBS_LEN)
        .map(|i| (max_abs(real.iter().map(|x| x[i])) / 127.0).max(1.0 / 4096.0))
        .collect();
    let acts: Vec<Vec<Vec<f32>>> = real.iter().map(|x| mlp.activations(x)).collect();
    let mut layers = Vec::new();
    let mut in_scale_scalar = 1.0f32; // layer 0 folds per-feature scales into its weights
    for (k, layer) in mlp.layers.iter().enumerate() {
        let last = k + 1 == mlp.layers.len();
        let out_range = max_abs(acts.iter().flat_map(|a| a[k].iter().copied()));
        let out_scale = if last {
            out_range.min(PRE_TANH_RANGE)
        } else {
            out_range
        }
        .max(1e-6)
            / 127.0;
        let mut weights = Vec::with_capacity(layer.weights.len());
        let (mut biases, mut multipliers, mut shifts) = (Vec::new(), Vec::new(), Vec::new());
        for o in 0..layer.outputs {
            let row = &layer.weights[o * layer.inputs..(o + 1) * layer.inputs];
            let effective: Vec<f32> = row
                .iter()
                .enumerate()
                .map(|(i, &w)| {
                    if k == 0 {
                        w * input_scale[i]
                    } else {
                        w * in_scale_scalar
                    }
                })
                .collect();
            let w_scale = (max_abs(effective.iter().copied()) / 127.0).max(1e-12);
            weights.extend(
                effective
                    .iter()
                    .map(|&w| (w / w_scale).round().clamp(-127.0, 127.0) as i8),
            );
            let bias = (layer.biases[o] / w_scale).round() as f64;
            biases.push(bias.clamp(-(1 << 28) as f64, (1 << 28) as f64) as i32);
            let (m, s) = quantize_multiplier((w_scale / out_scale) as f64);
            multipliers.push(m);
            shifts.push(s);
        }
        layers.push(OwnedLayer {
            inputs: layer.inputs as u16,
            outputs: layer.outputs as u16,
            weight_format: format,
            weights,
            biases,
            multipliers,
            shifts,
            activation: if last {
                Activation::Linear
            } else {
                Activation::Relu
            },
        });
        in_scale_scalar = out_scale;
    }
    let (input_multipliers, input_shifts) = input_scale
        .iter()
        .map(|&s| quantize_multiplier(1.0 / (4096.0 * s as f64)))
        .unzip();
    let tanh_lut_q15 = (0..256)
        .map(|i| {
            (((i as f64 - 128.0) * in_scale_scalar as f64).tanh() * 32768.0)
                .round()
                .clamp(-32768.0, 32767.0) as i16
        })
        .collect();
    Ok(OwnedActor {
        input_multipliers,
        input_shifts,
        layers,
        tanh_lut_q15,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multiplier_known_values() {
        assert_eq!(quantize_multiplier(0.5), (1 << 30, 0));
        assert_eq!(quantize_multiplier(0.75), (3 << 29, 0));
        assert_eq!(quantize_multiplier(1.0), (1 << 30, 1));
        assert_eq!(quantize_multiplier(1.0 / 32.0), (1 << 30, -4));
        assert_eq!(quantize_multiplier(0.0), (0, 0));
        // Reconstructs within one part in 2^31.
        for real in [0.001234, 0.3, 0.999_999_9, 3.7, 1e-8] {
            let (m, s) = quantize_multiplier(real);
            let back = m as f64 / 2f64.powi(31) * 2f64.powi(s as i32);
            assert!(((back - real) / real).abs() < 1e-9, "{real} → {back}");
        }
    }

    #[test]
    fn ckm_coding_round_trip() {
        let c = CkmCoding::default();
        assert_eq!(c.encode(-150.0), 0);
        assert_eq!(c.encode(-80.26), 139); // (−80.26 + 150) / 0.5 = 139.48
        assert_eq!(c.decode(139), -80.5);
        assert_eq!(c.encode(f32::NAN), NO_FLY_CODE);
        assert_eq!(c.encode(10.0), 254);
        assert_eq!(c.encode(-200.0), 0);
        assert!(c.decode(NO_FLY_CODE).is_nan());
    }
}
