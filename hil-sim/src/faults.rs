//! Fault campaign: many runs, each with its own random draw of every fault at once (wind to
//! 8 m/s with gusts, GNSS noise to 2 m σ, bias and multipath, dropouts to 2 s, fix and
//! actuator latency, CKM bias to ±6 dB), plus drills that push each failsafe of the
//! controller past its threshold so every one is exercised.

use ckmfly_firmware::Failsafe;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::campaign::parallel_map;
use crate::disturbance::Disturbances;
use crate::error::HilError;
use crate::map::RadioMap;
use crate::plant::PlantParams;
use crate::runner::run;
use crate::score::{FailsafeCounts, RunConfig, RunScore};

/// Ranges the faults of each run are drawn from (uniform unless said).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultRanges {
    /// Mean wind speed (m/s), random direction.
    pub wind_max_m_s: f64,
    /// Turbulence σ (m/s).
    pub turbulence_max_m_s: f64,
    /// Peak of discrete gusts (m/s).
    pub gust_peak_max_m_s: f64,
    /// GNSS white noise σ per axis (m).
    pub gnss_sigma_max_m: f64,
    /// GNSS bias σ per axis (m).
    pub gnss_bias_max_m: f64,
    /// Multipath jump size near buildings (m), drawn in [jump/4, jump].
    pub multipath_jump_max_m: f64,
    /// Longest dropout (s).
    pub dropout_max_s: f64,
    /// Actuator latency (ticks), inclusive range.
    pub latency_ticks: (u32, u32),
    /// Fix latency (ticks), inclusive range.
    pub fix_latency_ticks: (u32, u32),
    /// |CKM bias| (dB).
    pub ckm_bias_max_db: f64,
}

impl Default for FaultRanges {
    fn default() -> Self {
        FaultRanges {
            wind_max_m_s: 8.0,
            turbulence_max_m_s: 1.5,
            gust_peak_max_m_s: 3.0,
            gnss_sigma_max_m: 2.0,
            gnss_bias_max_m: 1.0,
            multipath_jump_max_m: 40.0,
            dropout_max_s: 2.0,
            latency_ticks: (2, 4),
            fix_latency_ticks: (0, 2),
            ckm_bias_max_db: 6.0,
        }
    }
}

impl FaultRanges {
    /// One run's faults: each range drawn uniformly, plus fixed rates — dropout starts up to
    /// 0.4 % per tick (mean 10 ticks, capped at `dropout_max_s`), multipath episodes starting
    /// with 1 % per tick near buildings (mean 4 ticks), one gust per 20 s (3 s long), velocity
    /// noise a tenth of the position noise, bias correlation time 60 s.
    pub fn draw(&self, period_s: f64, rng: &mut ChaCha8Rng) -> Disturbances {
        let angle = rng.random_range(0.0..std::f64::consts::TAU);
        let wind = rng.random_range(0.0..=self.wind_max_m_s);
        let sigma = rng.random_range(0.1..=self.gnss_sigma_max_m.max(0.1));
        let between =
            |rng: &mut ChaCha8Rng, (lo, hi): (u32, u32)| rng.random_range(lo..=hi.max(lo));
        Disturbances {
            wind_mean_m_s: [wind * angle.cos(), wind * angle.sin()],
            turbulence_sigma_m_s: rng.random_range(0.0..=self.turbulence_max_m_s),
            turbulence_tau_s: 2.0,
            gnss_position_sigma_m: sigma,
            gnss_velocity_sigma_m_s: 0.1 * sigma,
            dropout_start_per_tick: rng.random_range(0.0..=0.004),
            dropout_mean_ticks: 10.0,
            latency_ticks: between(rng, self.latency_ticks),
            gnss_bias_sigma_m: rng.random_range(0.0..=self.gnss_bias_max_m),
            gnss_bias_tau_s: 60.0,
            multipath_start_per_tick: 0.01,
            multipath_jump_m: rng
                .random_range(self.multipath_jump_max_m / 4.0..=self.multipath_jump_max_m),
            multipath_mean_ticks: 4.0,
            fix_latency_ticks: between(rng, self.fix_latency_ticks),
            gust_peak_m_s: rng.random_range(0.0..=self.gust_peak_max_m_s),
            gust_rate_per_s: 0.05,
            gust_length_s: 3.0,
            dropout_max_ticks: (self.dropout_max_s / period_s).round() as u32,
            ckm_bias_db: rng.random_range(-self.ckm_bias_max_db..=self.ckm_bias_max_db),
            forced_dropout_start_s: 0.0,
            forced_dropout_length_s: 0.0,
        }
    }
}

fn parse_package(package: &[u8]) -> Result<ckmfly_firmware::FlightPackage<'_>, HilError> {
    ckmfly_firmware::signature::parse_unverified(package).map_err(HilError::package("flight"))
}

/// Encodes an edited payload (CRCs recomputed) and checks the firmware still accepts it.
fn reencode(
    payload: &ckmfly_shared::schema::Payload<'_>,
    capacity: usize,
    what: &str,
) -> Result<Vec<u8>, HilError> {
    let mut slot = vec![0u8; capacity + 64];
    let len = ckmfly_shared::encode::encode(payload, &mut slot).map_err(|e| HilError::Encode {
        what: what.to_string(),
        why: e.to_string(),
    })?;
    slot.truncate(len);
    ckmfly_firmware::parse(&slot).map_err(HilError::package(what))?;
    Ok(slot)
}

/// The package with its CKM reading `bias_db` high (re-encoded, CRCs recomputed), as a CKM
/// that is systematically off would be. The bias is clamped to the format's dBm bounds.
pub fn with_ckm_bias(package: &[u8], bias_db: f64) -> Result<Vec<u8>, HilError> {
    let parsed = parse_package(package)?;
    let mut payload = parsed.payload().clone();
    let bias_cdb = (bias_db * 100.0).round() as i64;
    let (lo, hi) = ckmfly_firmware::bounds::DBM_CDB;
    let top = (ckmfly_shared::schema::NO_FLY_CODE as i64 - 1) * payload.ckm.dbm_step_cdb as i64;
    payload.ckm.dbm_offset_cdb =
        (payload.ckm.dbm_offset_cdb as i64 + bias_cdb).clamp(lo as i64, hi as i64 - top) as i32;
    reencode(&payload, package.len(), "biased")
}

/// Wind of the wind drill (m/s): the plant's drag (0.12 /s) then takes 2.8 of the 3 m/s² the
/// aircraft has, so it holds its position but crawls upwind at 2 m/s, and the guard's stops
/// would need more than it has left: the wind failsafe must send it home.
const DRILL_WIND_M_S: f64 = 23.0;

/// One fault run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultRun {
    /// UAV.
    pub uav: usize,
    /// Seed.
    pub seed: u64,
    /// The faults drawn.
    pub faults: Disturbances,
    /// Scores.
    pub score: RunScore,
}

/// What a drill pushes past its threshold, and what came of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrillResult {
    /// Name.
    pub name: String,
    /// The failsafe it must raise.
    pub expects: String,
    /// Whether that failsafe acted.
    pub raised: bool,
    /// True for drills beyond the vehicle's envelope (the wind drill): the aircraft cannot
    /// fly the mission there, but its failsafe must still act.
    pub beyond_envelope: bool,
    /// Outcome: "completed", "landed away", "home, incomplete", "timed out".
    pub outcome: String,
    /// Scores.
    pub score: RunScore,
}

/// Aggregates over the random fault runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultSummary {
    /// Runs (all UAVs).
    pub runs: usize,
    /// Completed runs (every waypoint, back at the depot, stopped).
    pub completed: usize,
    /// Completion rate and its 95 % Wilson interval.
    pub completion_rate: f64,
    /// Lower end of the interval.
    pub completion_ci95_lo: f64,
    /// Upper end of the interval.
    pub completion_ci95_hi: f64,
    /// Mean fraction of inspection targets captured.
    pub capture_rate: f64,
    /// Geofence exits, all runs.
    pub geofence_exits: u32,
    /// No-fly entries, all runs.
    pub no_fly_entries: u32,
    /// Commands above a_max, all runs.
    pub accel_violations: u32,
    /// Runs that ended in a failsafe landing.
    pub landed_away: usize,
    /// Mean of the per-run minimum true RSS (dBm).
    pub mean_min_rss_dbm: f64,
    /// Ticks each failsafe acted, all runs.
    pub failsafes: FailsafeCounts,
}

/// Fault campaign output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    /// Ranges the faults were drawn from.
    pub ranges: FaultRanges,
    /// First seed.
    pub seed: u64,
    /// Aggregates.
    pub summary: FaultSummary,
    /// Drills, one per failsafe.
    pub drills: Vec<DrillResult>,
    /// Every random run.
    pub runs: Vec<FaultRun>,
}

/// Wilson score interval for `k` successes of `n` at 95 %.
pub fn wilson95(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, 1.959_964);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / (1.0 + z * z / n);
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

fn outcome(score: &RunScore, max_time_s: f64) -> &'static str {
    if score.completed {
        "completed"
    } else if score.landed_away {
        "landed away"
    } else if score.mission_time_s < max_time_s {
        "home, incomplete"
    } else {
        "timed out"
    }
}

/// The package with waypoint `index` of UAV 0 walled in: its eight neighbour cells marked
/// no-fly in the CKM, so the guard keeps the aircraft from ever capturing it.
pub fn with_walled_waypoint(package: &[u8], index: usize) -> Result<Vec<u8>, HilError> {
    let parsed = parse_package(package)?;
    let payload = parsed.payload();
    let plan = parsed.plan(0).ok_or(HilError::NoUav(0))?;
    let point = plan
        .waypoint_mm(index)
        .ok_or(HilError::NoWaypoint { uav: 0, index })?;
    let ckm = payload.ckm;
    let g = ckm.grid;
    let (row, col) = (g.row_of(point[1]) as i64, g.col_of(point[0]) as i64);
    let mut cells = ckm.cells.to_vec();
    for (dr, dc) in [
        (-1, -1),
        (-1, 0),
        (-1, 1),
        (0, -1),
        (0, 1),
        (1, -1),
        (1, 0),
        (1, 1),
    ] {
        let (r, c) = (row + dr, col + dc);
        if !(0..g.rows as i64).contains(&r) || !(0..g.cols as i64).contains(&c) {
            continue;
        }
        let at = ckm.cell_offset(r as usize, c as usize);
        if let Some(code) = at.and_then(|at| cells.get_mut(at)) {
            *code = ckmfly_shared::schema::NO_FLY_CODE;
        }
    }
    // A new payload borrowing the edited cells (covariant: it lives as long as `cells`).
    let mut walled: ckmfly_shared::schema::Payload<'_> = payload.clone();
    walled.ckm.cells = &cells;
    reencode(&walled, package.len(), "walled")
}

/// A drill: package, name, failsafe it must raise, faults, plant.
type Drill<'p> = (&'p [u8], &'static str, Failsafe, Disturbances, PlantParams);

/// The drills: each pushes one failsafe past its threshold on UAV 0 of the package.
fn drills(package: &[u8], truth: &RadioMap, run: &RunConfig) -> Result<Vec<DrillResult>, HilError> {
    let parsed = parse_package(package)?;
    let plan = parsed.plan(0).ok_or(HilError::NoUav(0))?;
    let (out, norm) = outward(plan);
    let wind = |sign: f64| {
        [
            sign * DRILL_WIND_M_S * out[0] / norm,
            sign * DRILL_WIND_M_S * out[1] / norm,
        ]
    };
    let calm = Disturbances::NONE;
    let targets: Vec<usize> = (0..plan.waypoint_count())
        .filter(|&i| plan.waypoint_kind(i) == Some(ckmfly_shared::schema::WaypointKind::Target))
        .collect();
    let middle_target = targets.get(targets.len() / 2).copied().unwrap_or(0);
    let walled = with_walled_waypoint(package, middle_target)?;
    let plant = run.plant;
    let cases: Vec<Drill> = vec![
        (
            package,
            "multipath jumps near every building",
            Failsafe::GnssRejected,
            Disturbances {
                multipath_start_per_tick: 0.05,
                multipath_jump_m: 40.0,
                multipath_mean_ticks: 4.0,
                ..calm
            },
            plant,
        ),
        (
            package,
            "GNSS lost for 8 s at t = 30 s",
            Failsafe::HoldReturn,
            Disturbances {
                forced_dropout_start_s: 30.0,
                forced_dropout_length_s: 8.0,
                ..calm
            },
            plant,
        ),
        (
            package,
            "GNSS lost for good at t = 30 s",
            Failsafe::HoldLand,
            Disturbances {
                forced_dropout_start_s: 30.0,
                forced_dropout_length_s: 1e6,
                ..calm
            },
            plant,
        ),
        (
            package,
            "battery at 12 % on take-off",
            Failsafe::LowBatteryReturn,
            calm,
            PlantParams {
                battery_initial_fraction: 0.12,
                ..plant
            },
        ),
        (
            package,
            "battery at 1.5 % on take-off",
            Failsafe::LowBatteryLand,
            calm,
            PlantParams {
                battery_initial_fraction: 0.015,
                ..plant
            },
        ),
        (
            &walled,
            "middle target walled in by no-fly cells",
            Failsafe::WaypointSkipped,
            calm,
            plant,
        ),
        (
            package,
            "23 m/s wind against the way home (beyond envelope)",
            Failsafe::WindReturn,
            Disturbances {
                wind_mean_m_s: wind(1.0),
                ..calm
            },
            plant,
        ),
    ];
    parallel_map(&cases, |drill| fly_drill(drill, truth, run))
}

/// One drill on UAV 0: whether it raised the failsafe it must.
fn fly_drill(
    &(package, name, flag, disturbances, plant): &Drill<'_>,
    truth: &RadioMap,
    run: &RunConfig,
) -> Result<DrillResult, HilError> {
    let config = RunConfig {
        uav: 0,
        seed: 1,
        disturbances,
        plant,
        ..*run
    };
    let score = crate::runner::run(package, truth, &config)?.score;
    Ok(DrillResult {
        name: name.to_string(),
        expects: flag.name().to_string(),
        raised: score.failsafes.ticks_of(flag) > 0,
        beyond_envelope: disturbances.wind_mean_m_s != [0.0, 0.0],
        outcome: outcome(&score, run.max_time_s).into(),
        score,
    })
}

/// The vector from UAV `plan`'s depot to its waypoints' centroid (mm) and its length (at least
/// 1): the drills' wind blows along it (or against it).
fn outward(plan: &ckmfly_shared::schema::UavPlan<'_>) -> ([f64; 2], f64) {
    let n = plan.waypoint_count().max(1) as f64;
    let centroid = (0..plan.waypoint_count())
        .filter_map(|i| plan.waypoint_mm(i))
        .fold([0.0, 0.0], |acc, w| {
            [acc[0] + w[0] as f64 / n, acc[1] + w[1] as f64 / n]
        });
    let out: [f64; 2] = [
        centroid[0] - plan.depot_mm[0] as f64,
        centroid[1] - plan.depot_mm[1] as f64,
    ];
    let norm = out[0].hypot(out[1]).max(1.0);
    (out, norm)
}

/// Runs `runs` random fault draws on every UAV of the package (seed `seed + k` for run k),
/// then the drills.
pub fn run_faults(
    package: &[u8],
    truth: &RadioMap,
    runs: u32,
    seed: u64,
    ranges: &FaultRanges,
    template: &RunConfig,
) -> Result<FaultReport, HilError> {
    let parsed = parse_package(package)?;
    let uavs = parsed.uav_count();
    let period_s = parsed
        .plan(0)
        .map_or(0.05, |p| p.control_period_us as f64 * 1e-6);
    let jobs: Vec<(usize, u64)> = (0..runs as u64)
        .flat_map(|k| (0..uavs).map(move |uav| (uav, seed + k)))
        .collect();
    let records = parallel_map(&jobs, |&(uav, seed)| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xFA17_5EED);
        let faults = ranges.draw(period_s, &mut rng);
        let biased = with_ckm_bias(package, faults.ckm_bias_db)?;
        let config = RunConfig {
            uav,
            seed,
            disturbances: faults,
            ..*template
        };
        let score = run(&biased, truth, &config)?.score;
        Ok::<_, HilError>(FaultRun {
            uav,
            seed,
            faults,
            score,
        })
    })?;
    let completed = records.iter().filter(|r| r.score.completed).count();
    let (lo, hi) = wilson95(completed, records.len());
    let mut failsafes = FailsafeCounts::default();
    for r in &records {
        failsafes.add(&r.score.failsafes);
    }
    let n = records.len().max(1) as f64;
    let summary = FaultSummary {
        runs: records.len(),
        completed,
        completion_rate: completed as f64 / n,
        completion_ci95_lo: lo,
        completion_ci95_hi: hi,
        capture_rate: records
            .iter()
            .map(|r| r.score.targets_captured as f64 / r.score.targets_planned.max(1) as f64)
            .sum::<f64>()
            / n,
        geofence_exits: records.iter().map(|r| r.score.geofence_exits).sum(),
        no_fly_entries: records.iter().map(|r| r.score.no_fly_entries).sum(),
        accel_violations: records.iter().map(|r| r.score.accel_violations).sum(),
        landed_away: records.iter().filter(|r| r.score.landed_away).count(),
        mean_min_rss_dbm: records.iter().map(|r| r.score.min_rss_dbm).sum::<f64>() / n,
        failsafes,
    };
    Ok(FaultReport {
        ranges: *ranges,
        seed,
        summary,
        drills: drills(package, truth, template)?,
        runs: records,
    })
}

/// Plain-text summary and drill table.
pub fn table(report: &FaultReport) -> String {
    let s = &report.summary;
    let mut out = format!(
        "fault runs {}: completed {} ({:.1} %, 95 % CI {:.1}–{:.1} %), captured {:.1} %, \
         fence exits {}, no-fly entries {}, a_max violations {}, landed away {}, mean min RSS {:.1} dBm\n",
        s.runs,
        s.completed,
        100.0 * s.completion_rate,
        100.0 * s.completion_ci95_lo,
        100.0 * s.completion_ci95_hi,
        100.0 * s.capture_rate,
        s.geofence_exits,
        s.no_fly_entries,
        s.accel_violations,
        s.landed_away,
        s.mean_min_rss_dbm,
    );
    out.push_str("failsafe ticks in the random runs:");
    for (name, count) in s.failsafes.named() {
        out.push_str(&format!(" {name}={count}"));
    }
    let width = report
        .drills
        .iter()
        .map(|d| d.name.chars().count())
        .max()
        .unwrap_or(0)
        .max("drill".len());
    out.push_str(&format!(
        "\n{:<width$} {:<20} {:<7} {:<17} capt  fence  nofly\n",
        "drill", "expects", "raised", "outcome"
    ));
    for d in &report.drills {
        out.push_str(&format!(
            "{:<width$} {:<20} {:<7} {:<17} {:>2}/{:<2} {:>5} {:>6}\n",
            d.name,
            d.expects,
            if d.raised { "yes" } else { "NO" },
            d.outcome,
            d.score.targets_captured,
            d.score.targets_planned,
            d.score.geofence_exits,
            d.score.no_fly_entries,
        ));
    }
    out
}

/// One row per package: completion with its interval, safety events over all runs, and the
/// drills that did not raise their failsafe.
pub fn rows(reports: &[(String, FaultReport)]) -> String {
    let width = reports
        .iter()
        .map(|(n, _)| n.len())
        .max()
        .unwrap_or(7)
        .max(7);
    let mut out = format!(
        "{:<width$}  {:>5}  {:>17}  {:>6}  {:>5}  {:>5}  {:>6}  {:>6}  drills missed\n",
        "package", "runs", "completed (95 %)", "no-fly", "fence", "a_max", "landed", "wind"
    );
    for (name, report) in reports {
        let s = &report.summary;
        let missed: Vec<&str> = report
            .drills
            .iter()
            .filter(|d| !d.raised)
            .map(|d| d.expects.as_str())
            .collect();
        out.push_str(&format!(
            "{name:<width$}  {:>5}  {:>5.1} ({:>4.1}–{:>5.1})  {:>6}  {:>5}  {:>5}  {:>6}  {:>6}  {}\n",
            s.runs,
            100.0 * s.completion_rate,
            100.0 * s.completion_ci95_lo,
            100.0 * s.completion_ci95_hi,
            s.no_fly_entries,
            s.geofence_exits,
            s.accel_violations,
            s.landed_away,
            s.failsafes.ticks_of(Failsafe::WindReturn),
            if missed.is_empty() {
                "none".to_string()
            } else {
                missed.join(", ")
            },
        ));
    }
    let total =
        |f: fn(&FaultSummary) -> u64| reports.iter().map(|(_, r)| f(&r.summary)).sum::<u64>();
    out.push_str(&format!(
        "all {} packages: {} runs, {} no-fly entries, {} fence exits, {} a_max violations\n",
        reports.len(),
        total(|s| s.runs as u64),
        total(|s| s.no_fly_entries as u64),
        total(|s| s.geofence_exits as u64),
        total(|s| s.accel_violations as u64),
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_known_values() {
        // 95 of 100: (0.888, 0.978) to three places.
        let (lo, hi) = wilson95(95, 100);
        assert!(
            (lo - 0.8883).abs() < 1e-3 && (hi - 0.9785).abs() < 1e-3,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson95(1000, 1000);
        assert!(lo > 0.996 && hi == 1.0);
    }

    #[test]
    fn ckm_bias_shifts_every_cell_by_the_bias() {
        let package = crate::demo::DEMO_PACKAGE;
        let biased = with_ckm_bias(package, 4.0).unwrap();
        let (a, b) = (
            ckmfly_firmware::parse(package).unwrap(),
            ckmfly_firmware::parse(&biased).unwrap(),
        );
        use ckmfly_firmware::ckm::Cell;
        let (ma, mb) = (a.ckm(), b.ckm());
        for (x, y) in [(100_000, 100_000), (250_000, 40_000), (400_000, 300_000)] {
            match (ma.cell_at(x, y), mb.cell_at(x, y)) {
                (Cell::RssCdb(ra), Cell::RssCdb(rb)) => assert_eq!(rb - ra, 400),
                (Cell::NoFly, Cell::NoFly) => {}
                other => panic!("{other:?}"),
            }
        }
    }
}
