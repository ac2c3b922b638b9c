//! SAC (Haarnoja et al. 2018, with the automatic temperature of the second paper), in the
//! shape of CleanRL's `sac_continuous_action.py`: twin Q critics with target copies moved by
//! Polyak averaging, reparameterised tanh-Gaussian actor, α tuned toward a target entropy,
//! uniform replay, random actions for the first `warmup` transitions, bootstrapping through
//! time-limit truncation (only terminal steps cut the bootstrap).
//!
//! Checkpoints, the one rule: every `eval_every` transitions (and at the last) the
//! deterministic actor (tanh μ, exported to the float MLP the int8 export quantises) flies the
//! validation missions through the HIL flight loop and is scored by [`validation_score`]
//! (completion first, then the share of ticks the actor flew, then the minimum RSS, then
//! shortness). The best so far is kept as `actor.safetensors` / `actor_float.json`; the whole
//! learner is saved in `resume/` (networks with their parameter ids, both Adam states, α and
//! its Adam, the replay buffer and the random stream). The training episodes restart at every
//! checkpoint from a stream seeded by the transition count (a truncation, bootstrapped like
//! the time limit), so `--resume` continues exactly: a run split at a checkpoint and resumed
//! ends with the same bits as one that never stopped.

use std::path::Path;
use std::time::Instant;

use burn::config::Config;
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::{Device, Tensor, TensorData};
use ckmfly_hil::score::RunConfig;
use ckmfly_nn::ModelError;
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_types::file::{FileAction, FileResult};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::buffer::{Batch, ReplayBuffer};
use crate::env::{EnvConfig, EpisodeStats, VecEnv, random_disturbances};
use crate::error::SacError;
use crate::model::{ACTION_LEN, Actor, SacModelConfig, TwinCritic};
use crate::policy::{Pilot, fly};
use crate::scenario::{ScenarioConfig, ScenarioPool};
use crate::{TRAIN_SEED_BASE, VALIDATION_SEED_BASE};
use ckmfly_nn::weights::{code_commit, save_safetensors};
use ckmfly_package::quantise::FloatMlp;
use ckmfly_radio::files::write_atomic;

/// Every training setting; saved as `config.json` beside the weights.
#[derive(Config, Debug)]
pub struct SacConfig {
    /// Actor hidden width.
    #[config(default = 64)]
    pub actor_hidden: usize,
    /// Critic hidden width.
    #[config(default = 256)]
    pub critic_hidden: usize,
    /// Environment and reward.
    #[config(default = "EnvConfig::default()")]
    pub env: EnvConfig,
    /// Missions.
    #[config(default = "ScenarioConfig::default()")]
    pub scenario: ScenarioConfig,
    /// Training cities (seeds from [`TRAIN_SEED_BASE`]).
    #[config(default = 48)]
    pub train_cities: usize,
    /// Validation cities (seeds from [`VALIDATION_SEED_BASE`]).
    #[config(default = 6)]
    pub validation_cities: usize,
    /// Validation missions per city.
    #[config(default = 4)]
    pub validation_missions_per_city: usize,
    /// Transitions to collect in total.
    #[config(default = 300_000)]
    pub transitions: usize,
    /// Random-action transitions before learning starts.
    #[config(default = 10_000)]
    pub warmup: usize,
    /// Gradient updates per vectorised step (one step = `env.envs` transitions).
    #[config(default = 2)]
    pub updates_per_step: usize,
    /// Minibatch size.
    #[config(default = 256)]
    pub batch: usize,
    /// Replay capacity.
    #[config(default = 300_000)]
    pub buffer: usize,
    /// Discount γ.
    #[config(default = 0.99)]
    pub gamma: f64,
    /// Polyak τ.
    #[config(default = 0.005)]
    pub tau: f64,
    /// Actor learning rate.
    #[config(default = 3e-4)]
    pub actor_lr: f64,
    /// Critic learning rate.
    #[config(default = 1e-3)]
    pub critic_lr: f64,
    /// Temperature learning rate.
    #[config(default = 1e-3)]
    pub alpha_lr: f64,
    /// Target entropy (nats; −|A| = −2).
    #[config(default = -2.0)]
    pub target_entropy: f64,
    /// Initial α.
    #[config(default = 0.2)]
    pub initial_alpha: f64,
    /// Validation (and the checkpoint) every this many transitions.
    #[config(default = 20_000)]
    pub eval_every: usize,
    /// Seed of everything.
    #[config(default = 1)]
    pub seed: u64,
    /// `git describe` of the code that trained it (`-dirty` with uncommitted changes); filled
    /// in by [`train`] when not given.
    #[config(default = "None")]
    pub code_commit: Option<String>,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig::new()
    }
}

impl PartialEq for SacConfig {
    fn eq(&self, other: &Self) -> bool {
        serde_json::to_value(self).ok() == serde_json::to_value(other).ok()
    }
}

/// One point of the learning curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SacCurvePoint {
    /// Transitions collected.
    pub transitions: usize,
    /// Gradient updates done.
    pub updates: usize,
    /// Mean return of the training episodes finished since the last point.
    pub train_return: f64,
    /// Training episodes finished since the last point.
    pub train_episodes: usize,
    /// Fraction of those that reached the depot.
    pub train_completion: f64,
    /// Validation: fraction of missions completed by the deterministic actor.
    pub validation_completion: f64,
    /// Validation: mean flown length (m).
    pub validation_length_m: f64,
    /// Validation: mean of the per-mission minimum true RSS (dBm).
    pub validation_min_rss_dbm: f64,
    /// Validation: mean fraction of ticks flown by the actor (the rest: watchdog fallback).
    pub validation_actor_share: f64,
    /// Temperature α.
    pub alpha: f64,
    /// Mean critic loss since the last point.
    pub critic_loss: f64,
    /// Wall time (s).
    pub elapsed_s: f64,
}

/// What a run leaves in `training.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SacLog {
    /// Transitions collected.
    pub transitions: usize,
    /// Updates done.
    pub updates: usize,
    /// log α.
    pub log_alpha: f64,
    /// Wall time over all sessions (s).
    pub elapsed_s: f64,
    /// Environment transitions per second of wall time (whole run, updates included).
    pub transitions_per_s: f64,
    /// Updates per second of time spent updating.
    pub updates_per_s: f64,
    /// Best validation score so far and the transitions it was reached at.
    pub best: Option<(f64, usize)>,
    /// Learning curve.
    pub curve: Vec<SacCurvePoint>,
}

/// Scalar Adam for log α.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ScalarAdam {
    m: f64,
    v: f64,
    t: i32,
}

impl ScalarAdam {
    /// One Adam step of `value` along `grad` at learning rate `lr`.
    pub fn step(&mut self, value: f64, grad: f64, lr: f64) -> f64 {
        let (b1, b2) = (0.9, 0.999);
        self.t += 1;
        self.m = b1 * self.m + (1.0 - b1) * grad;
        self.v = b2 * self.v + (1.0 - b2) * grad * grad;
        let m_hat = self.m / (1.0 - b1.powi(self.t));
        let v_hat = self.v / (1.0 - b2.powi(self.t));
        value - lr * m_hat / (v_hat.sqrt() + 1e-8)
    }
}

fn tensor2(values: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::<2>::from_data(TensorData::new(values, [rows, cols]), device)
}

fn normal_noise(rows: usize, rng: &mut ChaCha8Rng, device: &Device) -> Tensor<2> {
    let values = (0..rows * ACTION_LEN)
        .map(|_| {
            let x: f64 = StandardNormal.sample(rng);
            x as f32
        })
        .collect();
    tensor2(values, rows, ACTION_LEN, device)
}

fn to_vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec().unwrap_or_default()
}

/// Validation score: completion first, then the mean minimum RSS and shortness as tie-break.
fn validation_score(point: &SacCurvePoint) -> f64 {
    point.validation_completion * 1000.0
        + point.validation_actor_share * 100.0
        + point.validation_min_rss_dbm.max(-150.0) * 0.1
        - point.validation_length_m * 0.01
}

/// Flies the validation missions with the deterministic float actor (nominal disturbance).
pub fn validate(
    mlp: &FloatMlp,
    pool: &ScenarioPool,
    seed: u64,
) -> Result<(f64, f64, f64, f64), SacError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut done, mut length, mut rss, mut share) = (0.0, 0.0, 0.0, 0.0);
    for scenario in &pool.scenarios {
        let run = RunConfig {
            seed: rng.random(),
            disturbances: random_disturbances(1.0, &mut rng),
            max_time_s: 600.0,
            ..RunConfig::default()
        };
        let flown = fly(
            &scenario.package,
            &pool.cities[scenario.city_index].truth,
            &run,
            Pilot::Float(mlp),
            false,
        )?;
        let s = flown.score;
        done += s.completed as u8 as f64;
        length += s.path_length_m;
        rss += s.min_rss_dbm.max(-150.0);
        share += s.actor_ticks as f64 / (s.actor_ticks + s.fallback_ticks).max(1) as f64;
    }
    let n = pool.scenarios.len().max(1) as f64;
    Ok((done / n, length / n, rss / n, share / n))
}

/// The networks, optimisers and temperature of a run: everything an update changes.
struct Learner {
    actor: Actor,
    critic: TwinCritic,
    target: TwinCritic,
    actor_optim: ModuleOptimizer,
    critic_optim: ModuleOptimizer,
    log_alpha: f64,
    alpha_adam: ScalarAdam,
}

/// Folder inside a training folder holding the exact-resume state.
const RESUME_DIR: &str = "resume";

/// The scalar part of the resume state (`resume/state.json`). Floats travel as their bits:
/// serde_json's default float parsing is not correctly rounded, and a resume must be exact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResumeScalars {
    log_alpha_bits: u64,
    alpha_m_bits: u64,
    alpha_v_bits: u64,
    alpha_t: i32,
    /// The learner's random stream (action noise, minibatches): seed and word position.
    rng_seed: [u8; 32],
    rng_word_pos: u128,
}

fn save_module<M: Module>(module: &M, path: &Path) -> Result<(), SacError> {
    let mut store = BurnpackStore::from_file(path);
    module
        .save_into(&mut store)
        .map_err(|e| ModelError::burn(format!("saving {}", path.display()), e).into())
}

/// Loads the parameters of `module` from a Burnpack file the trainer saved.
pub fn load_module<M: Module>(mut module: M, path: &Path) -> Result<M, SacError> {
    let mut store = BurnpackStore::from_file(path);
    module
        .load_from(&mut store)
        .map_err(|e| ModelError::burn(format!("loading {}", path.display()), e))?;
    Ok(module)
}

/// Writes the whole learner, the replay buffer and the random stream into `out/resume`
/// (a temporary folder renamed over the old one, so a crash leaves the previous state).
fn save_resume_state(
    learner: &Learner,
    buffer: &ReplayBuffer,
    rng: &ChaCha8Rng,
    out: &Path,
) -> Result<(), SacError> {
    let dir = out.join(RESUME_DIR);
    let staging = out.join(format!("{RESUME_DIR}.tmp"));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).file(FileAction::CreatingFolder, &staging)?;
    save_module(&learner.actor, &staging.join("actor.bpk"))?;
    save_module(&learner.critic, &staging.join("critic.bpk"))?;
    save_module(&learner.target, &staging.join("target.bpk"))?;
    for (name, optim) in [
        ("actor_optim.bpk", &learner.actor_optim),
        ("critic_optim.bpk", &learner.critic_optim),
    ] {
        optim
            .to_record()
            .save(staging.join(name))
            .map_err(|e| ModelError::burn(format!("saving the optimiser state {name}"), e))?;
    }
    let scalars = ResumeScalars {
        log_alpha_bits: learner.log_alpha.to_bits(),
        alpha_m_bits: learner.alpha_adam.m.to_bits(),
        alpha_v_bits: learner.alpha_adam.v.to_bits(),
        alpha_t: learner.alpha_adam.t,
        rng_seed: rng.get_seed(),
        rng_word_pos: rng.get_word_pos(),
    };
    let state_path = staging.join("state.json");
    let state = ckmfly_types::file::json_pretty(&scalars);
    std::fs::write(&state_path, state).file(FileAction::Writing, &state_path)?;
    let buffer_path = staging.join("buffer.bin");
    std::fs::write(&buffer_path, buffer.to_bytes()).file(FileAction::Writing, &buffer_path)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(std::fs::rename(&staging, &dir).file(FileAction::Renaming, &dir)?)
}

/// The learner, buffer and random stream [`save_resume_state`] wrote.
fn load_resume_state(
    model: &SacModelConfig,
    out: &Path,
    (device, inference): (&Device, &Device),
) -> Result<(Learner, ReplayBuffer, ChaCha8Rng), SacError> {
    let dir = out.join(RESUME_DIR);
    let optim = |name: &str| -> Result<ModuleOptimizer, SacError> {
        let record = burn::optim::OptimizerRecord::load(dir.join(name))
            .map_err(|e| ModelError::burn(format!("loading {}", dir.join(name).display()), e))?;
        let fresh: ModuleOptimizer = AdamConfig::new().init();
        Ok(fresh.load_record(record))
    };
    let scalars: ResumeScalars =
        ckmfly_types::file::read_json(&dir.join("state.json"), "resume state")?;
    let buffer = ReplayBuffer::from_bytes(&ckmfly_types::file::read(&dir.join("buffer.bin"))?)?;
    let mut rng = ChaCha8Rng::from_seed(scalars.rng_seed);
    rng.set_word_pos(scalars.rng_word_pos);
    let learner = Learner {
        actor: load_module(model.actor(device), &dir.join("actor.bpk"))?,
        critic: load_module(model.critic(device), &dir.join("critic.bpk"))?,
        target: load_module(model.critic(inference), &dir.join("target.bpk"))?,
        actor_optim: optim("actor_optim.bpk")?,
        critic_optim: optim("critic_optim.bpk")?,
        log_alpha: f64::from_bits(scalars.log_alpha_bits),
        alpha_adam: ScalarAdam {
            m: f64::from_bits(scalars.alpha_m_bits),
            v: f64::from_bits(scalars.alpha_v_bits),
            t: scalars.alpha_t,
        },
    };
    Ok((learner, buffer, rng))
}

/// Runs SAC with `config` on its training and validation cities, writing into `out`;
/// `on_progress(transitions, new curve point)` after every step. The code commit is recorded
/// in `config.json` unless the config names one.
pub fn train(
    config: &SacConfig,
    out: &Path,
    resume: bool,
    on_progress: impl FnMut(usize, Option<&SacCurvePoint>),
) -> Result<SacLog, SacError> {
    if config.train_cities == 0 {
        return Err(SacError::setting("train_cities", 0, "must be ≥ 1"));
    }
    if TRAIN_SEED_BASE + config.train_cities as u64 > VALIDATION_SEED_BASE {
        let rule = "would reach the validation cities";
        return Err(SacError::setting("train_cities", config.train_cities, rule));
    }
    let train_pool = ScenarioPool::build(
        TRAIN_SEED_BASE..TRAIN_SEED_BASE + config.train_cities as u64,
        &config.scenario,
        config.seed,
    )?;
    let validation_pool = ScenarioPool::build(
        VALIDATION_SEED_BASE..VALIDATION_SEED_BASE + config.validation_cities as u64,
        &ScenarioConfig {
            missions_per_city: config.validation_missions_per_city,
            ..config.scenario.clone()
        },
        config.seed.wrapping_add(17),
    )?;
    let mut config = config.clone();
    if config.code_commit.is_none() {
        config.code_commit = code_commit(40);
    }
    train_on(
        &config,
        out,
        resume,
        (&train_pool, &validation_pool),
        on_progress,
    )
}

/// The seed of the training episodes from the checkpoint at `transitions` on.
fn episode_stream_seed(config: &SacConfig, transitions: usize) -> u64 {
    config
        .seed
        .wrapping_mul(7_919)
        .wrapping_add(transitions as u64)
}

/// A fresh learner (seeded), or the one `out/resume` holds when resuming; with its log.
fn open_run(
    config: &SacConfig,
    out: &Path,
    resume: bool,
    (device, inference): (&Device, &Device),
) -> Result<(Learner, ReplayBuffer, ChaCha8Rng, SacLog), SacError> {
    let model = SacModelConfig::new()
        .with_actor_hidden(config.actor_hidden)
        .with_critic_hidden(config.critic_hidden);
    if resume && out.join(RESUME_DIR).join("state.json").exists() {
        let config_path = out.join("config.json");
        let saved = SacConfig::load(&config_path)
            .map_err(|e| ModelError::config(config_path.clone(), e, None))?;
        if saved.actor_hidden != config.actor_hidden || saved.critic_hidden != config.critic_hidden
        {
            return Err(ModelError::DifferentNetwork(out.to_path_buf()).into());
        }
        let log: SacLog =
            ckmfly_types::file::read_json(&out.join("training.json"), "training log")?;
        let (learner, buffer, rng) = load_resume_state(&model, out, (device, inference))?;
        return Ok((learner, buffer, rng, log));
    }
    let (actor, critic) = ckmfly_nn::seeded::init_seeded(device, config.seed, || {
        (model.actor(device), model.critic(device))
    });
    let learner = Learner {
        actor,
        target: critic.valid(),
        critic,
        actor_optim: AdamConfig::new().init(),
        critic_optim: AdamConfig::new().init(),
        log_alpha: config.initial_alpha.ln(),
        alpha_adam: ScalarAdam::default(),
    };
    let log = SacLog {
        transitions: 0,
        updates: 0,
        log_alpha: learner.log_alpha,
        elapsed_s: 0.0,
        transitions_per_s: 0.0,
        updates_per_s: 0.0,
        best: None,
        curve: Vec::new(),
    };
    let rng = ChaCha8Rng::seed_from_u64(episode_stream_seed(config, 0) ^ 0xA5A5);
    Ok((learner, ReplayBuffer::new(config.buffer), rng, log))
}

/// One action per slot: uniform noise during the warm-up, else a draw from the policy.
fn act(
    learner: &Learner,
    observations: &[[f32; OBS_LEN]],
    random: bool,
    rng: &mut ChaCha8Rng,
    inference: &Device,
) -> Vec<[f32; 2]> {
    let n = observations.len();
    if random {
        return (0..n)
            .map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)])
            .collect();
    }
    let obs = tensor2(
        observations.iter().flatten().copied().collect(),
        n,
        OBS_LEN,
        inference,
    );
    let noise = normal_noise(n, rng, inference);
    let (a, _) = learner.actor.valid().sample(obs, noise);
    to_vec(a).chunks_exact(2).map(|c| [c[0], c[1]]).collect()
}

/// What the loop accumulates between checkpoints.
#[derive(Default)]
struct Since {
    episodes: Vec<EpisodeStats>,
    critic_loss_sum: f64,
    critic_losses: usize,
    update_time_s: f64,
    updates: usize,
}

/// Validates the current actor, writes the curve point, the best actor, the resume state and
/// the learning curve: the checkpoint rule of the module doc.
#[allow(clippy::too_many_arguments)]
fn checkpoint(
    config: &SacConfig,
    out: &Path,
    learner: &Learner,
    buffer: &ReplayBuffer,
    rng: &ChaCha8Rng,
    validation_pool: &ScenarioPool,
    log: &mut SacLog,
    since: &mut Since,
    elapsed_s: f64,
) -> Result<SacCurvePoint, SacError> {
    let mlp = learner.actor.valid().to_float_mlp()?;
    let (completion, length, min_rss, share) =
        validate(&mlp, validation_pool, config.seed ^ 0x5EED)?;
    let finished = since.episodes.len().max(1) as f64;
    let point = SacCurvePoint {
        transitions: log.transitions,
        updates: log.updates,
        train_return: since.episodes.iter().map(|e| e.episode_return).sum::<f64>() / finished,
        train_episodes: since.episodes.len(),
        train_completion: since.episodes.iter().filter(|e| e.completed).count() as f64 / finished,
        validation_completion: completion,
        validation_length_m: length,
        validation_min_rss_dbm: min_rss,
        validation_actor_share: share,
        alpha: learner.log_alpha.exp(),
        critic_loss: since.critic_loss_sum / since.critic_losses.max(1) as f64,
        elapsed_s,
    };
    log.curve.push(point);
    log.log_alpha = learner.log_alpha;
    log.elapsed_s = elapsed_s;
    log.transitions_per_s = log.transitions as f64 / elapsed_s.max(1e-9);
    log.updates_per_s = since.updates as f64 / since.update_time_s.max(1e-9);
    *since = Since::default();
    save_safetensors(&learner.actor, &out.join("last_actor.safetensors"))?;
    let score = validation_score(&point);
    if log.best.is_none_or(|(b, _)| score > b) {
        log.best = Some((score, log.transitions));
        save_safetensors(&learner.actor, &out.join("actor.safetensors"))?;
        write_atomic(
            &out.join("actor_float.json"),
            ckmfly_types::file::json_compact(&mlp).as_bytes(),
        )?;
    }
    save_resume_state(learner, buffer, rng, out)?;
    write_atomic(
        &out.join("training.json"),
        ckmfly_types::file::json_pretty(log).as_bytes(),
    )?;
    let curve: Vec<(f64, f64, f64)> = log
        .curve
        .iter()
        .map(|p| {
            (
                p.transitions as f64,
                p.train_completion,
                p.validation_completion,
            )
        })
        .collect();
    ckmfly_report::curve::draw_learning_curve(
        &out.join("learning_curve.png"),
        "SAC actor through the firmware controller and the HIL plant",
        ("environment transitions", "mission completion (share)"),
        &curve,
    )?;
    Ok(point)
}

/// [`train`] on given scenario pools (training, validation).
pub fn train_on(
    config: &SacConfig,
    out: &Path,
    resume: bool,
    (train_pool, validation_pool): (&ScenarioPool, &ScenarioPool),
    mut on_progress: impl FnMut(usize, Option<&SacCurvePoint>),
) -> Result<SacLog, SacError> {
    for (name, value) in [
        ("envs", config.env.envs),
        ("batch", config.batch),
        ("eval_every", config.eval_every),
    ] {
        if value == 0 {
            return Err(SacError::setting(name, value, "must be ≥ 1"));
        }
    }
    std::fs::create_dir_all(out).file(FileAction::CreatingFolder, out)?;
    let device = Device::flex().autodiff();
    let inference = Device::flex();
    let (mut learner, mut buffer, mut rng, mut log) =
        open_run(config, out, resume, (&device, &inference))?;
    config
        .save(out.join("config.json"))
        .map_err(|e| ModelError::burn("writing config.json", e))?;
    let mut env = VecEnv::new(
        train_pool,
        config.env,
        episode_stream_seed(config, log.transitions),
    )?;
    let started = Instant::now();
    let elapsed_before = log.elapsed_s;
    let mut since = Since::default();
    let mut next_eval = (log.transitions / config.eval_every + 1) * config.eval_every;
    while log.transitions < config.transitions {
        let observations = env.observations();
        let random = log.transitions < config.warmup;
        let actions = act(&learner, &observations, random, &mut rng, &inference);
        for t in env.step(&actions)? {
            buffer.push(t);
        }
        log.transitions += observations.len();
        since.episodes.extend(env.take_finished());
        if log.transitions >= config.warmup && buffer.len() >= config.batch {
            let t0 = Instant::now();
            for _ in 0..config.updates_per_step {
                let batch = buffer.sample(config.batch, &mut rng);
                let (next, loss) = update(learner, &batch, config, &mut rng, (&device, &inference));
                learner = next;
                since.critic_loss_sum += loss;
                since.critic_losses += 1;
                since.updates += 1;
                log.updates += 1;
            }
            since.update_time_s += t0.elapsed().as_secs_f64();
        }
        let mut point = None;
        if log.transitions >= next_eval || log.transitions >= config.transitions {
            next_eval += config.eval_every;
            let elapsed_s = elapsed_before + started.elapsed().as_secs_f64();
            point = Some(checkpoint(
                config,
                out,
                &learner,
                &buffer,
                &rng,
                validation_pool,
                &mut log,
                &mut since,
                elapsed_s,
            )?);
            // The episodes restart here, as a resumed run's do.
            env = VecEnv::new(
                train_pool,
                config.env,
                episode_stream_seed(config, log.transitions),
            )?;
        }
        on_progress(log.transitions, point.as_ref());
    }
    Ok(log)
}

/// One SAC update on `batch` (`device` trains, `inference` computes targets); returns the
/// updated networks and the critic loss.
fn update(
    mut learner: Learner,
    batch: &Batch,
    config: &SacConfig,
    rng: &mut ChaCha8Rng,
    (device, inference): (&Device, &Device),
) -> (Learner, f64) {
    let b = batch.len;
    let alpha = learner.log_alpha.exp();
    // Target: y = r + γ(1 − done)(min Q'(s', a') − α log π(a'|s')), a' ~ π(·|s'), no gradient.
    let next_obs = tensor2(batch.next_obs.clone(), b, OBS_LEN, inference);
    let (next_action, next_log_prob) = learner
        .actor
        .valid()
        .sample(next_obs.clone(), normal_noise(b, rng, inference));
    let soft_q = learner.target.min_q(next_obs, next_action) - next_log_prob.mul_scalar(alpha);
    let reward = tensor2(batch.reward.clone(), b, 1, inference);
    let not_done = tensor2(
        batch.terminal.iter().map(|d| 1.0 - d).collect(),
        b,
        1,
        inference,
    );
    let y = reward + not_done * soft_q.mul_scalar(config.gamma);
    let y = tensor2(to_vec(y), b, 1, device);
    // Critics.
    let obs = tensor2(batch.obs.clone(), b, OBS_LEN, device);
    let action = tensor2(batch.action.clone(), b, ACTION_LEN, device);
    let q1 = learner.critic.q1.forward(obs.clone(), action.clone());
    let q2 = learner.critic.q2.forward(obs.clone(), action);
    let critic_loss = (q1 - y.clone()).powf_scalar(2.0).mean() + (q2 - y).powf_scalar(2.0).mean();
    let critic_loss_value = to_vec(critic_loss.clone().reshape([1, 1]))
        .first()
        .copied()
        .unwrap_or(0.0) as f64;
    let grads = GradientsParams::from_grads(critic_loss.backward(), &learner.critic);
    let critic = learner
        .critic_optim
        .step(config.critic_lr, learner.critic, grads);
    // Actor: minimise α log π(a|s) − min Q(s, a), a reparameterised.
    let (new_action, log_prob) = learner
        .actor
        .sample(obs.clone(), normal_noise(b, rng, device));
    let q = critic.min_q(obs, new_action);
    let actor_loss = (log_prob.clone().mul_scalar(alpha) - q).mean();
    let grads = GradientsParams::from_grads(actor_loss.backward(), &learner.actor);
    let actor = learner
        .actor_optim
        .step(config.actor_lr, learner.actor, grads);
    // Temperature: J(α) = E[−α (log π + H̄)], descended in log α.
    let mean_log_prob = to_vec(log_prob).iter().map(|&v| v as f64).sum::<f64>() / b.max(1) as f64;
    let grad = -alpha * (mean_log_prob + config.target_entropy);
    let mut alpha_adam = learner.alpha_adam;
    let log_alpha = alpha_adam.step(learner.log_alpha, grad, config.alpha_lr);
    // Targets.
    let target = learner.target.soft_update(&critic.valid(), config.tau);
    (
        Learner {
            actor,
            critic,
            target,
            actor_optim: learner.actor_optim,
            critic_optim: learner.critic_optim,
            log_alpha,
            alpha_adam,
        },
        critic_loss_value,
    )
}
