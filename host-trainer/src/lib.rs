//! Host side of ckmfly, in the order of the data flow:
//!
//! - [`radio`]: procedural cities, 3GPP path loss, LoS marching, diffraction, shadowing, and
//!   real ray-traced grids from `.npy`.
//! - [`ckm`]: measurement logs, time accumulation, completion baselines.
//! - [`route`]: splitting targets between UAVs (K-means, balanced, makespan-aware) and ordering
//!   them over a CKM (P0 and mean-link objectives; Or-3opt, ILS, Held-Karp, the GAT), TSPLIB.
//! - [`export`]: quantisation (CKM → u8 tiles, actor → int8) and flight packages.
//! - [`report`], figures.

pub mod ckm;
pub mod device;
pub mod export;
pub mod mission;
pub mod radio;
pub mod report;
pub mod route;
pub mod sac;
pub mod weights;
