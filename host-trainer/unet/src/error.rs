//! The CKM networks' errors: their model folders and training (shared with the other trainers),
//! what the CKM stage refuses (cases, geometry), and what only a network can get wrong (the
//! normalisation or grid it was trained on, the objective a call needs).

use std::path::PathBuf;

use ckmfly_ckm::CkmError;
use ckmfly_nn::ModelError;
use ckmfly_nn::weights::WeightsError;
use ckmfly_types::file::FileError;

/// Why a CKM network could not be loaded, trained or run.
#[derive(Debug, thiserror::Error)]
pub enum UnetError {
    /// The model folder, its weights, a training setting or a resume.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The CKM stage refused an input (cases, geometry, measurement noise).
    #[error(transparent)]
    Ckm(#[from] CkmError),
    /// Weights trained with another RSS normalisation than this code's.
    #[error(
        "{path}: trained with normalisation (dBm − {centre}) / {scale}, this code uses (dBm − \
         {code_centre}) / {code_scale}"
    )]
    Normalisation {
        /// The config.
        path: PathBuf,
        /// Its centre (dBm).
        centre: f64,
        /// Its scale (dB).
        scale: f64,
        /// This code's centre.
        code_centre: f64,
        /// This code's scale.
        code_scale: f64,
    },
    /// A spread calibration that cannot be used.
    #[error("{path}: {what}")]
    Calibration {
        /// `calibration.json`.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A map of another size than the network's training maps.
    #[error("grid {rows}×{cols}: this network was trained on {trained_rows}×{trained_cols} maps")]
    Grid {
        /// The map's rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// The training maps' rows.
        trained_rows: usize,
        /// Their columns.
        trained_cols: usize,
    },
    /// Cells of another size than the training maps'.
    #[error("cells of {cell_m} m: this network was trained on {trained_m} m cells")]
    CellSize {
        /// The map's cell (m).
        cell_m: f64,
        /// The training maps' (m).
        trained_m: f64,
    },
    /// A call the network's objective cannot answer.
    #[error("a {found} model, {needs}")]
    Objective {
        /// The network's objective.
        found: String,
        /// What the call needs.
        needs: &'static str,
    },
    /// Geometry inputs on another grid than the map.
    #[error("the geometry has {cells} cells, the map {rows}×{cols}")]
    GeometryGrid {
        /// Geometry cells.
        cells: usize,
        /// Map rows.
        rows: usize,
        /// Map columns.
        cols: usize,
    },
    /// `--init-from` a model that cannot start this run.
    #[error("--init-from {path}: {why}")]
    InitFrom {
        /// The source model folder.
        path: PathBuf,
        /// Why not.
        why: String,
    },
    /// Nothing to calibrate a spread on.
    #[error("no spread to calibrate (regression model, or a single sample?)")]
    NoSpread,
}

impl From<WeightsError> for UnetError {
    fn from(e: WeightsError) -> Self {
        UnetError::Model(e.into())
    }
}

impl From<FileError> for UnetError {
    fn from(e: FileError) -> Self {
        UnetError::Model(e.into())
    }
}

impl UnetError {
    /// A training setting that breaks `rule`.
    pub fn setting(
        name: &'static str,
        value: impl std::fmt::Display,
        rule: impl Into<String>,
    ) -> Self {
        UnetError::Model(ModelError::setting(name, value, rule))
    }
}
