//! Seeded, resumable training of the CKM UNet, as a DDPM denoiser or as a plain regressor.
//!
//! The artifact folder holds `config.json` (the [`TrainingConfig`]), `model.safetensors`
//! (weights, written atomically at every checkpoint) and `training.json` (steps done, loss
//! curve, wall time). Resuming reloads the weights and the step count; Adam's moments restart.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, bail};
use burn::config::Config;
use burn::optim::{AdamConfig, GradientsParams};
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::data::{Batch, draw_batch, procedural_map};
use super::model::{Unet, UnetConfig};
use super::schedule::{Schedule, T};
use crate::export::files::write_atomic;
use crate::radio::map::RadioMap;

/// What the network learns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Objective {
    /// ε-prediction (DDPM).
    Diffusion,
    /// The clean map from the condition alone (t = 0, x_t channel zero).
    Regression,
}

/// Training settings; every field is saved with the weights.
#[derive(Config, Debug)]
pub struct TrainingConfig {
    /// Objective.
    pub objective: Objective,
    /// Optimiser steps in total.
    #[config(default = 3000)]
    pub steps: usize,
    /// Maps per step.
    #[config(default = 8)]
    pub batch: usize,
    /// Adam learning rate.
    #[config(default = 1e-3)]
    pub learning_rate: f64,
    /// Seed of weights, batches and noise.
    #[config(default = 0)]
    pub seed: u64,
    /// Procedural training cities (seeds 0..n; evaluation uses seeds ≥ 1,000,000).
    #[config(default = 256)]
    pub train_maps: usize,
    /// Steps between checkpoints.
    #[config(default = 200)]
    pub checkpoint_every: usize,
    /// Network.
    pub model: UnetConfig,
}

/// Progress record written beside the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingLog {
    /// Steps done.
    pub step: usize,
    /// (step, mean loss over the previous interval).
    pub loss_curve: Vec<(usize, f64)>,
    /// Wall time spent training, over all sessions (s).
    pub elapsed_s: f64,
}

fn tensor4(values: Vec<f32>, shape: [usize; 4], device: &Device) -> Tensor<4> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// Loss of one batch (free cells only) for `objective`.
pub fn batch_loss(
    net: &Unet,
    batch: &Batch,
    objective: Objective,
    schedule: &Schedule,
    rng: &mut impl Rng,
    device: &Device,
) -> Tensor<1> {
    let n = (batch.x0.len() / batch.size.max(1)) as f64;
    let side = n.sqrt() as usize;
    let b = batch.size;
    let x0 = tensor4(batch.x0.clone(), [b, 1, side, side], device);
    let cond = tensor4(batch.condition.clone(), [b, 3, side, side], device);
    let free = tensor4(batch.free.clone(), [b, 1, side, side], device);
    let free_total = free.clone().sum();
    match objective {
        Objective::Diffusion => {
            let t: Vec<usize> = (0..b).map(|_| rng.random_range(0..T)).collect();
            let sa: Vec<f32> = t
                .iter()
                .map(|&t| schedule.alpha_bar[t].sqrt() as f32)
                .collect();
            let sb: Vec<f32> = t
                .iter()
                .map(|&t| (1.0 - schedule.alpha_bar[t]).sqrt() as f32)
                .collect();
            let noise: Vec<f32> = (0..batch.x0.len())
                .map(|_| rand_distr::Distribution::sample(&rand_distr::StandardNormal, rng))
                .collect();
            let eps = tensor4(noise, [b, 1, side, side], device);
            let sa = tensor4(sa, [b, 1, 1, 1], device);
            let sb = tensor4(sb, [b, 1, 1, 1], device);
            let x_t = x0 * sa + eps.clone() * sb;
            let t_f: Vec<f32> = t.iter().map(|&t| t as f32).collect();
            let pred = net.forward(
                Tensor::cat(vec![x_t, cond], 1),
                Tensor::from_floats(t_f.as_slice(), device),
            );
            ((pred - eps).powf_scalar(2.0) * free).sum() / free_total
        }
        Objective::Regression => {
            let zeros = Tensor::zeros([b, 1, side, side], device);
            let pred = net.forward(
                Tensor::cat(vec![zeros, cond], 1),
                Tensor::zeros([b], device),
            );
            ((pred - x0).powf_scalar(2.0) * free).sum() / free_total
        }
    }
}

/// Saves weights atomically.
pub fn save_weights(net: &Unet, path: &Path) -> anyhow::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let mut store = SafetensorsStore::from_file(Path::new(&tmp));
    net.save_into(&mut store)
        .map_err(|e| anyhow::anyhow!("saving weights: {e:?}"))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))
}

/// Loads weights saved by [`save_weights`] into a fresh network of `config` on `device`.
pub fn load_weights(config: &UnetConfig, path: &Path, device: &Device) -> anyhow::Result<Unet> {
    if !path.exists() {
        bail!(
            "no weights at {} (train with `ckmfly train-ckm`)",
            path.display()
        );
    }
    let mut net = config.init(device);
    let mut store = SafetensorsStore::from_file(path);
    net.load_from(&mut store)
        .map_err(|e| anyhow::anyhow!("loading {}: {e:?}", path.display()))?;
    Ok(net)
}

/// The training cities.
pub fn training_maps(count: usize) -> Vec<RadioMap> {
    (0..count as u64).map(procedural_map).collect()
}

/// Trains (or resumes) into `out`. `on_step(step, loss)` reports progress.
pub fn train(
    config: &TrainingConfig,
    out: &Path,
    resume: bool,
    mut on_step: impl FnMut(usize, f64),
) -> anyhow::Result<TrainingLog> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let device = Device::flex().autodiff();
    let weights = out.join("model.safetensors");
    let log_path = out.join("training.json");
    let (mut net, mut log) = if resume && weights.exists() {
        let saved: TrainingConfig = TrainingConfig::load(out.join("config.json"))
            .map_err(|e| anyhow::anyhow!("reading config.json: {e}"))?;
        if saved.objective != config.objective
            || saved.model.base_channels != config.model.base_channels
        {
            bail!(
                "{} holds a different model ({:?}, width {}); use another --out",
                out.display(),
                saved.objective,
                saved.model.base_channels
            );
        }
        let log: TrainingLog =
            serde_json::from_slice(&std::fs::read(&log_path).context("reading training.json")?)
                .context("parsing training.json")?;
        (load_weights(&config.model, &weights, &device)?, log)
    } else {
        (
            config.model.init(&device),
            TrainingLog {
                step: 0,
                loss_curve: Vec::new(),
                elapsed_s: 0.0,
            },
        )
    };
    write_atomic(&out.join("config.json"), config.to_string().as_bytes())?;
    let maps = training_maps(config.train_maps);
    let schedule = Schedule::default();
    // Seeded per step, so a resumed run draws what an uninterrupted one would have.
    let mut optimizer = AdamConfig::new().init();
    let started = Instant::now();
    let elapsed_before = log.elapsed_s;
    let (mut interval_sum, mut interval_n) = (0.0, 0usize);
    while log.step < config.steps {
        let mut rng = ChaCha8Rng::seed_from_u64(
            config
                .seed
                .wrapping_mul(1_000_003)
                .wrapping_add(log.step as u64),
        );
        let batch = draw_batch(&maps, config.batch, &mut rng);
        let loss = batch_loss(&net, &batch, config.objective, &schedule, &mut rng, &device);
        let value = loss.clone().into_scalar::<f32>() as f64;
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optimizer.step(config.learning_rate, net, grads);
        log.step += 1;
        interval_sum += value;
        interval_n += 1;
        on_step(log.step, value);
        if log.step % config.checkpoint_every == 0 || log.step == config.steps {
            log.loss_curve
                .push((log.step, interval_sum / interval_n.max(1) as f64));
            (interval_sum, interval_n) = (0.0, 0);
            log.elapsed_s = elapsed_before + started.elapsed().as_secs_f64();
            save_weights(&net, &weights)?;
            write_atomic(&log_path, serde_json::to_string_pretty(&log)?.as_bytes())?;
        }
    }
    Ok(log)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_training_lowers_the_loss_and_resumes() {
        let dir = std::env::temp_dir().join(format!("ckmfly-train-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let config = TrainingConfig::new(
            Objective::Regression,
            UnetConfig::new().with_base_channels(8),
        )
        .with_steps(30)
        .with_batch(2)
        .with_train_maps(4)
        .with_checkpoint_every(15)
        .with_learning_rate(3e-3);
        let mut losses = Vec::new();
        let log = train(&config, &dir, false, |_, l| losses.push(l)).unwrap();
        assert_eq!(log.step, 30);
        let first: f64 = losses[..5].iter().sum::<f64>() / 5.0;
        let last: f64 = losses[25..].iter().sum::<f64>() / 5.0;
        assert!(last < 0.7 * first, "loss {first} → {last}");
        // Resume to 36 steps: continues from the checkpoint.
        let more = TrainingConfig {
            steps: 36,
            ..config
        };
        let log = train(&more, &dir, true, |_, _| {}).unwrap();
        assert_eq!((log.step, log.loss_curve.len()), (36, 3));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn tiny_diffusion_training_lowers_the_loss() {
        let dir = std::env::temp_dir().join(format!("ckmfly-ddpm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let config = TrainingConfig::new(
            Objective::Diffusion,
            UnetConfig::new().with_base_channels(8),
        )
        .with_steps(40)
        .with_batch(2)
        .with_train_maps(4)
        .with_checkpoint_every(40)
        .with_learning_rate(3e-3);
        let mut losses = Vec::new();
        train(&config, &dir, false, |_, l| losses.push(l)).unwrap();
        // ε-prediction starts near 1 (predicting 0 gives E[ε²] = 1) and must fall below it.
        let last: f64 = losses[30..].iter().sum::<f64>() / 10.0;
        assert!(last < 0.8, "last losses {:?}", &losses[30..]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
