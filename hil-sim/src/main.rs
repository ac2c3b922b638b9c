//! `ckmfly-hil`: Monte-Carlo campaigns, scenario recording and the QEMU target check.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use ckmfly_hil::campaign::{CampaignConfig, run_campaign, table};
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::faults::{self, FaultRanges, run_faults};
use ckmfly_hil::map::RadioMap;
use ckmfly_hil::runner::run;
use ckmfly_hil::score::RunConfig;
use ckmfly_hil::{demo, qemu, trace};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    version,
    about = "ckmfly HIL harness: fly the firmware controller in closed loop"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(clap::Args, Clone)]
struct Scenario {
    /// Flight package (default: the shipped demo mission).
    #[arg(long)]
    package: Option<PathBuf>,
    /// True RSS map, float32 .npy on the package grid (default: the demo city's).
    #[arg(long)]
    truth: Option<PathBuf>,
}

/// One run of one UAV.
#[derive(clap::Args, Clone, Copy)]
struct OneRun {
    /// Seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Disturbance level.
    #[arg(long, default_value_t = 1.0)]
    level: f64,
    /// UAV.
    #[arg(long, default_value_t = 0)]
    uav: usize,
}

impl OneRun {
    fn config(&self) -> RunConfig {
        RunConfig {
            uav: self.uav,
            seed: self.seed,
            disturbances: Disturbances::at_level(self.level),
            ..RunConfig::default()
        }
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Monte-Carlo campaign: prints a table, writes JSON.
    Campaign {
        #[command(flatten)]
        scenario: Scenario,
        /// Runs per level and UAV.
        #[arg(long, default_value_t = 10)]
        runs: u32,
        /// First seed (run k uses seed + k).
        #[arg(long, default_value_t = 1000)]
        seed: u64,
        /// Disturbance levels, multiples of the nominal profile.
        #[arg(long, value_delimiter = ',', default_value = "0,0.5,1,2")]
        levels: Vec<f64>,
        /// Outage threshold (dBm).
        #[arg(long, default_value_t = -100.0)]
        outage_dbm: f32,
        /// Time limit per run (s).
        #[arg(long, default_value_t = 900.0)]
        max_time_s: f64,
        /// JSON report path.
        #[arg(long, default_value = "out/campaign.json")]
        json: PathBuf,
    },
    /// Fault campaign: every fault drawn at once per run, then one drill per failsafe.
    Faults {
        /// Flight packages, each flown through the whole campaign (default: the shipped demo
        /// mission); with more than one, one summary row each.
        #[arg(long = "package")]
        packages: Vec<PathBuf>,
        /// True RSS map, float32 .npy on the packages' grid (default: the demo city's).
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Random fault runs per UAV.
        #[arg(long, default_value_t = 500)]
        runs: u32,
        /// First seed (run k uses seed + k).
        #[arg(long, default_value_t = 50_000)]
        seed: u64,
        /// Time limit per run (s).
        #[arg(long, default_value_t = 900.0)]
        max_time_s: f64,
        /// JSON report path.
        #[arg(long, default_value = "out/faults.json")]
        json: PathBuf,
    },
    /// Flies one mission of one UAV with the firmware's RSS log on, prints its score and
    /// writes the aircraft's flight RSS log (`.ckrl`), which `ckmfly build-ckm --log` and
    /// `ckmfly plan` fold into the next CKM.
    Fly {
        #[command(flatten)]
        scenario: Scenario,
        /// Flight RSS log to write.
        #[arg(long)]
        rss_log: PathBuf,
        #[command(flatten)]
        one: OneRun,
        /// RSS measurement noise of the aircraft's radio (dB).
        #[arg(long, default_value_t = 2.0)]
        rss_noise_db: f64,
    },
    /// Flies one run and writes the scenario the Cortex-M4 image replays.
    Record {
        #[command(flatten)]
        scenario: Scenario,
        /// Output folder (package.bin, inputs.bin, commands.bin).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        one: OneRun,
        /// Time limit (s): bounds the trace length.
        #[arg(long, default_value_t = 900.0)]
        max_time_s: f64,
    },
    /// Runs the Cortex-M4 image under QEMU and checks bit-exactness, sizes and instruction budgets.
    Qemu {
        /// Replay ELF image built from target-m4/.
        #[arg(long)]
        image: PathBuf,
        /// Minimal development flight ELF image (target-m4 with `--features
        /// size-probe,accept-unsigned`), for the flight loop's size budget.
        #[arg(long)]
        flight_image: PathBuf,
        /// Minimal release flight ELF image (`--features size-probe`: verifier included), for
        /// its size budget.
        #[arg(long)]
        signed_flight_image: Option<PathBuf>,
        /// Scenario folder the image embeds (from `record`).
        #[arg(long)]
        scenario: PathBuf,
        /// Package file flashed into the slot before the run (`ckmfly export`'s `package.hex`,
        /// or a raw `.bin`, loaded at the slot address); default: the scenario's package.bin.
        #[arg(long)]
        package_file: Option<PathBuf>,
        /// Budgets JSON.
        #[arg(long, default_value = "ci/budgets.json")]
        budgets: PathBuf,
        /// Seconds before QEMU is stopped.
        #[arg(long, default_value_t = 600)]
        timeout_s: u64,
    },
    /// Proves from a Cortex-M image's machine code that every path from its entry point to the
    /// panic machinery runs through an allowed function (the release flight image: the
    /// signature check). Fails otherwise, or if an allowed function reaches no panic (then the
    /// allowance is stale and should go).
    PanicSites {
        /// ELF image (target-m4 `--features size-probe`).
        #[arg(long)]
        image: PathBuf,
        /// Entry function.
        #[arg(long, default_value = "main")]
        entry: String,
        /// Prefix of an allowed function's demangled name; repeat for each.
        #[arg(long)]
        allow: Vec<String>,
    },
}

fn load_scenario(s: &Scenario) -> anyhow::Result<(Vec<u8>, RadioMap)> {
    let package = match &s.package {
        Some(path) => {
            std::fs::read(path).with_context(|| format!("reading package {}", path.display()))?
        }
        None => demo::DEMO_PACKAGE.to_vec(),
    };
    let grid = ckmfly_firmware::signature::parse_unverified(&package)
        .map_err(|e| anyhow::anyhow!("flight package rejected: {e}"))?
        .grid();
    let truth = match &s.truth {
        Some(path) => RadioMap::load_npy(path, grid)?,
        None => RadioMap::from_npy_bytes(demo::DEMO_TRUTH_NPY, grid).context("demo truth map")?,
    };
    Ok((package, truth))
}

fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // Write beside, then rename: a crash never leaves a half-written file in place.
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))
}

/// Prints a line to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn say(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{text}");
}

fn main_inner(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::Campaign {
            scenario,
            runs,
            seed,
            levels,
            outage_dbm,
            max_time_s,
            json,
        } => {
            if runs == 0 || levels.is_empty() || levels.iter().any(|l| !l.is_finite() || *l < 0.0) {
                bail!("--runs must be ≥ 1 and --levels finite and ≥ 0");
            }
            let (package, truth) = load_scenario(&scenario)?;
            let config = CampaignConfig {
                runs,
                seed,
                levels,
                run: RunConfig {
                    outage_threshold_dbm: outage_dbm,
                    max_time_s,
                    ..RunConfig::default()
                },
            };
            let report = run_campaign(&package, &truth, &config)?;
            write_file(&json, serde_json::to_string_pretty(&report)?.as_bytes())?;
            say(&format!("{}wrote {}", table(&report), json.display()));
        }
        Cmd::Faults {
            packages,
            truth,
            runs,
            seed,
            max_time_s,
            json,
        } => {
            if runs == 0 {
                bail!("--runs must be ≥ 1");
            }
            let template = RunConfig {
                max_time_s,
                ..RunConfig::default()
            };
            let ranges = FaultRanges::default();
            let scenarios: Vec<Scenario> = if packages.is_empty() {
                vec![Scenario {
                    package: None,
                    truth: truth.clone(),
                }]
            } else {
                packages
                    .iter()
                    .map(|p| Scenario {
                        package: Some(p.clone()),
                        truth: truth.clone(),
                    })
                    .collect()
            };
            let mut reports = Vec::new();
            for scenario in &scenarios {
                let name = scenario
                    .package
                    .as_ref()
                    .map_or("demo (fallback)".to_string(), |p| p.display().to_string());
                let (package, truth) = load_scenario(scenario)?;
                let report = run_faults(&package, &truth, runs, seed, &ranges, &template)
                    .with_context(|| format!("fault campaign of {name}"))?;
                if scenarios.len() == 1 {
                    say(&faults::table(&report));
                }
                reports.push((name, report));
            }
            if scenarios.len() == 1 {
                let (_, report) = &reports[0];
                write_file(&json, serde_json::to_string_pretty(report)?.as_bytes())?;
            } else {
                say(&faults::rows(&reports));
                write_file(&json, serde_json::to_string_pretty(&reports)?.as_bytes())?;
            }
            say(&format!("wrote {}", json.display()));
        }
        Cmd::Fly {
            scenario,
            rss_log,
            one,
            rss_noise_db,
        } => {
            anyhow::ensure!(
                rss_noise_db.is_finite() && rss_noise_db >= 0.0,
                "--rss-noise-db must be ≥ 0"
            );
            let (package, truth) = load_scenario(&scenario)?;
            let config = one.config();
            let uav = one.uav;
            let flown = ckmfly_hil::runner::run_logged(&package, &truth, &config, rss_noise_db)?;
            write_file(&rss_log, &flown.rss_log)?;
            let s = flown.score;
            say(&format!(
                "UAV {uav}: completed {}, targets {}/{}, {:.0} m in {:.1} s, min RSS {:.1} dBm; RSS log ({} B) → {}",
                s.completed,
                s.targets_captured,
                s.targets_planned,
                s.path_length_m,
                s.mission_time_s,
                s.min_rss_dbm,
                flown.rss_log.len(),
                rss_log.display()
            ));
        }
        Cmd::Record {
            scenario,
            out,
            one,
            max_time_s,
        } => {
            let (package, truth) = load_scenario(&scenario)?;
            let uav = one.uav;
            let config = RunConfig {
                max_time_s,
                ..one.config()
            };
            let output = run(&package, &truth, &config)?;
            write_file(&out.join("package.bin"), &package)?;
            write_file(&out.join("inputs.bin"), &trace::inputs_bytes(&output.trace))?;
            write_file(
                &out.join("commands.bin"),
                &trace::commands_bytes(&output.trace),
            )?;
            let uav_bytes = (uav as u32).to_le_bytes();
            write_file(&out.join("uav.bin"), &uav_bytes)?;
            say(&format!(
                "recorded {} ticks (completed: {}, actor ticks: {}) into {}",
                output.trace.len(),
                output.score.completed,
                output.score.actor_ticks,
                out.display()
            ));
        }
        Cmd::PanicSites {
            image,
            entry,
            allow,
        } => {
            let elf =
                std::fs::read(&image).with_context(|| format!("reading {}", image.display()))?;
            let allowed: Vec<&str> = allow.iter().map(String::as_str).collect();
            let report = ckmfly_hil::panic_sites::check(&elf, &entry, &allowed)?;
            println!(
                "{}: {} functions, {} reachable from {entry} outside the allowed ones; panic \
                 functions among them: {:?}; indirect branches in: {:?}; panic paths confined \
                 to: {:?}",
                image.display(),
                report.functions,
                report.reachable,
                report.panics_reachable,
                report.indirect_in,
                report.confined_in
            );
            anyhow::ensure!(
                report.passed(),
                "a panic path or an indirect branch outside the allowed functions"
            );
            anyhow::ensure!(
                report.confined_in.len() == allowed.len(),
                "an allowed function reaches no panic: drop it from --allow"
            );
        }
        Cmd::Qemu {
            image,
            flight_image,
            signed_flight_image,
            scenario,
            package_file,
            budgets,
            timeout_s,
        } => {
            let package = package_file.unwrap_or_else(|| scenario.join("package.bin"));
            let report = qemu::check(
                &image,
                &flight_image,
                signed_flight_image.as_deref(),
                &scenario,
                &package,
                &budgets,
                timeout_s,
            )?;
            say(&format!(
                "flashed {} into the package slot",
                package.display()
            ));
            say(&report.to_string());
            if !report.passed() {
                bail!("target check failed");
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match main_inner(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
