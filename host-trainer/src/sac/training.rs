//! SAC (Haarnoja et al. 2018, with the automatic temperature of the second paper), in the
//! shape of CleanRL's `sac_continuous_action.py`: twin Q critics with target copies moved by
//! Polyak averaging, reparameterised tanh-Gaussian actor, α tuned toward a target entropy,
//! uniform replay, random actions for the first `warmup` transitions, bootstrapping through
//! time-limit truncation (only terminal steps cut the bootstrap).
//!
//! Every `eval_every` transitions the deterministic actor (tanh μ, exported to the float MLP
//! the int8 export quantises) flies the validation missions through the HIL flight loop; the
//! checkpoint with the best validation score (completion first, then mean return) is kept as
//! `actor.safetensors`, the latest as `last/`. Resuming reloads the latest networks, α and
//! the counters; the replay buffer refills (warm-up from the current policy, not random) and
//! Adam's moments restart.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, bail};
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use ckmfly_hil::runner::RunConfig;
use ckmfly_shared::observation::OBS_LEN;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::buffer::{Batch, ReplayBuffer};
use super::env::{EnvConfig, EpisodeStats, VecEnv, random_disturbances};
use super::model::{ACTION_LEN, Actor, SacModelConfig, TwinCritic};
use super::policy::{Pilot, fly};
use super::scenario::{ScenarioConfig, ScenarioPool};
use super::{TRAIN_SEED_BASE, VALIDATION_SEED_BASE};
use crate::export::files::write_atomic;
use crate::export::quantise::FloatMlp;
use crate::weights::{load_safetensors, save_safetensors};

/// Every training setting; saved as `config.json` beside the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SacConfig {
    /// Actor hidden width.
    pub actor_hidden: usize,
    /// Critic hidden width.
    pub critic_hidden: usize,
    /// Environment and reward.
    pub env: EnvConfig,
    /// Missions.
    pub scenario: ScenarioConfig,
    /// Training cities (seeds from [`TRAIN_SEED_BASE`]).
    pub train_cities: usize,
    /// Validation cities (seeds from [`VALIDATION_SEED_BASE`]).
    pub validation_cities: usize,
    /// Validation missions per city.
    pub validation_missions_per_city: usize,
    /// Transitions to collect in total.
    pub transitions: usize,
    /// Random-action transitions before learning starts.
    pub warmup: usize,
    /// Gradient updates per vectorised step (one step = `env.envs` transitions).
    pub updates_per_step: usize,
    /// Minibatch size.
    pub batch: usize,
    /// Replay capacity.
    pub buffer: usize,
    /// Discount γ.
    pub gamma: f64,
    /// Polyak τ.
    pub tau: f64,
    /// Actor learning rate.
    pub actor_lr: f64,
    /// Critic learning rate.
    pub critic_lr: f64,
    /// Temperature learning rate.
    pub alpha_lr: f64,
    /// Target entropy (nats; −|A| = −2).
    pub target_entropy: f64,
    /// Initial α.
    pub initial_alpha: f64,
    /// Validation every this many transitions.
    pub eval_every: usize,
    /// Seed of everything.
    pub seed: u64,
    /// Commit the run was made from (`git rev-parse --short HEAD`), when known.
    pub code_commit: Option<String>,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            actor_hidden: 64,
            critic_hidden: 256,
            env: EnvConfig::default(),
            scenario: ScenarioConfig::default(),
            train_cities: 48,
            validation_cities: 6,
            validation_missions_per_city: 4,
            transitions: 300_000,
            warmup: 10_000,
            updates_per_step: 2,
            batch: 256,
            buffer: 300_000,
            gamma: 0.99,
            tau: 0.005,
            actor_lr: 3e-4,
            critic_lr: 1e-3,
            alpha_lr: 1e-3,
            target_entropy: -(ACTION_LEN as f64),
            initial_alpha: 0.2,
            eval_every: 20_000,
            seed: 1,
            code_commit: None,
        }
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
#[derive(Debug, Clone, Copy, Default)]
struct ScalarAdam {
    m: f64,
    v: f64,
    t: i32,
}

impl ScalarAdam {
    fn step(&mut self, value: f64, grad: f64, lr: f64) -> f64 {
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
) -> anyhow::Result<(f64, f64, f64, f64)> {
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
            &pool.truths[scenario.city_index],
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

/// The networks and optimiser state of a run.
struct Learner {
    actor: Actor,
    critic: TwinCritic,
    target: TwinCritic,
    log_alpha: f64,
    alpha_adam: ScalarAdam,
}

/// Runs SAC with `config` on its training and validation cities, writing into `out`;
/// `on_progress(transitions, new curve point)` after every step.
pub fn train(
    config: &SacConfig,
    out: &Path,
    resume: bool,
    on_progress: impl FnMut(usize, Option<&SacCurvePoint>),
) -> anyhow::Result<SacLog> {
    if config.train_cities == 0 {
        bail!("train_cities must be ≥ 1");
    }
    if TRAIN_SEED_BASE + config.train_cities as u64 > VALIDATION_SEED_BASE {
        bail!(
            "train_cities {} would reach the validation cities",
            config.train_cities
        );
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
    train_on(
        config,
        out,
        resume,
        (&train_pool, &validation_pool),
        on_progress,
    )
}

/// [`train`] on given scenario pools (training, validation).
pub fn train_on(
    config: &SacConfig,
    out: &Path,
    resume: bool,
    (train_pool, validation_pool): (&ScenarioPool, &ScenarioPool),
    mut on_progress: impl FnMut(usize, Option<&SacCurvePoint>),
) -> anyhow::Result<SacLog> {
    if config.env.envs == 0 || config.batch == 0 {
        bail!("envs and batch must be ≥ 1");
    }
    std::fs::create_dir_all(out.join("last"))
        .with_context(|| format!("creating {}", out.display()))?;
    let device = Device::flex().autodiff();
    let inference = Device::flex();
    let model = SacModelConfig::new()
        .with_actor_hidden(config.actor_hidden)
        .with_critic_hidden(config.critic_hidden);
    let log_path = out.join("training.json");
    let (mut learner, mut log) = if resume && out.join("last/actor.safetensors").exists() {
        let saved: SacConfig = serde_json::from_slice(
            &std::fs::read(out.join("config.json")).context("reading config.json")?,
        )
        .context("parsing config.json")?;
        if saved.actor_hidden != config.actor_hidden || saved.critic_hidden != config.critic_hidden
        {
            bail!(
                "{} holds different network widths; use another --out",
                out.display()
            );
        }
        let log: SacLog =
            serde_json::from_slice(&std::fs::read(&log_path).context("reading training.json")?)
                .context("parsing training.json")?;
        let hint = "ckmfly train-sac";
        let actor = load_safetensors(
            model.actor(&device),
            &out.join("last/actor.safetensors"),
            hint,
        )?;
        let critic = load_safetensors(
            model.critic(&device),
            &out.join("last/critic.safetensors"),
            hint,
        )?;
        let target = load_safetensors(
            model.critic(&inference),
            &out.join("last/target.safetensors"),
            hint,
        )?;
        let log_alpha = log.log_alpha;
        (
            Learner {
                actor,
                critic,
                target,
                log_alpha,
                alpha_adam: ScalarAdam::default(),
            },
            log,
        )
    } else {
        device.seed(config.seed);
        let actor = model.actor(&device);
        let critic = model.critic(&device);
        let target = critic.valid();
        (
            Learner {
                actor,
                critic,
                target,
                log_alpha: config.initial_alpha.ln(),
                alpha_adam: ScalarAdam::default(),
            },
            SacLog {
                transitions: 0,
                updates: 0,
                log_alpha: config.initial_alpha.ln(),
                elapsed_s: 0.0,
                transitions_per_s: 0.0,
                updates_per_s: 0.0,
                best: None,
                curve: Vec::new(),
            },
        )
    };
    write_atomic(
        &out.join("config.json"),
        serde_json::to_string_pretty(config)?.as_bytes(),
    )?;
    // A resumed run continues the stream of episodes from a fresh seed of its own.
    let stream_seed = config
        .seed
        .wrapping_mul(7_919)
        .wrapping_add(log.transitions as u64);
    let mut env = VecEnv::new(train_pool, config.env, stream_seed)?;
    let mut rng = ChaCha8Rng::seed_from_u64(stream_seed ^ 0xA5A5);
    let mut buffer = ReplayBuffer::new(config.buffer);
    let mut actor_optim = AdamConfig::new().init();
    let mut critic_optim = AdamConfig::new().init();
    let started = Instant::now();
    let elapsed_before = log.elapsed_s;
    let mut update_time_s = 0.0;
    let updates_before = log.updates;
    let warmup_left = if resume {
        config.warmup.min(config.batch * 4)
    } else {
        config.warmup
    };
    let random_until = if resume { 0 } else { config.warmup };
    let learn_from = log.transitions + warmup_left;
    let mut episodes: Vec<EpisodeStats> = Vec::new();
    let mut critic_loss_sum = (0.0, 0usize);
    let mut next_eval = (log.transitions / config.eval_every.max(1) + 1) * config.eval_every.max(1);
    while log.transitions < config.transitions {
        let observations = env.observations();
        let n = observations.len();
        let actions: Vec<[f32; 2]> = if log.transitions < random_until {
            (0..n)
                .map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)])
                .collect()
        } else {
            let obs = tensor2(
                observations.iter().flatten().copied().collect(),
                n,
                OBS_LEN,
                &inference,
            );
            let noise = normal_noise(n, &mut rng, &inference);
            let (a, _) = learner.actor.valid().sample(obs, noise);
            to_vec(a).chunks_exact(2).map(|c| [c[0], c[1]]).collect()
        };
        for t in env.step(&actions)? {
            buffer.push(t);
        }
        log.transitions += n;
        episodes.extend(env.take_finished());
        if log.transitions >= learn_from && buffer.len() >= config.batch {
            let t0 = Instant::now();
            for _ in 0..config.updates_per_step {
                let batch = buffer.sample(config.batch, &mut rng);
                let (next, loss) = update(
                    learner,
                    &batch,
                    config,
                    (&mut actor_optim, &mut critic_optim),
                    &mut rng,
                    (&device, &inference),
                );
                learner = next;
                critic_loss_sum.0 += loss;
                critic_loss_sum.1 += 1;
                log.updates += 1;
            }
            update_time_s += t0.elapsed().as_secs_f64();
        }
        let mut point = None;
        if log.transitions >= next_eval || log.transitions >= config.transitions {
            next_eval += config.eval_every.max(1);
            let mlp = learner.actor.valid().to_float_mlp()?;
            let (completion, length, min_rss, share) =
                validate(&mlp, validation_pool, config.seed ^ 0x5EED)?;
            let finished = episodes.len().max(1) as f64;
            let p = SacCurvePoint {
                transitions: log.transitions,
                updates: log.updates,
                train_return: episodes.iter().map(|e| e.episode_return).sum::<f64>() / finished,
                train_episodes: episodes.len(),
                train_completion: episodes.iter().filter(|e| e.completed).count() as f64 / finished,
                validation_completion: completion,
                validation_length_m: length,
                validation_min_rss_dbm: min_rss,
                validation_actor_share: share,
                alpha: learner.log_alpha.exp(),
                critic_loss: critic_loss_sum.0 / critic_loss_sum.1.max(1) as f64,
                elapsed_s: elapsed_before + started.elapsed().as_secs_f64(),
            };
            episodes.clear();
            critic_loss_sum = (0.0, 0);
            log.curve.push(p);
            log.log_alpha = learner.log_alpha;
            log.elapsed_s = p.elapsed_s;
            log.transitions_per_s = log.transitions as f64 / log.elapsed_s.max(1e-9);
            log.updates_per_s = (log.updates - updates_before) as f64 / update_time_s.max(1e-9);
            save_safetensors(&learner.actor, &out.join("last/actor.safetensors"))?;
            save_safetensors(&learner.critic, &out.join("last/critic.safetensors"))?;
            save_safetensors(&learner.target, &out.join("last/target.safetensors"))?;
            let score = validation_score(&p);
            if log.best.is_none_or(|(b, _)| score > b) {
                log.best = Some((score, log.transitions));
                save_safetensors(&learner.actor, &out.join("actor.safetensors"))?;
                write_atomic(
                    &out.join("actor_float.json"),
                    serde_json::to_string(&mlp)?.as_bytes(),
                )?;
            }
            write_atomic(&log_path, serde_json::to_string_pretty(&log)?.as_bytes())?;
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
            crate::report::curve::draw_learning_curve(&out.join("learning_curve.png"), &curve)?;
            point = Some(p);
        }
        on_progress(log.transitions, point.as_ref());
    }
    Ok(log)
}

/// One SAC update on `batch` (`device` trains, `inference` computes targets); returns the
/// updated networks and the critic loss.
fn update(
    learner: Learner,
    batch: &Batch,
    config: &SacConfig,
    (actor_optim, critic_optim): (&mut ModuleOptimizer, &mut ModuleOptimizer),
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
    let critic = critic_optim.step(config.critic_lr, learner.critic, grads);
    // Actor: minimise α log π(a|s) − min Q(s, a), a reparameterised.
    let (new_action, log_prob) = learner
        .actor
        .sample(obs.clone(), normal_noise(b, rng, device));
    let q = critic.min_q(obs, new_action);
    let actor_loss = (log_prob.clone().mul_scalar(alpha) - q).mean();
    let grads = GradientsParams::from_grads(actor_loss.backward(), &learner.actor);
    let actor = actor_optim.step(config.actor_lr, learner.actor, grads);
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
            log_alpha,
            alpha_adam,
        },
        critic_loss_value,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_adam_descends_a_quadratic() {
        let mut adam = ScalarAdam::default();
        let mut x = 5.0;
        for _ in 0..2000 {
            x = adam.step(x, 2.0 * (x - 1.5), 0.05);
        }
        assert!((x - 1.5).abs() < 1e-2, "{x}");
    }

    /// An open field (no buildings, uniform −70 dBm), 240 m square, one target 40–90 m from
    /// the depot: the one-waypoint task.
    fn open_field_pool(missions: usize, seed: u64) -> ScenarioPool {
        use crate::radio::map::RadioMap;
        use crate::route::astar::FlyGrid;
        use crate::sac::scenario::{CityMaps, Scenario, mission_package};
        use ckmfly_shared::grid::GridSpec;
        let truth = RadioMap {
            grid: GridSpec::square_cells(0, 0, 30, 30, 8_000),
            rss_dbm: vec![-70.0; 900],
        };
        let fly = FlyGrid {
            rows: 30,
            cols: 30,
            cell_m: 8.0,
            clear: vec![true; 900],
        };
        let city = CityMaps { seed, truth, fly };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let config = ScenarioConfig::default();
        let scenarios = (0..missions)
            .map(|_| {
                let depot = [rng.random_range(80.0..160.0), rng.random_range(80.0..160.0)];
                let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                let r: f64 = rng.random_range(40.0..90.0);
                let target = [depot[0] + r * angle.cos(), depot[1] + r * angle.sin()];
                let (route, package) =
                    mission_package(&city, depot, &[target], &config, &city.truth, "open field")
                        .unwrap();
                Scenario {
                    city_seed: seed,
                    city_index: 0,
                    route,
                    targets_m: vec![target],
                    package,
                }
            })
            .collect();
        let truths = vec![city.truth_map()];
        ScenarioPool {
            cities: vec![city],
            truths,
            scenarios,
        }
    }

    /// A tiny SAC run on the one-waypoint task learns to fly its legs itself: untrained, the
    /// leg watchdog hands most of every flight to the fallback; trained, the actor flies
    /// nearly all of it and completes every validation mission.
    #[test]
    fn tiny_sac_learns_to_reach_one_waypoint() {
        let dir = std::env::temp_dir().join(format!("ckmfly-sac-tiny-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut config = SacConfig {
            critic_hidden: 64,
            transitions: 6_000,
            warmup: 1_000,
            updates_per_step: 4,
            batch: 128,
            buffer: 20_000,
            eval_every: 3_000,
            seed: 3,
            ..SacConfig::default()
        };
        config.env.envs = 4;
        config.env.max_disturbance_level = 0.0;
        config.env.episode_time_s = 60.0;
        let (train_pool, validation_pool) = (open_field_pool(16, 1), open_field_pool(6, 2));
        let device = Device::flex();
        device.seed(config.seed);
        let untrained = SacModelConfig::new().actor(&device).to_float_mlp().unwrap();
        let (_, _, _, untrained_share) = validate(&untrained, &validation_pool, 1).unwrap();
        let log = train_on(
            &config,
            &dir,
            false,
            (&train_pool, &validation_pool),
            |_, _| {},
        )
        .unwrap();
        let last = log.curve.last().copied().unwrap();
        assert_eq!(log.transitions, 6_000);
        assert!(
            last.validation_completion == 1.0 && last.validation_actor_share > 0.95,
            "trained: {last:?}; untrained share {untrained_share:.2}"
        );
        assert!(
            untrained_share < 0.8,
            "untrained share {untrained_share:.2}"
        );
        // The artifacts a run promises.
        for file in [
            "config.json",
            "training.json",
            "actor.safetensors",
            "actor_float.json",
            "learning_curve.png",
            "last/critic.safetensors",
        ] {
            assert!(dir.join(file).exists(), "{file} missing");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
