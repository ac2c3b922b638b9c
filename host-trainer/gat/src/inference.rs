//! Loading a trained GAT and ordering graphs with it: greedy decoding, or the best of several
//! sampled tours under the objective.

use ckmfly_nn::ModelError;
use std::path::Path;

use burn::config::Config;
use burn::tensor::Device;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use ckmfly_route::graph::MissionGraph;
use ckmfly_route::objective::{Objective, TourCost};
use ckmfly_route::plan::LearnedOrdering;

use crate::features::feature_batch;
use crate::model::{Decode, Gat};
use crate::training::{GatTrainingConfig, load_weights};

/// Where the shipped weights live, relative to the workspace root.
pub const DEFAULT_MODEL_DIR: &str = "models/route-gat";

/// A trained network ready for inference (CPU, no autodiff).
pub struct GatSolver {
    net: Gat,
    /// The settings it was trained with.
    pub config: GatTrainingConfig,
    device: Device,
}

impl GatSolver {
    /// Loads `dir/config.json` and `dir/model.safetensors`.
    pub fn load(dir: &Path) -> Result<Self, ModelError> {
        let config_path = dir.join("config.json");
        let config = GatTrainingConfig::load(&config_path).map_err(|e| {
            let hint = format!("train with `ckmfly train-route --out {}`", dir.display());
            ModelError::config(config_path.clone(), e, Some(hint))
        })?;
        let device = Device::flex();
        let net = load_weights(&config.model, &dir.join("model.safetensors"), &device)?;
        Ok(GatSolver {
            net,
            config,
            device,
        })
    }

    /// Wraps an in-memory network.
    pub fn from_network(net: Gat, config: GatTrainingConfig) -> Self {
        GatSolver {
            net,
            config,
            device: Device::flex(),
        }
    }
}

/// What the router asks of the GAT (`ckmfly_route::plan::LearnedOrdering`).
impl LearnedOrdering for GatSolver {
    /// Greedy tour of `graph` (node 0 first).
    fn greedy(&self, graph: &MissionGraph, objective: Objective) -> Vec<usize> {
        if graph.len() < 3 {
            return (0..graph.len()).collect();
        }
        let features = feature_batch(std::slice::from_ref(graph), &[objective]);
        let (mut tours, _) =
            self.net
                .rollout::<ChaCha8Rng>(&features, Decode::Greedy, &self.device);
        tours.pop().unwrap_or_default()
    }

    /// Best of `samples` sampled tours under `objective` (one batch), seeded.
    fn best_of_samples(
        &self,
        graph: &MissionGraph,
        objective: Objective,
        samples: usize,
        seed: u64,
    ) -> Vec<usize> {
        if graph.len() < 3 || samples == 0 {
            return (0..graph.len()).collect();
        }
        let graphs = vec![graph.clone(); samples];
        let features = feature_batch(&graphs, &vec![objective; samples]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (tours, _) = self
            .net
            .rollout(&features, Decode::Sample(&mut rng), &self.device);
        let cost = TourCost::new(graph, objective);
        tours
            .into_iter()
            .min_by(|a, b| cost.value(a).total_cmp(&cost.value(b)))
            .unwrap_or_default()
    }
}
