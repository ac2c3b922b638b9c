//! `train-sac`.

use std::path::PathBuf;

use ckmfly_sac::reward::RewardConfig;
use ckmfly_sac::training::{SacConfig, train};

/// Settings of `ckmfly train-sac` (defaults: the shipped actor's run).
#[derive(clap::Args)]
pub struct TrainSacArgs {
    /// Output folder (config, weights, training log, learning curve).
    #[arg(long, default_value = ckmfly_sac::policy::DEFAULT_ACTOR_DIR)]
    pub out: PathBuf,
    /// Transitions to collect in total.
    #[arg(long, default_value_t = SacConfig::default().transitions)]
    pub transitions: usize,
    /// Random-action transitions before learning.
    #[arg(long, default_value_t = SacConfig::default().warmup)]
    pub warmup: usize,
    /// Parallel environments.
    #[arg(long, default_value_t = SacConfig::default().env.envs)]
    pub envs: usize,
    /// Gradient updates per vectorised step.
    #[arg(long, default_value_t = SacConfig::default().updates_per_step)]
    pub updates_per_step: usize,
    /// Training cities.
    #[arg(long, default_value_t = SacConfig::default().train_cities)]
    pub train_cities: usize,
    /// Validation cities.
    #[arg(long, default_value_t = SacConfig::default().validation_cities)]
    pub validation_cities: usize,
    /// Validation every this many transitions.
    #[arg(long, default_value_t = SacConfig::default().eval_every)]
    pub eval_every: usize,
    /// Critic hidden width.
    #[arg(long, default_value_t = SacConfig::default().critic_hidden)]
    pub critic_hidden: usize,
    /// Actor hidden width (the flight network; 64 fits the CI budgets).
    #[arg(long, default_value_t = SacConfig::default().actor_hidden)]
    pub actor_hidden: usize,
    /// Reward weights and q_min (JSON, the fields of `RewardConfig`); default built in.
    #[arg(long)]
    pub reward: Option<PathBuf>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Continue the run in --out.
    #[arg(long)]
    pub resume: bool,
}

pub fn train_sac(args: TrainSacArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.transitions > 0 && args.envs > 0 && args.eval_every > 0 && args.train_cities > 0,
        "--transitions, --envs, --eval-every and --train-cities must be ≥ 1"
    );
    let mut config = SacConfig {
        transitions: args.transitions,
        warmup: args.warmup,
        updates_per_step: args.updates_per_step,
        train_cities: args.train_cities,
        validation_cities: args.validation_cities,
        eval_every: args.eval_every,
        critic_hidden: args.critic_hidden,
        actor_hidden: args.actor_hidden,
        seed: args.seed,
        ..SacConfig::default()
    };
    config.env.envs = args.envs;
    if let Some(path) = &args.reward {
        config.env.reward = RewardConfig::load(path)?;
    }
    let bar = crate::styled_bar(
        args.transitions as u64,
        "{elapsed_precise} [{bar:40}] {pos}/{len} transitions {msg} ({eta} left)",
    )?;
    let log = train(&config, &args.out, args.resume, |transitions, point| {
        bar.set_position(transitions as u64);
        if let Some(p) = point {
            let line = format!(
                "{:>8} transitions {:>7} updates: train return {:8.1} completion {:.2} | validation completion {:.2} actor share {:.2} length {:6.0} m min RSS {:6.1} dBm | α {:.3} critic loss {:.3}",
                p.transitions,
                p.updates,
                p.train_return,
                p.train_completion,
                p.validation_completion,
                p.validation_actor_share,
                p.validation_length_m,
                p.validation_min_rss_dbm,
                p.alpha,
                p.critic_loss
            );
            // The bar hides itself when stderr is not a terminal (a log file): print there.
            if bar.is_hidden() {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
        }
    })?;
    bar.finish();
    println!(
        "trained {} transitions, {} updates in {:.0} s ({:.0} transitions/s overall, {:.1} updates/s); best validation at {:?}; weights in {}",
        log.transitions,
        log.updates,
        log.elapsed_s,
        log.transitions_per_s,
        log.updates_per_s,
        log.best.map(|b| b.1),
        args.out.display()
    );
    Ok(())
}
