//! `ckmfly plan`: a mission file, or the same settings as flags, to one flight package per UAV.

use std::path::PathBuf;

use anyhow::Context;
use ckmfly_mission::config::{
    CkmSource, LimitsConfig, OriginConfig, PlanConfig, RoutingConfig, default_flash_address,
};
use ckmfly_mission::plan::{load_mission_actor, plan};
use ckmfly_mission::survey::{SurveyPattern, SurveyRequest};
use ckmfly_operator::export::Autopilot;
use ckmfly_operator::flash::FlashTarget;

use crate::choice::choice;
use ckmfly_ckm::build::CompletionMethod;
use ckmfly_radio::files::write_folder_atomic;

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("source").args(["config", "log", "completed"]).required(true)))]
pub struct PlanArgs {
    /// Mission file (TOML, or JSON by extension); see `host-trainer/mission/src/config.rs`.
    #[arg(long, conflicts_with_all = ["targets", "start", "origin", "free_from", "heights", "station"])]
    config: Option<PathBuf>,
    /// Measurement log (CSV) or aircraft flight RSS log (.ckrl); repeat for each.
    #[arg(long)]
    log: Vec<PathBuf>,
    /// A completed CKM (.npy, dBm, NaN = no-fly) instead of logs.
    #[arg(long, conflicts_with = "log")]
    completed: Option<PathBuf>,
    /// Grid whose finite cells are flyable (with --log; sets rows and columns).
    #[arg(long)]
    free_from: Option<PathBuf>,
    /// Targets (CSV x_m,y_m or JSON).
    #[arg(long, requires_all = ["start", "origin"])]
    targets: Option<PathBuf>,
    /// UAV start (= depot) as x_m,y_m; repeat for each UAV.
    #[arg(long, value_parser = parse_point)]
    start: Vec<[f64; 2]>,
    /// WGS84 of the local frame's origin (the CKM grid's south-west corner): lat,lon[,alt_m].
    // A southern latitude starts with a hyphen: take it as the value, not as a flag.
    #[arg(long, value_parser = parse_origin, allow_hyphen_values = true)]
    origin: Option<OriginConfig>,
    /// Completion method; auto is the geometry model with --heights and --station, else
    /// diffusion.
    #[arg(long, value_parser = choice::<CompletionMethod>(), default_value_t = CompletionMethod::Auto)]
    method: CompletionMethod,
    /// Surface heights on the CKM grid (.npy, m), for trend-kriging and geo-unet.
    #[arg(long)]
    heights: Option<PathBuf>,
    /// Base station as x_m,y_m,z_m (z in the heights' frame); repeat for each, for trend-kriging and geo-unet.
    #[arg(long, value_parser = parse_station)]
    station: Vec<[f64; 3]>,
    /// Trained SAC actor folder to fly the legs (e.g. models/sac); by default the firmware's
    /// proportional law flies the via-points.
    #[arg(long)]
    actor: Option<PathBuf>,
    /// ξ_max (m/s).
    #[arg(long)]
    speed_max_m_s: Option<f64>,
    /// a_max (m/s²).
    #[arg(long)]
    accel_max_m_s2: Option<f64>,
    /// Capture radius (m).
    #[arg(long)]
    capture_radius_m: Option<f64>,
    /// Altitude (m).
    #[arg(long)]
    altitude_m: Option<f64>,
    /// The front planner's length budget: the best worst link within this fraction over the
    /// shortest tour (the budget form of P0, 0..=2; overrides the mission file's routing).
    #[arg(long)]
    max_detour: Option<f64>,
    /// Which calibration states each tour's worst link: ray-traced cities (the default, the
    /// closest to a real city) or procedural ones (overrides `ckm.path_calibration`).
    #[arg(long, value_parser = choice::<ckmfly_fronts::promise::CalibrationWorld>())]
    path_calibration: Option<ckmfly_fronts::promise::CalibrationWorld>,
    /// Flash address of the package slot (decimal or 0x hex) [default: 0x08080000].
    #[arg(long, value_parser = crate::parse_address, allow_hyphen_values = true)]
    flash_address: Option<u32>,
    /// Flight controller whose flash the slot is checked against [default: stm32f405].
    #[arg(long, value_parser = choice::<FlashTarget>())]
    flash_target: Option<FlashTarget>,
    /// Autopilot of the `.plan` files [default: px4].
    #[arg(long, value_parser = choice::<Autopilot>())]
    autopilot: Option<Autopilot>,
    /// Output folder, written whole or not at all.
    #[arg(long, default_value = "out/plan")]
    out: PathBuf,
    /// Replace an existing output folder.
    #[arg(long)]
    force: bool,
    /// Sign every package with this operator key (`ckmfly keygen`); overrides the mission
    /// file's `[signing] key`.
    #[arg(long)]
    sign_key: Option<PathBuf>,
    #[command(flatten)]
    validity: crate::signing_cli::ValidityArgs,
}

fn parse_point(text: &str) -> Result<[f64; 2], String> {
    let v = parse_numbers(text)?;
    match v[..] {
        [x, y] => Ok([x, y]),
        _ => Err(format!("{text:?}: expected x_m,y_m")),
    }
}

pub(crate) fn parse_station(text: &str) -> Result<[f64; 3], String> {
    let v = parse_numbers(text)?;
    match v[..] {
        [x, y, z] => Ok([x, y, z]),
        _ => Err(format!("{text:?}: expected x_m,y_m,z_m")),
    }
}

fn parse_origin(text: &str) -> Result<OriginConfig, String> {
    let v = parse_numbers(text)?;
    match v[..] {
        [lat_deg, lon_deg] => Ok(OriginConfig {
            lat_deg,
            lon_deg,
            alt_m: 0.0,
            alt_datum: Default::default(),
        }),
        [lat_deg, lon_deg, alt_m] => Ok(OriginConfig {
            lat_deg,
            lon_deg,
            alt_m,
            alt_datum: Default::default(),
        }),
        _ => Err(format!("{text:?}: expected lat_deg,lon_deg[,alt_m]")),
    }
}

fn parse_numbers(text: &str) -> Result<Vec<f64>, String> {
    text.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{v:?} is not a finite number"))
        })
        .collect()
}

fn config_of(args: &PlanArgs) -> anyhow::Result<PlanConfig> {
    let mut config = match &args.config {
        Some(path) => PlanConfig::load(path)?,
        None => PlanConfig {
            targets: args
                .targets
                .clone()
                .context("--targets is required without --config")?,
            starts_m: args.start.clone(),
            origin: args
                .origin
                .context("--origin is required without --config")?,
            ckm: CkmSource {
                logs: args.log.clone(),
                completed: args.completed.clone(),
                free_from: args.free_from.clone(),
                rows: 64,
                cols: 64,
                cell_m: 8.0,
                method: args.method,
                heights: args.heights.clone(),
                stations_m: args.station.clone(),
                model: None,
                samples: 8,
                seed: 0,
                confidence: 0.95,
                z: None,
                path_calibration: Default::default(),
            },
            routing: RoutingConfig::default(),
            limits: LimitsConfig::default(),
            actor: PathBuf::new(),
            flash_address: default_flash_address(),
            flash_target: Default::default(),
            autopilot: Default::default(),
            signing: None,
        },
    };
    if let Some(actor) = &args.actor {
        config.actor = actor.clone();
    }
    if let Some(target) = args.flash_target {
        config.flash_target = target;
    }
    if let Some(autopilot) = args.autopilot {
        config.autopilot = autopilot;
    }
    crate::signing_cli::apply_signing(&mut config, args.sign_key.as_deref(), &args.validity)?;
    // Flags given on top of a mission file win.
    let l = &mut config.limits;
    for (flag, field) in [
        (args.speed_max_m_s, &mut l.speed_max_m_s),
        (args.accel_max_m_s2, &mut l.accel_max_m_s2),
        (args.capture_radius_m, &mut l.capture_radius_m),
        (args.altitude_m, &mut l.altitude_m),
    ] {
        if let Some(v) = flag {
            *field = v;
        }
    }
    if let Some(a) = args.flash_address {
        config.flash_address = a;
    }
    if let Some(world) = args.path_calibration {
        config.ckm.path_calibration = world;
    }
    if let Some(max_detour) = args.max_detour {
        config.routing.p0 = ckmfly_mission::config::P0FormName::Budget;
        config.routing.max_detour = max_detour;
    }
    config.validate()?;
    Ok(config)
}

pub fn run(args: PlanArgs) -> anyhow::Result<()> {
    let config = config_of(&args)?;
    if args.out.exists() && !args.force {
        anyhow::bail!("{} exists; pass --force to replace it", args.out.display());
    }
    let actor = load_mission_actor(&config)?;
    let planned = plan(&config, actor.as_ref())?;
    let files = planned.files(&args.out)?;
    write_folder_atomic(&args.out, &files, args.force)?;
    let s = &planned.summary;
    if let (Some(c), Some(n)) = (s.coverage, s.samples) {
        println!(
            "CKM: {n} samples, {:.1} % of cells observed, planned on the {}",
            100.0 * c,
            s.planning_map
        );
    }
    for (k, u) in s.uavs.iter().enumerate() {
        println!(
            "UAV {k}: {} targets, {} waypoints, tour {:.0} m, worst link {:.1} dBm, package {} B (CRC {})",
            u.target_order.len(),
            u.waypoints,
            u.tour_length_m,
            u.worst_link_dbm,
            u.package_bytes,
            u.package_crc
        );
        if let Some(p) = &u.promise {
            println!("       {}", promise_line(p));
        }
        if let Some(signed) = &u.signed {
            println!(
                "       signed: sequence {}, valid {} to {}",
                signed.sequence, signed.valid_from, signed.valid_until
            );
        }
    }
    println!(
        "{} files → {} ({})",
        files.len(),
        args.out.display(),
        if s.actor {
            "SAC actor on board"
        } else {
            "proportional controller"
        }
    );
    Ok(())
}

/// One line of what a UAV's plan promises: the predicted minimum and the path-level bound,
/// each with where along the tour it sits.
pub fn promise_line(p: &ckmfly_mission::plan::UavPromise) -> String {
    let c = &p.predicted.predicted_at;
    let predicted = format!(
        "mean map's minimum {:.1} dBm at ({:.0}, {:.0}) m, {:.0} m along (leg {})",
        p.predicted.predicted_min_dbm, c.at_m[0], c.at_m[1], c.along_m, c.leg
    );
    match (p.median_dbm, p.bound_dbm, &p.bound_at, p.confidence) {
        (Some(median), Some(bound), Some(at), Some(level)) => format!(
            "mean map's minimum {:.1} dBm at ({:.0}, {:.0}) m, {:.0} m along (leg {}); expected \
             {median:.1} dBm, stated to fly above {bound:.1} dBm ({:.0} % of validation tours \
             did), binding {:.0} m along",
            p.predicted.predicted_min_dbm,
            c.at_m[0],
            c.at_m[1],
            c.along_m,
            c.leg,
            100.0 * level,
            at.along_m
        ),
        _ => format!(
            "{predicted}; no path-level bound: {}",
            p.relaxed.as_deref().unwrap_or("not calibrated")
        ),
    }
}

/// `ckmfly survey-plan`.
#[derive(clap::Args)]
pub struct SurveyPlanArgs {
    /// Mission file (TOML, or JSON by extension) whose `ckm.logs` hold the measurements so
    /// far; the same file `ckmfly plan` takes.
    #[arg(long)]
    config: PathBuf,
    /// Survey flight length per UAV, depot to depot (m).
    #[arg(long, default_value_t = 1_000.0)]
    budget_m: f64,
    /// Layout: active (through the cells that decide the mission's corridors), lawn-mower or
    /// random-legs over each UAV's mission area.
    #[arg(long, value_parser = choice::<SurveyPattern>(), default_value_t = SurveyPattern::Active)]
    pattern: SurveyPattern,
    /// Output folder, written whole or not at all.
    #[arg(long, default_value = "out/survey")]
    out: PathBuf,
    /// Replace an existing output folder.
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Sign every package with this operator key; overrides the mission file's `[signing] key`.
    #[arg(long)]
    sign_key: Option<PathBuf>,
    #[command(flatten)]
    validity: crate::signing_cli::ValidityArgs,
}

pub fn survey_plan(args: SurveyPlanArgs) -> anyhow::Result<()> {
    let mut config = PlanConfig::load(&args.config)?;
    crate::signing_cli::apply_signing(&mut config, args.sign_key.as_deref(), &args.validity)?;
    if args.out.exists() && !args.force {
        anyhow::bail!("{} exists; pass --force to replace it", args.out.display());
    }
    let request = SurveyRequest {
        pattern: args.pattern,
        ..SurveyRequest::active(args.budget_m)
    };
    let progress = crate::styled_bar(0, "survey-plan [{bar:30}] {pos}/{len} {elapsed:>4} {msg}")?;
    if args.quiet {
        progress.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let planned = ckmfly_mission::survey::survey_plan_reporting(&config, &request, &progress)?;
    progress.finish_and_clear();
    let files = planned.files(&args.out)?;
    write_folder_atomic(&args.out, &files, args.force)?;
    let s = &planned.summary;
    println!(
        "CKM: {} samples, {:.1} % of cells observed, corridors planned on the {}",
        s.samples,
        100.0 * s.coverage,
        s.planning_map
    );
    for (k, u) in s.uavs.iter().enumerate() {
        println!(
            "UAV {k}: {} survey of {:.0} m through {} sites ({} waypoints), {:.0} of {:.0} dB·cells \
             of open interval on the mission's corridors, package {} B (CRC {})",
            s.pattern,
            u.length_m,
            u.sites_m.len(),
            u.waypoints,
            u.value_db,
            u.open_db,
            u.package_bytes,
            u.package_crc
        );
    }
    println!(
        "{} files → {}; fly them, then add the flights' RSS logs (.ckrl) to ckm.logs and plan",
        files.len(),
        args.out.display()
    );
    Ok(())
}
