//! `ckmfly`: the host trainer's command line.

use std::path::PathBuf;
use std::process::ExitCode;

use ckmfly_trainer::export::demo;
use ckmfly_trainer::export::files::write_atomic;
use ckmfly_trainer::radio::npy::save_rss_npy;
use ckmfly_trainer::report::ckm_eval::{self, CkmEvalSettings};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    version,
    about = "ckmfly host trainer: CKM, routing, quantisation, flight packages"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ObjectiveArg {
    /// DDPM denoiser (ε-prediction), sampled with DDIM.
    Diffusion,
    /// The same UNet trained by plain regression.
    Regression,
    /// DDPM denoiser with v-prediction, sampled with DDIM.
    VDiffusion,
}

#[derive(Subcommand)]
enum Cmd {
    /// Evaluates CKM completion (baselines and trained networks) on maps training never saw.
    EvalCkm {
        /// Diffusion model folder (skipped when missing).
        #[arg(long, default_value = "models/ckm-diffusion")]
        diffusion: PathBuf,
        /// Regression UNet folder (skipped when missing).
        #[arg(long, default_value = "models/ckm-regression")]
        regression: PathBuf,
        /// Held-out procedural cities (seeds from 1,000,000).
        #[arg(long, default_value_t = 6)]
        test_maps: usize,
        /// Folder of ray-traced `.npy` maps (8 m cells).
        #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
        fixtures: PathBuf,
        /// Observed fractions of the free cells.
        #[arg(long, value_delimiter = ',', default_value = "0.01,0.05,0.1")]
        coverages: Vec<f64>,
        /// Diffusion samples averaged per map.
        #[arg(long, default_value_t = 4)]
        samples: usize,
        /// Maps for the DDIM-20 vs DDPM-1000 comparison (5 % random cells).
        #[arg(long, default_value_t = 4)]
        ddpm_maps: usize,
        /// Report folder (ckm_eval.json, ckm_eval.md, ckm_figure.png).
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
    /// Trains the CKM completion UNet on procedural cities (seeded, resumable).
    TrainCkm {
        /// What to learn.
        #[arg(long, value_enum)]
        objective: ObjectiveArg,
        /// Artifact folder (config.json, model.safetensors, training.json).
        #[arg(long)]
        out: PathBuf,
        /// Total optimiser steps.
        #[arg(long, default_value_t = 3000)]
        steps: usize,
        /// Maps per step.
        #[arg(long, default_value_t = 8)]
        batch: usize,
        /// Learning rate.
        #[arg(long, default_value_t = 1e-3)]
        lr: f64,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// UNet width at full resolution.
        #[arg(long, default_value_t = 16)]
        width: usize,
        /// Procedural training cities.
        #[arg(long, default_value_t = 256)]
        train_maps: usize,
        /// Continue from the checkpoint in --out.
        #[arg(long)]
        resume: bool,
        /// Start from the weights of this training folder (same width); a regression model
        /// starting a v-diffusion run gets its output layer negated.
        #[arg(long, conflicts_with = "resume")]
        init_from: Option<PathBuf>,
        /// Learning rate at the last step as a fraction of --lr (cosine decay in between).
        #[arg(long, default_value_t = 1.0)]
        final_lr_fraction: f64,
    },
    /// Writes the demo mission (package, true map, bench package) for the HIL harness.
    ExportDemo {
        /// Output folder.
        #[arg(long, default_value = "hil-sim/assets")]
        out: PathBuf,
    },
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::EvalCkm {
            diffusion,
            regression,
            test_maps,
            fixtures,
            coverages,
            samples,
            ddpm_maps,
            out,
        } => {
            ckm_eval::run(&CkmEvalSettings {
                diffusion,
                regression,
                test_maps,
                fixtures,
                coverages,
                samples,
                ddpm_maps,
                out,
            })?;
        }
        Cmd::TrainCkm {
            objective,
            out,
            steps,
            batch,
            lr,
            seed,
            width,
            train_maps,
            resume,
            init_from,
            final_lr_fraction,
        } => {
            use ckmfly_trainer::ckm::diffusion::model::UnetConfig;
            use ckmfly_trainer::ckm::diffusion::training::{Objective, TrainingConfig, train};
            anyhow::ensure!(
                steps > 0 && batch > 0 && train_maps > 0 && width >= 4,
                "--steps, --batch, --train-maps must be ≥ 1 and --width ≥ 4"
            );
            anyhow::ensure!(lr.is_finite() && lr > 0.0, "--lr must be a positive number");
            anyhow::ensure!(
                (0.0..=1.0).contains(&final_lr_fraction),
                "--final-lr-fraction must lie in [0, 1]"
            );
            let objective = match objective {
                ObjectiveArg::Diffusion => Objective::Diffusion,
                ObjectiveArg::Regression => Objective::Regression,
                ObjectiveArg::VDiffusion => Objective::VDiffusion,
            };
            let config =
                TrainingConfig::new(objective, UnetConfig::new().with_base_channels(width))
                    .with_steps(steps)
                    .with_batch(batch)
                    .with_learning_rate(lr)
                    .with_seed(seed)
                    .with_train_maps(train_maps)
                    .with_final_lr_fraction(final_lr_fraction)
                    .with_init_from(init_from.map(|p| p.display().to_string()));
            let bar = indicatif::ProgressBar::new(steps as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} loss {msg} ({eta} left)",
                )
                .map_err(|e| anyhow::anyhow!("progress style: {e}"))?,
            );
            let mut smoothed = None::<f64>;
            let log = train(&config, &out, resume, |step, loss| {
                let s = smoothed.map_or(loss, |s| 0.98 * s + 0.02 * loss);
                smoothed = Some(s);
                bar.set_position(step as u64);
                bar.set_message(format!("{s:.4}"));
            })?;
            bar.finish();
            println!(
                "trained {} steps in {:.0} s → {}",
                log.step,
                log.elapsed_s,
                out.display()
            );
        }
        Cmd::ExportDemo { out } => {
            let d = demo::build()?;
            let package = d
                .package
                .to_bytes()
                .map_err(|e| anyhow::anyhow!("encoding package: {e:?}"))?;
            let bench = d
                .bench_package
                .to_bytes()
                .map_err(|e| anyhow::anyhow!("encoding bench package: {e:?}"))?;
            write_atomic(&out.join("demo.ckmf"), &package)?;
            write_atomic(&out.join("bench_actor.ckmf"), &bench)?;
            save_rss_npy(&out.join("demo_truth.npy"), &d.truth)?;
            let free = d.truth.rss_dbm.iter().filter(|v| v.is_finite()).count();
            println!(
                "demo: {} UAVs, {} waypoints, {free} free cells of {}; package {} B, bench package {} B → {}",
                d.routes.len(),
                d.routes.iter().map(|r| r.waypoints_m.len()).sum::<usize>(),
                d.truth.rss_dbm.len(),
                package.len(),
                bench.len(),
                out.display()
            );
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
