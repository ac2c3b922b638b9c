//! Output files are written beside their destination and renamed into place, so an
//! interrupted run never leaves a half-written file where a good one was.

use std::path::Path;

use anyhow::Context;

/// Writes `bytes` to `path` atomically, creating the parent folder. The data is synced to
/// disk before the rename and the folder after it, so a power cut leaves either the old file
/// or the whole new one, never an empty or partial file under the final name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = Path::new(&tmp);
    let mut file =
        std::fs::File::create(tmp).with_context(|| format!("creating {}", tmp.display()))?;
    file.write_all(bytes)
        .and_then(|()| file.sync_all())
        .with_context(|| format!("writing {}", tmp.display()))?;
    drop(file);
    std::fs::rename(tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    // The rename itself is durable once the folder is synced (POSIX; a no-op elsewhere).
    if let Ok(folder) = std::fs::File::open(dir.unwrap_or(Path::new("."))) {
        let _ = folder.sync_all();
    }
    Ok(())
}
