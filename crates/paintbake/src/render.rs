//! Images of the mesh seen from a painting's camera.
//!
//! [`render_view`] finds what each pixel centre sees with the same layer rules as the bake
//! (a layer-k view does not see the faces layers below k expose) and colours each pixel
//! from a surface function. The demo uses it to synthesise paintings from a procedural
//! surface colour; the paper's "initialise a painting by rendering the object" and the
//! templates of the painting workflow are the same operation with other colours.

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

use crate::imaging::LinearImage;
use crate::mesh::WorldGeometry;
use crate::visibility::{GBuffer, SceneBvh, View, layer_faces};

/// What a pixel of a view shows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PixelHit {
    /// A paintable surface point: position, unit shading normal, triangle.
    Surface {
        position: Vec3,
        normal: Vec3,
        triangle: u32,
    },
    /// Nothing, or a face this view cannot paint (back-facing or peeled).
    Background,
}

impl PixelHit {
    /// The linear colour of this pixel: `colour(position, normal)` on surface,
    /// `background` elsewhere.
    #[inline]
    fn colour(&self, colour: &(dyn Fn(Vec3, Vec3) -> Vec3 + Sync), background: Vec3) -> Vec3 {
        match *self {
            PixelHit::Surface {
                position, normal, ..
            } => colour(position, normal),
            PixelHit::Background => background,
        }
    }
}

/// What every pixel of `view` shows, row-major.
///
/// The first hits come from the depth pre-pass's rasteriser ([`GBuffer::rasterize`]),
/// which finds the triangle and ray distance a ray through each pixel centre finds (up to
/// which of two faces wins exactly on a shared edge); the BVH still gives the layer
/// tables. With them this costs a third of casting the rays, which had been a third of
/// `paintbake demo`, and unlike the rays it leaves no crack between triangles that share
/// an edge (`visibility::depth`'s test `the_demo_views_see_no_pinholes`).
pub fn view_hits(bvh: &SceneBvh, geometry: &WorldGeometry, view: &View) -> Vec<PixelHit> {
    let ignore = layer_faces(bvh, geometry, view);
    let g = GBuffer::rasterize(
        geometry,
        &view.camera,
        view.width,
        view.height,
        Some(&ignore.ignore),
    );
    (0..g.triangle.len())
        .into_par_iter()
        .map(|i| {
            let tri = g.triangle[i];
            if tri == GBuffer::MISS || !ignore.paintable(tri) {
                return PixelHit::Background;
            }
            let (x, y) = (i as u32 % g.width, i as u32 / g.width);
            let uv = Vec2::new(
                (x as f32 + 0.5) / g.width as f32,
                (y as f32 + 0.5) / g.height as f32,
            );
            let (origin, direction) = view.camera.ray(uv);
            let position = origin + direction * g.t[i];
            PixelHit::Surface {
                position,
                normal: shading_normal(geometry, tri, position),
                triangle: tri,
            }
        })
        .collect()
}

/// Renders `view` with `colour(position, normal)` on paintable surface and `background`
/// elsewhere; linear RGB, opaque.
pub fn render_view(
    bvh: &SceneBvh,
    geometry: &WorldGeometry,
    view: &View,
    colour: &(dyn Fn(Vec3, Vec3) -> Vec3 + Sync),
    background: Vec3,
) -> LinearImage {
    render_hits(&view_hits(bvh, geometry, view), view, colour, background)
}

/// [`render_view`] from hits already cast with [`view_hits`], so that several colourings
/// of one view (a painting's shade values) cast its rays once.
pub fn render_hits(
    hits: &[PixelHit],
    view: &View,
    colour: &(dyn Fn(Vec3, Vec3) -> Vec3 + Sync),
    background: Vec3,
) -> LinearImage {
    debug_assert_eq!(hits.len(), view.width as usize * view.height as usize);
    let pixels = hits
        .par_iter()
        .map(|hit| hit.colour(colour, background).extend(1.0))
        .collect::<Vec<Vec4>>();
    LinearImage {
        width: view.width,
        height: view.height,
        pixels,
    }
}

/// [`render_hits`] straight to 8-bit sRGB RGB bytes, row-major: what a PNG painting
/// stores, without writing and reading back a linear float image per painting in between
/// (the demo writes 74 paintings this way).
pub fn render_hits_srgb8(
    hits: &[PixelHit],
    view: &View,
    colour: &(dyn Fn(Vec3, Vec3) -> Vec3 + Sync),
    background: Vec3,
) -> Vec<u8> {
    let [rgb] = render_hits_srgb8_each(hits, view, &|p, n| [colour(p, n)], background);
    rgb
}

/// [`render_hits_srgb8`] for `N` colourings of the same hits at once, from one call of
/// `colours(position, normal)` per pixel: a painting's shade values share whatever their
/// colours have in common (the demo's procedural colour is evaluated once for all three).
pub fn render_hits_srgb8_each<const N: usize>(
    hits: &[PixelHit],
    view: &View,
    colours: &(dyn Fn(Vec3, Vec3) -> [Vec3; N] + Sync),
    background: Vec3,
) -> [Vec<u8>; N] {
    debug_assert_eq!(hits.len(), view.width as usize * view.height as usize);
    let srgb = crate::imaging::Srgb8Encoder::new();
    let width = view.width.max(1) as usize;
    let mut images: [Vec<u8>; N] = std::array::from_fn(|_| vec![0u8; hits.len() * 3]);
    // Each row of hits gets its row of every image, so that rows are coloured in parallel.
    let mut row_chunks = images.each_mut().map(|image| image.chunks_mut(width * 3));
    let rows: Vec<[&mut [u8]; N]> = hits
        .chunks(width)
        .map(|_| {
            row_chunks
                .each_mut()
                .map(|chunks| chunks.next().expect("a row per row of hits"))
        })
        .collect();
    rows.into_par_iter()
        .zip(hits.par_chunks(width))
        .for_each(|(mut rows, hits)| {
            for (x, hit) in hits.iter().enumerate() {
                let colours = match *hit {
                    PixelHit::Surface {
                        position, normal, ..
                    } => colours(position, normal),
                    PixelHit::Background => [background; N],
                };
                for (row, c) in rows.iter_mut().zip(colours) {
                    row[3 * x..3 * x + 3].copy_from_slice(&[
                        srgb.encode(c.x),
                        srgb.encode(c.y),
                        srgb.encode(c.z),
                    ]);
                }
            }
        });
    images
}

/// The barycentric weights of `p` (on the plane of triangle `tri`) for its three
/// vertices, or `None` for a triangle without area.
fn barycentrics(geometry: &WorldGeometry, tri: u32, p: Vec3) -> Option<[f32; 3]> {
    let [pa, pb, pc] = geometry.triangles[tri as usize].map(|i| geometry.positions[i as usize]);
    let n = (pb - pa).cross(pc - pa);
    let area = n.length_squared();
    if area == 0.0 {
        return None;
    }
    let wb = (p - pa).cross(pc - pa).dot(n) / area;
    let wc = (pb - pa).cross(p - pa).dot(n) / area;
    Some([1.0 - wb - wc, wb, wc])
}

/// The interpolated vertex normal of triangle `tri` at point `p` on it.
pub fn shading_normal(geometry: &WorldGeometry, tri: u32, p: Vec3) -> Vec3 {
    let face = geometry.face_normals[tri as usize];
    let Some(w) = barycentrics(geometry, tri, p) else {
        return face;
    };
    let [a, b, c] = geometry.triangles[tri as usize].map(|i| geometry.normals[i as usize]);
    (a * w[0] + b * w[1] + c * w[2])
        .try_normalize()
        .unwrap_or(face)
}

/// The vertex tangents of `tri` interpolated at `p` (not normalised, like a varying).
fn interpolate_tangent(geometry: &WorldGeometry, tri: u32, p: Vec3) -> Vec4 {
    let [a, b, c] = geometry.triangles[tri as usize].map(|i| geometry.tangents[i as usize]);
    let w = barycentrics(geometry, tri, p).unwrap_or([1.0, 0.0, 0.0]);
    a * w[0] + b * w[1] + c * w[2]
}

/// How to render a baked asset.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub camera: crate::camera::Camera,
    pub lighting: crate::shading::Lighting,
    /// Samples per pixel, on a stratified grid (rounded up to a square number).
    pub spp: u32,
    pub background: Vec3,
}

/// A rendered frame: colour over the background, and the shade value s as grey (the
/// paper's "intensity values"); alpha is the fraction of the pixel the object covers.
#[derive(Clone, Debug)]
pub struct Frame {
    pub colour: LinearImage,
    pub shade: LinearImage,
}

/// Renders a baked asset exactly as the runtime shader does (shaders/, SPEC "Lighting"):
/// primary visibility by obvhs ray casts (front faces only), atlases sampled trilinearly
/// at the level of detail of the pixel's footprint in the atlas (ray differentials), the
/// lighting of [`crate::shading::shade_value`] and the bracketing lerp of
/// [`crate::shading::blend_levels`].
pub fn render_asset(
    asset: &crate::asset::BakedAsset,
    bvh: &SceneBvh,
    settings: &RenderSettings,
) -> Frame {
    use crate::shading::{blend_levels, combine_views, shade_value, view_weight};
    let geometry = &asset.geometry;
    // Per painted material, what a frame shares: shade values, atlas size, and the view
    // paintings with their weight w_v, which depends on the eye only (paper eq. 3-4);
    // views that cannot contribute from this eye are dropped here.
    struct Prepared<'a> {
        shades: Vec<f32>,
        atlas_size: f32,
        views: Vec<(f32, Vec<f32>, &'a crate::asset::AssetView)>,
    }
    let prepared: Vec<Prepared> = asset
        .materials
        .iter()
        .map(|m| Prepared {
            shades: m.shades(),
            atlas_size: m.levels[0].atlas.levels[0].width as f32,
            views: m
                .views
                .iter()
                .map(|v| {
                    let w = view_weight(v.eye, v.at, v.cutoff, v.falloff, settings.camera.eye);
                    (w, v.shades(), v)
                })
                .filter(|(w, _, _)| *w > 0.0)
                .collect(),
        })
        .collect();
    let grid = (settings.spp.max(1) as f32).sqrt().ceil() as u32;
    let (w, h) = (settings.width, settings.height);
    // Each of the grid² samples filters the atlas over its own footprint, a 1/grid pixel:
    // supersampling is then exactly a render at grid× the size averaged down, which is
    // what a GPU rendering at that size does (browser parity renders that way).
    let (sample_w, sample_h) = (w * grid, h * grid);
    let pixels: Vec<(Vec4, Vec4)> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let mut colour = Vec3::ZERO;
            let mut shade = 0.0;
            let mut hits = 0u32;
            let mut samples = Vec::new();
            for sy in 0..grid {
                for sx in 0..grid {
                    let offset = Vec2::new(
                        (sx as f32 + 0.5) / grid as f32,
                        (sy as f32 + 0.5) / grid as f32,
                    );
                    let uv = Vec2::new((x + offset.x) / w as f32, (y + offset.y) / h as f32);
                    let (origin, direction) = settings.camera.ray(uv);
                    let Some((tri, t)) = bvh.closest_front_hit(origin, direction, f32::INFINITY)
                    else {
                        continue;
                    };
                    let p = origin + direction * t;
                    let mut n = shading_normal(geometry, tri, p);
                    let part = geometry.triangle_part[tri as usize] as usize;
                    let Some(k) = asset.part_material[part] else {
                        // A material not painted: its base colour under the same light.
                        let s = shade_value(&settings.lighting, p, n, settings.camera.eye, 32.0);
                        colour += asset.part_colour[part].truncate() * s;
                        shade += (s.x + s.y + s.z) / 3.0;
                        hits += 1;
                        continue;
                    };
                    let material = &asset.materials[k];
                    let frame_data = &prepared[k];
                    let (atlas_uv, lod) = atlas_lookup(
                        geometry,
                        tri,
                        p,
                        &settings.camera,
                        uv,
                        sample_w,
                        sample_h,
                        frame_data.atlas_size,
                    );
                    if let Some(normal_map) = &material.normal_map {
                        // The shader's TBN: interpolated tangent, B = w · cross(N, T).
                        let tangent = interpolate_tangent(geometry, tri, p);
                        let frame = crate::bump::frame_from(tangent, n);
                        let texel = normal_map.sample(atlas_uv, lod).truncate();
                        n = crate::bump::decode(frame, texel);
                    }
                    samples.clear();
                    samples.extend(
                        material
                            .levels
                            .iter()
                            .map(|l| l.atlas.sample(atlas_uv, lod).truncate()),
                    );
                    // The shininess atlas holds exponent / 255 (docs/conventions.md).
                    let exponent = material
                        .shininess
                        .as_ref()
                        .map_or(material.shininess_factor, |atlas| {
                            atlas.sample(atlas_uv, lod).x * 255.0
                        });
                    let s = shade_value(&settings.lighting, p, n, settings.camera.eye, exponent);
                    let base = blend_levels(&frame_data.shades, &samples, s, material.blend);
                    colour += combine_views(
                        base,
                        frame_data.views.iter().map(|(w_v, view_shades, view)| {
                            let mask = view.mask.sample(atlas_uv, lod).x;
                            let view_samples: Vec<Vec3> = view
                                .levels
                                .iter()
                                .map(|l| l.atlas.sample(atlas_uv, lod).truncate())
                                .collect();
                            let c = blend_levels(view_shades, &view_samples, s, material.blend);
                            (w_v * mask, c)
                        }),
                    );
                    shade += (s.x + s.y + s.z) / 3.0;
                    hits += 1;
                }
            }
            let n = (grid * grid) as f32;
            let alpha = hits as f32 / n;
            let over = colour / n + settings.background * (1.0 - alpha);
            let grey = (shade / n).clamp(0.0, 1.0);
            (over.extend(alpha), Vec4::new(grey, grey, grey, alpha))
        })
        .collect();
    let (colour, shade): (Vec<Vec4>, Vec<Vec4>) = pixels.into_iter().unzip();
    Frame {
        colour: LinearImage {
            width: w,
            height: h,
            pixels: colour,
        },
        shade: LinearImage {
            width: w,
            height: h,
            pixels: shade,
        },
    }
}

/// The atlas UV at point `p` of triangle `tri`, and the mip level of detail for the
/// footprint of one pixel (ray differentials onto the triangle's plane).
#[allow(clippy::too_many_arguments)]
fn atlas_lookup(
    geometry: &WorldGeometry,
    tri: u32,
    p: Vec3,
    camera: &crate::camera::Camera,
    image_uv: Vec2,
    width: u32,
    height: u32,
    atlas_size: f32,
) -> (Vec2, f32) {
    let [a, b, c] = geometry.triangles[tri as usize].map(|i| i as usize);
    let (pa, pb, pc) = (
        geometry.positions[a],
        geometry.positions[b],
        geometry.positions[c],
    );
    let (ua, ub, uc) = (geometry.uvs[a], geometry.uvs[b], geometry.uvs[c]);
    let normal = (pb - pa).cross(pc - pa);
    let area = normal.length_squared();
    let uv_at = |q: Vec3| {
        let wb = (q - pa).cross(pc - pa).dot(normal) / area;
        let wc = (pb - pa).cross(q - pa).dot(normal) / area;
        ua * (1.0 - wb - wc) + ub * wb + uc * wc
    };
    let uv = uv_at(p);
    let on_plane = |pixel_uv: Vec2| {
        let (o, d) = camera.ray(pixel_uv);
        let denom = d.dot(normal);
        (denom.abs() > 1e-12).then(|| o + d * ((pa - o).dot(normal) / denom))
    };
    let dx = on_plane(image_uv + Vec2::new(1.0 / width as f32, 0.0)).map(|q| uv_at(q) - uv);
    let dy = on_plane(image_uv + Vec2::new(0.0, 1.0 / height as f32)).map(|q| uv_at(q) - uv);
    let footprint = match (dx, dy) {
        (Some(dx), Some(dy)) => dx.length().max(dy.length()) * atlas_size,
        _ => 1.0,
    };
    (uv, footprint.max(1e-6).log2().max(0.0))
}

/// Checks what a render is asked for against [`crate::limits`]: a size of at least one
/// pixel and at most [`crate::limits::MAX_RENDER_PIXELS`], 1 to
/// [`crate::limits::MAX_RENDER_SPP`] samples per pixel, and at most
/// [`crate::limits::MAX_RENDER_SAMPLES`] primary rays in all, so that no render runs for
/// hours or allocates more than it can. Returns the samples per pixel actually taken (the
/// next square).
pub fn check_render_size(width: u32, height: u32, spp: u32) -> crate::Result<u32> {
    use crate::limits::{MAX_RENDER_PIXELS, MAX_RENDER_SAMPLES, MAX_RENDER_SPP};
    let invalid = crate::Error::invalid;
    let pixels = width as u64 * height as u64;
    if pixels == 0 || pixels > MAX_RENDER_PIXELS {
        return Err(invalid(
            "--size",
            format!("{width}x{height} is {pixels} pixels, outside 1..={MAX_RENDER_PIXELS} (4096²)"),
        ));
    }
    if !(1..=MAX_RENDER_SPP).contains(&spp) {
        return Err(invalid(
            "--spp",
            format!("{spp} is outside 1..={MAX_RENDER_SPP}"),
        ));
    }
    let grid = (spp as f64).sqrt().ceil() as u64;
    let samples = pixels * grid * grid;
    if samples > MAX_RENDER_SAMPLES {
        return Err(invalid(
            "--spp",
            format!(
                "{spp} samples per pixel ({} taken, a {grid}×{grid} grid) at {width}x{height} is {samples} rays, more than the limit of {MAX_RENDER_SAMPLES}; lower --spp or --size",
                grid * grid
            ),
        ));
    }
    Ok((grid * grid) as u32)
}

/// A camera that frames the whole geometry from +Z, turned `orbit_deg` around the
/// vertical axis through the bounding box's centre (for `paintbake render --orbit`).
/// `None` when no camera can be built: a field of view outside (0, 180) degrees, or a
/// turn or geometry that is not finite.
pub fn framing_camera(
    geometry: &WorldGeometry,
    aspect: f32,
    fov_y_deg: f32,
    orbit_deg: f32,
) -> Option<crate::camera::Camera> {
    let usable = fov_y_deg > 0.0
        && fov_y_deg < 180.0
        && orbit_deg.is_finite()
        && aspect > 0.0
        && aspect.is_finite();
    if !usable {
        return None;
    }
    let (min, max) = geometry.positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let centre = (min + max) * 0.5;
    let radius = ((max - min).length() * 0.5).max(1e-3);
    let half = (fov_y_deg.to_radians() * 0.5)
        .min((fov_y_deg.to_radians() * 0.5).atan2(1.0 / aspect.max(1e-3)));
    let distance = radius / half.sin() * 1.05;
    let (sin, cos) = orbit_deg.to_radians().sin_cos();
    let eye = centre + Vec3::new(sin, 0.0, cos) * distance;
    crate::camera::Camera::new(
        eye,
        centre,
        Vec3::Y,
        crate::camera::Projection::Perspective {
            fov_y: fov_y_deg.to_radians(),
        },
        aspect,
    )
}

/// How a render's camera is chosen (`paintbake render`'s `--camera`, `--eye/--at`, or
/// `--orbit`).
#[derive(Clone, Debug, PartialEq)]
pub enum CameraChoice {
    /// A painting camera recorded in the asset, by name.
    Painting(String),
    /// From `eye` towards `at` with `up`.
    LookAt { eye: Vec3, at: Vec3, up: Vec3 },
    /// Framing the posed bounds from +Z, turned `orbit_deg` about the vertical axis.
    Framing { orbit_deg: f32 },
}

/// The direction the default key light travels when neither the asset nor the caller
/// gives a light: from the upper front right.
pub const DEFAULT_KEY_LIGHT: Vec3 = Vec3::new(-0.4, -0.8, -0.45);

/// The camera for `choice` at `fov_y_deg` (painting cameras keep their own projection)
/// and `aspect`; an error names what cannot be built.
pub fn choose_camera(
    asset: &crate::asset::BakedAsset,
    choice: &CameraChoice,
    fov_y_deg: f32,
    aspect: f32,
) -> crate::Result<crate::camera::Camera> {
    use crate::camera::{Camera, Projection};
    let invalid = |m: String| crate::Error::invalid("camera", m);
    if !(fov_y_deg > 0.0 && fov_y_deg < 180.0) {
        return Err(invalid(format!(
            "the field of view {fov_y_deg} is outside (0, 180) degrees"
        )));
    }
    let perspective = Projection::Perspective {
        fov_y: fov_y_deg.to_radians(),
    };
    let camera = match choice {
        CameraChoice::Painting(name) => {
            let c = asset
                .cameras
                .iter()
                .find(|c| &c.name == name)
                .ok_or_else(|| {
                    let names: Vec<&str> = asset.cameras.iter().map(|c| c.name.as_str()).collect();
                    invalid(format!(
                        "no painting camera named '{name}' (the asset has: {})",
                        names.join(", ")
                    ))
                })?;
            let projection = match (c.fov_y_deg, c.ortho_height) {
                (_, Some(h)) => Projection::Orthographic { height: h },
                (Some(fov), None) => Projection::Perspective {
                    fov_y: fov.to_radians(),
                },
                (None, None) => perspective,
            };
            Camera::new(c.eye.into(), c.at.into(), c.up.into(), projection, aspect)
        }
        CameraChoice::LookAt { eye, at, up } => Camera::new(*eye, *at, *up, perspective, aspect),
        CameraChoice::Framing { orbit_deg } => {
            if !orbit_deg.is_finite() {
                return Err(invalid(format!(
                    "the orbit {orbit_deg} is not a finite angle"
                )));
            }
            framing_camera(&asset.geometry, aspect, fov_y_deg, *orbit_deg)
        }
    };
    camera.ok_or_else(|| {
        invalid("the camera cannot be built (eye == at, or up parallel to the view)".into())
    })
}

/// The lighting of a render: the asset's own lights unless `lights` replaces them, its
/// ambient unless `ambient` does, spot lights without a direction aimed at `target`, and
/// one white directional key light ([`DEFAULT_KEY_LIGHT`]) when no light is left.
pub fn choose_lighting(
    asset: &crate::asset::BakedAsset,
    lights: Option<Vec<crate::shading::Light>>,
    ambient: Option<Vec3>,
    target: Vec3,
) -> crate::shading::Lighting {
    use crate::shading::{Light, LightKind};
    let mut lighting = asset.lighting.clone();
    if let Some(lights) = lights.filter(|l| !l.is_empty()) {
        lighting.lights = lights;
    }
    for light in &mut lighting.lights {
        if matches!(light.kind, LightKind::Spot { .. }) && light.direction == Vec3::ZERO {
            light.direction = (target - light.position).normalize_or(-Vec3::Y);
        }
    }
    if lighting.lights.is_empty() {
        lighting.lights.push(Light {
            kind: LightKind::Directional,
            position: Vec3::ZERO,
            direction: DEFAULT_KEY_LIGHT.normalize(),
            diffuse: Vec3::ONE,
            specular: Vec3::ONE,
            attenuation: [1.0, 0.0, 0.0],
        });
    }
    if let Some(ambient) = ambient {
        lighting.ambient = ambient;
    }
    lighting
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::{SHADES, demo_views, surface_colour, surface_colours, vase_mesh};

    #[test]
    fn colourings_rendered_together_are_the_bytes_of_each_rendered_alone() {
        // A small view of odd size that sees both background and surface.
        let geometry = vase_mesh(24).world();
        let bvh = SceneBvh::build(&geometry, crate::visibility::BvhPreset::FastestBuild);
        let view = demo_views()[0].view(37);
        let hits = view_hits(&bvh, &geometry, &view);
        assert!(hits.iter().any(|h| matches!(h, PixelHit::Background)));
        assert!(hits.iter().any(|h| matches!(h, PixelHit::Surface { .. })));
        let background = Vec3::splat(0.18);
        let together = render_hits_srgb8_each(&hits, &view, &|p, _| surface_colours(p), background);
        let srgb = crate::imaging::Srgb8Encoder::new();
        for (image, &shade) in together.iter().zip(&SHADES) {
            let alone = render_hits(&hits, &view, &|p, _| surface_colour(p, shade), background);
            let expected: Vec<u8> = alone
                .pixels
                .iter()
                .flat_map(|c| [srgb.encode(c.x), srgb.encode(c.y), srgb.encode(c.z)])
                .collect();
            assert_eq!(image, &expected, "shade {shade}");
        }
    }
}
