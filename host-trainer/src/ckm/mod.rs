//! Channel knowledge maps: measurement logs, time accumulation, completion and its evaluation.

pub mod accumulate;
pub mod build;
pub mod complete;
pub mod diffusion;
pub mod evaluate;
pub mod log;
pub mod measure;
pub mod stats;
pub mod survey;
pub mod trend;

pub use accumulate::Accumulator;
pub use log::{Measurement, read_log, write_log};
