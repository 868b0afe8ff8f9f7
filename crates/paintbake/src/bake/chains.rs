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

use glam::Vec3;

use super::{ColourTexels, ShadeAtlas};
use crate::atlas::dilate::{FillValue, PlanCache};
use crate::mips::MipWeight;

/// The automatic coverage-weighted levels 1..`first` of `level0` (none without
/// hand-painted levels), weighted by `weight`: the levels above the first hand-painted
/// one.
pub(super) fn automatic_levels<T: FillValue, W: MipWeight>(
    level0: &[T],
    weight: &[W],
    res: u32,
    first: Option<u32>,
    plans: &PlanCache,
) -> Vec<Vec<T>> {
    let Some(first) = first else {
        return Vec::new();
    };
    crate::mips::coverage_levels_below_planned(level0, weight, res, first, plans)
        .into_iter()
        .take(first.saturating_sub(1) as usize)
        .map(|l| l.texels)
        .collect()
}

/// A finished colour atlas at shade `shade`: its automatic levels above the first
/// hand-painted level `first` are made from the floats of `level0`, then all of them are
/// held as `compact` asks ([`ColourTexels::finished`]). Made atlas by atlas as each is
/// filled, so a compact bake never holds more than one atlas as floats.
pub(super) fn finished_colour<W: MipWeight>(
    shade: f32,
    level0: Vec<Vec3>,
    weight: &[W],
    res: u32,
    first: Option<u32>,
    compact: bool,
    plans: &PlanCache,
) -> ShadeAtlas {
    let mips = automatic_levels(&level0, weight, res, first, plans);
    let side = |level: usize| crate::mips::level_size(res, level as u32) as usize;
    ShadeAtlas {
        shade,
        texels: ColourTexels::finished(level0, side(0), compact),
        mips: mips
            .into_iter()
            .enumerate()
            .map(|(i, texels)| ColourTexels::finished(texels, side(i + 1), compact))
            .collect(),
    }
}
