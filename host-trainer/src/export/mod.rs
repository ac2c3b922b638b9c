//! From host models to the flight package.

pub mod demo;
pub mod files;
pub mod operator;
pub mod package;
pub mod quantise;
