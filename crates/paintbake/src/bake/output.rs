//! From the summed weights to finished atlases: normalisation, fill and dilation.

use glam::{Vec3, Vec4};

use rayon::prelude::*;

use super::accumulate::OVERLAPPED_FINISH_TEXELS;
use super::chains::{automatic_levels, finished_colour};
use super::sparse::SparseSums;
use super::stream::PaintingSummary;
use super::{PaintingRole, ViewAtlas, ViewEffect};
use crate::atlas::TexelGeometry;
use crate::atlas::dilate::{PlanCache, filled_atlas_planned, filled_atlas_with};

/// What a view painting's finished atlases are made with besides its sums.
pub(super) struct ViewFinish<'a> {
    /// Per atlas texel: whether it holds a surface texel, the weights of the mask's
    /// automatic mip levels.
    pub surface: &'a [bool],
    /// The first hand-painted mip level of any painting, above which atlases get
    /// automatic levels ([`super::chains`]).
    pub first_hand_painted: Option<u32>,
    /// [`super::BakeOptions::compact_colour`].
    pub compact: bool,
}

/// The normalised atlas of scalar sums, filled outwards from covered texels; `fallback`
/// where nothing covers the atlas at all.
pub(super) fn scalar_atlas(
    texels: &TexelGeometry,
    sums: &[glam::Vec2],
    fallback: f32,
    min_weight: f32,
    plans: &PlanCache,
) -> Vec<f32> {
    filled_atlas_planned(
        texels,
        fallback,
        |i| {
            let sum = sums[i];
            (sum.y > min_weight).then(|| sum.x / sum.y)
        },
        plans,
    )
}

/// The atlases of a view painting from its summed mask and values (per shade of the
/// painting, per texel); `index` is where each texel sits in the `resolution²` atlas
/// ([`TexelGeometry::index`]).
pub(super) fn view_atlas(
    painting: &PaintingSummary,
    index: &[u32],
    resolution: usize,
    mask_sums: SparseSums<f32>,
    values: Vec<SparseSums<Vec4>>,
    finish: &ViewFinish,
    plans: &PlanCache,
) -> ViewAtlas {
    // The mask and the levels have different coverage patterns, so one's dilation plan
    // is made while the other fills. Each level exists beside its sums until it is made
    // (0.75 GiB and 0.8 GiB at 8192²), so above `OVERLAPPED_FINISH_TEXELS` they are made
    // one after another (two at once were the 8192² bake's peak), and side by side below.
    let level_atlas = |(shade, values): (&f32, SparseSums<Vec4>)| {
        let colour = |i| {
            let v: Vec4 = values.get(i);
            (v.w > 0.0).then(|| v.truncate() / v.w)
        };
        let texels = filled_atlas_with(index, resolution, Vec3::splat(0.5), colour, plans);
        drop(values);
        (*shade, texels)
    };
    let (mask, levels) = rayon::join(
        || {
            let mask = |i| Some(mask_sums.get(i));
            filled_atlas_with(index, resolution, 0.0, mask, plans)
        },
        || {
            // A minimum split length no list reaches keeps the levels in one job, made in
            // turn, above the bound.
            let together = resolution * resolution <= OVERLAPPED_FINISH_TEXELS;
            painting
                .shades
                .par_iter()
                .zip(values)
                .with_min_len(if together { 1 } else { usize::MAX })
                .map(level_atlas)
                .collect::<Vec<_>>()
        },
    );
    // The levels' automatic mip levels are weighted by the mask, so they are made once
    // it is, and each level is held as asked as soon as they are.
    let res = resolution as u32;
    // The mip levels' plans, shared by both sides (a cache serves concurrent requests)
    // and dropped with the view painting's atlases made.
    let mip_plans = PlanCache::default();
    let (mask_mips, levels) = rayon::join(
        || {
            automatic_levels(
                &mask,
                finish.surface,
                res,
                finish.first_hand_painted,
                &mip_plans,
            )
        },
        || {
            levels
                .into_iter()
                .map(|(shade, texels)| {
                    finished_colour(
                        shade,
                        texels,
                        &mask,
                        res,
                        finish.first_hand_painted,
                        finish.compact,
                        &mip_plans,
                    )
                })
                .collect()
        },
    );
    let input = painting;
    let effect = match input.role {
        PaintingRole::View(effect) => effect,
        // Only view paintings reach here; a base painting would get SPEC's example fade.
        PaintingRole::Base => ViewEffect {
            eye: input.view.camera.eye,
            at: input.view.camera.at,
            cutoff: 0.9,
            falloff: 4.0,
        },
    };
    ViewAtlas {
        name: input.name.clone(),
        effect,
        mask,
        levels,
        mask_mips,
    }
}
