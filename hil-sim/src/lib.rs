//! Host HIL harness: the firmware's controller, unchanged, in a closed loop with a simulated
//! vehicle, wind, GNSS faults and actuator latency, scored on the true f32 CKM.
//!
//! - [`map`]: RSS maps on a grid (f32 dBm, no-fly as non-finite): the truth runs are scored on, loaded from `.npy`.
//! - [`plant`]: second-order point mass with actuator lag and wind drag.
//! - [`disturbance`]: wind (mean + first-order Gauss–Markov turbulence), GNSS noise and dropouts.
//! - [`flight`]: one closed-loop flight, tick by tick (also driven by the SAC trainer).
//! - [`score`]: what a run is set up with ([`score::RunConfig`]) and what it scores
//!   ([`score::RunScore`], failsafe counts).
//! - [`runner`]: one seeded closed-loop run → its score and the recorded trace.
//! - [`campaign`]: Monte-Carlo over seeds and disturbance levels.
//! - [`faults`]: the fault campaign (every fault drawn at once per run) and the failsafe drills.
//! - [`trace`]: the binary sensor/command trace replayed on the Cortex-M4 image.
//! - [`demo`]: the shipped demo scenario.
//! - [`error`]: what the harness refuses ([`HilError`]), by variant.

pub mod campaign;
pub mod demo;
pub mod disturbance;
pub mod error;
pub mod faults;
pub mod flight;
/// The RSS map flights are scored on: `ckmfly_types::map`, where every stage meets it.
pub use ckmfly_types::map;
pub mod panic_sites;
pub mod plant;
pub mod qemu;
pub mod runner;
pub mod score;
pub mod trace;

pub use error::HilError;
