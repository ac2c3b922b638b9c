//! Radio environment: where the signal is, and where the UAV may fly.

pub mod city;
pub mod diffraction;
pub mod los;
pub mod map;
pub mod npy;
pub mod pathloss;
pub mod shadowing;

pub use city::{BaseStation, City, CityConfig};
pub use map::{RadioConfig, RadioMap};
