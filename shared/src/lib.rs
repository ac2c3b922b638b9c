//! Everything the host and the aircraft must agree on, bit for bit.
//!
//! - [`header`]: the fixed 28-byte flight-package header (outside postcard) and its CRCs.
//! - [`schema`]: the postcard payload types; every bulk array is borrowed `&[u8]` so the
//!   aircraft parses in place.
//! - [`encode`]: writes a package into a caller buffer (no alloc: usable on host and target).
//! - [`grid`]: the paper's grid mapping g_x / g_y on integer millimetres.
//! - [`fixed`]: fixed-point primitives (TFLite / gemmlowp requantisation, Q formats).
//! - [`observation`]: the actor's input layout, built by the same code in training and flight.
//! - [`le`]: little-endian fields at byte offsets, bounds-checked.
//! - [`signature`]: the signature trailer after a package in its slot (layout only; no crypto).
//! - [`keyupdate`]: the signed record that trusts or retires an operator key on the aircraft.
//! - [`rsslog`]: the flight RSS log the aircraft writes and the host folds into the next CKM.
//!
//! `docs/flight-package.md` is the byte-level specification.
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

#[cfg(feature = "alloc")]
extern crate alloc;
#[cfg(test)]
extern crate std;

pub mod encode;
pub mod fixed;
pub mod grid;
pub mod header;
pub mod keyupdate;
pub mod le;
pub mod observation;
#[cfg(feature = "alloc")]
pub mod owned;
pub mod rsslog;
pub mod schema;
pub mod signature;
