//! Reports and figures for people.

pub mod ckm_eval;
pub mod figure;
