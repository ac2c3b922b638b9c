//! `ckmfly-report`: what people read: figures (plotters, the only crate that draws); the
//! statistics of tables (means with 95 % intervals) are `ckmfly-types`', re-exported as
//! [`stats`].
//!
//! Owns: where figures go and how text is drawn ([`render`]: PNG or SVG, an embedded font),
//! map figures ([`figure`]), learning curves ([`curve`]), the demo's figures
//! ([`demo_figure`]), the plan comparison's figures ([`plan_figure`]), the routing figure
//! ([`route_figure`]) and [`stats`]. Every figure function takes the plain data it draws.
//!
//! May depend on: `ckmfly-radio` (maps as figure backgrounds) and `ckmfly-types`. The stages
//! above the learned ones draw through it (the demo, the evaluations, the CLI's learning
//! curves); `ckm` and `route` do not (their training writes curve data).

pub mod curve;
pub mod demo_figure;
pub mod figure;
pub mod plan_figure;
pub mod render;
pub mod route_figure;
/// Means with their intervals: `ckmfly_types::stats`, shared with the stages that score.
pub use ckmfly_types::stats;
