//! Images of the mesh seen from a painting's camera.
//!
//! [`render_view`] casts one ray per pixel with the same layer rules as the bake (a
//! layer-k view does not see the faces layers below k expose) and colours each pixel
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

/// What every pixel of `view` shows, row-major.
pub fn view_hits(bvh: &SceneBvh, geometry: &WorldGeometry, view: &View) -> Vec<PixelHit> {
    let ignore = layer_faces(bvh, geometry, view);
    let g = GBuffer::render(
        bvh,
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
    let pixels = view_hits(bvh, geometry, view)
        .par_iter()
        .map(|hit| match *hit {
            PixelHit::Surface {
                position, normal, ..
            } => colour(position, normal).extend(1.0),
            PixelHit::Background => background.extend(1.0),
        })
        .collect::<Vec<Vec4>>();
    LinearImage {
        width: view.width,
        height: view.height,
        pixels,
    }
}

/// The interpolated vertex normal of triangle `tri` at point `p` on it.
pub fn shading_normal(geometry: &WorldGeometry, tri: u32, p: Vec3) -> Vec3 {
    let [a, b, c] = geometry.triangles[tri as usize].map(|i| i as usize);
    let (pa, pb, pc) = (
        geometry.positions[a],
        geometry.positions[b],
        geometry.positions[c],
    );
    let n = (pb - pa).cross(pc - pa);
    let area = n.length_squared();
    if area == 0.0 {
        return geometry.face_normals[tri as usize];
    }
    let wb = (p - pa).cross(pc - pa).dot(n) / area;
    let wc = (pb - pa).cross(p - pa).dot(n) / area;
    let wa = 1.0 - wb - wc;
    (geometry.normals[a] * wa + geometry.normals[b] * wb + geometry.normals[c] * wc)
        .try_normalize()
        .unwrap_or(geometry.face_normals[tri as usize])
}
