//! `ckmfly-eval-maps`: the evaluations of the radio map that make the numbers of
//! BENCHMARKS.md, each over held-out maps.
//!
//! Owns: CKM completion ([`ckm_eval`], with the map statistics it compares between procedural
//! cities and ray-traced scenes, [`map_stats`]) and its calibrated lower bound
//! ([`bound_eval`]). The plan-and-fly evaluations, which fly missions over these maps, are
//! `ckmfly-eval`'s.
//!
//! May depend on: the map stages (`ckmfly-radio`, `ckmfly-ckm`, the CKM networks of
//! `ckmfly-unet`) and the figures; no flight crate. Only the CLI depends on it.
//!
//! Its tests are in `tests/it/eval_maps/` (the workspace's one test binary), against this
//! public API: a unit-test binary here would relink everything below it on every change.

pub mod bound_eval;
pub mod ckm_eval;
pub mod map_stats;
