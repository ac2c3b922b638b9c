//! The firmware's integration tests, as one test binary (one link for all of them).

mod common;

mod actor_and_controller;
mod hardening;
mod package;
mod rsslog;
