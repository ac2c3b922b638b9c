//! Loading a trained CKM network and completing maps with it.
//!
//! Diffusion sampling re-imposes the measured cells at every step at the current noise level,
//! x_t ← M⊙(√ᾱ_t·K_sparse + √(1−ᾱ_t)·ε) + (1−M)⊙x_t, and the clean values at the end. Several
//! samples run as one batch and give a per-cell mean and spread.

use std::path::Path;

use burn::config::Config;
use burn::tensor::{Device, Tensor, TensorData};
use ckmfly_nn::ModelError;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::UnetError;
use crate::model::Unet;
use crate::schedule::Schedule;
use crate::spread::spread_db;
use crate::training::{Objective, TrainingConfig, load_weights};
use ckmfly_ckm::calibrate::weights_crc64;
use ckmfly_ckm::complete::{Completed, Completion, GeoCompletion, OrdinaryKriging, Sparse};
use ckmfly_ckm::data::{
    RSS_CENTRE_DBM, RSS_SCALE_DB, add_undihedral, condition, denormalise, dihedral,
};
use ckmfly_ckm::geo_pool::{GEO_CHANNELS, GeoObservation};
use ckmfly_ckm::geometry::GeoInputs;

/// How to sample a diffusion model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampler {
    /// Deterministic DDIM (η = 0) with this many steps.
    Ddim(usize),
    /// Ancestral DDPM over all T steps.
    Ddpm,
}

/// Orientations the geometry model runs under before its correction is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeoViews {
    /// The map as given.
    One,
    /// The 8 rotations and reflections of the square (the model is trained under all of them),
    /// turned back and averaged: an ensemble of one network at 8× the inference cost.
    Dihedral,
}

/// The views `build-ckm`, `plan` and `eval-ckm`'s `geo-unet` use, chosen on the validation
/// split: 8 views measured 0.01 dB below one at 2–3.4× the time per map (BENCHMARKS.md,
/// "Geometry-conditioned completion"), so the shipped model runs once.
pub const GEO_VIEWS: GeoViews = GeoViews::One;

/// File beside the weights holding the spread calibration.
pub const CALIBRATION_FILE: &str = "calibration.json";

/// How the sample spread was scaled to match the error on validation cities.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpreadCalibration {
    /// √(Σ error² / Σ spread²) over the unobserved free cells of the validation maps.
    pub spread_scale: f32,
    /// Validation city seeds (disjoint from training and evaluation seeds).
    pub seeds: Vec<u64>,
    /// Observed fractions and mask kinds pooled.
    pub coverages: Vec<f64>,
    /// Samples per map.
    pub samples: usize,
    /// RMSE of the sample mean (dB) and RMS spread before scaling (dB), pooled.
    pub rmse_db: f64,
    /// RMS spread before scaling (dB).
    pub rms_spread_db: f64,
    /// Cells pooled.
    pub cells: usize,
    /// CRC-64/ECMA-182 of the `model.safetensors` the scale was fitted for; loading refuses a
    /// calibration of other weights (files written before this field carry none).
    #[serde(default)]
    pub weights_crc64: Option<u64>,
}

/// A trained network ready for inference (CPU, no autodiff).
#[derive(Clone)]
pub struct CkmNet {
    net: Unet,
    /// What it was trained for.
    pub objective: Objective,
    /// Factor on the sample spread, from `calibration.json` beside the weights (1 without).
    pub spread_scale: f32,
    schedule: Schedule,
    device: Device,
    /// Grid (rows, cols) and cell size (m) of the training maps.
    pub trained_grid: (usize, usize, f64),
}

impl CkmNet {
    /// Loads `config.json` and `model.safetensors` from a training folder, without its
    /// calibration (spread scale 1): what `calibrate-ckm` fits a new calibration on.
    pub fn load_uncalibrated(dir: &Path) -> Result<Self, UnetError> {
        let mut net = Self::load_with(dir, false)?;
        net.spread_scale = 1.0;
        Ok(net)
    }

    /// Loads `config.json` and `model.safetensors` from a training folder, with the spread
    /// scale of `calibration.json` beside them when there is one.
    pub fn load(dir: &Path) -> Result<Self, UnetError> {
        Self::load_with(dir, true)
    }

    fn load_with(dir: &Path, calibrated: bool) -> Result<Self, UnetError> {
        let config_path = dir.join("config.json");
        let config = TrainingConfig::load(&config_path).map_err(|e| {
            let hint = Some("train with `ckmfly train-ckm`".to_string());
            ModelError::config(config_path.clone(), e, hint)
        })?;
        let (code_centre, code_scale) = (f64::from(RSS_CENTRE_DBM), f64::from(RSS_SCALE_DB));
        if config.rss_centre_dbm != code_centre || config.rss_scale_db != code_scale {
            return Err(UnetError::Normalisation {
                path: config_path,
                centre: config.rss_centre_dbm,
                scale: config.rss_scale_db,
                code_centre,
                code_scale,
            });
        }
        let device = Device::flex();
        let net = load_weights(&config.model, &dir.join("model.safetensors"), &device)?;
        let calibration_path = dir.join(CALIBRATION_FILE);
        let spread_scale = if calibrated && calibration_path.exists() {
            Self::spread_scale(dir, &calibration_path)?
        } else {
            1.0
        };
        Ok(CkmNet {
            net,
            objective: config.objective,
            spread_scale,
            schedule: Schedule::default(),
            device,
            trained_grid: (config.grid_rows, config.grid_cols, config.cell_m),
        })
    }

    /// The spread scale of `calibration_path`, refused unless positive and fitted for the
    /// weights in `dir`.
    fn spread_scale(dir: &Path, calibration_path: &Path) -> Result<f32, UnetError> {
        let calibration: SpreadCalibration =
            ckmfly_types::file::read_json(calibration_path, "spread calibration")?;
        let refuse = |what: String| UnetError::Calibration {
            path: calibration_path.to_path_buf(),
            what,
        };
        if !(calibration.spread_scale.is_finite() && calibration.spread_scale > 0.0) {
            return Err(refuse("spread_scale must be a positive number".into()));
        }
        if let Some(want) = calibration.weights_crc64 {
            let got = weights_crc64(&dir.join("model.safetensors"))?;
            if got != want {
                return Err(refuse(format!(
                    "fitted for weights with CRC-64 {want:016x}, model.safetensors has \
                     {got:016x}: run `ckmfly calibrate-ckm --model {}` again",
                    dir.display()
                )));
            }
        }
        Ok(calibration.spread_scale)
    }

    fn tensor(&self, values: Vec<f32>, shape: [usize; 4]) -> Tensor<4> {
        Tensor::from_data(TensorData::new(values, shape), &self.device)
    }

    /// Grid check shared by both entry points: the grid the network was trained on.
    fn grid_of(&self, sparse: &Sparse<'_>) -> Result<(usize, usize), UnetError> {
        let (h, w) = (sparse.rows, sparse.cols);
        let (trained_rows, trained_cols, _) = self.trained_grid;
        if (h, w) != (trained_rows, trained_cols) {
            return Err(UnetError::Grid {
                rows: h,
                cols: w,
                trained_rows,
                trained_cols,
            });
        }
        Ok((h, w))
    }

    /// Refuses a grid of another cell size than the training maps' (the network's filters are
    /// in cells, its physics in metres).
    pub fn check_cell_m(&self, cell_m: f64) -> Result<(), UnetError> {
        let trained_m = self.trained_grid.2;
        if (cell_m - trained_m).abs() >= 1e-6 {
            return Err(UnetError::CellSize { cell_m, trained_m });
        }
        Ok(())
    }

    /// A network output tensor as dBm values.
    fn to_dbm(x: Tensor<4>) -> Result<Vec<f32>, UnetError> {
        let values: Vec<f32> = x
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| ModelError::burn("reading the network's output", e))?;
        Ok(values.into_iter().map(denormalise).collect())
    }

    /// The regression network's own estimate on every cell (dBm), measured cells not re-imposed.
    pub fn regression_output_dbm(&self, sparse: &Sparse<'_>) -> Result<Vec<f32>, UnetError> {
        if self.objective != Objective::Regression {
            return Err(UnetError::Objective {
                found: format!("{:?}", self.objective),
                needs: "regression_output_dbm needs a regression model",
            });
        }
        let (h, w) = self.grid_of(sparse)?;
        let observed: Vec<bool> = sparse.observed_dbm.iter().map(|v| v.is_finite()).collect();
        let cond = self.tensor(
            condition(sparse.observed_dbm, &observed, sparse.fill),
            [1, 3, h, w],
        );
        let zeros = Tensor::zeros([1, 1, h, w], &self.device);
        Self::to_dbm(self.net.forward(
            Tensor::cat(vec![zeros, cond], 1),
            Tensor::zeros([1], &self.device),
        ))
    }

    /// Completes one map. Regression ignores `sampler`, `samples` and `seed`.
    pub fn complete(
        &self,
        sparse: &Sparse<'_>,
        sampler: Sampler,
        samples: usize,
        seed: u64,
    ) -> Result<Completed, UnetError> {
        let (h, w) = self.grid_of(sparse)?;
        let observed: Vec<bool> = sparse.observed_dbm.iter().map(|v| v.is_finite()).collect();
        // `b` draws of every cell, draw-major, in dBm.
        let (draws_dbm, b) = match self.objective {
            Objective::GeoResidual | Objective::GeoSpread => {
                return Err(UnetError::Objective {
                    found: format!("{:?}", self.objective),
                    needs: "a geometry model needs the surface heights and the stations \
                            (`complete_geo`, `--method geo-unet --heights … --station …`)",
                });
            }
            Objective::Regression => (self.regression_output_dbm(sparse)?, 1),
            Objective::Diffusion | Objective::VDiffusion => {
                let b = samples.max(1);
                let cond = condition(sparse.observed_dbm, &observed, sparse.fill);
                let cond_t = self.tensor(cond.repeat(b), [b, 3, h, w]);
                let x = self.sample(cond_t, &cond[..h * w], &observed, b, h, w, sampler, seed);
                (Self::to_dbm(x)?, b)
            }
        };
        let n = h * w;
        let mut mean = vec![f32::NAN; n];
        let mut std = vec![0.0f32; n];
        for i in 0..n {
            if observed[i] {
                mean[i] = sparse.observed_dbm[i];
            } else if sparse.fill[i] {
                let cells: Vec<f32> = (0..b).map(|k| draws_dbm[k * n + i]).collect();
                let m = cells.iter().sum::<f32>() / b as f32;
                mean[i] = m;
                // Unbiased sample variance: with a handful of samples, ÷b understates it.
                let dof = b.saturating_sub(1).max(1) as f32;
                std[i] = self.spread_scale
                    * (cells.iter().map(|v| (v - m).powi(2)).sum::<f32>() / dof).sqrt();
            }
        }
        Ok(Completed {
            mean_dbm: mean,
            std_db: std,
        })
    }

    /// Completes one map with the geometry model: trend+kriging on the measurements, corrected
    /// by the network given the geometry `inputs` of the same grid, under [`GEO_VIEWS`].
    pub fn complete_geo(
        &self,
        sparse: &Sparse<'_>,
        inputs: &GeoInputs,
    ) -> Result<Vec<f32>, UnetError> {
        self.complete_geo_views(sparse, inputs, GEO_VIEWS)
    }

    /// [`CkmNet::complete_geo`] under the given views: with [`GeoViews::Dihedral`] the inputs
    /// are turned by each symmetry of the square (one batch), and the corrections turned back
    /// and averaged.
    pub fn complete_geo_views(
        &self,
        sparse: &Sparse<'_>,
        inputs: &GeoInputs,
        views: GeoViews,
    ) -> Result<Vec<f32>, UnetError> {
        Ok(self.complete_geo_with_std(sparse, inputs, views)?.0)
    }

    /// The geometry model's map and its spread (dB), which the conformal calibration scales per
    /// distance to the data: a spread model's own head on unobserved cells, otherwise (and on
    /// observed cells) the deviation of the trend+kriging it corrects. Under several views the
    /// corrections are averaged and so are the spreads' variances.
    pub fn complete_geo_with_std(
        &self,
        sparse: &Sparse<'_>,
        inputs: &GeoInputs,
        views: GeoViews,
    ) -> Result<(Vec<f32>, Vec<f32>), UnetError> {
        if !self.objective.is_geo() {
            return Err(UnetError::Objective {
                found: format!("{:?}", self.objective),
                needs: "complete_geo needs a geometry model",
            });
        }
        let (h, w) = self.grid_of(sparse)?;
        let n = h * w;
        if inputs.links.len() != n {
            let cells = inputs.links.len();
            return Err(UnetError::GeometryGrid {
                cells,
                rows: h,
                cols: w,
            });
        }
        let obs = GeoObservation::new(sparse, inputs);
        let channels = obs.channels(inputs, sparse.fill, h, w);
        // Rotations and the transpose need a square grid; a rectangular one runs as given.
        let symmetries: Vec<u8> = match views {
            GeoViews::Dihedral if h == w => (0..8).collect(),
            _ => vec![0],
        };
        let batch = symmetries.len();
        let mut x = Vec::with_capacity(batch * channels.len());
        for &k in &symmetries {
            for channel in channels.chunks(n) {
                x.extend(dihedral(channel, h, k));
            }
        }
        let x = self.tensor(x, [batch, GEO_CHANNELS, h, w]);
        let turned: Vec<f32> = self
            .net
            .forward(x, Tensor::zeros([batch], &self.device))
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| ModelError::burn("reading the network's output", e))?;
        let outputs = self.objective.output_channels();
        // The identity view also serves rectangular grids, which the dihedral maps cannot turn.
        let add_back = |view: &[f32], k: u8, sum: &mut [f32]| {
            if k == 0 {
                sum.iter_mut().zip(view).for_each(|(s, v)| *s += v);
            } else {
                add_undihedral(view, h, k, sum);
            }
        };
        // Output o of view v is the chunk v·outputs + o: turned back and averaged over views.
        let mut correction = vec![0.0f32; n];
        let mut variance_db2 = vec![0.0f32; n];
        for (v, &k) in symmetries.iter().enumerate() {
            let at = |o: usize| &turned[(v * outputs + o) * n..(v * outputs + o + 1) * n];
            add_back(at(0), k, &mut correction);
            if outputs == 2 {
                let variance: Vec<f32> = at(1).iter().map(|&r| spread_db(r).powi(2)).collect();
                add_back(&variance, k, &mut variance_db2);
            }
        }
        correction.iter_mut().for_each(|c| *c /= batch as f32);
        let mean = obs.apply(&correction, sparse.fill);
        let std_db = if outputs == 2 {
            (0..n)
                .map(|i| {
                    if obs.observed[i] {
                        obs.std_db[i]
                    } else {
                        (variance_db2[i] / batch as f32).sqrt()
                    }
                })
                .collect()
        } else {
            obs.std_db
        };
        Ok((mean, std_db))
    }

    #[allow(clippy::too_many_arguments)]
    fn sample(
        &self,
        cond: Tensor<4>,
        sparse_norm: &[f32],
        observed: &[bool],
        b: usize,
        h: usize,
        w: usize,
        sampler: Sampler,
        seed: u64,
    ) -> Tensor<4> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = |rng: &mut ChaCha8Rng| -> Tensor<4> {
            let v: Vec<f32> = (0..b * h * w).map(|_| StandardNormal.sample(rng)).collect();
            self.tensor(v, [b, 1, h, w])
        };
        let mask = self.tensor(
            observed
                .iter()
                .map(|&o| f32::from(u8::from(o)))
                .collect::<Vec<_>>()
                .repeat(b),
            [b, 1, h, w],
        );
        let known = self.tensor(sparse_norm.to_vec().repeat(b), [b, 1, h, w]);
        let net = &self.net;
        let device = &self.device;
        reverse_process(
            &self.schedule,
            self.objective,
            sampler,
            known,
            mask,
            |x, t| {
                let t_in = Tensor::<1>::from_floats(vec![t as f32; b].as_slice(), device);
                net.forward(Tensor::cat(vec![x, cond.clone()], 1), t_in)
            },
            || noise(&mut rng),
        )
    }
}

/// The reverse process of the diffusion samplers over any network `predict(x_t, t)` (ε or v by
/// `objective`): measurements re-imposed at the current noise level at every step and clean at
/// the end, x̂₀ clamped to ±4, DDIM (η = 0) or ancestral DDPM. `noise` draws standard normal
/// tensors of x's shape: once for x_T, once per step for the measurements, once per DDPM step.
pub fn reverse_process(
    schedule: &Schedule,
    objective: Objective,
    sampler: Sampler,
    known: Tensor<4>,
    mask: Tensor<4>,
    mut predict: impl FnMut(Tensor<4>, usize) -> Tensor<4>,
    mut noise: impl FnMut() -> Tensor<4>,
) -> Tensor<4> {
    let ab = &schedule.alpha_bar;
    let steps: Vec<usize> = match sampler {
        Sampler::Ddim(n) => schedule.ddim_timesteps(n),
        Sampler::Ddpm => (0..ab.len()).rev().collect(),
    };
    let mut x = noise();
    for (i, &t) in steps.iter().enumerate() {
        let (sa, sb) = (ab[t].sqrt() as f32, (1.0 - ab[t]).sqrt() as f32);
        // Re-impose the measurements at the current noise level.
        let noisy_known = known.clone() * sa + noise() * sb;
        x = noisy_known * mask.clone() + x * (mask.clone().neg() + 1.0);
        let pred = predict(x.clone(), t);
        let x0 = match objective {
            Objective::VDiffusion => x.clone() * sa - pred * sb,
            _ => (x.clone() - pred * sb) / sa,
        }
        .clamp(-4.0, 4.0);
        // ε consistent with the clamped x̂₀, so both samplers move towards it.
        let eps = (x.clone() - x0.clone() * sa) / sb;
        x = match sampler {
            Sampler::Ddim(_) => {
                let prev = steps.get(i + 1).map_or(1.0, |&p| ab[p]);
                x0 * (prev.sqrt() as f32) + eps * ((1.0 - prev).sqrt() as f32)
            }
            Sampler::Ddpm => {
                let beta = schedule.beta[t];
                let prev = if t > 0 { ab[t - 1] } else { 1.0 };
                // Posterior mean of q(x_{t−1} | x_t, x̂_0) and its variance β̃_t.
                let c0 = (prev.sqrt() * beta / (1.0 - ab[t])) as f32;
                let ct = ((1.0 - beta).sqrt() * (1.0 - prev) / (1.0 - ab[t])) as f32;
                let var = (beta * (1.0 - prev) / (1.0 - ab[t])).max(0.0);
                let mean = x0 * c0 + x * ct;
                if t > 0 {
                    mean + noise() * (var.sqrt() as f32)
                } else {
                    mean
                }
            }
        };
    }
    known * mask.clone() + x * (mask.neg() + 1.0)
}

/// Regression kriging: the regression UNet gives the trend, ordinary kriging interpolates its
/// residuals at the measured cells (measurement − network output) and adds them back. Where the
/// network already fits the measurements this is the network; where it is biased (a city unlike
/// the training ones) the residuals carry the correction.
pub struct ResidualKriging {
    /// A regression model.
    pub net: CkmNet,
    /// Kriging of the residuals.
    pub kriging: OrdinaryKriging,
}

impl Completion for ResidualKriging {
    fn name(&self) -> &'static str {
        "unet+kriging"
    }
    fn complete(&self, sparse: &Sparse<'_>) -> Vec<f32> {
        let Ok(trend) = self.net.regression_output_dbm(sparse) else {
            return vec![f32::NAN; sparse.rows * sparse.cols];
        };
        let residual: Vec<f32> = sparse
            .observed_dbm
            .iter()
            .zip(&trend)
            .map(|(&y, &t)| if y.is_finite() { y - t } else { f32::NAN })
            .collect();
        let correction = self.kriging.complete(&Sparse {
            observed_dbm: &residual,
            ..sparse.clone()
        });
        (0..trend.len())
            .map(|i| {
                let y = sparse.observed_dbm[i];
                if y.is_finite() {
                    y
                } else if sparse.fill[i] {
                    trend[i] + correction[i]
                } else {
                    f32::NAN
                }
            })
            .collect()
    }
}

/// The geometry model as a [`GeoCompletion`].
pub struct GeoUnet {
    /// A geometry model ([`Objective::is_geo`]).
    pub net: CkmNet,
    /// Views averaged.
    pub views: GeoViews,
}

impl GeoUnet {
    /// The model under [`GEO_VIEWS`], as `build-ckm` and `plan` run it.
    pub fn shipped(net: CkmNet) -> Self {
        Self {
            net,
            views: GEO_VIEWS,
        }
    }
}

impl GeoCompletion for GeoUnet {
    fn name(&self) -> &'static str {
        match (self.views, GEO_VIEWS) {
            (a, b) if a == b => "geo-unet",
            (GeoViews::One, _) => "geo-unet-1view",
            (GeoViews::Dihedral, _) => "geo-unet-8views",
        }
    }
    fn complete(&self, sparse: &Sparse<'_>, inputs: &GeoInputs) -> Vec<f32> {
        self.net
            .complete_geo_views(sparse, inputs, self.views)
            .unwrap_or_else(|_| vec![f32::NAN; sparse.rows * sparse.cols])
    }
}

/// A trained network as a [`Completion`] (mean of `samples` draws for diffusion).
pub struct LearnedCompletion {
    /// Network.
    pub net: CkmNet,
    /// Sampler (diffusion only).
    pub sampler: Sampler,
    /// Samples averaged (diffusion only).
    pub samples: usize,
    /// Table name.
    pub label: &'static str,
}

impl Completion for LearnedCompletion {
    fn name(&self) -> &'static str {
        self.label
    }
    fn complete(&self, sparse: &Sparse<'_>) -> Vec<f32> {
        match self.net.complete(sparse, self.sampler, self.samples, 7) {
            Ok(done) => done.mean_dbm,
            Err(_) => vec![f32::NAN; sparse.rows * sparse.cols],
        }
    }
}
