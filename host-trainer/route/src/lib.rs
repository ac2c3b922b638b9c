//! `ckmfly-route`: splitting targets between UAVs, ordering each UAV's targets and the shortest
//! legs between them, in the order of the pipeline: [`kmeans`] partition, [`graph`] features
//! over a CKM, [`objective`], solvers ([`three_opt`], [`ils`], [`exact`]; the learned one behind
//! [`plan::LearnedOrdering`], in `ckmfly-gat`), [`plan`] to pick one and route a mission, leg
//! planning ([`astar`], [`comm_astar`], [`legs`]), targets ([`targets`]), the random
//! [`instances`] routing is trained and evaluated on, and [`tsplib`] files for checking against
//! published instances. The leg fronts and P0 over them (the default planner) are
//! `ckmfly-fronts`, which builds on these solvers.
//!
//! May depend on: `ckmfly-radio` (maps), `ckmfly-types` (the [`legs::Route`] it plans) and
//! `ckmfly-shared`. Not on the CKM stage (routing works over any map), not on `ckmfly-report`,
//! and no learning framework: the GAT is `ckmfly-gat`, which implements
//! [`plan::LearnedOrdering`].

pub mod astar;
pub mod comm_astar;
pub mod error;
pub mod exact;
pub mod graph;
pub mod ils;
pub mod instances;
pub mod kmeans;
pub mod legs;
pub mod makespan;
pub mod objective;
pub mod plan;
pub mod supercover;
pub mod targets;
pub mod three_opt;
pub mod tsp;
pub mod tsplib;

pub use error::RouteError;
