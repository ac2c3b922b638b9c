//! `ckmfly-operator`: what an operator flashes and loads into a ground station, made from a
//! flight package the firmware's parser accepts: QGroundControl `.plan` and ArduPilot
//! `.waypoints` per UAV in WGS84, the package as `.bin` and Intel HEX at a flash slot checked
//! against the target's flash ([`export`], [`flash`]); its errors are [`ExportError`].
//!
//! May depend on: `ckmfly-firmware` (the parser), `ckmfly-shared`, `ckmfly-radio` (atomic
//! folder writes). No planning stage: `ckmfly-mission` and the CLI hand it packages.

pub mod export;
pub mod flash;

/// Why an export was refused (nothing is written when one is returned).
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The firmware refuses the package, or it lacks what the export needs.
    #[error("{what}: {why}")]
    Package {
        /// What was being exported.
        what: String,
        /// Why.
        why: String,
    },
    /// Bytes that run past the 32-bit address space, or Intel HEX that cannot be written.
    #[error("{0}")]
    Image(String),
    /// A package slot the target's flash cannot hold.
    #[error("flash address {address:#010x} on {target}: {source}")]
    Slot {
        /// The slot's first byte.
        address: u32,
        /// The target.
        target: String,
        /// Why it does not fit.
        source: flash::SlotError,
    },
    /// The output folder could not be written (the old one is kept).
    #[error(transparent)]
    Folder(#[from] ckmfly_radio::files::FolderWriteError),
}
