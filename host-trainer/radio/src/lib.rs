//! `ckmfly-radio`: the radio environment, the first stage of the host pipeline: where the signal
//! is and where the UAV may fly.
//!
//! Owns: procedural cities ([`city`], [`procedural`]), 3GPP path loss ([`pathloss`]), line of
//! sight ([`los`]), knife-edge diffraction ([`diffraction`]), correlated shadowing
//! ([`shadowing`]), the RSS map of a city ([`map`]), `.npy` grids ([`npy`]), ray-tracer speckle
//! and its removal ([`speckle`]), atomic file writes ([`files`]) and the search for the shipped
//! models ([`shipped`]).
//!
//! May depend on: `ckmfly-shared` (grid mapping) and `ckmfly-types` (the one [`RadioMap`] type
//! every stage and the HIL use). Nothing else of the host, and no flight crate.

pub mod city;
pub mod diffraction;
pub mod files;
pub mod los;
pub mod map;
pub mod npy;
pub mod pathloss;
pub mod procedural;
pub mod shadowing;
pub mod shipped;
pub mod speckle;

pub use city::{BaseStation, City, CityConfig};
pub use map::{RadioConfig, RadioMap};
