//! Output files are written beside their destination and renamed into place, so an
//! interrupted run never leaves a half-written file where a good one was.

use std::path::{Path, PathBuf};

use ckmfly_types::file::{FileAction, FileError, FileResult};

/// Why a folder write was refused or failed (the old folder is kept in every case).
#[derive(Debug, thiserror::Error)]
pub enum FolderWriteError {
    /// The system refused a file operation.
    #[error(transparent)]
    File(#[from] FileError),
    /// The output path ends in `..` or is a root.
    #[error("{0} has no folder name")]
    NoFolderName(PathBuf),
    /// The output folder exists and replacing it was not asked for.
    #[error("{0} exists; pass --force to replace it (it is kept if anything fails)")]
    Exists(PathBuf),
    /// A file to write lies outside the output folder.
    #[error("output file {0} leaves the output folder")]
    LeavesFolder(PathBuf),
}

/// Writes `bytes` to `path` atomically, creating the parent folder. The data is synced to
/// disk before the rename and the folder after it, so a power cut leaves either the old file
/// or the whole new one, never an empty or partial file under the final name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic_with(path, bytes, false)
}

/// [`write_atomic`] for a secret: the file is created readable and writable by its owner only
/// (mode 0600 on Unix) before any byte is written, so no other user can open it at any point.
pub fn write_secret_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic_with(path, bytes, true)
}

fn write_atomic_with(path: &Path, bytes: &[u8], owner_only: bool) -> Result<(), FileError> {
    use std::io::Write;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir).file(FileAction::CreatingFolder, dir)?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = Path::new(&tmp);
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    if owner_only {
        use std::os::unix::fs::OpenOptionsExt;
        // A leftover .tmp keeps its old mode when opened: remove it first.
        let _ = std::fs::remove_file(tmp);
        options.mode(0o600);
    }
    #[cfg(not(unix))]
    let _ = owner_only;
    let mut file = options.open(tmp).file(FileAction::Creating, tmp)?;
    file.write_all(bytes)
        .and_then(|()| file.sync_all())
        .file(FileAction::Writing, tmp)?;
    drop(file);
    std::fs::rename(tmp, path).file(FileAction::Renaming, path)?;
    // The rename itself is durable once the folder is synced.
    sync_folder(dir.unwrap_or(Path::new(".")));
    Ok(())
}

/// Writes a whole folder of `files` (paths relative to `out`) so that, whatever point a run is
/// killed at, `out` holds either its old content or every new file, never a mix and never
/// nothing. The files go into a sibling staging folder `.NAME.partial-PID`, synced; then:
/// - no `out` yet: the staging folder is renamed to `out`;
/// - on Linux: the two folders are exchanged atomically (`renameat2(RENAME_EXCHANGE)`), and
///   the old content, now under the staging name, is removed;
/// - elsewhere (or a file system without the exchange): `out` is renamed to `.NAME.old-PID`,
///   the staging folder to `out`, and the old one removed. A run killed between the two renames
///   leaves no `out`: the next write to it puts the old folder back before anything else.
///
/// Each write first clears what dead runs left beside `out` (staging and old folders whose
/// process is gone), restoring an old folder when `out` is missing. An existing `out` is
/// replaced only with `replace`.
pub fn write_folder_atomic(
    out: &Path,
    files: &[(PathBuf, Vec<u8>)],
    replace: bool,
) -> Result<(), FolderWriteError> {
    let name = out
        .file_name()
        .ok_or_else(|| FolderWriteError::NoFolderName(out.to_path_buf()))?
        .to_string_lossy()
        .into_owned();
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty());
    let parent = parent.unwrap_or(Path::new("."));
    if parent.is_dir() {
        recover(parent, &name)?;
    }
    if out.exists() && !replace {
        return Err(FolderWriteError::Exists(out.to_path_buf()));
    }
    std::fs::create_dir_all(parent).file(FileAction::CreatingFolder, parent)?;
    let pid = std::process::id();
    let staging = parent.join(Leftover::Partial.name(&name, pid));
    let _ = std::fs::remove_dir_all(&staging);
    if let Err(e) = stage(&staging, files) {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    failpoint("staged");
    if !out.exists() {
        std::fs::rename(&staging, out).file(FileAction::Renaming, out)?;
        sync_folder(parent);
        return Ok(());
    }
    if exchange(&staging, out)? {
        sync_folder(parent);
        failpoint("exchanged");
        // The old content, now under the staging name.
        let _ = std::fs::remove_dir_all(&staging);
        return Ok(());
    }
    let old = parent.join(Leftover::Old.name(&name, pid));
    std::fs::rename(out, &old).file(FileAction::Renaming, &old)?;
    sync_folder(parent);
    failpoint("old-moved");
    if let Err(e) = std::fs::rename(&staging, out).file(FileAction::Renaming, out) {
        // Put the old folder back: the caller keeps what it had.
        let _ = std::fs::rename(&old, out);
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e.into());
    }
    sync_folder(parent);
    failpoint("renamed");
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// Writes every file under `staging` and syncs them and their folders.
fn stage(staging: &Path, files: &[(PathBuf, Vec<u8>)]) -> Result<(), FolderWriteError> {
    use std::io::Write;
    std::fs::create_dir(staging).file(FileAction::CreatingFolder, staging)?;
    let mut folders = vec![staging.to_path_buf()];
    for (k, (rel, bytes)) in files.iter().enumerate() {
        if !rel.is_relative() || rel.components().any(|c| c.as_os_str() == "..") {
            return Err(FolderWriteError::LeavesFolder(rel.clone()));
        }
        let path = staging.join(rel);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).file(FileAction::CreatingFolder, dir)?;
            if !folders.iter().any(|f| f == dir) {
                folders.push(dir.to_path_buf());
            }
        }
        let mut file = std::fs::File::create(&path).file(FileAction::Creating, &path)?;
        file.write_all(bytes)
            .and_then(|()| file.sync_all())
            .file(FileAction::Writing, &path)?;
        if k == 0 {
            failpoint("staging");
        }
    }
    for folder in folders.iter().rev() {
        sync_folder(folder);
    }
    Ok(())
}

/// Makes a folder's entries durable (POSIX; a no-op where folders cannot be opened).
fn sync_folder(folder: &Path) {
    if let Ok(f) = std::fs::File::open(folder) {
        let _ = f.sync_all();
    }
}

/// Exchanges two folders atomically; `false` where the system or file system cannot.
fn exchange(a: &Path, b: &Path) -> Result<bool, FileError> {
    #[cfg(test)]
    if std::env::var("CKMFLY_TEST_SWAP").is_ok_and(|v| v == "renames") {
        return Ok(false);
    }
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        use rustix::io::Errno;
        match renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE) {
            Ok(()) => Ok(true),
            Err(e) if e == Errno::INVAL || e == Errno::NOSYS || e == Errno::OPNOTSUPP => Ok(false),
            Err(e) => Err(std::io::Error::from(e)).file(FileAction::Renaming, b),
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = (a, b);
        Ok(false)
    }
}

/// What a run leaves beside an output folder `NAME` while it replaces it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Leftover {
    /// `.NAME.partial-PID`: the new content being written (or, after an exchange, the old).
    Partial,
    /// `.NAME.old-PID`: the old content moved aside (two-rename replacement).
    Old,
}

impl Leftover {
    fn tag(self) -> &'static str {
        match self {
            Leftover::Partial => "partial",
            Leftover::Old => "old",
        }
    }

    fn name(self, folder: &str, pid: u32) -> String {
        format!(".{folder}.{}-{pid}", self.tag())
    }

    /// The kind and process id of an entry name beside `folder`, if it is one.
    fn parse(entry: &str, folder: &str) -> Option<(Leftover, u32)> {
        let rest = entry
            .strip_prefix('.')?
            .strip_prefix(folder)?
            .strip_prefix('.')?;
        [Leftover::Partial, Leftover::Old]
            .into_iter()
            .find_map(|kind| {
                let pid = rest.strip_prefix(kind.tag())?.strip_prefix('-')?;
                Some((kind, pid.parse().ok()?))
            })
    }
}

/// Whether process `pid` may still be running (unknown counts as running, so its files stay).
fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    #[cfg(unix)]
    {
        match rustix::process::Pid::from_raw(pid as i32) {
            Some(p) => !matches!(
                rustix::process::test_kill_process(p),
                Err(rustix::io::Errno::SRCH)
            ),
            None => false,
        }
    }
    #[cfg(not(unix))]
    {
        true
    }
}

/// Clears what dead runs left beside `parent/name`: an old folder is put back when `name` is
/// missing (a run killed between its two renames), every other leftover is removed.
fn recover(parent: &Path, name: &str) -> Result<(), FileError> {
    let out = parent.join(name);
    let entries = std::fs::read_dir(parent).file(FileAction::Listing, parent)?;
    let mut dead: Vec<(Leftover, PathBuf)> = Vec::new();
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        if let Some((kind, pid)) = Leftover::parse(&file_name.to_string_lossy(), name)
            && !process_alive(pid)
        {
            dead.push((kind, entry.path()));
        }
    }
    // Old folders first, so one can be restored before the rest are removed.
    dead.sort_by_key(|(kind, _)| *kind != Leftover::Old);
    for (kind, path) in dead {
        if kind == Leftover::Old && !out.exists() {
            // Restoring the folder a killed run moved aside.
            std::fs::rename(&path, &out).file(FileAction::Renaming, &out)?;
            sync_folder(parent);
        } else {
            // A killed run's leftover.
            std::fs::remove_dir_all(&path).file(FileAction::Removing, &path)?;
        }
    }
    Ok(())
}

/// Ends the process at a named step of a folder write when the test that spawned it asks
/// (`CKMFLY_TEST_FAILPOINT`), as a kill there would; nothing in other builds.
#[cfg(test)]
fn failpoint(step: &str) {
    if std::env::var("CKMFLY_TEST_FAILPOINT").is_ok_and(|s| s == step) {
        std::process::exit(86);
    }
}

#[cfg(not(test))]
#[inline(always)]
fn failpoint(_step: &str) {}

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
        assert!(
            matches!(&err, FolderWriteError::Exists(p) if *p == out),
            "{err}"
        );
        assert!(err.to_string().contains("--force"), "{err}");
        // A bad file name fails before anything moves: the old folder stays whole.
        let bad = vec![("c.bin".into(), vec![3u8]), ("../escape".into(), vec![4u8])];
        let err = write_folder_atomic(&out, &bad, true).unwrap_err();
        assert!(matches!(&err, FolderWriteError::LeavesFolder(p) if p.ends_with("escape")));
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

    /// The files of version `v` of an output folder: version 1 has one file the others lack,
    /// so a mix of two versions shows.
    fn version(v: u8) -> Vec<(std::path::PathBuf, Vec<u8>)> {
        let mut files = vec![
            ("a.bin".into(), vec![v; 3]),
            ("uav1/b.txt".into(), vec![v; 1]),
            ("uav1/c.bin".into(), vec![v; 4096]),
        ];
        if v == 1 {
            files.push(("only_in_1.txt".into(), vec![v]));
        }
        files
    }

    /// Which version `out` holds whole (None: no folder); panics on a mix.
    fn held(out: &Path) -> Option<u8> {
        if !out.exists() {
            return None;
        }
        let v = std::fs::read(out.join("a.bin")).unwrap()[0];
        for (rel, bytes) in version(v) {
            assert_eq!(
                std::fs::read(out.join(&rel)).unwrap(),
                bytes,
                "{}",
                rel.display()
            );
        }
        assert_eq!(
            out.join("only_in_1.txt").exists(),
            v == 1,
            "a mix of versions"
        );
        Some(v)
    }

    fn entries(root: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(root)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    /// The replacing run the kill test spawns (this test binary again, with the folder and the
    /// step to die at in its environment); does nothing when run on its own.
    #[test]
    #[ignore = "spawned by a_run_killed_at_any_step_leaves_the_old_or_the_new_folder"]
    fn child_replaces_the_folder() {
        let Some(out) = std::env::var_os("CKMFLY_TEST_OUT") else {
            return;
        };
        write_folder_atomic(Path::new(&out), &version(2), true).unwrap();
    }

    #[test]
    fn a_run_killed_at_any_step_leaves_the_old_or_the_new_folder() {
        let exchange_here = cfg!(target_os = "linux");
        // (swap, step, what `out` holds right after the kill)
        let cases = [
            ("exchange", "staging", Some(1)),
            ("exchange", "staged", Some(1)),
            ("exchange", "exchanged", Some(2)),
            ("renames", "staging", Some(1)),
            ("renames", "staged", Some(1)),
            ("renames", "old-moved", None),
            ("renames", "renamed", Some(2)),
        ];
        let root = std::env::temp_dir().join(format!("ckmfly-kill-{}", std::process::id()));
        for (swap, step, after_kill) in cases {
            if swap == "exchange" && !exchange_here {
                continue;
            }
            let _ = std::fs::remove_dir_all(&root);
            std::fs::create_dir_all(&root).unwrap();
            let out = root.join("plan");
            write_folder_atomic(&out, &version(1), false).unwrap();
            let status = std::process::Command::new(std::env::current_exe().unwrap())
                .args([
                    "--exact",
                    "files::tests::child_replaces_the_folder",
                    "--ignored",
                    "--quiet",
                ])
                .env("CKMFLY_TEST_OUT", &out)
                .env("CKMFLY_TEST_FAILPOINT", step)
                .env("CKMFLY_TEST_SWAP", swap)
                .stdout(std::process::Stdio::null())
                .status()
                .unwrap();
            assert_eq!(
                status.code(),
                Some(86),
                "{swap}/{step}: not killed at the step"
            );
            assert_eq!(held(&out), after_kill, "{swap}/{step}");
            let left = entries(&root);
            assert!(
                left.len() > 1,
                "{swap}/{step}: the kill left nothing: {left:?}"
            );
            // The next run first restores or clears what the dead one left: a folder whose
            // move aside was the last step is back, so a run without --force is refused.
            if after_kill.is_none() {
                let err = write_folder_atomic(&out, &version(3), false).unwrap_err();
                assert!(matches!(err, FolderWriteError::Exists(_)), "{err}");
                assert_eq!(
                    held(&out),
                    Some(1),
                    "{swap}/{step}: the old folder restored"
                );
            }
            write_folder_atomic(&out, &version(3), true).unwrap();
            assert_eq!(held(&out), Some(3), "{swap}/{step}");
            assert_eq!(entries(&root), ["plan"], "{swap}/{step}: leftovers removed");
        }
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a_live_run_s_staging_is_left_alone_and_names_are_parsed_exactly() {
        assert_eq!(
            Leftover::parse(".plan.partial-42", "plan"),
            Some((Leftover::Partial, 42))
        );
        assert_eq!(
            Leftover::parse(".plan.old-7", "plan"),
            Some((Leftover::Old, 7))
        );
        // Another folder's leftovers, or a name that only looks like one, are not ours.
        for other in [
            ".plan2.partial-42",
            ".plan.partial-x",
            "plan",
            ".plan.partial-",
            ".plan.new-3",
        ] {
            assert_eq!(Leftover::parse(other, "plan"), None, "{other}");
        }
        let root = std::env::temp_dir().join(format!("ckmfly-live-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        // This process is alive: its own staging name survives another write's recovery.
        let ours = root.join(Leftover::Partial.name("plan", std::process::id()));
        std::fs::create_dir_all(&ours).unwrap();
        recover(&root, "plan").unwrap();
        assert!(ours.exists());
        let _ = std::fs::remove_dir_all(&root);
    }
}
