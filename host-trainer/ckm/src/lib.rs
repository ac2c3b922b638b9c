//! `ckmfly-ckm`: channel knowledge maps, from measurements to a completed map with its spread.
//!
//! Owns: measurement logs ([`log`]) and survey flights ([`survey`]), time accumulation
//! ([`accumulate`], [`build`]), the city's geometry as per-cell features ([`geometry`]),
//! completion (nearest, IDW, kriging in [`complete`]; trend+kriging in [`trend`]; the learned
//! networks behind [`build::CompletionNetworks`], which `ckmfly-unet` implements), the
//! networks' data (masks and normalisation in [`data`], the geometry model's inputs and
//! training pool in [`geo_pool`]), calibration ([`conformal`], [`calibrate`]), joint draws
//! ([`draws`]), measurement noise ([`measure`]), the evaluation
//! maps ([`cases`]) and scores ([`evaluate`]); its errors are [`error::CkmError`].
//!
//! May depend on: `ckmfly-radio`, `ckmfly-types` and `ckmfly-shared`. Not on burn (the
//! networks are `ckmfly-unet`'s) nor `ckmfly-report` (the CLI draws the figures).

pub mod accumulate;
pub mod build;
pub mod calibrate;
pub mod cases;
pub mod complete;
pub mod conformal;
pub mod data;
pub mod draws;
pub mod error;
pub mod evaluate;
pub mod geo_pool;
pub mod geometry;
pub mod log;
pub mod measure;
pub mod survey;
pub mod trend;

pub use accumulate::Accumulator;
pub use error::CkmError;
pub use log::{Measurement, read_log, write_log};
