//! `ckmfly-fronts`: the communication-aware legs and the planner that uses them: per pair of
//! nodes the front of paths trading length against their worst link ([`fronts`]), P0 over the
//! fronts (the order and every leg's corridor solved together, exact in the bottleneck
//! threshold; scenario P0 on joint draws of the map) ([`p0`]), and the whole mission planned
//! that way, UAV by UAV ([`mission`]).
//!
//! May depend on: `ckmfly-route` (partition, graphs, tour solvers, errors), `ckmfly-radio`
//! (maps). No learning framework, no plotting, no flight crate.
//!
//! Its tests are in `tests/it/fronts/` (the workspace's one test binary), against this
//! public API: a unit-test binary here would relink everything below it on every change.

pub mod fronts;
pub mod mission;
pub mod p0;
pub mod promise;
