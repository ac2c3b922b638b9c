//! Where the shipped artefacts are (the CKM models, their calibrations, the GAT, the SAC
//! actor): one search for all of them, so a `ckmfly` installed anywhere finds what it ships.
//!
//! A shipped file is named as it sits in the repository (`models/sac`). In order, it is looked
//! for:
//! 1. under `$CKMFLY_MODELS` (a folder standing for `models/`);
//! 2. beside the executable: `<bin>/models/`, then `<bin>/../share/ckmfly/models/` (the layout
//!    `cargo install --root <prefix>` plus copying `models/` to `<prefix>/share/ckmfly/` gives),
//!    then `<bin>/../../models/` (a clone's `target/release/`, wherever the clone now is);
//! 3. in the source tree the executable was built from.
//!
//! A path the user gives explicitly is used as it is; the search is for defaults only.

use std::path::{Path, PathBuf};

/// The environment variable naming a folder that stands for `models/`.
pub const MODELS_ENV: &str = "CKMFLY_MODELS";

/// A shipped artefact none of the places held.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{relative} is not installed: looked in {places}; set {MODELS_ENV} to the folder holding the \
     shipped models (README, \"Install\")",
    places = looked_in.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
)]
pub struct NotShipped {
    /// The artefact as named in the repository (`models/sac`).
    pub relative: String,
    /// Every place searched, in order.
    pub looked_in: Vec<PathBuf>,
}

/// The places searched for `relative`, in order, given the environment's models folder, the
/// executable's folder and the source tree (the pure part of [`candidates`], for tests).
pub fn candidates_from(
    relative: &str,
    models_env: Option<&Path>,
    exe_dir: Option<&Path>,
    source_tree: &Path,
) -> Vec<PathBuf> {
    let under_models = relative.strip_prefix("models/").unwrap_or(relative);
    let mut places = Vec::with_capacity(4);
    if let Some(root) = models_env {
        places.push(root.join(under_models));
    }
    if let Some(bin) = exe_dir {
        places.push(bin.join("models").join(under_models));
        places.push(bin.join("../share/ckmfly/models").join(under_models));
        // `target/release/ckmfly` inside a clone that was moved after the build.
        places.push(bin.join("../../models").join(under_models));
    }
    places.push(source_tree.join(relative));
    places
}

/// The places searched for `relative` by this process, in order.
pub fn candidates(relative: &str) -> Vec<PathBuf> {
    let models_env = std::env::var_os(MODELS_ENV)
        .filter(|v| !v.is_empty())
        .map(PathBuf::from);
    let exe_dir = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(Path::to_path_buf));
    candidates_from(
        relative,
        models_env.as_deref(),
        exe_dir.as_deref(),
        &source_tree(),
    )
}

/// The workspace this crate was built in.
fn source_tree() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    // host-trainer/radio → the workspace root.
    manifest
        .ancestors()
        .nth(2)
        .map_or_else(|| manifest.join("../.."), Path::to_path_buf)
}

/// The first place holding `relative`, or an error listing every place searched.
pub fn find(relative: &str) -> Result<PathBuf, NotShipped> {
    let looked_in = candidates(relative);
    looked_in
        .iter()
        .find(|p| p.exists())
        .cloned()
        .ok_or_else(|| NotShipped {
            relative: relative.to_string(),
            looked_in,
        })
}

/// `explicit` when given (as it is: a user's path is not searched), else the shipped
/// `default_relative`.
pub fn resolve(explicit: Option<&Path>, default_relative: &str) -> Result<PathBuf, NotShipped> {
    match explicit {
        Some(path) => Ok(path.to_path_buf()),
        None => find(default_relative),
    }
}

/// Where `relative` is, or where it would be written when nothing holds it yet: the source
/// tree (for commands that create a shipped folder, such as a calibration).
pub fn path_or_source_tree(relative: &str) -> PathBuf {
    find(relative).unwrap_or_else(|_| source_tree().join(relative))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_search_order_is_environment_installed_layout_then_source_tree() {
        let places = candidates_from(
            "models/sac",
            Some(Path::new("/env/models")),
            Some(Path::new("/opt/ckmfly/bin")),
            Path::new("/src/ckmfly"),
        );
        assert_eq!(
            places,
            [
                "/env/models/sac",
                "/opt/ckmfly/bin/models/sac",
                "/opt/ckmfly/bin/../share/ckmfly/models/sac",
                "/opt/ckmfly/bin/../../models/sac",
                "/src/ckmfly/models/sac",
            ]
            .map(PathBuf::from)
        );
        // Without the variable or a known executable only the source tree is left.
        assert_eq!(
            candidates_from("models/ckm-geo", None, None, Path::new("/src")),
            [PathBuf::from("/src/models/ckm-geo")]
        );
    }

    #[test]
    fn a_missing_artefact_names_every_place_searched() {
        let err = find("models/no-such-model").unwrap_err();
        let text = err.to_string();
        assert!(text.contains(MODELS_ENV), "{text}");
        for place in &err.looked_in {
            assert!(text.contains(&place.display().to_string()), "{text}");
        }
        assert!(err.looked_in.len() >= 2, "{text}");
    }

    #[test]
    fn an_explicit_path_is_not_searched_and_a_shipped_one_is_found() {
        let mine = Path::new("my/own/actor");
        assert_eq!(resolve(Some(mine), "models/sac").unwrap(), mine);
        // The repository ships the actor: found in the source tree at the least.
        let found = resolve(None, "models/sac").unwrap();
        assert!(
            found.join("actor_float.json").exists(),
            "{}",
            found.display()
        );
    }
}
