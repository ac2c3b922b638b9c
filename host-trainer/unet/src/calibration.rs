//! The diffusion model's spread calibration: one factor on the sample spread, fitted on
//! validation cities so that the spread matches the error (`calibrate-ckm`).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::UnetError;
use crate::inference::{CkmNet, Sampler, SpreadCalibration};
use ckmfly_ckm::data::{MaskKind, VALIDATION_SEED_BASE};
use ckmfly_ckm::evaluate::{Observation, calibration};
use ckmfly_radio::procedural::procedural_map;

/// Fits the factor that makes a diffusion model's spread match its error, on `maps` validation
/// cities (never trained or evaluated on), random and path masks at each coverage, pooling the
/// unobserved free cells. `net.spread_scale` is ignored (the fit is of the raw spread).
pub fn fit_spread_scale(
    net: &CkmNet,
    maps: usize,
    samples: usize,
    coverages: &[f64],
) -> Result<SpreadCalibration, UnetError> {
    let seeds: Vec<u64> = (0..maps as u64).map(|k| VALIDATION_SEED_BASE + k).collect();
    let (mut err2, mut spread2, mut cells) = (0.0f64, 0.0f64, 0usize);
    for &seed in &seeds {
        let map = procedural_map(seed);
        for (c, &coverage) in coverages.iter().enumerate() {
            for mask in [MaskKind::Random, MaskKind::Path] {
                let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (c as u64) << 32 ^ mask as u64);
                let obs = Observation::draw(&map, coverage, mask, &mut rng);
                let done = net.complete(&obs.sparse(), Sampler::Ddim(20), samples, seed)?;
                let c = calibration(&done.mean_dbm, &done.std_db, &map, &obs.observed_dbm, 0.0);
                let raw_spread_db = c.rms_spread_db / net.spread_scale as f64;
                err2 += c.rmse_db.powi(2) * c.cells as f64;
                spread2 += raw_spread_db.powi(2) * c.cells as f64;
                cells += c.cells;
            }
        }
    }
    if !(cells > 0 && spread2 > 0.0) {
        return Err(UnetError::NoSpread);
    }
    Ok(SpreadCalibration {
        spread_scale: (err2 / spread2).sqrt() as f32,
        seeds,
        coverages: coverages.to_vec(),
        samples,
        rmse_db: (err2 / cells as f64).sqrt(),
        rms_spread_db: (spread2 / cells as f64).sqrt(),
        cells,
        weights_crc64: None,
    })
}
