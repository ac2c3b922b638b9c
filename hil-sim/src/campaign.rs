//! Monte-Carlo campaign over seeds, disturbance levels and UAVs.

use serde::{Deserialize, Serialize};

use crate::disturbance::Disturbances;
use crate::error::HilError;
use crate::map::RadioMap;
use crate::runner::run;
use crate::score::{RunConfig, RunScore};

/// What to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignConfig {
    /// Runs per level and UAV.
    pub runs: u32,
    /// First seed; run `k` uses `seed + k`.
    pub seed: u64,
    /// Disturbance levels (multiples of [`Disturbances::NOMINAL`]).
    pub levels: Vec<f64>,
    /// Template for every run (seed, uav and disturbances are overwritten).
    pub run: RunConfig,
}

/// One run's record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Level.
    pub level: f64,
    /// UAV.
    pub uav: usize,
    /// Seed.
    pub seed: u64,
    /// Scores.
    pub score: RunScore,
}

/// Aggregates of one level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LevelSummary {
    /// Level.
    pub level: f64,
    /// Runs (all UAVs).
    pub runs: usize,
    /// Fraction of runs completed.
    pub completion_rate: f64,
    /// Mean fraction of inspection targets captured.
    pub capture_rate: f64,
    /// Mean mission time of completed runs (s).
    pub mean_mission_time_s: f64,
    /// Mean path length (m).
    pub mean_path_length_m: f64,
    /// Mean of the per-run minimum true RSS (dBm).
    pub mean_min_rss_dbm: f64,
    /// Lowest true RSS of all runs (dBm).
    pub worst_min_rss_dbm: f64,
    /// Mean outage fraction.
    pub mean_outage_fraction: f64,
    /// Highest speed (m/s).
    pub max_speed_m_s: f64,
    /// Highest commanded acceleration (m/s²).
    pub max_command_accel_m_s2: f64,
    /// Commands above a_max, all runs.
    pub accel_violations: u32,
    /// Ticks above 1.1 ξ_max, all runs.
    pub speed_violation_ticks: u32,
    /// Geofence exits, all runs.
    pub geofence_exits: u32,
    /// No-fly entries, all runs.
    pub no_fly_entries: u32,
    /// Fraction of ticks in sensor hold.
    pub hold_fraction: f64,
}

/// Campaign output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignReport {
    /// What ran.
    pub config: CampaignConfig,
    /// Per level.
    pub levels: Vec<LevelSummary>,
    /// Every run.
    pub runs: Vec<RunRecord>,
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

fn summarise(level: f64, records: &[RunRecord]) -> LevelSummary {
    let scores: Vec<&RunScore> = records.iter().map(|r| &r.score).collect();
    let ticks: u32 = scores
        .iter()
        .map(|s| s.actor_ticks + s.fallback_ticks + s.hold_ticks)
        .sum();
    LevelSummary {
        level,
        runs: scores.len(),
        completion_rate: mean(scores.iter().map(|s| f64::from(u8::from(s.completed)))),
        capture_rate: mean(
            scores
                .iter()
                .map(|s| s.targets_captured as f64 / s.targets_planned.max(1) as f64),
        ),
        mean_mission_time_s: mean(
            scores
                .iter()
                .filter(|s| s.completed)
                .map(|s| s.mission_time_s),
        ),
        mean_path_length_m: mean(scores.iter().map(|s| s.path_length_m)),
        mean_min_rss_dbm: mean(scores.iter().map(|s| s.min_rss_dbm)),
        worst_min_rss_dbm: scores
            .iter()
            .map(|s| s.min_rss_dbm)
            .fold(f64::INFINITY, f64::min),
        mean_outage_fraction: mean(scores.iter().map(|s| s.outage_fraction)),
        max_speed_m_s: scores.iter().map(|s| s.max_speed_m_s).fold(0.0, f64::max),
        max_command_accel_m_s2: scores
            .iter()
            .map(|s| s.max_command_accel_m_s2)
            .fold(0.0, f64::max),
        accel_violations: scores.iter().map(|s| s.accel_violations).sum(),
        speed_violation_ticks: scores.iter().map(|s| s.speed_violation_ticks).sum(),
        geofence_exits: scores.iter().map(|s| s.geofence_exits).sum(),
        no_fly_entries: scores.iter().map(|s| s.no_fly_entries).sum(),
        hold_fraction: scores.iter().map(|s| s.hold_ticks).sum::<u32>() as f64
            / ticks.max(1) as f64,
    }
}

/// `f` over `jobs`, split across the machine's cores (runs are independent), in job order; the
/// first error in job order is returned. A run that panics panics the caller (a bug, not an
/// outcome).
pub fn parallel_map<T: Sync, R: Send, E: Send>(
    jobs: &[T],
    f: impl Fn(&T) -> Result<R, E> + Sync,
) -> Result<Vec<R>, E> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len().max(1));
    let chunk = jobs.len().div_ceil(threads).max(1);
    let f = &f;
    let results: Vec<Result<Vec<R>, E>> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .chunks(chunk)
            .map(|part| scope.spawn(move || part.iter().map(f).collect()))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    let mut out = Vec::with_capacity(jobs.len());
    for part in results {
        out.extend(part?);
    }
    Ok(out)
}

/// Runs the campaign over every UAV of the package.
pub fn run_campaign(
    package: &[u8],
    truth: &RadioMap,
    config: &CampaignConfig,
) -> Result<CampaignReport, HilError> {
    let uavs = ckmfly_firmware::signature::parse_unverified(package)
        .map_err(HilError::package("flight"))?
        .uav_count();
    let jobs: Vec<(f64, usize, u64)> = config
        .levels
        .iter()
        .flat_map(|&level| {
            (0..uavs).flat_map(move |uav| (0..config.runs as u64).map(move |k| (level, uav, k)))
        })
        .map(|(level, uav, k)| (level, uav, config.seed + k))
        .collect();
    let runs = parallel_map(&jobs, |&(level, uav, seed)| {
        let rc = RunConfig {
            uav,
            seed,
            disturbances: Disturbances::at_level(level),
            ..config.run
        };
        run(package, truth, &rc).map(|out| RunRecord {
            level,
            uav,
            seed,
            score: out.score,
        })
    })?;
    let levels = config
        .levels
        .iter()
        .map(|&level| {
            let at: Vec<RunRecord> = runs.iter().filter(|r| r.level == level).copied().collect();
            summarise(level, &at)
        })
        .collect();
    Ok(CampaignReport {
        config: config.clone(),
        levels,
        runs,
    })
}

/// Plain-text table of the level summaries.
pub fn table(report: &CampaignReport) -> String {
    let mut out = String::from(
        "level  runs  done%  capt%  time_s   path_m  minRSS_mean  minRSS_worst  outage%  vmax  amax  a_viol  v_viol  fence  nofly  hold%\n",
    );
    for l in &report.levels {
        out.push_str(&format!(
            "{:>5.2} {:>5} {:>6.1} {:>6.1} {:>7.1} {:>8.1} {:>12.1} {:>13.1} {:>8.2} {:>5.1} {:>5.2} {:>7} {:>7} {:>6} {:>6} {:>6.2}\n",
            l.level,
            l.runs,
            100.0 * l.completion_rate,
            100.0 * l.capture_rate,
            l.mean_mission_time_s,
            l.mean_path_length_m,
            l.mean_min_rss_dbm,
            l.worst_min_rss_dbm,
            100.0 * l.mean_outage_fraction,
            l.max_speed_m_s,
            l.max_command_accel_m_s2,
            l.accel_violations,
            l.speed_violation_ticks,
            l.geofence_exits,
            l.no_fly_entries,
            100.0 * l.hold_fraction,
        ));
    }
    out
}
