//! `ckmfly-eval-maps`'s own tests, one module per source file, against its public API (in this
//! binary rather than a unit-test binary of their own: BENCHMARKS.md, "Build times").

mod bound_eval;
mod map_stats;
