//! The routing commands: `train-route` and `route`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use ckmfly_fronts::mission::route_mission_fronts;
use ckmfly_fronts::p0::P0Form;
use ckmfly_gat::inference::{DEFAULT_MODEL_DIR, GatSolver};
use ckmfly_gat::model::GatConfig;
use ckmfly_gat::training::{GatTrainingConfig, train};
use ckmfly_radio::files::write_atomic;
use ckmfly_radio::npy::load_rss_npy;
use ckmfly_route::objective::{Objective, ObjectiveKind, TourCost};
use ckmfly_route::plan::{
    Method, Partition, Planner, SolveOptions, default_time_limit, route_mission, solve,
};
use ckmfly_route::targets::read_targets;
use ckmfly_route::tsplib::{read_tsp, tour_text};

use crate::choice::choice;

#[derive(clap::Args)]
pub struct TrainRouteArgs {
    /// Artifact folder (config.json, model.safetensors, baseline.safetensors, training.json,
    /// learning_curve.png).
    #[arg(long, default_value = DEFAULT_MODEL_DIR)]
    out: PathBuf,
    /// Total optimiser steps.
    #[arg(long, default_value_t = 2000)]
    steps: usize,
    /// Instances per step.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Targets per training instance (the depot comes on top).
    #[arg(long, default_value_t = 20)]
    targets: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 3e-4)]
    lr: f64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Embedding width.
    #[arg(long, default_value_t = 64)]
    embed: usize,
    /// Encoder layers.
    #[arg(long, default_value_t = 3)]
    layers: usize,
    /// Procedural training cities.
    #[arg(long, default_value_t = 64)]
    train_maps: usize,
    /// Steps between baseline checks and checkpoints.
    #[arg(long, default_value_t = 100)]
    epoch_steps: usize,
    /// Continue from the checkpoint in --out.
    #[arg(long)]
    resume: bool,
}

pub fn train_route(args: TrainRouteArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.steps > 0 && args.batch > 0 && args.targets >= 2 && args.epoch_steps > 0,
        "--steps, --batch, --epoch-steps must be ≥ 1 and --targets ≥ 2"
    );
    anyhow::ensure!(
        args.lr.is_finite() && args.lr > 0.0,
        "--lr must be a positive number"
    );
    anyhow::ensure!(
        args.embed >= 4 && args.embed.is_multiple_of(4) && args.layers >= 1,
        "--embed must be a multiple of 4 (4 heads) and --layers ≥ 1"
    );
    let config = GatTrainingConfig::new(
        GatConfig::new()
            .with_embed(args.embed)
            .with_layers(args.layers),
    )
    .with_steps(args.steps)
    .with_batch(args.batch)
    .with_nodes(args.targets + 1)
    .with_learning_rate(args.lr)
    .with_seed(args.seed)
    .with_train_maps(args.train_maps)
    .with_epoch_steps(args.epoch_steps);
    let bar = crate::styled_bar(
        args.steps as u64,
        "{elapsed_precise} [{bar:40}] {pos}/{len} cost {msg} ({eta} left)",
    )?;
    let mut smoothed = None::<f64>;
    let log = train(&config, &args.out, args.resume, |step, cost| {
        let s = smoothed.map_or(cost, |s| 0.95 * s + 0.05 * cost);
        smoothed = Some(s);
        bar.set_position(step as u64);
        bar.set_message(format!("{s:.4}"));
    })?;
    bar.finish();
    crate::draw_training_curve(&args.out, ckmfly_report::render::FigureFormat::Png)?;
    let last = log.curve.last();
    println!(
        "trained {} steps in {:.0} s → {} (validation greedy cost {:.4}, baseline {:.4})",
        log.step,
        log.elapsed_s,
        args.out.display(),
        last.map_or(f64::NAN, |p| p.validation_cost),
        last.map_or(f64::NAN, |p| p.baseline_cost),
    );
    Ok(())
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["tsp", "ckm"])))]
pub struct RouteArgs {
    /// TSPLIB instance (EUC_2D or EXPLICIT FULL_MATRIX); writes a TSPLIB `.tour` to --out.
    #[arg(long)]
    tsp: Option<PathBuf>,
    /// CKM to route over (float32 `.npy`, NaN = no-fly): mean, lower bound or true map.
    #[arg(long, requires_all = ["targets", "start"])]
    ckm: Option<PathBuf>,
    /// CKM cell size (m).
    #[arg(long, default_value_t = 8.0)]
    cell_m: f64,
    /// Targets: CSV with `x_m,y_m` columns, or JSON (`[[x, y], …]`).
    #[arg(long)]
    targets: Option<PathBuf>,
    /// A UAV start (= depot) as `x_m,y_m`; repeat for each UAV.
    #[arg(long, value_parser = parse_point)]
    start: Vec<[f64; 2]>,
    /// How the legs are chosen (with --ckm): fronts (P0 over the leg fronts: the order and the
    /// corridors together), order-only (--method on --objective, shortest legs) or
    /// distance-only.
    #[arg(long, value_parser = choice::<Planner>(), default_value_t = Planner::DEFAULT)]
    planner: Planner,
    /// The fronts planner's length budget, as a fraction of the shortest tour [default: the
    /// shipped 0.20]; --p0-lambda asks for the λ form instead.
    #[arg(long, conflicts_with = "p0_lambda")]
    max_detour: Option<f64>,
    /// λ of the fronts planner's P0 (m/dB): the least length − λ·(worst link).
    #[arg(long)]
    p0_lambda: Option<f64>,
    /// Capture radius the fronts planner plans the legs for (m).
    #[arg(long, default_value_t = 6.0)]
    capture_radius_m: f64,
    /// Split targets between UAVs.
    #[arg(long, value_parser = choice::<Partition>(), default_value_t = Partition::Kmeans)]
    partition: Partition,
    /// The order-only planner's objective (TSPLIB instances are routed on distance).
    #[arg(long, value_parser = choice::<ObjectiveKind>(), default_value_t = ObjectiveKind::Bottleneck)]
    objective: ObjectiveKind,
    /// λ (m/dB) of the communication-aware objectives.
    #[arg(long, default_value_t = 10.0)]
    lambda: f64,
    /// Ordering method (ils by default: the best measured within the time budget).
    #[arg(long, value_parser = choice::<Method>(), default_value_t = Method::DEFAULT)]
    method: Method,
    /// Wall-time bound of the iterated local search per UAV or instance (ms) [default: 5 ms
    /// per node, at least 10].
    #[arg(long)]
    time_limit_ms: Option<u64>,
    /// Double-bridge kicks of the iterated local search per node.
    #[arg(long, default_value_t = 20)]
    kicks_per_node: usize,
    /// GAT weights, for the gat methods [default: the shipped models/route-gat].
    #[arg(long)]
    gat_model: Option<PathBuf>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output: `.tour` (with --tsp) or routes JSON (with --ckm).
    #[arg(long)]
    out: PathBuf,
}

fn parse_point(text: &str) -> Result<[f64; 2], String> {
    let (x, y) = text
        .split_once(',')
        .ok_or_else(|| format!("{text:?}: expected x_m,y_m"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{v:?} is not a finite number"))
    };
    Ok([parse(x)?, parse(y)?])
}

/// `route --tsp`: a TSPLIB instance solved on distance, its tour written in TSPLIB's format.
fn route_tsp(
    args: &RouteArgs,
    path: &std::path::Path,
    options: SolveOptions<'_>,
    time_limit: impl Fn(usize) -> Option<Duration>,
) -> anyhow::Result<()> {
    let method = args.method;
    let instance = read_tsp(path)?;
    let graph = instance.graph()?;
    let started = std::time::Instant::now();
    let options = SolveOptions {
        time_limit: time_limit(graph.len()),
        ..options
    };
    let tour = solve(&graph, Objective::Distance, method, &options)?;
    let elapsed = started.elapsed();
    let length = TourCost::new(&graph, Objective::Distance).value(&tour);
    let name = if instance.name.is_empty() {
        "tour".to_string()
    } else {
        instance.name.clone()
    };
    let comment = format!(
        "length {length} by ckmfly {method:?} in {:.1} ms",
        elapsed.as_secs_f64() * 1e3
    );
    write_atomic(
        &args.out,
        tour_text(&format!("{name}.tour"), &comment, &tour).as_bytes(),
    )?;
    println!(
        "{}: {} nodes, {comment} → {}",
        path.display(),
        graph.len(),
        args.out.display()
    );
    Ok(())
}

pub fn route(args: RouteArgs) -> anyhow::Result<()> {
    let method = args.method;
    anyhow::ensure!(
        args.lambda.is_finite() && args.lambda >= 0.0,
        "--lambda must be ≥ 0"
    );
    let gat = if method.needs_gat() {
        let dir = ckmfly_radio::shipped::resolve(args.gat_model.as_deref(), DEFAULT_MODEL_DIR)?;
        Some(GatSolver::load(&dir)?)
    } else {
        None
    };
    let time_limit = |nodes: usize| {
        Some(
            args.time_limit_ms
                .map_or_else(|| default_time_limit(nodes), Duration::from_millis),
        )
    };
    let options = SolveOptions {
        time_limit: time_limit(0),
        kicks_per_node: args.kicks_per_node,
        gat: gat
            .as_ref()
            .map(|g| g as &dyn ckmfly_route::plan::LearnedOrdering),
        seed: args.seed,
        ..SolveOptions::default()
    };
    if let Some(path) = &args.tsp {
        return route_tsp(&args, path, options, time_limit);
    }
    let (Some(ckm), Some(targets)) = (&args.ckm, &args.targets) else {
        bail!("give --tsp FILE, or --ckm FILE with --targets FILE and --start x,y");
    };
    anyhow::ensure!(
        args.cell_m.is_finite() && args.cell_m >= 0.01,
        "--cell-m must be at least 0.01 m"
    );
    let map = load_rss_npy(ckm, args.cell_m)?;
    let targets_m = read_targets(targets)?;
    if args.planner == Planner::Fronts {
        let form = P0Form::from_options(args.max_detour, args.p0_lambda)
            .context("--max-detour / --p0-lambda")?;
        let plan = route_mission_fronts(
            &map,
            &args.start,
            &targets_m,
            args.partition,
            form,
            args.capture_radius_m,
            &options,
        )
        .with_context(|| format!("routing {} over {}", targets.display(), ckm.display()))?;
        write_atomic(&args.out, serde_json::to_string_pretty(&plan)?.as_bytes())?;
        for (k, uav) in plan.uavs.iter().enumerate() {
            println!(
                "UAV {}: {} targets, {} via-points, {:.0} m (shortest {:.0} m), worst link {:.1} dBm (shortest tour {:.1})",
                k + 1,
                uav.route.targets_m.len(),
                uav.waypoints_m.len() - uav.route.targets_m.len(),
                uav.route.score.length_m,
                uav.shortest_length_m,
                uav.route.score.worst_link_dbm,
                uav.shortest_bottleneck_dbm
            );
        }
        println!("makespan {:.0} m → {}", plan.makespan_m, args.out.display());
        return Ok(());
    }
    let (objective, method) = match args.planner {
        Planner::OrderOnly => (Objective::of(args.objective, args.lambda), method),
        _ => (Objective::Distance, Method::DistanceOnly),
    };
    let plan = route_mission(
        &map,
        &args.start,
        &targets_m,
        args.partition,
        objective,
        method,
        &options,
    )
    .with_context(|| format!("routing {} over {}", targets.display(), ckm.display()))?;
    write_atomic(&args.out, serde_json::to_string_pretty(&plan)?.as_bytes())?;
    for (k, uav) in plan.uavs.iter().enumerate() {
        println!(
            "UAV {}: {} targets, {:.0} m, worst link {:.1} dBm, {} {:.1}",
            k + 1,
            uav.targets_m.len(),
            uav.score.length_m,
            uav.score.worst_link_dbm,
            objective.label(),
            uav.score.value
        );
    }
    println!("makespan {:.0} m → {}", plan.makespan_m, args.out.display());
    Ok(())
}
