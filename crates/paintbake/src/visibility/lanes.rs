//! The sight test of the bake's hot path, eight points at a time (tests 2 and 4 of the
//! module doc, with the first-hit buffer).
//!
//! Much of a sight test is a chain of divisions and square roots: the perspective divide,
//! the unit direction to the eye, the halo test's reach. For one point they wait on each
//! other; for eight points they need not. So the part of the test that is arithmetic on
//! the point alone ([`HaloLanes`]) is computed for eight points as arrays of eight lanes,
//! which the compiler turns into 8-wide vector instructions in the tile loops' AVX2 build,
//! and so is the halo test that reads the first-hit buffer ([`HaloTaps`]); only the rays
//! that the buffer cannot spare are cast point by point.
//! The single-point [`ViewVisibility::sight`] is this same code at one lane, so the two
//! agree by construction, and a lane rounds as a scalar does (IEEE division and square
//! root are correctly rounded either way), so the results are the same to the bit.

use glam::Vec2;

use super::halo::HaloTaps;
use super::{
    ALL_TAPS, RAY_EPSILON, SceneBvh, Sight, View, ViewVisibility, VisibilityMethod, occlusion_ray,
};
use crate::atlas::Texel;
use crate::camera::Lanes3;
use crate::mesh::WorldGeometry;

/// Points per batch of [`ViewVisibility::sights_into`]: eight f32 lanes fill an AVX2
/// register.
pub(super) const LANES: usize = 8;

/// What tests 2 and 4 compute from a point alone, per lane.
pub(super) struct HaloLanes<const N: usize> {
    /// The point's normalised image coordinates.
    pub(super) u: [f32; N],
    pub(super) v: [f32; N],
    /// Whether the point passes test 2 (it projects far enough inside the image).
    pub(super) inside: [bool; N],
    /// The unit direction to the camera.
    pub(super) to_camera: Lanes3<N>,
    /// The world size of a view pixel at the point's depth.
    pub(super) pixel: [f32; N],
    /// The face normal's cosine with the direction to the camera.
    pub(super) facing: [f32; N],
    /// α of the automatic mask: the angle of `facing` ([`angle_of`]).
    pub(super) angle: [f32; N],
    /// How far off the point's plane a tap may see a surface and still see this one.
    pub(super) tolerance: [f32; N],
    /// How far in front of the plane counts as in front: a visibility ray's own slack.
    pub(super) slack: [f32; N],
    /// How far from the point a tap on the same surface can land.
    pub(super) reach: [f32; N],
}

impl<const N: usize> HaloLanes<N> {
    /// The terms of points `p` on faces with normals `normal`, seen from `view`.
    #[inline(always)]
    pub(super) fn new(view: &View, p: &Lanes3<N>, normal: &Lanes3<N>) -> Self {
        let camera = &view.camera;
        let projected = camera.project_lanes(p);
        let to_camera = camera.to_camera_lanes(p);
        // Every bilinear tap must be a real pixel: half a pixel in from each edge.
        let margin = Vec2::new(0.5 / view.width as f32, 0.5 / view.height as f32);
        let mut lanes = HaloLanes {
            u: projected.u,
            v: projected.v,
            inside: [false; N],
            to_camera,
            pixel: [0.0; N],
            facing: [0.0; N],
            angle: [0.0; N],
            tolerance: [0.0; N],
            slack: [0.0; N],
            reach: [0.0; N],
        };
        for i in 0..N {
            let (u, v) = (projected.u[i], projected.v[i]);
            let outside =
                (u < margin.x) | (v < margin.y) | (u > 1.0 - margin.x) | (v > 1.0 - margin.y);
            lanes.inside[i] = projected.in_front[i] & !outside;
            let depth = projected.depth[i].max(0.0);
            let pixel = camera.pixel_size_at(depth, view.height);
            let facing = normal.get(i).dot(to_camera.get(i));
            let tolerance = 2.0 * pixel + RAY_EPSILON * depth;
            lanes.pixel[i] = pixel;
            lanes.facing[i] = facing;
            lanes.tolerance[i] = tolerance;
            lanes.slack[i] = RAY_EPSILON * depth;
            // A pixel's footprint on a surface tilted by α is 1/cos α as long, and the taps
            // are at most about one and a half pixels away. A hit near the plane but
            // farther than this is another surface that happens to lie near the plane
            // (the floor under a fin seen edge-on), not this one. The stretch is capped at
            // 4x (α = 75.5°): beyond that the automatic mask gives a painting less than
            // 0.12 weight anyway, and other views see the surface better.
            lanes.reach[i] = 3.0 * pixel / facing.max(0.25) + tolerance;
        }
        lanes.angle = crate::arccos::arccos_lanes(&lanes.facing.map(|c| c.clamp(-1.0, 1.0)));
        lanes
    }
}

/// α of the automatic mask from a face's cosine with the direction to the eye
/// ([`super::view_angle`]).
#[inline(always)]
pub(super) fn angle_of(facing: f32) -> f32 {
    crate::arccos::arccos(facing.clamp(-1.0, 1.0))
}

impl ViewVisibility {
    /// Whether this view's sights take the lanes (the depth prepass with its buffer);
    /// other methods test point by point.
    #[inline(always)]
    pub(super) fn in_lanes(&self) -> bool {
        self.method == VisibilityMethod::DepthPrepass && self.buffer.is_some()
    }

    /// [`ViewVisibility::sight`] of every point of `points` on a triangle that `accepted`
    /// marks (per triangle, as [`ViewVisibility::accepted_triangles`] makes it), and
    /// `None` for the rest, into `out` (cleared first): the same sights, eight points at a
    /// time.
    #[inline(always)]
    pub fn sights_into(
        &self,
        bvh: &SceneBvh,
        geometry: &WorldGeometry,
        points: &[Texel],
        accepted: &[bool],
        out: &mut Vec<Option<Sight>>,
    ) {
        out.clear();
        out.resize(points.len(), None);
        if !self.in_lanes() {
            for (point, sight) in points.iter().zip(out.iter_mut()) {
                if accepted[point.triangle as usize] {
                    *sight = self.sight(bvh, geometry, point);
                }
            }
            return;
        }
        // Gather the accepted points on paintable faces (test 1) into batches of eight; a
        // last, short batch repeats its first point in the unused lanes.
        let mut batch = [0usize; LANES];
        let mut filled = 0;
        for (i, point) in points.iter().enumerate() {
            if !accepted[point.triangle as usize] || !self.faces.paintable(point.triangle) {
                continue;
            }
            batch[filled] = i;
            filled += 1;
            if filled == LANES {
                self.batch_sights(bvh, geometry, points, &batch, LANES, out);
                filled = 0;
            }
        }
        if filled > 0 {
            let first = batch[0];
            batch[filled..].fill(first);
            self.batch_sights(bvh, geometry, points, &batch, filled, out);
        }
    }

    /// The sights of `points[batch[..used]]` into `out` at the same indices, `N` lanes
    /// at a time (points on faces that passed test 1).
    #[inline(always)]
    fn batch_sights<const N: usize>(
        &self,
        bvh: &SceneBvh,
        geometry: &WorldGeometry,
        points: &[Texel],
        batch: &[usize; N],
        used: usize,
        out: &mut [Option<Sight>],
    ) {
        let (mut p, mut n) = (Lanes3::<N>::ZERO, Lanes3::<N>::ZERO);
        let mut triangles = [0u32; N];
        for (lane, &i) in batch.iter().enumerate() {
            let point = &points[i];
            p.set(lane, point.position);
            n.set(lane, geometry.face_normals[point.triangle as usize]);
            triangles[lane] = point.triangle;
        }
        let lanes = HaloLanes::new(&self.view, &p, &n);
        let halo = self
            .buffer
            .as_ref()
            .map(|buffer| HaloTaps::new(buffer, &self.view.camera, &lanes, &p, &n, &triangles));
        for (lane, &i) in batch[..used].iter().enumerate() {
            out[i] = self.finish(bvh, &lanes, halo.as_ref(), lane, &points[i]);
        }
    }

    /// Tests 2-4 of one lane whose face passed test 1: the frame, the buffer's taps
    /// (`halo`, where the view has a first-hit buffer), and a ray where the buffer cannot
    /// prove the point visible.
    #[inline(always)]
    fn finish<const N: usize>(
        &self,
        bvh: &SceneBvh,
        lanes: &HaloLanes<N>,
        halo: Option<&HaloTaps<N>>,
        lane: usize,
        point: &Texel,
    ) -> Option<Sight> {
        if !lanes.inside[lane] {
            return None;
        }
        let taps = match halo {
            Some(halo) => {
                if !halo.passes[lane] {
                    return None;
                }
                if self.method == VisibilityMethod::DepthPrepass
                    && !halo.certain[lane]
                    && occlusion_ray(bvh, &self.view, &self.faces, point.position)
                {
                    return None;
                }
                halo.taps[lane]
            }
            None => ALL_TAPS,
        };
        Some(Sight {
            uv: Vec2::new(lanes.u[lane], lanes.v[lane]),
            angle: lanes.angle[lane],
            taps,
            pixel: lanes.pixel[lane],
        })
    }

    /// Tests 1, 2 and 4 (and 3 where the buffer cannot decide) of one point, at one lane.
    #[inline(always)]
    pub(super) fn sight_in_one_lane(
        &self,
        bvh: &SceneBvh,
        geometry: &WorldGeometry,
        point: &Texel,
    ) -> Option<Sight> {
        if !self.faces.paintable(point.triangle) {
            return None;
        }
        let mut out = [None];
        self.batch_sights(
            bvh,
            geometry,
            std::slice::from_ref(point),
            &[0],
            1,
            &mut out,
        );
        out[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::atlas::TexelGeometry;
    use crate::visibility::BvhPreset;

    /// The bits of a sight, so that equal means the same to the bit (and NaN equals NaN).
    fn bits(sight: &Option<Sight>) -> Option<(u32, u32, u32, u8, u32)> {
        sight.map(|s| {
            (
                s.uv.x.to_bits(),
                s.uv.y.to_bits(),
                s.angle.to_bits(),
                s.taps,
                s.pixel.to_bits(),
            )
        })
    }

    #[test]
    fn sights_in_lanes_are_each_points_sight_to_the_bit() {
        // The demo's vase and cameras: handles that occlude the body, silhouettes, two
        // peeled layers, and small triangles whose neighbours the halo test's taps see.
        let geometry = crate::demo::scale_mesh(3000).world();
        let texels = TexelGeometry::rasterize(&geometry, 192);
        let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
        // Every other triangle accepted, then all: unaccepted points get no sight, and
        // the batches' short tails come at other places.
        let every_other: Vec<bool> = (0..geometry.triangles.len()).map(|t| t % 2 == 0).collect();
        let all = vec![true; geometry.triangles.len()];
        let (mut seen, mut part_taps, mut views) = (0, 0, 0);
        for demo in crate::demo::demo_views() {
            let view = demo.view(160);
            let visibility =
                ViewVisibility::new(&bvh, &geometry, &view, VisibilityMethod::DepthPrepass);
            assert!(visibility.in_lanes());
            views += 1;
            for accepted in [&every_other, &all] {
                let mut lanes = Vec::new();
                visibility.sights_into(&bvh, &geometry, &texels.texels, accepted, &mut lanes);
                assert_eq!(lanes.len(), texels.texels.len());
                for (texel, in_lanes) in texels.texels.iter().zip(&lanes) {
                    let alone = accepted[texel.triangle as usize]
                        .then(|| visibility.sight(&bvh, &geometry, texel))
                        .flatten();
                    assert_eq!(bits(in_lanes), bits(&alone), "{} at {texel:?}", demo.name);
                    seen += alone.is_some() as usize;
                    part_taps += alone.is_some_and(|s| s.taps != ALL_TAPS) as usize;
                }
            }
        }
        // The comparison covered seen texels, and texels whose halo dropped taps.
        assert_eq!(views, 12);
        assert!(
            seen > 10_000 && part_taps > 100,
            "{seen} seen, {part_taps} with dropped taps"
        );
    }

    #[test]
    fn other_methods_take_no_lanes_and_give_the_same_sights() {
        // The ray-cast reference and a view without occlusion culling test point by
        // point; `sights_into` gives their sights too.
        let geometry = crate::demo::scale_mesh(1000).world();
        let texels = TexelGeometry::rasterize(&geometry, 96);
        let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
        let all = vec![true; geometry.triangles.len()];
        let demo = crate::demo::demo_views()[0];
        for (method, occlusion) in [
            (VisibilityMethod::RayCast, true),
            (VisibilityMethod::DepthPrepass, false),
        ] {
            let view = View {
                occlusion,
                ..demo.view(128)
            };
            let visibility = ViewVisibility::new(&bvh, &geometry, &view, method);
            assert!(!visibility.in_lanes());
            let mut lanes = Vec::new();
            visibility.sights_into(&bvh, &geometry, &texels.texels, &all, &mut lanes);
            let alone = visibility.sights(&bvh, &geometry, &texels.texels);
            assert_eq!(lanes, alone);
            assert!(alone.iter().any(Option::is_some));
        }
    }
}
