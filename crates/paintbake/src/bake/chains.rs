//! Hand-painted mip levels (paper 4.1.3, Figure 2).
//!
//! Where paintings have hand-painted levels, atlases get custom mip chains. Up to the
//! first hand-painted level the chain is the automatic coverage-weighted one
//! ([`crate::mips`], [`automatic_levels`]); from there on every atlas level L is baked
//! afresh at resolution >> L from the paintings as they look at level L
//! ([`PaintingImages::next_level`]: hand-painted images where given, reductions of the
//! level above otherwise; the first baked level comes straight from the nearest painted
//! one, [`PaintingImages::at_level`]), so a hand-painted level replaces that painting's
//! automatic down-sampling and the levels below it derive from it. The level bakes run
//! inside the painting-major loop of [`super::bake_atlases`]: each painting's levels are
//! derived once, while it is loaded, and added to every atlas's level sums, all of them
//! with one projection of the mesh ([`crate::visibility::ViewProjection`]).
//!
//! [`PaintingImages::next_level`]: crate::painting::PaintingImages::next_level
//! [`PaintingImages::at_level`]: crate::painting::PaintingImages::at_level

use rayon::prelude::*;

use super::Baked;
use crate::atlas::dilate::{FillValue, PlanCache};
use crate::mips::MipWeight;

/// The automatic coverage-weighted levels above the first hand-painted one. The shade
/// levels share their weights and so their dilation plans; a view painting's mask and
/// levels are reduced alongside.
pub(super) fn automatic_levels(baked: &mut Baked, first: u32) {
    let res = baked.resolution;
    let plans = PlanCache::default();
    fn automatic<T: FillValue, W: MipWeight>(
        level0: &[T],
        weight: &[W],
        res: u32,
        first: u32,
        plans: &PlanCache,
    ) -> Vec<Vec<T>> {
        crate::mips::coverage_levels_below_planned(level0, weight, res, first, plans)
            .into_iter()
            .take(first.saturating_sub(1) as usize)
            .map(|l| l.texels)
            .collect()
    }
    // The coverage and surface flags weigh the texels as they are, without float copies.
    let (coverage, surface) = (&baked.covered, &baked.surface);
    let (levels, views) = (&mut baked.levels, &mut baked.views);
    rayon::join(
        || {
            levels.par_iter_mut().for_each(|level| {
                level.mips = automatic(&level.texels, coverage, res, first, &plans)
            })
        },
        || {
            views.par_iter_mut().for_each(|view| {
                // Each view's levels share its mask as weights.
                let view_plans = PlanCache::default();
                let (mask, levels) = (&view.mask, &mut view.levels);
                let (mask_mips, ()) = rayon::join(
                    || automatic(mask, surface, res, first, &PlanCache::default()),
                    || {
                        levels.par_iter_mut().for_each(|level| {
                            level.mips = automatic(&level.texels, mask, res, first, &view_plans)
                        })
                    },
                );
                view.mask_mips = mask_mips;
            })
        },
    );
}
