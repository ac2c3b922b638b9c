//! Reports and figures for people.

pub mod ckm_eval;
pub mod curve;
pub mod demo_figure;
pub mod figure;
pub mod plan_eval;
pub mod plan_figure;
pub mod route_eval;
