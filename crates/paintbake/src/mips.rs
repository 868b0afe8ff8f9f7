//! Mip chains of atlases (paper 4.1.3, "Image-space size"; SPEC "Mip levels").
//!
//! Viewers filter atlases with mip maps, and a plain 2×2 box filter would average a
//! chart's edge with the gutter around it. Here each coarser texel is the coverage-weighted
//! mean of its four children (a gutter texel has weight 0, so it never pulls colour in),
//! and texels with no covered child are dilated from their neighbours at that level, just
//! as the gutter of level 0 is. Hand-painted levels replace a painting's automatic levels
//! in the bake itself ([`crate::pipeline`]); this module only down-samples.
//!
//! Pure: no file IO.

use glam::Vec4;
use rayon::prelude::*;

use crate::atlas::dilate::{FillValue, PlanCache};

/// A texel's weight in a coverage-weighted reduction: a fraction (a view painting's mask,
/// the weights of a level already reduced), or a flag (covered, surface), which weighs 1
/// or 0 and spares an atlas-sized copy as floats.
pub trait MipWeight: Copy + Sync {
    fn weight(self) -> f32;
}

impl MipWeight for f32 {
    fn weight(self) -> f32 {
        self
    }
}

impl MipWeight for bool {
    fn weight(self) -> f32 {
        self as u8 as f32
    }
}

/// One level of a chain: `size × size` texels (colours, or one channel), row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Level<T = Vec4> {
    pub size: u32,
    pub texels: Vec<T>,
}

/// The size of level `level` of a `size`-texel atlas (halved, at least 1), as GPUs do.
pub fn level_size(size: u32, level: u32) -> u32 {
    (size >> level.min(31)).max(1)
}

/// The number of levels of a full chain down to 1×1, level 0 included.
pub fn level_count(size: u32) -> u32 {
    32 - size.max(1).leading_zeros()
}

/// One coverage-weighted 2×2 reduction of `texels` (`size²`) with per-texel `weight`:
/// returns the next level's texels and weights (the mean of the children's weights).
/// Texels whose children all have weight 0 are dilated from weighted neighbours.
pub fn reduce(texels: &[Vec4], weight: &[f32], size: u32) -> (Vec<Vec4>, Vec<f32>) {
    reduce_planned(texels, weight, size, &PlanCache::default())
}

/// [`reduce`] with dilation plans shared through `plans`: atlases reduced by the same
/// weights (the shade levels of one bake) fill the same texels in the same order.
pub fn reduce_planned<T: FillValue, W: MipWeight>(
    texels: &[T],
    weight: &[W],
    size: u32,
    plans: &PlanCache,
) -> (Vec<T>, Vec<f32>) {
    let next = level_size(size, 1);
    let (s, n) = (size as usize, next as usize);
    // Zeroed, not `vec![T::ZERO; ..]`, which fills glam vectors one by one; the rows
    // below then touch the fresh pages first, in parallel.
    let mut out = bytemuck::zeroed_vec::<T>(n * n);
    let mut out_weight = vec![0f32; n * n];
    let mut filled = vec![false; n * n];
    // Rows are independent; each coarser texel reads only its own four children.
    out.par_chunks_mut(n)
        .zip(out_weight.par_chunks_mut(n))
        .zip(filled.par_chunks_mut(n))
        .enumerate()
        .for_each(|(y, ((out, out_weight), filled))| {
            for x in 0..n {
                let mut sum = T::ZERO;
                let mut total = 0.0;
                for (cx, cy) in [
                    (2 * x, 2 * y),
                    (2 * x + 1, 2 * y),
                    (2 * x, 2 * y + 1),
                    (2 * x + 1, 2 * y + 1),
                ] {
                    // A 1-texel-wide level reduces to itself along that axis.
                    let (cx, cy) = (cx.min(s - 1), cy.min(s - 1));
                    let w = weight[cy * s + cx].weight();
                    sum = sum + texels[cy * s + cx] * w;
                    total += w;
                }
                out_weight[x] = total / 4.0;
                if total > 0.0 {
                    out[x] = sum / total;
                    filled[x] = true;
                }
            }
        });
    if filled.contains(&true) {
        plans.plan(&filled, n).apply(&mut out);
    } else {
        // Nothing covered at all: keep the plain mean so the level is still defined.
        for y in 0..n {
            for x in 0..n {
                let (cx, cy) = ((2 * x).min(s - 1), (2 * y).min(s - 1));
                out[y * n + x] = texels[cy * s + cx];
            }
        }
    }
    (out, out_weight)
}

/// The full chain of an atlas, level 0 (a copy of `texels`) down to 1×1, down-sampled by
/// coverage `weight` (1 for a covered surface texel, 0 for gutter; fractional weights such
/// as a view painting's mask work too).
pub fn coverage_chain<T: FillValue>(texels: &[T], weight: &[f32], size: u32) -> Vec<Level<T>> {
    coverage_chain_levels(texels, weight, size, level_count(size))
}

/// The first `levels` levels of [`coverage_chain`] (level 0 included), for callers that
/// replace the rest.
pub fn coverage_chain_levels<T: FillValue>(
    texels: &[T],
    weight: &[f32],
    size: u32,
    levels: u32,
) -> Vec<Level<T>> {
    let mut chain = vec![Level {
        size,
        texels: texels.to_vec(),
    }];
    chain.extend(coverage_levels_below(texels, weight, size, levels));
    chain
}

/// Levels 1..`levels` of [`coverage_chain`] without a copy of level 0 (an atlas-sized
/// copy that callers keeping only the coarser levels would throw away at once).
pub fn coverage_levels_below<T: FillValue>(
    texels: &[T],
    weight: &[f32],
    size: u32,
    levels: u32,
) -> Vec<Level<T>> {
    coverage_levels_below_planned(texels, weight, size, levels, &PlanCache::default())
}

/// [`coverage_levels_below`] with dilation plans shared through `plans` (see
/// [`reduce_planned`]).
pub fn coverage_levels_below_planned<T: FillValue, W: MipWeight>(
    texels: &[T],
    weight: &[W],
    size: u32,
    levels: u32,
    plans: &PlanCache,
) -> Vec<Level<T>> {
    let mut chain: Vec<Level<T>> = Vec::new();
    if size <= 1 || levels <= 1 {
        return chain;
    }
    // Level 1 from the caller's weights, each further level from the one before's.
    let (next, mut current_weight) = reduce_planned(texels, weight, size, plans);
    chain.push(Level {
        size: level_size(size, 1),
        texels: next,
    });
    loop {
        let top = chain.last().expect("level 1 is made");
        if top.size <= 1 || chain.len() as u32 + 1 >= levels {
            break;
        }
        let (next, next_weight) = reduce_planned(&top.texels, &current_weight, top.size, plans);
        let next_size = level_size(top.size, 1);
        chain.push(Level {
            size: next_size,
            texels: next,
        });
        current_weight = next_weight;
    }
    chain
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_halve_down_to_one() {
        assert_eq!(level_count(1024), 11);
        assert_eq!(level_count(1), 1);
        assert_eq!(level_count(768), 10);
        assert_eq!(level_size(768, 3), 96);
        assert_eq!(level_size(16, 9), 1);
    }

    /// A chart of one colour on a gutter of "background" magenta: at every level, every
    /// texel the chart touches is exactly the chart's colour, and no texel at all carries
    /// magenta (the gutter is dilated from the chart at each level).
    #[test]
    fn chart_edges_never_pull_in_gutter_or_background() {
        let size = 64u32;
        let chart = Vec4::new(0.2, 0.6, 0.3, 1.0);
        let background = Vec4::new(1.0, 0.0, 1.0, 1.0);
        let inside = |x: u32, y: u32| {
            // An irregular chart: a disc with a notch, edges at odd texels.
            let (dx, dy) = (x as f32 - 30.5, y as f32 - 27.0);
            dx * dx + dy * dy < 19.3f32.powi(2) && !(x > 33 && y < 22)
        };
        let mut texels = Vec::new();
        let mut weight = Vec::new();
        for y in 0..size {
            for x in 0..size {
                let covered = inside(x, y);
                texels.push(if covered { chart } else { background });
                weight.push(if covered { 1.0 } else { 0.0 });
            }
        }
        let chain = coverage_chain(&texels, &weight, size);
        assert_eq!(chain.len(), 7);
        for (level, l) in chain.iter().enumerate().skip(1) {
            let worst = l
                .texels
                .iter()
                .map(|t| (*t - chart).abs().max_element())
                .fold(0.0, f32::max);
            assert!(
                worst < 1e-6,
                "level {level}: a texel differs from the chart by {worst}"
            );
        }
        // The plain box filter a viewer would apply does bleed: the test can fail.
        let box_level1: Vec<Vec4> = (0..32 * 32)
            .map(|i| {
                let (x, y) = ((i % 32) * 2, (i / 32) * 2);
                let at = |x: u32, y: u32| texels[(y * size + x) as usize];
                (at(x, y) + at(x + 1, y) + at(x, y + 1) + at(x + 1, y + 1)) * 0.25
            })
            .collect();
        assert!(
            box_level1
                .iter()
                .any(|t| (*t - chart).abs().max_element() > 0.1)
        );
    }

    #[test]
    fn weights_average_what_they_cover() {
        // Two covered texels of different colour in one 2×2 block: their mean.
        let texels = vec![Vec4::ONE, Vec4::ZERO, Vec4::splat(9.0), Vec4::splat(9.0)];
        let (out, w) = reduce(&texels, &[1.0, 1.0, 0.0, 0.0], 2);
        assert_eq!(out, vec![Vec4::splat(0.5)]);
        assert_eq!(w, vec![0.5]);
    }
}
