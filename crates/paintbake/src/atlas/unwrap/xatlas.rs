//! The xatlas unwrapper: our own declarations of the C++ library `xatlas-rs` compiles
//! ([`super::xatlas_ffi`]), an RAII handle, and the one-page packing search.

use std::ffi::{c_int, c_void};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Instant;

use glam::Vec2;

use super::xatlas_ffi;
use super::{
    DENSITY_TOLERANCE, Frame, MAX_PACK_ROUNDS, UnwrapInput, UnwrapOutput, UnwrapStats,
    finish_output, stats, validate,
};
use crate::error::{Error, Result};

/// Where xatlas's progress goes: a message such as "xatlas: packing charts 50%" for each
/// quarter of each of its stages. It is called on the unwrapping thread, since xatlas is
/// built without its worker threads (`.cargo/config.toml`); `Sync` keeps that a detail.
pub type XatlasProgress<'a> = &'a (dyn Fn(&str) + Sync);

/// Unwraps all parts with xatlas into one `resolution` x `resolution` atlas with
/// `padding` gutter texels between charts, reporting its progress to `progress`.
pub fn xatlas_unwrap(
    inputs: &[UnwrapInput],
    resolution: u32,
    padding: u32,
    progress: Option<XatlasProgress>,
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

    let hook = progress.map(ProgressHook::new);
    let (callback, user) = ProgressHook::ffi(hook.as_ref());
    // SAFETY: the atlas is live and holds at least one mesh; null callbacks are allowed,
    // and a given one gets `user`, which points to `hook`, alive until after the calls.
    unsafe {
        xatlas_ffi::ComputeCharts(atlas.0, xatlas_ffi::ChartOptions::default(), callback, user);
        xatlas_ffi::ParameterizeCharts(atlas.0, None, callback, user);
    }
    let packed = pack_one_page(&atlas, resolution, padding, (callback, user))?;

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
fn pack_one_page(
    atlas: &XatlasHandle,
    resolution: u32,
    padding: u32,
    (callback, user): (xatlas_ffi::ProgressFunc, *mut c_void),
) -> Result<xatlas_ffi::Atlas> {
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
        // SAFETY: the atlas is live and its charts are parameterised; `user` is what
        // the caller keeps alive for `callback`. The copy of the description is only used
        // while `atlas` lives.
        unsafe {
            xatlas_ffi::PackCharts(atlas.0, options, callback, user);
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

pub(super) fn add_mesh_error_text(status: u32) -> String {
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

/// A [`XatlasProgress`] as xatlas's C callback sees it, with the last quarter reported so
/// that a log gets a handful of lines per stage rather than one per percent.
struct ProgressHook<'a> {
    report: XatlasProgress<'a>,
    /// `category * 8 + quarter` of the last report, `u32::MAX` before the first.
    last: AtomicU32,
}

impl<'a> ProgressHook<'a> {
    fn new(report: XatlasProgress<'a>) -> Self {
        ProgressHook {
            report,
            last: AtomicU32::new(u32::MAX),
        }
    }

    /// The callback and user pointer to give xatlas: none without a hook.
    fn ffi(hook: Option<&Self>) -> (xatlas_ffi::ProgressFunc, *mut c_void) {
        match hook {
            Some(hook) => (
                Some(progress_callback),
                (hook as *const Self).cast_mut().cast(),
            ),
            None => (None, std::ptr::null_mut()),
        }
    }
}

/// xatlas's progress callback (`ProgressCategory::Enum`, percent, user data).
unsafe extern "C" fn progress_callback(category: u32, percent: c_int, user: *mut c_void) {
    // SAFETY: `user` is the `ProgressHook` that `ProgressHook::ffi` gave xatlas with this
    // function, alive for every call xatlas makes with it; only shared access is needed.
    let hook = unsafe { &*(user as *const ProgressHook) };
    let key = category.saturating_mul(8) + (percent.clamp(0, 100) / 25) as u32;
    if hook.last.swap(key, Ordering::Relaxed) == key {
        return;
    }
    let stage = match category {
        0 => "computing charts",
        1 => "parameterizing charts",
        2 => "packing charts",
        3 => "building output meshes",
        _ => "working",
    };
    // A panic must not unwind into C++; a lost progress message is harmless.
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        (hook.report)(&format!("xatlas: {stage} {}%", percent.clamp(0, 100)))
    }));
}
