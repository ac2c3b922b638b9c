//! `ckmfly-ckm`: channel knowledge maps, from measurements to a completed map with its spread.
//!
//! Owns: measurement logs ([`log`]) and survey flights ([`survey`]), time accumulation
//! ([`accumulate`], [`build`]), the city's geometry as per-cell features ([`geometry`]),
//! completion (nearest, IDW, kriging in [`complete`]; trend+kriging in [`trend`]; the UNet,
//! diffusion and geometry models in [`diffusion`]), measurement noise ([`measure`]), map
//! statistics ([`stats`]), the evaluation maps ([`cases`]) and scores ([`evaluate`]).
//!
//! May depend on: `ckmfly-radio`, `ckmfly-nn`, `ckmfly-types` and `ckmfly-shared` (not
//! `ckmfly-report`: training writes its curve's data, the CLI draws it).

pub mod accumulate;
pub mod build;
pub mod calibrate;
pub mod cases;
pub mod complete;
pub mod conformal;
pub mod diffusion;
pub mod draws;
pub mod evaluate;
pub mod geometry;
pub mod log;
pub mod measure;
pub mod stats;
pub mod survey;
pub mod trend;

pub use accumulate::Accumulator;
pub use log::{Measurement, read_log, write_log};
