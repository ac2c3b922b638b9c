//! The errors every trainer and model loader shares (the CKM UNets, the GAT, the SAC actor):
//! a model folder's config, its weights, its training log, a resume into another network, a
//! setting out of range.

use std::path::PathBuf;

use ckmfly_types::file::FileError;

use crate::device::NoGpuBackend;
use crate::weights::WeightsError;

/// Why a model could not be loaded, trained or resumed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The model folder's `config.json` does not read as this model's settings.
    #[error("reading {path}: {why}{}", hint.as_deref().map(|h| format!(" ({h})")).unwrap_or_default())]
    Config {
        /// The config file.
        path: PathBuf,
        /// What the reader said.
        why: String,
        /// How to make one ("train with `ckmfly train-route --out …`").
        hint: Option<String>,
    },
    /// The weights file is missing or does not fit the network.
    #[error(transparent)]
    Weights(#[from] WeightsError),
    /// A training log or checkpoint could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// `--resume` into a folder that holds another network.
    #[error("{0} holds a different network; use another --out")]
    DifferentNetwork(PathBuf),
    /// A training setting out of range.
    #[error("{name} = {value}: {rule}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: String,
        /// The rule it breaks.
        rule: String,
    },
    /// burn could not give a tensor's values, or save or load a checkpoint.
    #[error("{what}: {why}")]
    Burn {
        /// What was being done.
        what: String,
        /// What burn said.
        why: String,
    },
    /// The device asked for is not in this build.
    #[error(transparent)]
    Device(#[from] NoGpuBackend),
}

impl ModelError {
    /// A setting that breaks `rule`.
    pub fn setting(
        name: &'static str,
        value: impl std::fmt::Display,
        rule: impl Into<String>,
    ) -> Self {
        ModelError::Setting {
            name,
            value: value.to_string(),
            rule: rule.into(),
        }
    }

    /// burn's refusal, with what was being done.
    pub fn burn(what: impl Into<String>, why: impl std::fmt::Debug) -> Self {
        ModelError::Burn {
            what: what.into(),
            why: format!("{why:?}"),
        }
    }

    /// A config that does not read, with what to run to make one.
    pub fn config(path: PathBuf, why: impl std::fmt::Display, hint: Option<String>) -> Self {
        ModelError::Config {
            path,
            why: why.to_string(),
            hint,
        }
    }
}
