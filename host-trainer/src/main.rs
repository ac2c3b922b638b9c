//! `ckmfly`: the host trainer's command line.

use std::path::PathBuf;
use std::process::ExitCode;

use ckmfly_trainer::export::demo;
use ckmfly_trainer::export::files::write_atomic;
use ckmfly_trainer::radio::npy::save_rss_npy;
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
        #[arg(long, default_value_t = 2)]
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
            eval_ckm(
                &diffusion,
                &regression,
                test_maps,
                &fixtures,
                &coverages,
                samples,
                ddpm_maps,
                &out,
            )?;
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

#[allow(clippy::too_many_arguments)]
fn eval_ckm(
    diffusion: &std::path::Path,
    regression: &std::path::Path,
    test_maps: usize,
    fixtures: &std::path::Path,
    coverages: &[f64],
    samples: usize,
    ddpm_maps: usize,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    use ckmfly_trainer::ckm::complete::{
        Completion, InverseDistance, NearestNeighbour, OrdinaryKriging, rmse_unobserved,
    };
    use ckmfly_trainer::ckm::diffusion::data::MaskKind;
    use ckmfly_trainer::ckm::diffusion::inference::{CkmNet, LearnedCompletion, Sampler};
    use ckmfly_trainer::ckm::evaluate::{Observation, calibration, cases, evaluate, table};
    use ckmfly_trainer::report::figure::{Panel, draw};
    use rand::SeedableRng;
    anyhow::ensure!(
        coverages.iter().all(|c| *c > 0.0 && *c < 1.0),
        "--coverages must lie in (0, 1)"
    );
    let cases = cases(test_maps, fixtures.exists().then_some(fixtures))?;
    let mut methods: Vec<Box<dyn Completion>> = vec![
        Box::new(NearestNeighbour),
        Box::new(InverseDistance { power: 2.0 }),
        Box::new(OrdinaryKriging { max_points: 600 }),
    ];
    let mut notes = Vec::new();
    match CkmNet::load(regression) {
        Ok(net) => methods.push(Box::new(LearnedCompletion {
            net,
            sampler: Sampler::Ddim(1),
            samples: 1,
            label: "unet-regression",
        })),
        Err(e) => notes.push(format!("regression UNet skipped: {e:#}")),
    }
    match CkmNet::load(diffusion) {
        Ok(net) => methods.push(Box::new(LearnedCompletion {
            net,
            sampler: Sampler::Ddim(20),
            samples,
            label: "diffusion-ddim20",
        })),
        Err(e) => notes.push(format!("diffusion skipped: {e:#}")),
    }
    for n in &notes {
        eprintln!("note: {n}");
    }
    let refs: Vec<&dyn Completion> = methods.iter().map(|m| m.as_ref()).collect();
    let rows = evaluate(
        &cases,
        &refs,
        coverages,
        &[MaskKind::Random, MaskKind::Path],
        2026,
    );
    let mut report = table(&rows);
    // DDIM-20 against DDPM-1000, one sample each, on the first procedural maps at 5 % random.
    if let Ok(net) = CkmNet::load(diffusion) {
        let mut lines = vec![
            "| sampler | maps | RMSE dB | s/map |".to_string(),
            "| --- | --- | --- | --- |".to_string(),
        ];
        for (label, sampler) in [("DDIM-20", Sampler::Ddim(20)), ("DDPM-1000", Sampler::Ddpm)] {
            let (mut rmse, mut secs, mut n) = (0.0, 0.0, 0);
            for case in cases
                .iter()
                .filter(|c| c.source == "procedural")
                .take(ddpm_maps)
            {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
                let obs = Observation::draw(&case.map, 0.05, MaskKind::Random, &mut rng);
                let sparse = obs.sparse();
                let start = std::time::Instant::now();
                let done = net.complete(&sparse, sampler, 1, 5)?;
                secs += start.elapsed().as_secs_f64();
                rmse += rmse_unobserved(&done.mean_dbm, &case.map, &sparse);
                n += 1;
            }
            if n > 0 {
                lines.push(format!(
                    "| {label} | {n} | {:.2} | {:.2} |",
                    rmse / n as f64,
                    secs / n as f64
                ));
            }
        }
        report.push('\n');
        report.push_str(&lines.join("\n"));
        report.push('\n');
        // Is the spread worth a lower confidence bound? 5 % random cells, every test map.
        let z = 1.645;
        let mut lines = vec![
            format!(
                "\n| maps | samples | RMSE dB | RMS spread dB | truth ≥ mean − {z}·spread | corr(abs error, spread) |"
            ),
            "| --- | --- | --- | --- | --- | --- |".to_string(),
        ];
        for source in ["procedural", "raytraced"] {
            let subset: Vec<_> = cases.iter().filter(|c| c.source == source).collect();
            let mut sums = [0.0f64; 4];
            for (k, case) in subset.iter().enumerate() {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17 + k as u64);
                let obs = Observation::draw(&case.map, 0.05, MaskKind::Random, &mut rng);
                let done = net.complete(&obs.sparse(), Sampler::Ddim(20), samples.max(2), 5)?;
                let c = calibration(
                    &done.mean_dbm,
                    &done.std_db,
                    &case.map,
                    &obs.observed_dbm,
                    z,
                );
                for (s, v) in sums.iter_mut().zip([
                    c.rmse_db,
                    c.rms_spread_db,
                    c.lower_bound_coverage,
                    c.error_spread_correlation,
                ]) {
                    *s += v / subset.len() as f64;
                }
            }
            if !subset.is_empty() {
                lines.push(format!(
                    "| {source} ×{} | {} | {:.2} | {:.2} | {:.1} % | {:.2} |",
                    subset.len(),
                    samples.max(2),
                    sums[0],
                    sums[1],
                    100.0 * sums[2],
                    sums[3]
                ));
            }
        }
        report.push_str(&lines.join("\n"));
        report.push('\n');
        // The figure, on the first procedural map at 5 % random cells.
        if let Some(case) = cases.iter().find(|c| c.source == "procedural") {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let obs = Observation::draw(&case.map, 0.05, MaskKind::Random, &mut rng);
            let (mask, observed, free) = (
                obs.mask.as_slice(),
                obs.observed_dbm.as_slice(),
                obs.free.as_slice(),
            );
            let sparse = obs.sparse();
            let done = net.complete(&sparse, Sampler::Ddim(20), samples.max(2), 9)?;
            let finite: Vec<f32> = case
                .map
                .rss_dbm
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            let (lo, hi) = finite
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let mask_img: Vec<f32> = mask
                .iter()
                .zip(free)
                .map(|(&m, &f)| {
                    if !f {
                        f32::NAN
                    } else if m {
                        1.0
                    } else {
                        0.0
                    }
                })
                .collect();
            let error: Vec<f32> = done
                .mean_dbm
                .iter()
                .zip(&case.map.rss_dbm)
                .map(|(e, t)| (e - t).abs())
                .collect();
            let spread: Vec<f32> = done
                .std_db
                .iter()
                .zip(free)
                .map(|(&s, &f)| if f { s } else { f32::NAN })
                .collect();
            let max_spread = spread
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0f32, f32::max);
            let figure = out.join("ckm_figure.png");
            let legend = draw(
                &figure,
                case.map.rows(),
                case.map.cols(),
                &[
                    Panel {
                        title: "(a) measurements dBm",
                        values: observed,
                        lo,
                        hi,
                    },
                    Panel {
                        title: "(b) mask",
                        values: &mask_img,
                        lo: 0.0,
                        hi: 1.0,
                    },
                    Panel {
                        title: "(c) DDIM-20 mean dBm",
                        values: &done.mean_dbm,
                        lo,
                        hi,
                    },
                    Panel {
                        title: "(d) ground truth dBm",
                        values: &case.map.rss_dbm,
                        lo,
                        hi,
                    },
                    Panel {
                        title: "(e) |error| dB",
                        values: &error,
                        lo: 0.0,
                        hi: 15.0,
                    },
                    Panel {
                        title: "(f) spread dB",
                        values: &spread,
                        lo: 0.0,
                        hi: max_spread.max(0.1),
                    },
                ],
            )?;
            println!("wrote {} (viridis, low = dark):", figure.display());
            for line in &legend {
                println!("  {line}");
            }
        }
    }
    for n in &notes {
        report.push_str(&format!("\nnote: {n}\n"));
    }
    print!("{report}");
    write_atomic(&out.join("ckm_eval.md"), report.as_bytes())?;
    write_atomic(
        &out.join("ckm_eval.json"),
        serde_json::to_string_pretty(&rows)?.as_bytes(),
    )?;
    println!("wrote {}", out.join("ckm_eval.json").display());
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
