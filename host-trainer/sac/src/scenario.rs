//! Missions for training and evaluating the actor: a procedural city, its true map, a depot, a
//! few targets in some order, A* via-points, and the flight package the aircraft would carry.
//!
//! The package's CKM is the true map plus independent Gaussian cell noise of
//! `ckm_noise_db` (stand-in for completion error, so the actor learns not to trust the map to
//! the last dB), quantised as in flight.

use crate::error::SacError;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use ckmfly_package::build::{FlightLimits, QualityRange, build_package};
use ckmfly_radio::city::{City, CityConfig};
use ckmfly_radio::map::{RadioConfig, RadioMap};
use ckmfly_route::astar::FlyGrid;
use ckmfly_route::legs::Route;
use ckmfly_route::legs::expand_with_via_points;
use ckmfly_route::targets::draw_targets;

/// How missions are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioConfig {
    /// Missions per city.
    pub missions_per_city: usize,
    /// Targets per mission: uniform in `1..=max_targets`.
    pub max_targets: usize,
    /// Noise added to the package's CKM (dB, per cell).
    pub ckm_noise_db: f64,
    /// Flight limits written into every package.
    pub limits: FlightLimits,
    /// Quality mapping of the onboard CKM.
    pub quality: QualityRange,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        ScenarioConfig {
            missions_per_city: 8,
            max_targets: 4,
            ckm_noise_db: 2.0,
            limits: FlightLimits::default(),
            quality: QualityRange::default(),
        }
    }
}

/// A city: its true map and the grid the leg planner uses.
pub struct CityMaps {
    /// Seed of the city.
    pub seed: u64,
    /// True RSS map.
    pub truth: RadioMap,
    /// Planner grid (one-cell clearance).
    pub fly: FlyGrid,
}

impl CityMaps {
    /// Generates city `seed` with the default city and radio settings.
    pub fn generate(seed: u64) -> Self {
        let city = City::generate(&CityConfig::default(), seed);
        let truth = ckmfly_radio::map::compute(&city, &RadioConfig::default(), seed);
        let fly =
            FlyGrid::with_clearance(&truth.free_mask(), truth.rows(), truth.cols(), city.cell_m);
        CityMaps { seed, truth, fly }
    }
}

/// One mission, ready to fly.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// City seed.
    pub city_seed: u64,
    /// Index of the city in its pool.
    pub city_index: usize,
    /// The route flown (targets with A* via-points; the return to the depot is implicit).
    pub route: Route,
    /// Inspection targets in visiting order (m).
    pub targets_m: Vec<[f64; 2]>,
    /// Encoded flight package (one UAV, no actor).
    pub package: Vec<u8>,
}

/// The package's map: truth plus cell noise (no-fly stays no-fly).
pub fn noisy_ckm(truth: &RadioMap, noise_db: f64, rng: &mut ChaCha8Rng) -> RadioMap {
    let normal = Normal::new(0.0, noise_db.max(0.0))
        .unwrap_or_else(|_| Normal::new(0.0, 0.0).expect("σ = 0"));
    RadioMap {
        grid: truth.grid,
        rss_dbm: truth
            .rss_dbm
            .iter()
            .map(|&v| {
                if v.is_finite() {
                    v + normal.sample(rng) as f32
                } else {
                    v
                }
            })
            .collect(),
    }
}

/// A free depot at least 24 m from the edges.
fn draw_depot(map: &RadioMap, rng: &mut ChaCha8Rng) -> Option<[f64; 2]> {
    let cell = map.grid.cell_x_mm() as f64 / 1000.0;
    let margin = (24.0 / cell).ceil() as usize;
    for _ in 0..10_000 {
        let r = rng.random_range(margin..map.rows() - margin);
        let c = rng.random_range(margin..map.cols() - margin);
        if map.at(r, c).is_finite() {
            return Some([(c as f64 + 0.5) * cell, (r as f64 + 0.5) * cell]);
        }
    }
    None
}

/// Builds a one-UAV package flying `targets_m` in the given order from `depot_m`.
pub fn mission_package(
    city: &CityMaps,
    depot_m: [f64; 2],
    targets_m: &[[f64; 2]],
    config: &ScenarioConfig,
    ckm: &RadioMap,
    notes: &str,
) -> Result<(Route, Vec<u8>), SacError> {
    let route = expand_with_via_points(
        &city.fly,
        &Route::through_targets(depot_m, targets_m.to_vec()),
    )?;
    let package = build_package(
        ckm,
        std::slice::from_ref(&route),
        &config.limits,
        &config.quality,
        None,
        notes,
        city.seed,
    );
    let bytes = package
        .to_bytes()
        .map_err(|e| SacError::Encode(e.to_string()))?;
    Ok((route, bytes))
}

/// Cities and their missions.
pub struct ScenarioPool {
    /// Cities.
    pub cities: Vec<CityMaps>,
    /// Missions.
    pub scenarios: Vec<Scenario>,
}

impl ScenarioPool {
    /// `config.missions_per_city` random missions (random targets, random order) over each
    /// city of `seeds`, seeded.
    pub fn build(
        seeds: impl Iterator<Item = u64>,
        config: &ScenarioConfig,
        seed: u64,
    ) -> Result<Self, SacError> {
        let mut cities = Vec::new();
        let mut scenarios = Vec::new();
        for (index, city_seed) in seeds.enumerate() {
            let city = CityMaps::generate(city_seed);
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ city_seed.wrapping_mul(0x9E37_79B9));
            // Some draws put a target in a pocket the depot cannot reach: draw again.
            let mut made = 0;
            for _ in 0..config.missions_per_city * 20 {
                if made == config.missions_per_city {
                    break;
                }
                let count = rng.random_range(1..=config.max_targets.max(1));
                let depot =
                    draw_depot(&city.truth, &mut rng).ok_or_else(|| SacError::Scenario {
                        city: city_seed,
                        what: "no free depot cell".into(),
                    })?;
                let mut targets = draw_targets(&city.truth, count, rng.random());
                targets.shuffle(&mut rng);
                let ckm = noisy_ckm(&city.truth, config.ckm_noise_db, &mut rng);
                let notes = format!("sac scenario: city {city_seed}");
                let Ok((route, package)) =
                    mission_package(&city, depot, &targets, config, &ckm, &notes)
                else {
                    continue;
                };
                scenarios.push(Scenario {
                    city_seed,
                    city_index: index,
                    route,
                    targets_m: targets,
                    package,
                });
                made += 1;
            }
            if made != config.missions_per_city {
                return Err(SacError::Scenario {
                    city: city_seed,
                    what: format!(
                        "only {made} of {} missions could be planned",
                        config.missions_per_city
                    ),
                });
            }
            cities.push(city);
        }
        Ok(ScenarioPool { cities, scenarios })
    }
}
