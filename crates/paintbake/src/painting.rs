//! Paintings: their images, masks and shade-level interpolation.
//!
//! A painting is one camera view with images at one or more shade values (paper section
//! 3). Evaluating a painting at a shade value d uses the paper's piecewise-linear
//! interpolation between the two images whose values bracket d (eq. 1-2), clamped to the
//! nearest image outside their range (SPEC "Semantics", Shade levels). The images are
//! premultiplied linear RGBA ([`LinearImage`]), so interpolating them interpolates colour
//! and alpha together and an unpainted pixel (alpha 0) adds no colour.

use std::path::Path;

use glam::Vec4;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::imaging::{Encoding, LinearImage};
use crate::scene::{PaintingSpec, Scene};

/// The decoded images of one painting.
#[derive(Clone, Debug)]
pub struct PaintingImages {
    /// Shade images sorted by shade value.
    pub shades: Vec<(f32, LinearImage)>,
    /// The user's mask (red channel used), if any.
    pub mask: Option<LinearImage>,
    /// The specular exponent image (red channel, linear: exponent = 255 × value), if any.
    pub shininess: Option<LinearImage>,
    /// The bump (height) image (red channel, linear: height = `shading.bump_depth` ×
    /// value), if any.
    pub bump: Option<LinearImage>,
    /// Hand-painted mip levels (paper 4.1.3, Figure 2): (level, shade value, image).
    pub mips: Vec<(u32, f32, LinearImage)>,
}

impl PaintingImages {
    /// The largest shade image's size: the resolution the painting was made at.
    pub fn size(&self) -> (u32, u32) {
        self.shades
            .iter()
            .map(|(_, img)| (img.width, img.height))
            .max_by_key(|(w, h)| w * h)
            .expect("a painting has at least one shade image")
    }

    /// Reads and checks the images of painting `index` of `scene`: every image must decode,
    /// hold finite values and share the aspect of the first shade image.
    pub fn load(scene: &Scene, index: usize) -> Result<Self> {
        let spec: &PaintingSpec = &scene.spec.paintings[index];
        // Image problems are reported against the scene file's field, naming the image.
        let read = |field: &str, relative: &str, encoding: Encoding| -> Result<LinearImage> {
            let path = scene.resolve(relative);
            let bytes = read_image_file(&path).map_err(|m| {
                scene.painting_error(index, field, format!("{}: {m}", path.display()))
            })?;
            LinearImage::decode(&bytes, &path, encoding).map_err(|e| match e {
                Error::Image { file, message } => {
                    scene.painting_error(index, field, format!("{}: {message}", file.display()))
                }
                other => other,
            })
        };
        // The painting's images decode at once, being independent: a batch of fewer
        // paintings than threads (a scene's last batch, or a scene of one painting) would
        // otherwise decode its images on one core. They are taken in the order
        // [`painting_images`] lists them, the order the header check also reports in, so
        // the problem reported is the first one there, as when they decoded one after
        // another.
        let decoded: Vec<Result<LinearImage>> = painting_images(spec)
            .par_iter()
            .map(|(field, file, encoding)| read(field, file, *encoding))
            .collect();
        let mut decoded = decoded.into_iter();
        let mut next = || decoded.next().expect("one decoded image per job");
        let mut shades = Vec::with_capacity(spec.shades.len());
        for shade in &spec.shades {
            shades.push((shade.value, next()?));
        }
        let mask = spec.mask.as_ref().map(|_| next()).transpose()?;
        let bump = spec.bump.as_ref().map(|_| next()).transpose()?;
        let shininess = spec.shininess.as_ref().map(|_| next()).transpose()?;
        let mut mips = Vec::with_capacity(spec.mips.len());
        for mip in &spec.mips {
            mips.push((mip.level, mip.value, next()?));
        }

        let (reference_file, reference) = (&spec.shades[0].image, &shades[0].1);
        let check = |field: String, file: &str, image: &LinearImage| -> Result<()> {
            if same_aspect(reference, image) {
                Ok(())
            } else {
                Err(scene.painting_error(
                    index,
                    &field,
                    format!(
                        "'{file}' is {}x{} but '{reference_file}' is {}x{}: images of one painting must share an aspect ratio",
                        image.width, image.height, reference.width, reference.height
                    ),
                ))
            }
        };
        for (j, (shade, (_, image))) in spec.shades.iter().zip(&shades).enumerate() {
            check(format!("shades[{j}].image"), &shade.image, image)?;
        }
        if let (Some(file), Some(image)) = (&spec.mask, &mask) {
            check("mask".into(), file, image)?;
        }
        if let (Some(file), Some(image)) = (&spec.shininess, &shininess) {
            check("shininess".into(), file, image)?;
        }
        if let (Some(file), Some(image)) = (&spec.bump, &bump) {
            check("bump".into(), file, image)?;
        }
        for (j, (mip, (_, _, image))) in spec.mips.iter().zip(&mips).enumerate() {
            check(format!("mips[{j}].image"), &mip.image, image)?;
        }
        shades.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(PaintingImages {
            shades,
            mask,
            shininess,
            bump,
            mips,
        })
    }

    /// Builds a painting from images in memory (tests, the demo); sorts by shade value.
    pub fn from_images(mut shades: Vec<(f32, LinearImage)>, mask: Option<LinearImage>) -> Self {
        shades.sort_by(|a, b| a.0.total_cmp(&b.0));
        PaintingImages {
            shades,
            mask,
            shininess: None,
            bump: None,
            mips: Vec::new(),
        }
    }

    /// The painting as seen at mip level `level` (paper 4.1.3), given how it looks at
    /// `level - 1` (`self` itself for level 1): each shade image is the hand-painted image
    /// of that level and value when there is one, else the box reduction of the level
    /// above, so levels below a hand-painted one derive from it. The mask is reduced
    /// automatically; bump and shininess are not needed there.
    pub fn next_level(&self, level: u32, above: &PaintingImages) -> PaintingImages {
        let shades = above
            .shades
            .iter()
            .map(|(value, image)| {
                let image = match self.hand_painted(level, *value) {
                    Some(painted) => painted.clone(),
                    None => image.half(),
                };
                (*value, image)
            })
            .collect();
        PaintingImages {
            shades,
            mask: above.mask.as_ref().map(LinearImage::half),
            shininess: None,
            bump: None,
            mips: Vec::new(),
        }
    }

    /// The painting as seen at mip level `level`, as the chain of [`Self::next_level`]
    /// from level 1 makes it, but computing only what that level shows: each shade image
    /// is reduced from the nearest hand-painted level at or above it (or from the painting
    /// itself), so the reductions of the levels above that a hand-painted image replaces
    /// are never made. Bake chains start here at their first hand-painted level.
    pub fn at_level(&self, level: u32) -> PaintingImages {
        let shades = self
            .shades
            .iter()
            .map(|(value, image)| {
                let (from, source) = (1..=level)
                    .rev()
                    .find_map(|l| self.hand_painted(l, *value).map(|painted| (l, painted)))
                    .unwrap_or((0, image));
                (*value, source.reduced(level - from))
            })
            .collect();
        PaintingImages {
            shades,
            mask: self.mask.as_ref().map(|mask| mask.reduced(level)),
            shininess: None,
            bump: None,
            mips: Vec::new(),
        }
    }

    /// The hand-painted image of `level` for shade `value`, if the artist made one.
    pub fn hand_painted(&self, level: u32, value: f32) -> Option<&LinearImage> {
        self.mips
            .iter()
            .find(|(l, v, _)| *l == level && *v == value)
            .map(|(_, _, image)| image)
    }

    /// The lowest hand-painted level, if any.
    pub fn first_hand_painted_level(&self) -> Option<u32> {
        self.mips.iter().map(|(l, _, _)| *l).min()
    }
}

/// Whether two images have the same aspect ratio, allowing for the rounding of a side to
/// whole pixels (a 1000x750 and a 500x375 image match, so do 1001x750 and 500x375).
pub fn same_aspect(a: &LinearImage, b: &LinearImage) -> bool {
    let (aw, ah, bw, bh) = (
        a.width as f64,
        a.height as f64,
        b.width as f64,
        b.height as f64,
    );
    // Scale b to a's height and allow one pixel of rounding at the smaller image's scale.
    let scale = ah / bh;
    (aw - bw * scale).abs() <= scale.max(1.0)
}

/// Paper eq. 1-2: the value at shade `d` of samples `levels` (sorted by shade), linear
/// between the bracketing pair and clamped to the nearest level outside their range.
pub fn interpolate(levels: &[(f32, Vec4)], d: f32) -> Vec4 {
    let first = levels.first().expect("at least one level");
    if d <= first.0 || levels.len() == 1 {
        return first.1;
    }
    for pair in levels.windows(2) {
        let ((d0, t0), (d1, t1)) = (pair[0], pair[1]);
        if d <= d1 {
            let s = (d - d0) / (d1 - d0);
            return t0 * (1.0 - s) + t1 * s;
        }
    }
    levels.last().expect("at least one level").1
}

/// Loads a painting image for the demo and tests without a scene.
pub fn read_image(path: &Path, encoding: Encoding) -> Result<LinearImage> {
    let bytes = read_image_file(path).map_err(|message| Error::Image {
        file: path.to_path_buf(),
        message,
    })?;
    LinearImage::decode(&bytes, path, encoding)
}

/// The largest image file read, bytes: an uncompressed EXR of the largest accepted image
/// in 32-bit float RGBA, with room for its headers.
pub const MAX_IMAGE_FILE_BYTES: u64 = crate::limits::MAX_IMAGE_PIXELS * 16 + (16 << 20);

/// Reads an image file, refusing what is not a regular file or is larger than any
/// accepted image can be, before reading it.
pub fn read_image_file(path: &Path) -> std::result::Result<Vec<u8>, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if let Some(kind) = crate::scene::not_a_file(&meta) {
        return Err(format!("is {kind}, not an image file"));
    }
    if meta.len() > MAX_IMAGE_FILE_BYTES {
        return Err(format!(
            "is {} bytes, more than the {MAX_IMAGE_FILE_BYTES} any accepted image needs",
            meta.len()
        ));
    }
    std::fs::read(path).map_err(|e| e.to_string())
}

/// Every image a painting names, with its scene field: shades, mask, bump, shininess and
/// hand-painted mips.
pub fn painting_files(spec: &PaintingSpec) -> Vec<(String, &str)> {
    painting_images(spec)
        .into_iter()
        .map(|(field, file, _)| (field, file))
        .collect()
}

/// [`painting_files`] with how each image's 8-bit channels are read: colour for the
/// shade images and their mip levels, data for the mask, bump and shininess.
pub fn painting_images(spec: &PaintingSpec) -> Vec<(String, &str, Encoding)> {
    let mut files: Vec<(String, &str, Encoding)> = spec
        .shades
        .iter()
        .enumerate()
        .map(|(j, s)| {
            (
                format!("shades[{j}].image"),
                s.image.as_str(),
                Encoding::Srgb,
            )
        })
        .collect();
    for (field, file) in [
        ("mask", &spec.mask),
        ("bump", &spec.bump),
        ("shininess", &spec.shininess),
    ] {
        if let Some(file) = file {
            files.push((field.to_string(), file.as_str(), Encoding::Linear));
        }
    }
    files.extend(
        spec.mips
            .iter()
            .enumerate()
            .map(|(j, m)| (format!("mips[{j}].image"), m.image.as_str(), Encoding::Srgb)),
    );
    files
}

/// Reads only the headers of every painting image of `scene`, checks each size against
/// the image limits, and returns the pixels the bake holds at once: those of the
/// [`crate::bake::stream::MAX_BATCH`] largest paintings, since it streams them a batch at
/// a time. All before any pixel is decoded.
pub fn check_painting_sizes(scene: &Scene) -> Result<u64> {
    let mut per_painting = Vec::with_capacity(scene.spec.paintings.len());
    for (i, spec) in scene.spec.paintings.iter().enumerate() {
        let mut pixels = 0u64;
        for (field, file) in painting_files(spec) {
            let path = scene.resolve(file);
            let failed =
                |m: String| scene.painting_error(i, &field, format!("{}: {m}", path.display()));
            let (w, h) = image::ImageReader::open(&path)
                .and_then(|r| r.with_guessed_format())
                .map_err(|e| failed(e.to_string()))?
                .into_dimensions()
                .map_err(|e| failed(format!("cannot decode image: {e}")))?;
            crate::limits::check_image_size(w, h).map_err(failed)?;
            pixels = pixels.saturating_add(w as u64 * h as u64);
        }
        per_painting.push(pixels);
    }
    per_painting.sort_unstable_by(|a, b| b.cmp(a));
    Ok(per_painting
        .iter()
        .take(crate::bake::stream::MAX_BATCH)
        .fold(0u64, |sum, &p| sum.saturating_add(p)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::gradient_image;

    #[test]
    fn interpolation_follows_equation_2_and_clamps() {
        let levels = [(0.0, Vec4::ZERO), (0.5, Vec4::splat(0.2)), (1.0, Vec4::ONE)];
        assert_eq!(interpolate(&levels, -0.3), Vec4::ZERO);
        assert!((interpolate(&levels, 0.25) - Vec4::splat(0.1)).length() < 1e-6);
        assert!((interpolate(&levels, 0.75) - Vec4::splat(0.6)).length() < 1e-6);
        assert_eq!(interpolate(&levels, 2.0), Vec4::ONE);
        let single = [(0.4, Vec4::splat(0.7))];
        assert_eq!(interpolate(&single, 0.0), Vec4::splat(0.7));
        assert_eq!(interpolate(&single, 1.0), Vec4::splat(0.7));
    }

    /// A level made directly must be the level the chain from level 1 makes, to the bit,
    /// for a shade painted at a level above it, one painted at that level, one never
    /// painted, and the mask.
    #[test]
    fn a_level_made_directly_is_the_level_the_chain_makes() {
        let mut painting = PaintingImages::from_images(
            vec![
                (0.0, gradient_image(64, 0.0)),
                (0.5, gradient_image(64, 1.0)),
                (1.0, gradient_image(64, 2.0)),
            ],
            Some(gradient_image(64, 3.0)),
        );
        painting.mips = vec![
            (2, 0.0, gradient_image(16, 4.0)),
            (4, 0.5, gradient_image(4, 5.0)),
        ];
        let mut chain = painting.next_level(1, &painting);
        for level in 2..=6 {
            chain = painting.next_level(level, &chain);
            let direct = painting.at_level(level);
            let bits = |image: &LinearImage| -> Vec<u32> {
                image
                    .pixels
                    .iter()
                    .flat_map(|p| p.to_array().map(f32::to_bits))
                    .collect()
            };
            for ((v, a), (w, b)) in chain.shades.iter().zip(&direct.shades) {
                assert_eq!(v, w);
                assert_eq!((a.width, a.height), (b.width, b.height), "level {level}");
                assert!(bits(a) == bits(b), "level {level}, shade {v}");
            }
            let (a, b) = (chain.mask.as_ref().unwrap(), direct.mask.as_ref().unwrap());
            assert!(bits(a) == bits(b), "level {level}, mask");
        }
        // The hand-painted images did take part: level 4 of shade 0.5 is the artist's.
        assert_eq!(
            painting.at_level(4).shades[1].1.pixels,
            gradient_image(4, 5.0).pixels
        );
    }

    #[test]
    fn aspect_tolerates_rounding_but_not_a_different_shape() {
        let img = |w, h| LinearImage::filled(w, h, Vec4::ZERO);
        assert!(same_aspect(&img(1000, 750), &img(500, 375)));
        assert!(same_aspect(&img(1001, 750), &img(500, 375)));
        assert!(!same_aspect(&img(1000, 750), &img(500, 500)));
    }
}
