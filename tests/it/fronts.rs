//! `ckmfly-fronts`'s own tests, one module per source file, against its public API (in this
//! binary rather than a unit-test binary of their own: BENCHMARKS.md, "Build times").

/// `fronts.rs`: the leg grid and its fronts.
mod legs;
mod mission;
mod p0;
mod promise;
