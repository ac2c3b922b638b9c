//! `ckmfly-scenes`: synthetic cities for the ray tracer, the source of the ray-traced corpus the
//! completion model learns the physics of cities from.
//!
//! Owns: city layouts of several styles ([`layout`]), their Mitsuba XML + PLY scenes
//! ([`mesh`]), surface-height rasters on the map grid ([`raster`]), base-station placement
//! rules ([`station`]) and the corpus plan: cities, stations, altitudes, render jobs and the
//! split by city ([`corpus`]). Rendering itself is Sionna RT's (`render/render_corpus.py`).
//!
//! May depend on: nothing of ckmfly. It is a leaf so the generator builds in seconds and the
//! corpus can be regenerated without the learned stack.

pub mod corpus;
pub mod error;
pub mod layout;
pub mod mesh;
pub mod raster;
pub mod station;

pub use corpus::{CorpusSettings, Split};
pub use error::SceneError;
pub use layout::{Building, CityScene, CityStyle};
pub use station::{Station, StationKind};
