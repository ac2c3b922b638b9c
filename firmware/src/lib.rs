//! Flight runtime of ckmfly: validates a flight package in place, then flies it.
//!
//! - [`package::parse`]: header, CRCs, postcard payload, dimensions; borrows every bulk array
//!   (waypoints, CKM cells, weights) from the input bytes.
//! - [`signature::parse_signed_slot`]: the operator's Ed25519 signature, checked against the
//!   image's trusted keys before anything past the fixed header is parsed.
//! - [`boot`]: the boot stage's decision: trusted and retired keys, the highest mission number
//!   accepted (a power-loss-safe two-slot record), the validity window, key updates.
//! - [`ckm::CkmMap`]: quantised CKM lookup with the paper's grid mapping.
//! - [`mlp::QuantisedActor`]: int8 MLP inference (CMSIS-NN convention), integer only.
//! - [`control::Controller`]: `step(&Sensors) -> Command` at control rate.
//!
//! No heap, no panic (clippy denies unwrap/expect/panic/indexing, and the Cortex-M4 flight
//! image's link fails if any panic path survives), no unbounded loops: every loop runs over a
//! validated, bounded dimension.
//!
//! Only the parser makes flyable data; raw payload types do not become an actor or a map:
//!
//! ```compile_fail
//! fn fly(actor: ckmfly_firmware::shared::schema::Actor<'_>) {
//!     let _ = ckmfly_firmware::mlp::QuantisedActor::new(actor);
//! }
//! ```
#![no_std]
#![deny(missing_docs)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]
// Tests may unwrap and index: a failing test is supposed to panic.
#![cfg_attr(
    test,
    allow(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

#[cfg(test)]
extern crate std;

pub mod boot;
pub mod bounds;
pub mod ckm;
pub mod control;
pub mod error;
// The cargo-fuzz target turns the feature on; the unit tests run its seeded pass.
#[cfg(any(test, feature = "fuzzing"))]
pub mod fuzzing;
pub mod mlp;
pub mod package;
pub mod rsslog;
pub mod signature;

pub use ckmfly_shared as shared;
pub use control::{
    ActionRequest, Command, Controller, ControllerConfig, Failsafe, FailsafeFlags, Mode, Sensors,
    SetupError, StepRequest,
};
pub use error::{GridProblem, PackageError, PlanProblem, PointProblem};
pub use package::{FlightPackage, parse, parse_slot};
pub use signature::{Trust, parse_signed, parse_signed_slot};
