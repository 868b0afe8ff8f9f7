//! Meshes that break the simple rules (paper sections 4.2 and 4.4.1, and the plants of
//! section 5): what `init` reports about a mesh's topology, and when it turns occlusion
//! culling off.
//!
//! - **Non-manifold and open meshes** need nothing special: paintbake tests visibility
//!   per texel against the triangles themselves, never against an edge structure, so
//!   edges shared by three faces or left open change nothing (the paper too textures
//!   faces independently, "even for non-manifold meshes"). `init` counts them for the
//!   artist, because open meshes seen from behind show their back faces' absence.
//! - **Intersecting polygons**: the paper's scan-line test throws both polygons of an
//!   intersection out and suggests depth-sorting the faces instead. paintbake's per-texel
//!   ray cast *is* a depth test, per point: each polygon keeps the part in front of the
//!   other, which is what the depth-sorted alternative approximates per face.
//! - **Plant-like meshes** (the paper's 20,000-face plants, "we did not do any occlusion
//!   culling; all of the faces map to one of the paintings"): many small separate pieces
//!   hide each other everywhere, so occlusion layers would need as many layers as there
//!   are leaves. [`Topology::plant_like`] recognises them and `init` writes
//!   `occlusion = false` on every painting.

use std::collections::HashMap;

use serde::Serialize;

use crate::mesh::WorldGeometry;

/// Counts that describe how a mesh is connected.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Topology {
    /// Non-degenerate triangles.
    pub faces: usize,
    /// Pieces connected through shared corners (vertices within a millionth of the mesh's
    /// size count as one, so UV seams do not split pieces).
    pub components: usize,
    /// Faces of the largest piece.
    pub largest_component: usize,
    /// The median number of faces per piece.
    pub median_component: usize,
    /// Edges with one face: the mesh is open there.
    pub boundary_edges: usize,
    /// Edges with three or more faces.
    pub non_manifold_edges: usize,
}

/// The least faces, pieces, and the most faces per piece (median) of a plant-like mesh.
pub const PLANT_MIN_FACES: usize = 2000;
pub const PLANT_MIN_COMPONENTS: usize = 100;
pub const PLANT_MAX_MEDIAN_COMPONENT: usize = 64;

impl Topology {
    /// Foliage: at least [`PLANT_MIN_FACES`] faces in at least [`PLANT_MIN_COMPONENTS`]
    /// pieces, the median piece having at most [`PLANT_MAX_MEDIAN_COMPONENT`] faces.
    pub fn plant_like(&self) -> bool {
        self.faces >= PLANT_MIN_FACES
            && self.components >= PLANT_MIN_COMPONENTS
            && self.median_component <= PLANT_MAX_MEDIAN_COMPONENT
    }
}

/// Analyses the connectivity of `geometry`'s non-degenerate triangles.
pub fn analyse(geometry: &WorldGeometry) -> Topology {
    // Weld positions closer than a millionth of the mesh's size, so that split seam
    // vertices (and seams computed as cos 2π != 1) join again.
    let (_, radius) = crate::workflow::surface::bounding_sphere(geometry);
    let cell = (radius * 1e-6).max(f32::MIN_POSITIVE);
    let mut welded: HashMap<[i64; 3], u32> = HashMap::new();
    let id: Vec<u32> = geometry
        .positions
        .iter()
        .map(|p| {
            let key = (*p / cell).round().to_array().map(|c| c as i64);
            let next = welded.len() as u32;
            *welded.entry(key).or_insert(next)
        })
        .collect();
    let mut parent: Vec<u32> = (0..welded.len() as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    let mut faces = Vec::new();
    for (t, tri) in geometry.triangles.iter().enumerate() {
        if geometry.face_normals[t] == glam::Vec3::ZERO {
            continue;
        }
        let v = tri.map(|i| id[i as usize]);
        if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
            continue;
        }
        faces.push(v[0]);
        for k in 0..3 {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra as usize] = rb;
            }
        }
    }
    let mut sizes: HashMap<u32, usize> = HashMap::new();
    for &v in &faces {
        *sizes.entry(find(&mut parent, v)).or_insert(0) += 1;
    }
    let mut per_component: Vec<usize> = sizes.into_values().collect();
    per_component.sort_unstable();
    Topology {
        faces: faces.len(),
        components: per_component.len(),
        largest_component: per_component.last().copied().unwrap_or(0),
        median_component: per_component
            .get(per_component.len() / 2)
            .copied()
            .unwrap_or(0),
        boundary_edges: edges.values().filter(|&&n| n == 1).count(),
        non_manifold_edges: edges.values().filter(|&&n| n >= 3).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;
    use glam::Vec3;

    #[test]
    fn a_closed_sphere_is_one_manifold_piece() {
        let t = analyse(&crate::demo::uv_sphere(12, 1.0).world());
        assert_eq!(t.components, 1);
        assert_eq!(t.boundary_edges, 0);
        assert_eq!(t.non_manifold_edges, 0);
        assert!(!t.plant_like());
    }

    #[test]
    fn three_fins_on_one_edge_are_non_manifold() {
        let positions = vec![
            Vec3::ZERO,
            Vec3::Y,
            Vec3::X,
            Vec3::Z,
            Vec3::new(-1.0, 0.0, -1.0),
        ];
        let indices = vec![0, 1, 2, 0, 3, 1, 0, 1, 4];
        let t = analyse(&Mesh::single("fins", positions, indices, None).world());
        assert_eq!(t.non_manifold_edges, 1);
        assert_eq!(t.boundary_edges, 6);
        assert_eq!(t.components, 1);
    }
}
