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
    /// Boots the Cortex-M4 images under QEMU (boot stage, then the replay flight image) and
    /// checks bit-exactness, sizes and instruction budgets.
    Qemu {
        /// Replay flight ELF image built from target-m4/ (`ckmfly-target-m4`).
        #[arg(long)]
        image: PathBuf,
        /// Minimal flight ELF image (target-m4 with `--features size-probe`), for the flight
        /// loop's size budget.
        #[arg(long)]
        flight_image: PathBuf,
        #[command(flatten)]
        aircraft: Aircraft,
        /// Scenario folder the image embeds (from `record`).
        #[arg(long)]
        scenario: PathBuf,
        /// Budgets JSON.
        #[arg(long, default_value = "ci/budgets.json")]
        budgets: PathBuf,
        /// Seconds before QEMU is stopped.
        #[arg(long, default_value_t = 600)]
        timeout_s: u64,
    },
    /// Boots the emulated aircraft once and prints what it says: the boot stage's decision
    /// (`CKMFLY boot=ok ...` or `CKMFLY error=NAME`) and the flight image's lines. Fails when
    /// the images do.
    Boot {
        /// Flight ELF image the boot stage starts.
        #[arg(long)]
        flight_image: PathBuf,
        #[command(flatten)]
        aircraft: Aircraft,
        /// Seconds before QEMU is stopped.
        #[arg(long, default_value_t = 120)]
        timeout_s: u64,
    },
    /// Power-cut trials of the security record's write under QEMU: per package (each numbered
    /// above the last) one round that cuts the power at each of --cuts flash byte operations
    /// and boots again on what the flash kept, which must be the record before or after the
    /// write, never neither.
    PowerCuts {
        /// Flight ELF image the release boot stage starts at the end of each round.
        #[arg(long)]
        flight_image: PathBuf,
        /// Boot stage built with `--features power-cut-trials`.
        #[arg(long)]
        trial_boot: PathBuf,
        #[command(flatten)]
        aircraft: Aircraft,
        /// One package per round (`--package-file` is unused).
        #[arg(long, required = true, num_args = 1..)]
        round: Vec<PathBuf>,
        /// Cut points: byte operations done before the power goes (erase 1..=288, program
        /// 289..=576, the last completing the write): a list, `every-N`, or `all`.
        #[arg(long, default_value = "all")]
        cuts: String,
        /// Seconds before one QEMU run is stopped.
        #[arg(long, default_value_t = 60)]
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
        /// Prefix of a function whose indirect branch starts another image (the boot stage's
        /// jump into the flight image); repeat for each.
        #[arg(long)]
        hand_off: Vec<String>,
    },
}

/// The emulated aircraft's boot stage, flash and receiver.
#[derive(clap::Args)]
struct Aircraft {
    /// Boot stage ELF image (`ckmfly-boot`), started from reset.
    #[arg(long)]
    boot: PathBuf,
    /// Package flashed into the slot (`ckmfly export`'s `package.hex`, or a raw `.bin` loaded at
    /// the slot address).
    #[arg(long)]
    package_file: Option<PathBuf>,
    /// Key-update record flashed into its slot (`ckmfly key-update`).
    #[arg(long)]
    key_update: Option<PathBuf>,
    /// File behind the security record's flash, kept across runs (one file is one aircraft);
    /// default: a blank aircraft that forgets.
    #[arg(long)]
    record_flash: Option<PathBuf>,
    /// GNSS time the receiver reports: Unix seconds, `now`, or `none` (no fix).
    #[arg(long, default_value = "now")]
    time: String,
}

impl Aircraft {
    fn gnss_time_s(&self) -> anyhow::Result<Option<u64>> {
        Ok(match self.time.as_str() {
            "none" => None,
            "now" => Some(
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)?
                    .as_secs(),
            ),
            text => Some(text.parse().map_err(|e| {
                anyhow::anyhow!("--time {text:?}: {e} (Unix seconds, now or none)")
            })?),
        })
    }

    fn machine<'a>(
        &'a self,
        flight: &'a Path,
        package: &'a Path,
    ) -> anyhow::Result<qemu::Machine<'a>> {
        Ok(qemu::Machine {
            boot: &self.boot,
            flight,
            package,
            key_update: self.key_update.as_deref(),
            record_flash: self.record_flash.as_deref(),
            gnss_time_s: self.gnss_time_s()?,
            power_cut_after: None,
        })
    }
}

/// Cut points: numbers of byte operations done before the power goes, 1 ..= one write's
/// (erase and program: 2 × the record's length; the last one leaves the write complete).
fn parse_cuts(text: &str) -> anyhow::Result<Vec<u32>> {
    let all = 2 * ckmfly_firmware::boot::RECORD_LEN as u32;
    let cuts: Vec<u32> = if text == "all" {
        (1..=all).collect()
    } else if let Some(step) = text.strip_prefix("every-") {
        let step: u32 = step
            .parse()
            .map_err(|e| anyhow::anyhow!("--cuts {text:?}: {e}"))?;
        anyhow::ensure!(step > 0, "--cuts {text:?}: the step must be at least 1");
        let mut cuts: Vec<u32> = (step..=all).step_by(step as usize).collect();
        // The edges where the write changes phase: erase → program, and the CRC's bytes.
        let half = all / 2;
        cuts.extend([
            1,
            half - 1,
            half,
            half + 1,
            all - 4,
            all - 3,
            all - 2,
            all - 1,
            all,
        ]);
        cuts.sort_unstable();
        cuts.dedup();
        cuts
    } else {
        text.split(',')
            .map(|c| {
                c.trim()
                    .parse()
                    .map_err(|e| anyhow::anyhow!("--cuts {c:?}: {e} (numbers, every-N or all)"))
            })
            .collect::<anyhow::Result<_>>()?
    };
    if let Some(bad) = cuts.iter().find(|&&c| c == 0 || c > all) {
        anyhow::bail!("--cuts: {bad} is not a byte operation of one record write (1..={all})");
    }
    Ok(cuts)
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

fn campaign(
    scenario: Scenario,
    runs: u32,
    seed: u64,
    levels: Vec<f64>,
    outage_dbm: f32,
    max_time_s: f64,
    json: PathBuf,
) -> anyhow::Result<()> {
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
    Ok(())
}

fn faults(
    packages: Vec<PathBuf>,
    truth: Option<PathBuf>,
    runs: u32,
    seed: u64,
    max_time_s: f64,
    json: PathBuf,
) -> anyhow::Result<()> {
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
    Ok(())
}

fn fly(scenario: Scenario, rss_log: PathBuf, one: OneRun, rss_noise_db: f64) -> anyhow::Result<()> {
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
    Ok(())
}

fn record(scenario: Scenario, out: PathBuf, one: OneRun, max_time_s: f64) -> anyhow::Result<()> {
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
    Ok(())
}

fn panic_sites(
    image: PathBuf,
    entry: String,
    allow: Vec<String>,
    hand_off: Vec<String>,
) -> anyhow::Result<()> {
    let elf = std::fs::read(&image).with_context(|| format!("reading {}", image.display()))?;
    let allowed: Vec<&str> = allow.iter().map(String::as_str).collect();
    let hand_offs: Vec<&str> = hand_off.iter().map(String::as_str).collect();
    let report = ckmfly_hil::panic_sites::check(&elf, &entry, &allowed, &hand_offs)?;
    println!(
        "{}: {} functions, {} reachable from {entry} outside the allowed ones; panic \
         functions among them: {:?}; indirect branches in: {:?}; panic paths confined \
         to: {:?}; hand-offs: {:?}",
        image.display(),
        report.functions,
        report.reachable,
        report.panics_reachable,
        report.indirect_in,
        report.confined_in,
        report.hand_offs
    );
    anyhow::ensure!(
        report.passed(),
        "a panic path or an indirect branch outside the allowed functions"
    );
    anyhow::ensure!(
        report.confined_in.len() == allowed.len(),
        "an allowed function reaches no panic: drop it from --allow"
    );
    anyhow::ensure!(
        report.hand_offs.len() == hand_offs.len(),
        "a hand-off function holds no indirect branch reachable from {entry}: drop it \
         from --hand-off"
    );
    Ok(())
}

fn qemu(
    image: PathBuf,
    flight_image: PathBuf,
    aircraft: Aircraft,
    scenario: PathBuf,
    budgets: PathBuf,
    timeout_s: u64,
) -> anyhow::Result<()> {
    let package = aircraft
        .package_file
        .clone()
        .unwrap_or_else(|| scenario.join("package.bin"));
    let machine = aircraft.machine(&image, &package)?;
    let report = qemu::check(&machine, &flight_image, &scenario, &budgets, timeout_s)?;
    say(&format!(
        "flashed {} into the package slot",
        package.display()
    ));
    say(&report.to_string());
    if !report.passed() {
        bail!("target check failed");
    }
    Ok(())
}

fn boot(flight_image: PathBuf, aircraft: Aircraft, timeout_s: u64) -> anyhow::Result<()> {
    let package = aircraft
        .package_file
        .clone()
        .context("--package-file: the package to flash")?;
    let machine = aircraft.machine(&flight_image, &package)?;
    let console = qemu::boot(&machine, std::time::Duration::from_secs(timeout_s))?;
    print!("{}", console.output);
    if !console.success {
        bail!(
            "the aircraft stays on the ground: error={}",
            console.error().unwrap_or_else(|| "unnamed".into())
        );
    }
    Ok(())
}

fn power_cuts(
    flight_image: PathBuf,
    trial_boot: PathBuf,
    aircraft: Aircraft,
    round: Vec<PathBuf>,
    cuts: String,
    timeout_s: u64,
) -> anyhow::Result<()> {
    let cuts = parse_cuts(&cuts)?;
    let first = round.first().context("--round: at least one package")?;
    let machine = aircraft.machine(&flight_image, first)?;
    let started = std::time::Instant::now();
    let trials = qemu::power_cut_trials(
        &machine,
        &trial_boot,
        &round,
        &cuts,
        std::time::Duration::from_secs(timeout_s),
    )?;
    let mut tally = std::collections::BTreeMap::<(usize, &str), usize>::new();
    for trial in &trials {
        *tally.entry((trial.round, trial.recovered)).or_default() += 1;
    }
    for ((round, recovered), n) in &tally {
        say(&format!("round {round}: {n} cuts recovered {recovered}"));
    }
    say(&format!(
        "{} power-cut trials in {:.0} s",
        trials.len(),
        started.elapsed().as_secs_f64()
    ));
    let bad: Vec<_> = trials
        .iter()
        .filter(|t| !matches!(t.recovered, "old" | "new"))
        .collect();
    if !bad.is_empty() {
        bail!(
            "{} cuts left the record in neither state: {bad:?}",
            bad.len()
        );
    }
    Ok(())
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
        } => campaign(scenario, runs, seed, levels, outage_dbm, max_time_s, json)?,
        Cmd::Faults {
            packages,
            truth,
            runs,
            seed,
            max_time_s,
            json,
        } => faults(packages, truth, runs, seed, max_time_s, json)?,
        Cmd::Fly {
            scenario,
            rss_log,
            one,
            rss_noise_db,
        } => fly(scenario, rss_log, one, rss_noise_db)?,
        Cmd::Record {
            scenario,
            out,
            one,
            max_time_s,
        } => record(scenario, out, one, max_time_s)?,
        Cmd::PanicSites {
            image,
            entry,
            allow,
            hand_off,
        } => panic_sites(image, entry, allow, hand_off)?,
        Cmd::Qemu {
            image,
            flight_image,
            aircraft,
            scenario,
            budgets,
            timeout_s,
        } => qemu(image, flight_image, aircraft, scenario, budgets, timeout_s)?,
        Cmd::Boot {
            flight_image,
            aircraft,
            timeout_s,
        } => boot(flight_image, aircraft, timeout_s)?,
        Cmd::PowerCuts {
            flight_image,
            trial_boot,
            aircraft,
            round,
            cuts,
            timeout_s,
        } => power_cuts(flight_image, trial_boot, aircraft, round, cuts, timeout_s)?,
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
