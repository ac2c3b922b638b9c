//! Host side of ckmfly, in the order of the data flow:
//!
//! - [`radio`]: procedural cities, 3GPP path loss, LoS marching, diffraction, shadowing, and
//!   real ray-traced grids from `.npy`.
//! - [`ckm`]: measurement logs, time accumulation, completion baselines.
//! - [`route`]: K-means clustering and visiting orders.
//! - [`export`]: quantisation (CKM → u8 tiles, actor → int8) and flight packages.
//! - [`report`], figures.

pub mod ckm;
pub mod export;
pub mod radio;
pub mod report;
pub mod route;
