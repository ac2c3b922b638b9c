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

/// Writes a whole folder of `files` (paths relative to `out`) so that `out` holds either its
/// old content or every new file, never a mix: the files go into a sibling staging folder,
/// synced, which is then renamed to `out`. An existing `out` is replaced only with `replace`.
pub fn write_folder_atomic(
    out: &Path,
    files: &[(std::path::PathBuf, Vec<u8>)],
    replace: bool,
) -> anyhow::Result<()> {
    use std::io::Write;
    let name = out
        .file_name()
        .with_context(|| format!("{} has no folder name", out.display()))?
        .to_string_lossy()
        .into_owned();
    if out.exists() && !replace {
        anyhow::bail!(
            "{} exists; pass --force to replace it (it is kept if anything fails)",
            out.display()
        );
    }
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty());
    let parent = parent.unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    let pid = std::process::id();
    let staging = parent.join(format!(".{name}.partial-{pid}"));
    let _ = std::fs::remove_dir_all(&staging);
    let staged = (|| -> anyhow::Result<()> {
        for (rel, bytes) in files {
            anyhow::ensure!(
                rel.is_relative() && rel.components().all(|c| c.as_os_str() != ".."),
                "output file {} leaves the output folder",
                rel.display()
            );
            let path = staging.join(rel);
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            let mut file = std::fs::File::create(&path)
                .with_context(|| format!("creating {}", path.display()))?;
            file.write_all(bytes)
                .and_then(|()| file.sync_all())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(())
    })();
    if let Err(e) = staged {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    let old = parent.join(format!(".{name}.old-{pid}"));
    if out.exists() {
        std::fs::rename(out, &old)
            .with_context(|| format!("moving the old {} aside", out.display()))?;
    }
    if let Err(e) = std::fs::rename(&staging, out) {
        // Put the old folder back: the caller keeps what it had.
        if old.exists() {
            let _ = std::fs::rename(&old, out);
        }
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e).with_context(|| format!("renaming into {}", out.display()));
    }
    let _ = std::fs::remove_dir_all(&old);
    if let Ok(folder) = std::fs::File::open(parent) {
        let _ = folder.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_is_replaced_whole_or_not_at_all() {
        let root = std::env::temp_dir().join(format!("ckmfly-folder-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let out = root.join("plan");
        let files = vec![
            ("a.bin".into(), vec![1u8, 2]),
            ("uav1/b.txt".into(), b"b".to_vec()),
        ];
        write_folder_atomic(&out, &files, false).unwrap();
        assert_eq!(std::fs::read(out.join("uav1/b.txt")).unwrap(), b"b");
        // Without replace, an existing folder is refused and kept.
        let err = write_folder_atomic(&out, &files[..1], false).unwrap_err();
        assert!(err.to_string().contains("--force"), "{err}");
        // A bad file name fails before anything moves: the old folder stays whole.
        let bad = vec![("c.bin".into(), vec![3u8]), ("../escape".into(), vec![4u8])];
        assert!(write_folder_atomic(&out, &bad, true).is_err());
        assert!(out.join("uav1/b.txt").exists() && !out.join("c.bin").exists());
        assert!(!root.join("escape").exists());
        // With replace, the new content replaces the old entirely.
        write_folder_atomic(&out, &files[..1], true).unwrap();
        assert!(out.join("a.bin").exists() && !out.join("uav1").exists());
        let leftovers: Vec<_> = std::fs::read_dir(&root)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers, ["plan"]);
        let _ = std::fs::remove_dir_all(&root);
    }
}
