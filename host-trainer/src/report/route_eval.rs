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

use crate::ckm::evaluate::cases;
use crate::export::files::write_atomic;
use crate::radio::map::RadioMap;
use crate::route::exact;
use crate::route::gat::data::{draw_points, uniform_instance};
use crate::route::gat::inference::GatSolver;
use crate::route::graph::{MissionGraph, fly_grid};
use crate::route::objective::{Objective, TourCost};
use crate::route::plan::{Method, Partition, SolveOptions, route_mission, solve};
use crate::route::tsplib::read_tsp;

/// What `eval-route` evaluates and where it writes.
#[derive(Debug, Clone, clap::Args)]
pub struct RouteEvalSettings {
    /// GAT weights (GAT rows are skipped when missing).
    #[arg(long, default_value = "models/route-gat")]
    pub gat_model: PathBuf,
    /// Uniform instances per size.
    #[arg(long, default_value_t = 100)]
    pub instances: usize,
    /// Sizes (nodes, the depot one of them) solved exactly; at most 14.
    #[arg(long, value_delimiter = ',', default_value = "8,10,12")]
    pub exact_sizes: Vec<usize>,
    /// Larger sizes, measured against long ILS runs.
    #[arg(long, value_delimiter = ',', default_value = "20,25,50,100")]
    pub large_sizes: Vec<usize>,
    /// Kicks per node of the reference ILS on the large sizes.
    #[arg(long, default_value_t = 200)]
    pub reference_kicks_per_node: usize,
    /// Held-out procedural cities (seeds from 1,000,000) for the CKM objective.
    #[arg(long, default_value_t = 20)]
    pub ckm_maps: usize,
    /// Missions per map on the CKM objective.
    #[arg(long, default_value_t = 5)]
    pub missions_per_map: usize,
    /// Nodes (targets + depot) per CKM mission, solved exactly.
    #[arg(long, default_value_t = 11)]
    pub ckm_nodes: usize,
    /// λ of the communication-aware objectives (m/dB).
    #[arg(long, default_value_t = 10.0)]
    pub lambda: f64,
    /// Folder of ray-traced `.npy` maps (8 m cells).
    #[arg(long, default_value = "host-trainer/tests/fixtures/raytraced")]
    pub fixtures: PathBuf,
    /// Folder of TSPLIB `.tsp` files whose COMMENT gives the optimal length.
    #[arg(long, default_value = "host-trainer/tests/fixtures/tsplib")]
    pub tsplib: PathBuf,
    /// Report folder.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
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
        gat,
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
        .collect::<anyhow::Result<Vec<f64>>>()?;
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
        .collect::<anyhow::Result<Vec<f64>>>()?;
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
            MissionGraph::over_ckm_with(map, &fly, points[0], &points[1..])
        })
        .collect()
}

/// Runs the evaluation, prints the report and writes route_eval.{md,json} and route_figure.png.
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
    let gat = match GatSolver::load(&settings.gat_model) {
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
    let mut all_rows = Vec::new();

    // 1. Uniform instances, distance objective.
    report.push_str("## Distance objective, uniform random instances in the unit square\n\n");
    let mut rows = Vec::new();
    for &n in &settings.exact_sizes {
        let mut rng = ChaCha8Rng::seed_from_u64(0xE1 + n as u64);
        let instances: Vec<MissionGraph> = (0..settings.instances)
            .map(|_| uniform_instance(n, &mut rng))
            .collect();
        let (reference, ms) = exact_values(&instances, Objective::Distance)?;
        rows.extend(compare(
            &format!("N={n} (Held-Karp {ms:.1} ms)"),
            Objective::Distance,
            &instances,
            &reference,
            &solvers,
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
        let mut rng = ChaCha8Rng::seed_from_u64(0xE1 + n as u64);
        let instances: Vec<MissionGraph> = (0..settings.instances)
            .map(|_| uniform_instance(n, &mut rng))
            .collect();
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
            &solvers,
        )?);
        eprintln!("uniform N={n} done");
    }
    report.push('\n');
    report.push_str(&markdown(
        &rows,
        "the best of a long ILS run (a negative gap: the method beat it); N counts all nodes",
    ));
    all_rows.extend(rows);

    // 2. Communication-aware objectives over CKMs, exact optimum.
    report.push_str(&format!(
        "\n## Communication-aware objectives over CKMs, against the exact optimum ({} targets + depot)\n\n",
        settings.ckm_nodes - 1
    ));
    let maps = cases(
        settings.ckm_maps,
        settings
            .fixtures
            .exists()
            .then_some(settings.fixtures.as_path()),
    )?;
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
            rows.extend(compare(&set, objective, missions, &reference, &solvers)?);
        }
        eprintln!("CKM {} done", objective.label());
    }
    report.push_str(&ckm_markdown(&rows));
    report.push_str("\nGap % is relative to the optimal objective value (length − λ·link, m).\n");
    all_rows.extend(rows);

    // 3. TSPLIB.
    report.push_str("\n## TSPLIB instances against their published optima\n\n");
    report.push_str("| instance | optimum | method | length | gap % | ms |\n| --- | --- | --- | --- | --- | --- |\n");
    let mut tsplib_rows = Vec::new();
    if settings.tsplib.exists() {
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
                        gat: gat.as_ref(),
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
    }

    // 4. Partitions.
    report.push_str(
        "\n## Partition: plain, balanced (sizes ±1) and makespan-aware K-means (3 UAVs, 30 targets, P0 λ=10, ILS)\n\n",
    );
    let (partition_md, partition_json) = partitions(&maps, settings)?;
    report.push_str(&partition_md);

    // 5. Figure.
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
    maps: &[crate::ckm::evaluate::Case],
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
        for (k, case) in maps.iter().filter(|c| c.source == "procedural").enumerate() {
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
    use plotters::prelude::*;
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
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let (rows, cols) = (map.rows(), map.cols());
    let cell = map.grid.cell_x_mm() as f64 / 1000.0;
    let root = BitMapBackend::new(path, (800, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .margin(10)
        .build_cartesian_2d(0.0..cols as f64 * cell, 0.0..rows as f64 * cell)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let finite: Vec<f32> = map
        .rss_dbm
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let lo = finite.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = finite.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    chart
        .draw_series((0..rows * cols).map(|i| {
            let (r, c) = ((i / cols) as f64, (i % cols) as f64);
            let v = map.rss_dbm[i];
            let colour = if v.is_finite() {
                let t = ((v - lo) / (hi - lo).max(1e-6)) as f64;
                let g = (60.0 + 180.0 * t) as u8;
                RGBColor(g, g, g)
            } else {
                RGBColor(30, 30, 30)
            };
            Rectangle::new(
                [(c * cell, r * cell), ((c + 1.0) * cell, (r + 1.0) * cell)],
                colour.filled(),
            )
        }))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let colours = [
        RGBColor(230, 60, 40),
        RGBColor(40, 120, 230),
        RGBColor(40, 180, 70),
    ];
    let fly = fly_grid(map);
    for (uav, colour) in plan.uavs.iter().zip(colours.iter().cycle()) {
        let mut stops = vec![uav.depot_m];
        stops.extend(uav.targets_m.iter().copied());
        stops.push(uav.depot_m);
        let mut line = vec![(uav.depot_m[0], uav.depot_m[1])];
        for leg in stops.windows(2) {
            for p in fly.plan(leg[0], leg[1]).unwrap_or_else(|| vec![leg[1]]) {
                line.push((p[0], p[1]));
            }
        }
        chart
            .draw_series(LineSeries::new(line, colour.stroke_width(3)))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        chart
            .draw_series(
                uav.targets_m
                    .iter()
                    .map(|p| Circle::new((p[0], p[1]), 6, colour.filled())),
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let d = uav.depot_m;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(d[0] - 8.0, d[1] - 8.0), (d[0] + 8.0, d[1] + 8.0)],
                colour.filled(),
            )))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_evaluation_writes_its_report() {
        let out = std::env::temp_dir().join(format!("ckmfly-route-eval-{}", std::process::id()));
        let settings = RouteEvalSettings {
            gat_model: out.join("no-model"),
            instances: 4,
            exact_sizes: vec![8],
            large_sizes: vec![20],
            reference_kicks_per_node: 20,
            ckm_maps: 1,
            missions_per_map: 2,
            ckm_nodes: 8,
            lambda: 10.0,
            fixtures: out.join("no-fixtures"),
            tsplib: out.join("no-tsplib"),
            out: out.clone(),
        };
        run(&settings).unwrap();
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("route_eval.json")).unwrap()).unwrap();
        let rows = json["methods"].as_array().unwrap();
        // 4 methods without a GAT × (1 exact + 1 large + 3 CKM objectives) sets.
        assert_eq!(rows.len(), 4 * 5);
        for row in rows {
            // Nothing beats the exact optimum.
            if row["set"].as_str().unwrap().contains("Held-Karp")
                || row["set"].as_str().unwrap().contains("exact")
            {
                assert!(row["mean_gap_pct"].as_f64().unwrap() >= -1e-9, "{row}");
            }
        }
        assert!(out.join("route_figure.png").exists());
        let _ = std::fs::remove_dir_all(&out);
    }
}
