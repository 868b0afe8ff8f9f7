//! Linear-light RGBA images, sRGB transfer functions and bilinear sampling.
//!
//! SPEC "Conventions": 8-bit images are sRGB-encoded colour and EXR is linear; every
//! blend and interpolation happens in linear light. Images are held as linear `f32` RGBA
//! with **premultiplied** alpha, so that bilinear filtering never mixes in the colour of
//! unpainted (alpha 0) pixels. Masks and other data images are decoded without the sRGB
//! curve, because their values are weights, not colours (see docs/conventions.md).

use std::path::Path;

use glam::{Vec2, Vec4};

use crate::error::{Error, Result};

/// The largest magnitude accepted in a float (EXR, HDR) image: the largest half-float,
/// which is what most EXR paintings are stored as. Finite values near `f32::MAX` are
/// refused because the bake sums them (blending, gutter dilation, mip filtering) and the
/// sums would overflow to infinity; no painting needs colours beyond this.
pub const MAX_FLOAT_VALUE: f32 = 65504.0;

/// A linear-light RGBA image with premultiplied alpha, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Vec4>,
}

/// How 8-bit channels are to be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Colour: 8-bit RGB is sRGB-encoded (alpha is always linear).
    Srgb,
    /// Data such as masks, heights or exponents: values are linear in [0,1].
    Linear,
}

/// The sRGB decoding curve (IEC 61966-2-1).
#[inline]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The sRGB encoding curve (IEC 61966-2-1).
#[inline]
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.0031308 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// Encodes a linear value as an 8-bit sRGB channel, rounding to nearest.
#[inline]
pub fn linear_to_srgb8(c: f32) -> u8 {
    Srgb8Encoder::new().encode(c)
}

/// [`linear_to_srgb8`] with its tables fetched once, for loops over many channels.
#[derive(Clone, Copy)]
pub struct Srgb8Encoder(&'static Srgb8Encoding);

impl Default for Srgb8Encoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Srgb8Encoder {
    pub fn new() -> Self {
        Srgb8Encoder(srgb8_encoding())
    }

    /// The 8-bit sRGB code of linear `c`, rounded to nearest.
    #[inline]
    pub fn encode(self, c: f32) -> u8 {
        // NaN, everything at or below 0 and everything below the first threshold encode
        // as 0, as the threshold search does.
        if c.is_nan() || c < SRGB8_LOWEST {
            return 0;
        }
        if c >= 1.0 {
            return 255;
        }
        // Positive floats order as their bits do, so the bits above the mantissa's top
        // eight name the bucket: 256 per octave, each narrower than the gap between two
        // thresholds, so one comparison finishes the code.
        let bucket = (c.to_bits() - SRGB8_LOWEST.to_bits()) >> SRGB8_BUCKET_SHIFT;
        let s = self.0.start[bucket as usize] as usize;
        (s + (self.0.thresholds[s] <= c) as usize) as u8
    }
}

/// Below this every linear value encodes as 0: 2⁻¹³, under the first threshold (1.5e-4).
const SRGB8_LOWEST: f32 = 1.0 / 8192.0;
/// Mantissa bits below a bucket: 23 - 8 leaves 256 buckets per octave.
const SRGB8_BUCKET_SHIFT: u32 = 15;
/// The buckets of [2⁻¹³, 1): thirteen octaves.
const SRGB8_BUCKETS: usize =
    ((1.0f32.to_bits() - SRGB8_LOWEST.to_bits()) >> SRGB8_BUCKET_SHIFT) as usize;

/// The tables of [`linear_to_srgb8`]: the linear values halfway between consecutive 8-bit
/// codes, and per bucket of the float bits the code at its start. A bucket is 1/256 of an
/// octave wide, under the smallest relative gap between two thresholds (0.9%, near 1), so
/// it holds at most one threshold (the table's construction checks this): encoding is two
/// table reads and one comparison instead of a `powf`, or a search, per channel (export
/// encodes every atlas texel, and the demo every pixel of its truth paintings).
struct Srgb8Encoding {
    /// The 255 thresholds, then an infinity so that code 255's step reads no further.
    thresholds: [f32; 256],
    start: [u8; SRGB8_BUCKETS],
}

fn srgb8_encoding() -> &'static Srgb8Encoding {
    static TABLE: std::sync::OnceLock<Srgb8Encoding> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let thresholds: [f32; 256] = std::array::from_fn(|k| {
            if k < 255 {
                srgb_to_linear((k as f32 + 0.5) / 255.0)
            } else {
                f32::INFINITY
            }
        });
        let below = |bits: u32| thresholds.partition_point(|&t| t <= f32::from_bits(bits));
        let start = std::array::from_fn(|i| {
            let first = SRGB8_LOWEST.to_bits() + ((i as u32) << SRGB8_BUCKET_SHIFT);
            let last = first + (1 << SRGB8_BUCKET_SHIFT) - 1;
            assert!(
                below(last) - below(first) <= 1,
                "two thresholds in bucket {i}"
            );
            below(first) as u8
        });
        assert!(thresholds[0] > SRGB8_LOWEST);
        Srgb8Encoding { thresholds, start }
    })
}

/// Three sRGB bytes per texel of linear `texels` ([`linear_to_srgb8`] of each channel;
/// alpha dropped), what an RGB PNG of them holds. Written into a buffer of the final size,
/// three bytes at a time (a `flat_map` collect does not know its length, and pushing checks
/// the capacity per texel), in parallel rows of `row` texels: an 8192² atlas is 67M texels.
pub fn srgb8_bytes(texels: &[impl Rgba], row: usize) -> Vec<u8> {
    use rayon::prelude::*;
    let srgb = Srgb8Encoder::new();
    let mut bytes = vec![0u8; texels.len() * 3];
    let row = row.max(1);
    bytes
        .par_chunks_mut(row * 3)
        .zip(texels.par_chunks(row))
        .with_min_len(16)
        .for_each(|(out, texels)| {
            for (out, t) in out.chunks_exact_mut(3).zip(texels) {
                let t = t.rgba();
                out.copy_from_slice(&[srgb.encode(t.x), srgb.encode(t.y), srgb.encode(t.z)]);
            }
        });
    bytes
}

/// The reference for [`linear_to_srgb8`]: a binary search of the same thresholds.
#[cfg(test)]
pub(crate) fn linear_to_srgb8_search(c: f32) -> u8 {
    srgb8_encoding().thresholds[..255].partition_point(|&t| t <= c) as u8
}

/// The linear value of an 8-bit sRGB code ([`srgb_to_linear`] of `code / 255`).
#[inline]
pub fn srgb8_to_linear(code: u8) -> f32 {
    srgb8_table()[code as usize]
}

/// A table for decoding 8-bit sRGB, so decoding does not call `powf` per pixel.
fn srgb8_table() -> &'static [f32; 256] {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

impl LinearImage {
    /// The image `levels` mip levels down: [`Self::half`] applied that many times (a copy
    /// for none; otherwise the image itself is never copied).
    pub fn reduced(&self, levels: u32) -> LinearImage {
        if levels == 0 {
            return self.clone();
        }
        let mut image = self.half();
        for _ in 1..levels {
            image = image.half();
        }
        image
    }

    /// The next mip level: each pixel the mean of a 2×2 block (halved sides, at least 1;
    /// a 1-pixel side reduces to itself).
    pub fn half(&self) -> LinearImage {
        let (w, h) = ((self.width / 2).max(1), (self.height / 2).max(1));
        let mut next = LinearImage::filled(w, h, Vec4::ZERO);
        for y in 0..h {
            for x in 0..w {
                let (x0, y0) = ((2 * x).min(self.width - 1), (2 * y).min(self.height - 1));
                let (x1, y1) = (
                    (2 * x + 1).min(self.width - 1),
                    (2 * y + 1).min(self.height - 1),
                );
                next.pixels[(y * w + x) as usize] =
                    (self.get(x0, y0) + self.get(x1, y0) + self.get(x0, y1) + self.get(x1, y1))
                        * 0.25;
            }
        }
        next
    }

    /// A uniform image.
    pub fn filled(width: u32, height: u32, value: Vec4) -> Self {
        LinearImage {
            width,
            height,
            pixels: vec![value; width as usize * height as usize],
        }
    }

    pub fn aspect(&self) -> f32 {
        self.width as f32 / self.height as f32
    }

    #[inline]
    pub fn get(&self, x: u32, y: u32) -> Vec4 {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Decodes PNG, JPEG or EXR bytes. `path` is only used in messages. The size is read
    /// from the header and checked against [`crate::limits::check_image_size`] before any
    /// pixel is allocated. NaN, infinite and absurdly large values (possible in EXR) are
    /// refused, because they would poison every blend.
    pub fn decode(bytes: &[u8], path: &Path, encoding: Encoding) -> Result<Self> {
        let image_error = |message: String| Error::Image {
            file: path.to_path_buf(),
            message,
        };
        let format = image::guess_format(bytes)
            .map_err(|e| image_error(format!("unknown image format: {e}")))?;
        // The size from the header first: a small file may claim a huge image (a
        // "decompression bomb"), which must be refused before its pixels are allocated.
        let reader = || image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
        let (width, height) = reader()
            .into_dimensions()
            .map_err(|e| image_error(format!("cannot decode image: {e}")))?;
        crate::limits::check_image_size(width, height).map_err(image_error)?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(crate::limits::MAX_IMAGE_SIDE);
        limits.max_image_height = Some(crate::limits::MAX_IMAGE_SIDE);
        // Room for the decoder's own buffer of the largest accepted image in 32-bit
        // float RGBA; the header check above already bounds the size.
        limits.max_alloc = Some(crate::limits::MAX_IMAGE_PIXELS * 16 + (64 << 20));
        let mut reader = reader();
        reader.limits(limits);
        let decoded = reader
            .decode()
            .map_err(|e| image_error(format!("cannot decode image: {e}")))?;
        if (decoded.width(), decoded.height()) != (width, height) {
            return Err(image_error(format!(
                "the header says {width}x{height} but the image decodes as {}x{}",
                decoded.width(),
                decoded.height()
            )));
        }
        let count = width as usize * height as usize;
        let mut pixels: Vec<Vec4> = Vec::new();
        pixels.try_reserve_exact(count).map_err(|_| {
            image_error(format!(
                "out of memory for the {width}x{height} image's {} of linear pixels",
                crate::limits::human_bytes(count as u64 * 16)
            ))
        })?;
        let is_float = matches!(
            format,
            image::ImageFormat::OpenExr | image::ImageFormat::Hdr
        );
        if is_float {
            let rgba = decoded.into_rgba32f();
            if rgba.as_raw().iter().any(|v| !v.is_finite()) {
                return Err(image_error("the image holds NaN or infinite values".into()));
            }
            if let Some(v) = rgba.as_raw().iter().find(|v| v.abs() > MAX_FLOAT_VALUE) {
                return Err(image_error(format!(
                    "the image holds the value {v:e}, beyond ±{MAX_FLOAT_VALUE} (the half-float range); \
                     blending such values overflows to infinity"
                )));
            }
            pixels.extend(
                rgba.pixels()
                    .map(|p| premultiplied([p[0], p[1], p[2]], p[3].clamp(0.0, 1.0))),
            );
        } else if decoded.color().bytes_per_pixel() == decoded.color().channel_count() {
            // 8-bit images read straight through the table; widening them to 16 bits
            // first, as below, was a second copy of every image. The pixels are the same
            // to the bit: v / 255 and 257v / 65535 are one real number, which division
            // rounds to one float.
            let table = srgb8_table();
            let channel = |v: u8| match encoding {
                Encoding::Linear => v as f32 / 255.0,
                Encoding::Srgb => table[v as usize],
            };
            // RGB and RGBA images are read from the decoder's own buffer, without a
            // widened RGBA copy; the raw bytes in exact chunks let `extend` write the
            // pre-sized vector without a capacity check per pixel. Without an alpha channel
            // alpha is 1, as 255 / 255 is.
            let mut extend = |raw: &[u8], stride: usize| {
                pixels.extend(raw.chunks_exact(stride).map(|p| {
                    let a = if stride == 4 {
                        p[3] as f32 / 255.0
                    } else {
                        1.0
                    };
                    premultiplied([channel(p[0]), channel(p[1]), channel(p[2])], a)
                }))
            };
            match decoded {
                image::DynamicImage::ImageRgb8(rgb) => extend(rgb.as_raw(), 3),
                image::DynamicImage::ImageRgba8(rgba) => extend(rgba.as_raw(), 4),
                other => extend(other.into_rgba8().as_raw(), 4),
            }
        } else {
            let table = srgb8_table();
            // 16-bit PNGs keep their precision; the sRGB curve is then evaluated directly.
            let rgba = decoded.into_rgba16();
            pixels.extend(rgba.pixels().map(|p| {
                let a = p[3] as f32 / 65535.0;
                let channel = |v: u16| match encoding {
                    Encoding::Linear => v as f32 / 65535.0,
                    Encoding::Srgb if v.is_multiple_of(257) => table[(v / 257) as usize],
                    Encoding::Srgb => srgb_to_linear(v as f32 / 65535.0),
                };
                premultiplied([channel(p[0]), channel(p[1]), channel(p[2])], a)
            }));
        }
        Ok(LinearImage {
            width,
            height,
            pixels,
        })
    }

    /// The four pixels bilinear filtering reads at normalised coordinates `uv` ((0,0) the
    /// top-left corner; pixel centres at (i + 0.5)/width), with their weights, clamped to
    /// the edge; in the order top-left, top-right, bottom-left, bottom-right.
    #[inline]
    pub fn bilinear_taps(&self, uv: Vec2) -> [(u32, u32, f32); 4] {
        bilinear_taps(self.width, self.height, uv)
    }

    /// Bilinear sample at normalised coordinates `uv`, with edge clamping.
    #[inline]
    pub fn sample_bilinear(&self, uv: Vec2) -> Vec4 {
        self.bilinear_taps(uv)
            .iter()
            .map(|&(x, y, w)| self.get(x, y) * w)
            .sum()
    }

    /// Bilinear sample using only the taps whose bit is set in `taps` (bit 0 top-left, 1
    /// top-right, 2 bottom-left, 3 bottom-right), renormalised over their weights. With
    /// all four bits it equals [`LinearImage::sample_bilinear`]; with none it is zero.
    #[inline]
    pub fn sample_bilinear_taps(&self, uv: Vec2, taps: u8) -> Vec4 {
        let mut sum = Vec4::ZERO;
        let mut weight = 0.0;
        for (bit, (x, y, w)) in self.bilinear_taps(uv).into_iter().enumerate() {
            if taps & (1 << bit) != 0 {
                sum += self.get(x, y) * w;
                weight += w;
            }
        }
        if weight > 0.0 {
            sum / weight
        } else {
            Vec4::ZERO
        }
    }

    /// Straight (un-premultiplied) RGB and alpha of a pixel.
    pub fn straight(&self, x: u32, y: u32) -> (glam::Vec3, f32) {
        unpremultiply(self.get(x, y))
    }
}

/// A straight colour and its alpha as a premultiplied pixel: what every decoded format
/// becomes.
#[inline]
fn premultiplied(rgb: [f32; 3], alpha: f32) -> Vec4 {
    Vec4::new(rgb[0] * alpha, rgb[1] * alpha, rgb[2] * alpha, alpha)
}

/// A texel that the colour encoders (PNG, EXR, KTX2) write as four channels: a
/// premultiplied or normal-map `Vec4` as it is, an opaque colour atlas's `Vec3` with
/// alpha 1 (the colour atlases do not store their alpha, which is 1 everywhere).
pub trait Rgba: Copy + Send + Sync {
    fn rgba(self) -> Vec4;
}

impl Rgba for Vec4 {
    #[inline]
    fn rgba(self) -> Vec4 {
        self
    }
}

impl Rgba for glam::Vec3 {
    #[inline]
    fn rgba(self) -> Vec4 {
        self.extend(1.0)
    }
}

/// Opaque grey texels of single-channel values (each value in R, G and B, alpha 1): how
/// scalar atlases (height, weight, masks) go through the colour encoders.
pub fn grey_texels(values: &[f32]) -> Vec<Vec4> {
    values.iter().map(|&v| Vec4::new(v, v, v, 1.0)).collect()
}

/// `x.floor()` for the finite values of pixel coordinates (|x| < 2³¹), without the libm
/// call that `floor` is on x86-64 before SSE4.1: truncation, one step down for negative
/// fractions. Every bilinear tap of the bake computes two (it was 2% of the bake).
#[inline]
pub fn floor_fast(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

/// `x.floor()` for every float, without the libm call: from 2²³ on every float is an
/// integer already (as are infinities, and NaN stays NaN), and below it truncation through
/// `i32` is exact. Placing a triangle on a pixel grid takes four of these; as libm calls
/// they were most of a small mip level's first-hit buffer (issue 14).
#[inline]
pub fn floor_exact(x: f32) -> f32 {
    if x.abs() < 8_388_608.0 {
        floor_fast(x)
    } else {
        x
    }
}

/// `x.ceil()` for every float, as [`floor_exact`] of the negation.
#[inline]
pub fn ceil_exact(x: f32) -> f32 {
    -floor_exact(-x)
}

/// [`LinearImage::bilinear_taps`] for any `width`×`height` pixel grid.
#[inline]
pub fn bilinear_taps(width: u32, height: u32, uv: Vec2) -> [(u32, u32, f32); 4] {
    let x = uv.x * width as f32 - 0.5;
    let y = uv.y * height as f32 - 0.5;

    let (x0f, y0f) = (floor_fast(x), floor_fast(y));
    let (fx, fy) = (x - x0f, y - y0f);
    let max_x = width as i32 - 1;
    let max_y = height as i32 - 1;
    let x0 = (x0f as i32).clamp(0, max_x) as u32;
    let x1 = (x0f as i32 + 1).clamp(0, max_x) as u32;
    let y0 = (y0f as i32).clamp(0, max_y) as u32;
    let y1 = (y0f as i32 + 1).clamp(0, max_y) as u32;
    [
        (x0, y0, (1.0 - fx) * (1.0 - fy)),
        (x1, y0, fx * (1.0 - fy)),
        (x0, y1, (1.0 - fx) * fy),
        (x1, y1, fx * fy),
    ]
}

/// Splits a premultiplied value into straight colour and alpha (black where alpha is 0).
#[inline]
pub fn unpremultiply(v: Vec4) -> (glam::Vec3, f32) {
    if v.w > 0.0 {
        (v.truncate() / v.w, v.w)
    } else {
        (glam::Vec3::ZERO, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An 8-bit PNG decodes to the very pixels of the same image widened to 16 bits (the
    /// 8-bit path reads the table directly), in every channel layout and both encodings.
    #[test]
    fn eight_bit_images_decode_as_their_sixteen_bit_widening() {
        use image::{ColorType, ImageEncoder, codecs::png::PngEncoder};
        let (w, h) = (16u32, 16u32);
        let png = |bytes: &[u8], colour: ColorType| {
            let mut out = Vec::new();
            PngEncoder::new(&mut out)
                .write_image(bytes, w, h, colour.into())
                .unwrap();
            out
        };
        for (narrow, wide, channels) in [
            (ColorType::L8, ColorType::L16, 1),
            (ColorType::La8, ColorType::La16, 2),
            (ColorType::Rgb8, ColorType::Rgb16, 3),
            (ColorType::Rgba8, ColorType::Rgba16, 4),
        ] {
            // Every byte value in every channel, alpha included.
            let bytes: Vec<u8> = (0..w * h * channels)
                .map(|i| (i * 37 % 256) as u8)
                .collect();
            // The encoder takes 16-bit samples in native byte order.
            let widened: Vec<u8> = bytes
                .iter()
                .flat_map(|&v| (v as u16 * 257).to_ne_bytes())
                .collect();
            for encoding in [Encoding::Srgb, Encoding::Linear] {
                let path = Path::new("test.png");
                let a = LinearImage::decode(&png(&bytes, narrow), path, encoding).unwrap();
                let b = LinearImage::decode(&png(&widened, wide), path, encoding).unwrap();
                let bits = |i: &LinearImage| -> Vec<[u32; 4]> {
                    i.pixels
                        .iter()
                        .map(|p| p.to_array().map(f32::to_bits))
                        .collect()
                };
                assert_eq!(bits(&a), bits(&b), "{narrow:?} {encoding:?}");
            }
        }
    }

    /// Every float of [-4096, 4096] near an integer (±64 ulps, where truncation and
    /// flooring part ways if anywhere) and a sweep of the values between.
    #[test]
    fn floor_fast_is_floor_on_pixel_coordinates() {
        let check = |x: f32| {
            assert_eq!(
                floor_fast(x).to_bits() | 0x8000_0000,
                x.floor().to_bits() | 0x8000_0000,
                "{x}"
            );
        };
        for k in -4096..=4096 {
            let base = k as f32;
            let mut up = base;
            let mut down = base;
            for _ in 0..64 {
                check(up);
                check(down);
                up = up.next_up();
                down = down.next_down();
            }
        }
        let mut x = -4096.0f32;
        while x < 4096.0 {
            check(x);
            x += 0.0137;
        }
    }

    /// Floats near every integer up to 2²⁴ in steps that reach each binade's ends, near
    /// 2²³ (where the rule changes) and at the largest floats, infinities and NaN.
    #[test]
    fn exact_floor_and_ceil_are_floor_and_ceil_everywhere() {
        let check = |x: f32| {
            let same = |a: f32, b: f32| {
                a.to_bits() | 0x8000_0000 == b.to_bits() | 0x8000_0000 || (a.is_nan() && b.is_nan())
            };
            assert!(same(floor_exact(x), x.floor()), "floor {x:e}");
            assert!(same(ceil_exact(x), x.ceil()), "ceil {x:e}");
        };
        let mut base = 0.5f32;
        while base < 3.4e38 {
            for sign in [1.0f32, -1.0] {
                let mut up = base * sign;
                let mut down = base * sign;
                for _ in 0..64 {
                    check(up);
                    check(down);
                    up = up.next_up();
                    down = down.next_down();
                }
            }
            base *= 1.5;
        }
        for x in [
            8_388_608.0f32,
            16_777_216.0,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            0.0,
            -0.0,
        ] {
            check(x);
        }
    }

    #[test]
    fn srgb8_encoding_agrees_with_the_threshold_search() {
        // Every code boundary to within 64 ulps either side, where a wrong start or a
        // missing step would show, then a sweep through every third float of [0,1].
        let mut checked = 0u64;
        let mut check = |c: f32| {
            assert_eq!(linear_to_srgb8(c), linear_to_srgb8_search(c), "at {c:e}");
            checked += 1;
        };
        for &t in &srgb8_encoding().thresholds[..255] {
            for d in -64i32..=64 {
                check(f32::from_bits((t.to_bits() as i32 + d) as u32));
            }
        }
        for bits in (0..=1.0f32.to_bits()).step_by(3) {
            check(f32::from_bits(bits));
        }
        for c in [-1.0, -0.0, 1.5, f32::INFINITY, f32::NAN] {
            check(c);
        }
        assert!(checked > 350_000_000);
    }

    #[test]
    fn srgb_round_trips_every_8bit_value() {
        for i in 0..=255u8 {
            let linear = srgb_to_linear(i as f32 / 255.0);
            assert_eq!(linear_to_srgb8(linear), i);
        }
    }

    #[test]
    fn bilinear_hits_pixel_centres_and_interpolates_between() {
        let mut img = LinearImage::filled(2, 1, Vec4::ZERO);
        img.pixels[1] = Vec4::ONE;
        assert_eq!(img.sample_bilinear(Vec2::new(0.25, 0.5)), Vec4::ZERO);
        assert_eq!(img.sample_bilinear(Vec2::new(0.75, 0.5)), Vec4::ONE);
        assert!((img.sample_bilinear(Vec2::new(0.5, 0.5)) - Vec4::splat(0.5)).length() < 1e-6);
        // Outside the image the edge pixel is repeated, never garbage.
        assert_eq!(img.sample_bilinear(Vec2::new(-1.0, 3.0)), Vec4::ZERO);
    }
}

/// A full mip chain, level 0 first, each level half the size (rounded down, at least 1)
/// of the one above by 2x2 box filtering, as GPUs generate them for the same texture.
#[derive(Clone, Debug)]
pub struct MipChain {
    pub levels: Vec<LinearImage>,
}

impl MipChain {
    /// The automatic chain: 2×2 box reductions of `base` down to 1×1 (what a GPU's
    /// generateMipmap does, so the CPU renderer sees what a viewer shows).
    pub fn new(base: LinearImage) -> Self {
        let mut levels = vec![base];
        loop {
            let top = levels.last().expect("at least the base level");
            if top.width == 1 && top.height == 1 {
                break;
            }
            let next = top.half();
            levels.push(next);
        }
        MipChain { levels }
    }

    /// A chain whose levels are given (hand-painted or coverage-weighted ones from the
    /// file); finished with box reductions when it stops before 1×1.
    pub fn from_levels(mut levels: Vec<LinearImage>) -> Self {
        assert!(!levels.is_empty(), "a chain has a base level");
        loop {
            let top = levels.last().expect("at least the base level");
            if top.width == 1 && top.height == 1 {
                break;
            }
            let next = top.half();
            levels.push(next);
        }
        MipChain { levels }
    }

    /// Trilinear sample at level of detail `lod` (0 = base; clamped to the chain).
    pub fn sample(&self, uv: Vec2, lod: f32) -> Vec4 {
        let max = (self.levels.len() - 1) as f32;
        let lod = lod.clamp(0.0, max);
        let lower = lod.floor() as usize;
        let upper = (lower + 1).min(self.levels.len() - 1);
        let f = lod - lower as f32;
        let a = self.levels[lower].sample_bilinear(uv);
        if f == 0.0 || upper == lower {
            a
        } else {
            a.lerp(self.levels[upper].sample_bilinear(uv), f)
        }
    }
}
