//! City layouts: streets, blocks, lots and buildings of five styles, seeded.
//!
//! Frame: metres, the map's lower-left corner at the origin, x east along the map's columns, y
//! north along its rows, z up from the ground (z = 0). The city extends `margin_m` beyond the
//! map on every side, so the map's edge cells see reflections and shadows from outside it as a
//! real city would give them.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, LogNormal};
use serde::{Deserialize, Serialize};

/// A point in the ground plane (m).
pub type Point = [f64; 2];

/// Style of a city: street widths, block and lot sizes, height distribution, open space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CityStyle {
    /// A regular grid of perimeter blocks (Manhattan, Barcelona's Eixample), mid-rise.
    RegularBlocks,
    /// Irregular old town: narrow streets, blocks turned and skewed, low to mid-rise, piazzas.
    OldTown,
    /// A high-rise cluster: towers on large lots around a centre, heights falling off with
    /// distance from it, plazas.
    HighRise,
    /// Mixed districts: a grid whose height level changes from district to district, parks.
    Mixed,
    /// Low-rise suburb: detached houses on small lots, wide gaps, parks.
    Suburb,
}

impl CityStyle {
    /// Every style, in the order the corpus cycles through them.
    pub const ALL: [CityStyle; 5] = [
        CityStyle::RegularBlocks,
        CityStyle::OldTown,
        CityStyle::HighRise,
        CityStyle::Mixed,
        CityStyle::Suburb,
    ];

    /// The style's name as written in the corpus files.
    pub fn name(self) -> &'static str {
        match self {
            CityStyle::RegularBlocks => "regular-blocks",
            CityStyle::OldTown => "old-town",
            CityStyle::HighRise => "high-rise",
            CityStyle::Mixed => "mixed",
            CityStyle::Suburb => "suburb",
        }
    }

    fn params(self) -> StyleParams {
        match self {
            CityStyle::RegularBlocks => StyleParams {
                street_m: (12.0, 24.0),
                block_m: (50.0, 90.0),
                lot_m: (18.0, 35.0),
                setback_m: (0.0, 2.0),
                lot_fill: 0.92,
                open_block: 0.08,
                median_height_m: 20.0,
                height_sigma_ln: 0.35,
                height_range_m: (6.0, 60.0),
                turn_deg: 0.0,
                skew_m: 0.0,
            },
            CityStyle::OldTown => StyleParams {
                street_m: (4.0, 9.0),
                block_m: (25.0, 55.0),
                lot_m: (9.0, 18.0),
                setback_m: (0.0, 0.8),
                lot_fill: 0.95,
                open_block: 0.06,
                median_height_m: 14.0,
                height_sigma_ln: 0.25,
                height_range_m: (6.0, 32.0),
                turn_deg: 8.0,
                skew_m: 1.5,
            },
            CityStyle::HighRise => StyleParams {
                street_m: (18.0, 30.0),
                block_m: (55.0, 95.0),
                lot_m: (28.0, 50.0),
                setback_m: (2.0, 8.0),
                lot_fill: 0.85,
                open_block: 0.12,
                median_height_m: 30.0,
                height_sigma_ln: 0.45,
                height_range_m: (12.0, 150.0),
                turn_deg: 0.0,
                skew_m: 0.0,
            },
            CityStyle::Mixed => StyleParams {
                street_m: (10.0, 22.0),
                block_m: (40.0, 90.0),
                lot_m: (14.0, 32.0),
                setback_m: (0.0, 3.0),
                lot_fill: 0.88,
                open_block: 0.12,
                median_height_m: 18.0,
                height_sigma_ln: 0.35,
                height_range_m: (5.0, 90.0),
                turn_deg: 3.0,
                skew_m: 0.5,
            },
            CityStyle::Suburb => StyleParams {
                street_m: (10.0, 16.0),
                block_m: (60.0, 110.0),
                lot_m: (18.0, 28.0),
                setback_m: (4.0, 7.0),
                lot_fill: 0.85,
                open_block: 0.12,
                median_height_m: 7.5,
                height_sigma_ln: 0.2,
                height_range_m: (4.5, 14.0),
                turn_deg: 2.0,
                skew_m: 0.0,
            },
        }
    }
}

/// Numbers of a style (m unless said).
#[derive(Debug, Clone, Copy)]
struct StyleParams {
    street_m: (f64, f64),
    block_m: (f64, f64),
    lot_m: (f64, f64),
    setback_m: (f64, f64),
    /// Share of lots that hold a building.
    lot_fill: f64,
    /// Share of blocks left open (squares, parks).
    open_block: f64,
    median_height_m: f64,
    height_sigma_ln: f64,
    height_range_m: (f64, f64),
    /// Largest turn of a block about its centre (degrees).
    turn_deg: f64,
    /// Largest displacement of a footprint's corner (m), kept small against the lot so the
    /// footprint stays convex.
    skew_m: f64,
}

/// Facade material, an ITU-R P.2040 material Sionna RT knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Material {
    /// Concrete.
    Concrete,
    /// Brick.
    Brick,
    /// Glass (curtain walls).
    Glass,
    /// Marble.
    Marble,
    /// Medium-dry ground (the ground plane).
    Ground,
}

impl Material {
    /// The material's name in Sionna RT's ITU material list.
    pub fn itu_name(self) -> &'static str {
        match self {
            Material::Concrete => "concrete",
            Material::Brick => "brick",
            Material::Glass => "glass",
            Material::Marble => "marble",
            Material::Ground => "medium_dry_ground",
        }
    }
}

/// A building: a convex footprint extruded from the ground to its roof.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Building {
    /// Footprint corners (m), counter-clockwise seen from above.
    pub footprint_m: [Point; 4],
    /// Roof height above the ground (m).
    pub height_m: f64,
    /// Facade and roof material.
    pub material: Material,
}

impl Building {
    /// Whether `p` lies inside the footprint or on its edge.
    pub fn contains(&self, p: Point) -> bool {
        (0..4).all(|i| {
            let a = self.footprint_m[i];
            let b = self.footprint_m[(i + 1) % 4];
            (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= -1e-9
        })
    }

    /// Horizontal distance from `p` to the footprint (m, 0 inside).
    pub fn distance_m(&self, p: Point) -> f64 {
        if self.contains(p) {
            return 0.0;
        }
        (0..4)
            .map(|i| segment_distance_m(p, self.footprint_m[i], self.footprint_m[(i + 1) % 4]))
            .fold(f64::INFINITY, f64::min)
    }

    /// The footprint's centroid (mean of its corners, m).
    pub fn centroid_m(&self) -> Point {
        let s = self
            .footprint_m
            .iter()
            .fold([0.0, 0.0], |s, c| [s[0] + c[0], s[1] + c[1]]);
        [s[0] / 4.0, s[1] / 4.0]
    }

    /// Axis-aligned bounds `[x_min, y_min, x_max, y_max]` (m).
    pub fn bounds_m(&self) -> [f64; 4] {
        self.footprint_m.iter().fold(
            [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
            |b, c| {
                [
                    b[0].min(c[0]),
                    b[1].min(c[1]),
                    b[2].max(c[0]),
                    b[3].max(c[1]),
                ]
            },
        )
    }
}

fn segment_distance_m(p: Point, a: Point, b: Point) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
    (qx * qx + qy * qy).sqrt()
}

/// A generated city.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CityScene {
    /// Name, unique in a corpus (`city_0007`).
    pub name: String,
    /// Its style.
    pub style: CityStyle,
    /// The seed it was generated from.
    pub seed: u64,
    /// Side of the square map (m); the map covers `[0, map_size_m]²`.
    pub map_size_m: f64,
    /// How far the city extends beyond the map on each side (m).
    pub margin_m: f64,
    /// Buildings.
    pub buildings: Vec<Building>,
    /// Open blocks (squares and parks) as `[x_min, y_min, x_max, y_max]` (m).
    pub open_spaces_m: Vec<[f64; 4]>,
}

/// Street and block intervals along one axis, covering `[from, to]`.
fn blocks_along(rng: &mut ChaCha8Rng, from: f64, to: f64, p: &StyleParams) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    // Start inside a street or block at random, so the map's edge is not always a street.
    let mut x = from - rng.random_range(0.0..p.block_m.1);
    while x < to {
        let block = rng.random_range(p.block_m.0..=p.block_m.1);
        out.push((x, x + block));
        x += block + rng.random_range(p.street_m.0..=p.street_m.1);
    }
    out
}

/// Splits `[a, b]` into lots of about the style's lot size.
fn lots_along(rng: &mut ChaCha8Rng, a: f64, b: f64, p: &StyleParams) -> Vec<(f64, f64)> {
    let n = ((b - a) / rng.random_range(p.lot_m.0..=p.lot_m.1))
        .round()
        .max(1.0) as usize;
    let mut cuts: Vec<f64> = (1..n)
        .map(|i| a + (b - a) * (i as f64 + rng.random_range(-0.2..0.2)) / n as f64)
        .collect();
    cuts.insert(0, a);
    cuts.push(b);
    cuts.windows(2).map(|w| (w[0], w[1])).collect()
}

/// The facade materials a style's buildings draw from (repeats weight the draw).
fn facade_materials(style: CityStyle) -> &'static [Material] {
    match style {
        CityStyle::HighRise => &[Material::Glass, Material::Concrete, Material::Glass],
        CityStyle::OldTown => &[Material::Brick, Material::Marble, Material::Brick],
        CityStyle::Suburb => &[Material::Brick, Material::Concrete],
        _ => &[Material::Concrete, Material::Brick, Material::Glass],
    }
}

/// The high-rise style's height factor of a block centred at `centre`: 0.35 far from the
/// cluster, 2.25 at its centre, Gaussian in between.
fn cluster_level(centre: [f64; 2], cluster: [f64; 2], cluster_radius_m: f64) -> f64 {
    let d2 = (centre[0] - cluster[0]).powi(2) + (centre[1] - cluster[1]).powi(2);
    0.35 + 1.9 * (-d2 / (2.0 * cluster_radius_m.powi(2))).exp()
}

/// The mixed style's height factor: the level of the district (3 × 3 over the map) holding
/// `centre`.
fn district_level(centre: [f64; 2], district_levels: &[f64], map_size_m: f64) -> f64 {
    let cell = |v: f64| ((v / map_size_m * 3.0).floor().clamp(0.0, 2.0)) as usize;
    district_levels[cell(centre[1]) * 3 + cell(centre[0])]
}

/// Generates a city of `style` from `seed`.
pub fn generate(
    name: &str,
    style: CityStyle,
    seed: u64,
    map_size_m: f64,
    margin_m: f64,
) -> CityScene {
    let p = style.params();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (from, to) = (-margin_m, map_size_m + margin_m);
    let xs = blocks_along(&mut rng, from, to, &p);
    let ys = blocks_along(&mut rng, from, to, &p);
    let heights = LogNormal::new(p.median_height_m.ln(), p.height_sigma_ln)
        .expect("style height distributions are valid");
    // High-rise: a cluster centre inside the map; mixed: a district height level on a 3 × 3
    // grid of districts.
    let cluster = [
        rng.random_range(0.25..0.75) * map_size_m,
        rng.random_range(0.25..0.75) * map_size_m,
    ];
    let cluster_radius_m: f64 = rng.random_range(100.0..200.0);
    let district_levels: Vec<f64> = (0..9)
        .map(|_| [0.55, 1.0, 2.2][rng.random_range(0..3)])
        .collect();
    let materials = facade_materials(style);
    let mut buildings = Vec::new();
    let mut open_spaces_m = Vec::new();
    for &(x0, x1) in &xs {
        for &(y0, y1) in &ys {
            if rng.random_bool(p.open_block) {
                open_spaces_m.push([x0, y0, x1, y1]);
                continue;
            }
            let centre = [(x0 + x1) / 2.0, (y0 + y1) / 2.0];
            let turn = (rng.random_range(-1.0..=1.0) * p.turn_deg).to_radians();
            let (sin, cos) = turn.sin_cos();
            let level = match style {
                CityStyle::HighRise => cluster_level(centre, cluster, cluster_radius_m),
                CityStyle::Mixed => district_level(centre, &district_levels, map_size_m),
                _ => 1.0,
            };
            for (lx0, lx1) in lots_along(&mut rng, x0, x1, &p) {
                for (ly0, ly1) in lots_along(&mut rng, y0, y1, &p) {
                    // Only perimeter lots in a deep block hold buildings (a courtyard inside),
                    // except in the suburb where houses sit anywhere on their lots.
                    let inner =
                        lx0 > x0 + 1e-9 && lx1 < x1 - 1e-9 && ly0 > y0 + 1e-9 && ly1 < y1 - 1e-9;
                    if (inner && style != CityStyle::Suburb && rng.random_bool(0.6))
                        || !rng.random_bool(p.lot_fill)
                    {
                        continue;
                    }
                    let s = rng.random_range(p.setback_m.0..=p.setback_m.1);
                    let (w, h) = (lx1 - lx0 - 2.0 * s, ly1 - ly0 - 2.0 * s);
                    if w < 4.0 || h < 4.0 {
                        continue;
                    }
                    let skew = p.skew_m.min(0.15 * w.min(h));
                    let corners = [
                        [lx0 + s, ly0 + s],
                        [lx1 - s, ly0 + s],
                        [lx1 - s, ly1 - s],
                        [lx0 + s, ly1 - s],
                    ];
                    let footprint_m = corners.map(|c| {
                        let c = [
                            c[0] + rng.random_range(-1.0..=1.0) * skew,
                            c[1] + rng.random_range(-1.0..=1.0) * skew,
                        ];
                        let (dx, dy) = (c[0] - centre[0], c[1] - centre[1]);
                        [
                            centre[0] + cos * dx - sin * dy,
                            centre[1] + sin * dx + cos * dy,
                        ]
                    });
                    let floors_m = 3.0;
                    let raw = heights.sample(&mut rng) * level;
                    let height_m = ((raw / floors_m).round().max(1.0) * floors_m
                        + rng.random_range(0.0..1.5))
                    .clamp(p.height_range_m.0, p.height_range_m.1 * level.max(1.0));
                    buildings.push(Building {
                        footprint_m,
                        height_m,
                        material: materials[rng.random_range(0..materials.len())],
                    });
                }
            }
        }
    }
    CityScene {
        name: name.to_owned(),
        style,
        seed,
        map_size_m,
        margin_m,
        buildings,
        open_spaces_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, side: f64, height_m: f64) -> Building {
        Building {
            footprint_m: [
                [x0, y0],
                [x0 + side, y0],
                [x0 + side, y0 + side],
                [x0, y0 + side],
            ],
            height_m,
            material: Material::Concrete,
        }
    }

    #[test]
    fn footprint_containment_and_distance_are_those_of_a_hand_checked_square() {
        let b = square(10.0, 20.0, 10.0, 15.0);
        assert!(b.contains([15.0, 25.0]));
        assert!(b.contains([10.0, 20.0]), "corners belong to the footprint");
        assert!(!b.contains([9.9, 25.0]));
        assert_eq!(b.distance_m([15.0, 25.0]), 0.0);
        assert!((b.distance_m([5.0, 25.0]) - 5.0).abs() < 1e-12);
        assert!(
            (b.distance_m([23.0, 34.0]) - 5.0).abs() < 1e-12,
            "3-4-5 from the corner"
        );
        assert_eq!(b.centroid_m(), [15.0, 25.0]);
        assert_eq!(b.bounds_m(), [10.0, 20.0, 20.0, 30.0]);
    }

    #[test]
    fn every_style_gives_convex_counter_clockwise_footprints_in_its_height_range() {
        for style in CityStyle::ALL {
            let city = generate("c", style, 7, 512.0, 64.0);
            assert!(
                city.buildings.len() > 30,
                "{style:?}: {} buildings",
                city.buildings.len()
            );
            for b in &city.buildings {
                for i in 0..4 {
                    let (a, m, c) = (
                        b.footprint_m[i],
                        b.footprint_m[(i + 1) % 4],
                        b.footprint_m[(i + 2) % 4],
                    );
                    let cross = (m[0] - a[0]) * (c[1] - m[1]) - (m[1] - a[1]) * (c[0] - m[0]);
                    assert!(
                        cross > 0.0,
                        "{style:?}: footprint {:?} not convex CCW",
                        b.footprint_m
                    );
                }
                assert!(
                    b.height_m >= 4.5 && b.height_m <= 160.0,
                    "{style:?}: {}",
                    b.height_m
                );
                let [x0, y0, x1, y1] = b.bounds_m();
                assert!(
                    x0 > -64.0 - 60.0
                        && y0 > -64.0 - 60.0
                        && x1 < 576.0 + 60.0
                        && y1 < 576.0 + 60.0
                );
            }
        }
    }

    #[test]
    fn styles_differ_the_way_their_names_say() {
        let stat = |style| {
            let mut hs: Vec<f64> = (0..4)
                .flat_map(|s| generate("c", style, s, 512.0, 64.0).buildings)
                .map(|b| b.height_m)
                .collect();
            hs.sort_by(f64::total_cmp);
            (hs[hs.len() / 2], hs[hs.len() * 95 / 100])
        };
        let (suburb, _) = stat(CityStyle::Suburb);
        let (old, _) = stat(CityStyle::OldTown);
        let (_, high_p95) = stat(CityStyle::HighRise);
        let (_, regular_p95) = stat(CityStyle::RegularBlocks);
        assert!(suburb < 10.0, "suburb median {suburb}");
        assert!(old > suburb && old < 20.0, "old town median {old}");
        assert!(
            high_p95 > 1.5 * regular_p95,
            "high-rise p95 {high_p95} vs {regular_p95}"
        );
    }

    #[test]
    fn a_seed_gives_the_same_city_and_another_seed_another() {
        let a = generate("c", CityStyle::Mixed, 3, 512.0, 64.0);
        assert_eq!(a, generate("c", CityStyle::Mixed, 3, 512.0, 64.0));
        assert_ne!(
            a.buildings,
            generate("c", CityStyle::Mixed, 4, 512.0, 64.0).buildings
        );
    }
}
