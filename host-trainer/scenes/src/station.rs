//! Base stations: where a city's transmitters stand, by kind.
//!
//! - Rooftop: on a tall building (the tallest third of those inside the map), 3 m above its
//!   roof at the footprint's centroid (a macro cell's mast on the roof).
//! - Mast: a free-standing mast 25–35 m tall in open ground, at least 8 m from any facade (in a
//!   park, a square or a wide street).
//! - Street: a small cell 6–10 m up a lamp post or facade, in a street 2–8 m from a facade.
//!
//! Every station stands inside the map, at least `EDGE_M` from its edge, and never inside a
//! building's volume ([`validate`]).

use rand::Rng;
use rand::seq::IndexedRandom;
use serde::{Deserialize, Serialize};

use crate::error::SceneError;
use crate::layout::CityScene;

/// Kind of a base station.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StationKind {
    /// On a roof.
    Rooftop,
    /// A free-standing mast.
    Mast,
    /// A small cell at street level.
    Street,
}

impl StationKind {
    /// The kind's name as written in the corpus files.
    pub fn name(self) -> &'static str {
        match self {
            StationKind::Rooftop => "rooftop",
            StationKind::Mast => "mast",
            StationKind::Street => "street",
        }
    }
}

/// A placed station.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Station {
    /// Its kind.
    pub kind: StationKind,
    /// Position (m): x, y from the map's lower-left corner, z above the ground.
    pub position_m: [f64; 3],
}

/// Distance a station keeps from the map's edge (m).
pub const EDGE_M: f64 = 32.0;

/// Candidate sites are tried on a lattice of this pitch (m).
const LATTICE_M: f64 = 4.0;

/// Checks the placement rules every station obeys: inside the map and not inside a building.
pub fn validate(city: &CityScene, station: &Station) -> Result<(), SceneError> {
    let [x, y, z] = station.position_m;
    let size = city.map_size_m;
    if !(0.0..=size).contains(&x) || !(0.0..=size).contains(&y) || !x.is_finite() || !y.is_finite()
    {
        return Err(SceneError::StationOutsideMap {
            x_m: x,
            y_m: y,
            map_size_m: size,
        });
    }
    for (i, b) in city.buildings.iter().enumerate() {
        if b.contains([x, y]) && z < b.height_m + 1.0 {
            return Err(SceneError::StationInsideBuilding {
                x_m: x,
                y_m: y,
                z_m: z,
                building: i,
                roof_m: b.height_m,
            });
        }
    }
    Ok(())
}

fn lattice(size_m: f64) -> impl Iterator<Item = [f64; 2]> {
    let n = ((size_m - 2.0 * EDGE_M) / LATTICE_M) as usize;
    (0..=n).flat_map(move |i| {
        (0..=n).map(move |j| [EDGE_M + i as f64 * LATTICE_M, EDGE_M + j as f64 * LATTICE_M])
    })
}

#[cfg(test)]
fn clearance_m(city: &CityScene, p: [f64; 2]) -> f64 {
    city.buildings
        .iter()
        .map(|b| b.distance_m(p))
        .fold(f64::INFINITY, f64::min)
}

/// Clearance to the nearest facade, exact up to `cap_m` (buildings whose bounds lie farther
/// are not looked at): the buildings bucketed in square tiles.
struct Clearance<'a> {
    city: &'a CityScene,
    tile_m: f64,
    origin_m: f64,
    tiles: usize,
    buckets: Vec<Vec<usize>>,
}

impl<'a> Clearance<'a> {
    fn new(city: &'a CityScene, tile_m: f64) -> Self {
        let origin_m = -city.margin_m - 200.0;
        let tiles = ((city.map_size_m + 2.0 * (city.margin_m + 200.0)) / tile_m).ceil() as usize;
        let mut buckets = vec![Vec::new(); tiles * tiles];
        let tile = |v: f64| (((v - origin_m) / tile_m).floor().max(0.0) as usize).min(tiles - 1);
        for (i, b) in city.buildings.iter().enumerate() {
            let [x0, y0, x1, y1] = b.bounds_m();
            for r in tile(y0)..=tile(y1) {
                for c in tile(x0)..=tile(x1) {
                    buckets[r * tiles + c].push(i);
                }
            }
        }
        Clearance {
            city,
            tile_m,
            origin_m,
            tiles,
            buckets,
        }
    }

    /// min(clearance, cap_m) at `p`, with `cap_m` ≤ the tile side.
    fn capped_m(&self, p: [f64; 2], cap_m: f64) -> f64 {
        debug_assert!(cap_m <= self.tile_m);
        let tile = |v: f64| ((v - self.origin_m) / self.tile_m).floor() as isize;
        let (tc, tr) = (tile(p[0]), tile(p[1]));
        let mut best = cap_m;
        for r in tr - 1..=tr + 1 {
            for c in tc - 1..=tc + 1 {
                if r < 0 || c < 0 || r as usize >= self.tiles || c as usize >= self.tiles {
                    continue;
                }
                for &i in &self.buckets[r as usize * self.tiles + c as usize] {
                    best = best.min(self.city.buildings[i].distance_m(p));
                }
            }
        }
        best
    }
}

/// Places a station of `kind`, at random among the sites its rule allows.
pub fn place(
    city: &CityScene,
    kind: StationKind,
    rng: &mut impl Rng,
) -> Result<Station, SceneError> {
    let size = city.map_size_m;
    let inside = |p: [f64; 2]| {
        (EDGE_M..=size - EDGE_M).contains(&p[0]) && (EDGE_M..=size - EDGE_M).contains(&p[1])
    };
    let no_site = |rule| SceneError::NoStationSite {
        city: city.name.clone(),
        kind: kind.name(),
        rule,
    };
    let station = match kind {
        StationKind::Rooftop => {
            let mut tall: Vec<_> = city
                .buildings
                .iter()
                .filter(|b| inside(b.centroid_m()))
                .collect();
            tall.sort_by(|a, b| b.height_m.total_cmp(&a.height_m));
            tall.truncate(tall.len().div_ceil(3));
            let b = tall
                .choose(rng)
                .ok_or_else(|| no_site("a building inside the map"))?;
            let c = b.centroid_m();
            // The centroid of a convex footprint lies inside it, so the roof holds the mast;
            // where footprints overlap the tallest roof there decides.
            let roof = city
                .buildings
                .iter()
                .filter(|o| o.contains(c))
                .map(|o| o.height_m)
                .fold(b.height_m, f64::max);
            Station {
                kind,
                position_m: [c[0], c[1], roof + 3.0],
            }
        }
        StationKind::Mast => {
            let near = Clearance::new(city, 16.0);
            let sites: Vec<_> = lattice(size)
                .filter(|p| near.capped_m(*p, 8.0) >= 8.0)
                .collect();
            let p = sites
                .choose(rng)
                .ok_or_else(|| no_site("open ground 8 m from any facade"))?;
            Station {
                kind,
                position_m: [p[0], p[1], rng.random_range(25.0..=35.0)],
            }
        }
        StationKind::Street => {
            let near = Clearance::new(city, 16.0);
            let sites: Vec<_> = lattice(size)
                .filter(|p| (2.0..8.0).contains(&near.capped_m(*p, 8.0)))
                .collect();
            let p = sites
                .choose(rng)
                .ok_or_else(|| no_site("a street 2–8 m from a facade"))?;
            Station {
                kind,
                position_m: [p[0], p[1], rng.random_range(6.0..=10.0)],
            }
        }
    };
    validate(city, &station)?;
    Ok(station)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{Building, CityStyle, Material, generate};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn one_block_city() -> CityScene {
        // A 40 m tall block in the middle of a 128 m map, a 10 m one beside it.
        CityScene {
            name: "hand".into(),
            style: CityStyle::RegularBlocks,
            seed: 0,
            map_size_m: 128.0,
            margin_m: 0.0,
            buildings: vec![
                Building {
                    footprint_m: [[50.0, 50.0], [70.0, 50.0], [70.0, 70.0], [50.0, 70.0]],
                    height_m: 40.0,
                    material: Material::Concrete,
                },
                Building {
                    footprint_m: [[80.0, 50.0], [90.0, 50.0], [90.0, 60.0], [80.0, 60.0]],
                    height_m: 10.0,
                    material: Material::Brick,
                },
            ],
            open_spaces_m: vec![],
        }
    }

    #[test]
    fn hand_checked_placements_follow_their_rules() {
        let city = one_block_city();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let roof = place(&city, StationKind::Rooftop, &mut rng).unwrap();
        assert_eq!(
            roof.position_m,
            [60.0, 60.0, 43.0],
            "the tallest third is the 40 m block"
        );
        for _ in 0..20 {
            let mast = place(&city, StationKind::Mast, &mut rng).unwrap();
            let [x, y, z] = mast.position_m;
            assert!(clearance_m(&city, [x, y]) >= 8.0 && (25.0..=35.0).contains(&z));
            let street = place(&city, StationKind::Street, &mut rng).unwrap();
            let [x, y, z] = street.position_m;
            let c = clearance_m(&city, [x, y]);
            assert!(
                (2.0..8.0).contains(&c) && (6.0..=10.0).contains(&z),
                "{c} {z}"
            );
            for s in [mast, street] {
                assert!(s.position_m[0] >= EDGE_M && s.position_m[0] <= 128.0 - EDGE_M);
            }
        }
    }

    #[test]
    fn the_bucketed_clearance_agrees_with_the_plain_one_up_to_its_cap() {
        let city = generate("c", CityStyle::OldTown, 3, 512.0, 64.0);
        let near = Clearance::new(&city, 16.0);
        for p in lattice(512.0).step_by(37) {
            let exact = clearance_m(&city, p).min(8.0);
            assert!((near.capped_m(p, 8.0) - exact).abs() < 1e-12, "{p:?}");
        }
    }

    #[test]
    fn a_station_outside_the_map_or_inside_a_building_is_refused_by_name() {
        let city = one_block_city();
        let outside = Station {
            kind: StationKind::Mast,
            position_m: [-1.0, 60.0, 30.0],
        };
        assert!(matches!(
            validate(&city, &outside),
            Err(SceneError::StationOutsideMap { .. })
        ));
        let inside = Station {
            kind: StationKind::Street,
            position_m: [60.0, 60.0, 8.0],
        };
        match validate(&city, &inside) {
            Err(SceneError::StationInsideBuilding {
                building: 0,
                roof_m,
                ..
            }) => assert_eq!(roof_m, 40.0),
            other => panic!("expected StationInsideBuilding, got {other:?}"),
        }
        let on_roof = Station {
            kind: StationKind::Rooftop,
            position_m: [60.0, 60.0, 41.0],
        };
        assert!(validate(&city, &on_roof).is_ok());
    }

    #[test]
    fn a_city_without_open_ground_has_no_mast_site_and_says_so() {
        let mut city = one_block_city();
        city.buildings = vec![Building {
            footprint_m: [[0.0, 0.0], [128.0, 0.0], [128.0, 128.0], [0.0, 128.0]],
            height_m: 20.0,
            material: Material::Concrete,
        }];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert!(matches!(
            place(&city, StationKind::Mast, &mut rng),
            Err(SceneError::NoStationSite { kind: "mast", .. })
        ));
    }

    #[test]
    fn every_style_has_sites_for_every_kind() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for style in CityStyle::ALL {
            let city = generate("c", style, 11, 512.0, 64.0);
            for kind in [StationKind::Rooftop, StationKind::Mast, StationKind::Street] {
                place(&city, kind, &mut rng).unwrap_or_else(|e| panic!("{style:?}: {e}"));
            }
        }
    }
}
