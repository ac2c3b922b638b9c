//! Networks: the actor the aircraft flies and the twin Q critics that train it.
//!
//! - Actor: obs (12) → ReLU 64 → ReLU 64 → mean (2) and log σ (2). The flight network is the
//!   mean path with tanh (exported to int8); log σ only drives exploration in training. log σ is
//!   squashed into [−5, 2] by a scaled tanh (as CleanRL does) so its gradient never vanishes
//!   at a hard clip.
//! - Sample: u = μ + σ·ε, a = tanh(u), log π(a) = Σ [log N(ε) − log σ − log(1 − tanh²u)], with
//!   log(1 − tanh²u) = 2(ln 2 − u − softplus(−2u)) (exact, stable for large |u|).
//! - Critic: [obs, action] (14) → ReLU 256 → ReLU 256 → Q; two of them, each with a target copy
//!   moved by Polyak averaging θ' ← τθ + (1 − τ)θ'.

use crate::error::SacError;
use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{relu, softplus, tanh};
use burn::tensor::{Device, Tensor};
use ckmfly_nn::ModelError;
use ckmfly_shared::observation::OBS_LEN;

use ckmfly_package::quantise::{FloatLayer, FloatMlp};

/// Lower end of log σ.
pub const LOG_STD_MIN: f64 = -5.0;
/// Upper end of log σ.
pub const LOG_STD_MAX: f64 = 2.0;
/// Action dimensions.
pub const ACTION_LEN: usize = 2;

/// Network widths.
#[derive(Config, Debug, PartialEq)]
pub struct SacModelConfig {
    /// Actor hidden width (both layers).
    #[config(default = 64)]
    pub actor_hidden: usize,
    /// Critic hidden width (both layers).
    #[config(default = 256)]
    pub critic_hidden: usize,
}

/// Tanh-squashed Gaussian actor.
#[derive(Module, Debug)]
pub struct Actor {
    hidden1: Linear,
    hidden2: Linear,
    mean: Linear,
    log_std: Linear,
}

/// One Q network.
#[derive(Module, Debug)]
pub struct Critic {
    pub hidden1: Linear,
    pub hidden2: Linear,
    pub out: Linear,
}

/// Two critics trained together (one optimiser).
#[derive(Module, Debug)]
pub struct TwinCritic {
    /// Q1.
    pub q1: Critic,
    /// Q2.
    pub q2: Critic,
}

impl SacModelConfig {
    /// Fresh actor.
    pub fn actor(&self, device: &Device) -> Actor {
        let h = self.actor_hidden;
        Actor {
            hidden1: LinearConfig::new(OBS_LEN, h).init(device),
            hidden2: LinearConfig::new(h, h).init(device),
            mean: LinearConfig::new(h, ACTION_LEN).init(device),
            log_std: LinearConfig::new(h, ACTION_LEN).init(device),
        }
    }

    /// Fresh twin critic.
    pub fn critic(&self, device: &Device) -> TwinCritic {
        let h = self.critic_hidden;
        let one = || Critic {
            hidden1: LinearConfig::new(OBS_LEN + ACTION_LEN, h).init(device),
            hidden2: LinearConfig::new(h, h).init(device),
            out: LinearConfig::new(h, 1).init(device),
        };
        TwinCritic {
            q1: one(),
            q2: one(),
        }
    }
}

/// log(1 − tanh²(u)), exact and stable.
pub fn log_one_minus_tanh_sq(u: Tensor<2>) -> Tensor<2> {
    (softplus(u.clone().mul_scalar(-2.0), 1.0) + u)
        .neg()
        .add_scalar(std::f64::consts::LN_2)
        .mul_scalar(2.0)
}

impl Actor {
    /// Mean and log σ before the squash.
    /// # Shapes
    /// `obs: [batch, 12]` → `([batch, 2], [batch, 2])`.
    pub fn forward(&self, obs: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let h = relu(self.hidden1.forward(obs));
        let h = relu(self.hidden2.forward(h));
        let mean = self.mean.forward(h.clone());
        let log_std = tanh(self.log_std.forward(h))
            .add_scalar(1.0)
            .mul_scalar(0.5 * (LOG_STD_MAX - LOG_STD_MIN))
            .add_scalar(LOG_STD_MIN);
        (mean, log_std)
    }

    /// Reparameterised sample a = tanh(μ + σ·ε) and log π(a).
    /// # Shapes
    /// `obs: [batch, 12]`, `noise: [batch, 2]` (standard normal) → `([batch, 2], [batch, 1])`.
    pub fn sample(&self, obs: Tensor<2>, noise: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let (mean, log_std) = self.forward(obs);
        let u = mean + log_std.clone().exp() * noise.clone();
        let gaussian = (noise.powf_scalar(2.0).mul_scalar(-0.5) - log_std)
            .sub_scalar(0.5 * (2.0 * std::f64::consts::PI).ln());
        let log_prob = (gaussian - log_one_minus_tanh_sq(u.clone())).sum_dim(1);
        (tanh(u), log_prob)
    }

    /// Deterministic action tanh(μ) (what the aircraft flies).
    /// # Shapes
    /// `obs: [batch, 12]` → `[batch, 2]`.
    pub fn act_deterministic(&self, obs: Tensor<2>) -> Tensor<2> {
        tanh(self.forward(obs).0)
    }

    /// The mean path as a float MLP (12-h-h-2), the network the int8 export quantises.
    pub fn to_float_mlp(&self) -> Result<FloatMlp, SacError> {
        let layers = [&self.hidden1, &self.hidden2, &self.mean]
            .into_iter()
            .map(float_layer)
            .collect::<Result<Vec<_>, SacError>>()?;
        Ok(FloatMlp { layers })
    }
}

/// burn's `[inputs, outputs]` weight → row-major `outputs × inputs`.
fn float_layer(linear: &Linear) -> Result<FloatLayer, SacError> {
    let [inputs, outputs] = linear.weight.val().dims();
    let w: Vec<f32> = linear
        .weight
        .val()
        .into_data()
        .try_into_vec()
        .map_err(|e| ModelError::burn("reading weights", e))?;
    let biases: Vec<f32> = match &linear.bias {
        Some(b) => b
            .val()
            .into_data()
            .try_into_vec()
            .map_err(|e| ModelError::burn("reading biases", e))?,
        None => vec![0.0; outputs],
    };
    let mut weights = vec![0.0; inputs * outputs];
    for i in 0..inputs {
        for o in 0..outputs {
            weights[o * inputs + i] = w[i * outputs + o];
        }
    }
    Ok(FloatLayer {
        inputs,
        outputs,
        weights,
        biases,
    })
}

impl Critic {
    /// Q(s, a).
    /// # Shapes
    /// `obs: [batch, 12]`, `action: [batch, 2]` → `[batch, 1]`.
    pub fn forward(&self, obs: Tensor<2>, action: Tensor<2>) -> Tensor<2> {
        let x = Tensor::cat(vec![obs, action], 1);
        let h = relu(self.hidden1.forward(x));
        let h = relu(self.hidden2.forward(h));
        self.out.forward(h)
    }
}

/// θ' ← τθ + (1 − τ)θ' for one layer (`target` and `online` on the same device).
fn soft_update_linear(target: Linear, online: &Linear, tau: f64) -> Linear {
    let mix = |t: Tensor<2>, o: Tensor<2>| o.mul_scalar(tau) + t.mul_scalar(1.0 - tau);
    let weight = Param::from_tensor(mix(target.weight.val(), online.weight.val()));
    let bias = match (target.bias, &online.bias) {
        (Some(t), Some(o)) => Some(Param::from_tensor(
            o.val().mul_scalar(tau) + t.val().mul_scalar(1.0 - tau),
        )),
        (t, _) => t,
    };
    Linear { weight, bias }
}

impl Critic {
    fn soft_update(self, online: &Critic, tau: f64) -> Critic {
        Critic {
            hidden1: soft_update_linear(self.hidden1, &online.hidden1, tau),
            hidden2: soft_update_linear(self.hidden2, &online.hidden2, tau),
            out: soft_update_linear(self.out, &online.out, tau),
        }
    }
}

impl TwinCritic {
    /// min(Q1, Q2).
    /// # Shapes
    /// `obs: [batch, 12]`, `action: [batch, 2]` → `[batch, 1]`.
    pub fn min_q(&self, obs: Tensor<2>, action: Tensor<2>) -> Tensor<2> {
        self.q1
            .forward(obs.clone(), action.clone())
            .min_pair(self.q2.forward(obs, action))
    }

    /// Polyak step of this target toward `online` (an inference copy of the trained critic).
    pub fn soft_update(self, online: &TwinCritic, tau: f64) -> TwinCritic {
        TwinCritic {
            q1: self.q1.soft_update(&online.q1, tau),
            q2: self.q2.soft_update(&online.q2, tau),
        }
    }
}
