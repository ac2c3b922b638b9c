//! Flight runtime of ckmfly: validates a flight package in place, then flies it.
//!
//! - [`package::parse`]: header, CRCs, postcard payload, dimensions; borrows every bulk array
//!   (waypoints, CKM cells, weights) from the input bytes.
//! - [`ckm::CkmMap`]: quantised CKM lookup with the paper's grid mapping.
//! - [`mlp::QuantisedActor`]: int8 MLP inference (CMSIS-NN convention), integer only.
//! - [`control::Controller`]: `step(&Sensors) -> Command` at control rate.
//!
//! No heap, no panic (clippy denies unwrap/expect/panic/indexing), no unbounded loops: every
//! loop runs over a validated, bounded dimension.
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

pub mod ckm;
pub mod control;
pub mod error;
pub mod mlp;
pub mod package;

pub use ckmfly_shared as shared;
pub use control::{
    ActionRequest, Command, Controller, ControllerConfig, Mode, Sensors, StepRequest,
};
pub use error::PackageError;
pub use package::{FlightPackage, parse, parse_slot};
