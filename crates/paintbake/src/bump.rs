//! Bump mapping: the blended height atlas becomes a tangent-space normal map (paper
//! 4.1.1: "if there is a bump map image then we alter the normal before calculating the
//! shade value", after Blinn's bump mapping as in Foley et al.).
//!
//! A height h (bump image value × `bump_depth`, scene units) displaces the surface along
//! its normal N. To first order the displaced surface's normal is n' = normalize(N - ∇h),
//! where ∇h = h_u ∇u + h_v ∇v is the surface gradient of the height: h_u and h_v are the
//! atlas-space derivatives (finite differences between neighbouring texels) and ∇u, ∇v the
//! world-space gradients of the atlas coordinates on the texel's triangle.
//!
//! n' is stored in the frame the runtime shader decodes with (shaders/paintbake.frag):
//! T = normalize(interpolated tangent), B = w · cross(N, T), N = normalize(interpolated
//! normal), n = normalize(mat3(T, B, N) · c). Encoding solves that system for c, so the
//! decoded normal equals n' up to 8-bit quantisation whatever the frame's skew.
//!
//! Pure: no file IO.

use glam::{Mat3, Vec2, Vec3, Vec4};
use rayon::prelude::*;

use crate::atlas::TexelGeometry;
use crate::atlas::dilate::filled_atlas;
use crate::mesh::WorldGeometry;

/// The flat normal (0, 0, 1) encoded.
pub const FLAT: Vec4 = Vec4::new(0.5, 0.5, 1.0, 1.0);

/// The tangent-space normal map of `height` (a full `resolution²` atlas of bump values,
/// gutters filled) with `depth` scene units per unit of bump value. Needs the geometry's
/// tangents (see [`crate::mesh::tangents::generate`]).
pub fn normal_map(
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    height: &[f32],
    depth: f32,
) -> Vec<Vec4> {
    assert_eq!(
        geometry.tangents.len(),
        geometry.positions.len(),
        "normal maps need tangents: generate them before baking bump images"
    );
    let res = texels.resolution as usize;
    let gradients: Vec<Option<(Vec3, Vec3)>> = (0..geometry.triangles.len())
        .into_par_iter()
        .map(|t| uv_gradients(geometry, t))
        .collect();
    // Whether atlas position (x, y) holds a texel of the surface (interior or rim): only
    // those heights belong to a chart; the gutter beyond is filler.
    let is_texel = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && (x as usize) < res
            && (y as usize) < res
            && texels.index[y as usize * res + x as usize] != u32::MAX
    };
    let h = |x: i64, y: i64| height[y as usize * res + x as usize] * depth;
    // A derivative per texel: central where both neighbours are surface, one-sided at a
    // chart's edge, zero for a texel alone in its row or column.
    let derivative = |x: i64, y: i64, dx: i64, dy: i64| -> f32 {
        let (back, ahead) = (is_texel(x - dx, y - dy), is_texel(x + dx, y + dy));
        match (back, ahead) {
            (true, true) => (h(x + dx, y + dy) - h(x - dx, y - dy)) * 0.5,
            (false, true) => h(x + dx, y + dy) - h(x, y),
            (true, false) => h(x, y) - h(x - dx, y - dy),
            (false, false) => 0.0,
        }
    };
    let encoded = |texel: &crate::atlas::Texel| -> Vec4 {
        let Some((grad_u, grad_v)) = gradients[texel.triangle as usize] else {
            return FLAT;
        };
        let (x, y) = (texel.x as i64, texel.y as i64);
        // Per unit of u and v: one texel is 1/res of the atlas.
        let h_u = derivative(x, y, 1, 0) * res as f32;
        let h_v = derivative(x, y, 0, 1) * res as f32;
        let n = texel.normal(geometry);
        let perturbed = (n - (h_u * grad_u + h_v * grad_v)).normalize_or(n);
        let frame = decoding_frame(geometry, texel.triangle, texel.bary, n);
        encode(frame, perturbed)
    };
    // Encoded straight into the atlas, band by band: a buffer of every texel's encoding
    // first would be another 0.9 GB at 8192².
    filled_atlas(texels, FLAT, |i| Some(encoded(&texels.texels[i])))
}

/// World-space gradients of u and v over triangle `t`: the vectors in its plane whose dot
/// products with the edges give the edges' UV differences. `None` for triangles without
/// area in space or in UV.
fn uv_gradients(geometry: &WorldGeometry, t: usize) -> Option<(Vec3, Vec3)> {
    let [a, b, c] = geometry.triangles[t].map(|i| i as usize);
    let (e1, e2) = (
        geometry.positions[b] - geometry.positions[a],
        geometry.positions[c] - geometry.positions[a],
    );
    let (d1, d2): (Vec2, Vec2) = (
        geometry.uvs[b] - geometry.uvs[a],
        geometry.uvs[c] - geometry.uvs[a],
    );
    // g = α e1 + β e2 with [e1·e1 e1·e2; e1·e2 e2·e2] (α, β) = (d1, d2) for each of u, v.
    let (g11, g12, g22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let det = g11 * g22 - g12 * g12;
    // NaN-safe: a NaN determinant fails the `is_normal` test as well.
    let degenerate = det.abs() <= 1e-20 * g11.max(g22).powi(2) || !det.is_normal();
    if degenerate || d1.perp_dot(d2).abs() < 1e-14 {
        return None;
    }
    let solve = |r1: f32, r2: f32| {
        let alpha = (g22 * r1 - g12 * r2) / det;
        let beta = (g11 * r2 - g12 * r1) / det;
        alpha * e1 + beta * e2
    };
    Some((solve(d1.x, d2.x), solve(d1.y, d2.y)))
}

/// The matrix the runtime shader decodes normals with at barycentrics `bary` of `tri`,
/// given the renormalised interpolated normal `n`.
pub fn decoding_frame(geometry: &WorldGeometry, tri: u32, bary: Vec2, n: Vec3) -> Mat3 {
    let [a, b, c] = geometry.triangles[tri as usize].map(|i| i as usize);
    let weights = [1.0 - bary.x - bary.y, bary.x, bary.y];
    let tangent = geometry.tangents[a] * weights[0]
        + geometry.tangents[b] * weights[1]
        + geometry.tangents[c] * weights[2];
    frame_from(tangent, n)
}

/// T = normalize(t.xyz), B = t.w · cross(n, T), N = n: exactly the shader's frame (the
/// CPU renderer decodes with this too).
pub fn frame_from(tangent: Vec4, n: Vec3) -> Mat3 {
    let t = tangent.truncate().normalize_or_zero();
    Mat3::from_cols(t, tangent.w * n.cross(t), n)
}

/// The encoded texel whose decoding in `frame` gives direction `normal`; flat when the
/// frame is singular.
fn encode(frame: Mat3, normal: Vec3) -> Vec4 {
    if frame.determinant().abs() < 1e-6 {
        return FLAT;
    }
    let c = (frame.inverse() * normal).normalize_or(Vec3::Z);
    (c * 0.5 + 0.5).extend(1.0)
}

/// The decoded world-space normal of an encoded texel `rgb` in `frame` (the shader's
/// `normalize(mat3(T, B, N) * (2 rgb - 1))`).
pub fn decode(frame: Mat3, rgb: Vec3) -> Vec3 {
    (frame * (2.0 * rgb - Vec3::ONE)).normalize_or(frame.z_axis)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Mesh, tangents};

    /// A 1×1 quad in the XY plane facing +Z, UVs filling the middle of the atlas.
    fn quad() -> WorldGeometry {
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let uvs = vec![
            Vec2::new(0.1, 0.9),
            Vec2::new(0.9, 0.9),
            Vec2::new(0.9, 0.1),
            Vec2::new(0.1, 0.1),
        ];
        let mut mesh = Mesh::single("quad", positions, vec![0, 1, 2, 0, 2, 3], Some(uvs));
        tangents::generate(&mut mesh.parts[0]);
        mesh.world()
    }

    #[test]
    fn a_ramp_in_x_tilts_the_normal_against_its_slope() {
        let geometry = quad();
        let res = 64;
        let texels = TexelGeometry::rasterize(&geometry, res);
        // Height rises linearly with atlas x by `rise` per atlas width; u = 0.1 + 0.8 x on
        // the quad, so the slope per scene unit is rise × 0.8.
        let rise = 0.4;
        let height: Vec<f32> = (0..res * res)
            .map(|i| (i % res) as f32 / res as f32 * rise)
            .collect();
        let normals = normal_map(&geometry, &texels, &height, 1.0);
        let slope = rise * 0.8;
        let expected = Vec3::new(-slope, 0.0, 1.0).normalize();
        for texel in texels.texels.iter().filter(|t| t.interior) {
            let rgb = normals[texel.atlas_index(res)].truncate();
            let frame = decoding_frame(
                &geometry,
                texel.triangle,
                texel.bary,
                texel.normal(&geometry),
            );
            let decoded = decode(frame, rgb);
            assert!(
                (decoded - expected).length() < 1e-4,
                "texel ({}, {}): {decoded} vs {expected}",
                texel.x,
                texel.y
            );
        }
    }

    #[test]
    fn constant_height_is_flat() {
        let geometry = quad();
        let res = 32;
        let texels = TexelGeometry::rasterize(&geometry, res);
        let normals = normal_map(&geometry, &texels, &vec![0.7; (res * res) as usize], 0.5);
        for texel in &texels.texels {
            let rgb = normals[texel.atlas_index(res)].truncate();
            assert!((rgb - FLAT.truncate()).length() < 1e-5, "{rgb}");
        }
    }
}
