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

use crate::atlas::TexelGeometry;
use crate::atlas::dilate::dilate;
use crate::imaging::LinearImage;
use crate::mesh::WorldGeometry;
use crate::painting::{PaintingImages, interpolate};
use crate::scene::PaintingKind;
use crate::visibility::{BvhPreset, SceneBvh, Sight, View, sights};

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
}

impl Default for BakeOptions {
    fn default() -> Self {
        BakeOptions {
            max_angle_deg: 85.0,
            bvh: BvhPreset::MediumBuild,
            shininess: 32.0,
            min_weight: 1e-4,
            bump_depth: 0.01,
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

/// Samples one of a painting's images for a texel. The tap mask belongs to the view's
/// pixel grid; images of another size (smaller shade images, masks) are filtered normally.
fn sample_for(image: &LinearImage, sight: &Sight, grid: (u32, u32)) -> Vec4 {
    if (image.width, image.height) == grid {
        image.sample_bilinear_taps(sight.uv, sight.taps)
    } else {
        image.sample_bilinear(sight.uv)
    }
}

/// The painting's mask for a texel: the user's image, or 1 - α/α_m (paper 4.4.2).
fn mask_weight(images: &PaintingImages, sight: &Sight, grid: (u32, u32), max_angle: f32) -> f32 {
    match &images.mask {
        Some(mask) => sample_for(mask, sight, grid).x,
        None => (1.0 - sight.angle / max_angle).max(0.0),
    }
}

/// An atlas with `value(i)` at texel i where it is defined, filled from the defined texels
/// outwards over uncovered surface texels and the whole gutter, so filtering never shows
/// holes; `fallback` where nothing at all was defined.
pub(crate) fn filled_atlas(
    texels: &TexelGeometry,
    fallback: Vec4,
    value: impl Fn(usize) -> Option<Vec4>,
) -> Vec<Vec4> {
    let resolution = texels.resolution as usize;
    let mut atlas = vec![fallback; resolution * resolution];
    let mut filled = vec![false; resolution * resolution];
    for (i, t) in texels.texels.iter().enumerate() {
        if let Some(v) = value(i) {
            let at = t.y as usize * resolution + t.x as usize;
            atlas[at] = v;
            filled[at] = true;
        }
    }
    dilate(&mut atlas, &mut filled, resolution, resolution, None);
    atlas
}

/// Adds one painting's weighted samples of a scalar image to `sums` (Σ m × value, Σ m per
/// texel); `value` returns `None` where the painting says nothing.
fn accumulate_scalar(
    sums: &mut [glam::Vec2],
    seen: &[Option<Sight>],
    painting: &PaintingInput,
    max_angle: f32,
    value: impl Fn(&Sight) -> Option<f32> + Sync,
) {
    let grid = (painting.view.width, painting.view.height);
    sums.par_iter_mut()
        .zip(seen.par_iter())
        .for_each(|(sum, sight)| {
            let Some(sight) = sight else { return };
            let mask = mask_weight(painting.images, sight, grid, max_angle);
            if mask > 0.0
                && let Some(v) = value(sight)
            {
                *sum += glam::Vec2::new(mask * v, mask);
            }
        });
}

/// The normalised atlas of scalar sums, filled outwards from covered texels; `fallback`
/// where nothing covers the atlas at all.
fn scalar_atlas(
    texels: &TexelGeometry,
    sums: &[glam::Vec2],
    fallback: f32,
    min_weight: f32,
) -> Vec<f32> {
    let atlas = filled_atlas(texels, Vec4::splat(fallback), |i| {
        let sum = sums[i];
        (sum.y > min_weight).then(|| Vec4::splat(sum.x / sum.y))
    });
    atlas.iter().map(|v| v.x).collect()
}

/// Resamples one view-dependent painting into its mask atlas and one colour atlas per
/// shade value it has; returns them and the number of texels it covers.
fn bake_view(
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    bvh: &SceneBvh,
    painting: &PaintingInput,
    options: &BakeOptions,
) -> (ViewAtlas, usize) {
    let images = painting.images;
    let grid = (painting.view.width, painting.view.height);
    let max_angle = options.max_angle_deg.to_radians();
    let seen = sights(bvh, geometry, texels, &painting.view);
    // Per texel: the mask weight and each shade image's premultiplied sample.
    let samples: Vec<Option<(f32, Vec<Vec4>)>> = seen
        .par_iter()
        .map(|sight| {
            let sight = sight.as_ref()?;
            let mask = mask_weight(images, sight, grid, max_angle);
            if mask <= 0.0 {
                return None;
            }
            let values: Vec<Vec4> = images
                .shades
                .iter()
                .map(|(_, image)| sample_for(image, sight, grid))
                .collect();
            let alpha = values.iter().map(|v| v.w).fold(0.0, f32::max);
            (mask * alpha > options.min_weight).then_some((mask * alpha, values))
        })
        .collect();
    let count = samples.iter().filter(|s| s.is_some()).count();
    let mask = filled_atlas(texels, Vec4::ZERO, |i| {
        Some(Vec4::splat(samples[i].as_ref().map_or(0.0, |(w, _)| *w)))
    })
    .iter()
    .map(|v| v.x)
    .collect();
    let levels = images
        .shades
        .iter()
        .enumerate()
        .map(|(level, (shade, _))| ShadeAtlas {
            shade: *shade,
            texels: filled_atlas(texels, Vec3::splat(0.5).extend(1.0), |i| {
                let (_, values) = samples[i].as_ref()?;
                let v = values[level];
                (v.w > 0.0).then(|| (v.truncate() / v.w).extend(1.0))
            }),
            mips: Vec::new(),
        })
        .collect();
    // Scenes always give cutoff and falloff (validated); callers building inputs by hand
    // get SPEC's example values.
    let effect = painting.view_effect.unwrap_or(ViewEffect {
        eye: painting.view.camera.eye,
        at: painting.view.camera.at,
        cutoff: 0.9,
        falloff: 4.0,
    });
    (
        ViewAtlas {
            name: painting.name.to_string(),
            effect,
            mask,
            levels,
            mask_mips: Vec::new(),
        },
        count,
    )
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
    // Automatic levels above the first hand-painted one: weights are coverage.
    let coverage: Vec<f32> = baked.covered.iter().map(|&c| c as u8 as f32).collect();
    let automatic = |level0: &[Vec4], weight: &[f32]| -> Vec<Vec<Vec4>> {
        crate::mips::coverage_chain(level0, weight, res)
            .into_iter()
            .skip(1)
            .take(first.saturating_sub(1) as usize)
            .map(|l| l.texels)
            .collect()
    };
    for level in &mut baked.levels {
        level.mips = automatic(&level.texels, &coverage);
    }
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
        let at_level = bake(geometry, &level_texels, bvh, &inputs, options, &|_| {});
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

/// Bakes the base-coat paintings into one atlas per shade level. `on_painting` is called
/// after each painting (for progress bars).
pub fn bake(
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    bvh: &SceneBvh,
    paintings: &[PaintingInput],
    options: &BakeOptions,
    on_painting: &(dyn Fn(&str) + Sync),
) -> Baked {
    let levels = shade_levels(paintings);
    let n = texels.texels.len();
    let level_count = levels.len();
    // Per texel, `level_count` entries: Σ m_j × premultiplied t_j(d); alpha is Σ m_j α_j(d).
    let mut sums: Vec<Vec4> = vec![Vec4::ZERO; n * level_count];
    let mut weight = vec![0f32; n];
    let with_shininess = paintings
        .iter()
        .any(|p| p.kind == PaintingKind::Base && p.images.shininess.is_some());
    // Per texel: Σ m × exponent/255 and Σ m, only when some painting has shininess.
    let mut shininess_sums = if with_shininess {
        vec![glam::Vec2::ZERO; n]
    } else {
        Vec::new()
    };
    let with_bump = paintings
        .iter()
        .any(|p| p.kind == PaintingKind::Base && p.images.bump.is_some());
    let mut height_sums = if with_bump {
        vec![glam::Vec2::ZERO; n]
    } else {
        Vec::new()
    };
    let default_shininess = options.shininess / 255.0;
    let max_angle = options.max_angle_deg.to_radians();
    let rays_before = bvh.rays_cast();
    let mut painting_stats = Vec::new();

    for painting in paintings.iter().filter(|p| p.kind == PaintingKind::Base) {
        let start = Instant::now();
        let seen = sights(bvh, geometry, texels, &painting.view);
        let images = painting.images;
        let grid = (painting.view.width, painting.view.height);
        let count: usize = sums
            .par_chunks_mut(level_count)
            .zip(weight.par_iter_mut())
            .zip(seen.par_iter())
            .map_init(Vec::new, |samples, ((texel_sums, texel_weight), sight)| {
                let Some(sight) = sight else { return 0 };
                let mask = mask_weight(images, sight, grid, max_angle);
                if mask <= 0.0 {
                    return 0;
                }
                samples.clear();
                samples.extend(
                    images
                        .shades
                        .iter()
                        .map(|(d, image)| (*d, sample_for(image, sight, grid))),
                );
                let mut painted = false;
                for (sum, &d) in texel_sums.iter_mut().zip(&levels) {
                    let value = interpolate(samples, d) * mask;
                    painted |= value.w > 0.0;
                    *sum += value;
                }
                if painted {
                    *texel_weight += mask;
                }
                painted as usize
            })
            .sum();
        if with_shininess {
            // Paintings without a shininess image contribute the default exponent.
            accumulate_scalar(&mut shininess_sums, &seen, painting, max_angle, |sight| {
                Some(
                    images
                        .shininess
                        .as_ref()
                        .map_or(default_shininess, |s| sample_for(s, sight, grid).x),
                )
            });
        }
        if let Some(bump) = &images.bump {
            // Only paintings with a bump image say anything about height.
            accumulate_scalar(&mut height_sums, &seen, painting, max_angle, |sight| {
                Some(sample_for(bump, sight, grid).x)
            });
        }
        painting_stats.push(PaintingStats {
            name: painting.name.to_string(),
            texels: count,
            seconds: start.elapsed().as_secs_f64(),
        });
        on_painting(painting.name);
    }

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

    let levels = levels
        .iter()
        .enumerate()
        .map(|(level, &shade)| {
            let atlas = filled_atlas(texels, Vec3::splat(0.5).extend(1.0), |i| {
                let sum = sums[i * level_count + level];
                (sum.w > options.min_weight).then(|| (sum.truncate() / sum.w).extend(1.0))
            });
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
        )
    });
    let height = with_bump.then(|| scalar_atlas(texels, &height_sums, 0.0, options.min_weight));
    let normals = height
        .as_ref()
        .map(|height| crate::bump::normal_map(geometry, texels, height, options.bump_depth));

    let mut views = Vec::new();
    for painting in paintings.iter().filter(|p| p.kind == PaintingKind::View) {
        let start = Instant::now();
        let (atlas, count) = bake_view(geometry, texels, bvh, painting, options);
        views.push(atlas);
        painting_stats.push(PaintingStats {
            name: painting.name.to_string(),
            texels: count,
            seconds: start.elapsed().as_secs_f64(),
        });
        on_painting(painting.name);
    }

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
