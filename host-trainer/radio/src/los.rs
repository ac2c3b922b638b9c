//! Line of sight by marching the ray through the building heights.

use crate::city::City;

/// What the ray from the base station to the UAV meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayProfile {
    /// No building reaches the ray.
    pub los: bool,
    /// Largest height of a building above the ray (m; negative = clearance) and its distances
    /// from the transmitter and the receiver along the ground (m).
    pub worst_edge: Option<(f64, f64, f64)>,
}

/// Marches from `from` (x, y, z) to `to` in steps of a quarter cell, checking each sample's
/// building against the ray's height there. The end cells are skipped: the transmitter sits on
/// its own mast or roof, the receiver flies above its own cell.
pub fn march(city: &City, from: [f64; 3], to: [f64; 3]) -> RayProfile {
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let ground = (dx * dx + dy * dy).sqrt();
    let step = city.cell_m / 4.0;
    let samples = (ground / step).ceil() as usize;
    let end_cell = |x: f64, y: f64| {
        (
            (y / city.cell_m).floor() as isize,
            (x / city.cell_m).floor() as isize,
        )
    };
    let (tx_cell, rx_cell) = (end_cell(from[0], from[1]), end_cell(to[0], to[1]));
    let mut los = true;
    let mut worst: Option<(f64, f64, f64)> = None;
    for k in 1..samples {
        let t = k as f64 / samples as f64;
        let (x, y) = (from[0] + dx * t, from[1] + dy * t);
        let cell = end_cell(x, y);
        if cell == tx_cell || cell == rx_cell {
            continue;
        }
        let building = city.height(cell.0, cell.1) as f64;
        if building <= 0.0 {
            continue;
        }
        let ray_z = from[2] + (to[2] - from[2]) * t;
        let above = building - ray_z;
        if above > 0.0 {
            los = false;
        }
        if worst.is_none_or(|(h, _, _)| above > h) {
            worst = Some((above, ground * t, ground * (1.0 - t)));
        }
    }
    RayProfile {
        los,
        worst_edge: worst,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 10 × 10 cells of 10 m, flat, one 30 m building at (row 5, col 5).
    fn city_with_tower(height: f32) -> City {
        let mut heights = vec![0.0; 100];
        heights[5 * 10 + 5] = height;
        City {
            rows: 10,
            cols: 10,
            cell_m: 10.0,
            heights_m: heights,
            base_stations: vec![],
        }
    }

    #[test]
    fn tower_blocks_a_low_ray_and_not_a_high_one() {
        let city = city_with_tower(30.0);
        // Along row 5 from x = 5 m to x = 95 m at 20 m: blocked by the 30 m tower.
        let low = march(&city, [5.0, 55.0, 20.0], [95.0, 55.0, 20.0]);
        assert!(!low.los);
        let (h, d1, d2) = low.worst_edge.unwrap();
        assert!((h - 10.0).abs() < 1e-9);
        // First sample inside the tower cell (x = 50 m) is 45 m from the transmitter at x = 5 m.
        assert!(
            (45.0..55.0).contains(&d1) && (d1 + d2 - 90.0).abs() < 1e-9,
            "{d1} {d2}"
        );
        // At 40 m the ray clears it by 10 m.
        let high = march(&city, [5.0, 55.0, 40.0], [95.0, 55.0, 40.0]);
        assert!(high.los);
        assert!((high.worst_edge.unwrap().0 + 10.0).abs() < 1e-9);
        // A parallel ray one row up never meets it.
        assert_eq!(
            march(&city, [5.0, 65.0, 20.0], [95.0, 65.0, 20.0]).worst_edge,
            None
        );
    }

    #[test]
    fn sloped_ray_checks_height_where_it_crosses() {
        let city = city_with_tower(30.0);
        // From 50 m down to 10 m over 90 m: at the tower (t ≈ 0.55) the ray is at ≈ 28 m < 30 m.
        assert!(!march(&city, [5.0, 55.0, 50.0], [95.0, 55.0, 10.0]).los);
        // Rising to 52 m: where it enters the tower cell (x = 50 m) the ray is at 31 m > 30 m.
        assert!(march(&city, [5.0, 55.0, 10.0], [95.0, 55.0, 52.0]).los);
    }
}
