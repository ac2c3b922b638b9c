//! Building a dense CKM from measurement logs, incrementally: a state file keeps S, C and the
//! logs already folded in (by CRC-64), so a new log updates the map without re-reading old ones,
//! and the same log is never counted twice.

use std::path::Path;

use ckmfly_shared::grid::GridSpec;
use ckmfly_shared::rsslog::{self, RssLog};
use ckmfly_types::file::FileError;
use crc::{CRC_64_ECMA_182, Crc};
use serde::{Deserialize, Serialize};

use crate::accumulate::Accumulator;
use crate::complete::{
    Completed, Completion, InverseDistance, NearestNeighbour, OrdinaryKriging, Sparse,
};
use crate::error::CkmError;
use crate::geometry::LinkGeometry;
use crate::log::parse_log;
use crate::trend::{GeometryTrend, TrendKriging};
use ckmfly_radio::files::write_atomic;

const LOG_CRC: Crc<u64> = Crc::<u64>::new(&CRC_64_ECMA_182);

/// One log folded into the state.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FoldedLog {
    /// File name as given.
    pub path: String,
    /// CRC-64/ECMA-182 of its bytes.
    pub crc64: u64,
    /// Samples it held.
    pub samples: usize,
    /// An aircraft's flight RSS log (else a measurement CSV). States written before this
    /// field read as CSV.
    #[serde(default)]
    pub flight: bool,
}

/// Version of the state file layout; a file of another version is refused, not misread.
pub const STATE_VERSION: u32 = 1;

/// Everything accumulated so far (saved as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CkmState {
    /// [`STATE_VERSION`] of the writer (files before versioning have none and are refused).
    pub version: u32,
    /// S, C and the grid.
    pub accumulator: Accumulator,
    /// Logs folded in, oldest first.
    pub logs: Vec<FoldedLog>,
}

impl CkmState {
    /// Empty state on `grid`.
    pub fn new(grid: GridSpec) -> Self {
        CkmState {
            version: STATE_VERSION,
            accumulator: Accumulator::new(grid),
            logs: Vec::new(),
        }
    }

    /// Loads a state file, or starts empty on `grid` if there is none. A file on another grid
    /// is refused.
    pub fn open(path: &Path, grid: GridSpec) -> Result<Self, CkmError> {
        if !path.exists() {
            return Ok(Self::new(grid));
        }
        let bytes = ckmfly_types::file::read(path)?;
        #[derive(Deserialize)]
        struct Versioned {
            version: Option<u32>,
        }
        let not_state = |e: serde_json::Error| CkmError::NotState {
            path: path.to_path_buf(),
            why: e.to_string(),
        };
        let version = serde_json::from_slice::<Versioned>(&bytes)
            .map_err(not_state)?
            .version;
        if version != Some(STATE_VERSION) {
            return Err(CkmError::StateVersion {
                path: path.to_path_buf(),
                found: version,
                expected: STATE_VERSION,
            });
        }
        let state: CkmState = serde_json::from_slice(&bytes).map_err(not_state)?;
        let n = grid.rows as usize * grid.cols as usize;
        if state.accumulator.grid != grid
            || state.accumulator.sum_dbm.len() != n
            || state.accumulator.count.len() != n
        {
            let at = |g: &GridSpec| {
                format!(
                    "a {}×{} grid at ({}, {}) mm",
                    g.rows, g.cols, g.x_min_mm, g.y_min_mm
                )
            };
            return Err(CkmError::GridMismatch {
                path: path.to_path_buf(),
                found: format!("holds {}", at(&state.accumulator.grid)),
                expected: format!("asks for {}", at(&grid)),
            });
        }
        Ok(state)
    }

    /// Folds in the log at `path`: a CSV measurement log (rows outside the grid are errors
    /// naming the line) or an aircraft's flight RSS log (`CKRL`, see
    /// [`ckmfly_shared::rsslog`]), which must be on this state's grid. A log whose bytes were
    /// folded in before is refused, so nothing is counted twice. Returns the samples added.
    pub fn add_log(&mut self, path: &Path) -> Result<usize, CkmError> {
        let bytes = ckmfly_types::file::read(path)?;
        let crc64 = LOG_CRC.checksum(&bytes);
        if let Some(earlier) = self.logs.iter().find(|l| l.crc64 == crc64) {
            return Err(CkmError::AlreadyFolded {
                path: path.to_path_buf(),
                earlier: earlier.path.clone(),
            });
        }
        let flight = bytes.starts_with(&rsslog::MAGIC);
        let samples = if flight {
            self.add_flight_log(path, &bytes)?
        } else {
            let samples = parse_log(&bytes, Some(&self.accumulator.grid)).map_err(|problem| {
                CkmError::SurveyLog {
                    path: path.to_path_buf(),
                    problem,
                }
            })?;
            self.accumulator.add(&samples);
            samples.len()
        };
        self.logs.push(FoldedLog {
            path: path.display().to_string(),
            crc64,
            samples,
            flight,
        });
        Ok(samples)
    }

    /// Checks a flight RSS log against this state's grid, then adds each cell visit with the
    /// weight of its samples (so a visit counts as the samples it averages).
    fn add_flight_log(&mut self, path: &Path, bytes: &[u8]) -> Result<usize, CkmError> {
        let log = RssLog::parse(bytes).map_err(|e| CkmError::FlightLog {
            path: path.to_path_buf(),
            why: format!("rejected: {e}"),
        })?;
        let (got, want) = (log.header.grid, self.accumulator.grid);
        if got != want {
            let span = |g: &GridSpec| {
                format!(
                    "{}×{} grid from ({}, {}) to ({}, {}) mm",
                    g.rows, g.cols, g.x_min_mm, g.y_min_mm, g.x_max_mm, g.y_max_mm
                )
            };
            return Err(CkmError::FlightLog {
                path: path.to_path_buf(),
                why: format!(
                    "logged on a {}, the CKM state is a {}: fly a package built from this CKM",
                    span(&got),
                    span(&want)
                ),
            });
        }
        let mut samples = 0;
        for r in log.records() {
            let n = r.samples as u32;
            self.accumulator
                .add_mean(r.cell as usize, r.rss_cdbm as f64 / 100.0, n);
            samples += n as usize;
        }
        Ok(samples)
    }

    /// Writes the state atomically.
    pub fn save(&self, path: &Path) -> Result<(), FileError> {
        let json = serde_json::to_string(self).expect("a CKM state serialises to JSON");
        write_atomic(path, json.as_bytes())
    }
}

/// The completion methods by name, as a mission file or the command line gives them.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum CompletionMethod {
    /// The geometry model with the city's heights and stations, else diffusion.
    #[default]
    Auto,
    /// Nearest observed cell.
    Nearest,
    /// Inverse-distance weighting (power 2).
    Idw,
    /// Ordinary kriging.
    Kriging,
    /// Regression UNet.
    Regression,
    /// Conditional diffusion, DDIM-20.
    Diffusion,
    /// Distance + line-of-sight trend from the heights and stations, plus kriged residuals.
    TrendKriging,
    /// Trend+kriging corrected by the geometry UNet (heights, stations; models/ckm-geo2).
    GeoUnet,
}

impl CompletionMethod {
    /// The method chosen on the validation split (validation seeds and the `etoile` scene, see
    /// BENCHMARKS.md) when the city's geometry is given.
    pub const BEST_WITH_GEOMETRY: CompletionMethod = CompletionMethod::GeoUnet;

    /// The method `Auto` stands for: [`Self::BEST_WITH_GEOMETRY`] with the city's geometry,
    /// else the diffusion model (the only one with a spread for the lower bound). Other methods
    /// stand for themselves.
    pub fn resolve(self, has_geometry: bool) -> CompletionMethod {
        match (self, has_geometry) {
            (CompletionMethod::Auto, true) => Self::BEST_WITH_GEOMETRY,
            (CompletionMethod::Auto, false) => CompletionMethod::Diffusion,
            (other, _) => other,
        }
    }

    /// Whether the method needs the city's heights and stations.
    pub fn needs_geometry(self) -> bool {
        matches!(
            self,
            CompletionMethod::GeoUnet | CompletionMethod::TrendKriging
        )
    }

    /// The training folder a learned method loads by default (relative to the working folder).
    pub fn default_model_dir(self) -> Option<&'static str> {
        match self {
            CompletionMethod::Regression => Some("models/ckm-regression"),
            CompletionMethod::Diffusion | CompletionMethod::Auto => Some("models/ckm-diffusion"),
            CompletionMethod::GeoUnet => Some("models/ckm-geo2"),
            _ => None,
        }
    }
}

/// A trained completion network, loaded: what `ckmfly-unet` gives the stage (the stage itself
/// links no learning framework).
pub trait NetworkCompletion: Send + Sync {
    /// Refuses a grid whose cells differ from the network's training maps'.
    fn check_cell_m(&self, cell_m: f64) -> Result<(), CkmError>;
    /// Completes `sparse` with the network's mean and spread.
    fn complete(&self, sparse: &Sparse<'_>) -> Result<Completed, CkmError>;
}

/// Loads the network a learned method names: `ckmfly_unet::Networks` in the product; a build
/// without networks hands [`NoNetworks`].
pub trait CompletionNetworks: Sync {
    /// The network of `method` (regression, diffusion or geo-unet) from training folder `dir`;
    /// diffusion draws `samples` with `seed`; geo-unet completes on `geometry`'s grid. The
    /// backend's own error comes back boxed in [`CkmError::Network`], with the method and
    /// folder.
    fn load(
        &self,
        method: CompletionMethod,
        dir: &Path,
        samples: usize,
        seed: u64,
        geometry: Option<&LinkGeometry>,
    ) -> Result<Box<dyn NetworkCompletion>, CkmError>;
}

/// No networks: the classical methods only; a learned method is refused by name.
pub struct NoNetworks;

impl CompletionNetworks for NoNetworks {
    fn load(
        &self,
        method: CompletionMethod,
        dir: &Path,
        _samples: usize,
        _seed: u64,
        _geometry: Option<&LinkGeometry>,
    ) -> Result<Box<dyn NetworkCompletion>, CkmError> {
        Err(CkmError::NoNetworks {
            method: method.to_string(),
            dir: dir.to_path_buf(),
        })
    }
}

/// A completion method with or without a spread.
pub enum Completer {
    /// Classical method (its spread: the kriging deviation, else 0).
    Classical(Box<dyn Completion>),
    /// A trained network (regression, diffusion, geometry model) with its spread.
    Network(Box<dyn NetworkCompletion>),
}

impl Completer {
    /// `method` (resolved against the geometry given), loading its weights through `networks`
    /// from `model` or the method's default folder; learned methods draw `samples` with `seed`.
    pub fn for_method(
        method: CompletionMethod,
        model: Option<&Path>,
        samples: usize,
        seed: u64,
        geometry: Option<&LinkGeometry>,
        networks: &dyn CompletionNetworks,
    ) -> Result<Completer, CkmError> {
        let method = method.resolve(geometry.is_some());
        let needs_geometry = || {
            geometry.ok_or_else(|| CkmError::NeedsGeometry {
                method: method.to_string(),
            })
        };
        Ok(match method {
            CompletionMethod::TrendKriging => Completer::Classical(Box::new(GeometryTrend {
                trend: TrendKriging {
                    kriging: OrdinaryKriging { max_points: 600 },
                },
                links: needs_geometry()?.cell_links(),
            })),
            CompletionMethod::Nearest => Completer::Classical(Box::new(NearestNeighbour)),
            CompletionMethod::Idw => Completer::Classical(Box::new(InverseDistance { power: 2.0 })),
            CompletionMethod::Kriging => {
                Completer::Classical(Box::new(OrdinaryKriging { max_points: 600 }))
            }
            CompletionMethod::GeoUnet
            | CompletionMethod::Regression
            | CompletionMethod::Diffusion
            | CompletionMethod::Auto => {
                let geometry = if method.needs_geometry() {
                    Some(needs_geometry()?)
                } else {
                    None
                };
                // An explicit folder as given, else the shipped one (an error lists where it
                // looked).
                let dir = ckmfly_radio::shipped::resolve(
                    model,
                    method.default_model_dir().unwrap_or_default(),
                )?;
                let net = networks.load(method, &dir, samples.max(1), seed, geometry)?;
                Completer::Network(net)
            }
        })
    }

    /// Refuses a learned model on a grid whose cells differ from its training maps'.
    pub fn check_cell_m(&self, cell_m: f64) -> Result<(), CkmError> {
        match self {
            Completer::Classical(_) => Ok(()),
            Completer::Network(net) => net.check_cell_m(cell_m),
        }
    }

    /// Completes `sparse`.
    pub fn complete(&self, sparse: &Sparse<'_>) -> Result<Completed, CkmError> {
        match self {
            Completer::Classical(method) => {
                let (mean_dbm, std_db) = method.complete_with_std(sparse);
                Ok(Completed { mean_dbm, std_db })
            }
            Completer::Network(net) => net.complete(sparse),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_is_the_geometry_model_only_where_the_geometry_is_given() {
        use CompletionMethod::*;
        assert_eq!(Auto.resolve(true), CompletionMethod::BEST_WITH_GEOMETRY);
        assert_eq!(Auto.resolve(false), Diffusion);
        assert_eq!(Kriging.resolve(true), Kriging);
        // The geometry methods named without the geometry say what is missing.
        for method in [GeoUnet, TrendKriging] {
            let err = Completer::for_method(method, None, 1, 0, None, &NoNetworks)
                .err()
                .unwrap();
            assert!(
                matches!(&err, CkmError::NeedsGeometry { method: m } if *m == method.to_string()),
                "{err}"
            );
        }
        // A learned method without the networks is refused by name, not completed otherwise.
        for method in [Regression, Diffusion] {
            let err = Completer::for_method(
                method,
                Some(Path::new("models/some-net")),
                1,
                0,
                None,
                &NoNetworks,
            )
            .err()
            .unwrap();
            assert!(
                matches!(&err, CkmError::NoNetworks { method: m, dir } if *m == method.to_string() && dir.ends_with("some-net")),
                "{err}"
            );
        }
        assert!(Completer::for_method(Kriging, None, 1, 0, None, &NoNetworks).is_ok());
    }

    #[test]
    fn completion_methods_parse_by_their_kebab_names() {
        assert_eq!(
            "geo-unet".parse::<CompletionMethod>().unwrap(),
            CompletionMethod::GeoUnet
        );
        assert_eq!(CompletionMethod::TrendKriging.to_string(), "trend-kriging");
        assert!("krigging".parse::<CompletionMethod>().is_err());
    }
    use crate::complete::InverseDistance;
    use crate::error::LogProblem;
    use crate::log::{Measurement, write_log};

    #[test]
    fn a_state_file_of_another_version_is_refused() {
        let dir = std::env::temp_dir().join(format!("ckmfly-state-v-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("state.json");
        let grid = GridSpec::square_cells(0, 0, 4, 4, 8_000);
        CkmState::new(grid).save(&path).unwrap();
        assert!(CkmState::open(&path, grid).is_ok());
        // A file from before versioning: the same JSON without the field.
        let mut value: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        value.as_object_mut().unwrap().remove("version");
        std::fs::write(&path, serde_json::to_vec(&value).unwrap()).unwrap();
        let err = CkmState::open(&path, grid).unwrap_err();
        assert!(
            matches!(err, CkmError::StateVersion { found: None, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("version none"), "{err}");
        value["version"] = serde_json::json!(STATE_VERSION + 1);
        std::fs::write(&path, serde_json::to_vec(&value).unwrap()).unwrap();
        let err = CkmState::open(&path, grid).unwrap_err();
        assert!(
            matches!(err, CkmError::StateVersion { found: Some(v), .. } if v == STATE_VERSION + 1),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn sample(x_m: f64, y_m: f64, rss_dbm: f64) -> Measurement {
        Measurement {
            time_s: 0.0,
            receiver: 1,
            x_m,
            y_m,
            rss_dbm,
        }
    }

    #[test]
    fn logs_fold_in_once_and_the_state_survives_a_reload() {
        let dir = std::env::temp_dir().join(format!("ckmfly-build-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let grid = GridSpec::square_cells(0, 0, 4, 4, 10_000);
        let (first, second) = (dir.join("a.csv"), dir.join("b.csv"));
        write_log(&first, &[sample(5.0, 5.0, -60.0), sample(6.0, 4.0, -70.0)]).unwrap();
        write_log(
            &second,
            &[sample(5.0, 5.0, -80.0), sample(35.0, 35.0, -90.0)],
        )
        .unwrap();
        let state_path = dir.join("state.json");
        let mut state = CkmState::open(&state_path, grid).unwrap();
        assert_eq!(state.add_log(&first).unwrap(), 2);
        state.save(&state_path).unwrap();
        // A later session adds only the new log.
        let mut state = CkmState::open(&state_path, grid).unwrap();
        assert_eq!(state.add_log(&second).unwrap(), 2);
        let again = state.add_log(&first).unwrap_err();
        assert!(
            matches!(&again, CkmError::AlreadyFolded { path, .. } if *path == first),
            "{again}"
        );
        let k = state.accumulator.k_raw();
        assert_eq!((k[0], k[15]), (-70.0, -90.0)); // (−60 − 70 − 80) / 3 and −90
        assert_eq!(state.accumulator.count[0], 3);
        // The state belongs to its grid.
        let other = GridSpec::square_cells(0, 0, 8, 8, 10_000);
        state.save(&state_path).unwrap();
        let err = CkmState::open(&state_path, other).unwrap_err();
        assert!(matches!(err, CkmError::GridMismatch { .. }), "{err}");
        assert!(
            err.to_string().contains("4×4") && err.to_string().contains("8×8"),
            "{err}"
        );
        // A row off the grid is named by line and nothing is folded in.
        let off = dir.join("off.csv");
        write_log(&off, &[sample(5.0, 5.0, -60.0), sample(500.0, 5.0, -60.0)]).unwrap();
        let err = state.add_log(&off).unwrap_err();
        assert!(
            matches!(&err, CkmError::SurveyLog { path, problem: LogProblem::OffMap { line: 3, .. } } if *path == off),
            "{err}"
        );
        assert_eq!((state.logs.len(), state.accumulator.count[0]), (2, 3));
        let done = Completer::Classical(Box::new(InverseDistance { power: 2.0 }))
            .complete(&Sparse {
                rows: 4,
                cols: 4,
                observed_dbm: &k,
                fill: &[true; 16],
            })
            .unwrap();
        assert!(done.mean_dbm.iter().all(|v| (-90.0..=-70.0).contains(v)));
        assert!(done.std_db.iter().all(|&s| s == 0.0));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
