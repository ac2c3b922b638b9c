//! Splitting targets between UAVs and ordering each UAV's targets.

pub mod astar;
pub mod kmeans;
pub mod supercover;
pub mod tsp;
