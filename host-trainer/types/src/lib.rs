//! The types the host's stages meet at, and nothing else: the RSS map on its grid (the radio
//! model writes it, every CKM is one, the HIL scores flights on it), a UAV's route (routing
//! plans it, packaging encodes it, the HIL flies it), and means with their 95 % intervals
//! (every evaluation table), the file errors every stage wraps, a checked confidence level and a scene's identity. A leaf: it depends on `ckmfly-shared` (the formats the aircraft
//! reads) and on no stage, so a stage that needs one of these types pulls in no other stage.
//! `docs/ARCHITECTURE.md` gives the stages and the edges allowed between them.

pub mod file;
pub mod level;
pub mod map;
pub mod route;
pub mod stats;

pub use file::{FileAction, FileError, FileResult};
pub use level::{Confidence, ConfidenceError, SceneId};
pub use map::RadioMap;
pub use route::Route;
pub use stats::Interval;
