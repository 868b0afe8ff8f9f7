//! Automatic UV atlases for parts that have no usable texture coordinates.
//!
//! SPEC `[atlas]`: with `uv = "xatlas"` (or `"auto"` on a mesh without `TEXCOORD_0`) every
//! mesh part is unwrapped into one shared square atlas of `resolution` x `resolution`
//! texels, with at least `padding` empty texels between charts so that the bake's dilation
//! and bilinear filtering never mix two charts.
//!
//! Two unwrappers share one contract here:
//!
//! - [`xatlas_unwrap`], the generator the SPEC names, runs the C++ xatlas that the
//!   `xatlas-rs` crate compiles. That crate's own Rust bindings carry Windows (MSVC)
//!   symbol names and do not link on Linux, so the calls go through our own declarations
//!   in [`xatlas_ffi`], which use the Itanium names of the same static library.
//! - [`uvunwrap_unwrap`] runs the pure-Rust `uvunwrap` crate. In the comparison of
//!   `examples/unwrap_compare.rs` it was 8 to 700 times faster than this (2019) xatlas and
//!   used the page better; the figures, and the SPEC change that making it the default
//!   would need, are in `docs/uv-unwrapping.md`.
//!
//! The contract of both, checked by the tests below:
//!
//! - All parts share ONE atlas page; an input that cannot be fitted on one page is an
//!   error, never a second page.
//! - UVs are normalised to `[0, 1]`: texel `(i, j)` covers `[i/res, (i+1)/res] x
//!   [j/res, (j+1)/res]` and `v` grows with the image row, so `(0, 0)` is the top-left
//!   corner of the image, which is glTF's convention. Neither unwrapper has a notion of
//!   "up": both place charts in a bitmap indexed `(x, y)` = (column, row), so dividing
//!   their texel coordinates by the atlas size gives exactly this mapping, as long as
//!   the image writer stores row `j` as image row `j` (top to bottom).
//! - Chart texels are at least `padding` texels apart (Chebyshev distance between any two
//!   texels that two different charts touch, minus one; see [`measure_atlas`]).
//! - Triangle `k` of an output is triangle `k` of its input, and corner `c` of it refers
//!   to an output vertex whose `xref` is exactly input index `3k + c`'s vertex (not merely
//!   a vertex at the same position), so every per-vertex attribute can be copied through
//!   `xref`.
//! - Degenerate (zero-area) triangles and unreferenced vertices are accepted. Degenerate
//!   triangles keep their place in the output with a valid (collapsed) UV; they receive
//!   no texels.

#[path = "xatlas_ffi.rs"]
pub(crate) mod xatlas_ffi;

use std::collections::{HashMap, VecDeque};
use std::time::Instant;

use glam::{Vec2, Vec3};

use crate::error::{Error, Result};

/// One mesh part to unwrap, positions in world space (chart sizes follow world area).
#[derive(Clone, Copy, Debug)]
pub struct UnwrapInput<'a> {
    pub positions: &'a [Vec3],
    /// Per-vertex normals, or empty. xatlas treats vertices that share a position but not
    /// a normal as a seam (a hard edge), which keeps hard edges on chart boundaries.
    /// `uvunwrap` infers the same from split vertices and ignores this.
    pub normals: &'a [Vec3],
    /// Triangle list, three indices per triangle.
    pub indices: &'a [u32],
}

/// The unwrapped part: vertices may be split along seams; xref maps each new vertex to the input vertex it came from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UnwrapOutput {
    /// For each output vertex, the input vertex it was made from.
    pub xref: Vec<u32>,
    /// For each output vertex, its atlas coordinate in `[0, 1]` (see the module docs).
    pub uvs: Vec<Vec2>,
    /// Triangle list over the output vertices, in the input's triangle order.
    pub indices: Vec<u32>,
}

/// What an unwrap produced and cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UnwrapStats {
    /// Charts over all parts.
    pub charts: usize,
    /// Wall-clock time of the whole call.
    pub seconds: f64,
    /// Fraction of atlas texels covered by charts: the summed UV area of all triangles
    /// (charts never overlap, so this is the covered area).
    pub utilization: f32,
}

/// The smallest atlas accepted. Below this, even modest padding leaves no room for charts.
pub const MIN_RESOLUTION: u32 = 16;
/// The largest atlas accepted: xatlas keeps one bit per texel per page during packing and
/// the distance check in [`measure_atlas`] 8 bytes per texel, which stays reasonable here.
pub const MAX_RESOLUTION: u32 = 16384;

/// How many packings [`xatlas_unwrap`] tries while searching for the highest texel
/// density that fits one page (plus possibly one to repeat the best). Packing dominates
/// the cost on large atlases, so the search stops early once it is within
/// [`DENSITY_TOLERANCE`].
const MAX_PACK_ROUNDS: usize = 8;

/// The density search stops when the best fitting density is within this factor of the
/// lowest overflowing one; 4% in density is about 8% in chart area.
const DENSITY_TOLERANCE: f32 = 1.04;

/// Unwraps all parts with xatlas into one `resolution` x `resolution` atlas with
/// `padding` gutter texels between charts.
pub fn xatlas_unwrap(
    inputs: &[UnwrapInput],
    resolution: u32,
    padding: u32,
) -> Result<(Vec<UnwrapOutput>, UnwrapStats)> {
    let start = Instant::now();
    validate(inputs, resolution, padding)?;
    let frame = Frame::new(inputs);
    silence_xatlas();

    let atlas = XatlasHandle::new()?;
    // Parts without triangles are not given to xatlas: with an index count of 0 it would
    // read the vertices as a triangle soup instead. `added[k]` is the input part of the
    // k-th xatlas mesh.
    let mut added = Vec::new();
    for (part, input) in inputs.iter().enumerate() {
        if input.indices.is_empty() {
            continue;
        }
        let positions = frame.positions(input);
        // Normals only steer seam placement, so unusable ones are zeroed rather than
        // rejected; NaN would never compare equal and would put a seam at every vertex.
        let normals: Vec<[f32; 3]> = input
            .normals
            .iter()
            .map(|n| {
                if n.is_finite() {
                    n.to_array()
                } else {
                    [0.0; 3]
                }
            })
            .collect();
        let decl = xatlas_ffi::MeshDecl {
            vertexCount: input.positions.len() as u32,
            vertexPositionData: positions.as_ptr().cast(),
            vertexPositionStride: 12,
            vertexNormalData: if normals.is_empty() {
                std::ptr::null()
            } else {
                normals.as_ptr().cast()
            },
            vertexNormalStride: if normals.is_empty() { 0 } else { 12 },
            indexCount: input.indices.len() as u32,
            indexData: input.indices.as_ptr().cast(),
            indexFormat: xatlas_ffi::INDEX_FORMAT_UINT32,
            ..Default::default()
        };
        // SAFETY: the atlas is live, and every pointer in `decl` points into a buffer of
        // the declared count and stride that outlives the call (xatlas copies the data).
        let status = unsafe { xatlas_ffi::AddMesh(atlas.0, &decl) };
        if status != xatlas_ffi::ADD_MESH_SUCCESS {
            return Err(Error::atlas(format!(
                "part {part}: xatlas rejected the mesh: {}",
                add_mesh_error_text(status)
            )));
        }
        added.push(part);
    }

    let mut outputs = vec![UnwrapOutput::default(); inputs.len()];
    if added.is_empty() {
        let stats = stats(&outputs, 0, start);
        return Ok((outputs, stats));
    }

    // SAFETY: the atlas is live and holds at least one mesh; null callbacks are allowed.
    unsafe {
        xatlas_ffi::ComputeCharts(
            atlas.0,
            xatlas_ffi::ChartOptions::default(),
            None,
            std::ptr::null_mut(),
        );
        xatlas_ffi::ParameterizeCharts(atlas.0, None, None, std::ptr::null_mut());
    }
    let packed = pack_one_page(&atlas, resolution, padding)?;

    // SAFETY: after PackCharts, `meshes` holds `meshCount` meshes whose arrays have the
    // stated lengths; they stay valid until the next xatlas call on this atlas or Destroy,
    // and `atlas` outlives this loop.
    let meshes = unsafe { slice_or_empty(packed.meshes, packed.meshCount) };
    if meshes.len() != added.len() {
        return Err(Error::atlas(format!(
            "xatlas returned {} meshes for {} parts",
            meshes.len(),
            added.len()
        )));
    }
    for (mesh, &part) in meshes.iter().zip(&added) {
        // SAFETY: see above.
        let (vertices, indices) = unsafe {
            (
                slice_or_empty(mesh.vertexArray, mesh.vertexCount),
                slice_or_empty(mesh.indexArray, mesh.indexCount),
            )
        };
        let scale = 1.0 / resolution as f32;
        let raw = UnwrapOutput {
            xref: vertices.iter().map(|v| v.xref).collect(),
            uvs: vertices
                .iter()
                .map(|v| {
                    // Vertices of ignored (degenerate) faces are in no atlas and come back
                    // at (0, 0), which is a valid coordinate; those faces cover no texels.
                    let uv = Vec2::from(v.uv) * scale;
                    if uv.is_finite() {
                        uv.clamp(Vec2::ZERO, Vec2::ONE)
                    } else {
                        Vec2::ZERO
                    }
                })
                .collect(),
            indices: indices.to_vec(),
        };
        outputs[part] = finish_output(part, &inputs[part], raw)?;
    }
    let stats = stats(&outputs, packed.chartCount as usize, start);
    Ok((outputs, stats))
}

/// Unwraps all parts with the pure-Rust `uvunwrap` crate, under the same contract as
/// [`xatlas_unwrap`].
pub fn uvunwrap_unwrap(
    inputs: &[UnwrapInput],
    resolution: u32,
    padding: u32,
) -> Result<(Vec<UnwrapOutput>, UnwrapStats)> {
    let start = Instant::now();
    validate(inputs, resolution, padding)?;
    let frame = Frame::new(inputs);
    let positions: Vec<Vec<[f32; 3]>> = inputs.iter().map(|input| frame.positions(input)).collect();
    let meshes: Vec<uvunwrap::MeshInput> = positions
        .iter()
        .zip(inputs)
        .map(|(p, input)| uvunwrap::MeshInput::new(p, input.indices))
        .collect();
    let options = uvunwrap::Options {
        // uvunwrap pads every chart on all sides, so charts end up 2 x `padding` apart;
        // half our gutter, rounded up, gives at least `padding` texels between charts.
        padding: padding.div_ceil(2),
        density: uvunwrap::Density::Auto {
            page_size: resolution,
        },
        ..Default::default()
    };
    // uvunwrap is safe Rust, but a panic in a dependency must not take the bake down:
    // catching it turns it into an ordinary atlas error.
    let generated = std::panic::catch_unwind(|| uvunwrap::generate(&meshes, &options))
        .map_err(|_| Error::atlas("uvunwrap panicked"))?
        .map_err(|e| Error::atlas(format!("uvunwrap: {e}")))?;
    if generated.page_count > 1 {
        return Err(Error::atlas(format!(
            "uvunwrap needed {} pages of {resolution}x{resolution} texels; the atlas must be one page",
            generated.page_count
        )));
    }
    if generated.meshes.len() != inputs.len()
        || generated.width > resolution
        || generated.height > resolution
    {
        return Err(Error::atlas(format!(
            "uvunwrap returned {} meshes on a {}x{} page for {} parts on {resolution}x{resolution}",
            generated.meshes.len(),
            generated.width,
            generated.height,
            inputs.len()
        )));
    }
    // uvunwrap crops the page to the rows it used and normalises by the cropped size;
    // rescale to the full square page, whose top-left corner it shares.
    let to_page = Vec2::new(
        generated.width as f32 / resolution as f32,
        generated.height as f32 / resolution as f32,
    );
    let mut outputs = Vec::with_capacity(inputs.len());
    for (part, mesh) in generated.meshes.iter().enumerate() {
        // uvunwrap lists the unreferenced vertices of a part without triangles; the
        // contract (and xatlas) gives such a part an empty output.
        if inputs[part].indices.is_empty() {
            outputs.push(UnwrapOutput::default());
            continue;
        }
        let raw = UnwrapOutput {
            xref: mesh.vertices.iter().map(|v| v.xref).collect(),
            uvs: mesh
                .vertices
                .iter()
                .map(|v| (Vec2::from(v.uv) * to_page).clamp(Vec2::ZERO, Vec2::ONE))
                .collect(),
            indices: mesh.indices.clone(),
        };
        outputs.push(finish_output(part, &inputs[part], raw)?);
    }
    let stats = stats(&outputs, generated.chart_count as usize, start);
    Ok((outputs, stats))
}

/// Geometry of an atlas as laid out in texels, measured independently of the unwrapper
/// (for tests and the comparison program).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AtlasMeasurement {
    /// Charts found: groups of non-degenerate triangles connected through shared output
    /// vertices, or through vertices at the same UV and 3D position (both unwrappers give
    /// every chart its own vertices).
    pub charts: usize,
    /// Summed UV area of all triangles, as a fraction of the atlas.
    pub covered: f32,
    /// Texels touched by any chart (conservative rasterisation), as a fraction of the atlas.
    pub touched: f32,
    /// The smallest number of empty texels between texels touched by two different charts
    /// (Chebyshev distance minus one: 0 for neighbouring texels, -1 for a texel touched by
    /// two charts). `None` with fewer than two charts.
    pub min_gap: Option<i32>,
}

/// Rasterises the charts of `outputs` (the unwrapped `inputs`, sharing one
/// `resolution`-sized atlas) conservatively, that is every texel a chart triangle
/// overlaps with positive area, and measures coverage and the smallest gap between charts.
/// Parts beyond the shorter of the two slices are ignored.
///
/// The gap is what padding is for: a bake writes every touched texel and then dilates
/// into the gutter, so two charts' touched texels must be `padding` empty texels apart.
pub fn measure_atlas(
    inputs: &[UnwrapInput],
    outputs: &[UnwrapOutput],
    resolution: u32,
) -> AtlasMeasurement {
    let res = resolution.clamp(1, MAX_RESOLUTION) as usize;
    let scale = res as f32;
    let mut covered = 0.0f64;
    // Label triangles by chart: union-find over output vertices, per part, skipping
    // triangles without UV area (degenerate faces sit at an arbitrary collapsed UV and
    // belong to no chart). Vertices at the same UV and the same 3D position are joined
    // too: where the input duplicates vertices (a UV sphere's seam column), a chart that
    // spans the duplicates keeps one output vertex per copy, all at one UV.
    let mut labels: Vec<Vec<Option<u32>>> = Vec::with_capacity(outputs.len());
    let mut charts = 0u32;
    for (out, input) in outputs.iter().zip(inputs) {
        let mut uf = UnionFind::new(out.uvs.len());
        let tris = out.indices.len() / 3;
        let mut live = vec![false; tris];
        for (t, tri) in out.indices.chunks_exact(3).enumerate() {
            let Some([a, b, c]) = tri_uvs(out, tri, scale) else {
                continue;
            };
            let area = 0.5 * (b - a).perp_dot(c - a).abs() as f64;
            covered += area;
            if area > 1e-9 {
                live[t] = true;
                uf.union(tri[0] as usize, tri[1] as usize);
                uf.union(tri[0] as usize, tri[2] as usize);
            }
        }
        let mut at_uv: HashMap<[u32; 5], usize> = HashMap::new();
        for (tri, _) in out.indices.chunks_exact(3).zip(&live).filter(|(_, l)| **l) {
            for &v in tri {
                let uv = out.uvs[v as usize];
                let Some(p) = out
                    .xref
                    .get(v as usize)
                    .and_then(|&x| input.positions.get(x as usize))
                else {
                    continue;
                };
                let key = [uv.x, uv.y, p.x, p.y, p.z].map(f32::to_bits);
                let first = *at_uv.entry(key).or_insert(v as usize);
                uf.union(first, v as usize);
            }
        }
        let mut root_label = HashMap::new();
        let part_labels = out
            .indices
            .chunks_exact(3)
            .enumerate()
            .map(|(t, tri)| {
                live[t].then(|| {
                    *root_label
                        .entry(uf.find(tri[0] as usize))
                        .or_insert_with(|| {
                            charts += 1;
                            charts - 1
                        })
                })
            })
            .collect();
        labels.push(part_labels);
    }

    const EMPTY: u32 = u32::MAX;
    let mut grid = vec![EMPTY; res * res];
    let mut shared_texel = false;
    for (out, part_labels) in outputs.iter().zip(&labels) {
        for (tri, label) in out.indices.chunks_exact(3).zip(part_labels) {
            let (Some(label), Some(corners)) = (*label, tri_uvs(out, tri, scale)) else {
                continue;
            };
            raster_conservative(corners, res, |texel| {
                let cell = &mut grid[texel];
                if *cell == EMPTY {
                    *cell = label;
                } else if *cell != label {
                    shared_texel = true;
                }
            });
        }
    }
    let touched = grid.iter().filter(|&&l| l != EMPTY).count();
    let min_gap = if charts < 2 {
        None
    } else if shared_texel {
        Some(-1)
    } else {
        min_label_distance(&mut grid, res, EMPTY).map(|d| d as i32 - 1)
    };
    AtlasMeasurement {
        charts: charts as usize,
        covered: (covered / (res * res) as f64) as f32,
        touched: touched as f32 / (res * res) as f32,
        min_gap,
    }
}

// ---------------------------------------------------------------------------------------
// Shared input handling

/// Rejects what neither unwrapper can work with, with messages naming the part, so that
/// no malformed input ever reaches the C++ code.
fn validate(inputs: &[UnwrapInput], resolution: u32, padding: u32) -> Result<()> {
    if !(MIN_RESOLUTION..=MAX_RESOLUTION).contains(&resolution) {
        return Err(Error::invalid(
            "atlas.resolution",
            format!("{resolution} is outside {MIN_RESOLUTION}..={MAX_RESOLUTION}"),
        ));
    }
    // A chart needs its own texels plus the gutter; with a quarter of the page as gutter
    // there is still room for something, beyond that the request is surely a mistake.
    if padding > resolution / 4 {
        return Err(Error::invalid(
            "atlas.padding",
            format!(
                "{padding} texels leave no room for charts in a {resolution}x{resolution} atlas"
            ),
        ));
    }
    for (part, input) in inputs.iter().enumerate() {
        let count = input.positions.len();
        if u32::try_from(count).is_err() {
            return Err(Error::atlas(format!(
                "part {part}: {count} vertices are too many"
            )));
        }
        if input.indices.len() % 3 != 0 {
            return Err(Error::atlas(format!(
                "part {part}: index count {} is not a multiple of 3",
                input.indices.len()
            )));
        }
        if !input.normals.is_empty() && input.normals.len() != count {
            return Err(Error::atlas(format!(
                "part {part}: {} normals for {count} vertices",
                input.normals.len()
            )));
        }
        for &index in input.indices {
            let Some(p) = input.positions.get(index as usize) else {
                return Err(Error::atlas(format!(
                    "part {part}: index {index} out of range ({count} vertices)"
                )));
            };
            if !p.is_finite() {
                return Err(Error::atlas(format!(
                    "part {part}: vertex {index} has a non-finite position"
                )));
            }
        }
    }
    Ok(())
}

/// A similarity transform applied to all parts before unwrapping.
///
/// xatlas has absolute epsilons: it ignores faces whose area is at most `FLT_EPSILON`
/// (1.2e-7) and treats parametric areas below 1e-4 specially. In metres, a finely
/// tessellated small object has triangles of that size, which would then lose their
/// texels. Centring the geometry and scaling it so the mean edge is 1 makes those
/// thresholds relative to the tessellation instead. One transform for all parts keeps
/// their relative world areas, so texel density stays uniform across parts; unreferenced
/// vertices do not take part, so stray far-away vertices cannot skew it.
#[derive(Clone, Copy, Debug)]
struct Frame {
    centre: Vec3,
    scale: f32,
}

impl Frame {
    fn new(inputs: &[UnwrapInput]) -> Frame {
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        let (mut length, mut edges) = (0.0f64, 0usize);
        for input in inputs {
            for tri in input.indices.chunks_exact(3) {
                let p = [tri[0], tri[1], tri[2]].map(|i| input.positions[i as usize]);
                for k in 0..3 {
                    lo = lo.min(p[k]);
                    hi = hi.max(p[k]);
                    length += p[k].distance(p[(k + 1) % 3]) as f64;
                }
                edges += 3;
            }
        }
        if edges == 0 {
            return Frame {
                centre: Vec3::ZERO,
                scale: 1.0,
            };
        }
        let mean = (length / edges as f64) as f32;
        Frame {
            centre: (lo + hi) * 0.5,
            scale: if mean.is_normal() { 1.0 / mean } else { 1.0 },
        }
    }

    /// The part's positions in this frame, as the unwrappers take them.
    ///
    /// Unreferenced vertices may hold anything, including NaN or a stray point far away,
    /// and they are passed as the origin instead: a non-finite number must never reach
    /// xatlas, and uvunwrap judges which triangles are too thin for f32 UVs against the
    /// extent of all vertices, so one distant unused vertex made it drop every triangle.
    fn positions(&self, input: &UnwrapInput) -> Vec<[f32; 3]> {
        let mut out = vec![[0.0; 3]; input.positions.len()];
        for &i in input.indices {
            let q = (input.positions[i as usize] - self.centre) * self.scale;
            out[i as usize] = if q.is_finite() {
                q.to_array()
            } else {
                [0.0; 3]
            };
        }
        out
    }
}

/// Checks an unwrapper's raw output against the input and makes every triangle corner
/// refer to a vertex whose `xref` is that corner's own input vertex.
///
/// xatlas welds vertices at equal positions (a UV sphere's seam column, for instance),
/// and its `xref` then names whichever of the welded input vertices it met first. UVs
/// are right either way, but the twin may carry a different normal or colour, so such
/// corners get a vertex of their own with the right `xref`.
fn finish_output(part: usize, input: &UnwrapInput, mut out: UnwrapOutput) -> Result<UnwrapOutput> {
    let bad = |what: &str| {
        Err(Error::atlas(format!(
            "part {part}: unwrapper returned {what}"
        )))
    };
    if out.indices.len() != input.indices.len() {
        return bad(&format!(
            "{} indices for {}",
            out.indices.len(),
            input.indices.len()
        ));
    }
    if out.xref.len() != out.uvs.len() {
        return bad("as many xrefs as uvs");
    }
    let vertex_count = out.uvs.len();
    let input_count = input.positions.len();
    if out.xref.iter().any(|&x| x as usize >= input_count) {
        return bad("a vertex reference out of range");
    }
    let mut split: HashMap<(u32, u32), u32> = HashMap::new();
    for (corner, &wanted) in out.indices.iter_mut().zip(input.indices) {
        let vertex = *corner as usize;
        if vertex >= vertex_count {
            return bad("an index out of range");
        }
        // A welded twin sits at the same position; anything else means the triangle
        // order was not kept.
        let got = out.xref[vertex];
        if got == wanted {
            continue;
        }
        if input.positions[got as usize] != input.positions[wanted as usize] {
            return bad("triangles in a different order");
        }
        *corner = *split.entry((*corner, wanted)).or_insert_with(|| {
            out.xref.push(wanted);
            out.uvs.push(out.uvs[vertex]);
            (out.xref.len() - 1) as u32
        });
    }
    if u32::try_from(out.uvs.len()).is_err() {
        return bad("too many vertices");
    }
    Ok(out)
}

/// The stats of a finished unwrap; utilisation is measured on the final UVs so that both
/// unwrappers report the same quantity.
fn stats(outputs: &[UnwrapOutput], charts: usize, start: Instant) -> UnwrapStats {
    let area: f64 = outputs
        .iter()
        .flat_map(|out| {
            out.indices.chunks_exact(3).map(|tri| {
                let [a, b, c] = [tri[0], tri[1], tri[2]].map(|i| out.uvs[i as usize]);
                0.5 * (b - a).perp_dot(c - a).abs() as f64
            })
        })
        .sum();
    UnwrapStats {
        charts,
        seconds: start.elapsed().as_secs_f64(),
        utilization: area as f32,
    }
}

// ---------------------------------------------------------------------------------------
// xatlas plumbing

/// Owns an `xatlas::Atlas` and destroys it when dropped, which also covers every early
/// return on an error path.
struct XatlasHandle(*mut xatlas_ffi::Atlas);

impl XatlasHandle {
    fn new() -> Result<XatlasHandle> {
        // SAFETY: Create has no preconditions.
        let atlas = unsafe { xatlas_ffi::Create() };
        if atlas.is_null() {
            return Err(Error::atlas("xatlas could not allocate an atlas"));
        }
        Ok(XatlasHandle(atlas))
    }
}

impl Drop for XatlasHandle {
    fn drop(&mut self) {
        // SAFETY: the pointer came from Create and is destroyed exactly once; Destroy frees
        // the output meshes and the utilisation array with it.
        unsafe { xatlas_ffi::Destroy(self.0) }
    }
}

/// xatlas prints warnings (for example about charts it could not parameterise well) to
/// stdout with `printf`, which would corrupt the CLI's output. Its output hook is a
/// process-wide variable, set once here to "no printer"; a Rust function cannot stand in
/// because the hook is C-variadic.
fn silence_xatlas() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: a null print function is documented to disable printing, and the Once keeps
    // two threads from writing the hook at the same time.
    ONCE.call_once(|| unsafe { xatlas_ffi::SetPrint(None, false) });
}

/// Packs the computed charts into a single `resolution`-sized page at close to the highest
/// texel density that fits, and returns the atlas description.
///
/// xatlas has two packing modes. With a fixed `resolution` it fills pages of exactly that
/// size and silently opens more pages when its density guess (75% utilisation, ignoring
/// padding) is too high, which it usually is. Without one it packs a single atlas that
/// grows as needed, and that mode was also two to three times faster per packing in our
/// measurements (in fixed-page mode, a chart that does not fit a full page first spends
/// all its placement attempts there). So the growing mode is used, and the texel density is searched until the grown atlas just
/// fits the page: the atlas extent is proportional to the density, so each round aims
/// the density at the page edge, and once a fitting and an overflowing density are known
/// the interval is narrowed until they are within [`DENSITY_TOLERANCE`]. PackCharts
/// restores the parameterisation before packing and seeds its random placement the same
/// way on every call, so packing again at the best fitting density reproduces it.
///
/// The texel coordinates of the grown atlas start at its top-left corner, so dividing them
/// by `resolution` (not by the grown size) places the charts on the page unchanged.
fn pack_one_page(atlas: &XatlasHandle, resolution: u32, padding: u32) -> Result<xatlas_ffi::Atlas> {
    let base = xatlas_ffi::PackOptions {
        // Padding is only honoured in conservative mode.
        conservative: true,
        padding,
        // A chart's padded bitmap is its size + 1 + padding texels wide and must fit the
        // page; larger charts are scaled down instead.
        maxChartSize: resolution - padding - 1,
        ..Default::default()
    };
    let pack = |density: f32| {
        let options = xatlas_ffi::PackOptions {
            texelsPerUnit: density,
            ..base
        };
        // SAFETY: the atlas is live and its charts are parameterised. The copy of the
        // description is only used while `atlas` lives.
        unsafe {
            xatlas_ffi::PackCharts(atlas.0, options, None, std::ptr::null_mut());
            *atlas.0
        }
    };
    let fits = |packed: &xatlas_ffi::Atlas| {
        packed.atlasCount <= 1 && packed.width <= resolution && packed.height <= resolution
    };

    let page = resolution as f32;
    let (mut best_fit, mut least_overflow) = (None::<f32>, None::<f32>);
    // 0 asks xatlas for its own estimate on the first round.
    let mut density = 0.0f32;
    let mut current = None;
    for _ in 0..MAX_PACK_ROUNDS {
        let packed = pack(density);
        if packed.chartCount == 0 {
            return Ok(packed);
        }
        let used = packed.texelsPerUnit;
        let extent = packed.width.max(packed.height).max(1) as f32;
        if fits(&packed) {
            best_fit = Some(best_fit.map_or(used, |f| f.max(used)));
            current = (best_fit == Some(used)).then_some(packed);
        } else {
            least_overflow = Some(least_overflow.map_or(used, |o| o.min(used)));
            current = None;
        }
        let aim = used * page / extent;
        let next = match (best_fit, least_overflow) {
            (Some(lo), Some(hi)) if hi <= lo * DENSITY_TOLERANCE => break,
            (Some(_), None) if extent * DENSITY_TOLERANCE >= page => break,
            (Some(lo), Some(hi)) if aim > lo && aim < hi => aim,
            (Some(lo), Some(hi)) => (lo * hi).sqrt(),
            (Some(lo), None) => aim.max(lo * DENSITY_TOLERANCE),
            (None, Some(hi)) => (aim * 0.99).min(hi / DENSITY_TOLERANCE),
            (None, None) => break,
        };
        if !(next.is_finite() && next > 0.0) {
            break;
        }
        density = next;
    }
    match (current, best_fit) {
        // The last packing is the best one that fits.
        (Some(packed), _) => Ok(packed),
        (None, Some(best)) => {
            let packed = pack(best);
            if fits(&packed) {
                Ok(packed)
            } else {
                Err(Error::atlas(format!(
                    "xatlas packed {}x{} texels when repeating a packing that fit {resolution}x{resolution}",
                    packed.width, packed.height
                )))
            }
        }
        (None, None) => Err(Error::atlas(format!(
            "xatlas could not fit the charts into one {resolution}x{resolution} atlas with \
             {padding} texels of padding; raise atlas.resolution or lower atlas.padding"
        ))),
    }
}

fn add_mesh_error_text(status: u32) -> String {
    match status {
        xatlas_ffi::ADD_MESH_INDEX_OUT_OF_RANGE | xatlas_ffi::ADD_MESH_INVALID_INDEX_COUNT => {
            // SAFETY: StringForEnum returns a static NUL-terminated string for every value.
            let text =
                unsafe { std::ffi::CStr::from_ptr(xatlas_ffi::StringForAddMeshError(status)) };
            text.to_string_lossy().into_owned()
        }
        other => format!("error code {other}"),
    }
}

/// A slice over an xatlas array, tolerating the null pointer xatlas uses for empty arrays.
///
/// # Safety
/// Unless null or `len` is 0, `ptr` must point to `len` initialised elements that stay
/// valid and unaliased by writes for the returned lifetime.
unsafe fn slice_or_empty<'a, T>(ptr: *const T, len: u32) -> &'a [T] {
    if ptr.is_null() || len == 0 {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts(ptr, len as usize) }
    }
}

// ---------------------------------------------------------------------------------------
// Measurement helpers

/// The texel-space corners of a triangle, or `None` when an index is out of range.
fn tri_uvs(out: &UnwrapOutput, tri: &[u32], scale: f32) -> Option<[Vec2; 3]> {
    let uv = |i: u32| out.uvs.get(i as usize).map(|&uv| uv * scale);
    Some([uv(tri[0])?, uv(tri[1])?, uv(tri[2])?])
}

/// Calls `hit` for every texel of a `res` x `res` grid that the triangle overlaps with
/// positive area. Texel `(x, y)` is the square `[x, x+1] x [y, y+1]`; the test is the
/// separating-axis test of that square against the triangle's three edges. The square is
/// shrunk by a tiny margin so that a chart whose edge runs exactly along a texel border
/// does not claim the texel beyond it.
fn raster_conservative(tri: [Vec2; 3], res: usize, mut hit: impl FnMut(usize)) {
    let [a, b, c] = tri;
    let twice_area = (b - a).perp_dot(c - a);
    if twice_area.abs() < 1e-12 {
        return;
    }
    let sign = twice_area.signum();
    const MARGIN: f32 = 1e-3;
    let half = 0.5 - MARGIN;
    let lo = a.min(b).min(c).max(Vec2::ZERO);
    let hi = a.max(b).max(c).min(Vec2::splat(res as f32));
    let x0 = (lo.x + MARGIN).floor().max(0.0) as usize;
    let y0 = (lo.y + MARGIN).floor().max(0.0) as usize;
    let x1 = ((hi.x - MARGIN).ceil() as usize).min(res);
    let y1 = ((hi.y - MARGIN).ceil() as usize).min(res);
    // For each edge p -> q, `sign * (q - p).perp_dot(x - p) >= 0` inside the triangle.
    let edges = [(a, b), (b, c), (c, a)];
    for y in y0..y1 {
        for x in x0..x1 {
            let centre = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let outside = edges.iter().any(|&(p, q)| {
                let e = q - p;
                let gradient = Vec2::new(-e.y, e.x) * sign;
                let at_centre = sign * e.perp_dot(centre - p);
                at_centre + (gradient.x.abs() + gradient.y.abs()) * half <= 0.0
            });
            if !outside {
                hit(y * res + x);
            }
        }
    }
}

/// The smallest Chebyshev distance between two cells of different labels, by one
/// multi-source breadth-first search over the 8-connected grid that spreads every label
/// outwards at once.
///
/// This is exact: on the straight 8-connected path between the two closest cells of
/// different labels the spread label must change between some neighbours `p`, `q`, and
/// `dist(p) + dist(q) + 1` is at most the path length, while it is never less than the
/// distance between the two cells `p` and `q` got their labels from.
fn min_label_distance(grid: &mut [u32], res: usize, empty: u32) -> Option<u32> {
    let mut dist = vec![u32::MAX; grid.len()];
    let mut queue = VecDeque::new();
    for (i, &label) in grid.iter().enumerate() {
        if label != empty {
            dist[i] = 0;
            queue.push_back(i);
        }
    }
    while let Some(i) = queue.pop_front() {
        let (x, y) = ((i % res) as isize, (i / res) as isize);
        for (dx, dy) in NEIGHBOURS_8 {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= res as isize || ny >= res as isize {
                continue;
            }
            let n = ny as usize * res + nx as usize;
            if dist[n] == u32::MAX {
                dist[n] = dist[i] + 1;
                grid[n] = grid[i];
                queue.push_back(n);
            }
        }
    }
    let mut best: Option<u32> = None;
    for y in 0..res {
        for x in 0..res {
            let i = y * res + x;
            // Half of the neighbourhood is enough: every pair is seen from one side.
            for (dx, dy) in [(1isize, 0isize), (-1, 1), (0, 1), (1, 1)] {
                let (nx, ny) = (x as isize + dx, y as isize + dy);
                if nx < 0 || nx >= res as isize || ny >= res as isize {
                    continue;
                }
                let n = ny as usize * res + nx as usize;
                if grid[i] != grid[n] && grid[i] != empty && grid[n] != empty {
                    let d = dist[i] + dist[n] + 1;
                    best = Some(best.map_or(d, |b| b.min(d)));
                }
            }
        }
    }
    best
}

const NEIGHBOURS_8: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Disjoint sets over vertex indices, for grouping triangles into charts.
struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> UnionFind {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{PI, TAU};

    /// A part's owned data, for building inputs in tests.
    struct Part {
        positions: Vec<Vec3>,
        normals: Vec<Vec3>,
        indices: Vec<u32>,
    }

    impl Part {
        fn input(&self) -> UnwrapInput<'_> {
            UnwrapInput {
                positions: &self.positions,
                normals: &self.normals,
                indices: &self.indices,
            }
        }
    }

    /// A UV sphere as exporters write it: a duplicated seam column (same positions and
    /// normals, so it unwraps as one closed surface) and one vertex per pole.
    fn uv_sphere(radius: f32, rings: u32, segments: u32) -> Part {
        let mut positions = vec![Vec3::Y * radius];
        for r in 1..rings {
            let theta = PI * r as f32 / rings as f32;
            for s in 0..=segments {
                let phi = TAU * s as f32 / segments as f32;
                let phi = if s == segments { 0.0 } else { phi };
                positions.push(
                    Vec3::new(
                        theta.sin() * phi.cos(),
                        theta.cos(),
                        theta.sin() * phi.sin(),
                    ) * radius,
                );
            }
        }
        positions.push(-Vec3::Y * radius);
        let row = |r: u32, s: u32| 1 + (r - 1) * (segments + 1) + s;
        let south = positions.len() as u32 - 1;
        let mut indices = Vec::new();
        for s in 0..segments {
            indices.extend([0, row(1, s + 1), row(1, s)]);
            for r in 1..rings - 1 {
                let (a, b, c, d) = (row(r, s), row(r, s + 1), row(r + 1, s), row(r + 1, s + 1));
                indices.extend([a, b, d, a, d, c]);
            }
            indices.extend([row(rings - 1, s), row(rings - 1, s + 1), south]);
        }
        let normals = positions.iter().map(|p| p.normalize()).collect();
        Part {
            positions,
            normals,
            indices,
        }
    }

    /// A closed torus around the y axis, without duplicated vertices.
    fn torus(major: f32, minor: f32, around: u32, tube: u32) -> Part {
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        for i in 0..around {
            let u = TAU * i as f32 / around as f32;
            let centre = Vec3::new(u.cos(), 0.0, u.sin()) * major;
            for j in 0..tube {
                let v = TAU * j as f32 / tube as f32;
                let n = Vec3::new(u.cos() * v.cos(), v.sin(), u.sin() * v.cos());
                positions.push(centre + n * minor);
                normals.push(n);
            }
        }
        let at = |i: u32, j: u32| (i % around) * tube + (j % tube);
        let mut indices = Vec::new();
        for i in 0..around {
            for j in 0..tube {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
                indices.extend([a, c, d, a, d, b]);
            }
        }
        Part {
            positions,
            normals,
            indices,
        }
    }

    type Unwrapper = fn(&[UnwrapInput], u32, u32) -> Result<(Vec<UnwrapOutput>, UnwrapStats)>;
    const BOTH: [(&str, Unwrapper); 2] = [("xatlas", xatlas_unwrap), ("uvunwrap", uvunwrap_unwrap)];

    /// The structural contract: every uv in [0, 1], indices and xrefs in range, and each
    /// output corner refers back to exactly the input corner's vertex.
    fn check_contract(name: &str, inputs: &[UnwrapInput], outputs: &[UnwrapOutput]) {
        assert_eq!(outputs.len(), inputs.len(), "{name}");
        for (part, (input, out)) in inputs.iter().zip(outputs).enumerate() {
            assert_eq!(out.indices.len(), input.indices.len(), "{name} part {part}");
            assert_eq!(out.xref.len(), out.uvs.len(), "{name} part {part}");
            for uv in &out.uvs {
                assert!(
                    (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y),
                    "{name} part {part}: uv {uv} outside [0, 1]"
                );
            }
            for (k, (&o, &i)) in out.indices.iter().zip(input.indices).enumerate() {
                assert!(
                    (o as usize) < out.uvs.len(),
                    "{name} part {part} corner {k}"
                );
                let x = out.xref[o as usize];
                assert!((x as usize) < input.positions.len(), "{name} part {part}");
                assert_eq!(
                    input.positions[x as usize], input.positions[i as usize],
                    "{name} part {part}: corner {k} moved"
                );
                assert_eq!(x, i, "{name} part {part}: corner {k} has another xref");
            }
        }
    }

    #[test]
    fn sphere_and_torus_meet_the_contract() {
        let sphere = uv_sphere(1.0, 16, 32);
        let ring = torus(1.0, 0.3, 32, 12);
        for (name, unwrap) in BOTH {
            for parts in [
                vec![sphere.input()],
                vec![ring.input()],
                vec![sphere.input(), ring.input()],
            ] {
                let (outputs, stats) = unwrap(&parts, 512, 4).unwrap();
                check_contract(name, &parts, &outputs);
                let m = measure_atlas(&parts, &outputs, 512);
                eprintln!("{name}: {stats:?} {m:?}");
                assert!(stats.charts >= 1, "{name}");
                // Both produce per-chart vertices, so the measured charts are theirs.
                assert!(m.charts >= stats.charts.min(1), "{name}");
                assert!((m.covered - stats.utilization).abs() < 1e-4, "{name}");
                if name == "xatlas" {
                    assert!(
                        stats.utilization > 0.3,
                        "xatlas utilisation {}",
                        stats.utilization
                    );
                }
                if let Some(gap) = m.min_gap {
                    assert!(gap >= 4, "{name}: charts only {gap} texels apart");
                }
            }
        }
    }

    /// Padding is verified by rasterising the charts, across several paddings and two
    /// parts sharing the atlas.
    #[test]
    fn xatlas_respects_padding() {
        let sphere = uv_sphere(1.0, 12, 24);
        let ring = torus(0.8, 0.25, 24, 10);
        let parts = [sphere.input(), ring.input()];
        for padding in [0, 1, 2, 4, 8] {
            let (outputs, stats) = xatlas_unwrap(&parts, 256, padding).unwrap();
            let m = measure_atlas(&parts, &outputs, 256);
            eprintln!("padding {padding}: {stats:?} {m:?}");
            assert!(m.charts >= 2);
            let gap = m.min_gap.unwrap();
            assert!(gap >= padding as i32, "padding {padding}: gap {gap}");
        }
    }

    #[test]
    fn uvunwrap_padding_as_measured() {
        let sphere = uv_sphere(1.0, 12, 24);
        let ring = torus(0.8, 0.25, 24, 10);
        let parts = [sphere.input(), ring.input()];
        for padding in [1, 2, 4, 8] {
            let (outputs, _) = uvunwrap_unwrap(&parts, 256, padding).unwrap();
            let gap = measure_atlas(&parts, &outputs, 256).min_gap.unwrap();
            eprintln!("uvunwrap padding {padding}: gap {gap}");
            assert!(gap >= padding as i32, "padding {padding}: gap {gap}");
        }
    }

    /// The measurement itself, on hand-placed charts with known gaps.
    #[test]
    fn measure_atlas_finds_the_gap() {
        // Eight distinct points as the input behind the hand-made UVs.
        let squares = Part {
            positions: (0..8).map(|i| Vec3::X * i as f32).collect(),
            normals: vec![],
            indices: vec![],
        };
        // Two axis-aligned squares on a 64-texel atlas, each a two-triangle chart with its
        // own vertices. Square A covers texels 2..=9 (x in [2, 10]); square B starts at
        // x = 10 + d, so between them lie d whole empty texel columns.
        let square = |x0: f32, y0: f32, size: f32, first: u32| {
            let corners = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
                .map(|(u, v)| Vec2::new(x0 + u * size, y0 + v * size) / 64.0);
            let indices = [0, 1, 2, 0, 2, 3].map(|i| i + first);
            (corners, indices)
        };
        for d in [0u32, 1, 3, 7] {
            let (a, ia) = square(2.0, 2.0, 8.0, 0);
            let (b, ib) = square(10.0 + d as f32, 20.0, 8.0, 4);
            let out = UnwrapOutput {
                xref: (0..8).collect(),
                uvs: a.into_iter().chain(b).collect(),
                indices: ia.into_iter().chain(ib).collect(),
            };
            // B is 10 texel rows lower, so the Chebyshev gap is the larger of the two.
            let m = measure_atlas(&[squares.input()], std::slice::from_ref(&out), 64);
            assert_eq!(m.charts, 2);
            assert_eq!(m.min_gap, Some((d as i32).max(10)), "d = {d}");
            // Now side by side in the same rows.
            let (b, ib) = square(10.0 + d as f32, 2.0, 8.0, 4);
            let out = UnwrapOutput {
                uvs: a.into_iter().chain(b).collect(),
                indices: ia.into_iter().chain(ib).collect(),
                ..out
            };
            let m = measure_atlas(&[squares.input()], std::slice::from_ref(&out), 64);
            assert_eq!(m.min_gap, Some(d as i32), "d = {d}");
            assert!((m.covered - 128.0 / 4096.0).abs() < 1e-6);
            assert!((m.touched - 128.0 / 4096.0).abs() < 1e-6);
        }
        // A diagonal neighbour counts as touching (gap 0), a texel claimed by two charts
        // as -1, and a sliver of a texel claims the whole texel.
        let (a, ia) = square(1.0, 1.0, 2.0, 0);
        for (x0, gap) in [(3.0, 0), (4.0, 1), (2.9, -1), (3.05, 0)] {
            let (b, ib) = square(x0, x0, 2.0, 4);
            let out = UnwrapOutput {
                xref: (0..8).collect(),
                uvs: a.into_iter().chain(b).collect(),
                indices: ia.into_iter().chain(ib).collect(),
            };
            let m = measure_atlas(&[squares.input()], std::slice::from_ref(&out), 64);
            assert_eq!(m.min_gap, Some(gap), "x0 = {x0}");
        }
    }

    #[test]
    fn degenerate_triangles_and_unreferenced_vertices() {
        let mut part = torus(1.0, 0.3, 16, 8);
        let n = part.positions.len() as u32;
        // An unreferenced vertex far away, and one holding NaN.
        part.positions.push(Vec3::splat(1e6));
        part.positions.push(Vec3::NAN);
        part.normals.extend([Vec3::Y, Vec3::NAN]);
        // A triangle with a repeated index, a collinear one, one with three distinct
        // vertices at one position, and a repeated copy of a real triangle.
        let p0 = part.positions[0];
        part.positions
            .extend([p0, p0, p0 + Vec3::X * 0.1, p0 + Vec3::X * 0.2]);
        part.normals.extend([Vec3::Y; 4]);
        part.indices.extend([0, 0, 1]);
        part.indices.extend([n + 2, n + 4, n + 5]);
        part.indices.extend([0, n + 2, n + 3]);
        let first: Vec<u32> = part.indices[..3].to_vec();
        part.indices.extend(first);
        // A part that is nothing but degenerate triangles, and an empty part.
        let flat = Part {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
            normals: vec![],
            indices: vec![0, 1, 2, 1, 1, 1],
        };
        let empty = Part {
            positions: vec![Vec3::ONE],
            normals: vec![],
            indices: vec![],
        };
        let parts = [part.input(), flat.input(), empty.input()];
        for (name, unwrap) in BOTH {
            let (outputs, stats) = unwrap(&parts, 256, 2).unwrap();
            check_contract(name, &parts, &outputs);
            assert!(stats.charts >= 1, "{name}");
            assert!(outputs[2].uvs.is_empty(), "{name}");
            let m = measure_atlas(&parts, &outputs, 256);
            assert!(m.min_gap.is_none_or(|g| g >= 2), "{name}: {m:?}");
        }
        // Only degenerate triangles: no charts at all, still a complete output.
        for (name, unwrap) in BOTH {
            let (outputs, stats) = unwrap(&[flat.input()], 256, 2).unwrap();
            check_contract(name, &[flat.input()], &outputs);
            assert_eq!(stats.charts, 0, "{name}");
        }
        for (name, unwrap) in BOTH {
            let (outputs, stats) = unwrap(&[], 256, 2).unwrap();
            assert!(outputs.is_empty() && stats.charts == 0, "{name}");
        }
    }

    #[test]
    fn errors_name_the_part() {
        let good = torus(1.0, 0.3, 8, 6);
        let bad_index = Part {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            normals: vec![],
            indices: vec![0, 1, 3],
        };
        let bad_count = Part {
            indices: vec![0, 1],
            ..Part {
                positions: bad_index.positions.clone(),
                normals: vec![],
                indices: vec![],
            }
        };
        let nan = Part {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::NAN],
            normals: vec![],
            indices: vec![0, 1, 2],
        };
        for (name, unwrap) in BOTH {
            for (bad, needle) in [
                (&bad_index, "part 1: index 3 out of range"),
                (&bad_count, "part 1: index count 2"),
                (&nan, "part 1: vertex 2 has a non-finite position"),
            ] {
                let err = unwrap(&[good.input(), bad.input()], 256, 2).unwrap_err();
                assert!(err.to_string().contains(needle), "{name}: {err}");
            }
            let err = unwrap(&[good.input()], 8, 2).unwrap_err();
            assert!(
                err.to_string().contains("atlas.resolution"),
                "{name}: {err}"
            );
            let err = unwrap(&[good.input()], 64, 17).unwrap_err();
            assert!(err.to_string().contains("atlas.padding"), "{name}: {err}");
        }
    }

    /// xatlas's own validation, reached directly through the FFI, maps to a message.
    #[test]
    fn add_mesh_errors_have_text() {
        assert_eq!(add_mesh_error_text(1), "Index out of range");
        assert_eq!(add_mesh_error_text(2), "Invalid index count");
        assert_eq!(add_mesh_error_text(7), "error code 7");
    }

    /// Tiny geometry (a 2 mm sphere) keeps its charts thanks to the normalising frame.
    #[test]
    fn millimetre_scale_geometry_unwraps() {
        let mut sphere = uv_sphere(0.001, 24, 48);
        for p in &mut sphere.positions {
            *p += Vec3::splat(0.5);
        }
        let parts = [sphere.input()];
        let (outputs, stats) = xatlas_unwrap(&parts, 256, 2).unwrap();
        check_contract("xatlas", &parts, &outputs);
        assert!(stats.utilization > 0.3, "{stats:?}");
    }
}
