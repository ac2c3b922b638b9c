//! `ckmfly-eval`: the evaluations that make the numbers of BENCHMARKS.md, each over held-out
//! maps.
//!
//! Owns: CKM completion ([`ckm_eval`], with the map statistics it compares between procedural
//! cities and ray-traced scenes, [`map_stats`]), its calibrated lower bound ([`bound_eval`]), routing ([`route_eval`]) the plan-and-fly comparison
//! ([`plan_eval`]) and what one more survey flight buys it, by its layout ([`survey_eval`]).
//!
//! May depend on: every stage of the pipeline (it exercises the whole of it) and the flight
//! crates. Only the CLI depends on it.

pub mod bound_eval;
pub mod ckm_eval;
pub mod map_stats;
pub mod plan_eval;
pub mod route_eval;
pub mod survey_eval;
