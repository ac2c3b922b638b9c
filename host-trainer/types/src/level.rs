//! Checked values that cross stages as plain numbers would otherwise: the confidence level a
//! lower bound is asked to hold at, and which scene a map comes from.

use std::fmt;

use serde::{Deserialize, Serialize};

/// A confidence level in (0.5, 0.999), checked once where it enters (a flag, a mission file)
/// so every stage that takes one can rely on it.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct Confidence(f64);

/// A confidence level outside [`Confidence::RANGE`] (NaN included).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("confidence {0}: must lie in (0.5, 0.999)")]
pub struct ConfidenceError(pub f64);

impl Confidence {
    /// The open interval a level may lie in: above a median, below what a few hundred
    /// calibration scores can support.
    pub const RANGE: (f64, f64) = (0.5, 0.999);

    /// `level`, refused outside [`Self::RANGE`].
    pub fn new(level: f64) -> Result<Self, ConfidenceError> {
        let (lo, hi) = Self::RANGE;
        if level > lo && level < hi {
            Ok(Confidence(level))
        } else {
            Err(ConfidenceError(level))
        }
    }

    /// The level, in (0.5, 0.999).
    pub fn get(self) -> f64 {
        self.0
    }
}

impl TryFrom<f64> for Confidence {
    type Error = ConfidenceError;
    fn try_from(level: f64) -> Result<Self, ConfidenceError> {
        Confidence::new(level)
    }
}

impl From<Confidence> for f64 {
    fn from(c: Confidence) -> f64 {
        c.0
    }
}

impl fmt::Display for Confidence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// Where a map comes from: a procedural city of the project's own radio model, or a
/// ray-traced scene by name (`etoile`, `florence`: the part of a fixture's file name before its
/// first `_`). Evaluations split and select by it, so it is a type, not a string compared to
/// "procedural".
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SceneId {
    /// A procedural city.
    Procedural,
    /// A ray-traced scene.
    RayTraced(String),
}

impl SceneId {
    /// Whether this is a procedural city.
    pub fn is_procedural(&self) -> bool {
        matches!(self, SceneId::Procedural)
    }

    /// "procedural", or the scene's name.
    pub fn name(&self) -> &str {
        match self {
            SceneId::Procedural => "procedural",
            SceneId::RayTraced(name) => name,
        }
    }

    /// "procedural" or "raytraced", whatever the scene.
    pub fn family(&self) -> &'static str {
        match self {
            SceneId::Procedural => "procedural",
            SceneId::RayTraced(_) => "raytraced",
        }
    }

    /// Whether this is the ray-traced scene `name` (a selection scene given by flag).
    pub fn is_scene(&self, name: &str) -> bool {
        matches!(self, SceneId::RayTraced(scene) if scene == name)
    }
}

impl fmt::Display for SceneId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_confidence_is_checked_where_it_enters() {
        assert_eq!(Confidence::new(0.95).unwrap().get(), 0.95);
        for refused in [0.5, 0.999, 1.2, f64::NAN] {
            assert!(Confidence::new(refused).is_err(), "{refused}");
        }
        let parsed: Confidence = serde_json::from_str("0.9").unwrap();
        assert_eq!(parsed.get(), 0.9);
        let err = serde_json::from_str::<Confidence>("0.2").unwrap_err();
        assert!(
            err.to_string().contains("must lie in (0.5, 0.999)"),
            "{err}"
        );
        assert_eq!(serde_json::to_string(&parsed).unwrap(), "0.9");
    }

    #[test]
    fn scenes_are_told_apart_by_kind_not_by_a_string() {
        let florence = SceneId::RayTraced("florence".into());
        assert!(!florence.is_procedural() && SceneId::Procedural.is_procedural());
        assert!(florence.is_scene("florence") && !florence.is_scene("etoile"));
        // A ray-traced scene named "procedural" is still a ray-traced scene.
        let odd = SceneId::RayTraced("procedural".into());
        assert!(!odd.is_procedural() && odd.family() == "raytraced");
        assert_eq!(SceneId::Procedural.to_string(), "procedural");
        assert_eq!(florence.to_string(), "florence");
    }
}
