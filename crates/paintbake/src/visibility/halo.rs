//! Test 4 of the module doc, the halo, for a batch of points at once ([`HaloTaps`]).

use super::lanes::HaloLanes;
use super::{ALL_TAPS, HitBuffer, MIN_TAP_WEIGHT, PixelHit, pixel_centre};
use crate::camera::{Camera, Lanes3};
use crate::imaging::floor_fast;

/// The four bilinear taps' offsets from the top-left one, in the order of their bits.
const TAP_OFFSETS: [(u32, u32); 4] = [(0, 0), (1, 0), (0, 1), (1, 1)];

/// Test 4 for each lane of a [`HaloLanes`]: each of a point's four bilinear taps in the
/// first-hit buffer must see this surface, the same triangle or a face the view can paint
/// within a couple of pixel sizes of its plane. A tap that sees something nearer than the
/// plane means an occluder overlaps the footprint: the point gets no weight (the halo). A
/// tap that sees background, a surface behind (the point lies on a silhouette, in front of
/// what the tap shows) or a face the view cannot paint is dropped instead, and the
/// remaining taps are used, so an object's own rim keeps its colour without mixing in what
/// lies behind it.
///
/// The scalar test returned at the first tap that saw an occluder; here every tap of every
/// lane is looked at and a lane fails when any of its taps does, which is the same
/// answer. Its usable taps' weights are still added up in tap order (adding a dropped
/// tap's zero changes no bit of a sum of non-negative weights), so the sums are the same
/// to the bit.
pub(super) struct HaloTaps<const N: usize> {
    /// Whether the lane passes: no tap sees an occluder, and its usable taps carry at
    /// least [`MIN_TAP_WEIGHT`] (farther from every usable tap, the others would be
    /// extrapolated from).
    pub(super) passes: [bool; N],
    /// The mask of usable taps (bit 0 top-left, as [`super::Sight::taps`]).
    pub(super) taps: [u8; N],
    /// Whether the buffer alone proves the lane visible: each of the four taps' rays
    /// meets nothing nearer the eye than the point but this surface (a usable tap), and
    /// none sees this surface in front of the point's plane by more than a visibility
    /// ray's own slack, so that nothing larger than the pixel spacing can lie between the
    /// eye and the point. A dropped tap whose first hit is no nearer the eye than the
    /// point (background, a surface behind a silhouette or behind the plane) proves that
    /// as well as a usable one: its ray passes the point's depth unobstructed.
    pub(super) certain: [bool; N],
}

impl<const N: usize> HaloTaps<N> {
    /// The halo test of the points `p` on triangles `triangle` with face normals `normal`,
    /// whose camera terms are `lanes`, in buffer `g` of `camera`.
    #[inline(always)]
    pub(super) fn new(
        g: &HitBuffer,
        camera: &Camera,
        lanes: &HaloLanes<N>,
        p: &Lanes3<N>,
        normal: &Lanes3<N>,
        triangle: &[u32; N],
    ) -> Self {
        let (mut x0, mut y0) = ([0u32; N], [0u32; N]);
        let mut weights = [[0f32; N]; 4];
        for i in 0..N {
            let x = lanes.u[i] * g.width as f32 - 0.5;
            let y = lanes.v[i] * g.height as f32 - 0.5;
            let (xf, yf) = (floor_fast(x), floor_fast(y));
            // A point that passed test 2 lies inside the buffer's pixel centres; the bound
            // keeps a lane that did not (whose answer is not used) inside the buffer too.
            x0[i] = (xf.max(0.0) as i32 as u32).min(g.width - 1);
            y0[i] = (yf.max(0.0) as i32 as u32).min(g.height - 1);
            let (fx, fy) = (x - xf, y - yf);
            weights[0][i] = (1.0 - fx) * (1.0 - fy);
            weights[1][i] = fx * (1.0 - fy);
            weights[2][i] = (1.0 - fx) * fy;
            weights[3][i] = fx * fy;
        }
        let mut fails = [false; N];
        let mut taps = [0u8; N];
        let mut usable_weight = [0f32; N];
        let mut in_front = [false; N];
        let mut clear = [0u8; N];
        for (bit, (dx, dy)) in TAP_OFFSETS.into_iter().enumerate() {
            let (mut px, mut py) = ([0u32; N], [0u32; N]);
            let mut hits = [PixelHit { t: 0.0, tag: 0 }; N];
            let mut other = [false; N];
            for i in 0..N {
                px[i] = (x0[i] + dx).min(g.width - 1);
                py[i] = (y0[i] + dy).min(g.height - 1);
                hits[i] = g.get(px[i], py[i]);
                other[i] = !hits[i].is_miss() && hits[i].triangle() != triangle[i];
            }
            // A tap on another triangle is compared by the world point it sees: its
            // pixel's ray at the hit's distance, made here rather than stored per pixel,
            // and only for a tap that some lane sees another triangle through.
            let (mut offset, mut distance, mut towards) = ([0f32; N], [0f32; N], [0f32; N]);
            if other.contains(&true) {
                let (mut u, mut v) = ([0f32; N], [0f32; N]);
                for i in 0..N {
                    let centre = pixel_centre(px[i], py[i], g.width, g.height);
                    (u[i], v[i]) = (centre.x, centre.y);
                }
                let (origins, directions) = camera.ray_lanes(&u, &v);
                for i in 0..N {
                    let point = origins.get(i) + directions.get(i) * hits[i].t;
                    let d = point - p.get(i);
                    offset[i] = d.dot(normal.get(i));
                    distance[i] = d.length();
                    towards[i] = d.dot(lanes.to_camera.get(i));
                }
            }
            for i in 0..N {
                let on_other = other[i];
                // The normal faces the camera, so positive offsets are in front of the plane.
                let occluder = on_other && offset[i] > lanes.tolerance[i];
                // Farther than the reach, nearer the camera it overlaps the footprint (the
                // halo); behind, it is what lies beyond a silhouette, and dropped.
                let far = on_other && !occluder && distance[i] > lanes.reach[i];
                fails[i] |= occluder | (far && towards[i] > 0.0);
                // A face this view cannot paint (the back of a face, which still occludes at
                // layer 0, or a peeled one) holds none of this surface's colour in the
                // painting: the template shows background there, and a painter whatever
                // lies beyond. Within the tolerance it meets this surface (an intersection,
                // a crease, a non-manifold edge), so its tap is left out like background
                // instead of being mixed in.
                let left_out = offset[i] < -lanes.tolerance[i] || !hits[i].usable();
                let kept_other = on_other && !occluder && !far && !left_out;
                let usable = (!hits[i].is_miss() && !on_other) || kept_other;
                in_front[i] |= kept_other && offset[i] > lanes.slack[i];
                taps[i] |= (usable as u8) << bit;
                // Nothing nearer the eye than the point along this tap's ray: what it
                // sees, if anything, lies no nearer the camera than the point.
                let unobstructed = hits[i].is_miss() || (on_other && towards[i] <= 0.0);
                clear[i] |= ((usable || unobstructed) as u8) << bit;
                usable_weight[i] += if usable { weights[bit][i] } else { 0.0 };
            }
        }
        let mut halo = HaloTaps {
            passes: [false; N],
            taps,
            certain: [false; N],
        };
        for i in 0..N {
            halo.passes[i] = !fails[i] && usable_weight[i] >= MIN_TAP_WEIGHT;
            halo.certain[i] = clear[i] == ALL_TAPS && !in_front[i];
        }
        halo
    }
}
