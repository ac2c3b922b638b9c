//! `ckmfly-report`: what people read: figures (plotters, the only crate that draws) and the
//! statistics of tables (means with 95 % intervals).
//!
//! Owns: where figures go and how text is drawn ([`render`]: PNG or SVG, an embedded font),
//! map figures ([`figure`]), learning curves ([`curve`]), the demo's figures
//! ([`demo_figure`]), the plan comparison's figures ([`plan_figure`]), the routing figure
//! ([`route_figure`]) and [`stats`]. Every figure function takes the plain data it draws.
//!
//! May depend on: `ckmfly-radio` (maps as figure backgrounds). Every later stage may draw through
//! it (training curves, the demo, the evaluations).

pub mod curve;
pub mod demo_figure;
pub mod figure;
pub mod plan_figure;
pub mod render;
pub mod route_figure;
pub mod stats;
