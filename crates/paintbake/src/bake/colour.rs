//! How a finished colour atlas is held until it is written: as linear floats, or as the
//! 8-bit sRGB bytes its PNG is encoded from.
//!
//! A PNG of a colour atlas is encoded from its 8-bit sRGB copy, so a bake whose only
//! colour outputs are PNGs loses nothing by keeping that copy alone: 3 bytes a texel
//! instead of 12. At 8192² the scale scene's five colour atlases and their mip levels are
//! 5.0 GiB as floats and 1.25 GiB as bytes ([`super::BakeOptions::compact_colour`]).
//! Outputs that need more than 8 bits (EXR, KTX2's full mip chains, MToon's fit) are
//! made from floats; the command line asks for compact atlases only when none of them is
//! written.

use std::borrow::Cow;

use glam::Vec3;

use crate::imaging::{srgb8_bytes, srgb8_to_linear};

/// The texels of one colour atlas (or one of its mip levels), row-major.
#[derive(Clone, Debug, PartialEq)]
pub enum ColourTexels {
    /// Linear RGB.
    Linear(Vec<Vec3>),
    /// Three sRGB-encoded bytes per texel, rounded to nearest
    /// ([`crate::imaging::linear_to_srgb8`]): exactly what the PNG holds.
    Srgb8(Vec<u8>),
}

impl ColourTexels {
    /// The 8-bit form of linear `texels`, made in parallel rows of `row` texels.
    pub fn compact(texels: &[Vec3], row: usize) -> Self {
        ColourTexels::Srgb8(srgb8_bytes(texels, row))
    }

    /// Linear `texels` kept as they are, or made compact when `compact` asks for it.
    pub fn finished(texels: Vec<Vec3>, row: usize, compact: bool) -> Self {
        if compact {
            Self::compact(&texels, row)
        } else {
            ColourTexels::Linear(texels)
        }
    }

    /// Texels held.
    pub fn len(&self) -> usize {
        match self {
            ColourTexels::Linear(texels) => texels.len(),
            ColourTexels::Srgb8(bytes) => bytes.len() / 3,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Texel `i` as linear RGB (decoded from its bytes when compact).
    #[inline]
    pub fn get(&self, i: usize) -> Vec3 {
        match self {
            ColourTexels::Linear(texels) => texels[i],
            ColourTexels::Srgb8(bytes) => {
                let [r, g, b] = [bytes[3 * i], bytes[3 * i + 1], bytes[3 * i + 2]];
                Vec3::new(srgb8_to_linear(r), srgb8_to_linear(g), srgb8_to_linear(b))
            }
        }
    }

    /// Every texel as linear RGB: borrowed when held as floats, decoded otherwise.
    pub fn linear(&self) -> Cow<'_, [Vec3]> {
        match self {
            ColourTexels::Linear(texels) => Cow::Borrowed(texels),
            ColourTexels::Srgb8(_) => Cow::Owned((0..self.len()).map(|i| self.get(i)).collect()),
        }
    }

    /// The bytes a PNG of the atlas is encoded from: borrowed when compact, encoded
    /// otherwise.
    pub fn srgb8(&self, row: usize) -> Cow<'_, [u8]> {
        match self {
            ColourTexels::Linear(texels) => Cow::Owned(srgb8_bytes(texels, row)),
            ColourTexels::Srgb8(bytes) => Cow::Borrowed(bytes),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The compact form holds the very bytes the PNG encoder makes of the floats, and
    /// decodes to the sRGB codes' linear values.
    #[test]
    fn compact_texels_are_the_png_bytes() {
        let texels: Vec<Vec3> = (0..97)
            .map(|i| {
                let x = i as f32 / 96.0;
                Vec3::new(x, x * x, 1.0 - x)
            })
            .chain([Vec3::new(-0.5, f32::NAN, 7.0)])
            .collect();
        let linear = ColourTexels::Linear(texels.clone());
        let compact = ColourTexels::compact(&texels, 7);
        assert_eq!(compact.len(), texels.len());
        let expected: Vec<u8> = texels
            .iter()
            .flat_map(|t| [t.x, t.y, t.z].map(crate::imaging::linear_to_srgb8))
            .collect();
        assert_eq!(compact.srgb8(7), expected);
        assert_eq!(linear.srgb8(7), expected);
        for (i, t) in texels.iter().enumerate().take(97) {
            let back = compact.get(i);
            assert!(
                (back - *t).abs().max_element() < 0.01,
                "texel {i}: {back} from {t}"
            );
            assert_eq!(linear.get(i), *t);
        }
        assert_eq!(compact.get(97), Vec3::new(0.0, 0.0, 1.0));
        assert_eq!(compact.linear()[5], compact.get(5));
    }
}
