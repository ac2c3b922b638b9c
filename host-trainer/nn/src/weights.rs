//! Weights on disk: safetensors save (atomic: temp file, then rename) and load for any burn
//! module, shared by the CKM UNet and the routing GAT.

use std::path::{Path, PathBuf};

use ckmfly_types::file::{FileAction, FileError, FileResult};

use burn::module::Module;
use burn::store::{ModuleSnapshot, SafetensorsStore};

/// `git describe --always --dirty` of the working tree with `abbrev_hex` digits of the commit,
/// when git can tell: the code a weights file was trained by.
pub fn code_commit(abbrev_hex: usize) -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty"])
        .arg(format!("--abbrev={abbrev_hex}"))
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

/// Why weights could not be saved or loaded.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// No weights file where the model's folder says.
    #[error("no weights at {path} (train with `{train_hint}`)")]
    Missing {
        /// Where the file should be.
        path: PathBuf,
        /// The command that makes it.
        train_hint: String,
    },
    /// burn could not write the file.
    #[error("saving weights to {path}: {why}")]
    Save {
        /// The file.
        path: PathBuf,
        /// What burn said.
        why: String,
    },
    /// The file does not hold this network's tensors (another architecture or config).
    #[error("loading {path}: {why}")]
    Load {
        /// The file.
        path: PathBuf,
        /// What burn said.
        why: String,
    },
    /// The finished file could not be renamed into place.
    #[error(transparent)]
    File(#[from] FileError),
}

/// Saves `net` to `path` atomically.
pub fn save_safetensors<M: Module>(net: &M, path: &Path) -> Result<(), WeightsError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let mut store = SafetensorsStore::from_file(Path::new(&tmp));
    net.save_into(&mut store).map_err(|e| WeightsError::Save {
        path: path.to_path_buf(),
        why: format!("{e:?}"),
    })?;
    Ok(std::fs::rename(&tmp, path).file(FileAction::Renaming, path)?)
}

/// Loads `path` into `net` (freshly initialised with the matching config); `train_hint` names
/// the command that makes the file when it is missing.
pub fn load_safetensors<M: Module>(
    mut net: M,
    path: &Path,
    train_hint: &str,
) -> Result<M, WeightsError> {
    if !path.exists() {
        return Err(WeightsError::Missing {
            path: path.to_path_buf(),
            train_hint: train_hint.to_string(),
        });
    }
    let mut store = SafetensorsStore::from_file(path);
    net.load_from(&mut store).map_err(|e| WeightsError::Load {
        path: path.to_path_buf(),
        why: format!("{e:?}"),
    })?;
    Ok(net)
}
