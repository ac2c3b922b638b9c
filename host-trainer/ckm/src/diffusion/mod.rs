//! Learned CKM completion: a small conditional UNet trained either as a DDPM denoiser
//! (ε-prediction, T = 1000, DDIM-20 sampling with measured cells re-imposed at every step) or by
//! plain regression (same network, t = 0, predicts the map directly).
//!
//! Files follow burn's example layout: [`model`] (network + config), [`training`] (seeded,
//! resumable loop writing weights + config + loss curve into one folder), [`inference`]
//! (loading and sampling). [`schedule`] is the noise schedule, [`data`] the synthetic dataset.

pub mod data;
pub mod geo;
pub mod inference;
pub mod model;
pub mod schedule;
pub mod training;
