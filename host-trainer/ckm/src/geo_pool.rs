//! The geometry-conditioned model: the UNet corrects trend+kriging
//! ([`crate::trend::TrendKriging`]) given what an operator knows of the city.
//!
//! Input channels, each `rows · cols`, in this order ([`GEO_CHANNELS`]):
//! 0. trend+kriging estimate, normalised (the measurement on observed cells);
//! 1. the fitted physical trend alone, normalised;
//! 2. observed mask; 3. free mask;
//! 4. line of sight to the serving station (0/1);
//! 5. 10·log10(d_3D / 1 m) to it, as (x − 25) / 5;
//! 6. knife-edge loss of the worst edge on that ray (dB / 20): how deep the shadow is;
//! 7. surface height relative to the flight altitude, (h − alt) / 20 m clamped to ±2;
//! 8. distance to the nearest observed cell (cells / 16, clamped to 1).
//!
//! The output is the correction to channel 0 in normalised units; the last layer starts at zero,
//! so an untrained model *is* trend+kriging and training can only move it where the data say.

use rand::Rng;

use crate::complete::{OrdinaryKriging, Sparse};
use crate::data::{MaskKind, RSS_SCALE_DB, dihedral, draw_mask, normalise};
use crate::geometry::{GeoInputs, LinkGeometry};
use crate::measure::MeasurementNoise;
use crate::trend::TrendKriging;
use ckmfly_radio::map::RadioMap;
use ckmfly_radio::procedural::{Cities, procedural_city_in};

/// Input channels of the geometry model.
pub const GEO_CHANNELS: usize = 9;

/// Cells at which the distance-to-data channel saturates.
const DISTANCE_SATURATION_CELLS: f32 = 16.0;

/// The map of procedural city `seed` of `cities`, with its geometry's features.
pub fn procedural_map_with_geometry(cities: Cities, seed: u64) -> (RadioMap, GeoInputs) {
    let (city, radio) = procedural_city_in(cities, seed);
    let map = ckmfly_radio::map::compute(&city, &radio, seed);
    let inputs = GeoInputs::new(&LinkGeometry {
        city,
        altitude_m: radio.altitude_m,
    });
    (map, inputs)
}

/// The trend+kriging used inside the model (the same as the classical row of the tables).
pub fn inner_trend_kriging() -> TrendKriging {
    TrendKriging {
        kriging: OrdinaryKriging { max_points: 600 },
    }
}

/// Chamfer distance (cells, 1 / √2 steps) from every cell to the nearest `true` of `mask`.
pub fn distance_to_nearest(mask: &[bool], rows: usize, cols: usize) -> Vec<f32> {
    let far = (rows + cols) as f32 * 2.0;
    let mut d: Vec<f32> = mask.iter().map(|&m| if m { 0.0 } else { far }).collect();
    let diagonal = std::f32::consts::SQRT_2;
    let at = |r: isize, c: isize| -> Option<usize> {
        (r >= 0 && c >= 0 && (r as usize) < rows && (c as usize) < cols)
            .then(|| r as usize * cols + c as usize)
    };
    let passes: [&[(isize, isize, f32)]; 2] = [
        &[
            (-1, -1, diagonal),
            (-1, 0, 1.0),
            (-1, 1, diagonal),
            (0, -1, 1.0),
        ],
        &[
            (1, 1, diagonal),
            (1, 0, 1.0),
            (1, -1, diagonal),
            (0, 1, 1.0),
        ],
    ];
    for (p, neighbours) in passes.iter().enumerate() {
        for k in 0..rows * cols {
            let i = if p == 0 { k } else { rows * cols - 1 - k };
            let (r, c) = ((i / cols) as isize, (i % cols) as isize);
            for &(dr, dc, w) in neighbours.iter() {
                if let Some(j) = at(r + dr, c + dc) {
                    d[i] = d[i].min(d[j] + w);
                }
            }
        }
    }
    d
}

/// What the network sees of one map, before any symmetry: the estimate and trend of
/// trend+kriging on the measurements, and the masks.
pub struct GeoObservation {
    /// Trend+kriging estimate (dBm; NaN off the fill mask).
    pub estimate_dbm: Vec<f32>,
    /// Fitted trend (dBm).
    pub trend_dbm: Vec<f32>,
    /// Observed cells.
    pub observed: Vec<bool>,
    /// trend+kriging's kriging deviation (dB): the spread the geometry model's correction is
    /// calibrated on.
    pub std_db: Vec<f32>,
}

impl GeoObservation {
    /// Runs trend+kriging on `sparse`.
    pub fn new(sparse: &Sparse<'_>, inputs: &GeoInputs) -> Self {
        let parts = inner_trend_kriging().complete_parts(sparse, &inputs.links);
        GeoObservation {
            estimate_dbm: parts.estimate_dbm,
            trend_dbm: parts.trend_dbm,
            std_db: parts.std_db,
            observed: sparse.observed_dbm.iter().map(|v| v.is_finite()).collect(),
        }
    }

    /// The [`GEO_CHANNELS`] input channels (channel-major, `9 · n`).
    pub fn channels(
        &self,
        inputs: &GeoInputs,
        free: &[bool],
        rows: usize,
        cols: usize,
    ) -> Vec<f32> {
        let finite = |v: f32| if v.is_finite() { normalise(v) } else { 0.0 };
        let mut out: Vec<f32> = self.estimate_dbm.iter().map(|&v| finite(v)).collect();
        out.extend(self.trend_dbm.iter().map(|&v| finite(v)));
        out.extend(self.observed.iter().map(|&o| f32::from(u8::from(o))));
        out.extend(free.iter().map(|&f| f32::from(u8::from(f))));
        out.extend(inputs.static_channels());
        out.extend(
            distance_to_nearest(&self.observed, rows, cols)
                .into_iter()
                .map(|d| (d / DISTANCE_SATURATION_CELLS).min(1.0)),
        );
        out
    }

    /// The model's map from its output `correction` (normalised, `n` values): estimate plus
    /// correction on unobserved fill cells, the measurement on observed ones, NaN elsewhere.
    pub fn apply(&self, correction: &[f32], fill: &[bool]) -> Vec<f32> {
        (0..self.estimate_dbm.len())
            .map(|i| {
                let e = self.estimate_dbm[i];
                if self.observed[i] {
                    e
                } else if fill[i] && e.is_finite() {
                    e + correction[i] * RSS_SCALE_DB
                } else {
                    f32::NAN
                }
            })
            .collect()
    }
}

/// One training example, stored compactly: the map's index and the per-example channels; the
/// static channels live once per map in the pool.
struct PoolSample {
    map: usize,
    observation: GeoObservation,
}

/// Precomputed training examples (trend+kriging is too slow to run inside every step).
pub struct GeoPool {
    maps: Vec<(RadioMap, GeoInputs)>,
    samples: Vec<PoolSample>,
}

/// How the pool's observations are drawn.
#[derive(Debug, Clone, Copy)]
pub struct PoolSettings {
    /// Examples to precompute.
    pub samples: usize,
    /// Observed fraction range.
    pub coverage: [f64; 2],
    /// Share of examples with flight-path masks (the rest random cells).
    pub path_share: f64,
    /// Measurement model.
    pub noise: MeasurementNoise,
    /// `(n, share)`: the first `n` maps are procedural and `share` of the examples come from
    /// them (None: every map equally likely).
    pub procedural: Option<(usize, f64)>,
}

impl GeoPool {
    /// Draws `settings.samples` examples over `maps` (each with its geometry), on `threads`
    /// threads; example k is seeded by `seed` and k alone, so the pool does not depend on the
    /// thread count.
    pub fn build(
        maps: Vec<(RadioMap, GeoInputs)>,
        settings: PoolSettings,
        seed: u64,
        threads: usize,
    ) -> Self {
        use rand::SeedableRng;
        let draw = |k: usize| -> PoolSample {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
                seed.wrapping_mul(0x9E37_79B9).wrapping_add(k as u64),
            );
            let m = match settings.procedural {
                Some((n, share)) if n > 0 && n < maps.len() => {
                    if rng.random_bool(share.clamp(0.0, 1.0)) {
                        rng.random_range(0..n)
                    } else {
                        rng.random_range(n..maps.len())
                    }
                }
                _ => rng.random_range(0..maps.len()),
            };
            let (map, inputs) = &maps[m];
            let kind = if rng.random_bool(settings.path_share.clamp(0.0, 1.0)) {
                MaskKind::Path
            } else {
                MaskKind::Random
            };
            let coverage = rng.random_range(settings.coverage[0]..settings.coverage[1]);
            let mask = draw_mask(map, coverage, kind, &mut rng);
            let observed_dbm = settings.noise.measure(map, &mask, &mut rng);
            let free = map.free_mask();
            let sparse = Sparse {
                rows: map.rows(),
                cols: map.cols(),
                observed_dbm: &observed_dbm,
                fill: &free,
            };
            PoolSample {
                map: m,
                observation: GeoObservation::new(&sparse, inputs),
            }
        };
        let per_thread = settings.samples.div_ceil(threads.max(1)).max(1);
        let mut slots: Vec<Option<PoolSample>> = (0..settings.samples).map(|_| None).collect();
        std::thread::scope(|scope| {
            for (t, chunk) in slots.chunks_mut(per_thread).enumerate() {
                let draw = &draw;
                let start = t * per_thread;
                scope.spawn(move || {
                    for (j, slot) in chunk.iter_mut().enumerate() {
                        *slot = Some(draw(start + j));
                    }
                });
            }
        });
        GeoPool {
            samples: slots.into_iter().flatten().collect(),
            maps,
        }
    }

    /// Examples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether the pool is empty.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// A batch: random examples under a random symmetry of the square (all channels and the
    /// target turned together). `x0` holds the target correction, `free` the loss weights
    /// (free unobserved cells), `condition` the [`GEO_CHANNELS`] inputs.
    pub fn draw_batch(&self, size: usize, rng: &mut impl Rng) -> super::data::Batch {
        let (mut x0, mut condition, mut weights) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..size {
            let sample = &self.samples[rng.random_range(0..self.samples.len())];
            let (map, inputs) = &self.maps[sample.map];
            let (rows, cols) = (map.rows(), map.cols());
            let n = rows * cols;
            let k = rng.random_range(0..8u8);
            let free = map.free_mask();
            let obs = &sample.observation;
            let channels = obs.channels(inputs, &free, rows, cols);
            for ch in channels.chunks(n) {
                condition.extend(dihedral(ch, rows, k));
            }
            let target: Vec<f32> = (0..n)
                .map(|i| {
                    let (t, e) = (map.rss_dbm[i], obs.estimate_dbm[i]);
                    if free[i] && !obs.observed[i] && t.is_finite() && e.is_finite() {
                        (t - e) / RSS_SCALE_DB
                    } else {
                        0.0
                    }
                })
                .collect();
            let weight: Vec<f32> = (0..n)
                .map(|i| f32::from(u8::from(free[i] && !obs.observed[i])))
                .collect();
            x0.extend(dihedral(&target, rows, k));
            weights.extend(dihedral(&weight, rows, k));
        }
        super::data::Batch {
            size,
            x0,
            condition,
            free: weights,
            condition_channels: GEO_CHANNELS,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chamfer_distance_by_hand() {
        // 1 × 5 strip with the data at the left end: 0, 1, 2, 3, 4.
        let d = distance_to_nearest(&[true, false, false, false, false], 1, 5);
        assert_eq!(d, vec![0.0, 1.0, 2.0, 3.0, 4.0]);
        // 3 × 3 with the centre observed: corners at √2, edges at 1.
        let mut mask = vec![false; 9];
        mask[4] = true;
        let d = distance_to_nearest(&mask, 3, 3);
        assert!((d[0] - std::f32::consts::SQRT_2).abs() < 1e-6 && d[1] == 1.0 && d[4] == 0.0);
    }

    #[test]
    fn a_zero_correction_is_trend_kriging_itself() {
        let (map, inputs) = procedural_map_with_geometry(Cities::Classic, 7);
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(4);
        let mask = draw_mask(&map, 0.05, MaskKind::Random, &mut rng);
        let observed = MeasurementNoise::EXACT.measure(&map, &mask, &mut rng);
        let free = map.free_mask();
        let sparse = Sparse {
            rows: 64,
            cols: 64,
            observed_dbm: &observed,
            fill: &free,
        };
        let obs = GeoObservation::new(&sparse, &inputs);
        let direct = inner_trend_kriging().complete(&sparse, &inputs.links);
        let via = obs.apply(&vec![0.0; 64 * 64], &free);
        for (a, b) in via.iter().zip(&direct) {
            assert!(a == b || (a.is_nan() && b.is_nan()));
        }
        let channels = obs.channels(&inputs, &free, 64, 64);
        assert_eq!(channels.len(), GEO_CHANNELS * 64 * 64);
        assert!(channels.iter().all(|v| v.is_finite()));
    }
}
