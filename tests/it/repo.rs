//! Where the tests find the repository's files: the copies in this checkout, not the shipped
//! search (`ckmfly_radio::shipped::find`, which an installed `$CKMFLY_MODELS` would redirect),
//! since the gates are on the weights and fixtures committed here.

use std::path::PathBuf;

/// The workspace root.
pub fn root() -> PathBuf {
    // tests/ → the workspace root (its parent, not `tests/..`, so it prefixes cargo's paths).
    let tests = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    tests.parent().expect("tests/ has a parent").to_path_buf()
}

/// A shipped model folder, `models/<name>`.
pub fn model(name: &str) -> PathBuf {
    root().join("models").join(name)
}

/// The ray-traced fixtures folder (Sionna RT maps with their geometry).
pub fn raytraced_fixtures() -> PathBuf {
    root().join("host-trainer/tests/fixtures/raytraced")
}
