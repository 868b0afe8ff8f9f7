//! Which texels a painting sees: frustum, facing, BVH ray casts, the silhouette halo and
//! occlusion layers (paper sections 4.2 and 4.4.1; SPEC "Semantics", Visibility).
//!
//! The paper finds visible faces with a two-pass scan-line id buffer. paintbake works per
//! texel instead, with obvhs ray casts, so partially occluded faces still give their
//! visible texels to a painting. Per texel, cheapest test first:
//! 1. the face must not belong to a peeled layer (below) and must face the camera;
//! 2. the texel must project inside the image, far enough in that every bilinear tap is a
//!    real pixel (the paper drops faces that cross the image edge);
//! 3. nothing may lie between the eye and the texel's surface point: one any-hit ray with
//!    `tmax` just short of the point ([`RAY_EPSILON`] relative to the distance, which
//!    tolerates float error on the point's own and neighbouring faces, so there is no
//!    acne, yet stays far below any real wall thickness, so there are no leaks). With the
//!    default [`VisibilityMethod::DepthPrepass`] the first-hit buffer of test 4 answers
//!    first, and the ray is cast only where the buffer cannot prove the texel visible;
//! 4. the halo: the four pixels whose colours bilinear filtering mixes must see this
//!    same surface (the paper's pixel-wide halo around occluders). A first-hit buffer of
//!    the painting's pixels (the [`GBuffer`]) answers that. A tap that sees an occluder in
//!    front disqualifies the texel, so foreground colour never bleeds onto what lies
//!    behind; a tap that sees background, the back of a face, or a surface behind a
//!    silhouette is left out of the filter, so what lies behind never bleeds onto the
//!    silhouette's own rim either.
//!
//! ## Occlusion layers
//! Layer 0 of a view is what its camera sees. A face is *exposed* by a layer when it faces
//! the camera and all of it is visible at that layer (the paper: even partially occluded
//! faces are not used, so they stay for the next layer). Seven sample points per face
//! decide this, so layers depend on the mesh and camera alone, and a template and the
//! bake always agree whatever the atlas resolution. Layer k of a
//! view ignores the faces exposed by layers 0..k, both as targets and as occluders, and
//! from layer 1 on back-facing faces do not occlude either: peeling the front of a handle
//! removes the handle, not just its near skin. A texel on a face that is not exposed is
//! painted by every layer that sees it, so partly hidden faces are completed by the layer
//! behind. See docs/layers.md.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::{Vec2, Vec3, Vec3A};
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;
use rayon::prelude::*;

use crate::atlas::{Texel, TexelGeometry};
use crate::camera::Camera;
use crate::mesh::WorldGeometry;

mod depth;
mod edges;
mod halo;
mod hits;
mod lanes;
mod projection;

use depth::PlaneTriangles;
pub use hits::HitBuffer;
use hits::{PixelHit, pixel_centre, pixel_hits};
pub use projection::ViewProjection;

/// How far short of the target point a visibility ray stops, relative to its length.
pub const RAY_EPSILON: f32 = 1e-4;

/// BVH construction quality, from obvhs's presets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BvhPreset {
    FastestBuild,
    VeryFastBuild,
    FastBuild,
    /// obvhs's "about embree's build time, faster traversal": the default.
    #[default]
    MediumBuild,
    SlowBuild,
}

impl BvhPreset {
    fn params(self) -> obvhs::BvhBuildParams {
        use obvhs::BvhBuildParams as P;
        match self {
            BvhPreset::FastestBuild => P::fastest_build(),
            BvhPreset::VeryFastBuild => P::very_fast_build(),
            BvhPreset::FastBuild => P::fast_build(),
            BvhPreset::MediumBuild => P::medium_build(),
            BvhPreset::SlowBuild => P::slow_build(),
        }
    }
}

/// How a painting's texels are tested for occlusion (test 3 of the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VisibilityMethod {
    /// The reference: the first-hit buffer by one ray per pixel, and one any-hit ray per
    /// candidate texel.
    RayCast,
    /// The default: the first-hit buffer by rasterisation ([`GBuffer::rasterize`]), and a
    /// ray only for texels whose four bilinear taps cannot prove them visible, that is
    /// near occluder edges and creases. Where every tap's ray meets nothing nearer the eye
    /// than the texel but its own surface (a tap that sees this surface, or background or
    /// a surface behind it, as beside a silhouette) the texel is visible, and where one
    /// sees an occluder in front the halo rejects it whatever a ray would say, so only the
    /// texels in between need a ray. It disagrees with [`VisibilityMethod::RayCast`] only
    /// where an occluder slips between the four pixel centres, a sub-pixel detail the
    /// painting cannot show either (measured: tests/integration/prepass.rs, and
    /// `paintbake bench`).
    #[default]
    DepthPrepass,
}

/// The mesh's triangles in an obvhs compressed wide BVH.
pub struct SceneBvh {
    bvh: CwBvh,
    /// Triangles in BVH primitive order, for cache-friendly intersection.
    triangles: Vec<RtTriangle>,
    /// The mesh triangle behind each BVH primitive.
    triangle_of: Vec<u32>,
    rays: AtomicU64,
}

impl SceneBvh {
    /// Builds the BVH over every non-degenerate triangle.
    pub fn build(geometry: &WorldGeometry, preset: BvhPreset) -> Self {
        let mut ids = Vec::new();
        let tris: Vec<Triangle> = geometry
            .triangles
            .iter()
            .enumerate()
            .filter(|(t, _)| geometry.face_normals[*t] != Vec3::ZERO)
            .map(|(t, tri)| {
                ids.push(t as u32);
                let [v0, v1, v2] = tri.map(|i| Vec3A::from(geometry.positions[i as usize]));
                Triangle { v0, v1, v2 }
            })
            .collect();
        if tris.is_empty() {
            return SceneBvh {
                bvh: CwBvh::default(),
                triangles: Vec::new(),
                triangle_of: Vec::new(),
                rays: AtomicU64::new(0),
            };
        }
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            preset.params(),
            &mut std::time::Duration::default(),
        );
        let triangles = bvh
            .primitive_indices
            .iter()
            .map(|&i| RtTriangle::from(&tris[i as usize]))
            .collect();
        let triangle_of = bvh
            .primitive_indices
            .iter()
            .map(|&i| ids[i as usize])
            .collect();
        SceneBvh {
            bvh,
            triangles,
            triangle_of,
            rays: AtomicU64::new(0),
        }
    }

    /// How many rays have been cast.
    pub fn rays_cast(&self) -> u64 {
        self.rays.load(Ordering::Relaxed)
    }

    fn count(&self, n: u64) {
        self.rays.fetch_add(n, Ordering::Relaxed);
    }

    /// The nearest hit within `tmax` among triangles not ignored: (triangle, t).
    pub fn closest_hit(
        &self,
        origin: Vec3,
        direction: Vec3,
        tmax: f32,
        ignore: Option<&[bool]>,
    ) -> Option<(u32, f32)> {
        if self.triangles.is_empty() {
            return None;
        }
        let ray = Ray::new(origin.into(), direction.into(), 0.0, tmax);
        let mut hit = RayHit::none();
        let found = self.bvh.ray_traverse(ray, &mut hit, |ray, id| {
            if ignore.is_some_and(|ig| ig[self.triangle_of[id] as usize]) {
                f32::INFINITY
            } else {
                self.triangles[id].intersect(ray)
            }
        });
        found.then(|| (self.triangle_of[hit.primitive_id as usize], hit.t))
    }

    /// The nearest front-facing hit within `tmax` (glTF's single-sided default: a viewer
    /// never sees the inside of a face).
    pub fn closest_front_hit(
        &self,
        origin: Vec3,
        direction: Vec3,
        tmax: f32,
    ) -> Option<(u32, f32)> {
        if self.triangles.is_empty() {
            return None;
        }
        self.count(1);
        let ray = Ray::new(origin.into(), direction.into(), 0.0, tmax);
        let mut hit = RayHit::none();
        let found = self.bvh.ray_traverse(ray, &mut hit, |ray, id| {
            let triangle = &self.triangles[id];
            // RtTriangle's `ng` is the negated normal: front faces have ng·d > 0.
            if triangle.ng.dot(ray.direction) <= 0.0 {
                f32::INFINITY
            } else {
                triangle.intersect(ray)
            }
        });
        found.then(|| (self.triangle_of[hit.primitive_id as usize], hit.t))
    }

    /// Whether any triangle not ignored lies on the ray before `tmax`.
    pub fn occluded(
        &self,
        origin: Vec3,
        direction: Vec3,
        tmax: f32,
        ignore: Option<&[bool]>,
    ) -> bool {
        if self.triangles.is_empty() {
            return false;
        }
        let ray = Ray::new(origin.into(), direction.into(), 0.0, tmax);
        !self.bvh.ray_traverse_miss(ray, |ray, id| {
            if ignore.is_some_and(|ig| ig[self.triangle_of[id] as usize]) {
                f32::INFINITY
            } else {
                self.triangles[id].intersect(ray)
            }
        })
    }

    /// The baseline of `paintbake bench`: one occlusion ray from each view's eye to every
    /// texel, with nothing around it (no culling, no buffer, no projection, no sampling).
    /// Returns how many rays found an occluder, so the work cannot be optimised away.
    pub fn rays_to_every_texel(&self, texels: &[Texel], views: &[View]) -> u64 {
        views
            .iter()
            .map(|view| {
                texels
                    .par_iter()
                    .map(|t| {
                        let (origin, direction, distance) = ray_to(&view.camera, t.position);
                        let tmax = distance * (1.0 - RAY_EPSILON);
                        self.occluded(origin, direction, tmax, None) as u64
                    })
                    .sum::<u64>()
            })
            .sum()
    }
}

/// The painting's pixels' first hits: what each pixel of the image shows.
#[derive(Clone, Debug)]
pub struct GBuffer {
    pub width: u32,
    pub height: u32,
    /// The triangle each pixel sees, or `u32::MAX` for background.
    pub triangle: Vec<u32>,
    /// Distance along the pixel's ray to that hit.
    pub t: Vec<f32>,
}

impl GBuffer {
    pub const MISS: u32 = u32::MAX;

    /// Casts one ray through every pixel centre, ignoring `ignore`d triangles.
    pub fn render(
        bvh: &SceneBvh,
        camera: &Camera,
        width: u32,
        height: u32,
        ignore: Option<&[bool]>,
    ) -> Self {
        let rows: Vec<(Vec<u32>, Vec<f32>)> = (0..height)
            .into_par_iter()
            .map(|y| {
                let mut tris = Vec::with_capacity(width as usize);
                let mut ts = Vec::with_capacity(width as usize);
                for x in 0..width {
                    let uv = Vec2::new(
                        (x as f32 + 0.5) / width as f32,
                        (y as f32 + 0.5) / height as f32,
                    );
                    let (origin, direction) = camera.ray(uv);
                    match bvh.closest_hit(origin, direction, f32::INFINITY, ignore) {
                        Some((tri, t)) => {
                            tris.push(tri);
                            ts.push(t);
                        }
                        None => {
                            tris.push(Self::MISS);
                            ts.push(f32::INFINITY);
                        }
                    }
                }
                bvh.count(width as u64);
                (tris, ts)
            })
            .collect();
        let mut triangle = Vec::with_capacity((width * height) as usize);
        let mut t = Vec::with_capacity((width * height) as usize);
        for (tris, ts) in rows {
            triangle.extend(tris);
            t.extend(ts);
        }
        GBuffer {
            width,
            height,
            triangle,
            t,
        }
    }
}

/// One painting's view: its camera, image size, layer and whether occlusion applies.
#[derive(Clone, Copy, Debug)]
pub struct View {
    pub camera: Camera,
    /// Size of the painting's images in pixels (the largest of its shade images).
    pub width: u32,
    pub height: u32,
    pub layer: u32,
    /// `false` turns off occlusion culling (the paper's plants): only frustum and facing.
    pub occlusion: bool,
}

/// Where a visible texel lands in the painting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sight {
    /// Normalised image coordinates of the texel's surface point.
    pub uv: Vec2,
    /// Angle between the texel's face normal and the direction to the eye, radians
    /// ([`view_angle`]).
    pub angle: f32,
    /// Which of the four bilinear taps of the view's pixel grid see this surface (bit 0
    /// top-left, 1 top-right, 2 bottom-left, 3 bottom-right); see [`halo::HaloTaps`].
    pub taps: u8,
    /// World size of one of the view's pixels at the texel's depth, for filters that
    /// compare it with the texel's size ([`crate::sampling::PaintingFilter::Footprint`]).
    pub pixel: f32,
}

/// Every bilinear tap usable.
pub const ALL_TAPS: u8 = 0b1111;

/// What a view's texel test found, for layer bookkeeping and reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Class {
    /// Back-facing, degenerate or on a peeled face.
    Excluded,
    Outside,
    Occluded,
    Visible,
}

/// Which texels `view` sees geometrically (tests 1-3, no halo, no mask): the reference
/// set that coverage is measured against ("coverage of what the views see").
pub fn seen_texels(
    bvh: &SceneBvh,
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    view: &View,
) -> Vec<bool> {
    let state = layer_faces(bvh, geometry, view);
    texels
        .texels
        .par_iter()
        .map(|t| classify(bvh, view, &state, t.triangle, t.position).0 == Class::Visible)
        .collect()
}

/// Barycentric sample points that stand for a whole face when deciding whether a layer
/// exposes it: the centroid, and points near each corner and each edge midpoint (pulled
/// slightly inwards so that shared edges do not decide for both neighbours).
const FACE_SAMPLES: [[f32; 3]; 7] = [
    [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
    [0.9, 0.05, 0.05],
    [0.05, 0.9, 0.05],
    [0.05, 0.05, 0.9],
    [0.475, 0.475, 0.05],
    [0.05, 0.475, 0.475],
    [0.475, 0.05, 0.475],
];

/// The per-face tables of a view at one layer.
#[derive(Clone, Debug)]
pub struct LayerFaces {
    /// Faces whose geometric normal points towards the camera.
    front: Vec<bool>,
    /// Faces exposed by earlier layers.
    peeled: Vec<bool>,
    /// Faces that neither occlude nor receive paint at this layer.
    pub ignore: Vec<bool>,
}

/// Computes, for every texel, whether `view` sees it and where: `None` for texels the
/// painting must not colour. Uses the default [`VisibilityMethod`].
pub fn sights(
    bvh: &SceneBvh,
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    view: &View,
) -> Vec<Option<Sight>> {
    ViewVisibility::new(bvh, geometry, view, VisibilityMethod::default()).sights(
        bvh,
        geometry,
        &texels.texels,
    )
}

/// What a view's visibility tests need, prepared once per painting so that the atlas can
/// be tested tile by tile: the layer tables and the first-hit buffer.
pub struct ViewVisibility {
    pub view: View,
    pub method: VisibilityMethod,
    pub faces: LayerFaces,
    /// The first-hit buffer at the view's image size, as the halo test reads it; `None`
    /// without occlusion culling.
    pub buffer: Option<HitBuffer>,
}

/// The most bytes a view's visibility holds per pixel of its image: the ray-cast
/// reference's first-hit buffer (triangle and distance) beside the hits made from it,
/// while they are made. The depth pre-pass holds less: a band of rows at a time while it
/// rasterises, then 8 bytes for each pixel of the rows' spans ([`HitBuffer`]).
pub const BYTES_PER_VIEW_PIXEL: usize = 16;

impl ViewVisibility {
    /// Bytes this visibility holds on the heap: the layer tables and the hit buffer.
    pub fn heap_bytes(&self) -> usize {
        let faces = self.faces.front.len() + self.faces.peeled.len() + self.faces.ignore.len();
        faces + self.buffer.as_ref().map_or(0, HitBuffer::heap_bytes)
    }

    pub fn new(
        bvh: &SceneBvh,
        geometry: &WorldGeometry,
        view: &View,
        method: VisibilityMethod,
    ) -> Self {
        Self::with_faces(
            bvh,
            geometry,
            view,
            method,
            layer_faces(bvh, geometry, view),
        )
    }

    /// [`ViewVisibility::new`] with the view's layer tables already computed (they depend
    /// on the mesh, camera and layer, not on the image size, so a bake of mip levels
    /// computes them once).
    pub fn with_faces(
        bvh: &SceneBvh,
        geometry: &WorldGeometry,
        view: &View,
        method: VisibilityMethod,
        faces: LayerFaces,
    ) -> Self {
        Self::with_projection(bvh, geometry, view, method, faces, None)
    }

    /// [`ViewVisibility::with_faces`] with the mesh already projected for the view's
    /// camera and layer tables (at any image size: a painting's mip levels share one).
    pub fn with_projection(
        bvh: &SceneBvh,
        geometry: &WorldGeometry,
        view: &View,
        method: VisibilityMethod,
        faces: LayerFaces,
        projection: Option<&ViewProjection>,
    ) -> Self {
        debug_assert!(projection.is_none_or(|p| p.serves(view)));
        let buffer = view.occlusion.then(|| match method {
            VisibilityMethod::RayCast => {
                let g = GBuffer::render(
                    bvh,
                    &view.camera,
                    view.width,
                    view.height,
                    Some(&faces.ignore),
                );
                HitBuffer::from_dense(g.width, g.height, &pixel_hits(&g, view, geometry, &faces))
            }
            VisibilityMethod::DepthPrepass => {
                let projected;
                let plane = match projection.and_then(|p| p.plane.as_ref()) {
                    Some(plane) => plane,
                    None => {
                        projected =
                            PlaneTriangles::project(geometry, &view.camera, Some(&faces.ignore));
                        &projected
                    }
                };
                HitBuffer::rasterize(plane, view.width, view.height, geometry, &faces)
            }
        });
        ViewVisibility {
            view: *view,
            method,
            faces,
            buffer,
        }
    }

    /// The sights of `texels` (any subset of the atlas's texels, such as a tile).
    pub fn sights(
        &self,
        bvh: &SceneBvh,
        geometry: &WorldGeometry,
        texels: &[Texel],
    ) -> Vec<Option<Sight>> {
        texels
            .par_iter()
            .map(|texel| self.sight(bvh, geometry, texel))
            .collect()
    }

    /// Per triangle: whether any point of it can pass tests 1-2 (the face is paintable
    /// and, when `frustum`, its projection reaches the image's usable area). A point of a
    /// triangle projects into the projection of its corners when all three lie in front
    /// of the eye, so a triangle whose corners' bounds miss the usable area (by more than
    /// a rounding margin) has no texel that frame tests would pass. The corners' bounds
    /// come from `projection` when the view's triangles were projected already.
    pub fn accepted_triangles(
        &self,
        geometry: &WorldGeometry,
        frustum: bool,
        projection: Option<&ViewProjection>,
    ) -> Vec<bool> {
        Self::accepted_for(&self.view, &self.faces, geometry, frustum, projection)
    }

    /// [`ViewVisibility::accepted_triangles`] of `view` at layer tables `faces`, without
    /// the rest of its visibility.
    pub fn accepted_for(
        view: &View,
        faces: &LayerFaces,
        geometry: &WorldGeometry,
        frustum: bool,
        projection: Option<&ViewProjection>,
    ) -> Vec<bool> {
        debug_assert!(projection.is_none_or(|p| p.serves(view)));
        (0..geometry.triangles.len() as u32)
            .into_par_iter()
            .map(|t| {
                if !faces.paintable(t) {
                    return false;
                }
                if !frustum {
                    return true;
                }
                let bounds = match projection {
                    Some(p) => p.bounds[t as usize],
                    None => projection::corner_bounds(&view.camera, geometry, t),
                };
                projection::reaches_image(bounds, view.width, view.height)
            })
            .collect()
    }

    /// Tests 1-4 of the module doc for one texel (or a sample point inside one). The bake
    /// asks for many at once ([`ViewVisibility::sights_into`]), with the same results.
    #[inline(always)]
    pub fn sight(&self, bvh: &SceneBvh, geometry: &WorldGeometry, texel: &Texel) -> Option<Sight> {
        if !self.in_lanes() {
            // Tests 1-3 with a ray (the ray-cast reference method, or tests 1-2 alone for a
            // view without occlusion culling); the lane below then repeats test 2 and adds
            // the halo test where there is a buffer.
            let (class, _) = classify(bvh, &self.view, &self.faces, texel.triangle, texel.position);
            if class != Class::Visible {
                return None;
            }
        }
        self.sight_in_one_lane(bvh, geometry, texel)
    }
}

/// α of the automatic mask (paper 4.4.2): the angle between triangle `tri`'s geometric
/// normal and the unit direction `to_eye`. The face normal, not the interpolated shading
/// normal, because the mask stands for how well the painting's pixels sample the surface,
/// and that is the true surface's foreshortening: on a smooth-shaded low-poly box the
/// shading normal of a face seen edge-on can face the camera, and would give a grazing,
/// blurred view the weight of a frontal one.
pub fn view_angle(geometry: &WorldGeometry, tri: u32, to_eye: Vec3) -> f32 {
    lanes::angle_of(geometry.face_normals[tri as usize].dot(to_eye))
}

impl LayerFaces {
    /// Whether this layer's painting may colour triangle `tri`.
    pub fn paintable(&self, tri: u32) -> bool {
        self.front[tri as usize] && !self.peeled[tri as usize]
    }
}

/// The layer tables of `view`: front-facing faces, the faces peeled by the layers below
/// `view.layer`, and what the layer therefore ignores.
pub fn layer_faces(bvh: &SceneBvh, geometry: &WorldGeometry, view: &View) -> LayerFaces {
    let front: Vec<bool> = geometry
        .triangles
        .iter()
        .zip(&geometry.face_normals)
        .map(|(tri, n)| {
            let p = geometry.positions[tri[0] as usize];
            *n != Vec3::ZERO && n.dot(view.camera.to_camera(p)) > 0.0
        })
        .collect();
    let faces = geometry.triangles.len();
    let mut state = LayerFaces {
        front,
        peeled: vec![false; faces],
        ignore: vec![false; faces],
    };
    // Without occlusion culling (the paper's plants) nothing hides anything, so there is
    // nothing to peel: every layer of such a view is its layer 0.
    let layers = if view.occlusion { view.layer } else { 0 };
    for layer in 0..layers {
        state.ignore = ignore_table(&state, layer);
        let exposed: Vec<bool> = (0..faces)
            .into_par_iter()
            .map(|f| {
                if state.peeled[f] || !state.front[f] {
                    return false;
                }
                let corners = geometry.triangles[f].map(|i| geometry.positions[i as usize]);
                FACE_SAMPLES.iter().all(|w| {
                    let p = corners[0] * w[0] + corners[1] * w[1] + corners[2] * w[2];
                    classify(bvh, view, &state, f as u32, p).0 == Class::Visible
                })
            })
            .collect();
        for (peeled, exposed) in state.peeled.iter_mut().zip(exposed) {
            *peeled |= exposed;
        }
    }
    state.ignore = ignore_table(&state, view.layer);
    state
}

fn ignore_table(state: &LayerFaces, layer: u32) -> Vec<bool> {
    state
        .peeled
        .iter()
        .zip(&state.front)
        .map(|(&peeled, &front)| peeled || (layer >= 1 && !front))
        .collect()
}

/// Tests 1-3 of the module doc for one surface point of triangle `tri`.
fn classify(bvh: &SceneBvh, view: &View, state: &LayerFaces, tri: u32, p: Vec3) -> (Class, Vec2) {
    let (class, uv) = frame_test(view, state, tri, p);
    if class != Class::Visible || !view.occlusion {
        return (class, uv);
    }
    if occlusion_ray(bvh, view, state, p) {
        (Class::Occluded, uv)
    } else {
        (Class::Visible, uv)
    }
}

/// Tests 1-2 of the module doc: the face is paintable and the point projects far enough
/// inside the image. `Visible` here means "a candidate for test 3".
#[inline(always)]
fn frame_test(view: &View, state: &LayerFaces, tri: u32, p: Vec3) -> (Class, Vec2) {
    if state.peeled[tri as usize] || !state.front[tri as usize] {
        return (Class::Excluded, Vec2::ZERO);
    }
    let Some(projected) = view.camera.project(p) else {
        return (Class::Outside, Vec2::ZERO);
    };
    let uv = projected.uv;
    // Every bilinear tap must be a real pixel: half a pixel in from each edge.
    let margin = Vec2::new(0.5 / view.width as f32, 0.5 / view.height as f32);
    if uv.x < margin.x || uv.y < margin.y || uv.x > 1.0 - margin.x || uv.y > 1.0 - margin.y {
        return (Class::Outside, uv);
    }
    (Class::Visible, uv)
}

/// Test 3 of the module doc: whether anything the layer does not ignore lies between the
/// eye and `p`.
fn occlusion_ray(bvh: &SceneBvh, view: &View, state: &LayerFaces, p: Vec3) -> bool {
    let (origin, direction, distance) = ray_to(&view.camera, p);
    let tmax = distance * (1.0 - RAY_EPSILON);
    bvh.count(1);
    bvh.occluded(origin, direction, tmax, Some(&state.ignore))
}

/// The ray from the camera to `p`: origin, unit direction and distance.
fn ray_to(camera: &Camera, p: Vec3) -> (Vec3, Vec3, f32) {
    match camera.projection {
        crate::camera::Projection::Perspective { .. } => {
            let d = p - camera.eye;
            let distance = d.length();
            (camera.eye, d / distance, distance)
        }
        crate::camera::Projection::Orthographic { .. } => {
            let forward = camera.forward();
            let depth = (p - camera.eye).dot(forward);
            (p - forward * depth, forward, depth)
        }
    }
}

/// The least bilinear weight the usable taps of a footprint must carry (see
/// [`halo::HaloTaps`]); below it the texel lies too far beyond its surface's pixels.
pub const MIN_TAP_WEIGHT: f32 = 0.25;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Projection;
    use crate::mesh::Mesh;
    use glam::Vec2;

    /// Two facing-forward unit quads, `gap` apart along z, with UVs side by side.
    fn two_walls(gap: f32) -> (WorldGeometry, TexelGeometry) {
        let mut positions = Vec::new();
        let mut uvs = Vec::new();
        let mut indices = Vec::new();
        for (wall, z) in [(0u32, 0.0f32), (1, -gap)] {
            let base = positions.len() as u32;
            for (x, y) in [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                positions.push(Vec3::new(x, y, z));
                uvs.push(Vec2::new(
                    0.05 + wall as f32 * 0.5 + (x + 0.5) * 0.4,
                    0.3 + (0.5 - y) * 0.4,
                ));
            }
            indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
        let geometry = Mesh::single("walls", positions, indices, Some(uvs)).world();
        let texels = TexelGeometry::rasterize(&geometry, 128);
        (geometry, texels)
    }

    fn view_from(direction: Vec3) -> View {
        let camera = Camera::new(
            direction * 3.0,
            Vec3::ZERO,
            Vec3::Y,
            Projection::Perspective { fov_y: 0.6 },
            1.0,
        )
        .unwrap();
        View {
            camera,
            width: 256,
            height: 256,
            layer: 0,
            occlusion: true,
        }
    }

    /// Counts (front wall texels seen, back wall texels seen, interior texels per wall).
    fn seen_per_wall(gap: f32, direction: Vec3) -> (usize, usize, usize) {
        let (geometry, texels) = two_walls(gap);
        let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
        let seen = sights(&bvh, &geometry, &texels, &view_from(direction));
        let mut counts = (0, 0, 0);
        for (t, s) in texels.texels.iter().zip(&seen) {
            if !t.interior {
                continue;
            }
            // Triangles 0 and 1 are the front wall.
            if t.triangle < 2 {
                counts.2 += 1;
                counts.0 += s.is_some() as usize;
            } else {
                counts.1 += s.is_some() as usize;
            }
        }
        counts
    }

    #[test]
    fn heap_bytes_counts_every_per_pixel_buffer() {
        // The bake's visibility cache budgets by this figure: one 8-byte hit per pixel
        // from each row's first hit to its last, plus the shared background hit, 16
        // bytes per row (the first-hit buffer's own arrays are gone once the hits are
        // made), and three bytes per triangle.
        let (geometry, _) = two_walls(0.1);
        let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
        let v = ViewVisibility::new(
            &bvh,
            &geometry,
            &view_from(Vec3::Z),
            VisibilityMethod::default(),
        );
        let buffer = v.buffer.as_ref().unwrap();
        let dense = buffer.dense();
        let spans: usize = dense
            .chunks(buffer.width as usize)
            .map(|row| {
                let first = row.iter().position(|h| !h.is_miss());
                let last = row.iter().rposition(|h| !h.is_miss());
                first.zip(last).map_or(0, |(first, last)| last + 1 - first)
            })
            .sum();
        // The walls fill part of the view: the spans hold less than the whole image.
        assert!(
            spans > 0 && spans < dense.len() / 2,
            "{spans} of {}",
            dense.len()
        );
        assert_eq!(std::mem::size_of::<PixelHit>(), 8);
        assert_eq!(v.heap_bytes(), 256 * 16 + (1 + spans) * 8 + 4 * 3);
    }

    #[test]
    fn a_thin_wall_hides_what_is_behind_it_without_acne() {
        // One millimetre at three metres: 3e-4 of the distance, three times RAY_EPSILON.
        for direction in [Vec3::Z, Vec3::new(0.5, 0.2, 1.0).normalize()] {
            let (front, back, total) = seen_per_wall(1e-3, direction);
            assert_eq!(
                back, 0,
                "texels behind the wall leaked through from {direction}"
            );
            // Only the rim (halo against the background) may be dropped.
            assert!(
                front as f32 >= 0.93 * total as f32,
                "acne: {front} of {total} seen from {direction}"
            );
        }
    }

    #[test]
    fn grazing_views_see_the_whole_wall_without_acne() {
        // 80 degrees from the normal: the wall is a thin sliver in the image. (The wall
        // behind, 0.2 m back, peeks out beside it at this angle, so it is not checked.)
        let direction = Vec3::new(80f32.to_radians().sin(), 0.0, 80f32.to_radians().cos());
        let (front, _, total) = seen_per_wall(0.2, direction);
        assert!(
            front as f32 >= 0.8 * total as f32,
            "grazing acne: {front} of {total}"
        );
    }

    #[test]
    fn layer_one_peels_the_front_wall() {
        let (geometry, texels) = two_walls(0.2);
        let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
        let mut view = view_from(Vec3::Z);
        view.layer = 1;
        let seen = sights(&bvh, &geometry, &texels, &view);
        let (mut front, mut back, mut back_total) = (0, 0, 0);
        for (t, s) in texels.texels.iter().zip(&seen) {
            if t.interior && t.triangle < 2 {
                front += s.is_some() as usize;
            } else if t.interior {
                back_total += 1;
                back += s.is_some() as usize;
            }
        }
        assert_eq!(
            front, 0,
            "the exposed front wall is not painted again on layer 1"
        );
        assert!(
            back as f32 >= 0.9 * back_total as f32,
            "layer 1 sees {back} of {back_total} behind"
        );
    }
}
