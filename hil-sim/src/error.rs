//! The HIL harness's errors: packages the firmware refuses, flights that cannot be set up,
//! images and QEMU runs, each `Display` naming the package, UAV, file or run.

use std::path::PathBuf;

use ckmfly_firmware::PackageError;
use ckmfly_types::file::FileError;

/// Why a flight, a campaign, a fault drill or a QEMU run could not be done.
#[derive(Debug, thiserror::Error)]
pub enum HilError {
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// The firmware refused a package, as the aircraft would.
    #[error("{what} package rejected: {source}")]
    Package {
        /// Which package ("flight", "demo", "walled").
        what: String,
        /// The firmware's reason.
        source: PackageError,
    },
    /// A truth map that is not the package's grid in `.npy`.
    #[error("truth map: {0}")]
    Truth(#[from] ckmfly_types::map::NpyProblem),
    /// An edited package could not be encoded.
    #[error("re-encoding the {what} package: {why}")]
    Encode {
        /// Which package.
        what: String,
        /// Why.
        why: String,
    },
    /// The truth map is not on the package's CKM grid.
    #[error("truth map grid differs from the package's CKM grid")]
    GridMismatch,
    /// No such UAV in the package.
    #[error("package has no UAV {0}")]
    NoUav(usize),
    /// No such waypoint on the UAV.
    #[error("UAV {uav} has no waypoint {index}")]
    NoWaypoint {
        /// The UAV.
        uav: usize,
        /// The waypoint.
        index: usize,
    },
    /// The firmware's controller refused the UAV's plan.
    #[error("controller for UAV {uav}: {why}")]
    Controller {
        /// The UAV.
        uav: usize,
        /// The firmware's reason.
        why: String,
    },
    /// The RSS ring could not be set up or read.
    #[error("RSS log: {0}")]
    RssLog(String),
    /// An image that is not the ELF expected.
    #[error("{path}: {why}")]
    Elf {
        /// The image (or "image" for bytes).
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// QEMU could not be started, failed, or timed out.
    #[error("{0}")]
    Qemu(String),
    /// A power-cut or record-flash trial that could not run as set up.
    #[error("{0}")]
    Trial(String),
}

impl HilError {
    /// The firmware's refusal of the `what` package.
    pub fn package(what: &str) -> impl Fn(PackageError) -> HilError + '_ {
        move |source| HilError::Package {
            what: what.to_string(),
            source,
        }
    }
}
