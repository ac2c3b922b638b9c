//! `ckmfly-eval`: the evaluations that make the numbers of BENCHMARKS.md, each over held-out
//! maps.
//!
//! Owns: routing ([`route_eval`]), the plan-and-fly comparison ([`plan_eval`]), the path-level
//! calibration of the plan's statement from its validation runs ([`path_bound`]) and what one
//! more survey flight buys the plan, by its layout ([`survey_eval`]). The map evaluations
//! (completion and the per-cell bound) are `ckmfly-eval-maps`'s.
//!
//! May depend on: every stage of the pipeline (it exercises the whole of it) and the flight
//! crates. Only the CLI depends on it.
//!
//! Its tests are in `tests/it/eval/` (the workspace's one test binary), against this
//! public API: a unit-test binary here would relink everything below it on every change.

pub mod path_bound;
pub mod plan_eval;
pub mod route_eval;
pub mod survey_eval;
