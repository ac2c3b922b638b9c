//! Splitting targets between UAVs and ordering each UAV's targets, in the order of the
//! pipeline: [`kmeans`] partition, [`graph`] features over a CKM, [`objective`], solvers
//! ([`three_opt`], [`ils`], [`exact`], [`gat`]), [`plan`] to pick one and route a mission, and
//! [`tsplib`] files for checking against published instances.

pub mod astar;
pub mod comm_astar;
pub mod exact;
pub mod gat;
pub mod graph;
pub mod ils;
pub mod kmeans;
pub mod makespan;
pub mod objective;
pub mod oracle;
pub mod plan;
pub mod supercover;
pub mod targets;
pub mod three_opt;
pub mod tsp;
pub mod tsplib;
