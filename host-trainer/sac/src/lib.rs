//! `ckmfly-sac`: Soft Actor-Critic for the leg-following policy the aircraft flies.
//!
//! May depend on: `ckmfly-radio`, `ckmfly-route` (missions to train on), `ckmfly-package` (the
//! packages it flies through the firmware), `ckmfly-nn`, `ckmfly-report` (learning curves) and
//! the flight crates (`shared`, `firmware`, `hil-sim`).
//!
//! - [`reward`]: the paper's reward terms and their weights (a config file).
//! - [`scenario`]: training and evaluation missions over procedural cities: true map, the
//!   package the aircraft would carry, and the true map the flight is scored on.
//! - [`env`]: vectorised environment over the HIL flight loop (`ckmfly_hil::flight`): the
//!   firmware controller with its envelope, the HIL plant and disturbances; the actor's input
//!   is the firmware's observation over the package's quantised CKM.
//! - [`model`]: tanh-squashed Gaussian actor and twin Q critics (burn).
//! - [`buffer`]: replay buffer.
//! - [`training`]: SAC updates, automatic temperature, checkpoints, learning curve.
//! - [`policy`]: trained actor → float mean network → int8 package actor.
//!
//! Its tests are in `tests/it/sac/` (the workspace's one test binary), against this
//! public API: a unit-test binary here would relink everything below it on every change.

pub mod buffer;
pub mod env;
pub mod error;
pub mod model;
pub mod policy;
pub mod reward;
pub mod scenario;
pub mod training;

pub use error::SacError;

/// First seed of the SAC training cities.
pub const TRAIN_SEED_BASE: u64 = 2_000_000;
/// First seed of the cities that choose hyper-parameters and checkpoints.
pub const VALIDATION_SEED_BASE: u64 = 2_500_000;
/// First seed of the held-out cities `eval-plan` reports on.
pub const TEST_SEED_BASE: u64 = 3_000_000;
