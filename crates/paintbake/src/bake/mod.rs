//! The bake: resampling every base-coat painting into the atlases and blending them
//! (paper sections 4 and 4.1.2; SPEC "Semantics").
//!
//! For texel x with surface point p, painting j contributes with weight
//! m_j(x) = visibility × mask × alpha, the mask being the user's image or the automatic
//! 1 - α/α_m (paper section 4.4.2, α the angle between the normal and the ray to the eye).
//! Each painting is evaluated at every shade value d of the union D of all base-coat
//! shade values by its own interpolation (eq. 1-2, [`crate::painting::interpolate`]), and
//! A_d(x) = Σ_j m_j t_j(d) / Σ_j m_j. A texel of a primitive that several nodes place has
//! one surface point per instance; every instance a painting sees adds to the same sums,
//! weighted like any other painting. Texels that no painting covers are counted and filled
//! from covered neighbours; the gutter is then dilated over the whole atlas so bilinear
//! taps and mip levels never read background.
//!
//! The bake is painting-major ([`stream`]): one painting at a time is loaded, prepared
//! (layer tables, first-hit buffer, image readers), resampled into the running sums of
//! every atlas (one per painted material, and one per baked mip level of hand-painted
//! chains) and dropped, so peak memory is the atlas-sized sums and outputs plus a
//! bounded number of paintings, whatever the number of paintings. Per texel the
//! paintings are added in scene order, as a texel-major loop would add them, so the
//! results do not depend on the loop order. The modules: [`options`] (what can be
//! tuned), `prepared` (a painting ready for resampling), `tiles` (one painting over a
//! run of texels), `accumulate` (the running sums of one atlas and how they become
//! atlases), `output` (sums to atlases), [`stream`] (the painting-major driver),
//! [`chains`] (hand-painted mip levels), `colour` (how a finished colour atlas is held:
//! [`ColourTexels`]).
//!
//! The bake core does no file IO: it takes decoded images and returns atlases.

mod accumulate;
pub mod chains;
mod colour;
pub mod options;
mod output;
mod prepared;
mod sparse;
pub mod stream;
mod tiles;

use glam::{Vec3, Vec4};
use rayon::prelude::*;

pub use colour::ColourTexels;
pub use options::BakeOptions;
pub use stream::{
    InMemory, PREPARED_BYTES, PaintingSource, PaintingSummary, StreamTimes, VisibilityCache,
    bake_atlases, process_cpu_seconds, seen_triangles,
};

use crate::atlas::TexelGeometry;
use crate::atlas::texels::AtlasTriangles;
use crate::mesh::WorldGeometry;
use crate::painting::PaintingImages;
use crate::visibility::{LayerFaces, SceneBvh, View, layer_faces};

/// What a painting is for (paper section 3): the base coat, or a view-dependent effect
/// with its runtime fade.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PaintingRole {
    Base,
    View(ViewEffect),
}

/// One painting handed to the bake.
pub struct PaintingInput<'a> {
    pub name: &'a str,
    pub role: PaintingRole,
    pub view: View,
    pub images: &'a PaintingImages,
}

impl PaintingInput<'_> {
    pub fn is_base(&self) -> bool {
        self.role == PaintingRole::Base
    }
}

/// What the runtime needs of a view-dependent painting besides its atlases (paper 4.1.2,
/// eq. 3-4): the painting camera's eye p_e and at point p_a, cutoff d_m and falloff f.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewEffect {
    pub eye: Vec3,
    pub at: Vec3,
    pub cutoff: f32,
    pub falloff: f32,
}

/// The atlases of one view-dependent painting, kept apart from the base coat.
#[derive(Clone, Debug)]
pub struct ViewAtlas {
    pub name: String,
    pub effect: ViewEffect,
    /// Per texel: visibility × mask × alpha (the largest alpha of the painting's shade
    /// images there), gutters filled from the chart.
    pub mask: Vec<f32>,
    /// The painting's own shade values, each with its un-premultiplied colour (filled from
    /// neighbours where the mask is 0, so filtering never shows holes).
    pub levels: Vec<ShadeAtlas>,
    /// Levels 1.. of the mask's custom chain, like [`ShadeAtlas::mips`].
    pub mask_mips: Vec<Vec<f32>>,
}

/// One base-coat atlas: the blended paintings at one shade value.
#[derive(Clone, Debug)]
pub struct ShadeAtlas {
    pub shade: f32,
    /// RGB, row-major, `resolution²` texels, gutters filled: linear floats, or their
    /// 8-bit sRGB bytes when [`BakeOptions::compact_colour`] asks for them. Its alpha is
    /// 1 everywhere, so it is not stored (at 8192² the five colour atlases of the scale
    /// scene and their levels were 6.7 GiB as four float lanes).
    pub texels: ColourTexels,
    /// Levels 1.. of a custom mip chain when hand-painted levels shape it (see
    /// [`chains`]); empty when the automatic chain is all there is.
    pub mips: Vec<ColourTexels>,
}

/// Per-painting figures for the report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PaintingStats {
    pub name: String,
    /// Texels this painting gives weight to.
    pub texels: usize,
    /// Wall seconds spent resampling it. Paintings added together as a batch share the
    /// batch's wall time in proportion to the core time each took.
    pub seconds: f64,
}

/// Figures of one bake.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct BakeStats {
    /// Texels whose centre lies on the surface.
    pub surface_texels: usize,
    /// Surface texels with weight from at least one painting.
    pub covered_texels: usize,
    /// `covered_texels / surface_texels`.
    pub coverage: f64,
    /// Surface texels no painting covers (filled from neighbours, marked in coverage).
    pub uncovered_texels: usize,
    /// Interior texels claimed by two UV triangles (overlapping UVs).
    pub overlapping_texels: usize,
    /// Surface points on further instances of a primitive (they add to the same texels).
    pub instance_points: usize,
    pub rays_cast: u64,
    /// Which build of the resampling loops ran: `"avx2+fma"` or `"portable"`
    /// ([`BakeOptions::wide_instructions`]; the sums are the same either way, the time
    /// is not, so timings from two machines say which they compare).
    pub tile_instructions: &'static str,
    pub paintings: Vec<PaintingStats>,
}

/// The result of a bake.
#[derive(Clone, Debug)]
pub struct Baked {
    pub resolution: u32,
    /// Base atlases sorted by shade value.
    pub levels: Vec<ShadeAtlas>,
    /// The shininess atlas, exponent / 255 per texel, when a painting has a shininess
    /// image (paintings without one contribute the default exponent).
    pub shininess: Option<Vec<f32>>,
    /// The blended bump heights (bump image values, 0..1) when a painting has a bump
    /// image; only paintings with one contribute.
    pub height: Option<Vec<f32>>,
    /// The tangent-space normal map derived from `height` ([`crate::bump`]): unit vectors
    /// in the frame of the geometry's tangents, encoded as `0.5 + 0.5 × n` in RGB.
    pub normals: Option<Vec<Vec4>>,
    /// The view-dependent paintings, in scene order.
    pub views: Vec<ViewAtlas>,
    /// Per atlas texel: the summed painting weight Σ m_j (0 where nothing covers it), when
    /// [`BakeOptions::weight_atlas`] asks for it.
    pub weight: Option<Vec<f32>>,
    /// Per atlas texel: whether a painting covers it (surface texels only).
    pub covered: Vec<bool>,
    /// Per atlas texel: whether it holds a surface texel (interior or rim), the weights of
    /// the coverage-aware mip chains of view masks ([`crate::mips::coverage_chain`]).
    pub surface: Vec<bool>,
    pub stats: BakeStats,
}

impl Baked {
    /// The highest shade level: the lit painting plain glTF viewers show.
    pub fn highest(&self) -> &ShadeAtlas {
        self.levels.last().expect("a bake has at least one level")
    }
}

/// The union D of the base paintings' shade values, sorted.
pub fn shade_levels(paintings: &[PaintingInput]) -> Vec<f32> {
    let mut levels: Vec<f32> = paintings
        .iter()
        .filter(|p| p.is_base())
        .flat_map(|p| p.images.shades.iter().map(|(d, _)| *d))
        .collect();
    levels.sort_by(f32::total_cmp);
    levels.dedup();
    levels
}

/// Bakes the base-coat paintings into one atlas per shade level, and the view-dependent
/// paintings into their own atlases, for one atlas whose texels are given (no mip
/// chains: callers with hand-painted levels use [`bake_atlases`]). `on_painting` is
/// called for each painting once it is done (for progress bars).
pub fn bake(
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    bvh: &SceneBvh,
    paintings: &[PaintingInput],
    options: &BakeOptions,
    on_painting: &(dyn Fn(&str) + Sync),
) -> Baked {
    let source = InMemory::new(paintings);
    let triangles = AtlasTriangles::default();
    let mut baked = stream::bake_level0(
        geometry,
        bvh,
        &source,
        options,
        &[(&triangles, texels)],
        None,
    )
    .expect("paintings in memory always load");
    for p in paintings {
        on_painting(p.name);
    }
    baked.pop().expect("one atlas")
}

/// The layer tables of every painting's view.
pub fn all_layer_faces(
    geometry: &WorldGeometry,
    bvh: &SceneBvh,
    paintings: &[PaintingInput],
) -> Vec<LayerFaces> {
    paintings
        .par_iter()
        .map(|p| layer_faces(bvh, geometry, &p.view))
        .collect()
}
