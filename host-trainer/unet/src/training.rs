//! Seeded, resumable training of the CKM UNet, as a DDPM denoiser or as a plain regressor.
//!
//! The artifact folder holds `config.json` (the [`TrainingConfig`]), `model.safetensors`
//! (weights, written atomically at every checkpoint) and `training.json` (steps done, loss
//! curve, wall time) and `resume/` (the weights with their parameter ids and Adam's state, as
//! burnpack files). Resuming from `resume/` continues exactly: the same weights come out as from
//! an uninterrupted run (tested); a folder without it resumes from the weights with fresh moments.

use std::path::Path;
use std::time::Instant;

use burn::config::Config;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::{Device, Tensor, TensorData};
use ckmfly_nn::ModelError;
use ckmfly_nn::weights::WeightsError;
use ckmfly_types::file::{FileAction, FileResult};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::UnetError;
use crate::model::{Unet, UnetConfig};
use crate::schedule::{Schedule, T};
use ckmfly_ckm::data::{Batch, RSS_SCALE_DB, VALIDATION_SEED_BASE, draw_batch};
use ckmfly_ckm::geo_pool::{GeoPool, PoolSettings, procedural_map_with_geometry};
use ckmfly_ckm::geometry::GeoInputs;
use ckmfly_ckm::measure::MeasurementNoise;
use ckmfly_nn::weights::{code_commit, load_safetensors, save_safetensors};
use ckmfly_radio::files::write_atomic;
use ckmfly_radio::map::RadioMap;
use ckmfly_radio::procedural::{Cities, procedural_map};

/// What the network learns.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[strum(serialize_all = "kebab-case")]
pub enum Objective {
    /// ε-prediction (DDPM, Ho et al. 2020).
    Diffusion,
    /// v-prediction (Salimans & Ho 2022): v = √ᾱ_t·ε − √(1−ᾱ_t)·x₀. At high noise the target is
    /// −x₀, so the network learns the regression map there instead of amplifying ε errors by
    /// 1/√ᾱ_t as ε-prediction does.
    VDiffusion,
    /// The clean map from the condition alone (t = 0, x_t channel zero).
    Regression,
    /// The correction to trend+kriging from the measurements and the city's geometry
    /// ([`ckmfly_ckm::geo_pool`]): t = 0, [`ckmfly_ckm::geo_pool::GEO_CHANNELS`] inputs, output layer zero at start.
    #[strum(serialize = "geo")]
    GeoResidual,
    /// [`Objective::GeoResidual`] with a second output, a per-cell spread (heteroscedastic
    /// head): the correction trained on squared error as before, the spread on the Gaussian
    /// likelihood of the correction's error ([`crate::spread::spread_db`]).
    #[strum(serialize = "geo-spread")]
    GeoSpread,
}

impl Objective {
    /// Network input channels.
    pub fn input_channels(self) -> usize {
        if self.is_geo() {
            ckmfly_ckm::geo_pool::GEO_CHANNELS
        } else {
            crate::model::IN_CHANNELS
        }
    }

    /// Network output channels.
    pub fn output_channels(self) -> usize {
        match self {
            Objective::GeoSpread => 2,
            _ => 1,
        }
    }

    /// Whether the model corrects trend+kriging given the city's geometry.
    pub fn is_geo(self) -> bool {
        matches!(self, Objective::GeoResidual | Objective::GeoSpread)
    }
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
    /// Learning rate at the last step as a fraction of `learning_rate` (cosine decay in between).
    #[config(default = 1.0)]
    pub final_lr_fraction: f64,
    /// Training folder whose weights initialised this run (None: random initialisation).
    #[config(default = "None")]
    pub init_from: Option<String>,
    /// Grid rows of the training maps (the procedural cities'); inference on another grid is
    /// refused.
    #[config(default = 64)]
    pub grid_rows: usize,
    /// Grid columns of the training maps.
    #[config(default = 64)]
    pub grid_cols: usize,
    /// Cell size of the training maps (m).
    #[config(default = 8.0)]
    pub cell_m: f64,
    /// Normalisation the network was trained with: value = (dBm − centre) / scale. Loading
    /// refuses other values than the code's.
    #[config(default = -85.0)]
    pub rss_centre_dbm: f64,
    /// Normalisation scale (dB).
    #[config(default = 25.0)]
    pub rss_scale_db: f64,
    /// Measurement noise σ range on the training observations (dB; geometry model).
    #[config(default = "[0.0, 0.0]")]
    pub noise_db: [f64; 2],
    /// GNSS error per axis on the training observations (m; geometry model).
    #[config(default = 0.0)]
    pub gnss_sigma_m: f64,
    /// Precomputed training examples (geometry model).
    #[config(default = 4000)]
    pub pool_samples: usize,
    /// Share of flight-path masks in the training observations (geometry model; the sparse
    /// models draw 30 %).
    #[config(default = 0.3)]
    pub path_share: f64,
    /// Stop after this many steps of the `steps`-long schedule (early stopping chosen on
    /// validation; a later `--resume` without it continues the same schedule).
    #[config(default = "None")]
    pub stop_after: Option<usize>,
    /// Folder of ray-traced maps with their geometry (`.npy`, `meta.json`, `heights/`, as the
    /// fixtures) whose maps join the procedural ones in the geometry model's training pool.
    #[config(default = "None")]
    pub train_fixtures: Option<String>,
    /// Share of the pool's examples drawn from the procedural cities when `train_fixtures` adds
    /// ray-traced maps (None: every map equally likely, so the larger set dominates).
    #[config(default = "None")]
    pub procedural_share: Option<f64>,
    /// Procedural city distribution of the training maps.
    #[config(default = "Cities::Classic")]
    pub cities: Cities,
    /// `git describe` of the code that trained it (`-dirty` with uncommitted changes).
    #[config(default = "None")]
    pub code_commit: Option<String>,
    /// Network.
    pub model: UnetConfig,
}

impl TrainingConfig {
    /// The measurement model of the training observations.
    pub fn measurement_noise(&self) -> MeasurementNoise {
        MeasurementNoise {
            noise_db: self.noise_db,
            gnss_sigma_m: self.gnss_sigma_m,
        }
    }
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

/// A `[n, c, h, w]` tensor of `values` on `device`.
pub fn tensor4(values: Vec<f32>, shape: [usize; 4], device: &Device) -> Tensor<4> {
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
    let cond = tensor4(
        batch.condition.clone(),
        [b, batch.condition_channels, side, side],
        device,
    );
    let free = tensor4(batch.free.clone(), [b, 1, side, side], device);
    let free_total = free.clone().sum();
    match objective {
        Objective::Diffusion | Objective::VDiffusion => {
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
            let x_t = x0.clone() * sa.clone() + eps.clone() * sb.clone();
            let target = match objective {
                Objective::VDiffusion => eps * sa - x0 * sb,
                _ => eps,
            };
            let t_f: Vec<f32> = t.iter().map(|&t| t as f32).collect();
            let pred = net.forward(
                Tensor::cat(vec![x_t, cond], 1),
                Tensor::from_floats(t_f.as_slice(), device),
            );
            ((pred - target).powf_scalar(2.0) * free).sum() / free_total
        }
        Objective::Regression => {
            let zeros = Tensor::zeros([b, 1, side, side], device);
            let pred = net.forward(
                Tensor::cat(vec![zeros, cond], 1),
                Tensor::zeros([b], device),
            );
            ((pred - x0).powf_scalar(2.0) * free).sum() / free_total
        }
        Objective::GeoResidual => {
            let pred = net.forward(cond, Tensor::zeros([b], device));
            ((pred - x0).powf_scalar(2.0) * free).sum() / free_total.clamp_min(1.0)
        }
        Objective::GeoSpread => {
            let pred = net.forward(cond, Tensor::zeros([b], device));
            let correction = pred.clone().narrow(1, 0, 1);
            let log_spread = crate::spread::log_spread(pred.narrow(1, 1, 1));
            let squared = (correction.clone() - x0.clone()).powf_scalar(2.0);
            // The spread learns the error of the correction as it is: no gradient from the
            // likelihood into the correction, which keeps the squared-error objective.
            let residual = x0 - correction.detach();
            let spread = log_spread.clone().exp() * (crate::spread::SPREAD_BASE_DB / RSS_SCALE_DB);
            let nll = (residual / spread).powf_scalar(2.0) * 0.5 + log_spread;
            let total = free_total.clamp_min(1.0);
            (squared * free.clone()).sum() / total.clone()
                + (nll * free).sum() / total * crate::spread::SPREAD_LOSS_WEIGHT
        }
    }
}

/// Saves weights atomically.
pub fn save_weights(net: &Unet, path: &Path) -> Result<(), WeightsError> {
    save_safetensors(net, path)
}

/// Loads weights saved by [`save_weights`] into a fresh network of `config` on `device`.
pub fn load_weights(
    config: &UnetConfig,
    path: &Path,
    device: &Device,
) -> Result<Unet, WeightsError> {
    load_safetensors(config.init(device), path, "ckmfly train-ckm")
}

/// Cosine decay from `learning_rate` at step 0 to `learning_rate·final_lr_fraction` at `steps`.
pub fn learning_rate_at(config: &TrainingConfig, step: usize) -> f64 {
    let progress = (step as f64 / config.steps.max(1) as f64).min(1.0);
    let fraction = config.final_lr_fraction
        + (1.0 - config.final_lr_fraction) * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos());
    config.learning_rate * fraction
}

/// Random weights, or those of `config.init_from` (same width). Starting a v-prediction model from
/// a regression model negates the output layer: at high noise v ≈ −x₀, so the regressor's
/// features carry over with the sign the new target needs.
pub fn initial_network(config: &TrainingConfig, device: &Device) -> Result<Unet, UnetError> {
    let Some(source) = &config.init_from else {
        let net = ckmfly_nn::seeded::init_seeded(device, config.seed, || config.model.init(device));
        return Ok(if config.objective.is_geo() {
            net.with_zero_output()
        } else {
            net
        });
    };
    let source = Path::new(source);
    let source_config = source.join("config.json");
    let saved = TrainingConfig::load(&source_config)
        .map_err(|e| ModelError::config(source_config.clone(), e, None))?;
    let init_from = |why: String| UnetError::InitFrom {
        path: source.to_path_buf(),
        why,
    };
    if saved.model.base_channels != config.model.base_channels
        || saved.model.time_features != config.model.time_features
    {
        return Err(init_from(format!(
            "width {} / time features {}, this run wants {} / {}",
            saved.model.base_channels,
            saved.model.time_features,
            config.model.base_channels,
            config.model.time_features
        )));
    }
    let net = load_weights(&saved.model, &source.join("model.safetensors"), device)?;
    let grows_a_spread_head =
        saved.objective == Objective::GeoResidual && config.objective == Objective::GeoSpread;
    if !(saved.objective == config.objective
        || grows_a_spread_head
        || (saved.objective == Objective::Regression && config.objective == Objective::VDiffusion))
    {
        return Err(init_from(format!(
            "a {} model cannot start a {} run",
            saved.objective, config.objective
        )));
    }
    Ok(
        if saved.objective == Objective::Regression && config.objective == Objective::VDiffusion {
            net.with_negated_output()
        } else if grows_a_spread_head {
            net.with_spread_head()
        } else {
            net
        },
    )
}

/// The training cities.
pub fn training_maps(count: usize) -> Vec<RadioMap> {
    (0..count as u64).map(procedural_map).collect()
}

/// The training cities with their geometry (the geometry model's).
pub fn training_maps_with_geometry(count: usize, cities: Cities) -> Vec<(RadioMap, GeoInputs)> {
    (0..count as u64)
        .map(|seed| procedural_map_with_geometry(cities, seed))
        .collect()
}

/// The maps of a fixtures folder with their geometry, none without a folder.
pub fn fixture_maps(dir: Option<&str>) -> Result<Vec<(RadioMap, GeoInputs)>, UnetError> {
    let Some(dir) = dir else {
        return Ok(Vec::new());
    };
    let cases = ckmfly_ckm::cases::cases_from(0, 0, Some(Path::new(dir)))?;
    if cases.is_empty() {
        return Err(UnetError::setting("--train-fixtures", dir, "no .npy maps"));
    }
    cases
        .into_iter()
        .map(|c| {
            let geometry = c.geometry.ok_or_else(|| {
                let rule = format!("{} has no heights/ or tx_local_m", c.name);
                UnetError::setting("--train-fixtures", dir, rule)
            })?;
            Ok((c.map, GeoInputs::new(&geometry)))
        })
        .collect()
}

/// Where the batches come from.
pub enum Data {
    /// Maps drawn afresh each step (sparse-only models).
    Maps(Vec<RadioMap>),
    /// Precomputed trend+kriging examples (geometry model).
    Pool(GeoPool),
}

impl Data {
    /// The batch source `config` trains on.
    pub fn for_config(config: &TrainingConfig) -> Result<Self, UnetError> {
        Ok(match config.objective {
            Objective::GeoResidual | Objective::GeoSpread => Data::Pool(GeoPool::build(
                {
                    let mut maps = training_maps_with_geometry(config.train_maps, config.cities);
                    maps.extend(fixture_maps(config.train_fixtures.as_deref())?);
                    maps
                },
                PoolSettings {
                    samples: config.pool_samples,
                    coverage: [0.005, 0.12],
                    path_share: config.path_share,
                    noise: config.measurement_noise(),
                    procedural: config
                        .procedural_share
                        .map(|share| (config.train_maps, share)),
                },
                config.seed,
                std::thread::available_parallelism().map_or(1, |n| n.get()),
            )),
            _ => Data::Maps(training_maps(config.train_maps)),
        })
    }

    fn draw(&self, size: usize, rng: &mut impl Rng) -> Batch {
        match self {
            Data::Maps(maps) => draw_batch(maps, size, rng),
            Data::Pool(pool) => pool.draw_batch(size, rng),
        }
    }
}

/// Folder inside a training folder holding the exact-resume state.
const RESUME_DIR: &str = "resume";

/// Saves the network with its parameter ids and the optimiser's state (atomically: a
/// temporary folder renamed over the old one).
fn save_resume_state(net: &Unet, optimizer: &ModuleOptimizer, out: &Path) -> Result<(), UnetError> {
    let dir = out.join(RESUME_DIR);
    let staging = out.join(format!("{RESUME_DIR}.tmp"));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).file(FileAction::CreatingFolder, &staging)?;
    let mut store = BurnpackStore::from_file(staging.join("model.bpk"));
    net.save_into(&mut store)
        .map_err(|e| ModelError::burn("saving the resume weights", e))?;
    optimizer
        .to_record()
        .save(staging.join("optimizer.bpk"))
        .map_err(|e| ModelError::burn("saving the optimiser state", e))?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(std::fs::rename(&staging, &dir).file(FileAction::Renaming, &dir)?)
}

/// The network and optimiser of [`save_resume_state`], when `out` has them.
fn load_resume_state(
    config: &TrainingConfig,
    out: &Path,
    device: &Device,
) -> Result<Option<(Unet, ModuleOptimizer)>, UnetError> {
    let dir = out.join(RESUME_DIR);
    if !dir.join("model.bpk").exists() || !dir.join("optimizer.bpk").exists() {
        return Ok(None);
    }
    let mut net = config.model.init(device);
    let mut store = BurnpackStore::from_file(dir.join("model.bpk"));
    let loading = |file: &str| format!("loading {}", dir.join(file).display());
    net.load_from(&mut store)
        .map_err(|e| ModelError::burn(loading("model.bpk"), e))?;
    let record = burn::optim::OptimizerRecord::load(dir.join("optimizer.bpk"))
        .map_err(|e| ModelError::burn(loading("optimizer.bpk"), e))?;
    let optimizer: ModuleOptimizer = AdamConfig::new().init();
    Ok(Some((net, optimizer.load_record(record))))
}

/// Trains (or resumes) into `out` on the CPU. `on_step(step, loss)` reports progress.
pub fn train(
    config: &TrainingConfig,
    out: &Path,
    resume: bool,
    on_step: impl FnMut(usize, f64),
) -> Result<TrainingLog, UnetError> {
    train_on(config, out, resume, Device::flex(), on_step)
}

/// Refuses a configuration training cannot honour: training seeds reaching the validation
/// cities, channels that do not fit the objective, geometry-only settings on a sparse-only model,
/// measurement noise out of range.
fn check_config(config: &TrainingConfig) -> Result<(), UnetError> {
    if config.train_maps as u64 > VALIDATION_SEED_BASE {
        let rule = format!("would reach the validation cities (seeds from {VALIDATION_SEED_BASE})");
        return Err(UnetError::setting("train_maps", config.train_maps, rule));
    }
    let objective = config.objective;
    if config.model.in_channels != objective.input_channels() {
        let rule = format!("a {objective:?} model takes {}", objective.input_channels());
        return Err(UnetError::setting(
            "in_channels",
            config.model.in_channels,
            rule,
        ));
    }
    if config.model.outputs() != objective.output_channels() {
        let rule = format!("a {objective:?} model has {}", objective.output_channels());
        return Err(UnetError::setting(
            "output channels",
            config.model.outputs(),
            rule,
        ));
    }
    if let Some(share) = config.procedural_share
        && !(objective.is_geo() && (0.0..=1.0).contains(&share))
    {
        let rule = "is for the geometry models and lies in [0, 1]";
        return Err(UnetError::setting("--procedural-share", share, rule));
    }
    config.measurement_noise().validate()?;
    if !objective.is_geo() && config.cities != Cities::Classic {
        let rule =
            "the sparse-only models train on the classic cities; varied is for the geometry model";
        return Err(UnetError::setting(
            "--cities",
            format!("{:?}", config.cities),
            rule,
        ));
    }
    if let Some(dir) = config
        .train_fixtures
        .as_deref()
        .filter(|_| !objective.is_geo())
    {
        return Err(UnetError::setting(
            "--train-fixtures",
            dir,
            "is for the geometry model",
        ));
    }
    Ok(())
}

/// [`train`] on `device` (the CPU's `Device::flex()`, or a GPU with the `gpu` feature, see
/// [`ckmfly_nn::device::ComputeDevice`]).
pub fn train_on(
    config: &TrainingConfig,
    out: &Path,
    resume: bool,
    device: Device,
    mut on_step: impl FnMut(usize, f64),
) -> Result<TrainingLog, UnetError> {
    check_config(config)?;
    std::fs::create_dir_all(out).file(FileAction::CreatingFolder, out)?;
    let device = device.autodiff();
    let weights = out.join("model.safetensors");
    let log_path = out.join("training.json");
    // A resumed run keeps the provenance of its first session.
    let mut recorded = config.clone();
    if recorded.code_commit.is_none() {
        recorded.code_commit = code_commit(12);
    }
    let mut resumed_optimizer = None;
    let (mut net, mut log) = if resume && weights.exists() {
        let config_path = out.join("config.json");
        let saved: TrainingConfig = TrainingConfig::load(&config_path)
            .map_err(|e| ModelError::config(config_path.clone(), e, None))?;
        if saved.objective != config.objective
            || saved.model.base_channels != config.model.base_channels
        {
            return Err(ModelError::DifferentNetwork(out.to_path_buf()).into());
        }
        recorded.init_from = recorded.init_from.or(saved.init_from);
        recorded.code_commit = saved.code_commit.or(recorded.code_commit);
        let log: TrainingLog = ckmfly_types::file::read_json(&log_path, "training log")?;
        let net = match load_resume_state(config, out, &device)? {
            Some((net, optimizer)) => {
                resumed_optimizer = Some(optimizer);
                net
            }
            None => load_weights(&config.model, &weights, &device)?,
        };
        (net, log)
    } else {
        (
            initial_network(config, &device)?,
            TrainingLog {
                step: 0,
                loss_curve: Vec::new(),
                elapsed_s: 0.0,
            },
        )
    };
    write_atomic(&out.join("config.json"), recorded.to_string().as_bytes())?;
    let data = Data::for_config(config)?;
    let schedule = Schedule::default();
    // Batches are seeded per step, so a resumed run draws what an uninterrupted one would have.
    let mut optimizer = resumed_optimizer.unwrap_or_else(|| AdamConfig::new().init());
    let started = Instant::now();
    let elapsed_before = log.elapsed_s;
    let (mut interval_sum, mut interval_n) = (0.0, 0usize);
    let last_step = config
        .stop_after
        .map_or(config.steps, |s| s.min(config.steps));
    while log.step < last_step {
        let mut rng = ChaCha8Rng::seed_from_u64(
            config
                .seed
                .wrapping_mul(1_000_003)
                .wrapping_add(log.step as u64),
        );
        let batch = data.draw(config.batch, &mut rng);
        let loss = batch_loss(&net, &batch, config.objective, &schedule, &mut rng, &device);
        let value = loss.clone().into_scalar::<f32>() as f64;
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optimizer.step(learning_rate_at(config, log.step), net, grads);
        log.step += 1;
        interval_sum += value;
        interval_n += 1;
        on_step(log.step, value);
        if log.step % config.checkpoint_every == 0 || log.step == last_step {
            log.loss_curve
                .push((log.step, interval_sum / interval_n.max(1) as f64));
            (interval_sum, interval_n) = (0.0, 0);
            log.elapsed_s = elapsed_before + started.elapsed().as_secs_f64();
            save_weights(&net, &weights)?;
            save_resume_state(&net, &optimizer, out)?;
            // The curve is in training.json; the CLI draws it (this crate links no plotting).
            write_atomic(&log_path, ckmfly_types::file::json_pretty(&log).as_bytes())?;
        }
    }
    Ok(log)
}
