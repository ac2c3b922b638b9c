//! `ckmfly plan`: from what a user has (measurement logs or a completed CKM, targets, UAV
//! starts, limits, the WGS84 origin) to one validated flight package per UAV and the files
//! that fly it.
//!
//! Pipeline: logs → time-accumulated CKM → completion (the lower confidence bound by default)
//! → K-means → communication-aware order → A* via-points → per UAV a package carrying the
//! completed CKM as u8 tiles, the ordered waypoints and the quantised SAC actor. Every package
//! is parsed by the firmware's own parser before anything is written, and the output folder is
//! written whole or not at all.

use std::path::{Path, PathBuf};
use std::time::Duration;

use ckmfly_shared::grid::GridSpec;
use ckmfly_shared::owned::OwnedActor;
use ckmfly_shared::schema::GeoOrigin;
use serde::{Deserialize, Serialize};

use crate::config::{CkmSource, PlanConfig};
use crate::error::{FieldError, MissionError, Within};
use ckmfly_ckm::build::{CkmState, Completer};
use ckmfly_ckm::calibrate::conformal_dir;
use ckmfly_ckm::complete::Sparse;
use ckmfly_ckm::conformal::BoundRule;
use ckmfly_ckm::geometry::LinkGeometry;
use ckmfly_fronts::mission::{FrontMissionPlan, route_mission_fronts};
use ckmfly_fronts::promise::{
    LogMask, PathCalibrations, PathConformal, TourCell, TourCells, TourLink, TourLinkError,
};
use ckmfly_operator::export::{ExportOptions, export_files};
use ckmfly_package::build::{FlightLimits, QualityRange, build_package};
use ckmfly_radio::map::RadioMap;
use ckmfly_radio::npy::{load_rss_npy, rss_npy_bytes};
use ckmfly_route::graph::fly_grid;
use ckmfly_route::legs::Route;
use ckmfly_route::legs::expand_with_via_points;
use ckmfly_route::objective::Objective;
use ckmfly_route::plan::{Method, Planner, SolveOptions, UavRoute, route_mission};
use ckmfly_types::Confidence;

/// A CKM completed from accumulated logs.
#[derive(Debug, Clone)]
pub struct BuiltCkm {
    /// K_raw: accumulated means where observed, NaN elsewhere (dBm).
    pub k_raw: RadioMap,
    /// Completed mean (dBm, NaN = no-fly).
    pub mean: RadioMap,
    /// Spread (dB, NaN = no-fly).
    pub std: RadioMap,
    /// mean − z·spread (dBm, NaN = no-fly).
    pub lower: RadioMap,
    /// Fraction of cells observed.
    pub coverage: f64,
    /// Samples folded in.
    pub samples: usize,
    /// What the logs were: survey logs only, or an aircraft's flight log among them.
    pub mask: LogMask,
    /// The path-level calibration beside the bound's, which turns a tour's cells into its
    /// statement (None: the method has none, and `plan.json` says so).
    pub path_calibration: Option<PathConformal>,
}

/// Accumulates `logs` (CSV or flight RSS logs) on a fresh state over `grid` and completes the
/// cells `free` marks flyable.
pub fn build_from_logs(
    logs: &[PathBuf],
    grid: GridSpec,
    free: &[bool],
    completer: &Completer,
    bound: &BoundRule,
) -> Result<BuiltCkm, MissionError> {
    let mut state = CkmState::new(grid);
    let mut samples = 0;
    for log in logs {
        samples += state.add_log(log)?;
    }
    complete_state(&state, free, completer, bound, samples)
}

/// Completes an accumulated state (see [`build_from_logs`]).
pub fn complete_state(
    state: &CkmState,
    free: &[bool],
    completer: &Completer,
    bound: &BoundRule,
    samples: usize,
) -> Result<BuiltCkm, MissionError> {
    let grid = state.accumulator.grid;
    let k_raw = state.accumulator.k_raw();
    let done = completer.complete(&Sparse {
        rows: grid.rows as usize,
        cols: grid.cols as usize,
        observed_dbm: &k_raw,
        fill: free,
    })?;
    let masked = |values: Vec<f32>| -> Vec<f32> {
        values
            .into_iter()
            .zip(free)
            .map(|(v, &f)| if f { v } else { f32::NAN })
            .collect()
    };
    let observed: Vec<bool> = k_raw.iter().map(|v| v.is_finite()).collect();
    let lower = masked(bound.lower(
        &done.mean_dbm,
        &done.std_db,
        &observed,
        (grid.rows as usize, grid.cols as usize),
    )?);
    let map = |rss_dbm| RadioMap { grid, rss_dbm };
    Ok(BuiltCkm {
        k_raw: map(masked(k_raw)),
        mean: map(masked(done.mean_dbm)),
        std: map(masked(done.std_db)),
        lower: map(lower),
        coverage: state.accumulator.coverage(),
        samples,
        mask: if state.logs.iter().any(|l| l.flight) {
            LogMask::AfterFlight
        } else {
            LogMask::Survey
        },
        path_calibration: None,
    })
}

/// What the front planner chose for one UAV, beside the shortest tour it was measured against.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FrontSummary {
    /// The shortest tour over the same legs (m): what `max_detour` is a fraction of.
    pub shortest_tour_m: f64,
    /// Its worst link on the planning map (dBm).
    pub shortest_worst_link_dbm: f64,
    /// The threshold the chosen tour was solved at (dBm).
    pub threshold_dbm: f64,
    /// Each leg's planned worst link, in flying order (dBm).
    pub leg_worst_links_dbm: Vec<f64>,
}

/// One UAV's part of a plan.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UavSummary {
    /// Depot (m).
    pub depot_m: [f64; 2],
    /// Indices of its targets in the targets file, in visiting order.
    pub target_order: Vec<usize>,
    /// Waypoints flown (targets and via-points).
    pub waypoints: usize,
    /// Closed-tour length on the planning CKM (m).
    pub tour_length_m: f64,
    /// Worst link along the tour on the planning CKM (dBm).
    pub worst_link_dbm: f64,
    /// The front planner's choice (absent for the other planners).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fronts: Option<FrontSummary>,
    /// What the plan states of the tour's worst link (planned from logs only, where the
    /// completion's mean and bound are known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub promise: Option<UavPromise>,
    /// Package size (bytes).
    pub package_bytes: usize,
    /// Payload CRC-32 of the package (what its flight logs name).
    pub package_crc: String,
    /// The public key (hex) that signed the package, if signed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signer: Option<String>,
    /// The signed package's sequence number and validity window, if signed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signed: Option<SignedSummary>,
}

/// A UAV tour's statement of its worst link: the predicted minimum on the completed mean,
/// and the path-level bound the flown minimum is stated to stay above, each with where it
/// sits along the tour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UavPromise {
    /// Predicted minimum (dBm), its cell, the distance along the tour and the leg.
    pub predicted: TourLink,
    /// The expected (median) worst link (dBm): half the calibration tours flew above their
    /// own; None without a path calibration.
    pub median_dbm: Option<f64>,
    /// The path-level bound (dBm) at `confidence`; None without a path calibration.
    pub bound_dbm: Option<f64>,
    /// Where along the tour the bound binds.
    pub bound_at: Option<TourCell>,
    /// Share of validation tours the bound held on.
    pub confidence: Option<f64>,
    /// The logs the plan was made from, which chose the calibration (with
    /// `ckm.path_calibration`).
    pub mask: LogMask,
    /// What was relaxed, when there is no bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relaxed: Option<String>,
}

impl UavPromise {
    /// The statement of `route` over `built`'s mean and bound.
    pub fn of(built: &BuiltCkm, route: &Route) -> Result<Self, TourLinkError> {
        Ok(match &built.path_calibration {
            Some(calibration) => {
                let corridor_m = calibration.corridor_m;
                let tour = TourCells::within(&built.mean, &built.lower, route, corridor_m)?;
                let p = calibration.promise(&tour);
                UavPromise {
                    predicted: p.link,
                    median_dbm: Some(p.median_dbm),
                    bound_dbm: Some(p.bound_dbm),
                    bound_at: Some(p.bound_at),
                    confidence: Some(p.confidence),
                    mask: built.mask,
                    relaxed: None,
                }
            }
            None => UavPromise {
                predicted: TourCells::along(&built.mean, &built.lower, route)?.link(),
                median_dbm: None,
                bound_dbm: None,
                bound_at: None,
                confidence: None,
                mask: built.mask,
                relaxed: Some(
                    "no path-level calibration for this completion method and \
                     ckm.path_calibration (ckmfly calibrate-path-bound): the per-cell bound's \
                     minimum along the tour (predicted.bound_min_dbm) is not a bound on the \
                     tour's minimum"
                        .into(),
                ),
            },
        })
    }
}

/// What a package's signature vouches for beside its bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SignedSummary {
    /// Mission sequence number (the aircraft refuses one below the highest it accepted).
    pub sequence: u64,
    /// First time it may fly (UTC, RFC 3339).
    pub valid_from: String,
    /// First time it may no longer fly (UTC, RFC 3339).
    pub valid_until: String,
}

impl SignedSummary {
    /// From a trailer's stamp.
    pub fn of(stamp: &ckmfly_shared::signature::Stamp) -> Self {
        use ckmfly_package::signing::utc;
        SignedSummary {
            sequence: stamp.sequence,
            valid_from: utc(stamp.validity.not_before_s),
            valid_until: utc(stamp.validity.not_after_s),
        }
    }
}

/// `plan.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlanSummary {
    /// The mission file as resolved.
    pub config: PlanConfig,
    /// Planning map: "lower bound (z = …)", "mean" or the completed file.
    pub planning_map: String,
    /// Fraction of cells the logs observed (logs only).
    pub coverage: Option<f64>,
    /// Samples the logs held (logs only).
    pub samples: Option<usize>,
    /// Whether the packages carry the SAC actor (else the firmware's proportional controller).
    pub actor: bool,
    /// Per UAV.
    pub uavs: Vec<UavSummary>,
    /// Longest tour (m).
    pub makespan_m: f64,
}

/// Everything a plan produces, before it is written.
pub struct Planned {
    /// The CKM the routes were planned over and the packages carry.
    pub planning_map: RadioMap,
    /// The completion, when built from logs.
    pub built: Option<BuiltCkm>,
    /// Routing result: every UAV's order and score, and the front planner's details.
    pub plan: RoutedMission,
    /// Per UAV: the route flown (targets and via-points).
    pub routes: Vec<Route>,
    /// Per UAV: its validated package.
    pub packages: Vec<Vec<u8>>,
    /// `plan.json`.
    pub summary: PlanSummary,
}

/// The planning grid with its no-fly cells (NaN), read without completing anything.
pub(crate) fn flyable_area(source: &CkmSource) -> Result<RadioMap, MissionError> {
    if let Some(path) = &source.completed {
        return load_rss_npy(path, source.cell_m).within("ckm.completed");
    }
    if let Some(path) = &source.free_from {
        return load_rss_npy(path, source.cell_m).within("ckm.free_from");
    }
    let cell_mm = (source.cell_m * 1000.0).round() as i32;
    Ok(RadioMap {
        grid: GridSpec::square_cells(0, 0, source.rows, source.cols, cell_mm),
        rss_dbm: vec![0.0; source.rows as usize * source.cols as usize],
    })
}

/// Every start and target in a flyable cell of `map`; errors name the mission field or the
/// target's line in its file.
pub(crate) fn check_points(
    config: &PlanConfig,
    located_targets: &[([f64; 2], String)],
    map: &RadioMap,
) -> Result<(), MissionError> {
    for (k, s) in config.starts_m.iter().enumerate() {
        check_point(map, &format!("starts_m[{k}]"), *s)?;
    }
    for (k, (t, place)) in located_targets.iter().enumerate() {
        check_point(map, &format!("target {} ({place})", k + 1), *t)?;
    }
    Ok(())
}

/// The planning map over `area` ([`flyable_area`]): the completed CKM itself, or the
/// completion of the logs over its grid and free cells.
pub(crate) fn planning_ckm(
    source: &CkmSource,
    area: RadioMap,
    altitude_m: f64,
) -> Result<(RadioMap, Option<BuiltCkm>, String), MissionError> {
    if let Some(path) = &source.completed {
        return Ok((area, None, path.display().to_string()));
    }
    let (grid, free) = (area.grid, area.free_mask());
    let geometry = source
        .heights
        .as_deref()
        .map(|path| {
            LinkGeometry::load(path, grid, source.cell_m, &source.stations_m, altitude_m)
                .within("ckm.heights / ckm.stations_m")
        })
        .transpose()?;
    let completer = Completer::for_method(
        source.method,
        source.model.as_deref(),
        source.samples,
        source.seed,
        geometry.as_ref(),
        &ckmfly_unet::Networks,
    )
    .within("ckm.method")?;
    completer.check_cell_m(source.cell_m).within("ckm.cell_m")?;
    let bound = bound_rule(source, geometry.is_some(), grid)?;
    let mut built = build_from_logs(&source.logs, grid, &free, &completer, &bound)?;
    if source.z.is_none() {
        let method = source.method.resolve(geometry.is_some());
        let dir = conformal_dir(method, source.model.as_deref());
        built.path_calibration = PathCalibrations::load(&dir)
            .within("ckm.method: the path-level calibration")?
            .and_then(|fits| fits.get(source.path_calibration, built.mask).cloned());
    }
    Ok((built.lower.clone(), Some(built), bound.label()))
}

/// The planning map's bound: the calibration of the method `source` resolves to (beside its
/// weights) at `ckm.confidence`, or mean − z·spread when `ckm.z` is given.
pub fn bound_rule(
    source: &CkmSource,
    has_geometry: bool,
    grid: GridSpec,
) -> Result<BoundRule, MissionError> {
    if let Some(z) = source.z {
        return Ok(BoundRule::Sigma(z));
    }
    let method = source.method.resolve(has_geometry);
    let dir = conformal_dir(method, source.model.as_deref());
    let confidence = Confidence::new(source.confidence).within("ckm.confidence")?;
    BoundRule::calibrated(
        method,
        &dir,
        (grid.rows, grid.cols, grid.cell_x_mm() as f64 / 1000.0),
        confidence,
    )
    .within("ckm.confidence: the calibrated bound")
}

/// A point of the mission must be inside the area and in a flyable cell of the planning map.
fn check_point(map: &RadioMap, what: &str, p: [f64; 2]) -> Result<(), MissionError> {
    let g = &map.grid;
    let (x, y) = ((p[0] * 1000.0).round(), (p[1] * 1000.0).round());
    // Rounded and clamped: a point beyond i64 millimetres is outside any area.
    if !g.contains_mm(x as i64, y as i64) {
        return Err(FieldError::new(
            what,
            format!(
                "({}, {}) m is outside the CKM area ({}..{} m × {}..{} m)",
                p[0],
                p[1],
                g.x_min_mm as f64 / 1000.0,
                g.x_end_mm() as f64 / 1000.0,
                g.y_min_mm as f64 / 1000.0,
                g.y_end_mm() as f64 / 1000.0
            ),
        )
        .into());
    }
    let (r, c) = (g.row_of(y as i32) as usize, g.col_of(x as i32) as usize);
    if !map.at(r, c).is_finite() {
        let problem = format!(
            "({}, {}) m is in a no-fly cell of the CKM (row {r}, column {c})",
            p[0], p[1]
        );
        return Err(FieldError::new(what, problem).into());
    }
    Ok(())
}

/// Runs the pipeline (nothing is written). `actor` flies every package when given.
pub fn plan(config: &PlanConfig, actor: Option<&OwnedActor>) -> Result<Planned, MissionError> {
    config.validate()?;
    // The targets file is read before the (slow) completion, so its errors come first.
    let targets = ckmfly_route::targets::read_targets_located(&config.targets).within("targets")?;
    // Starts and targets against the grid and its no-fly cells before the (slow) completion.
    let area = flyable_area(&config.ckm)?;
    check_points(config, &targets, &area)?;
    let (map, built, label) = planning_ckm(&config.ckm, area, config.limits.altitude_m)?;
    route_and_package(config, &targets, map, built, label, actor)
}

/// [`plan`] over a planning map already built (`config.ckm` is not read again): another
/// routing of the same CKM without completing it twice. `label` names the map in `plan.json`.
pub fn plan_over(
    config: &PlanConfig,
    map: RadioMap,
    built: Option<BuiltCkm>,
    label: String,
    actor: Option<&OwnedActor>,
) -> Result<Planned, MissionError> {
    config.validate()?;
    let targets = ckmfly_route::targets::read_targets_located(&config.targets).within("targets")?;
    route_and_package(config, &targets, map, built, label, actor)
}

/// The routing result of any planner.
#[derive(Debug, Clone)]
pub struct RoutedMission {
    /// Each UAV's order and score on the planning map.
    pub uavs: Vec<UavRoute>,
    /// The front planner's plan, when it planned.
    pub fronts: Option<FrontMissionPlan>,
    /// Longest tour (m).
    pub makespan_m: f64,
}

/// Routes the mission with the planner `config.routing` names: the order and the route each
/// UAV flies (targets and via-points).
fn route_with_planner(
    config: &PlanConfig,
    targets: &[[f64; 2]],
    map: &RadioMap,
) -> Result<(RoutedMission, Vec<Route>), MissionError> {
    let r = &config.routing;
    let options = SolveOptions {
        time_limit: Some(Duration::from_millis(r.time_limit_ms)),
        seed: r.seed,
        ..SolveOptions::default()
    };
    let context = "routing the targets over the planning CKM";
    if r.planner == Planner::Fronts {
        let plan = route_mission_fronts(
            map,
            &config.starts_m,
            targets,
            r.partition,
            r.p0_form(),
            config.limits.capture_radius_m,
            &options,
        )
        .within_with(|| targets_of(config))
        .within(context)?;
        let routes = plan.routes();
        return Ok((
            RoutedMission {
                uavs: plan.uavs.iter().map(|u| u.route.clone()).collect(),
                makespan_m: plan.makespan_m,
                fronts: Some(plan),
            },
            routes,
        ));
    }
    let (objective, method) = match r.planner {
        Planner::OrderOnly => (Objective::of(r.objective, r.lambda_m_per_db), r.method),
        _ => (Objective::Distance, Method::DistanceOnly),
    };
    let plan = route_mission(
        map,
        &config.starts_m,
        targets,
        r.partition,
        objective,
        method,
        &options,
    )
    .within(context)?;
    let fly = fly_grid(map);
    let routes = plan
        .uavs
        .iter()
        .enumerate()
        .map(|(k, uav)| {
            expand_with_via_points(
                &fly,
                &Route::through_targets(uav.depot_m, uav.targets_m.clone()),
            )
            .within_with(|| format!("UAV {k}: legs between its targets"))
        })
        .collect::<Result<_, MissionError>>()?;
    Ok((
        RoutedMission {
            uavs: plan.uavs,
            fronts: None,
            makespan_m: plan.makespan_m,
        },
        routes,
    ))
}

/// The front planner names nodes by UAV and input index; the user's file numbers targets from 1.
fn targets_of(config: &PlanConfig) -> String {
    format!("targets of {}", config.targets.display())
}

fn route_and_package(
    config: &PlanConfig,
    located_targets: &[([f64; 2], String)],
    map: RadioMap,
    built: Option<BuiltCkm>,
    label: String,
    actor: Option<&OwnedActor>,
) -> Result<Planned, MissionError> {
    check_points(config, located_targets, &map)?;
    let targets: Vec<[f64; 2]> = located_targets.iter().map(|(p, _)| *p).collect();
    let targets = targets.as_slice();
    let (plan, planned_routes) = route_with_planner(config, targets, &map)?;
    let signer = signer(config)?;
    let mut routes = Vec::new();
    let mut packages = Vec::new();
    let mut uavs = Vec::new();
    for (k, (uav, route)) in plan.uavs.iter().zip(planned_routes).enumerate() {
        let notes = format!(
            "ckmfly plan: UAV {k} of {}, {} targets, planned on the {label}",
            plan.uavs.len(),
            uav.targets_m.len()
        );
        let (bytes, package_crc, stamp) =
            package_route(config, &map, &route, actor, &notes, signer.as_ref())
                .within_with(|| format!("UAV {k}"))?;
        uavs.push(UavSummary {
            depot_m: uav.depot_m,
            target_order: uav.target_indices.clone(),
            waypoints: route.waypoints_m.len(),
            tour_length_m: uav.score.length_m,
            worst_link_dbm: uav.score.worst_link_dbm,
            fronts: plan
                .fronts
                .as_ref()
                .and_then(|f| f.uavs.get(k))
                .map(|f| FrontSummary {
                    shortest_tour_m: f.shortest_length_m,
                    shortest_worst_link_dbm: f.shortest_bottleneck_dbm,
                    threshold_dbm: f.threshold_dbm,
                    leg_worst_links_dbm: f.legs.iter().map(|l| l.1).collect(),
                }),
            promise: built
                .as_ref()
                .map(|b| UavPromise::of(b, &route))
                .transpose()
                .within_with(|| format!("UAV {k}: its tour's statement"))?,
            package_bytes: bytes.len(),
            package_crc: format!("{package_crc:08x}"),
            signer: signer.as_ref().map(|s| hex(&s.public_key())),
            signed: stamp.as_ref().map(SignedSummary::of),
        });
        routes.push(route);
        packages.push(bytes);
    }
    let summary = PlanSummary {
        config: config.clone(),
        planning_map: label,
        coverage: built.as_ref().map(|b| b.coverage),
        samples: built.as_ref().map(|b| b.samples),
        actor: actor.is_some(),
        uavs,
        makespan_m: plan.makespan_m,
    };
    Ok(Planned {
        planning_map: map,
        built,
        plan,
        routes,
        packages,
        summary,
    })
}

/// The operator key the mission file names under `[signing]`, if any, with its counter and
/// window checked before anything is planned or numbered.
pub(crate) fn signer(
    config: &PlanConfig,
) -> Result<Option<ckmfly_package::signing::Signer>, MissionError> {
    config
        .signing
        .as_ref()
        .map(|s| s.signer().within("[signing]"))
        .transpose()
}

/// One UAV's validated package for `route` over `map`: the mission's limits and origin,
/// `actor` flying it (else the proportional law), parsed by the firmware before anything else
/// sees it, signed when a key is given (with the counter's next number). Returns the bytes,
/// the payload CRC-32 and what the signature vouches for.
pub(crate) fn package_route(
    config: &PlanConfig,
    map: &RadioMap,
    route: &Route,
    actor: Option<&OwnedActor>,
    notes: &str,
    signer: Option<&ckmfly_package::signing::Signer>,
) -> Result<(Vec<u8>, u32, Option<ckmfly_shared::signature::Stamp>), MissionError> {
    let limits: FlightLimits = config.limits.into();
    let mut owned = build_package(
        map,
        std::slice::from_ref(route),
        &limits,
        &QualityRange::default(),
        actor.cloned(),
        notes,
        config.routing.seed,
    );
    owned.origin = GeoOrigin {
        lat_e7: (config.origin.lat_deg * 1e7).round() as i32,
        lon_e7: (config.origin.lon_deg * 1e7).round() as i32,
        alt_mm: (config.origin.ellipsoid_alt_m() * 1000.0).round() as i32,
    };
    let bytes = owned.to_bytes().map_err(|e| MissionError::Package {
        what: "encoding its package".into(),
        why: e.to_string(),
    })?;
    let package_crc = ckmfly_firmware::parse(&bytes)
        .map_err(|e| MissionError::Package {
            what: "the firmware refuses its package".into(),
            why: e.to_string(),
        })?
        .header()
        .payload_crc;
    Ok(match signer {
        Some(signer) => {
            let (signed, stamp) = signer.sign(&bytes)?;
            (signed, package_crc, Some(stamp))
        }
        None => (bytes, package_crc, None),
    })
}

impl Planned {
    /// Every output file, relative to the output folder: `plan.json`, the CKM grids (`ckm/`,
    /// from logs), and per UAV `uav{k}/` with package.bin, package.hex (at the mission's flash
    /// address), uav{k}.plan (QGroundControl) and uav{k}.waypoints (ArduPilot). `plan.json`
    /// names the mission's files relative to `out`, the folder they are written to.
    pub fn files(&self, out: &Path) -> Result<Vec<(PathBuf, Vec<u8>)>, MissionError> {
        let mut summary = self.summary.clone();
        summary.config = summary.config.relative_to(out);
        let mut files = vec![(
            PathBuf::from("plan.json"),
            ckmfly_types::file::json_pretty(&summary).into_bytes(),
        )];
        if let Some(b) = &self.built {
            for (name, map) in [
                ("k_raw.npy", &b.k_raw),
                ("mean.npy", &b.mean),
                ("std.npy", &b.std),
                ("lower.npy", &b.lower),
            ] {
                files.push((Path::new("ckm").join(name), rss_npy_bytes(map)));
            }
        }
        for (k, bytes) in self.packages.iter().enumerate() {
            let dir = PathBuf::from(format!("uav{k}"));
            let c = &self.summary.config;
            let options = ExportOptions {
                flash_address: c.flash_address,
                target: c.flash_target,
                autopilot: c.autopilot,
            };
            for (name, data) in export_files(bytes, &options, |_| format!("uav{k}"))? {
                files.push((dir.join(name), data));
            }
        }
        Ok(files)
    }
}

/// Loads the SAC actor named by the mission (`None` for `""`), quantised for the package.
pub fn load_mission_actor(config: &PlanConfig) -> Result<Option<OwnedActor>, MissionError> {
    if config.actor.as_os_str().is_empty() {
        return Ok(None);
    }
    let (_, actor) = ckmfly_sac::policy::load_actor(&config.actor, 0)
        .within_with(|| format!("actor {}", config.actor.display()))?;
    Ok(Some(actor))
}

/// Lower-case hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
