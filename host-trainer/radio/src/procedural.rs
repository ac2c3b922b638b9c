//! Procedural cities by seed: the distributions every stage trains, selects and reports on
//! (training, validation and test seeds never overlap; each stage names its ranges).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::city::{City, CityConfig};
use crate::map::{RadioConfig, RadioMap};

/// A procedural city map, with city parameters varied by seed (heights, blocks, base stations,
/// flight altitude 25 or 40 m).
pub fn procedural_map(seed: u64) -> RadioMap {
    let (city, radio) = procedural_city(seed);
    crate::map::compute(&city, &radio, seed)
}

/// The city and radio settings [`procedural_map`] computes its map from.
pub fn procedural_city(seed: u64) -> (City, RadioConfig) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xC17E);
    let config = CityConfig {
        block_cells: rng.random_range(7..=11),
        street_cells: rng.random_range(1..=3),
        median_height_m: rng.random_range(12.0..28.0),
        base_stations: rng.random_range(1..=2),
        bs_height_m: rng.random_range(15.0..35.0),
        ..CityConfig::default()
    };
    let radio = RadioConfig {
        altitude_m: if rng.random_bool(0.5) { 25.0 } else { 40.0 },
        ..RadioConfig::default()
    };
    (City::generate(&config, seed), radio)
}

/// Which procedural city distribution.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[strum(serialize_all = "kebab-case")]
pub enum Cities {
    /// The distribution the sparse-only models and the test cities come from (`procedural_city`).
    Classic,
    /// Wider, toward the ray-traced scenes, for the geometry model: more line of sight, lower and
    /// sparser buildings, up to 3 stations, any altitude in 25–40 m (`procedural_city_varied`).
    Varied,
}

/// The city of `seed` in `cities`.
pub fn procedural_city_in(cities: Cities, seed: u64) -> (City, RadioConfig) {
    match cities {
        Cities::Classic => procedural_city(seed),
        Cities::Varied => procedural_city_varied(seed),
    }
}

/// A city of the varied distribution. Against the classic one, measured by `eval-ckm`'s map
/// statistics (the fixtures have 69–94 % of free cells in line of sight, the classic cities
/// 40 %): median heights from 8 m, wider height spread, blocks of 6–14 cells with streets up to
/// 4, more open lots, 1–3 stations, altitude anywhere in 25–40 m.
pub fn procedural_city_varied(seed: u64) -> (City, RadioConfig) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0A21_ED00);
    let config = CityConfig {
        block_cells: rng.random_range(6..=14),
        street_cells: rng.random_range(1..=4),
        median_height_m: rng.random_range(8.0..26.0),
        height_log_sigma: rng.random_range(0.3..0.75),
        open_lot_probability: rng.random_range(0.05..0.3),
        base_stations: rng.random_range(1..=3),
        bs_height_m: rng.random_range(15.0..35.0),
        ..CityConfig::default()
    };
    let radio = RadioConfig {
        altitude_m: rng.random_range(25.0..=40.0),
        ..RadioConfig::default()
    };
    (City::generate(&config, seed), radio)
}
