//! Splitting targets between UAVs and ordering each UAV's targets.

pub mod kmeans;
pub mod tsp;
