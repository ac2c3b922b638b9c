//! `ckmfly-package`: the host side of the flight package, from host models to the bytes the
//! aircraft parses.
//!
//! Owns: quantisation (CKM → u8 tiles, float actor → int8 with per-channel requantisation;
//! [`quantise`]), package assembly from a CKM, routes, limits and an actor ([`build`]), and
//! operator keys and package signatures ([`signing`]).
//!
//! May depend on: `ckmfly-shared` (the schema and encoder), `ckmfly-firmware` (the parser
//! every package passes before it is written), `ckmfly-radio` (maps) and `ckmfly-types` (the
//! routes a package carries). Not the router, and no learning framework.

pub mod build;
pub mod quantise;
pub mod signing;
