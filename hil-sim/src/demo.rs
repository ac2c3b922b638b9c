//! The shipped demo scenario: a procedural city planned by the host trainer
//! (`cargo run --release -p ckmfly-cli -- export-demo`), stored in `hil-sim/assets/`.

use crate::error::HilError;
use crate::map::RadioMap;

/// Flight package of the demo mission.
pub const DEMO_PACKAGE: &[u8] = include_bytes!("../assets/demo.ckmf");
/// True RSS map (float32 `.npy`, dBm) of the demo city.
pub const DEMO_TRUTH_NPY: &[u8] = include_bytes!("../assets/demo_truth.npy");

/// The demo truth map on the demo package's grid.
pub fn demo_truth() -> Result<RadioMap, HilError> {
    let package = ckmfly_firmware::parse(DEMO_PACKAGE).map_err(HilError::package("demo"))?;
    Ok(RadioMap::from_npy_bytes(DEMO_TRUTH_NPY, package.grid())?)
}
