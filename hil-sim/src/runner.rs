//! One closed-loop run of the firmware controller.

use ckmfly_firmware::signature::parse_unverified as parse;

use crate::error::HilError;
use crate::flight::{ActorSource, Flight, FlightOptions};
use crate::map::RadioMap;
use crate::score::{RunConfig, RunScore};
use crate::trace::TraceTick;

/// A run's score and its recorded trace (sensor input and command output each tick).
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Scores.
    pub score: RunScore,
    /// Per-tick record.
    pub trace: Vec<TraceTick>,
}

/// Flies UAV `config.uav` of `package_bytes` over `truth` in closed loop with its onboard
/// actor (or the fallback when it carries none).
pub fn run(
    package_bytes: &[u8],
    truth: &RadioMap,
    config: &RunConfig,
) -> Result<RunOutput, HilError> {
    let package = parse(package_bytes).map_err(HilError::package("flight"))?;
    let mut flight = Flight::new(
        &package,
        truth,
        config,
        FlightOptions {
            actor: ActorSource::Onboard,
            record_trace: true,
        },
    )?;
    loop {
        let sensors = flight.sense();
        let command = flight.controller.step(&sensors);
        if flight.apply(sensors, command) {
            break;
        }
    }
    Ok(RunOutput {
        score: flight.score(),
        trace: flight.into_trace(),
    })
}

/// A run with the onboard RSS log on.
#[derive(Debug, Clone)]
pub struct LoggedRun {
    /// Scores.
    pub score: RunScore,
    /// True positions, one per control tick (m).
    pub trajectory_m: Vec<[f64; 2]>,
    /// The flight's RSS log file ([`ckmfly_shared::rsslog`]).
    pub rss_log: Vec<u8>,
}

/// [`run`] with the firmware's RSS ring filled from the true map plus `rss_noise_db` of
/// measurement noise; scores are identical to [`run`]'s on the same config.
pub fn run_logged(
    package_bytes: &[u8],
    truth: &RadioMap,
    config: &RunConfig,
    rss_noise_db: f64,
) -> Result<LoggedRun, HilError> {
    let package = parse(package_bytes).map_err(HilError::package("flight"))?;
    let mut flight = Flight::new(
        &package,
        truth,
        config,
        FlightOptions {
            actor: ActorSource::Onboard,
            record_trace: false,
        },
    )?;
    flight.log_rss(&package, rss_noise_db)?;
    let mut trajectory_m = Vec::new();
    loop {
        let p = flight.plant().position_m;
        trajectory_m.push([p.x, p.y]);
        let sensors = flight.sense();
        let command = flight.controller.step(&sensors);
        if flight.apply(sensors, command) {
            break;
        }
    }
    let rss_log = flight
        .rss_log_bytes()
        .unwrap_or_else(|| Err(HilError::RssLog("logging was not on".into())))?;
    Ok(LoggedRun {
        score: flight.score(),
        trajectory_m,
        rss_log,
    })
}
