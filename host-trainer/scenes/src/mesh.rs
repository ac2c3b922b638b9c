//! A city as a Sionna RT scene: one binary PLY triangle mesh per material (buildings as closed
//! prisms standing on the ground, the ground as one quad) and the Mitsuba XML that names them
//! with their ITU radio materials. One mesh per material keeps the shape count, and with it
//! Sionna's scene-loading time, independent of the number of buildings.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::error::SceneError;
use crate::layout::{CityScene, Material};

/// A triangle mesh (vertices in m; faces counter-clockwise seen from outside).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions (m).
    pub vertices: Vec<[f32; 3]>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    fn push_quad(&mut self, corners: [[f32; 3]; 4]) {
        let base = self.vertices.len() as u32;
        self.vertices.extend(corners);
        self.triangles.push([base, base + 1, base + 2]);
        self.triangles.push([base, base + 2, base + 3]);
    }

    /// Adds a prism over a convex counter-clockwise footprint, from z = 0 to `height_m`: walls
    /// facing outwards and a roof facing up (no floor: it stands on the ground).
    pub fn push_prism(&mut self, footprint_m: &[[f64; 2]; 4], height_m: f64) {
        let h = height_m as f32;
        let p = footprint_m.map(|c| [c[0] as f32, c[1] as f32]);
        for i in 0..4 {
            let (a, b) = (p[i], p[(i + 1) % 4]);
            // Edge a→b of a CCW polygon has the outside on its right: (a0, b0, b1) faces out.
            self.push_quad([
                [a[0], a[1], 0.0],
                [b[0], b[1], 0.0],
                [b[0], b[1], h],
                [a[0], a[1], h],
            ]);
        }
        self.push_quad(p.map(|c| [c[0], c[1], h]));
    }

    /// Each triangle's normal (not normalised): (v1 − v0) × (v2 − v0).
    pub fn normals(&self) -> Vec<[f32; 3]> {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ]
            })
            .collect()
    }

    /// The mesh as a binary little-endian PLY file.
    pub fn to_ply(&self) -> Vec<u8> {
        let header = format!(
            "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            self.vertices.len(),
            self.triangles.len()
        );
        let mut out = header.into_bytes();
        for v in &self.vertices {
            for c in v {
                out.extend(c.to_le_bytes());
            }
        }
        for t in &self.triangles {
            out.push(3);
            for i in t {
                out.extend((*i as i32).to_le_bytes());
            }
        }
        out
    }
}

/// The scene's meshes, one per material, the ground extending `ground_pad_m` past the city.
pub fn meshes(city: &CityScene, ground_pad_m: f64) -> BTreeMap<Material, TriangleMesh> {
    let mut out: BTreeMap<Material, TriangleMesh> = BTreeMap::new();
    for b in &city.buildings {
        out.entry(b.material)
            .or_default()
            .push_prism(&b.footprint_m, b.height_m);
    }
    let (lo, hi) = (
        (-city.margin_m - ground_pad_m) as f32,
        (city.map_size_m + city.margin_m + ground_pad_m) as f32,
    );
    out.entry(Material::Ground).or_default().push_quad([
        [lo, lo, 0.0],
        [hi, lo, 0.0],
        [hi, hi, 0.0],
        [lo, hi, 0.0],
    ]);
    out
}

/// Writes `dir/scene.xml` and `dir/meshes/<material>.ply` for Sionna RT's `load_scene`.
pub fn write_scene(city: &CityScene, dir: &Path, ground_pad_m: f64) -> Result<(), SceneError> {
    let mesh_dir = dir.join("meshes");
    std::fs::create_dir_all(&mesh_dir).map_err(SceneError::io(&mesh_dir))?;
    let meshes = meshes(city, ground_pad_m);
    let mut xml = String::from("<scene version=\"2.1.0\">\n");
    for material in meshes.keys() {
        let name = material.itu_name();
        let _ = writeln!(
            xml,
            "  <bsdf type=\"itu-radio-material\" id=\"{name}\">\n    <string name=\"type\" value=\"{name}\"/>\n    <float name=\"thickness\" value=\"0.2\"/>\n  </bsdf>"
        );
    }
    for (material, mesh) in &meshes {
        let name = material.itu_name();
        // Sionna names objects by the id without `mesh-`: it must differ from the material's.
        let mesh_name = if *material == Material::Ground {
            "ground".to_owned()
        } else {
            format!("buildings-{name}")
        };
        let file = mesh_dir.join(format!("{name}.ply"));
        std::fs::write(&file, mesh.to_ply()).map_err(SceneError::io(&file))?;
        let _ = writeln!(
            xml,
            "  <shape type=\"ply\" id=\"mesh-{mesh_name}\">\n    <string name=\"filename\" value=\"meshes/{name}.ply\"/>\n    <boolean name=\"face_normals\" value=\"true\"/>\n    <ref id=\"{name}\" name=\"bsdf\"/>\n  </shape>"
        );
    }
    xml.push_str("</scene>\n");
    let file = dir.join("scene.xml");
    std::fs::write(&file, xml).map_err(SceneError::io(&file))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prism_is_closed_above_with_every_face_pointing_out() {
        let mut m = TriangleMesh::default();
        m.push_prism(&[[0.0, 0.0], [10.0, 0.0], [10.0, 6.0], [0.0, 6.0]], 12.0);
        assert_eq!((m.vertices.len(), m.triangles.len()), (20, 10));
        let centre = [5.0f32, 3.0, 6.0];
        for (t, n) in m.triangles.iter().zip(m.normals()) {
            let v = m.vertices[t[0] as usize];
            let out = [v[0] - centre[0], v[1] - centre[1], v[2] - centre[2]];
            let dot = n[0] * out[0] + n[1] * out[1] + n[2] * out[2];
            assert!(dot > 0.0, "triangle {t:?} faces inwards");
        }
        // Walls: 2 × (10 + 6) × 12 m² = 384 m²; roof 60 m²: twice the triangle areas.
        let area: f32 = m
            .normals()
            .iter()
            .map(|n| (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() / 2.0)
            .sum();
        assert!((area - 444.0).abs() < 1e-3, "area {area}");
    }

    #[test]
    fn the_ply_header_counts_what_follows() {
        let mut m = TriangleMesh::default();
        m.push_prism(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], 3.0);
        let ply = m.to_ply();
        let text = String::from_utf8_lossy(&ply[..200]);
        assert!(text.contains("element vertex 20\n") && text.contains("element face 10\n"));
        let header_len = text.find("end_header\n").unwrap() + "end_header\n".len();
        assert_eq!(ply.len(), header_len + 20 * 12 + 10 * 13);
    }

    #[test]
    fn the_scene_file_names_one_mesh_per_material_it_uses() {
        let city = crate::layout::generate("c", crate::CityStyle::OldTown, 1, 512.0, 64.0);
        let dir = std::env::temp_dir().join(format!("ckmfly-scene-{}", std::process::id()));
        write_scene(&city, &dir, 100.0).unwrap();
        let xml = std::fs::read_to_string(dir.join("scene.xml")).unwrap();
        for m in meshes(&city, 100.0).keys() {
            let name = m.itu_name();
            assert!(
                xml.contains(&format!("value=\"meshes/{name}.ply\"")),
                "{name}"
            );
            assert!(dir.join("meshes").join(format!("{name}.ply")).is_file());
        }
        assert!(xml.contains("medium_dry_ground"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
