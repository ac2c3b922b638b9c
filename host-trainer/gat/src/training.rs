//! REINFORCE with a greedy-rollout baseline (Kool et al. 2019), seeded and resumable.
//!
//! Each step samples a batch of instances (random depot and targets out of pooled graphs over
//! procedural training cities, random symmetry, random objective), samples one tour per
//! instance from the policy and one greedy tour from the frozen baseline network, and descends
//! mean((cost − baseline cost)·log p(tour)). Costs are the objective divided by the instance's
//! side (see `ckmfly_route::instances` and [`crate::features`]). Until the first baseline update an exponential moving average of
//! the batch cost stands in for the rollout (Kool et al.'s warm-up). Every `epoch_steps` steps
//! the policy's greedy tours on a fixed validation set (cities from seed 500,000) are compared
//! with the baseline's; the baseline takes the policy's weights when it is better by a one-sided
//! paired t-test at 5 %.
//!
//! The artifact folder holds `config.json`, `model.safetensors`, `baseline.safetensors`,
//! `training.json` (steps, wall time, learning curve; `ckmfly train-route` draws it as
//! `learning_curve.png`). Resuming reloads
//! both networks and the step count; Adam's moments restart.

use std::path::Path;
use std::time::Instant;

use burn::config::Config;
use burn::module::Module;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use ckmfly_nn::ModelError;
use ckmfly_nn::weights::WeightsError;
use ckmfly_route::RouteError;
use ckmfly_types::file::{FileAction, FileResult};

use crate::error::GatError;

use crate::features::{feature_batch, node_side_m};
use crate::model::{Decode, Gat, GatConfig};
use ckmfly_nn::weights::{code_commit, load_safetensors, save_safetensors};
use ckmfly_radio::files::write_atomic;
use ckmfly_route::graph::MissionGraph;
use ckmfly_route::instances::{
    VALIDATION_SEED_BASE, graph_pool, sample_instance, sample_objective,
};
use ckmfly_route::objective::{Objective, TourCost};

/// Training settings; every field is saved with the weights.
#[derive(Config, Debug)]
pub struct GatTrainingConfig {
    /// Network.
    pub model: GatConfig,
    /// Optimiser steps in total.
    #[config(default = 2000)]
    pub steps: usize,
    /// Instances per step.
    #[config(default = 64)]
    pub batch: usize,
    /// Nodes per training instance, depot included.
    #[config(default = 21)]
    pub nodes: usize,
    /// Adam learning rate.
    #[config(default = 3e-4)]
    pub learning_rate: f64,
    /// Gradient norm clip.
    #[config(default = 1.0)]
    pub clip_norm: f32,
    /// Seed of weights, instances and samples.
    #[config(default = 0)]
    pub seed: u64,
    /// Procedural training cities (seeds 0..n).
    #[config(default = 64)]
    pub train_maps: usize,
    /// Pooled graphs per training city.
    #[config(default = 8)]
    pub graphs_per_map: usize,
    /// Steps between baseline checks and checkpoints.
    #[config(default = 100)]
    pub epoch_steps: usize,
    /// Validation instances for the baseline check.
    #[config(default = 256)]
    pub validation_instances: usize,
    /// Procedural validation cities the instances are drawn from
    /// ([`VALIDATION_GRAPHS_PER_MAP`] pooled graphs each).
    #[config(default = 8)]
    pub validation_maps: usize,
    /// `git describe` of the code that trained the weights; filled in by [`train`] when not
    /// given.
    #[config(default = "None")]
    pub code_commit: Option<String>,
}

/// One point of the learning curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Steps done.
    pub step: usize,
    /// Mean normalised cost of the sampled training tours over the epoch.
    pub train_cost: f64,
    /// Mean normalised cost of the policy's greedy tours on the validation set.
    pub validation_cost: f64,
    /// Same for the baseline network before this check.
    pub baseline_cost: f64,
    /// Whether the baseline took the policy's weights.
    pub baseline_updated: bool,
}

/// Progress record written beside the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GatTrainingLog {
    /// Steps done.
    pub step: usize,
    /// Wall time spent training, over all sessions (s).
    pub elapsed_s: f64,
    /// Whether the rollout baseline has replaced the warm-up average.
    pub rollout_baseline: bool,
    /// Learning curve.
    pub curve: Vec<CurvePoint>,
}

/// Saves weights atomically.
pub fn save_weights(net: &Gat, path: &Path) -> Result<(), WeightsError> {
    save_safetensors(net, path)
}

/// Loads weights saved by [`save_weights`] into a fresh network of `config` on `device`.
pub fn load_weights(config: &GatConfig, path: &Path, device: &Device) -> Result<Gat, WeightsError> {
    load_safetensors(config.init(device), path, "ckmfly train-route")
}

/// Normalised cost of each tour (objective / instance side).
pub fn normalised_costs(
    graphs: &[MissionGraph],
    objectives: &[Objective],
    tours: &[Vec<usize>],
) -> Vec<f64> {
    graphs
        .iter()
        .zip(objectives)
        .zip(tours)
        .map(|((g, o), t)| TourCost::new(g, *o).value(t) / node_side_m(g))
        .collect()
}

/// Greedy normalised costs of `net` on `set`, in chunks of 64.
pub fn greedy_costs(net: &Gat, set: &[(MissionGraph, Objective)], device: &Device) -> Vec<f64> {
    let mut out = Vec::with_capacity(set.len());
    for chunk in set.chunks(64) {
        let graphs: Vec<MissionGraph> = chunk.iter().map(|(g, _)| g.clone()).collect();
        let objectives: Vec<Objective> = chunk.iter().map(|(_, o)| *o).collect();
        let features = feature_batch(&graphs, &objectives);
        let (tours, _) = net.rollout::<ChaCha8Rng>(&features, Decode::Greedy, device);
        out.extend(normalised_costs(&graphs, &objectives, &tours));
    }
    out
}

/// One-sided paired t statistic of mean(a − b) < 0 (a better) and whether it is significant at
/// 5 % (normal approximation; validation sets hold hundreds of pairs).
pub fn paired_better(a: &[f64], b: &[f64]) -> (f64, bool) {
    let n = a.len().min(b.len());
    if n < 2 {
        return (0.0, false);
    }
    let diffs: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let mean = diffs.iter().sum::<f64>() / n as f64;
    let var = diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = mean / (var / n as f64).sqrt().max(1e-12);
    (t, t < -1.645)
}

/// Pooled graphs per validation city.
pub const VALIDATION_GRAPHS_PER_MAP: usize = 4;

/// The validation set of `config`: `validation_instances` instances of `nodes` nodes over
/// `validation_maps` cities from seed 500,000.
pub fn validation_set(
    config: &GatTrainingConfig,
    seed: u64,
) -> Result<Vec<(MissionGraph, Objective)>, RouteError> {
    let cities = VALIDATION_SEED_BASE..VALIDATION_SEED_BASE + config.validation_maps as u64;
    let pool = graph_pool(cities, VALIDATION_GRAPHS_PER_MAP, seed ^ 0x7A11)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7A12);
    Ok((0..config.validation_instances)
        .map(|_| {
            (
                sample_instance(&pool, config.nodes, &mut rng),
                sample_objective(&mut rng),
            )
        })
        .collect())
}

/// The weights, baseline and log files of a training folder.
fn training_files(out: &Path) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    (
        out.join("model.safetensors"),
        out.join("baseline.safetensors"),
        out.join("training.json"),
    )
}

/// The policy, its greedy-rollout baseline and the log: read back from `out` to resume (the
/// saved network must match `config`'s), else freshly seeded.
fn start_or_resume(
    config: &GatTrainingConfig,
    out: &Path,
    resume: bool,
    device: &Device,
) -> Result<(Gat, Gat, GatTrainingLog), GatError> {
    let (weights, baseline_path, log_path) = training_files(out);
    Ok(if resume && weights.exists() {
        let config_path = out.join("config.json");
        let saved = GatTrainingConfig::load(&config_path)
            .map_err(|e| ModelError::config(config_path.clone(), e, None))?;
        if saved.model.embed != config.model.embed
            || saved.model.layers != config.model.layers
            || saved.model.heads != config.model.heads
        {
            return Err(ModelError::DifferentNetwork(out.to_path_buf()).into());
        }
        let log: GatTrainingLog = ckmfly_types::file::read_json(&log_path, "training log")?;
        let net = load_weights(&config.model, &weights, device)?;
        let baseline = load_weights(&config.model, &baseline_path, &Device::flex())?;
        (net, baseline, log)
    } else {
        let net = ckmfly_nn::seeded::init_seeded(device, config.seed, || config.model.init(device));
        let baseline = net.valid();
        (
            net,
            baseline,
            GatTrainingLog {
                step: 0,
                elapsed_s: 0.0,
                rollout_baseline: false,
                curve: Vec::new(),
            },
        )
    })
}

/// Step `step`'s instances and objectives, with the generator the step samples tours from.
/// Seeded per step, so a resumed run draws what an uninterrupted one would have.
fn training_batch(
    config: &GatTrainingConfig,
    pool: &[MissionGraph],
    step: usize,
) -> (Vec<MissionGraph>, Vec<Objective>, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(
        config
            .seed
            .wrapping_mul(1_000_003)
            .wrapping_add(step as u64),
    );
    let graphs: Vec<MissionGraph> = (0..config.batch)
        .map(|_| sample_instance(pool, config.nodes, &mut rng))
        .collect();
    let objectives: Vec<Objective> = (0..config.batch)
        .map(|_| sample_objective(&mut rng))
        .collect();
    (graphs, objectives, rng)
}

/// The greedy policy `current` against the `baseline` on the validation set: the mean costs of
/// both and whether the baseline is replaced (the policy is better by the paired test, or, while
/// the baseline is still the moving average, better on average).
fn against_baseline(
    current: &Gat,
    baseline: &Gat,
    validation: &[(MissionGraph, Objective)],
    device: &Device,
    rollout_baseline: bool,
) -> (f64, f64, bool) {
    let policy = greedy_costs(current, validation, device);
    let base = greedy_costs(baseline, validation, device);
    let (_, better) = paired_better(&policy, &base);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let update = better || !rollout_baseline && mean(&policy) < mean(&base);
    (mean(&policy), mean(&base), update)
}

/// Refuses settings training cannot honour: training cities reaching the validation ones, too
/// few nodes, an empty batch, epoch or validation pool.
fn check_config(config: &GatTrainingConfig) -> Result<(), ModelError> {
    if config.train_maps as u64 > VALIDATION_SEED_BASE {
        let rule = "would reach the validation cities";
        return Err(ModelError::setting("train_maps", config.train_maps, rule));
    }
    for (name, value, least) in [
        ("nodes", config.nodes, 3),
        ("batch", config.batch, 1),
        ("epoch_steps", config.epoch_steps, 1),
        ("validation_maps", config.validation_maps, 1),
    ] {
        if value < least {
            return Err(ModelError::setting(
                name,
                value,
                format!("must be ≥ {least}"),
            ));
        }
    }
    Ok(())
}

/// Trains (or resumes) into `out`. `on_step(step, mean sampled cost)` reports progress.
pub fn train(
    config: &GatTrainingConfig,
    out: &Path,
    resume: bool,
    mut on_step: impl FnMut(usize, f64),
) -> Result<GatTrainingLog, GatError> {
    check_config(config)?;
    std::fs::create_dir_all(out).file(FileAction::CreatingFolder, out)?;
    let device = Device::flex().autodiff();
    let (weights, baseline_path, log_path) = training_files(out);
    let (mut net, mut baseline, mut log) = start_or_resume(config, out, resume, &device)?;
    let mut recorded = config.clone();
    if recorded.code_commit.is_none() {
        recorded.code_commit = code_commit(40);
    }
    write_atomic(&out.join("config.json"), recorded.to_string().as_bytes())?;
    let pool = graph_pool(
        0..config.train_maps as u64,
        config.graphs_per_map,
        config.seed,
    )?;
    let validation = validation_set(config, 0)?;
    let mut optimizer = AdamConfig::new()
        .with_grad_clipping(Some(GradientClippingConfig::Norm(config.clip_norm)))
        .init();
    let started = Instant::now();
    let elapsed_before = log.elapsed_s;
    let mut average = None::<f64>;
    let (mut epoch_sum, mut epoch_n) = (0.0, 0usize);
    let inference = Device::flex();
    while log.step < config.steps {
        let (graphs, objectives, mut rng) = training_batch(config, &pool, log.step);
        let features = feature_batch(&graphs, &objectives);
        let (tours, log_prob) = net.rollout(&features, Decode::Sample(&mut rng), &device);
        let costs = normalised_costs(&graphs, &objectives, &tours);
        let mean_cost = costs.iter().sum::<f64>() / costs.len() as f64;
        let reference: Vec<f64> = if log.rollout_baseline {
            let (base_tours, _) =
                baseline.rollout::<ChaCha8Rng>(&features, Decode::Greedy, &inference);
            normalised_costs(&graphs, &objectives, &base_tours)
        } else {
            let a = average.map_or(mean_cost, |a| 0.8 * a + 0.2 * mean_cost);
            average = Some(a);
            vec![a; costs.len()]
        };
        let advantage: Vec<f32> = costs
            .iter()
            .zip(&reference)
            .map(|(c, r)| (c - r) as f32)
            .collect();
        let advantage = Tensor::<1>::from_data(TensorData::new(advantage, [config.batch]), &device);
        let loss = (advantage * log_prob).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optimizer.step(config.learning_rate, net, grads);
        log.step += 1;
        epoch_sum += mean_cost;
        epoch_n += 1;
        on_step(log.step, mean_cost);
        if log.step % config.epoch_steps == 0 || log.step == config.steps {
            let current = net.valid();
            let (validation_cost, baseline_cost, update) = against_baseline(
                &current,
                &baseline,
                &validation,
                &inference,
                log.rollout_baseline,
            );
            log.curve.push(CurvePoint {
                step: log.step,
                train_cost: epoch_sum / epoch_n.max(1) as f64,
                validation_cost,
                baseline_cost,
                baseline_updated: update,
            });
            (epoch_sum, epoch_n) = (0.0, 0);
            if update {
                baseline = current;
                log.rollout_baseline = true;
            }
            log.elapsed_s = elapsed_before + started.elapsed().as_secs_f64();
            save_weights(&net, &weights)?;
            save_weights(&baseline, &baseline_path)?;
            write_atomic(&log_path, ckmfly_types::file::json_pretty(&log).as_bytes())?;
        }
    }
    Ok(log)
}
