//! The surface-height raster of a city on the map grid: at each cell centre, the roof height
//! of the tallest building whose footprint holds it, else the ground (0 m). Row = y cell, column =
//! x cell, row 0 at the map's south edge: the layout of the fixtures' `heights/` rasters and of
//! Sionna's radio maps.

use std::path::Path;

use npyz::WriterBuilder;

use crate::error::SceneError;
use crate::layout::CityScene;

/// Heights (m, row-major, `cells × cells`) at the cell centres of a `cells × cells` grid over
/// the map.
pub fn surface_heights_m(city: &CityScene, cells: usize) -> Vec<f32> {
    let cell_m = city.map_size_m / cells as f64;
    let mut out = vec![0.0f32; cells * cells];
    for b in &city.buildings {
        let [x0, y0, x1, y1] = b.bounds_m();
        let first = |v: f64| ((v / cell_m - 0.5).ceil().max(0.0)) as usize;
        let last = |v: f64| ((v / cell_m - 0.5).floor().min(cells as f64 - 1.0)) as isize;
        let (c0, c1, r0, r1) = (first(x0), last(x1), first(y0), last(y1));
        if c1 < 0 || r1 < 0 {
            continue;
        }
        for r in r0..=r1 as usize {
            for c in c0..=c1 as usize {
                let centre = [(c as f64 + 0.5) * cell_m, (r as f64 + 0.5) * cell_m];
                if b.contains(centre) {
                    let h = &mut out[r * cells + c];
                    *h = h.max(b.height_m as f32);
                }
            }
        }
    }
    out
}

/// Writes a `cells × cells` float32 raster as `.npy` (C order).
pub fn write_npy(path: &Path, values: &[f32], cells: usize) -> Result<(), SceneError> {
    let mut bytes = Vec::new();
    {
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[cells as u64, cells as u64])
            .writer(&mut bytes)
            .begin_nd()
            .map_err(SceneError::io(path))?;
        w.extend(values.iter().copied())
            .map_err(SceneError::io(path))?;
        w.finish().map_err(SceneError::io(path))?;
    }
    std::fs::write(path, bytes).map_err(SceneError::io(path))
}

/// Reads a height raster written by [`write_npy`], refusing another grid than `cells × cells`.
pub fn read_npy(path: &Path, cells: usize) -> Result<Vec<f32>, SceneError> {
    let bytes = std::fs::read(path).map_err(SceneError::io(path))?;
    let unreadable = |what: String| SceneError::Unreadable {
        path: path.to_owned(),
        what,
    };
    let npy =
        npyz::NpyFile::new(&bytes[..]).map_err(|e| unreadable(format!("not an .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    let [rows, cols] = shape[..] else {
        return Err(unreadable(format!(
            "expected a 2-D raster, found shape {shape:?}"
        )));
    };
    if rows != cells as u64 || cols != cells as u64 {
        return Err(SceneError::RasterGrid {
            path: path.to_owned(),
            rows,
            cols,
            want: cells,
        });
    }
    npy.into_vec::<f32>()
        .map_err(|e| unreadable(format!("expected float32 heights: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{Building, CityStyle, Material};

    fn city(buildings: Vec<Building>) -> CityScene {
        CityScene {
            name: "hand".into(),
            style: CityStyle::RegularBlocks,
            seed: 0,
            map_size_m: 64.0,
            margin_m: 0.0,
            buildings,
            open_spaces_m: vec![],
        }
    }

    #[test]
    fn a_hand_placed_city_rasterises_to_the_cells_its_footprints_cover() {
        // 8 × 8 cells of 8 m. A 16 × 16 m block at (8, 8)–(24, 24), 20 m tall, covers the
        // centres (12, 12), (20, 12), (12, 20), (20, 20): cells (1, 1), (1, 2), (2, 1), (2, 2).
        // A 30 m tower overlapping its corner wins where both stand.
        let block = Building {
            footprint_m: [[8.0, 8.0], [24.0, 8.0], [24.0, 24.0], [8.0, 24.0]],
            height_m: 20.0,
            material: Material::Concrete,
        };
        let tower = Building {
            footprint_m: [[18.0, 18.0], [30.0, 18.0], [30.0, 30.0], [18.0, 30.0]],
            height_m: 30.0,
            material: Material::Glass,
        };
        let h = surface_heights_m(&city(vec![block, tower]), 8);
        let at = |r: usize, c: usize| h[r * 8 + c];
        assert_eq!((at(1, 1), at(1, 2), at(2, 1)), (20.0, 20.0, 20.0));
        assert_eq!(
            (at(2, 2), at(2, 3), at(3, 2), at(3, 3)),
            (30.0, 30.0, 30.0, 30.0)
        );
        assert_eq!(h.iter().filter(|v| **v > 0.0).count(), 7);
        assert_eq!(at(0, 0), 0.0);
    }

    #[test]
    fn rows_run_north_so_a_building_in_the_north_east_lands_in_the_last_row() {
        let b = Building {
            footprint_m: [[56.0, 56.0], [64.0, 56.0], [64.0, 64.0], [56.0, 64.0]],
            height_m: 9.0,
            material: Material::Brick,
        };
        let h = surface_heights_m(&city(vec![b]), 8);
        assert_eq!(h[7 * 8 + 7], 9.0);
        assert_eq!(h.iter().filter(|v| **v > 0.0).count(), 1);
    }

    #[test]
    fn a_raster_of_another_grid_is_refused_by_name() {
        let path = std::env::temp_dir().join(format!("ckmfly-raster-{}.npy", std::process::id()));
        write_npy(&path, &[1.0; 16], 4).unwrap();
        assert_eq!(read_npy(&path, 4).unwrap(), vec![1.0; 16]);
        match read_npy(&path, 64) {
            Err(SceneError::RasterGrid {
                rows: 4,
                cols: 4,
                want: 64,
                ..
            }) => {}
            other => panic!("expected RasterGrid, got {other:?}"),
        }
        std::fs::remove_file(&path).unwrap();
    }
}
