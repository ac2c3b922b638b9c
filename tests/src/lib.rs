//! The cross-crate tests live in `tests/it/` (one test binary); this library is empty and has no
//! tests of its own (`test = false` in Cargo.toml).
