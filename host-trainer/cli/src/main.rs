//! `ckmfly`: the host side's command line. Thin by design: clap parses the flags into each
//! library's own settings (names as typed enums, parsed once here), the libraries do the work,
//! and errors are printed once, with their context.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use ckmfly_operator::export::Autopilot;
use ckmfly_operator::flash::FlashTarget;

use ckmfly_ckm::build::CompletionMethod;
use ckmfly_mission::assets as demo;
use ckmfly_nn::device::ComputeDevice;
use ckmfly_radio::files::write_atomic;
use ckmfly_radio::npy::save_rss_npy;
use ckmfly_radio::procedural::Cities;
use ckmfly_unet::training::Objective;
use clap::{Parser, Subcommand};

use choice::choice;
use settings::{CkmEvalArgs, DemoArgs, PlanEvalArgs, RouteEvalArgs, SurveyEvalArgs};

mod choice;
mod corpus_cli;
mod plan_cli;
mod route_cli;
mod sac_cli;
mod settings;
mod signing_cli;

#[derive(Parser)]
#[command(
    version,
    about = "ckmfly host trainer: CKM, routing, quantisation, flight packages"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// The main job: procedural city → survey flights → time-accumulated CKM → geometry-aware
    /// completion → K-means → communication-aware order and legs → one package per UAV →
    /// HIL Monte-Carlo on the true map against the distance-only baseline → one round of
    /// learning from the flight's RSS logs; table, figures and every file in --out.
    Demo(DemoArgs),
    /// Plans the ray-traced city corpus: synthetic cities of five styles as Sionna RT scenes
    /// (Mitsuba XML + PLY), their height rasters and stations, the render jobs split by city.
    GenCorpus(corpus_cli::GenCorpusArgs),
    /// Checks a rendered corpus (split by city, grids, stations) and measures every map's
    /// speckle before and after de-speckling: `<corpus>/speckle.json`.
    CorpusCheck(corpus_cli::CorpusCheckArgs),
    /// Evaluates CKM completion (baselines and trained networks) on maps training never saw.
    EvalCkm(CkmEvalArgs),
    /// Trains the CKM completion UNet on procedural cities (seeded, resumable).
    TrainCkm(TrainCkmArgs),
    /// Folds measurement logs into a time-accumulated CKM (state kept between runs) and
    /// completes it: writes k_raw, mean, std and lower-bound grids as float32 `.npy` (NaN =
    /// unobserved / no-fly).
    BuildCkm(BuildCkmArgs),
    /// Fits the diffusion model's spread scale on validation cities (seeds from 500,000) and
    /// writes it to calibration.json beside the weights.
    CalibrateCkm(CalibrateCkmArgs),
    /// Fits the split-conformal calibration of a completion method's lower bound on validation
    /// cities and the selection scene (survey, survey + flight log and random masks; binned by
    /// distance to the nearest measurement) and writes conformal.json beside its weights
    /// (models/conformal-<method>/ for the methods without weights).
    CalibrateBound(CalibrateBoundArgs),
    /// Calibrates the plan's path-level statement of each UAV tour's worst link from
    /// `eval-plan --split validation` runs (split-conformal on the tours' flown minima); writes
    /// path_conformal.json beside the completion method's conformal.json.
    CalibratePathBound(CalibratePathBoundArgs),
    /// How far each method's calibrated lower bound holds on held-out maps (test cities and the
    /// ray-traced scenes but etoile) under survey, survey + flight and random masks: coverage
    /// per mask and distance bin, width, corr(|error|, spread), RMSE; writes
    /// out/eval_bound/eval_bound.{md,json}.
    EvalBound(EvalBoundArgs),
    /// Redraws the learning curve of training folders (CKM, GAT, SAC) from their training.json,
    /// with titles and axes: learning_curve.<png|svg> in each folder.
    LearningCurves(LearningCurvesArgs),
    /// Simulates survey flights over a map and writes their measurement log (CSV), the input
    /// `build-ckm` folds in.
    SimulateSurvey(SimulateSurveyArgs),
    /// Trains the routing GAT (REINFORCE, greedy-rollout baseline) on instances over procedural
    /// cities (seeded, resumable).
    TrainRoute(route_cli::TrainRouteArgs),
    /// Trains the SAC actor the aircraft flies, through the firmware controller and the HIL
    /// plant over procedural cities (seeded, resumable).
    TrainSac(sac_cli::TrainSacArgs),
    /// The paper's comparison: six plan-and-fly methods and the oracle on held-out procedural
    /// cities and ray-traced maps, flown through the firmware and the HIL plant; writes
    /// out/eval_plan/eval_plan.{json,md} and figures.
    EvalPlan(PlanEvalArgs),
    /// What one more survey flight buys the next mission: the active survey (`survey-plan`)
    /// against lawn-mower and random-leg surveys of the same length, each folded into the
    /// two-day survey's CKM, re-planned and flown on held-out maps; writes
    /// out/eval_survey/eval_survey.{md,json}.
    EvalSurvey(SurveyEvalArgs),
    /// Orders targets: a TSPLIB instance into a `.tour` file, or a mission (CKM + targets + UAV
    /// starts) into each UAV's ordered route as JSON.
    Route(route_cli::RouteArgs),
    /// Evaluates the routing methods (gaps to Held-Karp and to long ILS runs, the
    /// communication-aware objective over CKMs, TSPLIB, partitions); writes out/route_eval.*.
    EvalRoute(RouteEvalArgs),
    /// Operator files and flash images of a package: package.bin, package.hex (Intel HEX at
    /// --flash-address), and per UAV uav{k}.plan (QGroundControl) and uav{k}.waypoints
    /// (ArduPilot), in WGS84 through the package's origin. The package is validated by the
    /// firmware's parser first.
    Export(ExportArgs),
    /// A new operator signing key (Ed25519): `operator.key` (PKCS#8 PEM, secret),
    /// `operator.pub` beside it, the key a boot stage is built to trust
    /// (`CKMFLY_TRUSTED_KEYS=operator.pub`, target-m4/build.rs), and `operator.counter`, the
    /// sequence numbers its packages get.
    Keygen(signing_cli::KeygenArgs),
    /// A signed key-update record that makes aircraft trust a new operator key or retire one,
    /// flashed into their key-update slot; signed by a key they trust now.
    KeyUpdate(signing_cli::KeyUpdateArgs),
    /// What an aircraft would say about a package: signature, retired signer, sequence number
    /// against its record, validity window at a GNSS time; the same checks as its boot stage.
    Verify(signing_cli::VerifyArgs),
    /// Plans a mission: logs or a completed CKM, targets, UAV starts, limits and the WGS84
    /// origin (flags or a mission file) → one validated flight package per UAV with its
    /// flash images and operator files, written whole or not at all.
    Plan(plan_cli::PlanArgs),
    /// The next survey flight for a mission: from the mission file's logs, each UAV's flight of
    /// `--budget-m` through the cells whose bound decides the mission's corridors (or a
    /// lawn-mower / random-leg layout), as packages, flash images and operator files; its
    /// flight RSS logs go back into `ckm.logs`.
    SurveyPlan(plan_cli::SurveyPlanArgs),
    /// Writes the demo mission (package, true map, bench package) for the HIL harness.
    ExportDemo(ExportDemoArgs),
    /// Writes the demo mission flown by actors built to break the flight envelope (bang-bang,
    /// erratic, random, and a SAC actor trained against it), one package each, for
    /// `ckmfly-hil faults`.
    ExportAdversaries(ExportAdversariesArgs),
}

#[derive(clap::Args)]
struct TrainCkmArgs {
    /// What to learn.
    #[arg(long, value_parser = choice::<Objective>())]
    objective: Objective,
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
    #[arg(long, value_parser = choice::<ComputeDevice>(), default_value_t = ComputeDevice::Cpu)]
    device: ComputeDevice,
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
    #[arg(long, value_parser = choice::<Cities>(), default_value_t = Cities::Classic)]
    cities: Cities,
    /// Share of the training examples drawn from the procedural cities when
    /// --train-fixtures adds ray-traced maps (default: every map equally likely).
    #[arg(long)]
    procedural_share: Option<f64>,
}

#[derive(clap::Args)]
struct CalibrateCkmArgs {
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
}

#[derive(clap::Args)]
struct CalibrateBoundArgs {
    /// The completion method to calibrate.
    #[arg(long, value_parser = choice::<CompletionMethod>())]
    method: CompletionMethod,
    /// Training folder of a learned method [default: the method's shipped folder].
    #[arg(long)]
    model: Option<PathBuf>,
    /// Validation cities (seeds from 500,000).
    #[arg(long, default_value_t = 24)]
    maps: usize,
    /// Folder of ray-traced maps whose selection scene joins the calibration maps.
    #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
    fixtures: PathBuf,
    /// The scene of --fixtures calibrated on (`city` for the corpus's validation split).
    #[arg(long, default_value = ckmfly_ckm::calibrate::SELECTION_SCENE)]
    selection_scene: String,
    /// Seed of the masks.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(clap::Args)]
struct CalibratePathBoundArgs {
    /// `eval-plan --split validation` output folders (eval_plan.json and missions.json).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Share of UAV tours the statement is to hold on.
    #[arg(long, default_value_t = 0.95)]
    confidence: f64,
    /// Least per-cell half-width a tour's score is divided by (dB): keeps a tour over
    /// observed cells, whose bound is the measurement itself, from setting the widening.
    #[arg(long, default_value_t = ckmfly_fronts::promise::DEFAULT_FLOOR_DB)]
    floor_db: f64,
    /// The statement covers the cells within this distance of the planned tour (m), since
    /// the aircraft flies the plan only to within its cross-track error; at most the
    /// corridor the runs recorded.
    #[arg(long, default_value_t = ckmfly_fronts::promise::DEFAULT_CORRIDOR_M)]
    corridor_m: f64,
    /// Write here instead of beside the weights the runs completed with.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args)]
struct LearningCurvesArgs {
    /// Training folders [default: every shipped model].
    folders: Vec<PathBuf>,
    /// Format of the figures.
    #[arg(long, value_parser = choice::<ckmfly_report::render::FigureFormat>(), default_value_t = ckmfly_report::render::FigureFormat::Png)]
    figure_format: ckmfly_report::render::FigureFormat,
}

#[derive(clap::Args)]
struct EvalBoundArgs {
    /// Methods, comma-separated [default: every method with a calibration].
    #[arg(long, value_delimiter = ',', value_parser = choice::<CompletionMethod>())]
    methods: Vec<CompletionMethod>,
    /// Held-out procedural cities (seeds from 1,000,000).
    #[arg(long, default_value_t = 24)]
    cities: usize,
    /// Ray-traced maps (every scene but the selection scene is held out).
    #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
    fixtures: PathBuf,
    /// The scene the calibrations were fitted on, left out.
    #[arg(long, default_value = ckmfly_ckm::calibrate::SELECTION_SCENE)]
    selection_scene: String,
    /// Validation cities (where choices are made) instead of the held-out test cities; give
    /// a validation --fixtures folder with it.
    #[arg(long)]
    validation: bool,
    /// Training folder of the learned methods [default: their shipped folders]; its
    /// conformal.json is the calibration used.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Confidence level of the bound.
    #[arg(long, default_value_t = 0.95)]
    confidence: f64,
    /// Diffusion samples.
    #[arg(long, default_value_t = 8)]
    samples: usize,
    /// Seed of the masks.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/eval_bound")]
    out: PathBuf,
}

#[derive(clap::Args)]
struct SimulateSurveyArgs {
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
}

#[derive(clap::Args)]
struct ExportArgs {
    /// Flight package.
    #[arg(long)]
    package: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "out/export")]
    out: PathBuf,
    /// Flash address of the package slot (decimal or 0x hex).
    #[arg(long, default_value = "0x08080000", value_parser = parse_address, allow_hyphen_values = true)]
    flash_address: u32,
    /// Flight controller whose flash the slot is checked against.
    #[arg(long, value_parser = choice::<FlashTarget>(), default_value_t = FlashTarget::Stm32f405)]
    target: FlashTarget,
    /// Autopilot of the `.plan` files.
    #[arg(long, value_parser = choice::<Autopilot>(), default_value_t = Autopilot::Px4)]
    autopilot: Autopilot,
    /// Replace an existing output folder (it is kept if anything fails).
    #[arg(long)]
    force: bool,
    /// Sign the package with this operator key (`ckmfly keygen`) before exporting, with its
    /// counter's next number; an already signed package is re-signed.
    #[arg(long)]
    sign_key: Option<PathBuf>,
    #[command(flatten)]
    validity: signing_cli::ValidityArgs,
}

#[derive(clap::Args)]
struct ExportDemoArgs {
    /// Output folder.
    #[arg(long, default_value = "hil-sim/assets")]
    out: PathBuf,
}

#[derive(clap::Args)]
struct ExportAdversariesArgs {
    /// Output folder (one `<name>.ckmf` per adversary).
    #[arg(long, default_value = "out/adversaries")]
    out: PathBuf,
    /// SAC actor folder trained against the envelope (`train-sac --reward
    /// models/adversarial/reward.json`), exported as `adversarial_sac.ckmf`.
    #[arg(long)]
    sac: Option<PathBuf>,
}

/// A progress bar of `len` steps drawn with indicatif's `template`.
pub(crate) fn styled_bar(len: u64, template: &str) -> anyhow::Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .map_err(|e| anyhow::anyhow!("progress style: {e}"))?,
    );
    Ok(bar)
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
        Cmd::Demo(args) => demo_cmd(args.into()),
        Cmd::GenCorpus(args) => corpus_cli::gen_corpus(args),
        Cmd::CorpusCheck(args) => corpus_cli::corpus_check(args),
        Cmd::EvalCkm(args) => ckmfly_eval_maps::ckm_eval::run(&args.into()),
        Cmd::TrainCkm(args) => train_ckm(args),
        Cmd::BuildCkm(args) => build_ckm(args),
        Cmd::CalibrateCkm(args) => calibrate_ckm(args),
        Cmd::CalibrateBound(args) => calibrate_bound(args),
        Cmd::CalibratePathBound(args) => calibrate_path_bound(args),
        Cmd::EvalBound(args) => eval_bound(args),
        Cmd::LearningCurves(args) => learning_curves(args),
        Cmd::SimulateSurvey(args) => simulate_survey(args),
        Cmd::TrainRoute(args) => route_cli::train_route(args),
        Cmd::TrainSac(args) => sac_cli::train_sac(args),
        Cmd::EvalPlan(args) => eval_plan(args.try_into()?),
        Cmd::EvalSurvey(args) => {
            let settings: ckmfly_eval::survey_eval::SurveyEvalSettings = args.into();
            let report = ckmfly_eval::survey_eval::run(&settings)?;
            println!(
                "eval-survey: {} rows in {:.0} s → {}",
                report.rows.len(),
                report.elapsed_s,
                settings.out.display()
            );
            Ok(())
        }
        Cmd::Route(args) => route_cli::route(args),
        Cmd::EvalRoute(args) => ckmfly_eval::route_eval::run(&args.into()),
        Cmd::Export(args) => export(args),
        Cmd::Keygen(args) => signing_cli::keygen(args),
        Cmd::KeyUpdate(args) => signing_cli::key_update(args),
        Cmd::Verify(args) => signing_cli::verify(args),
        Cmd::Plan(args) => plan_cli::run(args),
        Cmd::SurveyPlan(args) => plan_cli::survey_plan(args),
        Cmd::ExportDemo(args) => export_demo(args),
        Cmd::ExportAdversaries(args) => export_adversaries(args),
    }
}

fn demo_cmd(settings: ckmfly_mission::demo::DemoSettings) -> anyhow::Result<()> {
    let report = ckmfly_mission::demo::run(&settings)?;
    println!("{}", ckmfly_mission::demo::table(&report));
    println!(
        "demo: {:.0} s → {} (demo.md, demo.json, figures/, plan*/uav*/package.bin, flights/*.ckrl)",
        report.elapsed_s,
        settings.out.display()
    );
    Ok(())
}

fn eval_plan(settings: ckmfly_eval::plan_eval::PlanEvalSettings) -> anyhow::Result<()> {
    let report = ckmfly_eval::plan_eval::run(&settings)?;
    println!(
        "eval-plan: {} rows in {:.0} s → {}",
        report.rows.len(),
        report.elapsed_s,
        settings.out.display()
    );
    Ok(())
}

fn train_ckm(args: TrainCkmArgs) -> anyhow::Result<()> {
    use ckmfly_unet::model::UnetConfig;
    use ckmfly_unet::training::{TrainingConfig, train_on};
    anyhow::ensure!(
        args.steps > 0 && args.batch > 0 && args.train_maps > 0 && args.width >= 4,
        "--steps, --batch, --train-maps must be ≥ 1 and --width ≥ 4"
    );
    anyhow::ensure!(
        args.lr.is_finite() && args.lr > 0.0,
        "--lr must be a positive number"
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&args.final_lr_fraction),
        "--final-lr-fraction must lie in [0, 1]"
    );
    let objective = args.objective;
    let geo = objective.is_geo();
    anyhow::ensure!(
        (0.0..=1.0).contains(&args.path_share),
        "--path-share must lie in [0, 1]"
    );
    let config = TrainingConfig::new(
        objective,
        UnetConfig::new()
            .with_base_channels(args.width)
            .with_in_channels(objective.input_channels())
            .with_out_channels(Some(objective.output_channels())),
    )
    .with_procedural_share(args.procedural_share)
    .with_noise_db(if geo {
        [args.noise_db[0], args.noise_db[1]]
    } else {
        [0.0, 0.0]
    })
    .with_gnss_sigma_m(if geo { args.gnss_sigma_m } else { 0.0 })
    .with_pool_samples(args.pool_samples.max(1))
    .with_path_share(if geo { args.path_share } else { 0.3 })
    .with_stop_after(args.stop_after)
    .with_train_fixtures(args.train_fixtures.map(|p| p.display().to_string()))
    .with_cities(args.cities)
    .with_steps(args.steps)
    .with_batch(args.batch)
    .with_learning_rate(args.lr)
    .with_seed(args.seed)
    .with_train_maps(args.train_maps)
    .with_final_lr_fraction(args.final_lr_fraction)
    .with_init_from(args.init_from.map(|p| p.display().to_string()));
    let bar = styled_bar(
        args.steps as u64,
        "{elapsed_precise} [{bar:40}] {pos}/{len} loss {msg} ({eta} left)",
    )?;
    let mut smoothed = None::<f64>;
    let log = train_on(
        &config,
        &args.out,
        args.resume,
        args.device.device()?,
        |step, loss| {
            let s = smoothed.map_or(loss, |s| 0.98 * s + 0.02 * loss);
            smoothed = Some(s);
            bar.set_position(step as u64);
            bar.set_message(format!("{s:.4}"));
        },
    )?;
    bar.finish();
    draw_training_curve(&args.out, ckmfly_report::render::FigureFormat::Png)?;
    println!(
        "trained {} steps in {:.0} s → {}",
        log.step,
        log.elapsed_s,
        args.out.display()
    );
    Ok(())
}

fn calibrate_ckm(args: CalibrateCkmArgs) -> anyhow::Result<()> {
    use ckmfly_unet::calibration::fit_spread_scale;
    use ckmfly_unet::inference::{CALIBRATION_FILE, CkmNet};
    anyhow::ensure!(
        args.maps >= 1 && args.samples >= 2,
        "--maps must be ≥ 1 and --samples ≥ 2"
    );
    anyhow::ensure!(
        args.coverages.iter().all(|c| *c > 0.0 && *c < 1.0),
        "--coverages must lie in (0, 1)"
    );
    let net = CkmNet::load_uncalibrated(&args.model)?;
    let mut fit = fit_spread_scale(&net, args.maps, args.samples, &args.coverages)?;
    fit.weights_crc64 = Some(ckmfly_ckm::calibrate::weights_crc64(
        &args.model.join("model.safetensors"),
    )?);
    write_atomic(
        &args.model.join(CALIBRATION_FILE),
        serde_json::to_string_pretty(&fit)?.as_bytes(),
    )?;
    println!(
        "{} cells: RMSE {:.2} dB, raw RMS spread {:.2} dB → spread scale {:.3} in {}",
        fit.cells,
        fit.rmse_db,
        fit.rms_spread_db,
        fit.spread_scale,
        args.model.join(CALIBRATION_FILE).display()
    );
    Ok(())
}

fn learning_curves(args: LearningCurvesArgs) -> anyhow::Result<()> {
    let folders = if args.folders.is_empty() {
        [
            "models/ckm-regression",
            "models/ckm-diffusion",
            "models/ckm-geo-procedural",
            "models/ckm-geo",
            "models/ckm-geo2",
            ckmfly_gat::inference::DEFAULT_MODEL_DIR,
            ckmfly_sac::policy::DEFAULT_ACTOR_DIR,
        ]
        .iter()
        .map(|dir| ckmfly_radio::shipped::find(dir))
        .collect::<Result<Vec<_>, _>>()?
    } else {
        args.folders
    };
    for dir in &folders {
        let (figure, points) = draw_training_curve(dir, args.figure_format)?;
        println!("{}: {points} points", figure.display());
    }
    Ok(())
}

/// Draws the learning curve of a training folder (CKM, GAT or SAC) from its `training.json`:
/// `learning_curve.<png|svg>` beside it. The trainers write the curve's data; drawing it is the
/// CLI's, so the learning stages link no plotting. Returns the figure and its point count.
pub(crate) fn draw_training_curve(
    dir: &std::path::Path,
    format: ckmfly_report::render::FigureFormat,
) -> anyhow::Result<(PathBuf, usize)> {
    let path = dir.join("training.json");
    let log: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
    )
    .with_context(|| format!("parsing {}", path.display()))?;
    let number = |v: &serde_json::Value, key: &str| v[key].as_f64().unwrap_or(f64::NAN);
    // Which trainer wrote it, by its curve's fields.
    type Curve = (
        &'static str,
        (&'static str, &'static str),
        Vec<(f64, f64, f64)>,
    );
    let (title, axes, points): Curve = if let Some(curve) = log["loss_curve"].as_array() {
        // (step, loss) pairs; no validation pass.
        let at = |p: &serde_json::Value, k: usize| p[k].as_f64().unwrap_or(f64::NAN);
        let points = curve
            .iter()
            .map(|p| (at(p, 0), at(p, 1), f64::NAN))
            .collect();
        (
            "CKM completion network",
            ("training step", "training loss (mean over the interval)"),
            points,
        )
    } else if let Some(curve) = log["curve"]
        .as_array()
        .filter(|c| c.first().is_some_and(|p| p.get("transitions").is_some()))
    {
        (
            "SAC actor through the firmware controller and the HIL plant",
            ("environment transitions", "mission completion (share)"),
            curve
                .iter()
                .map(|p| {
                    (
                        number(p, "transitions"),
                        number(p, "train_completion"),
                        number(p, "validation_completion"),
                    )
                })
                .collect(),
        )
    } else if let Some(curve) = log["curve"].as_array() {
        (
            "Routing GAT (REINFORCE, greedy-rollout baseline)",
            ("training step", "normalised tour cost"),
            curve
                .iter()
                .map(|p| {
                    (
                        number(p, "step"),
                        number(p, "train_cost"),
                        number(p, "validation_cost"),
                    )
                })
                .collect(),
        )
    } else {
        anyhow::bail!("{}: no learning curve in it", path.display())
    };
    let figure = format.file(dir, "learning_curve");
    let title = format!("{title}: {}", dir.display());
    ckmfly_report::curve::draw_learning_curve(&figure, &title, axes, &points)?;
    Ok((figure, points.len()))
}

fn eval_bound(args: EvalBoundArgs) -> anyhow::Result<()> {
    use ckmfly_eval_maps::bound_eval::{BoundEvalSettings, run, table};
    let defaults = BoundEvalSettings::default();
    let settings = BoundEvalSettings {
        methods: if args.methods.is_empty() {
            defaults.methods
        } else {
            args.methods
        },
        cities: args.cities,
        fixtures: Some(args.fixtures),
        selection_scene: args.selection_scene,
        validation: args.validation,
        model: args.model,
        confidence: args.confidence,
        samples: args.samples,
        seed: args.seed,
        out: args.out,
    };
    let rows = run(&settings)?;
    println!("{}", table(&rows));
    Ok(())
}

fn calibrate_bound(args: CalibrateBoundArgs) -> anyhow::Result<()> {
    use ckmfly_ckm::calibrate::fit_conformal;
    use ckmfly_ckm::conformal::CONFORMAL_FILE;
    anyhow::ensure!(args.maps >= 1, "--maps must be ≥ 1");
    let started = std::time::Instant::now();
    let (fit, dir) = fit_conformal(
        args.method,
        args.model.as_deref(),
        args.maps,
        Some(&args.fixtures),
        &args.selection_scene,
        args.seed,
        &ckmfly_unet::Networks,
    )?;
    std::fs::create_dir_all(&dir)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    write_atomic(
        &dir.join(CONFORMAL_FILE),
        serde_json::to_string(&fit)?.as_bytes(),
    )?;
    let q: Vec<String> = fit
        .bins
        .iter()
        .map(|b| format!("{:.2} ({} cells)", b.quantile(0.95), b.count))
        .collect();
    println!(
        "{}: 95 % quantiles of (mean − truth)/spread by distance bin: {} → {} ({:.0} s)",
        args.method,
        q.join(", "),
        dir.join(CONFORMAL_FILE).display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn calibrate_path_bound(args: CalibratePathBoundArgs) -> anyhow::Result<()> {
    use ckmfly_fronts::promise::PATH_CONFORMAL_FILE;
    let confidence = ckmfly_types::Confidence::new(args.confidence).context("--confidence")?;
    let cal = ckmfly_eval::path_bound::calibrate(
        &args.runs,
        confidence,
        (args.floor_db, args.corridor_m),
    )?;
    // Beside the weights the runs completed with, not whatever the method's default is now.
    let dir = args.out.unwrap_or_else(|| cal.model_dir.clone());
    std::fs::create_dir_all(&dir)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    let path = dir.join(PATH_CONFORMAL_FILE);
    write_atomic(&path, ckmfly_types::file::json_pretty(&cal.fits).as_bytes())?;
    for f in &cal.fits.fits {
        println!(
            "{} on {} cities, {} plans: the per-cell half-width widened {:.3}× (floor {} dB, \
             cells within {} m of the plan) holds on {} % of {} UAV tours",
            cal.method,
            f.world,
            f.mask,
            f.fit.widening,
            f.fit.floor_db,
            f.fit.corridor_m,
            args.confidence * 100.0,
            f.fit.tours
        );
    }
    for c in &cal.cross_city {
        println!(
            "  {} cities, {} plans, each city left out of its own fit: held on {:.1} % of the \
             tours over {} cities; least on {} ({:.0} %)",
            c.world,
            c.mask,
            100.0 * c.coverage,
            c.cities,
            c.worst.0,
            100.0 * c.worst.1
        );
    }
    println!("→ {}", path.display());
    Ok(())
}

fn simulate_survey(args: SimulateSurveyArgs) -> anyhow::Result<()> {
    use ckmfly_ckm::log::write_log;
    use ckmfly_ckm::survey::random_survey;
    anyhow::ensure!(
        args.receivers >= 1 && args.legs >= 1,
        "--receivers and --legs must be ≥ 1"
    );
    anyhow::ensure!(
        args.noise_db.is_finite() && args.noise_db >= 0.0 && args.t0_s.is_finite(),
        "--noise-db must be ≥ 0 and --t0-s finite"
    );
    let map = match &args.truth {
        Some(path) => ckmfly_radio::npy::load_rss_npy(path, 8.0)?,
        None => ckmfly_radio::procedural::procedural_map(args.city_seed),
    };
    let samples = random_survey(
        &map,
        args.receivers,
        args.legs,
        args.noise_db,
        args.t0_s,
        args.seed,
    );
    write_log(&args.out, &samples)?;
    if let Some(path) = &args.truth_out {
        save_rss_npy(path, &map)?;
    }
    println!(
        "{} samples from {} receivers → {}",
        samples.len(),
        args.receivers,
        args.out.display()
    );
    Ok(())
}

fn export(args: ExportArgs) -> anyhow::Result<()> {
    let bytes = std::fs::read(&args.package)
        .map_err(|e| anyhow::anyhow!("reading {}: {e}", args.package.display()))?;
    let bytes = match &args.sign_key {
        Some(key) => {
            // The package is checked before a number is taken for it.
            let package = ckmfly_package::signing::unsigned_part(&bytes)
                .with_context(|| args.package.display().to_string())?;
            ckmfly_firmware::parse(package).map_err(|e| {
                anyhow::anyhow!("{}: the firmware refuses it: {e}", args.package.display())
            })?;
            let signer = args.validity.signing(key).signer()?;
            let (signed, stamp) = signer
                .sign(&bytes)
                .with_context(|| format!("signing {}", args.package.display()))?;
            println!(
                "signed: sequence {}, valid {} to {}",
                stamp.sequence,
                ckmfly_package::signing::utc(stamp.validity.not_before_s),
                ckmfly_package::signing::utc(stamp.validity.not_after_s)
            );
            signed
        }
        None if args.validity.given() => {
            anyhow::bail!(
                "--valid-for and --valid-from need --sign-key: an unsigned package has no window"
            )
        }
        None => bytes,
    };
    let options = ckmfly_operator::export::ExportOptions {
        flash_address: args.flash_address,
        target: args.target,
        autopilot: args.autopilot,
    };
    let files = ckmfly_operator::export::export_all(&bytes, &args.out, &options, args.force)
        .map_err(|e| anyhow::anyhow!("exporting {}: {e:#}", args.package.display()))?;
    for file in files {
        println!("wrote {}", file.display());
    }
    Ok(())
}

fn export_adversaries(args: ExportAdversariesArgs) -> anyhow::Result<()> {
    for (name, size) in ckmfly_mission::adversaries::export(&args.out, args.sac.as_deref())? {
        println!("{name}: {size} B");
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

fn export_demo(args: ExportDemoArgs) -> anyhow::Result<()> {
    let d = demo::build()?;
    let package = d
        .package
        .to_bytes()
        .map_err(|e| anyhow::anyhow!("encoding package: {e}"))?;
    let bench = d
        .bench_package
        .to_bytes()
        .map_err(|e| anyhow::anyhow!("encoding bench package: {e}"))?;
    write_atomic(&args.out.join("demo.ckmf"), &package)?;
    write_atomic(&args.out.join("bench_actor.ckmf"), &bench)?;
    save_rss_npy(&args.out.join("demo_truth.npy"), &d.truth)?;
    let free = d.truth.rss_dbm.iter().filter(|v| v.is_finite()).count();
    println!(
        "demo: {} UAVs, {} waypoints, {free} free cells of {}; package {} B, bench package {} B → {}",
        d.routes.len(),
        d.routes.iter().map(|r| r.waypoints_m.len()).sum::<usize>(),
        d.truth.rss_dbm.len(),
        package.len(),
        bench.len(),
        args.out.display()
    );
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
    #[arg(long, value_parser = choice::<CompletionMethod>(), default_value_t = CompletionMethod::Auto)]
    method: CompletionMethod,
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
    /// lower.npy is the calibrated lower bound at this confidence (the method's conformal.json,
    /// from `ckmfly calibrate-bound`): the truth lies above it on this share of unobserved
    /// cells, in every band of distance to the data.
    #[arg(long, default_value_t = 0.95, conflicts_with = "z")]
    confidence: f64,
    /// lower.npy = mean − z·spread instead, uncalibrated.
    #[arg(long)]
    z: Option<f32>,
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

/// The grid `build-ckm` builds on (from `--free-from`'s map, else the flags) and the flyable
/// cells, each flag checked by name.
fn build_ckm_grid(
    args: &BuildCkmArgs,
) -> anyhow::Result<(ckmfly_shared::grid::GridSpec, Vec<bool>)> {
    use ckmfly_radio::npy::load_rss_npy;
    use ckmfly_shared::grid::GridSpec;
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
    let fill = match &free {
        Some(map) => map.free_mask(),
        None => vec![true; usize::from(rows) * usize::from(cols)],
    };
    Ok((grid, fill))
}

fn build_ckm(args: BuildCkmArgs) -> anyhow::Result<()> {
    use ckmfly_ckm::build::{CkmState, Completer};
    // Checked before the (slow) completion; the bound takes it below.
    let confidence = ckmfly_types::Confidence::new(args.confidence);
    if let Some(z) = args.z {
        anyhow::ensure!(z.is_finite() && z >= 0.0, "--z must be ≥ 0");
    } else {
        confidence.context("--confidence")?;
    }
    let (grid, fill) = build_ckm_grid(&args)?;
    let (rows, cols) = (grid.rows, grid.cols);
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
    let mut added = 0;
    for log in &args.logs {
        let n = state.add_log(log)?;
        println!("{}: {n} samples", log.display());
        added += n;
    }
    let geometry = args
        .heights
        .as_deref()
        .map(|path| {
            ckmfly_ckm::geometry::LinkGeometry::load(
                path,
                grid,
                args.cell_m,
                &args.station,
                args.altitude_m,
            )
            .context("--heights / --station")
        })
        .transpose()?;
    let completer = Completer::for_method(
        args.method,
        args.model.as_deref(),
        args.samples,
        args.seed,
        geometry.as_ref(),
        &ckmfly_unet::Networks,
    )?;
    completer.check_cell_m(args.cell_m)?;
    let bound = match args.z {
        Some(z) => ckmfly_ckm::conformal::BoundRule::Sigma(z),
        None => {
            let method = args.method.resolve(geometry.is_some());
            ckmfly_ckm::conformal::BoundRule::calibrated(
                method,
                &ckmfly_ckm::calibrate::conformal_dir(method, args.model.as_deref()),
                (rows, cols, args.cell_m),
                confidence?,
            )?
        }
    };
    // The bounded completion `plan` runs, on the state accumulated so far.
    let built = ckmfly_mission::plan::complete_state(&state, &fill, &completer, &bound, added)?;
    // Every grid is written before the state, so a failed run leaves the old state to retry.
    for (name, map) in [
        ("k_raw.npy", &built.k_raw),
        ("mean.npy", &built.mean),
        ("std.npy", &built.std),
        ("lower.npy", &built.lower),
    ] {
        save_rss_npy(&args.out.join(name), map)?;
    }
    state.save(&state_path)?;
    println!(
        "{} logs, {:.1} % of cells observed → {} (k_raw, mean, std, lower: {}), state {}",
        state.logs.len(),
        100.0 * state.accumulator.coverage(),
        args.out.display(),
        bound.label(),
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
