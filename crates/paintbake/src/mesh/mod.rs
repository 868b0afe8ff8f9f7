//! Triangle meshes: what the bake sees of the input scene.
//!
//! A [`Mesh`] keeps the input's node tree (so the exported .glb has the same nodes) and one
//! [`MeshPart`] per triangle primitive instance, in the node's local space. The bake itself
//! works on [`WorldGeometry`], the world-space triangle soup derived from the parts, where
//! node transforms are applied (SPEC "Conventions"). Loading from glTF lives in
//! [`crate::mesh::gltf_load`]; everything here is pure.

pub mod gltf_load;
pub mod tangents;

use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};

/// A node of the input scene, kept for export.
#[derive(Clone, Debug)]
pub struct Node {
    pub name: Option<String>,
    /// The node's local transform, column-major.
    pub local_from_parent: Mat4,
    pub children: Vec<usize>,
    /// Indices into [`Mesh::parts`] of the triangle primitives this node instances.
    pub parts: Vec<usize>,
}

/// One triangle primitive instanced by one node, in that node's local space.
#[derive(Clone, Debug)]
pub struct MeshPart {
    /// The index into [`Mesh::nodes`] of the node that instances this primitive.
    pub node: usize,
    /// A name for messages, such as `mesh 'Vase' primitive 0`.
    pub label: String,
    pub positions: Vec<Vec3>,
    /// Per-vertex normals in local space; computed from faces when the input has none.
    pub normals: Vec<Vec3>,
    /// TEXCOORD_0 when the input has it, or the generated atlas UVs after unwrapping.
    pub uvs: Option<Vec<Vec2>>,
    /// Unit tangents (xyz, w = ±1 bitangent sign) in local space: MikkTSpace tangents of
    /// the atlas UVs when the bake writes a normal map ([`tangents::generate`]), or
    /// TANGENT when reading a baked asset back. `None` otherwise.
    pub tangents: Option<Vec<Vec4>>,
    /// Triangle list, three indices per triangle.
    pub indices: Vec<u32>,
    /// World transform of the node (applied to positions; its inverse transpose to normals).
    pub world_from_local: Mat4,
}

/// Counts of what was tolerated while loading, for the bake report.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MeshStats {
    pub triangles: usize,
    pub vertices: usize,
    /// Triangles with zero area in world space (repeated or collinear vertices); they are
    /// kept in the output but never receive texels or block rays.
    pub degenerate_triangles: usize,
    /// Vertices no triangle refers to.
    pub unreferenced_vertices: usize,
    /// Primitives skipped because they are points or lines, or hold no whole triangle.
    pub skipped_primitives: usize,
    /// Parts whose normals were computed because the input had none.
    pub parts_with_computed_normals: usize,
}

/// The input scene's geometry: nodes, and the triangle primitives they instance.
#[derive(Clone, Debug)]
pub struct Mesh {
    pub nodes: Vec<Node>,
    /// Root nodes of the exported scene.
    pub roots: Vec<usize>,
    pub parts: Vec<MeshPart>,
}

/// The world-space triangle soup the bake works on.
#[derive(Clone, Debug)]
pub struct WorldGeometry {
    pub positions: Vec<Vec3>,
    /// Unit shading normals per vertex.
    pub normals: Vec<Vec3>,
    /// Atlas UVs per vertex (empty when the mesh has none yet).
    pub uvs: Vec<Vec2>,
    /// World-space tangents per vertex (xyz transformed like positions, w unchanged, as
    /// the runtime shader does); empty unless every part has tangents.
    pub tangents: Vec<Vec4>,
    /// Vertex indices per triangle.
    pub triangles: Vec<[u32; 3]>,
    /// Unit geometric normal per triangle (counter-clockwise front face), zero when degenerate.
    pub face_normals: Vec<Vec3>,
    /// The part each triangle comes from.
    pub triangle_part: Vec<u32>,
}

impl Mesh {
    /// A mesh of one part under one identity root node.
    pub fn single(
        label: &str,
        positions: Vec<Vec3>,
        indices: Vec<u32>,
        uvs: Option<Vec<Vec2>>,
    ) -> Self {
        let normals = vertex_normals(&positions, &indices);
        Mesh {
            nodes: vec![Node {
                name: Some(label.to_string()),
                local_from_parent: Mat4::IDENTITY,
                children: Vec::new(),
                parts: vec![0],
            }],
            roots: vec![0],
            parts: vec![MeshPart {
                node: 0,
                label: label.to_string(),
                positions,
                normals,
                uvs,
                tangents: None,
                indices,
                world_from_local: Mat4::IDENTITY,
            }],
        }
    }

    /// Whether every part carries UVs.
    pub fn has_uvs(&self) -> bool {
        self.parts.iter().all(|p| p.uvs.is_some())
    }

    pub fn triangle_count(&self) -> usize {
        self.parts.iter().map(|p| p.indices.len() / 3).sum()
    }

    /// Statistics of degenerate triangles and unreferenced vertices.
    pub fn stats(&self) -> MeshStats {
        let world = self.world();
        let mut referenced = vec![false; world.positions.len()];
        for t in &world.triangles {
            for &v in t {
                referenced[v as usize] = true;
            }
        }
        MeshStats {
            triangles: world.triangles.len(),
            vertices: world.positions.len(),
            degenerate_triangles: world
                .face_normals
                .iter()
                .filter(|n| *n == &Vec3::ZERO)
                .count(),
            unreferenced_vertices: referenced.iter().filter(|r| !**r).count(),
            ..Default::default()
        }
    }

    /// World-space geometry of all parts, concatenated in part order.
    pub fn world(&self) -> WorldGeometry {
        let mut geometry = WorldGeometry {
            positions: Vec::new(),
            normals: Vec::new(),
            uvs: Vec::new(),
            tangents: Vec::new(),
            triangles: Vec::new(),
            face_normals: Vec::new(),
            triangle_part: Vec::new(),
        };
        let with_uvs = self.has_uvs();
        let with_tangents = self.parts.iter().all(|p| p.tangents.is_some());
        for (part_index, part) in self.parts.iter().enumerate() {
            let base = geometry.positions.len() as u32;
            let m = part.world_from_local;
            let normal_matrix = Mat3::from_mat4(m).inverse().transpose();
            // A mirroring transform flips the winding; glTF says to flip the front face too.
            let mirrored = Mat3::from_mat4(m).determinant() < 0.0;
            geometry
                .positions
                .extend(part.positions.iter().map(|p| m.transform_point3(*p)));
            geometry.normals.extend(
                part.normals
                    .iter()
                    .map(|n| (normal_matrix * *n).normalize_or_zero()),
            );
            if with_uvs {
                geometry
                    .uvs
                    .extend(part.uvs.as_ref().expect("checked by has_uvs"));
            }
            if with_tangents {
                let model = Mat3::from_mat4(m);
                geometry.tangents.extend(
                    part.tangents
                        .iter()
                        .flatten()
                        .map(|t| (model * t.truncate()).extend(t.w)),
                );
            }
            for tri in part.indices.chunks_exact(3) {
                let t = if mirrored {
                    [base + tri[0], base + tri[2], base + tri[1]]
                } else {
                    [base + tri[0], base + tri[1], base + tri[2]]
                };
                geometry.triangles.push(t);
                geometry.triangle_part.push(part_index as u32);
            }
        }
        geometry.face_normals = geometry
            .triangles
            .iter()
            .map(|t| face_normal(&geometry.positions, t))
            .collect();
        geometry
    }
}

/// The unit normal of a counter-clockwise triangle, or zero when it has (almost) no area.
pub fn face_normal(positions: &[Vec3], t: &[u32; 3]) -> Vec3 {
    let [a, b, c] = t.map(|i| positions[i as usize]);
    let cross = (b - a).cross(c - a);
    let scale = (b - a).length_squared().max((c - a).length_squared());
    // Relative test, so that tiny but well-shaped triangles are not called degenerate.
    if scale == 0.0 || cross.length_squared() <= 1e-14 * scale * scale {
        Vec3::ZERO
    } else {
        cross.normalize()
    }
}

/// Area-weighted vertex normals; vertices of degenerate triangles only get a fallback +Y.
pub fn vertex_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for tri in indices.chunks_exact(3) {
        let [a, b, c] = [tri[0], tri[1], tri[2]].map(|i| positions[i as usize]);
        // The cross product's length is twice the area: the weighting comes for free.
        let n = (b - a).cross(c - a);
        if n.is_finite() {
            for &i in tri {
                normals[i as usize] += n;
            }
        }
    }
    normals
        .into_iter()
        .map(|n| n.try_normalize().unwrap_or(Vec3::Y))
        .collect()
}
