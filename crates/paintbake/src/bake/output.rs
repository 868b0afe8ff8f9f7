//! From the summed weights to finished atlases: normalisation, fill and dilation.

use glam::{Vec3, Vec4};

use super::sparse::SparseSums;
use super::stream::PaintingSummary;
use super::{PaintingRole, ShadeAtlas, ViewAtlas, ViewEffect};
use crate::atlas::TexelGeometry;
use crate::atlas::dilate::{PlanCache, filled_atlas_planned, filled_atlas_with};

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
    plans: &PlanCache,
) -> ViewAtlas {
    // The mask and the levels have different coverage patterns, so one's dilation plan
    // is made while the other fills. The levels are made one after another: each exists
    // beside its sums until it is made (0.75 GiB and 0.8 GiB at 8192²), and two at once
    // were the 8192² bake's peak.
    let (mask, levels) = rayon::join(
        || {
            let mask = |i| Some(mask_sums.get(i));
            filled_atlas_with(index, resolution, 0.0, mask, plans)
        },
        || {
            painting
                .shades
                .iter()
                .zip(values)
                .map(|(shade, values)| {
                    let colour = |i| {
                        let v: Vec4 = values.get(i);
                        (v.w > 0.0).then(|| v.truncate() / v.w)
                    };
                    let texels =
                        filled_atlas_with(index, resolution, Vec3::splat(0.5), colour, plans);
                    drop(values);
                    ShadeAtlas {
                        shade: *shade,
                        texels,
                        mips: Vec::new(),
                    }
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
        mask_mips: Vec::new(),
    }
}
