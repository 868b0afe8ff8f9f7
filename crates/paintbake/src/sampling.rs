//! Reading a painting at a texel: which filter turns the painting's pixels into the texel's
//! value (paper section 4.1, "the painting is projected onto the texture").
//!
//! A texel looks at the painting through a footprint: where the painting's pixels are
//! larger than the texel (the usual case, atlases are about as fine as the paintings), a
//! bilinear tap is the right reconstruction; where a texel covers many painting pixels
//! (a coarse atlas, or a surface far from the painting's camera), a bilinear tap aliases,
//! and the painting is read from its own mip chain at the level whose pixels match the
//! texel's projected size (the footprint filter, like a GPU's trilinear lookup). Nearest is
//! the cheap baseline the bench compares against. Every filter honours the sight's tap
//! mask at the painting's own resolution (the halo of [`crate::visibility`]), so no filter
//! mixes an occluder's colour into what lies behind it; coarser levels of the footprint
//! filter do mix neighbouring pixels, which is what filtering over the footprint means.

use glam::{Vec2, Vec4};

use crate::imaging::LinearImage;
use crate::visibility::Sight;

/// How painting pixels are filtered into a texel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PaintingFilter {
    /// The usable tap nearest the texel's projection.
    Nearest,
    /// Bilinear over the usable taps: the default (see README "Speed against accuracy").
    #[default]
    Bilinear,
    /// Trilinear from the painting's mip chain at the texel's projected size; bilinear
    /// where a texel is no larger than a painting pixel.
    Footprint,
}

impl PaintingFilter {
    pub const ALL: [PaintingFilter; 3] = [
        PaintingFilter::Nearest,
        PaintingFilter::Bilinear,
        PaintingFilter::Footprint,
    ];

    /// The name the CLI and CSV use.
    pub fn name(self) -> &'static str {
        match self {
            PaintingFilter::Nearest => "nearest",
            PaintingFilter::Bilinear => "bilinear",
            PaintingFilter::Footprint => "footprint",
        }
    }
}

/// One painting image ready to be read with a filter: the image and, for the footprint
/// filter, its 2×2 box reductions.
pub struct ImageSampler<'a> {
    base: &'a LinearImage,
    coarser: Vec<LinearImage>,
    filter: PaintingFilter,
    /// Whether the image has the view's pixel grid, so that the sight's tap mask applies.
    same_grid: bool,
    /// This image's pixels per view pixel (images of one painting differ in size, not
    /// aspect).
    scale: f32,
}

impl<'a> ImageSampler<'a> {
    /// `grid` is the view's pixel grid (the painting's largest image).
    pub fn new(image: &'a LinearImage, grid: (u32, u32), filter: PaintingFilter) -> Self {
        let mut coarser: Vec<LinearImage> = Vec::new();
        if filter == PaintingFilter::Footprint {
            loop {
                let top = coarser.last().unwrap_or(image);
                if top.width <= 1 && top.height <= 1 {
                    break;
                }
                let next = top.half();
                coarser.push(next);
            }
        }
        ImageSampler {
            base: image,
            coarser,
            filter,
            same_grid: (image.width, image.height) == grid,
            scale: image.height as f32 / grid.1.max(1) as f32,
        }
    }

    /// The image's value for a texel seen at `sight` whose footprint spans `footprint`
    /// view pixels.
    #[inline]
    pub fn sample(&self, sight: &Sight, footprint: f32) -> Vec4 {
        let taps = if self.same_grid {
            sight.taps
        } else {
            crate::visibility::ALL_TAPS
        };
        match self.filter {
            PaintingFilter::Nearest => nearest_tap(self.base, sight.uv, taps),
            PaintingFilter::Bilinear => self.base.sample_bilinear_taps(sight.uv, taps),
            PaintingFilter::Footprint => {
                let lod = (footprint * self.scale).max(1.0).log2();
                let level0 = self.base.sample_bilinear_taps(sight.uv, taps);
                if lod <= 0.0 || self.coarser.is_empty() {
                    return level0;
                }
                let lower = (lod.floor() as usize).min(self.coarser.len());
                let upper = (lower + 1).min(self.coarser.len());
                let f = (lod - lower as f32).clamp(0.0, 1.0);
                let at = |level: usize| {
                    if level == 0 {
                        level0
                    } else {
                        self.coarser[level - 1].sample_bilinear(sight.uv)
                    }
                };
                at(lower).lerp(at(upper), f)
            }
        }
    }
}

/// The usable bilinear taps of a sight on the view's pixel grid, with their weights
/// renormalised: computed once per sight and shared by every image of the painting that
/// has the view's grid (its shade images, usually also mask, bump and shininess).
#[derive(Clone, Copy, Debug)]
pub struct GridTaps {
    index: [u32; 4],
    weight: [f32; 4],
}

impl GridTaps {
    /// The index on a `grid` of pixels of the top-left tap of a sight at `uv` (as
    /// [`GridTaps::new`] finds it, for [`ImageSampler::prefetch`]).
    #[inline(always)]
    pub fn top_left(uv: Vec2, grid: (u32, u32)) -> usize {
        let [(x, y, _), ..] = crate::imaging::bilinear_taps(grid.0, grid.1, uv);
        y as usize * grid.0 as usize + x as usize
    }

    /// The taps of `sight` on a `grid` of pixels, as [`LinearImage::sample_bilinear_taps`]
    /// weighs them.
    #[inline]
    pub fn new(sight: &Sight, grid: (u32, u32)) -> Self {
        let mut index = [0u32; 4];
        let mut weight = [0f32; 4];
        let mut total = 0.0;
        for (bit, (x, y, w)) in crate::imaging::bilinear_taps(grid.0, grid.1, sight.uv)
            .into_iter()
            .enumerate()
        {
            index[bit] = y * grid.0 + x;
            if sight.taps & (1 << bit) != 0 {
                weight[bit] = w;
                total += w;
            }
        }
        if total > 0.0 {
            weight.iter_mut().for_each(|w| *w /= total);
        }
        GridTaps { index, weight }
    }
}

impl ImageSampler<'_> {
    /// [`ImageSampler::sample`] with the sight's taps computed once: the fast path of
    /// the default bilinear filter.
    #[inline(always)]
    pub fn sample_with(&self, sight: &Sight, taps: &GridTaps, footprint: f32) -> Vec4 {
        if self.same_grid && self.filter == PaintingFilter::Bilinear {
            let p = &self.base.pixels;
            p[taps.index[0] as usize] * taps.weight[0]
                + p[taps.index[1] as usize] * taps.weight[1]
                + p[taps.index[2] as usize] * taps.weight[2]
                + p[taps.index[3] as usize] * taps.weight[3]
        } else {
            self.sample(sight, footprint)
        }
    }
}

impl ImageSampler<'_> {
    /// Asks the CPU to fetch the two rows of pixels that [`ImageSampler::sample_with`]
    /// will read for a sight whose top-left tap on the view's grid is `index` (a pixel
    /// index, [`GridTaps::top_left`]). The resampling loop reads the paintings where the
    /// atlas's texels project, which is no order the hardware's prefetcher follows, and
    /// waited on those reads more than on anything else; a hint only, it changes no value.
    #[inline(always)]
    pub fn prefetch(&self, index: usize) {
        if !(self.same_grid && self.filter == PaintingFilter::Bilinear) {
            return;
        }
        let pixels = &self.base.pixels;
        let below = index + self.base.width as usize;
        for i in [index, below] {
            if let Some(pixel) = pixels.get(i) {
                prefetch_line(pixel);
            }
        }
    }
}

/// A prefetch hint for the cache line holding `value`.
#[inline(always)]
pub fn prefetch_line<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint that never faults, and the pointer comes from a
    // reference, so it is valid besides.
    unsafe {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>((value as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

/// The usable tap with the largest bilinear weight.
fn nearest_tap(image: &LinearImage, uv: Vec2, taps: u8) -> Vec4 {
    let mut best = (f32::NEG_INFINITY, Vec4::ZERO);
    for (bit, (x, y, w)) in image.bilinear_taps(uv).into_iter().enumerate() {
        if taps & (1 << bit) != 0 && w > best.0 {
            best = (w, image.get(x, y));
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::visibility::ALL_TAPS;

    fn checker(size: u32) -> LinearImage {
        let pixels = (0..size * size)
            .map(|i| Vec4::splat(((i % size + i / size) % 2) as f32))
            .collect();
        LinearImage {
            width: size,
            height: size,
            pixels,
        }
    }

    fn sight(uv: Vec2) -> Sight {
        Sight {
            uv,
            angle: 0.0,
            taps: ALL_TAPS,
            pixel: 1.0,
        }
    }

    #[test]
    fn shared_taps_sample_exactly_like_the_image() {
        let image = checker(8);
        let s = ImageSampler::new(&image, (8, 8), PaintingFilter::Bilinear);
        for (uv, taps) in [
            (Vec2::new(0.3, 0.7), ALL_TAPS),
            (Vec2::new(0.01, 0.99), ALL_TAPS),
            (Vec2::new(0.55, 0.42), 0b0110),
        ] {
            let sight = Sight { taps, ..sight(uv) };
            let shared = s.sample_with(&sight, &GridTaps::new(&sight, (8, 8)), 1.0);
            let direct = s.sample(&sight, 1.0);
            assert!(
                (shared - direct).abs().max_element() < 1e-6,
                "{uv}: {shared} vs {direct}"
            );
        }
    }

    #[test]
    fn nearest_picks_the_closest_usable_pixel() {
        let image = checker(8);
        let s = ImageSampler::new(&image, (8, 8), PaintingFilter::Nearest);
        // Pixel (2, 3) has the value (2 + 3) % 2 = 1; a point just right of its centre.
        let uv = Vec2::new(2.6 / 8.0, 3.5 / 8.0);
        assert_eq!(s.sample(&sight(uv), 1.0), Vec4::ONE);
        // Without the right-hand taps the left ones remain.
        let left_only = Sight {
            taps: 0b0101,
            ..sight(uv)
        };
        assert_eq!(s.sample(&left_only, 1.0), Vec4::ONE);
        let right_only = Sight {
            taps: 0b1010,
            ..sight(uv)
        };
        assert_eq!(s.sample(&right_only, 1.0), Vec4::ZERO);
    }

    #[test]
    fn the_footprint_filter_averages_large_footprints_and_keeps_small_ones() {
        let image = checker(64);
        let footprint = ImageSampler::new(&image, (64, 64), PaintingFilter::Footprint);
        let bilinear = ImageSampler::new(&image, (64, 64), PaintingFilter::Bilinear);
        let uv = Vec2::new(10.5 / 64.0, 20.5 / 64.0);
        // A texel no larger than a pixel reads the pixel itself, like bilinear.
        assert_eq!(
            footprint.sample(&sight(uv), 1.0),
            bilinear.sample(&sight(uv), 1.0)
        );
        // A texel eight pixels wide sees the checker's average, bilinear aliases to 0 or 1.
        let wide = footprint.sample(&sight(uv), 8.0);
        assert!((wide.x - 0.5).abs() < 1e-5, "footprint gave {wide}");
        let aliased = bilinear.sample(&sight(uv), 8.0).x;
        assert!(aliased == 0.0 || aliased == 1.0);
    }
}
