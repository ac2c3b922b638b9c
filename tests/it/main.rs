//! The workspace's cross-crate tests, as one test binary: each module was its own binary, and
//! every binary here links most of the workspace (burn included), so one link instead of eight
//! is most of what a one-line change costs to rebuild (BENCHMARKS.md, "Build times").

mod architecture;
mod ckm_models;
mod ckm_raytraced;
mod end_to_end;
mod eval;
mod eval_maps;
mod fronts;
mod fronts_flight;
mod gat;
mod hil;
mod mission;
mod quantisation;
mod repo;
mod sac;
mod shipped_assets;
mod signature;
mod unet;
