//! Reports and figures for people.

pub mod ckm_eval;
pub mod curve;
pub mod figure;
pub mod route_eval;
