//! The `eval-route` report: every ordering method against the exact optimum (Held-Karp, N ≤ 12)
//! and against long iterated-local-search runs (N = 20–100) on uniform instances; on the
//! communication-aware objectives over held-out procedural CKMs and the ray-traced maps, against
//! the exact optimum; on published TSPLIB instances against their known optima; plain against
//! balanced K-means; and the mission figure. Writes route_eval.{md,json} and route_figure.png.
//!
//! Instances are drawn from fixed seeds and every solver runs on kick budgets, not wall time,
//! so the tables come out the same on every run (times vary with the machine).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use ckmfly_ckm::cases::{Case, cases};
use ckmfly_gat::inference::GatSolver;
use ckmfly_radio::files::write_atomic;
use ckmfly_radio::map::RadioMap;
use ckmfly_report::route_figure::DrawnTour;
use ckmfly_route::RouteError;
use ckmfly_route::exact;
use ckmfly_route::graph::{MissionGraph, fly_grid};
use ckmfly_route::instances::{draw_points, uniform_instance};
use ckmfly_route::objective::{Objective, TourCost};
use ckmfly_route::plan::{Method, Partition, SolveOptions, route_mission, solve};
use ckmfly_route::tsplib::read_tsp;

/// What `eval-route` evaluates and where it writes.
#[derive(Debug, Clone)]
pub struct RouteEvalSettings {
    /// GAT weights (GAT rows are skipped when missing); `None`: the shipped `models/route-gat`.
    pub gat_model: Option<PathBuf>,
    /// Uniform instances per size.
    pub instances: usize,
    /// Sizes (nodes, the depot one of them) solved exactly; at most 14.
    pub exact_sizes: Vec<usize>,
    /// Larger sizes, measured against long ILS runs.
    pub large_sizes: Vec<usize>,
    /// Kicks per node of the reference ILS on the large sizes.
    pub reference_kicks_per_node: usize,
    /// Held-out procedural cities (seeds from 1,000,000) for the CKM objective.
    pub ckm_maps: usize,
    /// Missions per map on the CKM objective.
    pub missions_per_map: usize,
    /// Nodes (targets + depot) per CKM mission, solved exactly.
    pub ckm_nodes: usize,
    /// λ of the communication-aware objectives (m/dB).
    pub lambda: f64,
    /// Folder of ray-traced `.npy` maps (8 m cells).
    pub fixtures: PathBuf,
    /// Folder of TSPLIB `.tsp` files whose COMMENT gives the optimal length.
    pub tsplib: PathBuf,
    /// Report folder.
    pub out: PathBuf,
}

impl Default for RouteEvalSettings {
    fn default() -> Self {
        RouteEvalSettings {
            gat_model: None,
            instances: 100,
            exact_sizes: vec![8, 10, 12],
            large_sizes: vec![20, 25, 50, 100],
            reference_kicks_per_node: 200,
            ckm_maps: 20,
            missions_per_map: 5,
            ckm_nodes: 11,
            lambda: 10.0,
            fixtures: "host-trainer/tests/fixtures/raytraced".into(),
            tsplib: "host-trainer/tests/fixtures/tsplib".into(),
            out: "out".into(),
        }
    }
}

/// One method on one instance set.
#[derive(Debug, Clone, Serialize)]
pub struct MethodRow {
    /// Instance set.
    pub set: String,
    /// Objective label.
    pub objective: String,
    /// Method label.
    pub method: String,
    /// Instances.
    pub instances: usize,
    /// Mean relative gap to the reference (%), on the objective.
    pub mean_gap_pct: f64,
    /// Worst relative gap (%).
    pub worst_gap_pct: f64,
    /// Mean absolute gap to the reference (objective units, m).
    pub mean_gap_m: f64,
    /// Share of instances within 1e-6 of the reference (%).
    pub optimal_pct: f64,
    /// Mean tour length (m or instance units).
    pub mean_length: f64,
    /// Mean worst link (dBm).
    pub mean_worst_link_dbm: f64,
    /// Mean wall time per instance (ms).
    pub mean_ms: f64,
}

struct Solver<'a> {
    label: &'static str,
    method: Method,
    options: SolveOptions<'a>,
}

fn solvers<'a>(gat: Option<&'a GatSolver>) -> Vec<Solver<'a>> {
    let base = SolveOptions {
        time_limit: None,
        gat: gat.map(|g| g as &dyn ckmfly_route::plan::LearnedOrdering),
        ..SolveOptions::default()
    };
    let mut out = vec![
        Solver {
            label: "random order",
            method: Method::Random,
            options: base,
        },
        Solver {
            label: "distance-only NN + 3-opt",
            method: Method::DistanceOnly,
            options: base,
        },
        Solver {
            label: "greedy NN + 3-opt",
            method: Method::Greedy,
            options: base,
        },
    ];
    if gat.is_some() {
        out.push(Solver {
            label: "GAT greedy",
            method: Method::Gat,
            options: base,
        });
        out.push(Solver {
            label: "GAT 16 samples",
            method: Method::GatSample,
            options: base,
        });
        out.push(Solver {
            label: "GAT + 3-opt",
            method: Method::GatThreeOpt,
            options: base,
        });
    }
    out.push(Solver {
        label: "ILS (20·N kicks, default)",
        method: Method::Ils,
        options: base,
    });
    out
}

/// Scores every solver on `instances` against `reference` values (objective units).
fn compare(
    set: &str,
    objective: Objective,
    instances: &[MissionGraph],
    reference: &[f64],
    solvers: &[Solver<'_>],
) -> anyhow::Result<Vec<MethodRow>> {
    let mut rows = Vec::new();
    for solver in solvers {
        let (mut gaps, mut abs, mut lengths, mut links, mut ms) =
            (vec![], vec![], vec![], vec![], vec![]);
        for (k, (graph, best)) in instances.iter().zip(reference).enumerate() {
            let options = SolveOptions {
                seed: k as u64,
                ..solver.options
            };
            let started = Instant::now();
            let tour = solve(graph, objective, solver.method, &options)?;
            ms.push(started.elapsed().as_secs_f64() * 1e3);
            let score = TourCost::new(graph, objective).score(&tour);
            abs.push(score.value - best);
            gaps.push(100.0 * (score.value - best) / best.abs().max(1e-12));
            lengths.push(score.length_m);
            links.push(score.worst_link_dbm);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        rows.push(MethodRow {
            set: set.to_string(),
            objective: objective.label(),
            method: solver.label.to_string(),
            instances: instances.len(),
            mean_gap_pct: mean(&gaps),
            worst_gap_pct: gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            mean_gap_m: mean(&abs),
            optimal_pct: 100.0 * abs.iter().filter(|g| **g <= 1e-6).count() as f64
                / abs.len().max(1) as f64,
            mean_length: mean(&lengths),
            mean_worst_link_dbm: mean(&links),
            mean_ms: mean(&ms),
        });
    }
    Ok(rows)
}

fn exact_values(
    instances: &[MissionGraph],
    objective: Objective,
) -> anyhow::Result<(Vec<f64>, f64)> {
    let started = Instant::now();
    let values = instances
        .iter()
        .map(|g| exact::solve(&TourCost::new(g, objective)).map(|(v, _)| v))
        .collect::<Result<Vec<f64>, _>>()?;
    Ok((
        values,
        started.elapsed().as_secs_f64() * 1e3 / instances.len().max(1) as f64,
    ))
}

fn long_ils_values(
    instances: &[MissionGraph],
    objective: Objective,
    kicks_per_node: usize,
) -> anyhow::Result<(Vec<f64>, f64)> {
    let started = Instant::now();
    let values = instances
        .iter()
        .enumerate()
        .map(|(k, g)| {
            // The default ILS with a longer budget and its own seed stream.
            let options = SolveOptions {
                time_limit: None,
                kicks_per_node,
                seed: 0xDEF0_0000 + k as u64,
                ..SolveOptions::default()
            };
            let tour = solve(g, objective, Method::Ils, &options)?;
            Ok(TourCost::new(g, objective).value(&tour))
        })
        .collect::<Result<Vec<f64>, RouteError>>()?;
    Ok((
        values,
        started.elapsed().as_secs_f64() * 1e3 / instances.len().max(1) as f64,
    ))
}

fn markdown(rows: &[MethodRow], reference: &str) -> String {
    let mut out = "| set | method | gap mean % | gap worst % | optimal % | length | ms/instance |\n| --- | --- | --- | --- | --- | --- | --- |\n".to_string();
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {:.3} | {:.2} | {:.0} | {:.4} | {:.2} |\n",
            r.set,
            r.method,
            r.mean_gap_pct,
            r.worst_gap_pct,
            r.optimal_pct,
            r.mean_length,
            r.mean_ms
        ));
    }
    out.push_str(&format!("\nGaps against {reference}.\n"));
    out
}

fn ckm_markdown(rows: &[MethodRow]) -> String {
    let mut out = String::from(
        "| maps | objective | method | length m | worst link dBm | objective gap m | gap % | optimal % | ms |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {:.0} | {:.1} | {:.1} | {:.2} | {:.0} | {:.2} |\n",
            r.set,
            r.objective,
            r.method,
            r.mean_length,
            r.mean_worst_link_dbm,
            r.mean_gap_m,
            r.mean_gap_pct,
            r.optimal_pct,
            r.mean_ms
        ));
    }
    out
}

/// Random missions of `nodes` nodes over `map` (depot first), seeded.
fn ckm_missions(
    map: &RadioMap,
    count: usize,
    nodes: usize,
    seed: u64,
) -> anyhow::Result<Vec<MissionGraph>> {
    let fly = fly_grid(map);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let points = draw_points(map, nodes, 24.0, &mut rng);
            anyhow::ensure!(points.len() == nodes, "no room for {nodes} points");
            Ok(MissionGraph::over_ckm_with(
                map,
                &fly,
                points[0],
                &points[1..],
            )?)
        })
        .collect()
}

/// Runs the evaluation, prints the report and writes route_eval.{md,json} and route_figure.png.
/// Runs every part of the routing evaluation and writes `route_eval.md`, `route_eval.json` and
/// the figure into `settings.out`.
pub fn run(settings: &RouteEvalSettings) -> anyhow::Result<()> {
    anyhow::ensure!(
        settings
            .exact_sizes
            .iter()
            .all(|n| (3..=exact::MAX_EXACT_NODES).contains(n))
            && (3..=exact::MAX_EXACT_NODES).contains(&settings.ckm_nodes),
        "exact sizes must lie in 3..={}",
        exact::MAX_EXACT_NODES
    );
    let mut notes = Vec::new();
    let gat = match ckmfly_radio::shipped::resolve(
        settings.gat_model.as_deref(),
        ckmfly_gat::inference::DEFAULT_MODEL_DIR,
    )
    .map_err(anyhow::Error::from)
    .and_then(|dir| Ok(GatSolver::load(&dir)?))
    {
        Ok(g) => Some(g),
        Err(e) => {
            notes.push(format!("GAT rows skipped: {e:#}"));
            None
        }
    };
    let solvers = solvers(gat.as_ref());
    let mut report = String::from("# Routing evaluation (`ckmfly eval-route`)\n\n");
    for note in &notes {
        report.push_str(&format!("> {note}\n\n"));
    }
    let mut all_rows = uniform_section(settings, &solvers, &mut report)?;
    let maps = cases(
        settings.ckm_maps,
        settings
            .fixtures
            .exists()
            .then_some(settings.fixtures.as_path()),
    )?;
    all_rows.extend(ckm_section(settings, &maps, &solvers, &mut report)?);
    let tsplib_rows = tsplib_section(settings, gat.as_ref(), &mut report)?;
    report.push_str(
        "\n## Partition: plain, balanced (sizes ±1) and makespan-aware K-means (3 UAVs, 30 targets, P0 λ=10, ILS)\n\n",
    );
    let (partition_md, partition_json) = partitions(&maps, settings)?;
    report.push_str(&partition_md);
    let figure = settings.out.join("route_figure.png");
    if let Some(case) = maps.first() {
        mission_figure(&case.map, &figure, settings.lambda)?;
        report.push_str(&format!(
            "\nFigure: {} — {} clusters and ordered tours (balanced K-means, default method, P0) over the CKM heatmap of {}.\n",
            figure.display(), 3, case.name
        ));
    }
    println!("{report}");
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    write_atomic(&settings.out.join("route_eval.md"), report.as_bytes())?;
    write_atomic(
        &settings.out.join("route_eval.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "methods": all_rows,
            "tsplib": tsplib_rows,
            "partitions": partition_json,
            "notes": notes,
        }))?
        .as_bytes(),
    )?;
    Ok(())
}

/// Part 1: uniform instances on distance, against Held-Karp (small) and long ILS runs (large).
fn uniform_section(
    settings: &RouteEvalSettings,
    solvers: &[Solver<'_>],
    report: &mut String,
) -> anyhow::Result<Vec<MethodRow>> {
    report.push_str("## Distance objective, uniform random instances in the unit square\n\n");
    let instances_of = |n: usize| -> Vec<MissionGraph> {
        let mut rng = ChaCha8Rng::seed_from_u64(0xE1 + n as u64);
        (0..settings.instances)
            .map(|_| uniform_instance(n, &mut rng))
            .collect()
    };
    let mut all_rows = Vec::new();
    let mut rows = Vec::new();
    for &n in &settings.exact_sizes {
        let instances = instances_of(n);
        let (reference, ms) = exact_values(&instances, Objective::Distance)?;
        rows.extend(compare(
            &format!("N={n} (Held-Karp {ms:.1} ms)"),
            Objective::Distance,
            &instances,
            &reference,
            solvers,
        )?);
        eprintln!("uniform N={n} done");
    }
    report.push_str(&markdown(
        &rows,
        "the Held-Karp optimum; N counts all nodes (node 0, the depot, is one of them)",
    ));
    all_rows.extend(rows);
    let mut rows = Vec::new();
    for &n in &settings.large_sizes {
        let instances = instances_of(n);
        let (reference, ms) = long_ils_values(
            &instances,
            Objective::Distance,
            settings.reference_kicks_per_node,
        )?;
        rows.extend(compare(
            &format!(
                "N={n} (ILS {}·N kicks, {ms:.0} ms)",
                settings.reference_kicks_per_node
            ),
            Objective::Distance,
            &instances,
            &reference,
            solvers,
        )?);
        eprintln!("uniform N={n} done");
    }
    report.push('\n');
    report.push_str(&markdown(
        &rows,
        "the best of a long ILS run (a negative gap: the method beat it); N counts all nodes",
    ));
    all_rows.extend(rows);
    Ok(all_rows)
}

/// Part 2: the communication-aware objectives over CKMs, against the exact optimum.
fn ckm_section(
    settings: &RouteEvalSettings,
    maps: &[Case],
    solvers: &[Solver<'_>],
    report: &mut String,
) -> anyhow::Result<Vec<MethodRow>> {
    report.push_str(&format!(
        "\n## Communication-aware objectives over CKMs, against the exact optimum ({} targets + depot)\n\n",
        settings.ckm_nodes - 1
    ));
    let mut by_source: Vec<(&str, Vec<MissionGraph>)> = Vec::new();
    for (k, case) in maps.iter().enumerate() {
        let missions = ckm_missions(
            &case.map,
            settings.missions_per_map,
            settings.ckm_nodes,
            0xC0 + k as u64,
        )
        .with_context(|| format!("missions over {}", case.name))?;
        match by_source.iter_mut().find(|(s, _)| *s == case.family()) {
            Some((_, list)) => list.extend(missions),
            None => by_source.push((case.family(), missions)),
        }
    }
    let mut rows = Vec::new();
    for objective in [
        Objective::Bottleneck {
            lambda_m_per_db: settings.lambda,
        },
        Objective::MeanLink {
            lambda_m_per_db: settings.lambda,
        },
        Objective::Distance,
    ] {
        for (source, missions) in &by_source {
            let (reference, ms) = exact_values(missions, objective)?;
            let set = format!("{source} ({} missions; exact {ms:.0} ms)", missions.len());
            rows.extend(compare(&set, objective, missions, &reference, solvers)?);
        }
        eprintln!("CKM {} done", objective.label());
    }
    report.push_str(&ckm_markdown(&rows));
    report.push_str("\nGap % is relative to the optimal objective value (length − λ·link, m).\n");
    Ok(rows)
}

/// Part 3: TSPLIB instances against the optima their COMMENT gives.
fn tsplib_section(
    settings: &RouteEvalSettings,
    gat: Option<&GatSolver>,
    report: &mut String,
) -> anyhow::Result<Vec<serde_json::Value>> {
    report.push_str("\n## TSPLIB instances against their published optima\n\n");
    report.push_str("| instance | optimum | method | length | gap % | ms |\n| --- | --- | --- | --- | --- | --- |\n");
    let mut tsplib_rows = Vec::new();
    if !settings.tsplib.exists() {
        return Ok(tsplib_rows);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(&settings.tsplib)
        .with_context(|| format!("reading {}", settings.tsplib.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "tsp"))
        .collect();
    files.sort();
    for path in files {
        let instance = read_tsp(&path)?;
        let optimum: f64 = instance
            .comment
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .next_back()
            .with_context(|| format!("{}: no optimal length in COMMENT", path.display()))?;
        let graph = instance.graph()?;
        let mut methods: Vec<(String, Method, SolveOptions<'_>)> = vec![
            (
                "ILS (20·N kicks, default)".into(),
                Method::Ils,
                SolveOptions {
                    time_limit: None,
                    ..SolveOptions::default()
                },
            ),
            (
                "ILS (1000·N kicks)".into(),
                Method::Ils,
                SolveOptions {
                    time_limit: None,
                    kicks_per_node: 1000,
                    ..SolveOptions::default()
                },
            ),
            (
                "distance-only NN + 3-opt".into(),
                Method::DistanceOnly,
                SolveOptions::default(),
            ),
        ];
        if gat.is_some() {
            methods.push((
                "GAT + 3-opt".into(),
                Method::GatThreeOpt,
                SolveOptions {
                    gat: gat.map(|g| g as &dyn ckmfly_route::plan::LearnedOrdering),
                    ..SolveOptions::default()
                },
            ));
        }
        for (label, method, options) in methods {
            let started = Instant::now();
            let tour = solve(&graph, Objective::Distance, method, &options)?;
            let ms = started.elapsed().as_secs_f64() * 1e3;
            let length = TourCost::new(&graph, Objective::Distance).value(&tour);
            let gap = 100.0 * (length - optimum) / optimum;
            report.push_str(&format!(
                "| {} | {optimum} | {label} | {length} | {gap:.2} | {ms:.1} |\n",
                instance.name
            ));
            tsplib_rows.push(serde_json::json!({"instance": instance.name, "optimum": optimum, "method": label, "length": length, "gap_pct": gap, "ms": ms}));
        }
    }
    Ok(tsplib_rows)
}

/// Start positions and targets (m) of a 3-UAV mission.
type Mission = (Vec<[f64; 2]>, Vec<[f64; 2]>);

fn mission_targets(map: &RadioMap, seed: u64) -> anyhow::Result<Mission> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let points = draw_points(map, 33, 24.0, &mut rng);
    anyhow::ensure!(points.len() == 33, "no room for 33 points");
    // Starts: the free points nearest three corners of the map.
    let side = map.cols() as f64 * map.grid.cell_x_mm() as f64 / 1000.0;
    let corners = [[0.0, 0.0], [side, 0.0], [0.0, side]];
    let mut rest = points;
    let mut starts = Vec::new();
    for c in corners {
        let k = (0..rest.len())
            .min_by(|&a, &b| {
                let d = |p: [f64; 2]| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2);
                d(rest[a]).total_cmp(&d(rest[b]))
            })
            .context("no points")?;
        starts.push(rest.swap_remove(k));
    }
    Ok((starts, rest))
}

fn partitions(
    maps: &[ckmfly_ckm::cases::Case],
    settings: &RouteEvalSettings,
) -> anyhow::Result<(String, serde_json::Value)> {
    let objective = Objective::Bottleneck {
        lambda_m_per_db: settings.lambda,
    };
    let options = SolveOptions {
        time_limit: None,
        ..SolveOptions::default()
    };
    let mut stats = Vec::new();
    for partition in [Partition::Kmeans, Partition::Balanced, Partition::Makespan] {
        let (mut makespan, mut total, mut largest, mut worst) = (vec![], vec![], vec![], vec![]);
        for (k, case) in maps.iter().filter(|c| c.source.is_procedural()).enumerate() {
            let (starts, targets) = mission_targets(&case.map, 0xBA + k as u64)?;
            let plan = route_mission(
                &case.map,
                &starts,
                &targets,
                partition,
                objective,
                Method::Ils,
                &options,
            )?;
            makespan.push(plan.makespan_m);
            total.push(plan.uavs.iter().map(|u| u.score.length_m).sum::<f64>());
            largest.push(
                plan.uavs
                    .iter()
                    .map(|u| u.targets_m.len())
                    .max()
                    .unwrap_or(0) as f64,
            );
            worst.push(
                plan.uavs
                    .iter()
                    .map(|u| u.score.worst_link_dbm)
                    .fold(f64::INFINITY, f64::min),
            );
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        stats.push((
            partition,
            makespan.len(),
            mean(&makespan),
            makespan.iter().copied().fold(0.0, f64::max),
            mean(&total),
            mean(&largest),
            mean(&worst),
        ));
    }
    let mut md = String::from(
        "| partition | missions | makespan mean m | makespan worst m | total length m | largest cluster | worst link dBm |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    let mut json = Vec::new();
    for (p, n, ms, mw, tl, lc, wl) in &stats {
        md.push_str(&format!(
            "| {p:?} | {n} | {ms:.0} | {mw:.0} | {tl:.0} | {lc:.1} | {wl:.1} |\n"
        ));
        json.push(serde_json::json!({"partition": format!("{p:?}"), "missions": n, "makespan_mean_m": ms, "makespan_worst_m": mw, "total_length_m": tl, "largest_cluster_mean": lc, "worst_link_dbm": wl}));
    }
    Ok((md, serde_json::Value::Array(json)))
}

/// The 3-UAV mission over `map`: CKM heatmap, each UAV's flown tour in its colour, targets as
/// dots, depots as squares.
fn mission_figure(map: &RadioMap, path: &Path, lambda: f64) -> anyhow::Result<()> {
    let objective = Objective::Bottleneck {
        lambda_m_per_db: lambda,
    };
    let (starts, targets) = mission_targets(map, 0xF16)?;
    let plan = route_mission(
        map,
        &starts,
        &targets,
        Partition::Balanced,
        objective,
        Method::DEFAULT,
        &SolveOptions {
            time_limit: None,
            ..SolveOptions::default()
        },
    )?;
    let fly = fly_grid(map);
    let tours: Vec<DrawnTour> = plan
        .uavs
        .iter()
        .map(|uav| {
            let mut stops = vec![uav.depot_m];
            stops.extend(uav.targets_m.iter().copied());
            stops.push(uav.depot_m);
            let mut line_m = vec![uav.depot_m];
            for leg in stops.windows(2) {
                line_m.extend(fly.plan(leg[0], leg[1]).unwrap_or_else(|| vec![leg[1]]));
            }
            DrawnTour {
                depot_m: uav.depot_m,
                line_m,
                targets_m: uav.targets_m.clone(),
            }
        })
        .collect();
    Ok(ckmfly_report::route_figure::mission(
        path,
        "Partition and ordered tours over the CKM (balanced K-means, default method, P0)",
        map,
        &tours,
    )?)
}
