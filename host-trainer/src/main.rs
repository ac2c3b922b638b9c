//! `ckmfly`: the host trainer's command line.

use std::path::PathBuf;
use std::process::ExitCode;

use ckmfly_trainer::export::demo;
use ckmfly_trainer::export::files::write_atomic;
use ckmfly_trainer::radio::npy::save_rss_npy;
use clap::{Parser, Subcommand};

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
    /// Writes the demo mission (package, true map, bench package) for the HIL harness.
    ExportDemo {
        /// Output folder.
        #[arg(long, default_value = "hil-sim/assets")]
        out: PathBuf,
    },
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::ExportDemo { out } => {
            let d = demo::build()?;
            let package = d
                .package
                .to_bytes()
                .map_err(|e| anyhow::anyhow!("encoding package: {e:?}"))?;
            let bench = d
                .bench_package
                .to_bytes()
                .map_err(|e| anyhow::anyhow!("encoding bench package: {e:?}"))?;
            write_atomic(&out.join("demo.ckmf"), &package)?;
            write_atomic(&out.join("bench_actor.ckmf"), &bench)?;
            save_rss_npy(&out.join("demo_truth.npy"), &d.truth)?;
            let free = d.truth.rss_dbm.iter().filter(|v| v.is_finite()).count();
            println!(
                "demo: {} UAVs, {} waypoints, {free} free cells of {}; package {} B, bench package {} B → {}",
                d.routes.len(),
                d.routes.iter().map(|r| r.waypoints_m.len()).sum::<usize>(),
                d.truth.rss_dbm.len(),
                package.len(),
                bench.len(),
                out.display()
            );
        }
    }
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
