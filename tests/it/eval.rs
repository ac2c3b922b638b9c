//! `ckmfly-eval`'s own tests, one module per source file, against its public API (in this
//! binary rather than a unit-test binary of their own: BENCHMARKS.md, "Build times").

mod path_bound;
mod plan_eval;
mod route_eval;
mod survey_eval;
