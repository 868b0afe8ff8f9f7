//! One painting's pass over one run of texels (paper 4.1.2: the weights and the
//! premultiplied sums that the normalised blend divides). A run is the unit of parallel
//! work ([`super::accumulate`] splits an atlas into runs); inside it the loop is serial,
//! so nothing is allocated or synchronised per texel.

use glam::{Vec2, Vec4};

use super::prepared::{Prepared, TexelFrames};
use super::sparse::SparseRun;
use crate::atlas::Texel;
use crate::mesh::WorldGeometry;
use crate::sampling::GridTaps;
use crate::visibility::{SceneBvh, Sight};

/// How one bake level's value follows from a painting's shade samples (paper eq. 1-2,
/// [`crate::painting::interpolate`]), decided once per painting instead of searched per
/// texel: one sample as it is, or the lerp of a bracketing pair, with the very arithmetic
/// of `interpolate` so the sums are the same to the bit.
#[derive(Clone, Copy, Debug)]
pub(super) enum LevelRule {
    Exact(usize),
    Lerp(usize, usize, f32),
}

impl LevelRule {
    /// The rules of a painting with shade values `shades` (sorted) for bake `levels`.
    pub(super) fn for_levels(shades: &[f32], levels: &[f32]) -> Vec<LevelRule> {
        levels
            .iter()
            .map(|&d| {
                let first = shades[0];
                if d <= first || shades.len() == 1 {
                    return LevelRule::Exact(0);
                }
                for (i, pair) in shades.windows(2).enumerate() {
                    let (d0, d1) = (pair[0], pair[1]);
                    if d <= d1 {
                        return LevelRule::Lerp(i, i + 1, (d - d0) / (d1 - d0));
                    }
                }
                LevelRule::Exact(shades.len() - 1)
            })
            .collect()
    }

    #[inline]
    fn apply(self, samples: &[Vec4]) -> Vec4 {
        match self {
            LevelRule::Exact(i) => samples[i],
            LevelRule::Lerp(i, j, s) => samples[i] * (1.0 - s) + samples[j] * s,
        }
    }
}

/// What a painting's pass over one run of texels needs besides the painting.
pub(super) struct TileContext<'a> {
    pub(super) geometry: &'a WorldGeometry,
    pub(super) bvh: &'a SceneBvh,
    pub(super) frames: &'a TexelFrames,
    /// The run's texels and their sample points (`per_texel` per texel, in order).
    pub(super) texels: &'a [Texel],
    pub(super) samples: std::borrow::Cow<'a, [Texel]>,
    pub(super) edge: u32,
    pub(super) per_texel: usize,
    pub(super) rules: &'a [LevelRule],
    pub(super) max_angle: f32,
    pub(super) min_weight: f32,
    pub(super) default_shininess: f32,
    /// Whether to run the tile loops' AVX2 build ([`wide_instructions`]).
    pub(super) wide: bool,
}

/// Resamples one view-dependent painting over one run: per texel the mask weight
/// (visibility × mask × the largest alpha of its shade images, averaged over sub-samples)
/// and each shade image's premultiplied value (`values_out`: per shade, per texel);
/// returns the texels it covers. A texel's sums are added up here and stored once, so
/// that a texel the painting leaves at zero allocates none of the sparse sums.
pub(super) fn view_tile(
    painting: &Prepared,
    tile: &TileContext,
    mask_out: &mut SparseRun<f32>,
    values_out: &mut [SparseRun<Vec4>],
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if tile.wide {
        // SAFETY: `wide` is set only where the CPU has AVX2 and FMA (`wide_instructions`),
        // every feature `avx2::view_tile` is compiled for.
        return unsafe { avx2::view_tile(painting, tile, mask_out, values_out) };
    }
    view_tile_portable(painting, tile, mask_out, values_out)
}

/// [`view_tile`]'s body, inlined into its portable and its AVX2 build.
#[inline(always)]
fn view_tile_portable(
    painting: &Prepared,
    tile: &TileContext,
    mask_out: &mut SparseRun<f32>,
    values_out: &mut [SparseRun<Vec4>],
) -> usize {
    let per = tile.per_texel;
    let mut covered = 0;
    let mut values = vec![Vec4::ZERO; values_out.len()];
    let mut sights = Vec::with_capacity(SIGHT_BATCH_TEXELS * per);
    for (k, texel) in tile.texels.iter().enumerate() {
        let in_batch = k % SIGHT_BATCH_TEXELS;
        if in_batch == 0 {
            batch_sights(painting, tile, k, &mut sights);
        }
        if !painting.accept[texel.triangle as usize] {
            continue;
        }
        let mut mask_sum = mask_out.get(k);
        for (value, out) in values.iter_mut().zip(values_out.iter()) {
            *value = out.get(k);
        }
        let footprint_world = tile.frames.size[texel.triangle as usize] / tile.edge as f32;
        for sight in &sights[in_batch * per..(in_batch + 1) * per] {
            let Some(sight) = sight else {
                continue;
            };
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
            mask_sum += mask * alpha / per as f32;
        }
        // Below the weight threshold a texel says nothing, as with the base coat.
        let says_something = mask_sum > tile.min_weight;
        if !says_something {
            mask_sum = 0.0;
            values.fill(Vec4::ZERO);
        }
        mask_out.put(k, mask_sum);
        for (value, out) in values.iter().zip(values_out.iter_mut()) {
            out.put(k, *value);
        }
        covered += says_something as usize;
    }
    covered
}

/// Accumulates one base painting over one run: Σ m × premultiplied t(d) per shade level
/// (`sums`: per level, per texel),
/// Σ m, and Σ m × value, Σ m of shininess and height (`shininess` is written when the
/// bake has a shininess atlas, `height` when this painting has a bump image). Returns the
/// texels it gives weight to.
pub(super) fn base_tile(
    painting: &Prepared,
    tile: &TileContext,
    sums: &mut [&mut [Vec4]],
    weight: &mut [f32],
    shininess: Option<&mut [Vec2]>,
    height: Option<&mut [Vec2]>,
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if tile.wide {
        // SAFETY: `wide` is set only where the CPU has AVX2 and FMA (`wide_instructions`),
        // every feature `avx2::base_tile` is compiled for.
        return unsafe { avx2::base_tile(painting, tile, sums, weight, shininess, height) };
    }
    base_tile_portable(painting, tile, sums, weight, shininess, height)
}

/// [`base_tile`]'s body, inlined into its portable and its AVX2 build.
#[inline(always)]
fn base_tile_portable(
    painting: &Prepared,
    tile: &TileContext,
    sums: &mut [&mut [Vec4]],
    weight: &mut [f32],
    shininess: Option<&mut [Vec2]>,
    height: Option<&mut [Vec2]>,
) -> usize {
    let per = tile.per_texel;
    let inv = 1.0 / per as f32;
    let mut shininess = shininess;
    let mut height = height;
    let mut samples: Vec<Vec4> = vec![Vec4::ZERO; painting.shades.len()];
    let mut painted_texels = 0;
    let mut sights = Vec::with_capacity(SIGHT_BATCH_TEXELS * per);
    for (k, texel) in tile.texels.iter().enumerate() {
        let in_batch = k % SIGHT_BATCH_TEXELS;
        if in_batch == 0 {
            batch_sights(painting, tile, k, &mut sights);
            for ahead in 0..PREFETCH_TEXELS {
                prefetch_shades(painting, &sights, ahead * per, per);
            }
        }
        prefetch_shades(painting, &sights, (in_batch + PREFETCH_TEXELS) * per, per);
        // The sums are read in order, but among the shade rows the loop now asks for,
        // the hardware's own prefetch of them no longer kept up.
        for level in sums.iter() {
            if let Some(sum) = level.get(k + PREFETCH_TEXELS) {
                crate::sampling::prefetch_line(sum);
            }
        }
        if !painting.accept[texel.triangle as usize] {
            continue;
        }
        let footprint_world = tile.frames.size[texel.triangle as usize] / tile.edge as f32;
        let mut painted = false;
        for sight in &sights[in_batch * per..(in_batch + 1) * per] {
            let Some(sight) = sight else {
                continue;
            };
            let footprint = footprint_world / sight.pixel.max(f32::MIN_POSITIVE);
            let taps = GridTaps::new(sight, painting.grid);
            let mask = painting.mask_weight(sight, &taps, footprint, tile.max_angle) * inv;
            if mask <= 0.0 {
                continue;
            }
            for (s, (_, image)) in samples.iter_mut().zip(&painting.shades) {
                *s = image.sample_with(sight, &taps, footprint);
            }
            let mut sample_painted = false;
            for (level, rule) in sums.iter_mut().zip(tile.rules) {
                let value = rule.apply(&samples) * mask;
                sample_painted |= value.w > 0.0;
                level[k] += value;
            }
            if !sample_painted {
                continue;
            }
            painted = true;
            weight[k] += mask;
            if let Some(shininess) = shininess.as_deref_mut() {
                // Paintings without a shininess image contribute the default.
                let value = painting
                    .shininess
                    .as_ref()
                    .map_or(tile.default_shininess, |s| {
                        s.sample_with(sight, &taps, footprint).x
                    });
                shininess[k] += Vec2::new(mask * value, mask);
            }
            if let (Some(bump), Some(height)) = (&painting.bump, height.as_deref_mut()) {
                // Only paintings with a bump image say anything about height.
                let value = bump.sample_with(sight, &taps, footprint).x;
                height[k] += Vec2::new(mask * value, mask);
            }
        }
        painted_texels += painted as usize;
    }
    painted_texels
}

/// How many texels ahead of the one it resamples the base tile loop asks for the pixels
/// of their sights ([`prefetch_shades`]) and for their sums. On the 512² demo bake,
/// sixteen alternating bench runs: bake stage 0.182 → 0.172 s, 0.330 → 0.310 core-s
/// (medians); the shade images' prefetch alone moved the wait to the sums.
const PREFETCH_TEXELS: usize = 8;

/// Prefetches the shade images' pixels for the sights `sights[first..first + count]`
/// (those present).
#[inline(always)]
fn prefetch_shades(painting: &Prepared, sights: &[Option<Sight>], first: usize, count: usize) {
    for sight in sights.iter().skip(first).take(count).flatten() {
        let index = GridTaps::top_left(sight.uv, painting.grid);
        for (_, image) in &painting.shades {
            image.prefetch(index);
        }
    }
}

/// Texels per batch of sights: the sights of a batch's sample points are made together,
/// eight at a time ([`crate::visibility::ViewVisibility::sights_into`]), before its
/// texels are resampled.
const SIGHT_BATCH_TEXELS: usize = 64;

/// The sights of the sample points of the batch of texels that starts at texel `first`.
#[inline(always)]
fn batch_sights(
    painting: &Prepared,
    tile: &TileContext,
    first: usize,
    out: &mut Vec<Option<Sight>>,
) {
    let per = tile.per_texel;
    let end = (first + SIGHT_BATCH_TEXELS).min(tile.texels.len());
    painting.visibility.sights_into(
        tile.bvh,
        tile.geometry,
        &tile.samples[first * per..end * per],
        &painting.accept,
        out,
    );
}

/// Whether the tile loops may run their AVX2 build here: `allowed`
/// ([`super::BakeOptions::wide_instructions`]) and a CPU with AVX2 and FMA.
pub(super) fn wide_instructions(allowed: bool) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        allowed
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = allowed;
        false
    }
}

/// The name of the tile loops' build that runs here with `allowed`, for reports.
pub(super) fn instructions_name(allowed: bool) -> &'static str {
    if wide_instructions(allowed) {
        "avx2+fma"
    } else {
        "portable"
    }
}

/// The tile loops compiled for AVX2 and FMA (Intel CPUs since 2013, AMD since 2015; the release build
/// itself targets every x86-64). Their bodies are the portable ones, inlined: the same
/// operations in the same order, in VEX-encoded code with three-operand instructions and
/// fewer register moves, and the same sums to the bit. The compiler never fuses a multiply
/// and an add on its own (Rust allows no such contraction), and the vectorised loops it
/// may make do not reorder float sums, so the instruction set cannot change a result;
/// `bake::stream`'s test `wide_instructions_change_no_bit` holds the two builds to that.
/// Measured on the 2048² demo bake, five alternating runs: 8% less CPU in the bake stage
/// (4.18 → 3.84 core-seconds, median); a whole build for this CPU (`target-cpu=native`)
/// gained about the same.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn base_tile(
        painting: &Prepared,
        tile: &TileContext,
        sums: &mut [&mut [Vec4]],
        weight: &mut [f32],
        shininess: Option<&mut [Vec2]>,
        height: Option<&mut [Vec2]>,
    ) -> usize {
        base_tile_portable(painting, tile, sums, weight, shininess, height)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn view_tile(
        painting: &Prepared,
        tile: &TileContext,
        mask_out: &mut SparseRun<f32>,
        values_out: &mut [SparseRun<Vec4>],
    ) -> usize {
        view_tile_portable(painting, tile, mask_out, values_out)
    }
}
