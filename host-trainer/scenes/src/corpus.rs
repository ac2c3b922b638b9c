//! The corpus plan: which cities, in which style and split, with which stations and flight
//! altitudes, and the render jobs Sionna RT works through.
//!
//! Written by [`write`] into one folder:
//! - `corpus.json`: the settings, every city (style, seed, split, stations, altitudes, height
//!   statistics) and every render job, in the order they are rendered;
//! - `scenes/<city>/scene.xml` + `meshes/*.ply`: the Sionna RT scenes (regenerable from the
//!   settings, so not kept in the repository);
//! - `<split>/heights/<city>.npy`: the surface-height raster of each city, in the fixtures'
//!   format, shared by all its maps.
//!
//! The renderer (`render/render_corpus.py`) then writes `<split>/<map>.npy` and appends each map
//! to `<split>/meta.json` in the fixtures' format, so a split folder is a fixtures folder.
//!
//! Split by city, never by map: every map of a city (its stations and altitudes share its
//! geometry) is in the city's split, so a model never meets a test city's streets in training.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::SceneError;
use crate::layout::{CityScene, CityStyle, generate};
use crate::mesh::write_scene;
use crate::raster::{surface_heights_m, write_npy};
use crate::station::{Station, StationKind, place};

/// Where a city's maps go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// Training.
    Train,
    /// Validation: where designs, hyper-parameters and checkpoints are chosen.
    Validation,
    /// Test: reported only.
    Test,
}

impl Split {
    /// Every split.
    pub const ALL: [Split; 3] = [Split::Train, Split::Validation, Split::Test];

    /// The split's folder name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Validation => "validation",
            Split::Test => "test",
        }
    }
}

/// The split of the city with this index: cities come in groups of five (one per style), and
/// groups go 14 : 3 : 3 to train, validation and test, so every split holds every style.
pub fn split_of(city_index: usize) -> Split {
    match (city_index / CityStyle::ALL.len()) % 20 {
        0..=13 => Split::Train,
        14..=16 => Split::Validation,
        _ => Split::Test,
    }
}

/// Settings of a corpus (recorded in `corpus.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorpusSettings {
    /// Number of cities.
    pub cities: usize,
    /// Seed of the whole corpus (each city's seed derives from it and its index).
    pub seed: u64,
    /// Stations per city (each rendered at every one of the city's altitudes).
    pub stations_per_city: usize,
    /// Flight altitudes per city, drawn without replacement from `altitude_choices_m`.
    pub altitudes_per_city: usize,
    /// Flight altitudes to draw from (m above ground).
    pub altitude_choices_m: Vec<f64>,
    /// Grid side (cells).
    pub cells: usize,
    /// Cell side (m).
    pub cell_m: f64,
    /// City extent beyond the map on each side (m).
    pub margin_m: f64,
    /// Rays per transmitter.
    pub samples_per_tx: u64,
    /// Largest number of reflections per path (diffraction on as well).
    pub max_depth: u32,
    /// Carrier (Hz).
    pub frequency_hz: f64,
    /// Transmit power (dBm, isotropic antennas).
    pub power_dbm: f64,
}

impl Default for CorpusSettings {
    /// 125 cities × 4 stations × 3 altitudes = 1,500 maps with the fixtures' radio settings.
    fn default() -> Self {
        CorpusSettings {
            cities: 125,
            seed: 20_261_220,
            stations_per_city: 4,
            altitudes_per_city: 3,
            altitude_choices_m: vec![25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0],
            cells: 64,
            cell_m: 8.0,
            margin_m: 64.0,
            samples_per_tx: 4_000_000,
            max_depth: 4,
            frequency_hz: 3.5e9,
            power_dbm: 30.0,
        }
    }
}

impl CorpusSettings {
    /// Checks the settings' ranges.
    pub fn validate(&self) -> Result<(), SceneError> {
        let bad = |what: String| Err(SceneError::Settings(what));
        if self.cities == 0 || self.cities > 10_000 {
            return bad(format!("cities {} is outside 1..=10000", self.cities));
        }
        if self.stations_per_city == 0 || self.stations_per_city > 16 {
            return bad(format!(
                "stations per city {} is outside 1..=16",
                self.stations_per_city
            ));
        }
        if self.altitudes_per_city == 0 || self.altitudes_per_city > self.altitude_choices_m.len() {
            return bad(format!(
                "altitudes per city {} is outside 1..={} (the altitudes to draw from)",
                self.altitudes_per_city,
                self.altitude_choices_m.len()
            ));
        }
        if let Some(a) = self
            .altitude_choices_m
            .iter()
            .find(|a| !(5.0..=300.0).contains(*a))
        {
            return bad(format!("altitude {a} m is outside 5..=300 m"));
        }
        if !(8..=512).contains(&self.cells) || !(1.0..=50.0).contains(&self.cell_m) {
            return bad(format!(
                "grid {} cells of {} m is outside 8..=512 cells of 1..=50 m",
                self.cells, self.cell_m
            ));
        }
        if !(0.0..=500.0).contains(&self.margin_m)
            || self.samples_per_tx < 1000
            || self.max_depth > 10
        {
            return bad("margin, rays or depth out of range".into());
        }
        Ok(())
    }

    /// Side of the map (m).
    pub fn map_size_m(&self) -> f64 {
        self.cells as f64 * self.cell_m
    }
}

/// A city of the corpus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CityEntry {
    /// Name (`city_0007`).
    pub name: String,
    /// Style.
    pub style: CityStyle,
    /// Seed of its layout.
    pub seed: u64,
    /// Split.
    pub split: Split,
    /// Number of buildings (margin included).
    pub buildings: usize,
    /// Height raster, relative to the split folder.
    pub heights_file: String,
    /// Share of the map's cells under a roof.
    pub built_fraction: f64,
    /// Mean and largest roof height over the map's built cells (m).
    pub mean_height_m: f64,
    /// Largest roof height on the map (m).
    pub max_height_m: f64,
    /// Its stations.
    pub stations: Vec<Station>,
    /// Its flight altitudes (m).
    pub altitudes_m: Vec<f64>,
}

/// One map to render.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderJob {
    /// City name.
    pub city: String,
    /// Its split.
    pub split: Split,
    /// The scene, relative to the corpus folder.
    pub scene_xml: String,
    /// The map file, relative to the split folder (`city_0007_s2_h40.npy`).
    pub file: String,
    /// The city's height raster, relative to the split folder.
    pub heights_file: String,
    /// Index of the station in the city's list.
    pub station_index: usize,
    /// The station.
    pub station: Station,
    /// Flight altitude (m).
    pub alt: f64,
}

/// What `corpus.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorpusPlan {
    /// The settings.
    pub settings: CorpusSettings,
    /// Every city.
    pub cities: Vec<CityEntry>,
    /// Every map, in render order.
    pub jobs: Vec<RenderJob>,
}

/// Refuses a plan whose cities are not unique, or whose maps leave their city's split.
pub fn check_disjoint(plan: &CorpusPlan) -> Result<(), SceneError> {
    let mut seen: BTreeMap<&str, Split> = BTreeMap::new();
    for c in &plan.cities {
        if let Some(first) = seen.insert(&c.name, c.split) {
            return Err(SceneError::SplitLeak {
                city: c.name.clone(),
                first: first.name(),
                second: c.split.name(),
            });
        }
    }
    for j in &plan.jobs {
        match seen.get(j.city.as_str()) {
            Some(&s) if s == j.split => {}
            Some(&s) => {
                return Err(SceneError::SplitLeak {
                    city: j.city.clone(),
                    first: s.name(),
                    second: j.split.name(),
                });
            }
            None => {
                return Err(SceneError::Settings(format!(
                    "map {} names an unknown city {}",
                    j.file, j.city
                )));
            }
        }
    }
    Ok(())
}

/// Station kinds of a city, in order: rooftop, street, mast, then round again.
const KIND_CYCLE: [StationKind; 4] = [
    StationKind::Rooftop,
    StationKind::Street,
    StationKind::Mast,
    StationKind::Street,
];

/// The city with index `i` and its entry (no files written).
pub fn city(settings: &CorpusSettings, i: usize) -> Result<(CityScene, CityEntry), SceneError> {
    let style = CityStyle::ALL[i % CityStyle::ALL.len()];
    let seed = settings.seed.wrapping_mul(1_000_003).wrapping_add(i as u64);
    let name = format!("city_{i:04}");
    let scene = generate(&name, style, seed, settings.map_size_m(), settings.margin_m);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5741_7469_6f6e);
    let mut stations = Vec::with_capacity(settings.stations_per_city);
    for k in 0..settings.stations_per_city {
        let kind = KIND_CYCLE[k % KIND_CYCLE.len()];
        // A dense old town may have no open ground for a mast: a street cell stands in, and
        // the station's kind says what it is.
        let station = match place(&scene, kind, &mut rng) {
            Err(SceneError::NoStationSite { .. }) if kind == StationKind::Mast => {
                place(&scene, StationKind::Street, &mut rng)?
            }
            other => other?,
        };
        stations.push(station);
    }
    let mut altitudes_m = settings.altitude_choices_m.clone();
    altitudes_m.shuffle(&mut rng);
    altitudes_m.truncate(settings.altitudes_per_city);
    altitudes_m.sort_by(f64::total_cmp);
    let heights = surface_heights_m(&scene, settings.cells);
    let built: Vec<f64> = heights
        .iter()
        .filter(|h| **h > 0.0)
        .map(|h| *h as f64)
        .collect();
    let entry = CityEntry {
        name: name.clone(),
        style,
        seed,
        split: split_of(i),
        buildings: scene.buildings.len(),
        heights_file: format!("heights/{name}.npy"),
        built_fraction: built.len() as f64 / heights.len() as f64,
        mean_height_m: if built.is_empty() {
            0.0
        } else {
            built.iter().sum::<f64>() / built.len() as f64
        },
        max_height_m: built.iter().copied().fold(0.0, f64::max),
        stations,
        altitudes_m,
    };
    Ok((scene, entry))
}

/// The plan of a corpus: every city and every job, jobs ordered so that each split advances
/// at the same pace (a corpus cut short still has all three splits).
pub fn plan(settings: &CorpusSettings) -> Result<(CorpusPlan, Vec<CityScene>), SceneError> {
    settings.validate()?;
    let mut scenes = Vec::with_capacity(settings.cities);
    let mut cities = Vec::with_capacity(settings.cities);
    for i in 0..settings.cities {
        let (scene, entry) = city(settings, i)?;
        scenes.push(scene);
        cities.push(entry);
    }
    // Render order: by each city's rank within its split, as a fraction of the split's size.
    let mut count: BTreeMap<Split, usize> = BTreeMap::new();
    let ranks: Vec<(usize, usize)> = cities
        .iter()
        .map(|c| {
            let n = count.entry(c.split).or_default();
            *n += 1;
            (*n - 1, c.split as usize)
        })
        .collect();
    let mut order: Vec<usize> = (0..cities.len()).collect();
    order.sort_by(|&a, &b| {
        let frac = |i: usize| (ranks[i].0 as f64 + 0.5) / count[&cities[i].split] as f64;
        frac(a)
            .total_cmp(&frac(b))
            .then(ranks[a].1.cmp(&ranks[b].1))
    });
    let jobs = order
        .iter()
        .flat_map(|&i| {
            let c = &cities[i];
            c.stations.iter().enumerate().flat_map(move |(s, station)| {
                c.altitudes_m.iter().map(move |&alt| RenderJob {
                    city: c.name.clone(),
                    split: c.split,
                    scene_xml: format!("scenes/{}/scene.xml", c.name),
                    file: format!("{}_s{s}_h{alt:.0}.npy", c.name),
                    heights_file: c.heights_file.clone(),
                    station_index: s,
                    station: *station,
                    alt,
                })
            })
        })
        .collect();
    let plan = CorpusPlan {
        settings: settings.clone(),
        cities,
        jobs,
    };
    check_disjoint(&plan)?;
    Ok((plan, scenes))
}

/// Writes the corpus plan, scenes and height rasters into `out` (a new folder, or an existing
/// one with `force`), whole or not at all: everything is written beside it first and moved into
/// place at the end.
pub fn write(settings: &CorpusSettings, out: &Path, force: bool) -> Result<CorpusPlan, SceneError> {
    if out.exists() && !force {
        return Err(SceneError::OutputExists(out.to_owned()));
    }
    let (plan, scenes) = plan(settings)?;
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(SceneError::io(parent))?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "corpus".into());
    let staging: PathBuf = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let result = (|| {
        for split in Split::ALL {
            let d = staging.join(split.name()).join("heights");
            std::fs::create_dir_all(&d).map_err(SceneError::io(&d))?;
        }
        for (scene, entry) in scenes.iter().zip(&plan.cities) {
            write_scene(scene, &staging.join("scenes").join(&entry.name), 100.0)?;
            let heights = surface_heights_m(scene, settings.cells);
            write_npy(
                &staging.join(entry.split.name()).join(&entry.heights_file),
                &heights,
                settings.cells,
            )?;
        }
        let json = serde_json::to_vec_pretty(&plan).expect("the plan serialises");
        let file = staging.join("corpus.json");
        std::fs::write(&file, json).map_err(SceneError::io(&file))
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(SceneError::io(out))?;
    }
    std::fs::rename(&staging, out).map_err(SceneError::io(out))?;
    Ok(plan)
}

/// Writes the scenes of an existing corpus again (`scenes/` is not kept in the repository), from
/// the settings its `corpus.json` records, after checking that they regenerate every city as
/// recorded; rendered maps, rasters and the plan are left untouched.
pub fn write_scenes(dir: &Path) -> Result<usize, SceneError> {
    let plan = read_plan(dir)?;
    for (i, entry) in plan.cities.iter().enumerate() {
        let scene = regenerate(&plan, i).map_err(|e| match e {
            SceneError::Settings(what) => {
                SceneError::Settings(format!("{}: {what}", dir.join("corpus.json").display()))
            }
            other => other,
        })?;
        write_scene(&scene, &dir.join("scenes").join(&entry.name), 100.0)?;
    }
    Ok(plan.cities.len())
}

/// The scene of the plan's city `index`, regenerated from the plan's settings, after checking
/// that it is the city the plan records (name, style, every station) and that every station
/// obeys the placement rules.
pub fn regenerate(plan: &CorpusPlan, index: usize) -> Result<CityScene, SceneError> {
    let entry = plan.cities.get(index).ok_or_else(|| {
        SceneError::Settings(format!(
            "city index {index}: the plan has {} cities",
            plan.cities.len()
        ))
    })?;
    let (scene, regenerated) = city(&plan.settings, index)?;
    let same_stations = regenerated.stations.len() == entry.stations.len()
        && regenerated
            .stations
            .iter()
            .zip(&entry.stations)
            .all(|(a, b)| {
                a.kind == b.kind && (0..3).all(|k| (a.position_m[k] - b.position_m[k]).abs() < 1e-6)
            });
    if regenerated.name != entry.name || regenerated.style != entry.style || !same_stations {
        return Err(SceneError::Settings(format!(
            "the recorded settings no longer generate city {} as recorded (generator changed?)",
            entry.name
        )));
    }
    for s in &entry.stations {
        crate::station::validate(&scene, s)?;
    }
    Ok(scene)
}

/// Reads `corpus.json` and checks its split.
pub fn read_plan(dir: &Path) -> Result<CorpusPlan, SceneError> {
    let file = dir.join("corpus.json");
    let bytes = std::fs::read(&file).map_err(SceneError::io(&file))?;
    let plan: CorpusPlan = serde_json::from_slice(&bytes).map_err(|e| SceneError::Unreadable {
        path: file.clone(),
        what: e.to_string(),
    })?;
    check_disjoint(&plan)?;
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> CorpusSettings {
        CorpusSettings {
            cities: 20,
            ..CorpusSettings::default()
        }
    }

    #[test]
    fn the_split_is_by_city_and_every_split_holds_every_style() {
        let settings = CorpusSettings {
            cities: 100,
            ..CorpusSettings::default()
        };
        let mut styles: BTreeMap<Split, Vec<CityStyle>> = BTreeMap::new();
        for i in 0..100 {
            styles
                .entry(split_of(i))
                .or_default()
                .push(CityStyle::ALL[i % 5]);
        }
        assert_eq!(styles[&Split::Train].len(), 70);
        assert_eq!(styles[&Split::Validation].len(), 15);
        assert_eq!(styles[&Split::Test].len(), 15);
        for s in Split::ALL {
            for style in CityStyle::ALL {
                assert!(styles[&s].contains(&style), "{s:?} lacks {style:?}");
            }
        }
        let (plan, _) = plan(&settings).unwrap();
        check_disjoint(&plan).unwrap();
        // The first tenth of the jobs already reaches all three splits.
        let head: std::collections::BTreeSet<Split> = plan.jobs[..plan.jobs.len() / 10]
            .iter()
            .map(|j| j.split)
            .collect();
        assert_eq!(head.len(), 3, "{head:?}");
        for j in &plan.jobs {
            let c = plan.cities.iter().find(|c| c.name == j.city).unwrap();
            assert_eq!(j.split, c.split);
            assert!(j.file.starts_with(&c.name));
        }
    }

    #[test]
    fn a_city_in_two_splits_is_a_leak_refused_by_name() {
        let (mut plan, _) = plan(&small()).unwrap();
        let mut twin = plan.cities[0].clone();
        twin.split = Split::Test;
        plan.cities.push(twin);
        match check_disjoint(&plan) {
            Err(SceneError::SplitLeak { city, .. }) => assert_eq!(city, "city_0000"),
            other => panic!("expected SplitLeak, got {other:?}"),
        }
        let (mut plan, _) = super::plan(&small()).unwrap();
        plan.jobs[0].split = Split::Validation;
        assert!(matches!(
            check_disjoint(&plan),
            Err(SceneError::SplitLeak { .. })
        ));
    }

    #[test]
    fn every_city_gets_its_stations_and_altitudes() {
        let settings = CorpusSettings {
            cities: 10,
            ..CorpusSettings::default()
        };
        let (plan, scenes) = plan(&settings).unwrap();
        assert_eq!(plan.jobs.len(), 10 * 4 * 3);
        for (c, scene) in plan.cities.iter().zip(&scenes) {
            assert_eq!(c.stations.len(), 4);
            assert_eq!(c.altitudes_m.len(), 3);
            assert!(
                c.altitudes_m.windows(2).all(|w| w[0] < w[1]),
                "distinct altitudes"
            );
            for s in &c.stations {
                crate::station::validate(scene, s).unwrap();
            }
        }
    }

    #[test]
    fn a_plan_the_settings_no_longer_generate_is_refused() {
        let (mut plan, scenes) = plan(&small()).unwrap();
        assert_eq!(regenerate(&plan, 3).unwrap(), scenes[3]);
        plan.cities[3].stations[1].position_m[0] += 0.5;
        assert!(matches!(regenerate(&plan, 3), Err(SceneError::Settings(_))));
        assert!(matches!(
            regenerate(&plan, 99),
            Err(SceneError::Settings(_))
        ));
    }

    #[test]
    fn settings_out_of_range_are_refused() {
        for s in [
            CorpusSettings {
                cities: 0,
                ..CorpusSettings::default()
            },
            CorpusSettings {
                altitudes_per_city: 9,
                ..CorpusSettings::default()
            },
            CorpusSettings {
                altitude_choices_m: vec![2.0],
                altitudes_per_city: 1,
                ..CorpusSettings::default()
            },
        ] {
            assert!(
                matches!(s.validate(), Err(SceneError::Settings(_))),
                "{s:?}"
            );
        }
    }

    #[test]
    fn writing_a_corpus_lays_out_scenes_rasters_and_plan_and_refuses_to_overwrite() {
        let dir = std::env::temp_dir().join(format!("ckmfly-corpus-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let settings = CorpusSettings {
            cities: 5,
            stations_per_city: 2,
            altitudes_per_city: 2,
            ..CorpusSettings::default()
        };
        let plan = write(&settings, &dir, false).unwrap();
        let read = read_plan(&dir).unwrap();
        assert_eq!((read.cities.len(), read.jobs.len()), (5, 5 * 2 * 2));
        for (a, b) in read.jobs.iter().zip(&plan.jobs) {
            assert_eq!((&a.file, &a.city, a.split), (&b.file, &b.city, b.split));
            let moved = (0..3).map(|k| (a.station.position_m[k] - b.station.position_m[k]).abs());
            assert!(
                moved.fold(0.0, f64::max) < 1e-9,
                "a station moved in the round trip"
            );
        }
        for c in &plan.cities {
            assert!(dir.join("scenes").join(&c.name).join("scene.xml").is_file());
            let h = crate::raster::read_npy(&dir.join(c.split.name()).join(&c.heights_file), 64)
                .unwrap();
            assert_eq!(h.len(), 64 * 64);
        }
        assert!(matches!(
            write(&settings, &dir, false),
            Err(SceneError::OutputExists(_))
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
