//! What a painting's mip levels share of its visibility: the mesh as its camera projects
//! it, which does not depend on the image's size.
//!
//! A painting with hand-painted levels is baked at every level from the first hand-painted
//! one down to a single pixel (`bake::chains`): the same camera and layer tables at ever
//! smaller images. Each level needs a first-hit buffer and the per-triangle frustum test,
//! and both used to project every triangle afresh, so that the smallest levels, a few
//! pixels wide, cost as much as projecting the whole mesh. On the demo scene at 1024² the
//! levels' visibility was a tenth of the bake (issue 14). A [`ViewProjection`] is made
//! once per painting; each level then only places the projected outlines on its pixel
//! grid and compares the corner bounds with its own margin. Both give the level exactly
//! what projecting it afresh gives, because the level-0 path goes through the same
//! functions.

use glam::Vec2;
use rayon::prelude::*;

use super::depth::PlaneTriangles;
use super::{LayerFaces, View, VisibilityMethod};
use crate::camera::Camera;
use crate::mesh::WorldGeometry;

/// A view's triangles projected once, for all its image sizes.
pub struct ViewProjection {
    camera: Camera,
    /// The outlines the depth pre-pass rasterises: present when the view is occlusion
    /// culled by that method, the only case that rasterises.
    pub(super) plane: Option<PlaneTriangles>,
    /// Per triangle, the bounds of its corners in normalised image coordinates
    /// ([`corner_bounds`]).
    pub(super) bounds: Vec<[Vec2; 2]>,
}

impl ViewProjection {
    /// Projects `geometry` for `view` at layer tables `faces` (only the camera, layer and
    /// occlusion of `view` matter, not its size).
    pub fn new(
        geometry: &WorldGeometry,
        view: &View,
        method: VisibilityMethod,
        faces: &LayerFaces,
    ) -> Self {
        let rasterised = view.occlusion && method == VisibilityMethod::DepthPrepass;
        let (plane, bounds) = rayon::join(
            || {
                rasterised
                    .then(|| PlaneTriangles::project(geometry, &view.camera, Some(&faces.ignore)))
            },
            || {
                // Each vertex projected once rather than once per triangle that has it
                // (six, on a closed mesh): the same projections, so the same bounds.
                let corners: Vec<Option<Vec2>> = geometry
                    .positions
                    .par_iter()
                    .map(|&p| view.camera.project(p).map(|q| q.uv))
                    .collect();
                geometry
                    .triangles
                    .par_iter()
                    .map(|tri| bounds_of(tri.map(|v| corners[v as usize])))
                    .collect()
            },
        );
        ViewProjection {
            camera: view.camera,
            plane,
            bounds,
        }
    }

    /// Bytes on the heap.
    pub fn heap_bytes(&self) -> usize {
        let plane = self.plane.as_ref().map_or(0, PlaneTriangles::heap_bytes);
        plane + self.bounds.len() * std::mem::size_of::<[Vec2; 2]>()
    }

    /// Whether this projection was made for `view`'s camera (any image size).
    pub fn serves(&self, view: &View) -> bool {
        self.camera == view.camera
    }
}

/// The bounds (lowest, highest) of triangle `t`'s corners in `camera`'s normalised image
/// coordinates; the whole plane when a corner lies behind the eye, where the bounds say
/// nothing and the per-texel test decides.
pub(super) fn corner_bounds(camera: &Camera, geometry: &WorldGeometry, t: u32) -> [Vec2; 2] {
    bounds_of(
        geometry.triangles[t as usize]
            .map(|v| camera.project(geometry.positions[v as usize]).map(|q| q.uv)),
    )
}

/// [`corner_bounds`] of a triangle whose corners project to `corners` (`None` behind the
/// eye).
fn bounds_of(corners: [Option<Vec2>; 3]) -> [Vec2; 2] {
    let mut lo = Vec2::splat(f32::INFINITY);
    let mut hi = Vec2::splat(f32::NEG_INFINITY);
    for corner in corners {
        match corner {
            Some(uv) => {
                lo = lo.min(uv);
                hi = hi.max(uv);
            }
            None => return [Vec2::NEG_INFINITY, Vec2::INFINITY],
        }
    }
    [lo, hi]
}

/// Whether bounds `[lo, hi]` reach the usable area of an image of `width` × `height`
/// pixels: inside the half-pixel margin every bilinear tap needs, give or take a
/// rounding slack.
pub(super) fn reaches_image([lo, hi]: [Vec2; 2], width: u32, height: u32) -> bool {
    let margin = Vec2::new(0.5 / width as f32, 0.5 / height as f32);
    let slack = 1e-4;
    !(hi.x < margin.x - slack
        || hi.y < margin.y - slack
        || lo.x > 1.0 - margin.x + slack
        || lo.y > 1.0 - margin.y + slack)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::visibility::{BvhPreset, GBuffer, SceneBvh, ViewVisibility, layer_faces};

    /// Every level of a painting's chain, made with the projection of its full-size view,
    /// must see what it sees when it projects the mesh itself: the same first-hit buffer
    /// to the bit and the same accepted triangles, for a layer-0 view and a peeled one.
    #[test]
    fn levels_sharing_one_projection_see_what_they_see_alone() {
        let geometry = crate::demo::vase_mesh(48).world();
        let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
        let method = VisibilityMethod::DepthPrepass;
        let views = crate::demo::demo_views();
        for demo in [
            &views[0],
            views.iter().find(|v| v.layer > 0).expect("a peeled view"),
        ] {
            let full = demo.view(200);
            let faces = layer_faces(&bvh, &geometry, &full);
            let projection = ViewProjection::new(&geometry, &full, method, &faces);
            let largest =
                ViewVisibility::accepted_for(&full, &faces, &geometry, true, Some(&projection));
            for size in [100, 50, 25, 12, 3, 1] {
                let view = View {
                    width: size,
                    height: size,
                    ..full
                };
                let alone =
                    ViewVisibility::with_faces(&bvh, &geometry, &view, method, faces.clone());
                let shared = ViewVisibility::with_projection(
                    &bvh,
                    &geometry,
                    &view,
                    method,
                    faces.clone(),
                    Some(&projection),
                );
                let bits = |v: &ViewVisibility| {
                    let buffer = v.buffer.as_ref().unwrap();
                    let hits = buffer.dense().into_iter().map(|h| (h.tag, h.t.to_bits()));
                    hits.collect::<Vec<_>>()
                };
                let (a, b) = (bits(&alone), bits(&shared));
                assert!(a == b, "{} at {size}", demo.name);
                let accepted = alone.accepted_triangles(&geometry, true, None);
                assert_eq!(
                    accepted,
                    shared.accepted_triangles(&geometry, true, Some(&projection)),
                    "{} at {size}",
                    demo.name
                );
                // A smaller level accepts no triangle the largest rejects, so the levels
                // may share the largest one's table (`bake::prepared::Prepared::new`).
                assert!(
                    accepted.iter().zip(&largest).all(|(&a, &l)| l || !a),
                    "{} at {size}",
                    demo.name
                );
                // At one pixel the margin leaves only the middle of the image, so the
                // frustum test rejects triangles and the bounds it compared decided.
                if size == 1 {
                    let paintable = (0..geometry.triangles.len() as u32)
                        .filter(|&t| faces.paintable(t))
                        .count();
                    let kept = accepted.iter().filter(|&&a| a).count();
                    assert!(
                        kept < paintable,
                        "{} at {size}: {kept} of {paintable}",
                        demo.name
                    );
                }
                assert!(a.iter().any(|&(tag, _)| tag != GBuffer::MISS));
            }
        }
    }
}
