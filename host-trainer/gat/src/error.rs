//! The GAT's errors: its model folder and training (shared with the other trainers) and the
//! routing instances it trains on.

use ckmfly_nn::ModelError;
use ckmfly_nn::weights::WeightsError;
use ckmfly_route::RouteError;
use ckmfly_types::file::FileError;

/// Why the GAT could not be loaded or trained.
#[derive(Debug, thiserror::Error)]
pub enum GatError {
    /// The model folder, its weights or a training setting.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The training or validation instances could not be drawn.
    #[error(transparent)]
    Route(#[from] RouteError),
}

impl From<WeightsError> for GatError {
    fn from(e: WeightsError) -> Self {
        GatError::Model(e.into())
    }
}

impl From<FileError> for GatError {
    fn from(e: FileError) -> Self {
        GatError::Model(e.into())
    }
}
