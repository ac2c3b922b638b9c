//! Channel knowledge maps: measurement logs and time accumulation.

pub mod accumulate;
pub mod log;

pub use accumulate::Accumulator;
pub use log::{Measurement, read_log, write_log};
