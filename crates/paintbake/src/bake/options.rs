//! The bake's options, with documented defaults and named presets.

use crate::sampling::PaintingFilter;
use crate::visibility::{BvhPreset, VisibilityMethod};

/// Options of the bake, with documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct BakeOptions {
    /// α_m of the automatic mask, degrees (default 85, from the scene's `shading`).
    pub max_angle_deg: f32,
    /// BVH build quality (default [`BvhPreset::MediumBuild`]).
    pub bvh: BvhPreset,
    /// The default specular exponent, which paintings without a shininess image
    /// contribute to the shininess atlas (default 32, from `shading.shininess`).
    pub shininess: f32,
    /// Weight below which a texel counts as uncovered (default 1e-4: a texel seen only at
    /// α within 0.01% of α_m is not trusted).
    pub min_weight: f32,
    /// Scene units of height for a bump value of 1 (default 0.01, from
    /// `shading.bump_depth`).
    pub bump_depth: f32,
    /// How occlusion is tested (default [`VisibilityMethod::DepthPrepass`]: as accurate as
    /// per-texel rays on ≥ 99.9% of texels, several times faster).
    pub visibility: VisibilityMethod,
    /// How painting pixels are filtered into texels (default
    /// [`PaintingFilter::Bilinear`]).
    pub filter: PaintingFilter,
    /// Sub-samples per texel edge: 1 (default, the texel centre) or 2 (a 2×2 grid, four
    /// samples per texel, each with its own visibility), clamped to 1..=4.
    pub samples_per_edge: u32,
    /// Texels per tile (default 16,384): the atlas is baked tile by tile, every painting
    /// over one tile before the next, so per-painting scratch memory is a tile's, not an
    /// atlas's, whatever the number of paintings, and a tile's texels and sums stay in
    /// cache while every painting passes over them.
    pub tile_texels: usize,
    /// Whether the bake keeps the atlas of summed weights Σ m_j ([`super::Baked::weight`]),
    /// a diagnostic that only `--exr` writes (default `false`: at 8192² it is 256 MiB
    /// held until the export is done, at the export's peak).
    pub weight_atlas: bool,
    /// Whether finished colour atlases are held as the 8-bit sRGB bytes their PNGs are
    /// encoded from instead of linear floats ([`super::ColourTexels`]; default `false`).
    /// A quarter of the memory: at 8192² the scale scene's colour atlases are 1.25 GiB
    /// instead of 5.0 GiB at the export. The command line's `bake` sets it unless an
    /// output needs floats (`--exr`, `--ktx2`, `--mtoon`).
    pub compact_colour: bool,
    /// Whether the resampling loops may run their build for the CPU's AVX2 and FMA
    /// instructions where it has them (default `true`): 8% less CPU on the 2048² demo
    /// bake, and the same sums to the bit (`bake::tiles`), which `false` lets tests check.
    pub wide_instructions: bool,
}

impl Default for BakeOptions {
    fn default() -> Self {
        BakeOptions {
            max_angle_deg: 85.0,
            bvh: BvhPreset::MediumBuild,
            shininess: 32.0,
            min_weight: 1e-4,
            bump_depth: 0.01,
            visibility: VisibilityMethod::DepthPrepass,
            filter: PaintingFilter::Bilinear,
            samples_per_edge: 1,
            tile_texels: 1 << 14,
            weight_atlas: false,
            compact_colour: false,
            wide_instructions: true,
        }
    }
}

impl BakeOptions {
    /// Quick look while painting: the cheapest BVH build, otherwise the same results.
    pub fn preview() -> Self {
        BakeOptions {
            bvh: BvhPreset::FastestBuild,
            ..Default::default()
        }
    }

    /// The slow reference the defaults are measured against: a ray per texel and per
    /// pixel, four samples per texel, footprint filtering.
    pub fn reference() -> Self {
        BakeOptions {
            visibility: VisibilityMethod::RayCast,
            filter: PaintingFilter::Footprint,
            samples_per_edge: 2,
            ..Default::default()
        }
    }

    /// Samples per texel: the square of [`BakeOptions::samples_per_edge`].
    pub fn samples_per_texel(&self) -> u32 {
        let edge = self.samples_per_edge.clamp(1, 4);
        edge * edge
    }
}
