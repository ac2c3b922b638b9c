//! The maps completion is evaluated and selected on: procedural cities by seed range (with their
//! geometry) and the ray-traced fixtures in a folder (with theirs where `heights/` is given).

use std::path::Path;

use ckmfly_types::SceneId;
use ckmfly_types::file::{FileAction, FileResult};

use crate::error::CkmError;
use ckmfly_radio::map::RadioMap;
use ckmfly_radio::npy::load_rss_npy;
use ckmfly_radio::procedural::procedural_city;
use ckmfly_radio::speckle::{Truth, despeckle_map};

use crate::data::EVAL_SEED_BASE;
use crate::geometry::LinkGeometry;

/// One map to evaluate on.
pub struct Case {
    /// Name (seed or file).
    pub name: String,
    /// A procedural city, or the ray-traced fixture's scene (`etoile`, `florence`: the part of
    /// the file name before its first `_`).
    pub source: SceneId,
    /// True map.
    pub map: RadioMap,
    /// Surface heights and base stations, where known (every procedural city; fixtures with
    /// `meta.json` and `heights/`).
    pub geometry: Option<LinkGeometry>,
}

impl Case {
    /// "procedural" or "raytraced", whatever the scene.
    pub fn family(&self) -> &'static str {
        self.source.family()
    }
}

/// A ray-traced map of a fixtures folder.
pub struct FixtureMap {
    /// File name.
    pub name: String,
    /// Scene: the part of the file name before its first `_`.
    pub scene: String,
    /// The truth, de-speckled or raw as asked.
    pub map: RadioMap,
    /// Heights and station, where the folder has `heights/`.
    pub geometry: Option<LinkGeometry>,
}

/// Every `.npy` map of a fixtures folder (8 m cells), in file-name order, its truth taken as
/// `truth` says: de-speckled by `ckmfly_radio::speckle` (cells inside buildings at the flight
/// altitude, where the heights are known, never filled), or raw.
pub fn load_fixtures(dir: &Path, truth: Truth) -> Result<Vec<FixtureMap>, CkmError> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .file(FileAction::Listing, dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "npy"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let mut map = load_rss_npy(&path, 8.0)?;
            let name = path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            let geometry = if dir.join("heights").is_dir() {
                Some(LinkGeometry::load_fixture(dir, &name)?)
            } else {
                None
            };
            if truth == Truth::Despeckled {
                let blocked: Option<Vec<bool>> = geometry.as_ref().map(|g| {
                    g.city
                        .heights_m
                        .iter()
                        .map(|h| f64::from(*h) > g.altitude_m)
                        .collect()
                });
                despeckle_map(&mut map, blocked.as_deref());
            }
            let scene = name.split('_').next().unwrap_or("raytraced").to_string();
            Ok(FixtureMap {
                name,
                scene,
                map,
                geometry,
            })
        })
        .collect()
}

/// The cases' sources (procedural, each fixture scene) in order of first appearance.
pub fn sources(cases: &[Case]) -> Vec<&SceneId> {
    let mut sources: Vec<&SceneId> = Vec::new();
    for c in cases {
        if !sources.contains(&&c.source) {
            sources.push(&c.source);
        }
    }
    sources
}

/// Held-out procedural maps and every `.npy` in `fixtures` (8 m cells).
pub fn cases(procedural: usize, fixtures: Option<&Path>) -> Result<Vec<Case>, CkmError> {
    cases_from(EVAL_SEED_BASE, procedural, fixtures)
}

/// [`cases`] with the procedural seeds from `seed_base` (the validation cities' for choices).
pub fn cases_from(
    seed_base: u64,
    procedural: usize,
    fixtures: Option<&Path>,
) -> Result<Vec<Case>, CkmError> {
    cases_with_truth(seed_base, procedural, fixtures, Truth::default())
}

/// [`cases_from`] with the ray-traced truth taken as `truth` says.
pub fn cases_with_truth(
    seed_base: u64,
    procedural: usize,
    fixtures: Option<&Path>,
    truth: Truth,
) -> Result<Vec<Case>, CkmError> {
    let mut out: Vec<Case> = (0..procedural as u64)
        .map(|k| {
            let seed = seed_base + k;
            let (city, radio) = procedural_city(seed);
            Case {
                name: format!("seed {seed}"),
                source: SceneId::Procedural,
                map: ckmfly_radio::map::compute(&city, &radio, seed),
                geometry: Some(LinkGeometry {
                    city,
                    altitude_m: radio.altitude_m,
                }),
            }
        })
        .collect();
    if let Some(dir) = fixtures {
        for f in load_fixtures(dir, truth)? {
            out.push(Case {
                name: f.name,
                source: SceneId::RayTraced(f.scene),
                map: f.map,
                geometry: f.geometry,
            });
        }
    }
    Ok(out)
}
