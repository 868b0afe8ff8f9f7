//! Raw declarations of the xatlas C++ API, for the copy vendored in `xatlas-rs` 0.1.3.
//!
//! `xatlas-rs` compiles `vendor/xatlas.cpp` into a static library (`libxatlas.a`) on every
//! platform, but its pre-generated `bindings.rs` was produced on Windows and names the
//! functions by their MSVC-mangled symbols (`?Create@xatlas@@YAPEAUAtlas@1@XZ`). Those do
//! not exist in a library built by g++ or clang on Linux, so any call through the crate's
//! own wrapper fails to link. This module declares the same functions under their Itanium
//! C++ ABI names instead (the names `nm` lists for the built archive), and mirrors the
//! header's structs with `#[repr(C)]` types.
//!
//! Everything here follows `vendor/xatlas.h` of that crate version exactly: field order,
//! field types and the in-class default initialisers of `MeshDecl`, `ChartOptions` and
//! `PackOptions` (reproduced by the `Default` impls, since C++ default member initialisers
//! are not visible through an ABI). The layouts were checked against the header with a
//! small g++ program (sizes and offsets, see `docs/uv-unwrapping.md`), and the unit test
//! at the bottom asserts the same numbers on the Rust side, so a layout slip fails the
//! tests instead of corrupting memory.
//!
//! The Itanium mangled names depend only on the C++ signatures, and GCC and Clang use them
//! on every target except MSVC. For `target_env = "msvc"` the declarations fall back to the
//! MSVC names of `xatlas-rs`' own bindings (x86-64 manglings); that branch is untested,
//! only the Linux names were checked against `nm` output of the built archive.
//!
//! C++ unscoped enums (`IndexFormat::Enum`, `AddMeshError::Enum`, ...) are 4-byte integers
//! in this ABI. They are declared as plain `u32` rather than Rust enums because a value
//! the Rust enum does not list would be undefined behaviour, while an unexpected integer
//! is merely an error to report.

#![allow(non_snake_case, dead_code)]

use std::ffi::{c_char, c_int, c_void};

// The `xatlas-rs` crate is not called at all, but it must be linked: its build script
// compiles the vendored C++ and bundles `libxatlas.a` (plus the `stdc++` link request)
// into its rlib. Rust only links dependencies a crate actually names, so name it here.
extern crate xatlas_rs as _;

/// `xatlas::Chart`: a group of connected faces, belonging to a single atlas.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Chart {
    /// Sub-atlas index.
    pub atlasIndex: u32,
    /// Output-mesh vertex indices of the chart's triangles, `indexCount` long.
    pub indexArray: *mut u32,
    pub indexCount: u32,
}

/// `xatlas::Vertex`: an output vertex.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Vertex {
    /// Sub-atlas index, or -1 if the vertex does not exist in any atlas (ignored faces).
    pub atlasIndex: i32,
    /// Texel coordinates: not normalised, in the range of the atlas width and height.
    pub uv: [f32; 2],
    /// Index of the input vertex this output vertex originated from.
    pub xref: u32,
}

/// `xatlas::Mesh`: an output mesh, one per `AddMesh` call.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Mesh {
    pub chartArray: *mut Chart,
    pub chartCount: u32,
    pub indexArray: *mut u32,
    pub indexCount: u32,
    pub vertexArray: *mut Vertex,
    pub vertexCount: u32,
}

/// `xatlas::Atlas`: empty on creation, populated by `PackCharts`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Atlas {
    /// Atlas width in texels.
    pub width: u32,
    /// Atlas height in texels.
    pub height: u32,
    /// Number of sub-atlases; 0 unless `PackOptions::resolution` is non-zero.
    pub atlasCount: u32,
    /// Total number of charts in all meshes.
    pub chartCount: u32,
    /// Number of output meshes: the number of `AddMesh` calls.
    pub meshCount: u32,
    /// The output meshes, `meshCount` long.
    pub meshes: *mut Mesh,
    /// Texel utilisation per sub-atlas, `atlasCount` long.
    pub utilization: *mut f32,
    /// `PackOptions::texelsPerUnit` if it was > 0, otherwise the value xatlas estimated.
    pub texelsPerUnit: f32,
}

/// `xatlas::IndexFormat::Enum`.
pub const INDEX_FORMAT_UINT16: u32 = 0;
/// `xatlas::IndexFormat::Enum`.
pub const INDEX_FORMAT_UINT32: u32 = 1;

/// `xatlas::AddMeshError::Enum`: no error.
pub const ADD_MESH_SUCCESS: u32 = 0;
/// `xatlas::AddMeshError::Enum`: an index is >= `MeshDecl::vertexCount`.
pub const ADD_MESH_INDEX_OUT_OF_RANGE: u32 = 1;
/// `xatlas::AddMeshError::Enum`: the index count is not divisible by 3.
pub const ADD_MESH_INVALID_INDEX_COUNT: u32 = 2;

/// `xatlas::MeshDecl`: an input mesh. xatlas copies the data, so the buffers only need
/// to live until `AddMesh` returns.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct MeshDecl {
    pub vertexCount: u32,
    pub vertexPositionData: *const c_void,
    pub vertexPositionStride: u32,
    /// Optional (null).
    pub vertexNormalData: *const c_void,
    pub vertexNormalStride: u32,
    /// Optional (null): input UVs, a hint for the chart generator.
    pub vertexUvData: *const c_void,
    pub vertexUvStride: u32,
    /// 0 means "no index buffer": the vertices are read as a triangle soup.
    pub indexCount: u32,
    pub indexData: *const c_void,
    /// Added to every index.
    pub indexOffset: i32,
    /// One of the `INDEX_FORMAT_*` constants.
    pub indexFormat: u32,
    /// Optional (null), one flag per triangle: faces not to atlas.
    pub faceIgnoreData: *const bool,
}

impl Default for MeshDecl {
    /// The header's default member initialisers.
    fn default() -> Self {
        MeshDecl {
            vertexCount: 0,
            vertexPositionData: std::ptr::null(),
            vertexPositionStride: 0,
            vertexNormalData: std::ptr::null(),
            vertexNormalStride: 0,
            vertexUvData: std::ptr::null(),
            vertexUvStride: 0,
            indexCount: 0,
            indexData: std::ptr::null(),
            indexOffset: 0,
            indexFormat: INDEX_FORMAT_UINT16,
            faceIgnoreData: std::ptr::null(),
        }
    }
}

/// `xatlas::ChartOptions`, passed by value (it is trivially copyable, so the Itanium ABI
/// passes it like the equivalent C struct).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChartOptions {
    /// Don't grow charts larger than this; 0 means no limit.
    pub maxChartArea: f32,
    /// Don't grow charts with a longer boundary than this; 0 means no limit.
    pub maxBoundaryLength: f32,
    /// Weight of the angle between a face and the average chart normal.
    pub proxyFitMetricWeight: f32,
    pub roundnessMetricWeight: f32,
    pub straightnessMetricWeight: f32,
    /// Above 1000, normal seams are fully respected.
    pub normalSeamMetricWeight: f32,
    pub textureSeamMetricWeight: f32,
    /// A chart stops growing when the weighted metrics exceed this.
    pub maxThreshold: f32,
    /// Faces added per growth step.
    pub growFaceCount: u32,
    /// Iterations of the chart growing and seeding phases.
    pub maxIterations: u32,
}

impl Default for ChartOptions {
    /// The header's default member initialisers.
    fn default() -> Self {
        ChartOptions {
            maxChartArea: 0.0,
            maxBoundaryLength: 0.0,
            proxyFitMetricWeight: 2.0,
            roundnessMetricWeight: 0.01,
            straightnessMetricWeight: 6.0,
            normalSeamMetricWeight: 4.0,
            textureSeamMetricWeight: 0.5,
            maxThreshold: 2.0,
            growFaceCount: 32,
            maxIterations: 1,
        }
    }
}

/// `xatlas::PackOptions`, passed by value like [`ChartOptions`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackOptions {
    /// Random placement attempts per chart; 0 is brute force.
    pub attempts: c_int,
    /// Texels per world unit; 0 estimates a value that roughly fills `resolution`.
    pub texelsPerUnit: f32,
    /// 0: one atlas whose size follows `texelsPerUnit`. Otherwise: one or more atlases
    /// of exactly this size.
    pub resolution: u32,
    /// Charts larger than this (in texels) are scaled down.
    pub maxChartSize: u32,
    /// Align charts to 4x4 blocks.
    pub blockAlign: bool,
    /// Pack with `padding`; `padding` is ignored unless this is true.
    pub conservative: bool,
    /// Gutter texels between charts (needs `conservative`).
    pub padding: u32,
}

impl Default for PackOptions {
    /// The header's default member initialisers.
    fn default() -> Self {
        PackOptions {
            attempts: 4096,
            texelsPerUnit: 0.0,
            resolution: 0,
            maxChartSize: 1024,
            blockAlign: false,
            conservative: false,
            padding: 0,
        }
    }
}

/// `xatlas::ProgressFunc`: `void (*)(ProgressCategory::Enum, int, void *)`.
pub type ProgressFunc =
    Option<unsafe extern "C" fn(category: u32, progress: c_int, user: *mut c_void)>;

/// `xatlas::ParameterizeFunc`.
pub type ParameterizeFunc = Option<
    unsafe extern "C" fn(
        positions: *const f32,
        texcoords: *mut f32,
        vertex_count: u32,
        indices: *const u32,
        index_count: u32,
        is_planar: bool,
    ),
>;

/// `xatlas::PrintFunc`: `int (*)(const char *, ...)`.
pub type PrintFunc = Option<unsafe extern "C" fn(format: *const c_char, ...) -> c_int>;

unsafe extern "C" {
    /// `Atlas *xatlas::Create()`.
    #[cfg_attr(not(target_env = "msvc"), link_name = "_ZN6xatlas6CreateEv")]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?Create@xatlas@@YAPEAUAtlas@1@XZ"
    )]
    pub fn Create() -> *mut Atlas;

    /// `void xatlas::Destroy(Atlas *)`.
    #[cfg_attr(not(target_env = "msvc"), link_name = "_ZN6xatlas7DestroyEPNS_5AtlasE")]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?Destroy@xatlas@@YAXPEAUAtlas@1@@Z"
    )]
    pub fn Destroy(atlas: *mut Atlas);

    /// `AddMeshError::Enum xatlas::AddMesh(Atlas *, const MeshDecl &)`; the C++ reference
    /// is passed as a pointer in the ABI.
    #[cfg_attr(
        not(target_env = "msvc"),
        link_name = "_ZN6xatlas7AddMeshEPNS_5AtlasERKNS_8MeshDeclE"
    )]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?AddMesh@xatlas@@YA?AW4Enum@AddMeshError@1@PEAUAtlas@1@AEBUMeshDecl@1@@Z"
    )]
    pub fn AddMesh(atlas: *mut Atlas, decl: *const MeshDecl) -> u32;

    /// `void xatlas::ComputeCharts(Atlas *, ChartOptions, ProgressFunc, void *)`.
    #[cfg_attr(
        not(target_env = "msvc"),
        link_name = "_ZN6xatlas13ComputeChartsEPNS_5AtlasENS_12ChartOptionsEPFvNS_16ProgressCategory4EnumEiPvES5_"
    )]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?ComputeCharts@xatlas@@YAXPEAUAtlas@1@UChartOptions@1@P6AXW4Enum@ProgressCategory@1@HPEAX@Z3@Z"
    )]
    pub fn ComputeCharts(
        atlas: *mut Atlas,
        options: ChartOptions,
        progress: ProgressFunc,
        user: *mut c_void,
    );

    /// `void xatlas::ParameterizeCharts(Atlas *, ParameterizeFunc, ProgressFunc, void *)`.
    #[cfg_attr(
        not(target_env = "msvc"),
        link_name = "_ZN6xatlas18ParameterizeChartsEPNS_5AtlasEPFvPKfPfjPKjjbEPFvNS_16ProgressCategory4EnumEiPvESB_"
    )]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?ParameterizeCharts@xatlas@@YAXPEAUAtlas@1@P6AXPEBMPEAMIPEBII_N@ZP6AXW4Enum@ProgressCategory@1@HPEAX@Z7@Z"
    )]
    pub fn ParameterizeCharts(
        atlas: *mut Atlas,
        func: ParameterizeFunc,
        progress: ProgressFunc,
        user: *mut c_void,
    );

    /// `void xatlas::PackCharts(Atlas *, PackOptions, ProgressFunc, void *)`. It restores
    /// the parameterisation before packing, so it may be called again with other options.
    #[cfg_attr(
        not(target_env = "msvc"),
        link_name = "_ZN6xatlas10PackChartsEPNS_5AtlasENS_11PackOptionsEPFvNS_16ProgressCategory4EnumEiPvES5_"
    )]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?PackCharts@xatlas@@YAXPEAUAtlas@1@UPackOptions@1@P6AXW4Enum@ProgressCategory@1@HPEAX@Z3@Z"
    )]
    pub fn PackCharts(
        atlas: *mut Atlas,
        options: PackOptions,
        progress: ProgressFunc,
        user: *mut c_void,
    );

    /// `void xatlas::Generate(Atlas *, ChartOptions, ParameterizeFunc, PackOptions,
    /// ProgressFunc, void *)`: `ComputeCharts`, `ParameterizeCharts` and `PackCharts`.
    #[cfg_attr(
        not(target_env = "msvc"),
        link_name = "_ZN6xatlas8GenerateEPNS_5AtlasENS_12ChartOptionsEPFvPKfPfjPKjjbENS_11PackOptionsEPFvNS_16ProgressCategory4EnumEiPvESD_"
    )]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?Generate@xatlas@@YAXPEAUAtlas@1@UChartOptions@1@P6AXPEBMPEAMIPEBII_N@ZUPackOptions@1@P6AXW4Enum@ProgressCategory@1@HPEAX@Z9@Z"
    )]
    pub fn Generate(
        atlas: *mut Atlas,
        chart_options: ChartOptions,
        param: ParameterizeFunc,
        pack_options: PackOptions,
        progress: ProgressFunc,
        user: *mut c_void,
    );

    /// `void xatlas::SetPrint(PrintFunc, bool verbose)`: a null function silences xatlas.
    #[cfg_attr(not(target_env = "msvc"), link_name = "_ZN6xatlas8SetPrintEPFiPKczEb")]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?SetPrint@xatlas@@YAXP6AHPEBDZZ_N@Z"
    )]
    pub fn SetPrint(print: PrintFunc, verbose: bool);

    /// `const char *xatlas::StringForEnum(AddMeshError::Enum)`: a static string.
    #[cfg_attr(
        not(target_env = "msvc"),
        link_name = "_ZN6xatlas13StringForEnumENS_12AddMeshError4EnumE"
    )]
    #[cfg_attr(
        target_env = "msvc",
        link_name = "\u{1}?StringForEnum@xatlas@@YAPEBDW4Enum@AddMeshError@1@@Z"
    )]
    pub fn StringForAddMeshError(error: u32) -> *const c_char;
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    /// The sizes, alignments and offsets g++ reports for `vendor/xatlas.h` on x86-64 and
    /// aarch64 Linux (the check program is in `docs/uv-unwrapping.md`).
    #[test]
    fn layouts_match_the_header() {
        assert_eq!((size_of::<Chart>(), align_of::<Chart>()), (24, 8));
        assert_eq!(offset_of!(Chart, atlasIndex), 0);
        assert_eq!(offset_of!(Chart, indexArray), 8);
        assert_eq!(offset_of!(Chart, indexCount), 16);

        assert_eq!((size_of::<Vertex>(), align_of::<Vertex>()), (16, 4));
        assert_eq!(offset_of!(Vertex, atlasIndex), 0);
        assert_eq!(offset_of!(Vertex, uv), 4);
        assert_eq!(offset_of!(Vertex, xref), 12);

        assert_eq!((size_of::<Mesh>(), align_of::<Mesh>()), (48, 8));
        assert_eq!(offset_of!(Mesh, chartArray), 0);
        assert_eq!(offset_of!(Mesh, chartCount), 8);
        assert_eq!(offset_of!(Mesh, indexArray), 16);
        assert_eq!(offset_of!(Mesh, indexCount), 24);
        assert_eq!(offset_of!(Mesh, vertexArray), 32);
        assert_eq!(offset_of!(Mesh, vertexCount), 40);

        assert_eq!((size_of::<Atlas>(), align_of::<Atlas>()), (48, 8));
        assert_eq!(offset_of!(Atlas, width), 0);
        assert_eq!(offset_of!(Atlas, height), 4);
        assert_eq!(offset_of!(Atlas, atlasCount), 8);
        assert_eq!(offset_of!(Atlas, chartCount), 12);
        assert_eq!(offset_of!(Atlas, meshCount), 16);
        assert_eq!(offset_of!(Atlas, meshes), 24);
        assert_eq!(offset_of!(Atlas, utilization), 32);
        assert_eq!(offset_of!(Atlas, texelsPerUnit), 40);

        assert_eq!((size_of::<MeshDecl>(), align_of::<MeshDecl>()), (80, 8));
        assert_eq!(offset_of!(MeshDecl, vertexCount), 0);
        assert_eq!(offset_of!(MeshDecl, vertexPositionData), 8);
        assert_eq!(offset_of!(MeshDecl, vertexPositionStride), 16);
        assert_eq!(offset_of!(MeshDecl, vertexNormalData), 24);
        assert_eq!(offset_of!(MeshDecl, vertexNormalStride), 32);
        assert_eq!(offset_of!(MeshDecl, vertexUvData), 40);
        assert_eq!(offset_of!(MeshDecl, vertexUvStride), 48);
        assert_eq!(offset_of!(MeshDecl, indexCount), 52);
        assert_eq!(offset_of!(MeshDecl, indexData), 56);
        assert_eq!(offset_of!(MeshDecl, indexOffset), 64);
        assert_eq!(offset_of!(MeshDecl, indexFormat), 68);
        assert_eq!(offset_of!(MeshDecl, faceIgnoreData), 72);

        assert_eq!(
            (size_of::<ChartOptions>(), align_of::<ChartOptions>()),
            (40, 4)
        );
        assert_eq!(offset_of!(ChartOptions, maxChartArea), 0);
        assert_eq!(offset_of!(ChartOptions, maxBoundaryLength), 4);
        assert_eq!(offset_of!(ChartOptions, proxyFitMetricWeight), 8);
        assert_eq!(offset_of!(ChartOptions, roundnessMetricWeight), 12);
        assert_eq!(offset_of!(ChartOptions, straightnessMetricWeight), 16);
        assert_eq!(offset_of!(ChartOptions, normalSeamMetricWeight), 20);
        assert_eq!(offset_of!(ChartOptions, textureSeamMetricWeight), 24);
        assert_eq!(offset_of!(ChartOptions, maxThreshold), 28);
        assert_eq!(offset_of!(ChartOptions, growFaceCount), 32);
        assert_eq!(offset_of!(ChartOptions, maxIterations), 36);

        assert_eq!(
            (size_of::<PackOptions>(), align_of::<PackOptions>()),
            (24, 4)
        );
        assert_eq!(offset_of!(PackOptions, attempts), 0);
        assert_eq!(offset_of!(PackOptions, texelsPerUnit), 4);
        assert_eq!(offset_of!(PackOptions, resolution), 8);
        assert_eq!(offset_of!(PackOptions, maxChartSize), 12);
        assert_eq!(offset_of!(PackOptions, blockAlign), 16);
        assert_eq!(offset_of!(PackOptions, conservative), 17);
        assert_eq!(offset_of!(PackOptions, padding), 20);
    }

    /// A smoke test of the link names: if one of them were wrong, this test binary would
    /// not link at all, and with a wrong struct layout the strings would be garbage.
    #[test]
    fn links_and_answers() {
        let s = |e| unsafe { std::ffi::CStr::from_ptr(StringForAddMeshError(e)) };
        assert_eq!(s(ADD_MESH_SUCCESS).to_str().unwrap(), "Success");
        assert_eq!(
            s(ADD_MESH_INDEX_OUT_OF_RANGE).to_str().unwrap(),
            "Index out of range"
        );
        assert_eq!(
            s(ADD_MESH_INVALID_INDEX_COUNT).to_str().unwrap(),
            "Invalid index count"
        );
        unsafe {
            let atlas = Create();
            assert!(!atlas.is_null());
            assert_eq!((*atlas).meshCount, 0);
            assert!((*atlas).meshes.is_null());
            Destroy(atlas);
        }
    }

    /// xatlas must be built without its task scheduler (`.cargo/config.toml` says why):
    /// with it, `Create` starts 16 worker threads. Counting threads needs a process with
    /// no other test in it, so the test runs itself again in a child process of its own.
    #[test]
    fn xatlas_starts_no_threads() {
        const CHILD: &str = "PAINTBAKE_XATLAS_THREAD_PROBE";
        let threads = || std::fs::read_dir("/proc/self/task").unwrap().count();
        if std::env::var_os(CHILD).is_some() {
            let before = threads();
            let atlas = unsafe { Create() };
            let during = threads();
            unsafe { Destroy(atlas) };
            assert_eq!(
                during, before,
                "the process had {before} threads before xatlas::Create and {during} after: \
                 xatlas was compiled with XA_MULTITHREADED (is CXXFLAGS set in the \
                 environment?)"
            );
            return;
        }
        let name = concat!(module_path!(), "::xatlas_starts_no_threads");
        let name = name.split_once("::").unwrap().1;
        let child = std::process::Command::new(std::env::current_exe().unwrap())
            .args([name, "--exact", "--test-threads=1", "--nocapture"])
            .env(CHILD, "1")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&child.stdout);
        assert!(
            child.status.success() && stdout.contains("1 passed"),
            "the child process failed:\n{stdout}{}",
            String::from_utf8_lossy(&child.stderr)
        );
    }

    /// `Generate` is not used by `unwrap.rs` (it packs separately), so it is called here
    /// once to prove its link name, on a unit quad.
    #[test]
    fn generate_unwraps_a_quad() {
        let positions: [[f32; 3]; 4] = [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]];
        let indices: [u32; 6] = [0, 1, 2, 0, 2, 3];
        let decl = MeshDecl {
            vertexCount: 4,
            vertexPositionData: positions.as_ptr().cast(),
            vertexPositionStride: 12,
            indexCount: 6,
            indexData: indices.as_ptr().cast(),
            indexFormat: INDEX_FORMAT_UINT32,
            ..Default::default()
        };
        unsafe {
            SetPrint(None, false);
            let atlas = Create();
            assert_eq!(AddMesh(atlas, &decl), ADD_MESH_SUCCESS);
            let pack = PackOptions {
                resolution: 64,
                ..Default::default()
            };
            Generate(
                atlas,
                ChartOptions::default(),
                None,
                pack,
                None,
                std::ptr::null_mut(),
            );
            let a = *atlas;
            assert_eq!((a.meshCount, a.chartCount, a.atlasCount), (1, 1, 1));
            let mesh = *a.meshes;
            assert_eq!(mesh.indexCount, 6);
            let vertices = std::slice::from_raw_parts(mesh.vertexArray, mesh.vertexCount as usize);
            for v in vertices {
                assert_eq!(v.atlasIndex, 0);
                assert!(v.uv.iter().all(|&t| (0.0..=64.0).contains(&t)));
                assert!(v.xref < 4);
            }
            Destroy(atlas);
        }
    }
}
