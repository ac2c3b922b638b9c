//! Channel knowledge maps: measurement logs and time accumulation.

pub mod accumulate;
pub mod complete;
pub mod diffusion;
pub mod evaluate;
pub mod log;
pub mod survey;

pub use accumulate::Accumulator;
pub use log::{Measurement, read_log, write_log};
