//! The types the host's stages meet at, and nothing else: the RSS map on its grid (the radio
//! model writes it, every CKM is one, the HIL scores flights on it), a UAV's route (routing
//! plans it, packaging encodes it, the HIL flies it), and means with their 95 % intervals
//! (every evaluation table), and the file errors every stage wraps. A leaf: it depends on `ckmfly-shared` (the formats the aircraft
//! reads) and on no stage, so a stage that needs one of these types pulls in no other stage.
//! `docs/ARCHITECTURE.md` gives the stages and the edges allowed between them.

pub mod file;
pub mod map;
pub mod route;
pub mod stats;

pub use file::{FileAction, FileError, FileResult};
pub use map::RadioMap;
pub use route::Route;
pub use stats::Interval;
