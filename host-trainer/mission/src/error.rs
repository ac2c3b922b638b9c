//! The mission stage's errors: the mission file and its fields, the survey planner's refusals,
//! the operator's exports, and every earlier stage's error (the CKM, routing, packaging,
//! signing, the actor, the HIL) as its own variant, so a caller can match on where a plan
//! failed.

use std::path::PathBuf;

use ckmfly_ckm::CkmError;
use ckmfly_hil::HilError;
use ckmfly_package::quantise::QuantiseError;
use ckmfly_package::signing::SigningError;
use ckmfly_radio::files::FolderWriteError;
use ckmfly_radio::npy::NpyError;
use ckmfly_report::render::DrawError;
use ckmfly_route::RouteError;
use ckmfly_sac::SacError;
use ckmfly_types::file::FileError;

/// A field of a mission file (or of a command's settings) out of what the pipeline and the
/// aircraft accept.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}{}: {problem}", value.as_ref().map(|v| format!(" = {v}")).unwrap_or_default())]
pub struct FieldError {
    /// The field, as the file names it (`ckm.cell_m`, `starts_m[2]`, `[signing]`).
    pub field: String,
    /// Its value as given, when one value is at fault.
    pub value: Option<String>,
    /// What is wrong with it.
    pub problem: String,
}

impl FieldError {
    /// `field` refused for `problem`.
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> Self {
        FieldError {
            field: field.into(),
            value: None,
            problem: problem.into(),
        }
    }

    /// `field` = `value` refused for `problem`.
    pub fn with_value(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        problem: impl Into<String>,
    ) -> Self {
        FieldError {
            field: field.into(),
            value: Some(value.to_string()),
            problem: problem.into(),
        }
    }
}

/// Why a mission could not be planned, surveyed, exported or demonstrated.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// A folder of outputs could not be written (nothing was replaced).
    #[error(transparent)]
    Folder(#[from] FolderWriteError),
    /// A mission file that does not parse as TOML or JSON.
    #[error("{path}: {why}")]
    MissionSyntax {
        /// The mission file.
        path: PathBuf,
        /// What the parser said (with line and column).
        why: String,
    },
    /// A mission file with a field out of range.
    #[error("in mission file {path}: {source}")]
    MissionField {
        /// The mission file.
        path: PathBuf,
        /// The field.
        source: FieldError,
    },
    /// A confidence level out of range.
    #[error(transparent)]
    Confidence(#[from] ckmfly_types::ConfidenceError),
    /// A setting out of range (given on the command line or built in code).
    #[error(transparent)]
    Field(#[from] FieldError),
    /// The survey planner's refusal (a budget, a depot, a site no flight can reach).
    #[error(transparent)]
    Survey(#[from] crate::survey::SurveyError),
    /// An export the operator's tools or the flash layout refuse.
    #[error(transparent)]
    Export(#[from] ckmfly_operator::ExportError),
    /// The demo's own refusals (its settings, a city with no room) and invariants.
    #[error("demo: {0}")]
    Demo(String),
    /// Where in the mission an error arose (`ckm.method`, `UAV 1`, `targets of …`).
    #[error("{context}: {source}")]
    Within {
        /// The field, UAV or step.
        context: String,
        /// What went wrong there.
        source: Box<MissionError>,
    },
    /// The CKM stage.
    #[error(transparent)]
    Ckm(#[from] CkmError),
    /// A map file.
    #[error(transparent)]
    Npy(#[from] NpyError),
    /// Routing.
    #[error(transparent)]
    Route(#[from] RouteError),
    /// A tour with no statement of its worst link.
    #[error(transparent)]
    TourLink(#[from] ckmfly_fronts::promise::TourLinkError),
    /// Signing.
    #[error(transparent)]
    Signing(#[from] SigningError),
    /// Quantising an actor.
    #[error(transparent)]
    Quantise(#[from] QuantiseError),
    /// The SAC actor.
    #[error(transparent)]
    Sac(#[from] SacError),
    /// The HIL harness.
    #[error(transparent)]
    Hil(#[from] HilError),
    /// A figure.
    #[error(transparent)]
    Draw(#[from] DrawError),
    /// A shipped file that is not where it is looked for.
    #[error(transparent)]
    NotShipped(#[from] ckmfly_radio::shipped::NotShipped),
    /// A package the firmware refuses (as the aircraft would), or that cannot be encoded.
    #[error("{what}: {why}")]
    Package {
        /// Which package, or what was being done.
        what: String,
        /// Why.
        why: String,
    },
}

impl MissionError {
    /// The innermost error, past the fields and steps it arose in.
    pub fn root(&self) -> &MissionError {
        match self {
            MissionError::Within { source, .. } => source.root(),
            other => other,
        }
    }
}

/// Says where an error arose, keeping its variant: `.within("ckm.method")?`.
pub trait Within<T> {
    /// The error, said to have arisen in `context`.
    fn within(self, context: &str) -> Result<T, MissionError>;
    /// [`Within::within`] with a context made only on error.
    fn within_with(self, context: impl FnOnce() -> String) -> Result<T, MissionError>;
}

impl<T, E: Into<MissionError>> Within<T> for Result<T, E> {
    fn within(self, context: &str) -> Result<T, MissionError> {
        self.within_with(|| context.to_string())
    }

    fn within_with(self, context: impl FnOnce() -> String) -> Result<T, MissionError> {
        self.map_err(|e| MissionError::Within {
            context: context(),
            source: Box::new(e.into()),
        })
    }
}
