//! `ckmfly-mission`: missions an operator flies.
//!
//! Owns: the mission file ([`config`]), planning from logs or a completed CKM to one validated
//! package per UAV ([`plan`]), operator files and flash images (through `ckmfly-operator`), mission scores
//! from HIL runs ([`score`]), the next survey flight for a mission ([`survey`]), the shipped HIL demo assets ([`assets`]), the actors built to
//! break the flight envelope ([`adversaries`]) and the main job
//! ([`demo`]); its errors are [`error::MissionError`], each earlier stage's its own variant.
//!
//! May depend on: every stage before it (`radio`, `report`, `ckm`, `route`, `package`, `sac`)
//! and the flight crates (`shared`, `firmware`, `hil-sim`).
//!
//! Its tests are in `tests/it/mission/` (the workspace's one test binary), against this
//! public API: a unit-test binary here would relink everything below it on every change.

pub mod adversaries;
pub mod assets;
pub mod config;
pub mod demo;
pub mod error;
pub mod plan;
pub mod score;
pub mod survey;

pub use error::MissionError;
