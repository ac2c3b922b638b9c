//! `ckmfly-gat`: the paper's learned ordering: a graph attention encoder over node features
//! [x, y, k] and edge features [d, k], an attention pointer decoder from the depot, trained with
//! REINFORCE and a greedy-rollout baseline (burn, Flex CPU backend).
//!
//! Owns: the features it sees ([`features`]), the network ([`model`]), its training
//! ([`training`]) and the solver the router calls ([`inference::GatSolver`], which implements
//! `ckmfly_route::plan::LearnedOrdering`).
//!
//! May depend on: `ckmfly-route` (graphs, objectives, training instances), `ckmfly-radio`,
//! `ckmfly-nn` and burn. Only the crates that train or run the GAT depend on it (the CLI's
//! `route` and `train-route`, `eval-route`), so the router and everything that plans links no
//! learning framework through it.
//!
//! Its tests are in `tests/it/gat/` (the workspace's one test binary), against this
//! public API: a unit-test binary here would relink everything below it on every change.

pub mod error;
pub mod features;
pub mod inference;
pub mod model;
pub mod training;

pub use error::GatError;
