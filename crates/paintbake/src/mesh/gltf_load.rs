//! Loading meshes from glTF 2.0 (.glb and .gltf).
//!
//! Every triangle primitive of every node of the default scene is loaded, with the node's
//! world transform kept beside it. The loader is defensive because the files come from
//! users: buffer URIs that leave the file's folder are refused, every accessor is checked
//! against its buffer before it is read (so absurd lengths are an error, not a panic), and
//! index values are checked against the vertex count.

use std::path::{Component, Path};

use glam::{Mat4, Vec2, Vec3, Vec4};
use gltf::mesh::Mode;

use super::{Mesh, MeshPart, MeshStats, Node, vertex_normals};
use crate::error::{Error, Result};

/// The largest world-space coordinate accepted, metres. The BVH builder sums surface
/// areas (products of two extents) times triangle counts in f32; coordinates of 1e36, which
/// are finite, overflowed those sums and made obvhs panic (found by fuzzing). A million
/// million metres keeps every sum finite and is far beyond anything painted.
pub const MAX_COORDINATE: f32 = 1e12;

/// The most nodes deep a scene may nest; deeper trees are refused as malformed.
const MAX_NODE_DEPTH: usize = 256;

/// Loads a .glb or .gltf file from disk.
pub fn load(path: &Path) -> Result<(Mesh, MeshStats)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    from_bytes(&bytes, path, &mut file_reader(path))
}

/// Parses glTF bytes; `path` is only used in messages, and `read_uri` resolves external
/// buffer URIs (already checked not to leave the file's folder).
pub fn from_bytes(
    bytes: &[u8],
    path: &Path,
    read_uri: &mut dyn FnMut(&str) -> Result<Vec<u8>>,
) -> Result<(Mesh, MeshStats)> {
    let gltf = parse(bytes).map_err(|m| mesh_error(path, format!("not a valid glTF file: {m}")))?;
    let buffers = load_buffers(&gltf, path, read_uri)?;

    let scene = gltf
        .default_scene()
        .or_else(|| gltf.scenes().next())
        .ok_or_else(|| mesh_error(path, "the file has no scene"))?;

    let mut loader = Loader {
        path,
        buffers: &buffers,
        nodes: Vec::new(),
        parts: Vec::new(),
        stats: MeshStats::default(),
        node_slot: vec![None; gltf.nodes().len()],
    };
    let mut roots = Vec::new();
    for node in scene.nodes() {
        roots.push(loader.visit(node, Mat4::IDENTITY, 0)?);
    }
    let Loader {
        nodes,
        parts,
        mut stats,
        ..
    } = loader;
    let mesh = Mesh {
        nodes,
        roots,
        parts,
    };
    if mesh.triangle_count() == 0 {
        return Err(mesh_error(path, "the scene has no triangles"));
    }
    let counted = mesh.stats();
    stats.triangles = counted.triangles;
    stats.vertices = counted.vertices;
    stats.degenerate_triangles = counted.degenerate_triangles;
    stats.unreferenced_vertices = counted.unreferenced_vertices;
    Ok((mesh, stats))
}

/// Parses and validates glTF bytes as `gltf::Gltf::from_slice` does, after the checks
/// that the gltf crates themselves skip and would panic on instead (both found by
/// fuzzing): the GLB header's length, and the POSITION accessor index, which gltf-json's
/// validation reads before it has checked that the accessor exists.
fn parse(bytes: &[u8]) -> std::result::Result<gltf::Gltf, String> {
    use gltf::json::validation::Validate;
    check_glb_header(bytes)?;
    let gltf = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| e.to_string())?;
    let root = gltf.document.as_json();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            if let Some(index) = primitive
                .attributes
                .values()
                .find(|i| i.value() >= root.accessors.len())
            {
                return Err(format!(
                    "mesh {m} primitive {p} refers to accessor {}, but there are {}",
                    index.value(),
                    root.accessors.len()
                ));
            }
        }
    }
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |path, error| {
        errors.push((path(), error))
    });
    if errors.is_empty() {
        Ok(gltf)
    } else {
        Err(gltf::Error::Validation(errors).to_string())
    }
}

/// Refuses a GLB whose header declares fewer bytes than the 12-byte header itself. The
/// gltf crate subtracts the header size from that length unchecked, which overflows (a
/// panic where overflow checks are on, as in debug builds).
fn check_glb_header(bytes: &[u8]) -> std::result::Result<(), String> {
    if let Some(header) = bytes.strip_prefix(b"glTF")
        && let Some(length) = header.get(4..8)
    {
        let length = u32::from_le_bytes(length.try_into().expect("four bytes"));
        if length < 12 {
            return Err(format!(
                "the GLB header declares {length} bytes, less than the header"
            ));
        }
    }
    Ok(())
}

/// Loads every buffer of a parsed glTF: the GLB BIN chunk, base64 data URIs, or files
/// through `read_uri`; each must hold at least its declared length.
pub fn load_buffers(
    gltf: &gltf::Gltf,
    path: &Path,
    read_uri: &mut dyn FnMut(&str) -> Result<Vec<u8>>,
) -> Result<Vec<Vec<u8>>> {
    let mut blob = gltf.blob.clone();
    let mut buffers = Vec::new();
    for buffer in gltf.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob
                .take()
                .ok_or_else(|| mesh_error(path, "buffer refers to a missing GLB BIN chunk"))?,
            gltf::buffer::Source::Uri(uri) => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    decode_data_uri(rest).map_err(|m| mesh_error(path, m))?
                } else {
                    read_uri(uri)?
                }
            }
        };
        if data.len() < buffer.length() {
            return Err(mesh_error(
                path,
                format!(
                    "buffer {} declares {} bytes but holds {}",
                    buffer.index(),
                    buffer.length(),
                    data.len()
                ),
            ));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// A reader for external URIs relative to `path`'s folder that refuses to leave it.
pub fn file_reader(path: &Path) -> impl FnMut(&str) -> Result<Vec<u8>> + '_ {
    let base = path.parent().unwrap_or(Path::new("."));
    move |uri: &str| {
        let relative = checked_relative_uri(uri).map_err(|message| mesh_error(path, message))?;
        let full = base.join(relative);
        std::fs::read(&full).map_err(|e| Error::io(full, e))
    }
}

struct Loader<'a> {
    path: &'a Path,
    buffers: &'a [Vec<u8>],
    nodes: Vec<Node>,
    parts: Vec<MeshPart>,
    stats: MeshStats,
    /// Which output node each input node became, to refuse nodes reached twice (cycles).
    node_slot: Vec<Option<usize>>,
}

impl Loader<'_> {
    fn visit(&mut self, node: gltf::Node, parent_world: Mat4, depth: usize) -> Result<usize> {
        if depth > MAX_NODE_DEPTH || self.node_slot[node.index()].is_some() {
            return Err(mesh_error(
                self.path,
                format!("node {} is reached twice or nests too deep", node.index()),
            ));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        if !local.is_finite() {
            return Err(mesh_error(
                self.path,
                format!("node {} has a non-finite transform", node.index()),
            ));
        }
        let world = parent_world * local;
        if !world.is_finite() {
            return Err(mesh_error(
                self.path,
                format!(
                    "node {} has a world transform past the float range",
                    node.index()
                ),
            ));
        }
        let slot = self.nodes.len();
        self.node_slot[node.index()] = Some(slot);
        self.nodes.push(Node {
            name: node.name().map(str::to_string),
            local_from_parent: local,
            children: Vec::new(),
            parts: Vec::new(),
        });
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                let label = format!(
                    "mesh {} ('{}') primitive {}",
                    mesh.index(),
                    mesh.name().unwrap_or(""),
                    primitive.index()
                );
                if let Some(part) = self.primitive(&primitive, slot, world, label)? {
                    self.nodes[slot].parts.push(self.parts.len());
                    self.parts.push(part);
                }
            }
        }
        for child in node.children() {
            let child_slot = self.visit(child, world, depth + 1)?;
            self.nodes[slot].children.push(child_slot);
        }
        Ok(slot)
    }

    fn primitive(
        &mut self,
        primitive: &gltf::Primitive,
        node: usize,
        world: Mat4,
        label: String,
    ) -> Result<Option<MeshPart>> {
        let mode = primitive.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.stats.skipped_primitives += 1;
            return Ok(None);
        }
        let error = |message: String| mesh_error(self.path, format!("{label}: {message}"));
        let positions_accessor = primitive
            .get(&gltf::Semantic::Positions)
            .ok_or_else(|| error("has no POSITION attribute".into()))?;
        self.check_accessor(&positions_accessor, "POSITION", Kind::Vec3Float, &label)?;
        let reader = primitive.reader(|b| self.buffers.get(b.index()).map(|d| d.as_slice()));
        let positions: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| error("POSITION cannot be read".into()))?
            .map(Vec3::from)
            .collect();
        if positions.iter().any(|p| !p.is_finite()) {
            return Err(error("POSITION holds NaN or infinite values".into()));
        }
        // Everything after loading works in world space, where finite values can still
        // overflow under a large node transform, or be too large for the BVH's sums.
        if let Some(p) = positions
            .iter()
            .map(|p| world.transform_point3(*p))
            .find(|p| !p.is_finite() || p.abs().max_element() > MAX_COORDINATE)
        {
            return Err(error(format!(
                "POSITION reaches {p} in world space, beyond ±{MAX_COORDINATE:e} m (or past the float range)"
            )));
        }
        let vertex_count = positions.len();

        let raw_indices: Vec<u32> = match primitive.indices() {
            Some(accessor) => {
                self.check_accessor(&accessor, "indices", Kind::Index, &label)?;
                reader
                    .read_indices()
                    .ok_or_else(|| error("indices cannot be read".into()))?
                    .into_u32()
                    .collect()
            }
            None => (0..vertex_count as u32).collect(),
        };
        if let Some(bad) = raw_indices.iter().find(|&&i| i as usize >= vertex_count) {
            return Err(error(format!(
                "index {bad} is out of range for {vertex_count} vertices"
            )));
        }
        let indices = triangle_list(mode, &raw_indices);
        // Fewer than three indices make no triangle. Such a primitive is skipped like a
        // line, not kept as an empty part: the exporter would write it back with empty
        // accessors, which glTF forbids (found by fuzzing the round trip).
        if indices.is_empty() {
            self.stats.skipped_primitives += 1;
            return Ok(None);
        }

        let normals = match primitive.get(&gltf::Semantic::Normals) {
            Some(accessor) => {
                self.check_accessor(&accessor, "NORMAL", Kind::Vec3Float, &label)?;
                let normals: Vec<Vec3> = reader
                    .read_normals()
                    .ok_or_else(|| error("NORMAL cannot be read".into()))?
                    .map(Vec3::from)
                    .collect();
                if normals.len() != vertex_count {
                    return Err(error("NORMAL and POSITION counts differ".into()));
                }
                // Zero or non-finite normals are replaced so that lighting never sees NaN.
                let computed = vertex_normals(&positions, &indices);
                normals
                    .into_iter()
                    .zip(computed)
                    .map(|(n, c)| n.try_normalize().unwrap_or(c))
                    .collect()
            }
            None => {
                self.stats.parts_with_computed_normals += 1;
                vertex_normals(&positions, &indices)
            }
        };

        let uvs = match primitive.get(&gltf::Semantic::TexCoords(0)) {
            Some(accessor) => {
                self.check_accessor(&accessor, "TEXCOORD_0", Kind::TexCoord, &label)?;
                let uvs: Vec<Vec2> = reader
                    .read_tex_coords(0)
                    .ok_or_else(|| error("TEXCOORD_0 cannot be read".into()))?
                    .into_f32()
                    .map(Vec2::from)
                    .collect();
                if uvs.len() != vertex_count {
                    return Err(error("TEXCOORD_0 and POSITION counts differ".into()));
                }
                if uvs.iter().any(|uv| !uv.is_finite()) {
                    return Err(error("TEXCOORD_0 holds NaN or infinite values".into()));
                }
                Some(uvs)
            }
            None => None,
        };

        // Tangents are read (for baked assets with a normal map) but never trusted blindly:
        // a count mismatch or non-finite values drop them, and the renderer then ignores
        // the normal map rather than shading with garbage.
        let tangents = match primitive.get(&gltf::Semantic::Tangents) {
            Some(accessor) => {
                self.check_accessor(&accessor, "TANGENT", Kind::Vec4Float, &label)?;
                reader.read_tangents().and_then(|read| {
                    let tangents: Vec<Vec4> = read.map(Vec4::from).collect();
                    (tangents.len() == vertex_count && tangents.iter().all(|t| t.is_finite()))
                        .then_some(tangents)
                })
            }
            None => None,
        };

        Ok(Some(MeshPart {
            node,
            label,
            positions,
            normals,
            uvs,
            tangents,
            indices,
            world_from_local: world,
        }))
    }

    /// Checks that accessor `what` has the type its reader reads (`kind`), lies inside its
    /// buffer view and the view inside its buffer, so that reading it can never index out
    /// of bounds. The gltf crate's readers trust the type, the count and the stride: a
    /// mismatched type or a stride shorter than an element makes them panic, and a count
    /// of 0 underflows.
    fn check_accessor(
        &self,
        accessor: &gltf::Accessor,
        what: &str,
        kind: Kind,
        label: &str,
    ) -> Result<()> {
        let error = |message: String| {
            mesh_error(
                self.path,
                format!("{label}: accessor {}: {message}", accessor.index()),
            )
        };
        if accessor.sparse().is_some() {
            return Err(error("sparse accessors are not supported".into()));
        }
        if !kind.accepts(accessor) {
            return Err(error(format!(
                "{what} is {:?} of {:?}, but must be {}",
                accessor.dimensions(),
                accessor.data_type(),
                kind.describe()
            )));
        }
        if accessor.count() == 0 {
            return Err(error("has no elements (count 0)".into()));
        }
        let view = accessor
            .view()
            .ok_or_else(|| error("has no buffer view".into()))?;
        let buffer_len = self
            .buffers
            .get(view.buffer().index())
            .map(Vec::len)
            .ok_or_else(|| error("refers to a missing buffer".into()))?;
        view.offset()
            .checked_add(view.length())
            .filter(|&end| end <= buffer_len)
            .ok_or_else(|| error("its buffer view runs past the end of the buffer".into()))?;
        let element = accessor.size();
        let stride = view.stride().unwrap_or(element);
        if stride < element {
            return Err(error(format!(
                "its buffer view's byteStride {stride} is shorter than one {element}-byte element"
            )));
        }
        let count = accessor.count();
        if count > 0 {
            let needed = (count - 1)
                .checked_mul(stride)
                .and_then(|n| n.checked_add(element))
                .and_then(|n| n.checked_add(accessor.offset()));
            if needed.is_none_or(|n| n > view.length()) {
                return Err(error(format!(
                    "{count} elements do not fit in a buffer view of {} bytes",
                    view.length()
                )));
            }
        }
        Ok(())
    }
}

/// What an accessor holds, as the loader reads it (glTF 2.0, 3.7.2.1 and 3.7.2.2).
#[derive(Clone, Copy, Debug)]
enum Kind {
    /// POSITION and NORMAL: VEC3 of FLOAT.
    Vec3Float,
    /// TANGENT: VEC4 of FLOAT.
    Vec4Float,
    /// TEXCOORD_0: VEC2 of FLOAT, UNSIGNED_BYTE or UNSIGNED_SHORT.
    TexCoord,
    /// Indices: SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT.
    Index,
}

impl Kind {
    fn accepts(self, accessor: &gltf::Accessor) -> bool {
        use gltf::accessor::{DataType as D, Dimensions};
        let (dimensions, data) = (accessor.dimensions(), accessor.data_type());
        match self {
            Kind::Vec3Float => dimensions == Dimensions::Vec3 && data == D::F32,
            Kind::Vec4Float => dimensions == Dimensions::Vec4 && data == D::F32,
            Kind::TexCoord => {
                dimensions == Dimensions::Vec2 && matches!(data, D::F32 | D::U8 | D::U16)
            }
            Kind::Index => {
                dimensions == Dimensions::Scalar && matches!(data, D::U8 | D::U16 | D::U32)
            }
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Kind::Vec3Float => "VEC3 of FLOAT",
            Kind::Vec4Float => "VEC4 of FLOAT",
            Kind::TexCoord => "VEC2 of FLOAT, UNSIGNED_BYTE or UNSIGNED_SHORT",
            Kind::Index => "SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT",
        }
    }
}

/// Converts strips and fans to a triangle list; a trailing partial triangle is dropped.
fn triangle_list(mode: Mode, indices: &[u32]) -> Vec<u32> {
    match mode {
        Mode::TriangleStrip => (2..indices.len())
            .flat_map(|i| {
                if i % 2 == 0 {
                    [indices[i - 2], indices[i - 1], indices[i]]
                } else {
                    [indices[i - 1], indices[i - 2], indices[i]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..indices.len())
            .flat_map(|i| [indices[0], indices[i - 1], indices[i]])
            .collect(),
        _ => indices[..indices.len() / 3 * 3].to_vec(),
    }
}

/// Refuses URIs that could read outside the glTF file's folder: absolute paths, schemes
/// other than `data:`, and `..` components.
pub fn checked_relative_uri(uri: &str) -> std::result::Result<std::path::PathBuf, String> {
    let decoded = percent_decode(uri);
    if decoded.contains(':') {
        return Err(format!("URI '{uri}' uses an unsupported scheme"));
    }
    let path = Path::new(&decoded);
    if path
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(format!("URI '{uri}' leaves the file's folder"));
    }
    Ok(path.to_path_buf())
}

fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%'
            && i + 2 < bytes.len()
            && let Some(v) = std::str::from_utf8(&bytes[i + 1..i + 3])
                .ok()
                .and_then(|hex| u8::from_str_radix(hex, 16).ok())
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn decode_data_uri(rest: &str) -> std::result::Result<Vec<u8>, String> {
    use base64::Engine;
    let (_, payload) = rest
        .split_once(";base64,")
        .ok_or_else(|| "only base64 data URIs are supported".to_string())?;
    base64::engine::general_purpose::STANDARD
        .decode(payload)
        .map_err(|e| format!("bad base64 data URI: {e}"))
}

fn mesh_error(path: &Path, message: impl Into<String>) -> Error {
    Error::Mesh {
        file: path.to_path_buf(),
        message: message.into(),
    }
}
