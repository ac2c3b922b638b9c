//! Typed file errors every stage shares: what the host was doing (reading, renaming, …), to
//! which path, and what the system or the JSON parser said. A stage's own error wraps this one
//! (`#[from]`), so a caller can tell "the file is missing" from "the file is wrong" by variant.

use std::fmt;
use std::path::{Path, PathBuf};

/// What the host was doing to a file when it failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileAction {
    /// Reading a file's bytes.
    Reading,
    /// Writing or syncing a file's bytes.
    Writing,
    /// Creating (opening for writing) a file.
    Creating,
    /// Creating a folder.
    CreatingFolder,
    /// Opening a file for reading.
    Opening,
    /// Renaming a file or folder into place.
    Renaming,
    /// Removing a file or folder.
    Removing,
    /// Listing a folder.
    Listing,
    /// Taking a lock on a file.
    Locking,
}

impl fmt::Display for FileAction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Reading => "reading",
            Self::Writing => "writing",
            Self::Creating => "creating",
            Self::CreatingFolder => "creating the folder",
            Self::Opening => "opening",
            Self::Renaming => "renaming into",
            Self::Removing => "removing",
            Self::Listing => "listing",
            Self::Locking => "locking",
        })
    }
}

/// A file the host could not read, write or parse.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The system refused an operation on the file.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done.
        action: FileAction,
        /// The file or folder.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file was read but is not the JSON document expected.
    #[error("{path} is not a valid {what}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// What it should hold ("training log", "plan", …).
        what: &'static str,
        /// What the parser said (with line and column).
        source: serde_json::Error,
    },
}

impl FileError {
    /// The path the error is about.
    pub fn path(&self) -> &Path {
        match self {
            Self::Io { path, .. } | Self::Json { path, .. } => path,
        }
    }

    /// Whether the file (or a folder on its path) does not exist.
    pub fn is_not_found(&self) -> bool {
        matches!(self, Self::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
    }
}

/// Attaches the action and the path to an I/O result: `std::fs::read(p).file(Reading, p)?`.
pub trait FileResult<T> {
    /// The result, its error a [`FileError::Io`] naming `action` and `path`.
    fn file(self, action: FileAction, path: &Path) -> Result<T, FileError>;
}

impl<T> FileResult<T> for std::io::Result<T> {
    fn file(self, action: FileAction, path: &Path) -> Result<T, FileError> {
        self.map_err(|source| FileError::Io {
            action,
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Reads a whole file.
pub fn read(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).file(FileAction::Reading, path)
}

/// Reads a whole UTF-8 file.
pub fn read_to_string(path: &Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).file(FileAction::Reading, path)
}

/// Reads and parses a JSON file holding a `what` ("training log", "plan", …).
pub fn read_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    what: &'static str,
) -> Result<T, FileError> {
    let bytes = read(path)?;
    serde_json::from_slice(&bytes).map_err(|source| FileError::Json {
        path: path.to_path_buf(),
        what,
        source,
    })
}

/// `value` as pretty JSON. For the host's own records (logs, configs, plans): plain structs,
/// whose serialisation cannot fail (serde_json fails only on maps with non-string keys and on
/// `Serialize` impls that return errors, neither of which these have).
pub fn json_pretty<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string_pretty(value).expect("the host's records serialise to JSON")
}

/// `value` as compact JSON (see [`json_pretty`] for why this cannot fail).
pub fn json_compact<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("the host's records serialise to JSON")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_action_the_path_and_the_cause() {
        let missing = Path::new("/nonexistent-ckmfly/config.json");
        let err = read(missing).unwrap_err();
        assert!(err.is_not_found());
        assert!(matches!(
            err,
            FileError::Io {
                action: FileAction::Reading,
                ..
            }
        ));
        assert_eq!(err.path(), missing);
        assert!(
            err.to_string()
                .starts_with("reading /nonexistent-ckmfly/config.json: ")
        );

        let dir = std::env::temp_dir().join(format!("ckmfly-types-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("log.json");
        std::fs::write(&bad, b"{\"steps\": [1, 2,").unwrap();
        let err = read_json::<serde_json::Value>(&bad, "training log").unwrap_err();
        assert!(matches!(
            err,
            FileError::Json {
                what: "training log",
                ..
            }
        ));
        assert!(!err.is_not_found());
        assert!(
            err.to_string().contains("is not a valid training log"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
