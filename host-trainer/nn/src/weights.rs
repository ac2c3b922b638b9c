//! Weights on disk: safetensors save (atomic: temp file, then rename) and load for any burn
//! module, shared by the CKM UNet and the routing GAT.

use std::path::Path;

use anyhow::{Context, bail};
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

/// Saves `net` to `path` atomically.
pub fn save_safetensors<M: Module>(net: &M, path: &Path) -> anyhow::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let mut store = SafetensorsStore::from_file(Path::new(&tmp));
    net.save_into(&mut store)
        .map_err(|e| anyhow::anyhow!("saving weights: {e:?}"))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))
}

/// Loads `path` into `net` (freshly initialised with the matching config); `train_hint` names
/// the command that makes the file when it is missing.
pub fn load_safetensors<M: Module>(mut net: M, path: &Path, train_hint: &str) -> anyhow::Result<M> {
    if !path.exists() {
        bail!(
            "no weights at {} (train with `{train_hint}`)",
            path.display()
        );
    }
    let mut store = SafetensorsStore::from_file(path);
    net.load_from(&mut store)
        .map_err(|e| anyhow::anyhow!("loading {}: {e:?}", path.display()))?;
    Ok(net)
}
