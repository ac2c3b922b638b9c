//! `ckmfly-unet`'s own tests, one module per source file, against its public API (in this
//! binary rather than a unit-test binary of their own: BENCHMARKS.md, "Build times").

mod inference;
mod lib_tests;
mod schedule;
mod training;
