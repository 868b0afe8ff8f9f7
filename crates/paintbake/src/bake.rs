//! The bake: resampling every base-coat painting into the atlas and blending them
//! (paper sections 4 and 4.1.2; SPEC "Semantics").
//!
//! For texel x with surface point p, painting j contributes with weight
//! m_j(x) = visibility × mask × alpha, the mask being the user's image or the automatic
//! 1 - α/α_m (paper section 4.4.2, α the angle between the normal and the ray to the eye).
//! Each painting is evaluated at every shade value d of the union D of all base-coat
//! shade values by its own interpolation (eq. 1-2, [`crate::painting::interpolate`]), and
//! A_d(x) = Σ_j m_j t_j(d) / Σ_j m_j. Texels that no painting covers are counted and
//! filled from covered neighbours; the gutter is then dilated over the whole atlas so
//! bilinear taps and mip levels never read background.
//!
//! The bake core does no file IO: it takes decoded images and returns atlases.

use std::time::Instant;

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use crate::atlas::dilate::DilationPlan;
use crate::atlas::{Texel, TexelGeometry};
use crate::mesh::WorldGeometry;
use crate::painting::{PaintingImages, interpolate};
use crate::sampling::{GridTaps, ImageSampler, PaintingFilter};
use crate::scene::PaintingKind;
use crate::visibility::{
    BvhPreset, LayerFaces, SceneBvh, Sight, View, ViewVisibility, VisibilityMethod, layer_faces,
};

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

/// One painting handed to the bake.
pub struct PaintingInput<'a> {
    pub name: &'a str,
    pub kind: PaintingKind,
    pub view: View,
    pub images: &'a PaintingImages,
    /// For `kind = "view"`: the runtime fade's parameters.
    pub view_effect: Option<ViewEffect>,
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
    /// Linear RGB with alpha 1, row-major, `resolution²` texels, gutters filled.
    pub texels: Vec<Vec4>,
    /// Levels 1.. of a custom mip chain when hand-painted levels shape it (see
    /// [`hand_painted_chains`]); empty when the automatic chain is all there is.
    pub mips: Vec<Vec<Vec4>>,
}

/// Per-painting figures for the report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PaintingStats {
    pub name: String,
    /// Texels this painting gives weight to.
    pub texels: usize,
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
    pub rays_cast: u64,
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
    /// Per atlas texel: the summed painting weight Σ m_j (0 where nothing covers it).
    pub weight: Vec<f32>,
    /// Per atlas texel: whether a painting covers it (surface texels only).
    pub covered: Vec<bool>,
    pub stats: BakeStats,
}

impl Baked {
    /// The highest shade level: the lit painting plain glTF viewers show.
    pub fn highest(&self) -> &ShadeAtlas {
        self.levels.last().expect("a bake has at least one level")
    }
}

/// A painting prepared for the tile loop: its visibility tables and first-hit buffer,
/// and a filtered reader per image.
struct Prepared<'a> {
    input: &'a PaintingInput<'a>,
    /// The view's pixel grid (its largest image).
    grid: (u32, u32),
    visibility: ViewVisibility,
    shades: Vec<(f32, ImageSampler<'a>)>,
    mask: Option<ImageSampler<'a>>,
    shininess: Option<ImageSampler<'a>>,
    bump: Option<ImageSampler<'a>>,
    /// Texels given weight, and seconds spent, summed over tiles.
    texels: usize,
    seconds: f64,
}

impl<'a> Prepared<'a> {
    fn new(
        input: &'a PaintingInput<'a>,
        geometry: &WorldGeometry,
        bvh: &SceneBvh,
        options: &BakeOptions,
        faces: LayerFaces,
    ) -> Self {
        let start = Instant::now();
        let grid = (input.view.width, input.view.height);
        let reader =
            |image: &'a crate::imaging::LinearImage| ImageSampler::new(image, grid, options.filter);
        let images = input.images;
        Prepared {
            input,
            grid,
            visibility: ViewVisibility::with_faces(
                bvh,
                geometry,
                &input.view,
                options.visibility,
                faces,
            ),
            shades: images.shades.iter().map(|(d, i)| (*d, reader(i))).collect(),
            mask: images.mask.as_ref().map(reader),
            shininess: images.shininess.as_ref().map(reader),
            bump: images.bump.as_ref().map(reader),
            texels: 0,
            seconds: start.elapsed().as_secs_f64(),
        }
    }

    /// The painting's mask for a texel: the user's image, or 1 - α/α_m (paper 4.4.2).
    fn mask_weight(&self, sight: &Sight, taps: &GridTaps, footprint: f32, max_angle: f32) -> f32 {
        match &self.mask {
            Some(mask) => mask.sample_with(sight, taps, footprint).x,
            None => (1.0 - sight.angle / max_angle).max(0.0),
        }
    }
}

/// Per triangle, the world size of one atlas texel on it (for the footprint filter), and
/// the world offsets of a step of one texel along the atlas's u and v (for sub-samples).
struct TexelFrames {
    size: Vec<f32>,
    du: Vec<Vec3>,
    dv: Vec<Vec3>,
}

impl TexelFrames {
    fn new(geometry: &WorldGeometry, resolution: u32) -> Self {
        let texel = 1.0 / resolution.max(1) as f32;
        let n = geometry.triangles.len();
        let (mut size, mut du, mut dv) = (vec![0.0; n], vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
        if geometry.uvs.len() != geometry.positions.len() {
            return TexelFrames { size, du, dv };
        }
        for (t, tri) in geometry.triangles.iter().enumerate() {
            let [p0, p1, p2] = tri.map(|i| geometry.positions[i as usize]);
            let [a, b, c] = tri.map(|i| geometry.uvs[i as usize]);
            let (e1, e2) = (b - a, c - a);
            let det = e1.perp_dot(e2);
            if det.abs() <= f32::MIN_POSITIVE {
                continue;
            }
            // dP/du and dP/dv from the two edges: [P1-P0 P2-P0] = J [e1 e2].
            let (q1, q2) = (p1 - p0, p2 - p0);
            let dpdu = (q1 * e2.y - q2 * e1.y) / det;
            let dpdv = (q2 * e1.x - q1 * e2.x) / det;
            du[t] = dpdu * texel;
            dv[t] = dpdv * texel;
            let world_area = q1.cross(q2).length();
            size[t] = (world_area / det.abs()).sqrt() * texel;
        }
        TexelFrames { size, du, dv }
    }

    /// The sample points of `texels` for `edge`² samples per texel, sample-major within
    /// each texel: the centre for one sample, a regular grid inside the texel otherwise.
    fn samples<'t>(&self, texels: &'t [Texel], edge: u32) -> std::borrow::Cow<'t, [Texel]> {
        if edge <= 1 {
            return std::borrow::Cow::Borrowed(texels);
        }
        let mut out = Vec::with_capacity(texels.len() * (edge * edge) as usize);
        for t in texels {
            let (du, dv) = (self.du[t.triangle as usize], self.dv[t.triangle as usize]);
            for j in 0..edge {
                for i in 0..edge {
                    let (fu, fv) = (
                        (i as f32 + 0.5) / edge as f32 - 0.5,
                        (j as f32 + 0.5) / edge as f32 - 0.5,
                    );
                    out.push(Texel {
                        position: t.position + du * fu + dv * fv,
                        ..*t
                    });
                }
            }
        }
        std::borrow::Cow::Owned(out)
    }
}

/// An atlas with `value(i)` at texel i where it is defined, filled from the defined texels
/// outwards over uncovered surface texels and the whole gutter, so filtering never shows
/// holes; `fallback` where nothing at all was defined.
pub(crate) fn filled_atlas(
    texels: &TexelGeometry,
    fallback: Vec4,
    value: impl Fn(usize) -> Option<Vec4> + Sync,
) -> Vec<Vec4> {
    filled_atlas_planned(texels, fallback, value, &PlanCache::default())
}

/// Dilation plans of one bake, by the coverage pattern they fill from: the shade levels,
/// view paintings and scalar atlases of a bake mostly share one pattern, and planning a
/// dilation costs more than applying it.
#[derive(Default)]
pub(crate) struct PlanCache {
    plans: std::sync::Mutex<Vec<(Vec<bool>, std::sync::Arc<DilationPlan>)>>,
}

impl PlanCache {
    fn plan(&self, filled: &[bool], resolution: usize) -> std::sync::Arc<DilationPlan> {
        let mut plans = self.plans.lock().expect("plan cache poisoned");
        if let Some((_, plan)) = plans.iter().find(|(pattern, _)| pattern == filled) {
            return plan.clone();
        }
        let plan = std::sync::Arc::new(DilationPlan::new(filled, resolution, resolution, None));
        plans.push((filled.to_vec(), plan.clone()));
        plan
    }
}

/// [`filled_atlas`] with dilation plans shared through `cache`.
pub(crate) fn filled_atlas_planned(
    texels: &TexelGeometry,
    fallback: Vec4,
    value: impl Fn(usize) -> Option<Vec4> + Sync,
    cache: &PlanCache,
) -> Vec<Vec4> {
    let resolution = texels.resolution as usize;
    let mut atlas = vec![fallback; resolution * resolution];
    let mut filled = vec![false; resolution * resolution];
    // One pass in texel order: collecting the values first would hold a second,
    // atlas-sized buffer (a gigabyte at 8192²).
    for (i, t) in texels.texels.iter().enumerate() {
        if let Some(v) = value(i) {
            let at = t.y as usize * resolution + t.x as usize;
            atlas[at] = v;
            filled[at] = true;
        }
    }
    cache.plan(&filled, resolution).apply(&mut atlas);
    atlas
}

/// The normalised atlas of scalar sums, filled outwards from covered texels; `fallback`
/// where nothing covers the atlas at all.
fn scalar_atlas(
    texels: &TexelGeometry,
    sums: &[glam::Vec2],
    fallback: f32,
    min_weight: f32,
    plans: &PlanCache,
) -> Vec<f32> {
    let atlas = filled_atlas_planned(
        texels,
        Vec4::splat(fallback),
        |i| {
            let sum = sums[i];
            (sum.y > min_weight).then(|| Vec4::splat(sum.x / sum.y))
        },
        plans,
    );
    atlas.iter().map(|v| v.x).collect()
}

/// Resamples one view-dependent painting over one tile: per texel the mask weight
/// (visibility × mask × the largest alpha of its shade images, averaged over sub-samples)
/// and each shade image's premultiplied value; returns the texels it covers.
fn view_tile(
    painting: &Prepared,
    tile: &TileContext,
    mask_out: &mut [f32],
    values_out: &mut [Vec4],
) -> usize {
    let per = tile.per_texel;
    let shade_count = painting.shades.len();
    mask_out
        .par_iter_mut()
        .zip(values_out.par_chunks_mut(shade_count))
        .zip(tile.texels.par_iter())
        .enumerate()
        .map(|(k, ((mask_sum, values), texel))| {
            let footprint_world = tile.frames.size[texel.triangle as usize] / tile.edge as f32;
            for sample in &tile.samples[k * per..(k + 1) * per] {
                let Some(sight) = painting.visibility.sight(tile.bvh, tile.geometry, sample) else {
                    continue;
                };
                let sight = &sight;
                let footprint = footprint_world / sight.pixel.max(f32::MIN_POSITIVE);
                let taps = GridTaps::new(sight, painting.grid);
                let mask = painting.mask_weight(sight, &taps, footprint, tile.max_angle);
                if mask <= 0.0 {
                    continue;
                }
                let mut alpha = 0f32;
                for (value, (_, image)) in values.iter_mut().zip(&painting.shades) {
                    let v = image.sample_with(sight, &taps, footprint);
                    alpha = alpha.max(v.w);
                    *value += v / per as f32;
                }
                *mask_sum += mask * alpha / per as f32;
            }
            // Below the weight threshold a texel says nothing, as with the base coat.
            if *mask_sum <= tile.min_weight {
                *mask_sum = 0.0;
                values.iter_mut().for_each(|v| *v = Vec4::ZERO);
                return 0;
            }
            1
        })
        .sum()
}

/// The atlases of a view painting from its summed mask and values.
fn view_atlas(
    painting: &Prepared,
    texels: &TexelGeometry,
    mask_sums: &[f32],
    values: &[Vec4],
    plans: &PlanCache,
) -> ViewAtlas {
    let shades = painting.shades.len();
    let mask = filled_atlas_planned(
        texels,
        Vec4::ZERO,
        |i| Some(Vec4::splat(mask_sums[i])),
        plans,
    )
    .iter()
    .map(|v| v.x)
    .collect();
    let levels = painting
        .shades
        .par_iter()
        .enumerate()
        .map(|(level, (shade, _))| ShadeAtlas {
            shade: *shade,
            texels: filled_atlas_planned(
                texels,
                Vec3::splat(0.5).extend(1.0),
                |i| {
                    let v = values[i * shades + level];
                    (v.w > 0.0).then(|| (v.truncate() / v.w).extend(1.0))
                },
                plans,
            ),
            mips: Vec::new(),
        })
        .collect();
    let input = painting.input;
    // Scenes always give cutoff and falloff (validated); callers building inputs by hand
    // get SPEC's example values.
    let effect = input.view_effect.unwrap_or(ViewEffect {
        eye: input.view.camera.eye,
        at: input.view.camera.at,
        cutoff: 0.9,
        falloff: 4.0,
    });
    ViewAtlas {
        name: input.name.to_string(),
        effect,
        mask,
        levels,
        mask_mips: Vec::new(),
    }
}

/// What every painting's pass over one tile shares.
struct TileContext<'a> {
    geometry: &'a WorldGeometry,
    bvh: &'a SceneBvh,
    frames: &'a TexelFrames,
    /// The tile's texels and their sample points (`per_texel` per texel, in order).
    texels: &'a [Texel],
    samples: std::borrow::Cow<'a, [Texel]>,
    edge: u32,
    per_texel: usize,
    levels: &'a [f32],
    max_angle: f32,
    min_weight: f32,
    default_shininess: f32,
}

/// Accumulates one base painting over one tile: Σ m × premultiplied t(d) per shade level,
/// Σ m, and Σ m × value, Σ m of shininess and height (`shininess` and `height` are
/// tile-long; they are only written when the bake has a shininess atlas, or this painting
/// a bump image). Returns the texels it gives weight to.
fn base_tile(
    painting: &Prepared,
    tile: &TileContext,
    sums: &mut [Vec4],
    weight: &mut [f32],
    shininess: (&mut [glam::Vec2], bool),
    height: &mut [glam::Vec2],
) -> usize {
    let per = tile.per_texel;
    let level_count = tile.levels.len();
    let inv = 1.0 / per as f32;
    let (shininess, with_shininess) = shininess;
    sums.par_chunks_mut(level_count)
        .zip(weight.par_iter_mut())
        .zip(shininess.par_iter_mut())
        .zip(height.par_iter_mut())
        .zip(tile.texels.par_iter())
        .enumerate()
        .map_init(
            Vec::new,
            |samples, (k, ((((texel_sums, texel_weight), shininess), height), texel))| {
                let footprint_world = tile.frames.size[texel.triangle as usize] / tile.edge as f32;
                let mut painted = false;
                for sample in &tile.samples[k * per..(k + 1) * per] {
                    let Some(sight) = painting.visibility.sight(tile.bvh, tile.geometry, sample)
                    else {
                        continue;
                    };
                    let sight = &sight;
                    let footprint = footprint_world / sight.pixel.max(f32::MIN_POSITIVE);
                    let taps = GridTaps::new(sight, painting.grid);
                    let mask = painting.mask_weight(sight, &taps, footprint, tile.max_angle) * inv;
                    if mask <= 0.0 {
                        continue;
                    }
                    samples.clear();
                    samples.extend(
                        painting
                            .shades
                            .iter()
                            .map(|(d, image)| (*d, image.sample_with(sight, &taps, footprint))),
                    );
                    let mut sample_painted = false;
                    for (sum, &d) in texel_sums.iter_mut().zip(tile.levels) {
                        let value = interpolate(samples, d) * mask;
                        sample_painted |= value.w > 0.0;
                        *sum += value;
                    }
                    if !sample_painted {
                        continue;
                    }
                    painted = true;
                    *texel_weight += mask;
                    if with_shininess {
                        // Paintings without a shininess image contribute the default.
                        let value = painting
                            .shininess
                            .as_ref()
                            .map_or(tile.default_shininess, |s| {
                                s.sample_with(sight, &taps, footprint).x
                            });
                        *shininess += glam::Vec2::new(mask * value, mask);
                    }
                    if let Some(bump) = &painting.bump {
                        // Only paintings with a bump image say anything about height.
                        let value = bump.sample_with(sight, &taps, footprint).x;
                        *height += glam::Vec2::new(mask * value, mask);
                    }
                }
                painted as usize
            },
        )
        .sum()
}

/// Gives `baked` custom mip chains where paintings have hand-painted levels (paper 4.1.3,
/// Figure 2). Up to the first hand-painted level the chain is the automatic
/// coverage-weighted one ([`crate::mips`]); from there on every atlas level L is baked
/// afresh at resolution >> L from the paintings as they look at level L
/// ([`PaintingImages::next_level`]: hand-painted images where given, reductions of the
/// level above otherwise), so a hand-painted level replaces that painting's automatic
/// down-sampling and the levels below it derive from it. Does nothing when no painting has
/// hand-painted levels.
pub fn hand_painted_chains(
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    bvh: &SceneBvh,
    paintings: &[PaintingInput],
    options: &BakeOptions,
    baked: &mut Baked,
) {
    let Some(first) = paintings
        .iter()
        .filter_map(|p| p.images.first_hand_painted_level())
        .min()
    else {
        return;
    };
    let res = baked.resolution;
    let count = crate::mips::level_count(res);
    let faces: Vec<LayerFaces> = paintings
        .par_iter()
        .map(|p| layer_faces(bvh, geometry, &p.view))
        .collect();
    // Automatic levels above the first hand-painted one: weights are coverage.
    let coverage: Vec<f32> = baked.covered.iter().map(|&c| c as u8 as f32).collect();
    let automatic = |level0: &[Vec4], weight: &[f32]| -> Vec<Vec<Vec4>> {
        crate::mips::coverage_chain_levels(level0, weight, res, first)
            .into_iter()
            .skip(1)
            .take(first.saturating_sub(1) as usize)
            .map(|l| l.texels)
            .collect()
    };
    baked
        .levels
        .par_iter_mut()
        .for_each(|level| level.mips = automatic(&level.texels, &coverage));
    for view in &mut baked.views {
        let mask: Vec<Vec4> = view.mask.iter().map(|&m| Vec4::splat(m)).collect();
        let surface: Vec<f32> = texels_present(texels);
        view.mask_mips = automatic(&mask, &surface)
            .into_iter()
            .map(|l| l.iter().map(|v| v.x).collect())
            .collect();
        for level in &mut view.levels {
            level.mips = automatic(&level.texels, &view.mask);
        }
    }
    // From the first hand-painted level on: a bake per level. The paintings' own levels
    // are derived level by level, each from the one above.
    let mut images: Vec<PaintingImages> = Vec::new();
    for level in 1..count {
        images = paintings
            .iter()
            .enumerate()
            .map(|(i, p)| {
                p.images
                    .next_level(level, images.get(i).unwrap_or(p.images))
            })
            .collect();
        if level < first {
            continue;
        }
        let level_res = crate::mips::level_size(res, level);
        let level_texels = TexelGeometry::rasterize(geometry, level_res);
        let inputs: Vec<PaintingInput> = paintings
            .iter()
            .zip(&images)
            .map(|(p, images)| {
                let (width, height) = images.size();
                PaintingInput {
                    name: p.name,
                    kind: p.kind,
                    view: View {
                        width,
                        height,
                        ..p.view
                    },
                    images,
                    view_effect: p.view_effect,
                }
            })
            .collect();
        let at_level = bake_with_faces(
            geometry,
            &level_texels,
            bvh,
            &inputs,
            options,
            &faces,
            &|_| {},
        );
        for (atlas, baked_level) in baked.levels.iter_mut().zip(at_level.levels) {
            atlas.mips.push(baked_level.texels);
        }
        for (view, baked_view) in baked.views.iter_mut().zip(at_level.views) {
            view.mask_mips.push(baked_view.mask);
            for (atlas, baked_level) in view.levels.iter_mut().zip(baked_view.levels) {
                atlas.mips.push(baked_level.texels);
            }
        }
    }
}

/// 1 for atlas positions that hold a surface texel (interior or rim), 0 for the gutter.
pub(crate) fn texels_present(texels: &TexelGeometry) -> Vec<f32> {
    texels
        .index
        .iter()
        .map(|&i| if i == u32::MAX { 0.0 } else { 1.0 })
        .collect()
}

/// The union D of the base paintings' shade values, sorted.
pub fn shade_levels(paintings: &[PaintingInput]) -> Vec<f32> {
    let mut levels: Vec<f32> = paintings
        .iter()
        .filter(|p| p.kind == PaintingKind::Base)
        .flat_map(|p| p.images.shades.iter().map(|(d, _)| *d))
        .collect();
    levels.sort_by(f32::total_cmp);
    levels.dedup();
    levels
}

/// Bakes the base-coat paintings into one atlas per shade level, and the view-dependent
/// paintings into their own atlases. The atlas is baked tile by tile with every painting
/// over each tile, so `on_painting` is called for each painting once all tiles are done
/// (for progress bars).
pub fn bake(
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    bvh: &SceneBvh,
    paintings: &[PaintingInput],
    options: &BakeOptions,
    on_painting: &(dyn Fn(&str) + Sync),
) -> Baked {
    let faces: Vec<LayerFaces> = paintings
        .par_iter()
        .map(|p| layer_faces(bvh, geometry, &p.view))
        .collect();
    bake_with_faces(
        geometry,
        texels,
        bvh,
        paintings,
        options,
        &faces,
        on_painting,
    )
}

/// [`bake`] with every painting's layer tables given.
fn bake_with_faces(
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    bvh: &SceneBvh,
    paintings: &[PaintingInput],
    options: &BakeOptions,
    faces: &[LayerFaces],
    on_painting: &(dyn Fn(&str) + Sync),
) -> Baked {
    let levels = shade_levels(paintings);
    let n = texels.texels.len();
    let level_count = levels.len();
    // Per texel, `level_count` entries: Σ m_j × premultiplied t_j(d); alpha is Σ m_j α_j(d).
    let mut sums: Vec<Vec4> = vec![Vec4::ZERO; n * level_count];
    let mut weight = vec![0f32; n];
    let base = |p: &&PaintingInput| p.kind == PaintingKind::Base;
    let with_shininess = paintings
        .iter()
        .filter(base)
        .any(|p| p.images.shininess.is_some());
    let with_bump = paintings
        .iter()
        .filter(base)
        .any(|p| p.images.bump.is_some());
    // Per texel: Σ m × value and Σ m, only when some painting has such images.
    let mut shininess_sums = vec![glam::Vec2::ZERO; if with_shininess { n } else { 0 }];
    let mut height_sums = vec![glam::Vec2::ZERO; if with_bump { n } else { 0 }];
    let rays_before = bvh.rays_cast();
    let frames = TexelFrames::new(geometry, texels.resolution);
    let edge = options.samples_per_edge.clamp(1, 4);

    let mut prepared: Vec<Prepared> = paintings
        .iter()
        .zip(faces)
        .map(|(p, f)| Prepared::new(p, geometry, bvh, options, f.clone()))
        .collect();
    // The view paintings' sums: mask and premultiplied values per own shade value.
    let mut view_masks: Vec<Vec<f32>> = Vec::new();
    let mut view_values: Vec<Vec<Vec4>> = Vec::new();
    for p in prepared
        .iter()
        .filter(|p| p.input.kind == PaintingKind::View)
    {
        view_masks.push(vec![0.0; n]);
        view_values.push(vec![Vec4::ZERO; n * p.shades.len()]);
    }
    let tile_len = options.tile_texels.max(1);
    let mut scratch_shininess = vec![glam::Vec2::ZERO; tile_len.min(n)];
    let mut scratch_height = scratch_shininess.clone();
    for start in (0..n).step_by(tile_len) {
        let end = (start + tile_len).min(n);
        let tile_texels = &texels.texels[start..end];
        let tile = TileContext {
            geometry,
            bvh,
            frames: &frames,
            texels: tile_texels,
            samples: frames.samples(tile_texels, edge),
            edge,
            per_texel: (edge * edge) as usize,
            levels: &levels,
            max_angle: options.max_angle_deg.to_radians(),
            min_weight: options.min_weight,
            default_shininess: options.shininess / 255.0,
        };
        let mut view_index = 0;
        for painting in &mut prepared {
            let clock = Instant::now();
            match painting.input.kind {
                PaintingKind::Base => {
                    // Sums the bake does not keep go to scratch space, which keeps one
                    // loop for every combination of images.
                    let len = end - start;
                    let shininess = if with_shininess {
                        &mut shininess_sums[start..end]
                    } else {
                        &mut scratch_shininess[..len]
                    };
                    let height = if painting.bump.is_some() {
                        &mut height_sums[start..end]
                    } else {
                        &mut scratch_height[..len]
                    };
                    painting.texels += base_tile(
                        painting,
                        &tile,
                        &mut sums[start * level_count..end * level_count],
                        &mut weight[start..end],
                        (shininess, with_shininess),
                        height,
                    );
                }
                PaintingKind::View => {
                    let shades = painting.shades.len();
                    painting.texels += view_tile(
                        painting,
                        &tile,
                        &mut view_masks[view_index][start..end],
                        &mut view_values[view_index][start * shades..end * shades],
                    );
                    view_index += 1;
                }
            }
            painting.seconds += clock.elapsed().as_secs_f64();
        }
    }
    let mut painting_stats = Vec::new();
    for p in &prepared {
        painting_stats.push(PaintingStats {
            name: p.input.name.to_string(),
            texels: p.texels,
            seconds: p.seconds,
        });
        on_painting(p.input.name);
    }
    let default_shininess = options.shininess / 255.0;

    let resolution = texels.resolution;
    let size = (resolution * resolution) as usize;
    let mut covered = vec![false; size];
    let mut atlas_weight = vec![0f32; size];
    let mut uncovered = 0;
    let mut covered_count = 0;
    for (i, t) in texels.texels.iter().enumerate() {
        let at = (t.y * resolution + t.x) as usize;
        let is_covered = sums[i * level_count..(i + 1) * level_count]
            .iter()
            .any(|s| s.w > options.min_weight);
        if t.interior {
            if is_covered {
                covered_count += 1;
            } else {
                uncovered += 1;
            }
        }
        covered[at] = is_covered;
        atlas_weight[at] = weight[i];
    }

    let plans = PlanCache::default();
    let levels = levels
        .par_iter()
        .enumerate()
        .map(|(level, &shade)| {
            let atlas = filled_atlas_planned(
                texels,
                Vec3::splat(0.5).extend(1.0),
                |i| {
                    let sum = sums[i * level_count + level];
                    (sum.w > options.min_weight).then(|| (sum.truncate() / sum.w).extend(1.0))
                },
                &plans,
            );
            ShadeAtlas {
                shade,
                texels: atlas,
                mips: Vec::new(),
            }
        })
        .collect();

    let shininess = with_shininess.then(|| {
        scalar_atlas(
            texels,
            &shininess_sums,
            default_shininess,
            options.min_weight,
            &plans,
        )
    });
    let height =
        with_bump.then(|| scalar_atlas(texels, &height_sums, 0.0, options.min_weight, &plans));
    let normals = height
        .as_ref()
        .map(|height| crate::bump::normal_map(geometry, texels, height, options.bump_depth));

    let views = prepared
        .iter()
        .filter(|p| p.input.kind == PaintingKind::View)
        .zip(view_masks.iter().zip(&view_values))
        .map(|(p, (mask, values))| view_atlas(p, texels, mask, values, &plans))
        .collect();

    let surface = covered_count + uncovered;
    Baked {
        resolution,
        levels,
        shininess,
        height,
        normals,
        views,
        weight: atlas_weight,
        covered,
        stats: BakeStats {
            surface_texels: surface,
            covered_texels: covered_count,
            coverage: if surface > 0 {
                covered_count as f64 / surface as f64
            } else {
                0.0
            },
            uncovered_texels: uncovered,
            overlapping_texels: texels.overlapping_texels,
            rays_cast: bvh.rays_cast() - rays_before,
            paintings: painting_stats,
        },
    }
}
