//! `ckmfly-nn`: the burn plumbing the three trainers (CKM UNet, routing GAT, SAC) share.
//!
//! Owns: the errors the trainers and loaders share ([`error`]), the compute device ([`device`]), reproducible initialisation ([`seeded`]), safetensors weights on disk and the code commit a
//! weights file records ([`weights`]).
//!
//! May depend on: burn, and `ckmfly-types` for the file errors. Nothing of the host pipeline.

pub mod device;
pub mod error;
pub mod seeded;
pub mod weights;

pub use error::ModelError;
