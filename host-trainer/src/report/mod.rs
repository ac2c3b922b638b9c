//! Figures for people.

pub mod figure;
