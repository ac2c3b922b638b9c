//! `ckmfly`: the host trainer's command line.

use std::path::PathBuf;
use std::process::ExitCode;

use ckmfly_trainer::ckm::diffusion::data::Cities;
use ckmfly_trainer::export::demo;
use ckmfly_trainer::export::files::write_atomic;
use ckmfly_trainer::radio::npy::save_rss_npy;
use ckmfly_trainer::report::ckm_eval::{self, CkmEvalSettings};
use clap::{Parser, Subcommand};

mod plan_cli;
mod route_cli;
mod sac_cli;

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
    /// Correction of trend+kriging from the measurements and the city's geometry.
    Geo,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum MethodArg {
    /// The geometry model with --heights and --station, else diffusion.
    Auto,
    /// Nearest observed cell.
    Nearest,
    /// Inverse-distance weighting (power 2).
    Idw,
    /// Ordinary kriging.
    Kriging,
    /// Regression UNet.
    Regression,
    /// Conditional diffusion, DDIM-20.
    Diffusion,
    /// Distance + line-of-sight trend from --heights and --station, plus kriged residuals.
    TrendKriging,
    /// Trend+kriging corrected by the geometry UNet (--heights, --station; models/ckm-geo).
    GeoUnet,
}

#[derive(Subcommand)]
enum Cmd {
    /// The main job: procedural city → survey flights → time-accumulated CKM → diffusion
    /// completion → K-means → communication-aware order → SAC actor → one package per UAV →
    /// HIL Monte-Carlo on the true map against the distance-only baseline → one round of
    /// learning from the flight's RSS logs; table, figures and every file in --out.
    Demo(ckmfly_trainer::mission::demo::DemoSettings),
    /// Evaluates CKM completion (baselines and trained networks) on maps training never saw.
    EvalCkm(CkmEvalSettings),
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
        /// Compute device (gpu needs a build with `--features gpu`).
        #[arg(long, value_enum, default_value_t = ckmfly_trainer::device::ComputeDevice::Cpu)]
        device: ckmfly_trainer::device::ComputeDevice,
        /// Measurement noise σ range on the training observations, LOW,HIGH dB (geo only).
        #[arg(long, value_delimiter = ',', num_args = 2, default_values_t = [1.0, 3.0])]
        noise_db: Vec<f64>,
        /// GNSS error per axis on the training observations (m, geo only).
        #[arg(long, default_value_t = 1.5)]
        gnss_sigma_m: f64,
        /// Precomputed training examples (geo only).
        #[arg(long, default_value_t = 4000)]
        pool_samples: usize,
        /// Share of flight-path observations (geo only).
        #[arg(long, default_value_t = 0.5)]
        path_share: f64,
        /// Ray-traced maps with heights and stations (as the fixtures) added to the geometry
        /// model's training maps.
        #[arg(long)]
        train_fixtures: Option<PathBuf>,
        /// Stop after this many steps of the --steps schedule (early stopping).
        #[arg(long)]
        stop_after: Option<usize>,
        /// Procedural city distribution (varied: geo only).
        #[arg(long, value_enum, default_value_t = Cities::Classic)]
        cities: Cities,
    },
    /// Folds measurement logs into a time-accumulated CKM (state kept between runs) and
    /// completes it: writes k_raw, mean, std and lower-bound grids as float32 `.npy` (NaN =
    /// unobserved / no-fly).
    BuildCkm(BuildCkmArgs),
    /// Fits the diffusion model's spread scale on validation cities (seeds from 500,000) and
    /// writes it to calibration.json beside the weights.
    CalibrateCkm {
        /// Diffusion training folder.
        #[arg(long, default_value = "models/ckm-diffusion")]
        model: PathBuf,
        /// Validation cities.
        #[arg(long, default_value_t = 8)]
        maps: usize,
        /// Samples per map (as the evaluation uses).
        #[arg(long, default_value_t = 8)]
        samples: usize,
        /// Observed fractions pooled (random and path masks at each).
        #[arg(long, value_delimiter = ',', default_value = "0.01,0.05,0.1")]
        coverages: Vec<f64>,
    },
    /// Simulates survey flights over a map and writes their measurement log (CSV), the input
    /// `build-ckm` folds in.
    SimulateSurvey {
        /// Procedural city seed (evaluation seeds start at 1,000,000).
        #[arg(long, default_value_t = 1_000_042, conflicts_with = "truth")]
        city_seed: u64,
        /// Sample this `.npy` map (8 m cells) instead of a procedural city.
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Receivers (UAVs) flying at once.
        #[arg(long, default_value_t = 2)]
        receivers: u32,
        /// Straight legs per receiver, between random points.
        #[arg(long, default_value_t = 6)]
        legs: usize,
        /// Measurement noise (dB, Gaussian).
        #[arg(long, default_value_t = 1.0)]
        noise_db: f64,
        /// Start time of the log (s).
        #[arg(long, default_value_t = 0.0)]
        t0_s: f64,
        /// Seed of the waypoints and the noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Log to write.
        #[arg(long)]
        out: PathBuf,
        /// Also write the sampled map here (`.npy`, NaN = no-fly), e.g. for `build-ckm --free-from`.
        #[arg(long)]
        truth_out: Option<PathBuf>,
    },
    /// Trains the routing GAT (REINFORCE, greedy-rollout baseline) on instances over procedural
    /// cities (seeded, resumable).
    TrainRoute(route_cli::TrainRouteArgs),
    /// Trains the SAC actor the aircraft flies, through the firmware controller and the HIL
    /// plant over procedural cities (seeded, resumable).
    TrainSac(sac_cli::TrainSacArgs),
    /// The paper's comparison: six plan-and-fly methods and the oracle on held-out procedural
    /// cities and ray-traced maps, flown through the firmware and the HIL plant; writes
    /// out/eval_plan/eval_plan.{json,md} and figures.
    EvalPlan(ckmfly_trainer::report::plan_eval::PlanEvalSettings),
    /// Orders targets: a TSPLIB instance into a `.tour` file, or a mission (CKM + targets + UAV
    /// starts) into each UAV's ordered route as JSON.
    Route(route_cli::RouteArgs),
    /// Evaluates the routing methods (gaps to Held-Karp and to long ILS runs, the
    /// communication-aware objective over CKMs, TSPLIB, partitions); writes out/route_eval.*.
    EvalRoute(ckmfly_trainer::report::route_eval::RouteEvalSettings),
    /// Operator files and flash images of a package: package.bin, package.hex (Intel HEX at
    /// --flash-address), and per UAV uav{k}.plan (QGroundControl) and uav{k}.waypoints
    /// (ArduPilot), in WGS84 through the package's origin. The package is validated by the
    /// firmware's parser first.
    Export {
        /// Flight package.
        #[arg(long)]
        package: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out/export")]
        out: PathBuf,
        /// Flash address of the package slot (decimal or 0x hex).
        #[arg(long, default_value = "0x08080000", value_parser = parse_address)]
        flash_address: u32,
    },
    /// Plans a mission: logs or a completed CKM, targets, UAV starts, limits and the WGS84
    /// origin (flags or a mission file) → one validated flight package per UAV with its
    /// flash images and operator files, written whole or not at all.
    Plan(plan_cli::PlanArgs),
    /// Writes the demo mission (package, true map, bench package) for the HIL harness.
    ExportDemo {
        /// Output folder.
        #[arg(long, default_value = "hil-sim/assets")]
        out: PathBuf,
    },
}

/// A 32-bit address, decimal or `0x` hexadecimal.
pub(crate) fn parse_address(text: &str) -> Result<u32, String> {
    let parsed = match text.strip_prefix("0x").or_else(|| text.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(&hex.replace('_', ""), 16),
        None => text.replace('_', "").parse(),
    };
    parsed.map_err(|e| format!("`{text}` is not a 32-bit address: {e}"))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::EvalCkm(settings) => ckm_eval::run(&settings)?,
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
            device,
            noise_db,
            gnss_sigma_m,
            pool_samples,
            path_share,
            cities,
            stop_after,
            train_fixtures,
        } => {
            use ckmfly_trainer::ckm::diffusion::model::UnetConfig;
            use ckmfly_trainer::ckm::diffusion::training::{Objective, TrainingConfig, train_on};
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
                ObjectiveArg::Geo => Objective::GeoResidual,
            };
            let geo = objective == Objective::GeoResidual;
            anyhow::ensure!(
                (0.0..=1.0).contains(&path_share),
                "--path-share must lie in [0, 1]"
            );
            let config = TrainingConfig::new(
                objective,
                UnetConfig::new()
                    .with_base_channels(width)
                    .with_in_channels(objective.input_channels()),
            )
            .with_noise_db(if geo {
                [noise_db[0], noise_db[1]]
            } else {
                [0.0, 0.0]
            })
            .with_gnss_sigma_m(if geo { gnss_sigma_m } else { 0.0 })
            .with_pool_samples(pool_samples.max(1))
            .with_path_share(if geo { path_share } else { 0.3 })
            .with_stop_after(stop_after)
            .with_train_fixtures(train_fixtures.map(|p| p.display().to_string()))
            .with_cities(cities)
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
            let log = train_on(&config, &out, resume, device.device()?, |step, loss| {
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
        Cmd::BuildCkm(args) => build_ckm(args)?,
        Cmd::Plan(args) => plan_cli::run(args)?,
        Cmd::Demo(settings) => {
            let report = ckmfly_trainer::mission::demo::run(&settings)?;
            println!("{}", ckmfly_trainer::mission::demo::table(&report));
            println!(
                "demo: {:.0} s → {} (demo.md, demo.json, figures/, plan*/uav*/package.bin, flights/*.ckrl)",
                report.elapsed_s,
                settings.out.display()
            );
        }
        Cmd::TrainRoute(args) => route_cli::train_route(args)?,
        Cmd::TrainSac(args) => sac_cli::train_sac(args)?,
        Cmd::EvalPlan(settings) => {
            let report = ckmfly_trainer::report::plan_eval::run(&settings)?;
            println!(
                "eval-plan: {} rows in {:.0} s → {}",
                report.rows.len(),
                report.elapsed_s,
                settings.out.display()
            );
        }
        Cmd::Route(args) => route_cli::route(args)?,
        Cmd::EvalRoute(settings) => ckmfly_trainer::report::route_eval::run(&settings)?,
        Cmd::CalibrateCkm {
            model,
            maps,
            samples,
            coverages,
        } => {
            use ckmfly_trainer::ckm::diffusion::inference::{CALIBRATION_FILE, CkmNet};
            use ckmfly_trainer::ckm::evaluate::fit_spread_scale;
            anyhow::ensure!(
                maps >= 1 && samples >= 2,
                "--maps must be ≥ 1 and --samples ≥ 2"
            );
            anyhow::ensure!(
                coverages.iter().all(|c| *c > 0.0 && *c < 1.0),
                "--coverages must lie in (0, 1)"
            );
            let net = CkmNet::load_uncalibrated(&model)?;
            let mut fit = fit_spread_scale(&net, maps, samples, &coverages)?;
            fit.weights_crc64 = Some(ckmfly_trainer::ckm::diffusion::inference::weights_crc64(
                &model.join("model.safetensors"),
            )?);
            write_atomic(
                &model.join(CALIBRATION_FILE),
                serde_json::to_string_pretty(&fit)?.as_bytes(),
            )?;
            println!(
                "{} cells: RMSE {:.2} dB, raw RMS spread {:.2} dB → spread scale {:.3} in {}",
                fit.cells,
                fit.rmse_db,
                fit.rms_spread_db,
                fit.spread_scale,
                model.join(CALIBRATION_FILE).display()
            );
        }
        Cmd::SimulateSurvey {
            city_seed,
            truth,
            receivers,
            legs,
            noise_db,
            t0_s,
            seed,
            out,
            truth_out,
        } => {
            use ckmfly_trainer::ckm::log::write_log;
            use ckmfly_trainer::ckm::survey::random_survey;
            anyhow::ensure!(
                receivers >= 1 && legs >= 1,
                "--receivers and --legs must be ≥ 1"
            );
            anyhow::ensure!(
                noise_db.is_finite() && noise_db >= 0.0 && t0_s.is_finite(),
                "--noise-db must be ≥ 0 and --t0-s finite"
            );
            let map = match &truth {
                Some(path) => ckmfly_trainer::radio::npy::load_rss_npy(path, 8.0)?,
                None => ckmfly_trainer::ckm::diffusion::data::procedural_map(city_seed),
            };
            let samples = random_survey(&map, receivers, legs, noise_db, t0_s, seed);
            write_log(&out, &samples)?;
            if let Some(path) = &truth_out {
                save_rss_npy(path, &map)?;
            }
            println!(
                "{} samples from {receivers} receivers → {}",
                samples.len(),
                out.display()
            );
        }
        Cmd::Export {
            package,
            out,
            flash_address,
        } => {
            let bytes = std::fs::read(&package)
                .map_err(|e| anyhow::anyhow!("reading {}: {e}", package.display()))?;
            let files = ckmfly_trainer::export::operator::export_all(&bytes, &out, flash_address)
                .map_err(|e| anyhow::anyhow!("exporting {}: {e:#}", package.display()))?;
            for file in files {
                println!("wrote {}", file.display());
            }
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

#[derive(clap::Args)]
struct BuildCkmArgs {
    /// Measurement logs (CSV `time_s,receiver,x_m,y_m,rss_dbm`) or aircraft flight RSS logs
    /// (`.ckrl`, on this grid) to fold in.
    #[arg(long = "log")]
    logs: Vec<PathBuf>,
    /// Output folder (k_raw.npy, mean.npy, std.npy, lower.npy).
    #[arg(long, default_value = "out/ckm")]
    out: PathBuf,
    /// Accumulator state: read if present, updated with --log files [default: OUT/state.json].
    #[arg(long)]
    state: Option<PathBuf>,
    /// A grid whose finite cells are flyable (sets rows and columns); all cells otherwise.
    #[arg(long)]
    free_from: Option<PathBuf>,
    /// Grid rows (ignored with --free-from).
    #[arg(long, default_value_t = 64)]
    rows: u16,
    /// Grid columns (ignored with --free-from).
    #[arg(long, default_value_t = 64)]
    cols: u16,
    /// Cell size (m).
    #[arg(long, default_value_t = 8.0)]
    cell_m: f64,
    /// Low x edge of the grid in the log's frame (m).
    #[arg(long, default_value_t = 0.0)]
    origin_x_m: f64,
    /// Low y edge of the grid in the log's frame (m).
    #[arg(long, default_value_t = 0.0)]
    origin_y_m: f64,
    /// Completion method.
    #[arg(long, value_enum, default_value_t = MethodArg::Auto)]
    method: MethodArg,
    /// Training folder of the learned methods [default: models/ckm-diffusion or
    /// models/ckm-regression].
    #[arg(long)]
    model: Option<PathBuf>,
    /// Diffusion samples (their mean and spread are written).
    #[arg(long, default_value_t = 8)]
    samples: usize,
    /// Seed of the diffusion samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Lower bound = mean − z·spread.
    #[arg(long, default_value_t = 1.645)]
    z: f32,
    /// Surface heights on the grid (.npy, m: buildings and terrain), for trend-kriging.
    #[arg(long)]
    heights: Option<PathBuf>,
    /// Base station x_m,y_m,z_m (z in the heights' frame); repeat for each, for trend-kriging.
    #[arg(long, value_parser = plan_cli::parse_station)]
    station: Vec<[f64; 3]>,
    /// Flight altitude in the heights' frame (m), for trend-kriging.
    #[arg(long, default_value_t = 40.0)]
    altitude_m: f64,
}

fn build_ckm(args: BuildCkmArgs) -> anyhow::Result<()> {
    use ckmfly_shared::grid::GridSpec;
    use ckmfly_trainer::ckm::build::CkmState;
    use ckmfly_trainer::ckm::complete::Sparse;
    use ckmfly_trainer::radio::map::RadioMap;
    use ckmfly_trainer::radio::npy::load_rss_npy;
    anyhow::ensure!(
        args.cell_m.is_finite() && args.cell_m >= 0.01,
        "--cell-m must be at least 0.01 m"
    );
    anyhow::ensure!(
        [args.origin_x_m, args.origin_y_m]
            .iter()
            .all(|v| v.is_finite() && v.abs() < 2.0e6),
        "--origin-x-m / --origin-y-m must be finite and within ±2,000 km"
    );
    anyhow::ensure!(args.z.is_finite() && args.z >= 0.0, "--z must be ≥ 0");
    let free = match &args.free_from {
        Some(path) => Some(load_rss_npy(path, args.cell_m)?),
        None => None,
    };
    let (rows, cols) = free
        .as_ref()
        .map_or((args.rows, args.cols), |m| (m.grid.rows, m.grid.cols));
    anyhow::ensure!(rows >= 2 && cols >= 2, "the grid needs at least 2×2 cells");
    let to_mm = |v: f64| (v * 1000.0).round() as i32;
    let grid = GridSpec::square_cells(
        to_mm(args.origin_x_m),
        to_mm(args.origin_y_m),
        rows,
        cols,
        to_mm(args.cell_m),
    );
    anyhow::ensure!(
        grid.is_valid(),
        "grid {rows}×{cols} of {} m cells does not fit in ±2,147 km",
        args.cell_m
    );
    let state_path = args
        .state
        .clone()
        .unwrap_or_else(|| args.out.join("state.json"));
    let mut state = CkmState::open(&state_path, grid)?;
    anyhow::ensure!(
        !args.logs.is_empty() || !state.logs.is_empty(),
        "no --log given and {} holds none: nothing to build from",
        state_path.display()
    );
    for log in &args.logs {
        let n = state.add_log(log)?;
        println!("{}: {n} samples", log.display());
    }
    let k_raw = state.accumulator.k_raw();
    let fill: Vec<bool> = match &free {
        Some(map) => map.free_mask(),
        None => vec![true; k_raw.len()],
    };
    let method = match args.method {
        MethodArg::Auto => "auto",
        MethodArg::Nearest => "nearest",
        MethodArg::Idw => "idw",
        MethodArg::Kriging => "kriging",
        MethodArg::Regression => "regression",
        MethodArg::Diffusion => "diffusion",
        MethodArg::TrendKriging => "trend-kriging",
        MethodArg::GeoUnet => "geo-unet",
    };
    let geometry = args
        .heights
        .as_deref()
        .map(|path| {
            ckmfly_trainer::ckm::trend::LinkGeometry::load(
                path,
                grid,
                args.cell_m,
                &args.station,
                args.altitude_m,
            )
            .map_err(|e| e.context("--heights / --station"))
        })
        .transpose()?;
    let completer = ckmfly_trainer::mission::completer(
        method,
        args.model.as_deref(),
        args.samples,
        args.seed,
        geometry.as_ref(),
    )?;
    completer.check_cell_m(args.cell_m)?;
    let done = completer.complete(&Sparse {
        rows: rows as usize,
        cols: cols as usize,
        observed_dbm: &k_raw,
        fill: &fill,
    })?;
    let lower = done.lower_bound_dbm(args.z);
    let spread: Vec<f32> = done
        .std_db
        .iter()
        .zip(&done.mean_dbm)
        .map(|(&s, m)| if m.is_finite() { s } else { f32::NAN })
        .collect();
    // Every grid is written before the state, so a failed run leaves the old state to retry.
    for (name, values) in [
        ("k_raw.npy", &k_raw),
        ("mean.npy", &done.mean_dbm),
        ("std.npy", &spread),
        ("lower.npy", &lower),
    ] {
        let map = RadioMap {
            grid,
            rss_dbm: values.clone(),
        };
        save_rss_npy(&args.out.join(name), &map)?;
    }
    state.save(&state_path)?;
    println!(
        "{} logs, {:.1} % of cells observed → {} (k_raw, mean, std, lower = mean − {}·std), state {}",
        state.logs.len(),
        100.0 * state.accumulator.coverage(),
        args.out.display(),
        args.z,
        state_path.display()
    );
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
