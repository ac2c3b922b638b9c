//! `ckmfly-nn`: the burn plumbing the three trainers (CKM UNet, routing GAT, SAC) share.
//!
//! Owns: the compute device ([`device`]), reproducible initialisation ([`seeded`]), safetensors weights on disk and the code commit a
//! weights file records ([`weights`]).
//!
//! May depend on: burn. Nothing of the host pipeline.

pub mod device;
pub mod seeded;
pub mod weights;
