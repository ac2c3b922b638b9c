//! The CKM stage's errors: survey and flight logs, the accumulated state, fixtures and their
//! geometry, calibration files, settings, and a learned completion's backend (boxed: the
//! networks live in `ckmfly-unet`, behind `build::CompletionNetworks`).

use std::path::PathBuf;

use ckmfly_radio::npy::NpyError;
use ckmfly_types::file::FileError;

/// A learned backend's own error, carried through the [`crate::build::CompletionNetworks`]
/// trait without this crate knowing its type.
pub type BackendError = Box<dyn std::error::Error + Send + Sync>;

/// Why a CKM could not be built, completed, calibrated or bounded.
#[derive(Debug, thiserror::Error)]
pub enum CkmError {
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// A height raster or truth map that does not load.
    #[error(transparent)]
    Npy(#[from] NpyError),
    /// A survey log with a bad line.
    #[error("{path}: {problem}")]
    SurveyLog {
        /// The log.
        path: PathBuf,
        /// What is wrong, and where.
        problem: LogProblem,
    },
    /// An onboard RSS log the host's reader refused.
    #[error("flight log {path}: {why}")]
    FlightLog {
        /// The log.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// A log folded into the state before.
    #[error("{path} was already folded in (as {earlier}); remove it from the list")]
    AlreadyFolded {
        /// The log.
        path: PathBuf,
        /// The name it was folded in under.
        earlier: String,
    },
    /// A state file of another format version.
    #[error(
        "{path} is a CKM state file of version {}, this build reads version {expected}; rebuild it \
         from its logs",
        found.map_or("none (before versioning)".to_string(), |v| v.to_string())
    )]
    StateVersion {
        /// The state file.
        path: PathBuf,
        /// Its version.
        found: Option<u32>,
        /// The one this build reads.
        expected: u32,
    },
    /// Not a state file at all.
    #[error("{path} is not a CKM state file ({why})")]
    NotState {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        why: String,
    },
    /// A state, log or raster on another grid than the run's.
    #[error("{path} {found}, this run {expected}")]
    GridMismatch {
        /// The file.
        path: PathBuf,
        /// What it holds ("holds a 64×64 grid at (0, 0) mm").
        found: String,
        /// What the run asks for.
        expected: String,
    },
    /// A learned method asked of a caller that runs no networks.
    #[error("{method} is a learned method ({dir}), and this caller runs no networks")]
    NoNetworks {
        /// The method.
        method: String,
        /// Its model folder.
        dir: PathBuf,
    },
    /// A method that needs the city's geometry, without it.
    #[error("{method} needs the city's geometry: a surface-height raster and the base stations")]
    NeedsGeometry {
        /// The method.
        method: String,
    },
    /// The learned backend failed (loading, a grid it was not trained for, inference).
    #[error("the {method} model in {dir}: {source}")]
    Network {
        /// The method.
        method: String,
        /// Its model folder.
        dir: PathBuf,
        /// The backend's error.
        source: BackendError,
    },
    /// A learned backend's error while checking a grid or completing a map.
    #[error(transparent)]
    Backend(BackendError),
    /// A shipped model folder that is not where it is looked for.
    #[error(transparent)]
    NotShipped(#[from] ckmfly_radio::shipped::NotShipped),
    /// A ray-traced fixture's metadata or geometry that does not read.
    #[error("{path}: {what}")]
    Fixture {
        /// `meta.json` or the raster.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// Geometry that cannot drive the geometry model.
    #[error("{0}")]
    Geometry(&'static str),
    /// No calibration file for the method.
    #[error("{path} is missing: fit it with `ckmfly calibrate-bound --method {method}`")]
    NoCalibration {
        /// Where it should be.
        path: PathBuf,
        /// The method.
        method: String,
    },
    /// A calibration file for another method, other weights or another cell size.
    #[error("{path} was fitted for {what} {found}, not {expected}: {fix}")]
    CalibrationMismatch {
        /// The calibration file.
        path: PathBuf,
        /// "method", "weights (CRC-64)", "cells of (m)".
        what: &'static str,
        /// What it was fitted for.
        found: String,
        /// What this run has.
        expected: String,
        /// What to do.
        fix: String,
    },
    /// Too few calibration scores in a distance bin for the confidence asked.
    #[error(
        "the calibration has {count} scores in distance bin {bin}: too few for confidence \
         {confidence}"
    )]
    TooFewScores {
        /// The bin.
        bin: usize,
        /// Its scores.
        count: usize,
        /// The confidence asked.
        confidence: f64,
    },
    /// A setting out of range.
    #[error("{name} {value}: {rule}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// Its value, as given.
        value: String,
        /// The range it must lie in.
        rule: String,
    },
}

impl CkmError {
    /// A setting that breaks `rule`.
    pub fn setting(
        name: &'static str,
        value: impl std::fmt::Display,
        rule: impl Into<String>,
    ) -> Self {
        CkmError::Setting {
            name,
            value: value.to_string(),
            rule: rule.into(),
        }
    }
}

/// What is wrong with a survey log (CSV `time_s,receiver,x_m,y_m,rss_dbm`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LogProblem {
    /// The header line is not the log's.
    #[error("line 1: header must be `time_s,receiver,x_m,y_m,rss_dbm`, found `{0}`")]
    Header(String),
    /// A row that does not read.
    #[error("line {line}: {what}")]
    Row {
        /// 1-based line in the file.
        line: usize,
        /// What is wrong.
        what: String,
    },
    /// A value that is not finite.
    #[error("line {line}: {field} is not a finite number ({value})")]
    NotFinite {
        /// 1-based line.
        line: usize,
        /// The column.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// An RSS no receiver reports.
    #[error("line {line}: rss_dbm {rss_dbm} is outside the {lo}..={hi} dBm a receiver reports")]
    RssRange {
        /// 1-based line.
        line: usize,
        /// The value.
        rss_dbm: f64,
        /// The range's low end.
        lo: f64,
        /// Its high end.
        hi: f64,
    },
    /// A position outside the map.
    #[error("line {line}: position ({}, {}) m is outside the map area", at_m[0], at_m[1])]
    OffMap {
        /// 1-based line.
        line: usize,
        /// The position.
        at_m: [f64; 2],
    },
}
