//! Writing the baked asset: the input document with the painted texture sets added
//! (SPEC "Output"), and atlases as PNG and EXR.
//!
//! The exporter never rebuilds the document. [`edit`] starts from the JSON exactly as the
//! artist's tool wrote it and adds, per painted material: its atlases as images and
//! textures named after the material and level, the `PAINTBAKE_painted_shading`
//! extension, the core `baseColorTexture` (the highest shade level, so plain viewers show
//! the lit painting) and `normalTexture` from bump maps; per primitive only what the atlas
//! forces: a generated TEXCOORD_n, TANGENT for a normal map, and where vertices were split
//! every attribute and morph target carried through the split. Nodes, skins, animations,
//! cameras, lights, extras and unknown extensions stay as they were, indices included.
//! [`lights`] converts the scene's lights to KHR_lights_punctual units, [`package`] lays
//! the result out as .glb or .gltf + files, and [`fixture`] writes meshes made in code.
//! Encoding is pure; [`crate::io`] does the atomic writes.

pub mod basisu;
pub mod edit;
pub mod fixture;
pub mod lights;
pub mod mtoon;
pub mod package;

use glam::{Vec3, Vec4};

use crate::error::{Error, Result};
use crate::imaging::Rgba;
use crate::scene::BlendMode;
use crate::shading::Light;

pub use crate::extension::{AssetExtras, EXTENSION, LightExtras, NamedCamera};
pub use edit::{PaintedMaterial, build};
pub use fixture::mesh_glb;

/// What goes into the exported file besides the atlases.
#[derive(Clone, Debug, Default)]
pub struct ExportSettings {
    pub blend: BlendMode,
    /// The default specular exponent (`shininessFactor`).
    pub shininess: f32,
    /// Scene lights, written as KHR_lights_punctual with paintbake's exact parameters
    /// (I_d, I_s, attenuation) in the light's `extras`.
    pub lights: Vec<Light>,
    /// The centre of the posed object, where the KHR intensities match the model
    /// ([`lights`]).
    pub centre: Vec3,
    /// I_a, written in the asset's `extras.paintbake.ambient`.
    pub ambient: Vec3,
    /// The painting cameras by name, in `extras.paintbake.cameras`, so `paintbake render
    /// --camera NAME` can look through them.
    pub cameras: Vec<NamedCamera>,
}

/// How hard the PNG encoder compresses. Measured on the demo's lit atlas (1024², RGB) on
/// one core: zlib level 6 (the `image` crate's default) 240 ms for 571 KB, level 3 52 ms
/// for 618 KB, level 1 18 ms for 854 KB, fdeflate 8 ms for 729 KB; level 9 956 ms for
/// 543 KB. Level 3 keeps the shipped files within 8% of level 6 at a fifth of the time.
/// (Those figures are miniz_oxide's; deflating through zlib-rs instead, as the crate now
/// does, halved the export of a 1024² bake, for files 1.2% larger.)
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PngCompression {
    /// For what ships: the atlases inside the baked asset (zlib level 3).
    #[default]
    Small,
    /// For working files that a person looks at or a later step reads: the demo's
    /// paintings and the inspection copies beside the EXR atlases (fdeflate).
    Fast,
}

/// Encodes a linear atlas as an 8-bit sRGB RGB PNG.
pub fn encode_png_srgb(texels: &[impl Rgba], width: u32, height: u32) -> Result<Vec<u8>> {
    encode_png_srgb_with(texels, width, height, PngCompression::Small)
}

/// [`encode_png_srgb`] at a chosen compression.
pub fn encode_png_srgb_with(
    texels: &[impl Rgba],
    width: u32,
    height: u32,
    compression: PngCompression,
) -> Result<Vec<u8>> {
    // In parallel rows: the export encodes an 8192² atlas while the other core may be
    // free.
    let rgb = crate::imaging::srgb8_bytes(texels, width as usize);
    encode_png_rgb8_with(&rgb, width, height, compression)
}

/// Encodes 8-bit RGB bytes (already sRGB-encoded) as a PNG.
pub fn encode_png_rgb8_with(
    rgb: &[u8],
    width: u32,
    height: u32,
    compression: PngCompression,
) -> Result<Vec<u8>> {
    encode_png_with(
        rgb,
        width,
        height,
        image::ExtendedColorType::Rgb8,
        compression,
    )
}

/// Encodes linear data in [0,1] (normal maps) as an 8-bit RGB PNG without the sRGB curve.
pub fn encode_png_linear(texels: &[Vec4], width: u32, height: u32) -> Result<Vec<u8>> {
    let mut rgb = Vec::with_capacity(texels.len() * 3);
    for t in texels {
        rgb.extend_from_slice(&[t.x, t.y, t.z].map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8));
    }
    encode_png(&rgb, width, height, image::ExtendedColorType::Rgb8)
}

/// Encodes single-channel linear values in [0,1] as an 8-bit grey PNG (no sRGB curve).
pub fn encode_png_grey(values: &[f32], width: u32, height: u32) -> Result<Vec<u8>> {
    encode_png_grey_with(values, width, height, PngCompression::Small)
}

/// [`encode_png_grey`] at a chosen compression.
pub fn encode_png_grey_with(
    values: &[f32],
    width: u32,
    height: u32,
    compression: PngCompression,
) -> Result<Vec<u8>> {
    let grey: Vec<u8> = values
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
        .collect();
    encode_png_with(
        &grey,
        width,
        height,
        image::ExtendedColorType::L8,
        compression,
    )
}

pub(crate) fn encode_png(
    data: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
) -> Result<Vec<u8>> {
    encode_png_with(data, width, height, color, PngCompression::Small)
}

fn encode_png_with(
    data: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
    compression: PngCompression,
) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let level = match compression {
        PngCompression::Small => CompressionType::Level(3),
        PngCompression::Fast => CompressionType::Fast,
    };
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, level, FilterType::Adaptive)
        .write_image(data, width, height, color)
        .map_err(|e| Error::invalid("png", e.to_string()))?;
    Ok(out)
}

/// Encodes linear RGBA floats as an OpenEXR file.
pub fn encode_exr(texels: &[impl Rgba], width: u32, height: u32) -> Result<Vec<u8>> {
    use exr::prelude::{AnyChannel, AnyChannels, Encoding, FlatSamples, Image, WritableImage};
    let (w, h) = (width as usize, height as usize);
    if texels.len() != w * h {
        return Err(Error::invalid(
            "exr",
            format!("{} texels for a {width}×{height} image", texels.len()),
        ));
    }
    // Uncompressed scan lines: the exr crate's default, RLE on 64² tiles, made the demo's
    // float atlases only 11% smaller (14.9 MB against 16.8 MB at 1024²) and was 8.7% of
    // `paintbake demo`'s core time. Every EXR reader reads either. The channels are handed
    // over as planes: the writer copies whole rows of them, where a per-pixel closure
    // took 30 ms per 1024² atlas. The planes are a copy of the atlas while it is encoded
    // (1 GiB at 8192²), as the encoded file is.
    let plane = |c: usize| FlatSamples::F32(texels.iter().map(|t| t.rgba()[c]).collect());
    let channels = AnyChannels::sort(
        ["R", "G", "B", "A"]
            .into_iter()
            .enumerate()
            .map(|(c, name)| AnyChannel::new(name, plane(c)))
            .collect(),
    );
    let mut out = std::io::Cursor::new(Vec::with_capacity(w * h * 16 + 1024));
    Image::from_encoded_channels((w, h), Encoding::UNCOMPRESSED, channels)
        .write()
        .non_parallel()
        .to_buffered(&mut out)
        .map_err(|e| Error::invalid("exr", e.to_string()))?;
    Ok(out.into_inner())
}

/// The coverage image: 1 where a painting covers the texel, 0 elsewhere.
pub fn coverage_values(baked: &crate::bake::Baked) -> Vec<f32> {
    baked
        .covered
        .iter()
        .map(|&c| if c { 1.0 } else { 0.0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The EXR writer stores every float as given, to the bit, in the channel it belongs
    /// to, and refuses a texel count that does not match the size.
    #[test]
    fn exr_atlases_read_back_bit_for_bit() {
        let (w, h) = (5u32, 3u32);
        let texels: Vec<Vec4> = (0..w * h)
            .map(|i| {
                let i = i as f32;
                Vec4::new(i * 0.1, -0.0, f32::MIN_POSITIVE / 4.0 + i, 1.0 - i * 0.01)
            })
            .collect();
        let bytes = encode_exr(&texels, w, h).unwrap();
        let read = image::load_from_memory_with_format(&bytes, image::ImageFormat::OpenExr)
            .unwrap()
            .into_rgba32f();
        assert_eq!((read.width(), read.height()), (w, h));
        for (texel, pixel) in texels.iter().zip(read.pixels()) {
            assert_eq!(
                texel.to_array().map(f32::to_bits),
                pixel.0.map(f32::to_bits)
            );
        }
        assert!(encode_exr(&texels[1..], w, h).is_err());
        // A three-lane colour atlas is written as the four-lane one with alpha 1.
        let rgb: Vec<glam::Vec3> = texels.iter().map(|t| t.truncate()).collect();
        let opaque: Vec<Vec4> = rgb.iter().map(|t| t.extend(1.0)).collect();
        assert_eq!(
            encode_exr(&rgb, w, h).unwrap(),
            encode_exr(&opaque, w, h).unwrap()
        );
        assert_eq!(
            encode_png_srgb(&rgb, w, h).unwrap(),
            encode_png_srgb(&opaque, w, h).unwrap()
        );
    }
}
