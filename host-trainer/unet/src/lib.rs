//! `ckmfly-unet`: the CKM's learned completion, a small conditional UNet trained as a DDPM
//! denoiser (ε-prediction, T = 1000, DDIM-20 sampling with the measured cells re-imposed at
//! every step), by plain regression (t = 0, the map directly), or as the geometry model that
//! corrects trend+kriging given the city (with an optional spread head).
//!
//! Owns: the network and its config ([`model`]), the noise schedule ([`schedule`]), the seeded,
//! resumable training loop writing weights, config and learning curve into one folder
//! ([`training`]), loading and sampling ([`inference`]), the spread head's parameterisation
//! ([`spread`]) and the diffusion spread's calibration ([`calibration`]). [`Networks`] is what
//! the CKM stage loads a learned method through (`ckmfly_ckm::build::CompletionNetworks`).
//! Files follow burn's example layout.
//!
//! May depend on: `ckmfly-ckm` (the data, the geometry inputs, the trait it implements),
//! `ckmfly-nn`, `ckmfly-radio`. It is where the CKM links burn; nothing below it does.
//!
//! Its tests are in `tests/it/unet/` (the workspace's one test binary), against this
//! public API: a unit-test binary here would relink everything below it on every change.

pub mod calibration;
pub mod error;
pub mod inference;
pub mod model;
pub mod schedule;
pub mod spread;
pub mod training;

pub use error::UnetError;

use std::path::Path;

use ckmfly_ckm::CkmError;
use ckmfly_ckm::build::{CompletionMethod, CompletionNetworks, NetworkCompletion};
use ckmfly_ckm::complete::{Completed, Sparse};
use ckmfly_ckm::geometry::{GeoInputs, LinkGeometry};

use inference::{CkmNet, GEO_VIEWS, Sampler};

/// The shipped networks, as `build-ckm`, `plan`, calibration and the evaluations load them.
pub struct Networks;

impl CompletionNetworks for Networks {
    fn load(
        &self,
        method: CompletionMethod,
        dir: &Path,
        samples: usize,
        seed: u64,
        geometry: Option<&LinkGeometry>,
    ) -> Result<Box<dyn NetworkCompletion>, CkmError> {
        let in_dir = |e: UnetError| CkmError::Network {
            method: method.to_string(),
            dir: dir.to_path_buf(),
            source: Box::new(e),
        };
        // The arguments are checked before the (slow) load.
        Ok(match (method, geometry) {
            (CompletionMethod::GeoUnet, Some(geometry)) => {
                let net = CkmNet::load(dir).map_err(in_dir)?;
                Box::new(GeometryNetwork::new(net, GeoInputs::new(geometry)).map_err(in_dir)?)
            }
            (CompletionMethod::GeoUnet, None) => {
                return Err(CkmError::NeedsGeometry {
                    method: method.to_string(),
                });
            }
            (CompletionMethod::Regression | CompletionMethod::Diffusion, _) => {
                let net = CkmNet::load(dir).map_err(in_dir)?;
                Box::new(SampledNetwork::shipped(net, samples, seed))
            }
            (other, _) => {
                return Err(CkmError::setting(
                    "--method",
                    other,
                    "is not a learned method",
                ));
            }
        })
    }
}

/// The geometry model on one grid's geometry (trend+kriging corrected by the UNet; the spread
/// is its head's, or the kriging deviation of the residuals).
pub struct GeometryNetwork {
    net: CkmNet,
    inputs: GeoInputs,
}

impl GeometryNetwork {
    /// `net` on the grid of `inputs`; refuses a network that is not a geometry model.
    pub fn new(net: CkmNet, inputs: GeoInputs) -> Result<Self, UnetError> {
        if !net.objective.is_geo() {
            return Err(UnetError::Objective {
                found: format!("{:?}", net.objective),
                needs: "geo-unet needs a geometry model (train-ckm --objective geo)",
            });
        }
        Ok(Self { net, inputs })
    }
}

impl NetworkCompletion for GeometryNetwork {
    fn check_cell_m(&self, cell_m: f64) -> Result<(), CkmError> {
        self.net.check_cell_m(cell_m).map_err(backend)
    }
    fn complete(&self, sparse: &Sparse<'_>) -> Result<Completed, CkmError> {
        let (mean_dbm, std_db) = self
            .net
            .complete_geo_with_std(sparse, &self.inputs, GEO_VIEWS)
            .map_err(backend)?;
        Ok(Completed { mean_dbm, std_db })
    }
}

/// A regression or diffusion network; diffusion averages `samples` draws and reports their
/// spread.
pub struct SampledNetwork {
    /// Network.
    pub net: CkmNet,
    /// Sampler (diffusion only).
    pub sampler: Sampler,
    /// Samples (diffusion only).
    pub samples: usize,
    /// Seed of the samples.
    pub seed: u64,
}

impl SampledNetwork {
    /// `net` sampled as `build-ckm` and `plan` sample it: DDIM-20, `samples` draws (at least
    /// one) from `seed`.
    pub fn shipped(net: CkmNet, samples: usize, seed: u64) -> Self {
        Self {
            net,
            sampler: Sampler::Ddim(20),
            samples: samples.max(1),
            seed,
        }
    }
}

impl NetworkCompletion for SampledNetwork {
    fn check_cell_m(&self, cell_m: f64) -> Result<(), CkmError> {
        self.net.check_cell_m(cell_m).map_err(backend)
    }
    fn complete(&self, sparse: &Sparse<'_>) -> Result<Completed, CkmError> {
        self.net
            .complete(sparse, self.sampler, self.samples, self.seed)
            .map_err(backend)
    }
}

/// A network's error as the CKM stage carries it.
fn backend(e: UnetError) -> CkmError {
    CkmError::Backend(Box::new(e))
}
