//! From host models to the flight package.

pub mod demo;
pub mod files;
pub mod package;
pub mod quantise;
