//! Templates: the images an artist paints over (paper section 3 and Figure 3).
//!
//! "These images initially contain a grey-scale rendering of the model ... The user then
//! moves to the next painting viewpoint and writes out images that show the uncovered
//! portion of the model as a grey scale image, and the covered portion showing the dark
//! (or light) previous painting." A template of painting P at shade value d is what P's
//! camera sees under P's layer rules ([`crate::render::view_hits`], so a layer-1
//! template shows the body behind a handle and nothing of the handle, exactly as the bake
//! will use it):
//! - surface other paintings already cover: their blend at d (the bake of the others,
//!   sampled through the atlas), so the artist can continue their colours;
//! - uncovered surface: grey at d, shaded by the scene's lights (or a key light from the
//!   camera's upper left when the scene has none), times the `uncovered` colour;
//! - everything else (background, faces the layer peels or that face away): `background`.
//!
//! The grey is (0.12 + 0.73 d)(0.35 + 0.65 s), s the mean shade value of the lighting
//! clamped to [0, 1]: darker images for lower shade values, with the form still visible.
//! Beside the shade images a template has the automatic alpha mask 1 - α/α_m (paper
//! section 4.4.2) as an editable image, and the *paintable* mark: every pixel that shows
//! surface this painting can paint.

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

use crate::bake::Baked;
use crate::camera::Camera;
use crate::imaging::LinearImage;
use crate::mesh::WorldGeometry;
use crate::painting::interpolate;
use crate::render::{PixelHit, view_hits};
use crate::shading::{Light, LightKind, Lighting, shade_value};
use crate::visibility::{SceneBvh, View, view_angle};

/// How templates look, with documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct TemplateOptions {
    /// Linear RGB multiplying the grey rendering of uncovered surface (default white:
    /// plain grey).
    pub uncovered: Vec3,
    /// Linear RGB of everything that is not paintable surface (default a dark blue,
    /// [0.02, 0.03, 0.08], which no grey level can be mistaken for).
    pub background: Vec3,
    /// α_m of the automatic mask, degrees (default 85, the scene's `max_angle_deg`).
    pub max_angle_deg: f32,
    /// Specular exponent of the grey rendering (default 32, the scene's `shininess`).
    pub shininess: f32,
}

impl Default for TemplateOptions {
    fn default() -> Self {
        TemplateOptions {
            uncovered: Vec3::ONE,
            background: Vec3::new(0.02, 0.03, 0.08),
            max_angle_deg: 85.0,
            shininess: 32.0,
        }
    }
}

/// The template images of one painting.
#[derive(Clone, Debug)]
pub struct Template {
    pub width: u32,
    pub height: u32,
    /// One opaque image per shade value, sorted as given.
    pub shades: Vec<(f32, LinearImage)>,
    /// The automatic alpha mask per pixel, 0 where nothing is paintable.
    pub mask: Vec<f32>,
    /// Whether each pixel shows surface this painting can paint.
    pub paintable: Vec<bool>,
    /// Paintable pixels whose surface other paintings already cover.
    pub covered_pixels: usize,
}

impl Template {
    pub fn paintable_pixels(&self) -> usize {
        self.paintable.iter().filter(|p| **p).count()
    }
}

/// The grey of uncovered surface at shade value `shade` where the lighting's mean shade
/// value is `lit` (module doc).
pub fn grey_level(shade: f32, lit: f32) -> f32 {
    (0.12 + 0.73 * shade.clamp(0.0, 1.0)) * (0.35 + 0.65 * lit.clamp(0.0, 1.0))
}

/// The lighting of a template: the scene's, or when it has no lights a white directional
/// key light from the camera's upper left, so every view shows the form.
pub fn template_lighting(scene: &Lighting, camera: &Camera) -> Lighting {
    if !scene.lights.is_empty() {
        return scene.clone();
    }
    let forward = camera.forward();
    let right = forward.cross(camera.up).normalize_or(Vec3::X);
    let up = right.cross(forward);
    Lighting {
        ambient: scene.ambient,
        lights: vec![Light {
            kind: LightKind::Directional,
            position: Vec3::ZERO,
            // The way the light travels: away from the upper left, into the scene.
            direction: (forward + right * 0.5 - up * 0.6).normalize(),
            diffuse: Vec3::ONE,
            specular: Vec3::splat(0.3),
            attenuation: [1.0, 0.0, 0.0],
        }],
    }
}

/// The atlas UV at point `p` on triangle `tri`.
pub fn atlas_uv(geometry: &WorldGeometry, tri: u32, p: Vec3) -> Vec2 {
    let [a, b, c] = geometry.triangles[tri as usize].map(|i| i as usize);
    let (pa, pb, pc) = (
        geometry.positions[a],
        geometry.positions[b],
        geometry.positions[c],
    );
    let n = (pb - pa).cross(pc - pa);
    let area = n.length_squared();
    if area == 0.0 || geometry.uvs.is_empty() {
        return geometry.uvs.get(a).copied().unwrap_or(Vec2::ZERO);
    }
    let wb = (p - pa).cross(pc - pa).dot(n) / area;
    let wc = (pb - pa).cross(p - pa).dot(n) / area;
    geometry.uvs[a] * (1.0 - wb - wc) + geometry.uvs[b] * wb + geometry.uvs[c] * wc
}

/// The bilinear taps of an atlas of side `resolution` at `uv`: (texel index, weight).
pub fn atlas_taps(uv: Vec2, resolution: u32) -> [(usize, f32); 4] {
    let r = resolution as f32;
    let x = uv.x * r - 0.5;
    let y = uv.y * r - 0.5;
    let (fx, fy) = (x - x.floor(), y - y.floor());
    let clamp = |v: f32| (v as i64).clamp(0, resolution as i64 - 1) as usize;
    let (x0, y0) = (clamp(x.floor()), clamp(y.floor()));
    let (x1, y1) = (clamp(x.floor() + 1.0), clamp(y.floor() + 1.0));
    let res = resolution as usize;
    [
        (y0 * res + x0, (1.0 - fx) * (1.0 - fy)),
        (y0 * res + x1, fx * (1.0 - fy)),
        (y1 * res + x0, (1.0 - fx) * fy),
        (y1 * res + x1, fx * fy),
    ]
}

/// The others' blend at `uv`, per baked level: `None` where less than half the bilinear
/// weight lies on covered texels (the surface counts as uncovered there). Only covered
/// taps are mixed, so the filled gutter never shows.
fn covered_colour(baked: &Baked, uv: Vec2) -> Option<Vec<(f32, Vec4)>> {
    let taps = atlas_taps(uv, baked.resolution);
    let covered: f32 = taps
        .iter()
        .filter(|(i, _)| baked.covered[*i])
        .map(|(_, w)| w)
        .sum();
    if covered < 0.5 {
        return None;
    }
    Some(
        baked
            .levels
            .iter()
            .map(|level| {
                let sum: Vec4 = taps
                    .iter()
                    .filter(|(i, _)| baked.covered[*i])
                    .map(|&(i, w)| level.texels.get(i).extend(1.0) * w)
                    .sum();
                (level.shade, sum / covered)
            })
            .collect(),
    )
}

/// Renders the template of `view` at `shades` (module doc). `others` is the bake of the
/// other paintings, `None` when no other painting is painted yet.
pub fn render_template(
    bvh: &SceneBvh,
    geometry: &WorldGeometry,
    view: &View,
    shades: &[f32],
    lighting: &Lighting,
    others: Option<&Baked>,
    options: &TemplateOptions,
) -> Template {
    let hits = view_hits(bvh, geometry, view);
    let lighting = template_lighting(lighting, &view.camera);
    let max_angle = options.max_angle_deg.to_radians();
    let others = others.filter(|b| !b.levels.is_empty());
    struct Pixel {
        /// The mean lighting, mask and the others' colours per level.
        lit: f32,
        mask: f32,
        covered: Option<Vec<(f32, Vec4)>>,
    }
    let pixels: Vec<Option<Pixel>> = hits
        .par_iter()
        .map(|hit| match *hit {
            PixelHit::Background => None,
            PixelHit::Surface {
                position,
                normal,
                triangle,
            } => {
                let s = shade_value(
                    &lighting,
                    position,
                    normal,
                    view.camera.eye,
                    options.shininess,
                );
                let angle = view_angle(geometry, triangle, view.camera.to_camera(position));
                Some(Pixel {
                    lit: (s.x + s.y + s.z) / 3.0,
                    mask: (1.0 - angle / max_angle).max(0.0),
                    covered: others
                        .and_then(|b| covered_colour(b, atlas_uv(geometry, triangle, position))),
                })
            }
        })
        .collect();
    let background = options.background.extend(1.0);
    let shade_images = shades
        .iter()
        .map(|&d| {
            let image: Vec<Vec4> = pixels
                .par_iter()
                .map(|p| match p {
                    None => background,
                    Some(p) => match &p.covered {
                        Some(levels) => interpolate(levels, d).truncate().extend(1.0),
                        None => (options.uncovered * grey_level(d, p.lit)).extend(1.0),
                    },
                })
                .collect();
            (
                d,
                LinearImage {
                    width: view.width,
                    height: view.height,
                    pixels: image,
                },
            )
        })
        .collect();
    Template {
        width: view.width,
        height: view.height,
        shades: shade_images,
        mask: pixels
            .iter()
            .map(|p| p.as_ref().map_or(0.0, |p| p.mask))
            .collect(),
        paintable: pixels.iter().map(Option::is_some).collect(),
        covered_pixels: pixels
            .iter()
            .filter(|p| p.as_ref().is_some_and(|p| p.covered.is_some()))
            .count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_darkens_with_the_shade_value_and_keeps_the_form() {
        assert!(grey_level(0.0, 1.0) < grey_level(1.0, 1.0));
        assert!(grey_level(0.0, 0.0) < grey_level(0.0, 1.0));
        assert!(grey_level(0.0, 0.0) > 0.0 && grey_level(1.0, 1.0) < 1.0);
    }

    #[test]
    fn atlas_taps_weigh_one_and_stay_inside() {
        for uv in [Vec2::ZERO, Vec2::ONE, Vec2::new(0.3, 0.71)] {
            let taps = atlas_taps(uv, 64);
            let total: f32 = taps.iter().map(|t| t.1).sum();
            assert!((total - 1.0).abs() < 1e-5);
            assert!(taps.iter().all(|t| t.0 < 64 * 64));
        }
    }
}
