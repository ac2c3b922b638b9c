//! The SAC stage's errors: its model folder and training (shared with the other trainers), the
//! missions it trains on (routing, packaging, the firmware's parser), the replay buffer and the
//! reward file.

use std::path::PathBuf;

use ckmfly_nn::ModelError;
use ckmfly_nn::weights::WeightsError;
use ckmfly_package::quantise::QuantiseError;
use ckmfly_route::RouteError;
use ckmfly_types::file::FileError;

/// Why the actor could not be trained, loaded, exported or flown.
#[derive(Debug, thiserror::Error)]
pub enum SacError {
    /// The model folder, a checkpoint, a training setting or a resume.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A training mission could not be routed.
    #[error(transparent)]
    Route(#[from] RouteError),
    /// The actor could not be quantised.
    #[error(transparent)]
    Quantise(#[from] QuantiseError),
    /// The firmware refused a package (as the aircraft would).
    #[error("package rejected: {0}")]
    Package(ckmfly_firmware::PackageError),
    /// A package could not be encoded.
    #[error("encoding a package: {0}")]
    Encode(String),
    /// A city with no room for the missions asked.
    #[error("city {city}: {what}")]
    Scenario {
        /// The city's seed.
        city: u64,
        /// What could not be done.
        what: String,
    },
    /// The vectorised environment used against its contract.
    #[error("environment: {0}")]
    Env(String),
    /// A replay buffer file that does not read.
    #[error("replay buffer: {0}")]
    Buffer(String),
    /// A reward file with a weight that is not finite.
    #[error("{path}: {field} is not finite")]
    Reward {
        /// The reward file.
        path: PathBuf,
        /// The weight.
        field: &'static str,
    },
    /// The learning curve could not be drawn.
    #[error(transparent)]
    Draw(#[from] ckmfly_report::render::DrawError),
    /// A flight could not be set up in the HIL harness.
    #[error(transparent)]
    Hil(#[from] ckmfly_hil::HilError),
    /// The shipped actor folder is not where it is looked for.
    #[error(transparent)]
    NotShipped(#[from] ckmfly_radio::shipped::NotShipped),
}

impl From<WeightsError> for SacError {
    fn from(e: WeightsError) -> Self {
        SacError::Model(e.into())
    }
}

impl From<FileError> for SacError {
    fn from(e: FileError) -> Self {
        SacError::Model(e.into())
    }
}

impl SacError {
    /// A training setting that breaks `rule`.
    pub fn setting(
        name: &'static str,
        value: impl std::fmt::Display,
        rule: impl Into<String>,
    ) -> Self {
        SacError::Model(ModelError::setting(name, value, rule))
    }
}
