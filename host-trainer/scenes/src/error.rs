//! What can go wrong making a corpus, each case naming the file, city or value.

use std::path::PathBuf;

/// A scene-generator error.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A station's ground position is off the map.
    #[error("station ({x_m:.1}, {y_m:.1}) m is outside the {map_size_m} m × {map_size_m} m map")]
    StationOutsideMap {
        /// x (m, from the map's lower-left corner).
        x_m: f64,
        /// y (m).
        y_m: f64,
        /// Map side (m).
        map_size_m: f64,
    },
    /// A station sits inside a building's volume.
    #[error(
        "station ({x_m:.1}, {y_m:.1}, {z_m:.1}) m is inside building {building} (roof at {roof_m:.1} m)"
    )]
    StationInsideBuilding {
        /// x (m).
        x_m: f64,
        /// y (m).
        y_m: f64,
        /// z (m above ground).
        z_m: f64,
        /// Index of the building in the scene.
        building: usize,
        /// Its roof height (m).
        roof_m: f64,
    },
    /// No cell of the city satisfies a placement rule.
    #[error("city {city}: no site for a {kind} station ({rule})")]
    NoStationSite {
        /// City name.
        city: String,
        /// Station kind asked for.
        kind: &'static str,
        /// The rule that no site met.
        rule: &'static str,
    },
    /// A height raster on another grid than the corpus's.
    #[error("height raster {path}: {rows} × {cols} cells, the corpus grid is {want} × {want}")]
    RasterGrid {
        /// The raster file.
        path: PathBuf,
        /// Its rows.
        rows: u64,
        /// Its columns.
        cols: u64,
        /// The corpus grid's side (cells).
        want: usize,
    },
    /// A city listed in two splits.
    #[error("city {city} is in both the {first} and the {second} split")]
    SplitLeak {
        /// City name.
        city: String,
        /// One split.
        first: &'static str,
        /// The other.
        second: &'static str,
    },
    /// A scene or corpus file that cannot be read as one.
    #[error("{path}: {what}")]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        what: String,
    },
    /// Settings out of their range.
    #[error("corpus settings: {0}")]
    Settings(String),
    /// The output folder exists and replacing it was not asked for.
    #[error("{0} exists: give another folder, or --force to replace it")]
    OutputExists(PathBuf),
    /// A file-system error, with the path it concerns (the cause follows as its source).
    #[error("{path}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

impl SceneError {
    /// Wraps an I/O error with its path.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> SceneError {
        let path = path.into();
        move |source| SceneError::Io { path, source }
    }
}
