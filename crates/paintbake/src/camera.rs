//! Painting cameras: the pinhole or orthographic view an artist painted from.
//!
//! Conventions (SPEC "Conventions"): right-handed world, the camera looks from `eye`
//! towards `at`, `up` picks the roll, `fov_y_deg` is the vertical field of view and the
//! image's size gives the aspect. Image coordinates are normalised to [0,1]² with (0,0) at
//! the top-left corner of the top-left pixel, so pixel centres of a W×H image sit at
//! ((i + 0.5)/W, (j + 0.5)/H). Resolution-independent coordinates let the shade, mask,
//! bump and shininess images of one painting differ in size but not in aspect.

use glam::{Vec2, Vec3};

/// How the camera projects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Perspective with the vertical field of view in radians.
    Perspective { fov_y: f32 },
    /// Orthographic with the visible height in world units.
    Orthographic { height: f32 },
}

/// A painting camera with an orthonormal frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub at: Vec3,
    pub up: Vec3,
    pub projection: Projection,
    /// Width over height of the painting images.
    pub aspect: f32,
    right: Vec3,
    true_up: Vec3,
    forward: Vec3,
    /// [`Camera::half_extent`], computed once: projection is on the bake's hot path.
    half: Vec2,
}

/// A point projected into a camera's image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projected {
    /// Normalised image coordinates, (0,0) top-left, (1,1) bottom-right.
    pub uv: Vec2,
    /// Distance along the viewing axis (positive in front of the camera).
    pub depth: f32,
}

impl Camera {
    /// Builds a camera; `None` when `eye == at`, `up` is parallel to the view direction, or
    /// the projection or aspect is not a positive finite number.
    pub fn new(eye: Vec3, at: Vec3, up: Vec3, projection: Projection, aspect: f32) -> Option<Self> {
        let forward = (at - eye).try_normalize()?;
        let right = forward.cross(up).try_normalize()?;
        let true_up = right.cross(forward);
        let valid_projection = match projection {
            Projection::Perspective { fov_y } => fov_y > 0.0 && fov_y < std::f32::consts::PI,
            Projection::Orthographic { height } => height > 0.0 && height.is_finite(),
        };
        if !(valid_projection && aspect > 0.0 && aspect.is_finite()) {
            return None;
        }
        let half_height = match projection {
            Projection::Perspective { fov_y } => (fov_y * 0.5).tan(),
            Projection::Orthographic { height } => height * 0.5,
        };
        Some(Camera {
            eye,
            at,
            up,
            projection,
            aspect,
            right,
            true_up,
            forward,
            half: Vec2::new(half_height * aspect, half_height),
        })
    }

    /// The unit viewing direction, from eye towards at.
    pub fn forward(&self) -> Vec3 {
        self.forward
    }

    /// The unit direction of the image's +x axis.
    pub fn right(&self) -> Vec3 {
        self.right
    }

    /// The unit direction of the image's up axis (orthogonal to `forward`).
    pub fn true_up(&self) -> Vec3 {
        self.true_up
    }

    /// Half the image's extent at unit depth (perspective) or in world units
    /// (orthographic), horizontally and vertically.
    #[inline]
    fn half_extent(&self) -> Vec2 {
        self.half
    }

    /// Projects a world point; `None` behind the eye (or on its plane). One lane of
    /// [`Camera::project_lanes`], so that the bake's lanes and every other caller agree by
    /// construction.
    pub fn project(&self, p: Vec3) -> Option<Projected> {
        let lanes = self.project_lanes(&Lanes3::one(p));
        lanes.in_front[0].then(|| Projected {
            uv: Vec2::new(lanes.u[0], lanes.v[0]),
            depth: lanes.depth[0],
        })
    }

    /// The ray through normalised image coordinates `uv`: origin and unit direction. One
    /// lane of [`Camera::ray_lanes`].
    pub fn ray(&self, uv: Vec2) -> (Vec3, Vec3) {
        let (origins, directions) = self.ray_lanes(&[uv.x], &[uv.y]);
        (origins.get(0), directions.get(0))
    }

    /// Unit direction from `p` towards the camera (the eye, or against the view axis). One
    /// lane of [`Camera::to_camera_lanes`].
    pub fn to_camera(&self, p: Vec3) -> Vec3 {
        self.to_camera_lanes(&Lanes3::one(p)).get(0)
    }

    /// The world-space size of one image pixel at `depth`, for an image `height_px` tall.
    pub fn pixel_size_at(&self, depth: f32, height_px: u32) -> f32 {
        let extent = 2.0 * self.half_extent().y / height_px as f32;
        match self.projection {
            Projection::Perspective { .. } => extent * depth,
            Projection::Orthographic { .. } => extent,
        }
    }
}

/// `N` points as three arrays of coordinates (a struct of arrays): the form in which the
/// compiler computes the same arithmetic for all `N` with vector instructions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes3<const N: usize> {
    pub x: [f32; N],
    pub y: [f32; N],
    pub z: [f32; N],
}

impl<const N: usize> Lanes3<N> {
    pub const ZERO: Self = Lanes3 {
        x: [0.0; N],
        y: [0.0; N],
        z: [0.0; N],
    };

    /// Lane `i` as a vector.
    #[inline(always)]
    pub fn get(&self, i: usize) -> Vec3 {
        Vec3::new(self.x[i], self.y[i], self.z[i])
    }

    /// Sets lane `i`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, v: Vec3) {
        (self.x[i], self.y[i], self.z[i]) = (v.x, v.y, v.z);
    }
}

impl Lanes3<1> {
    /// One point as one lane, for the scalar forms of the lane functions.
    #[inline(always)]
    pub fn one(v: Vec3) -> Self {
        Lanes3 {
            x: [v.x],
            y: [v.y],
            z: [v.z],
        }
    }
}

/// [`Camera::project`] of `N` points ([`Camera::project_lanes`]).
#[derive(Clone, Copy, Debug)]
pub struct ProjectedLanes<const N: usize> {
    /// Per lane [`Projected::uv`].
    pub u: [f32; N],
    pub v: [f32; N],
    /// Per lane [`Projected::depth`], also where the point is behind the eye.
    pub depth: [f32; N],
    /// Whether the lane projects at all (`project` is `Some`); where it is not, `u` and
    /// `v` are meaningless.
    pub in_front: [bool; N],
}

impl Camera {
    /// `N` points projected at once, [`Camera::project`] being one lane. The branches are
    /// selections, so the compiler may compute the `N` lanes with vector instructions:
    /// the divisions and square roots of one point wait on each other, those of eight
    /// points need not, and a vector lane rounds as a scalar does (IEEE division and
    /// square root), so every lane is its point's projection to the bit. The bake's sight
    /// tests run on this ([`crate::visibility`]).
    #[inline(always)]
    pub fn project_lanes<const N: usize>(&self, p: &Lanes3<N>) -> ProjectedLanes<N> {
        let perspective = matches!(self.projection, Projection::Perspective { .. });
        let mut out = ProjectedLanes {
            u: [0.0; N],
            v: [0.0; N],
            depth: [0.0; N],
            in_front: [false; N],
        };
        for i in 0..N {
            let point = p.get(i);
            let d = point - self.eye;
            let depth = d.dot(self.forward);
            let lateral = Vec2::new(d.dot(self.right), d.dot(self.true_up));
            let plane = if perspective {
                lateral / depth
            } else {
                lateral
            };
            let ndc = plane / self.half_extent();
            out.u[i] = 0.5 + 0.5 * ndc.x;
            out.v[i] = 0.5 - 0.5 * ndc.y;
            out.depth[i] = depth;
            // A perspective depth `<= 0.0` lies behind the eye or on its plane; NaN passes.
            out.in_front[i] = !(perspective && depth <= 0.0);
        }
        out
    }

    /// [`Camera::to_camera`] of `N` points at once, as [`Camera::project_lanes`] does for
    /// `project`.
    #[inline(always)]
    pub fn to_camera_lanes<const N: usize>(&self, p: &Lanes3<N>) -> Lanes3<N> {
        let perspective = matches!(self.projection, Projection::Perspective { .. });
        let mut out = Lanes3::ZERO;
        for i in 0..N {
            // glam's `normalize_or_zero`, spelled out so that its test is a selection.
            let towards = self.eye - p.get(i);
            let recip = 1.0 / towards.dot(towards).sqrt();
            let unit = if recip.is_finite() && recip > 0.0 {
                towards * recip
            } else {
                Vec3::ZERO
            };
            out.set(i, if perspective { unit } else { -self.forward });
        }
        out
    }

    /// [`Camera::ray`] of `N` image points at once (origins, unit directions), as
    /// [`Camera::project_lanes`] does for `project`.
    #[inline(always)]
    pub fn ray_lanes<const N: usize>(&self, u: &[f32; N], v: &[f32; N]) -> (Lanes3<N>, Lanes3<N>) {
        let perspective = matches!(self.projection, Projection::Perspective { .. });
        let (mut origins, mut directions) = (Lanes3::ZERO, Lanes3::ZERO);
        for i in 0..N {
            let ndc = Vec2::new(u[i] * 2.0 - 1.0, 1.0 - v[i] * 2.0) * self.half_extent();
            let across = self.forward + self.right * ndc.x + self.true_up * ndc.y;
            // glam's `normalize`: the vector times the reciprocal of its length.
            let direction = across * (1.0 / across.dot(across).sqrt());
            let beside = self.eye + self.right * ndc.x + self.true_up * ndc.y;
            origins.set(i, if perspective { self.eye } else { beside });
            directions.set(i, if perspective { direction } else { self.forward });
        }
        (origins, directions)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera::new(
            Vec3::new(0.0, 0.5, 3.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::Y,
            Projection::Perspective {
                fov_y: 40f32.to_radians(),
            },
            1.5,
        )
        .unwrap()
    }

    #[test]
    fn at_projects_to_the_image_centre_and_up_is_up() {
        let c = camera();
        let centre = c.project(c.at).unwrap();
        assert!((centre.uv - Vec2::splat(0.5)).length() < 1e-6);
        assert!((centre.depth - 3.0).abs() < 1e-6);
        // A point above `at` lands in the upper half (smaller v), right of it in the right half.
        assert!(c.project(c.at + Vec3::Y * 0.1).unwrap().uv.y < 0.5);
        assert!(c.project(c.at + Vec3::X * 0.1).unwrap().uv.x > 0.5);
    }

    /// A perspective and an orthographic camera looking at the origin from (1, 2, 3).
    fn both_projections() -> [Camera; 2] {
        [
            Projection::Perspective { fov_y: 0.7 },
            Projection::Orthographic { height: 2.0 },
        ]
        .map(|projection| {
            Camera::new(
                Vec3::new(1.0, 2.0, 3.0),
                Vec3::ZERO,
                Vec3::Y,
                projection,
                0.75,
            )
            .unwrap()
        })
    }

    #[test]
    fn rays_and_projection_invert_each_other() {
        for c in both_projections() {
            for uv in [
                Vec2::new(0.1, 0.2),
                Vec2::new(0.9, 0.5),
                Vec2::new(0.5, 0.99),
            ] {
                let (o, d) = c.ray(uv);
                let back = c.project(o + d * 2.5).unwrap();
                assert!(
                    (back.uv - uv).length() < 1e-5,
                    "{:?} {uv} -> {}",
                    c.projection,
                    back.uv
                );
            }
        }
    }

    #[test]
    fn degenerate_cameras_are_refused() {
        let p = Projection::Perspective { fov_y: 0.7 };
        assert!(Camera::new(Vec3::ONE, Vec3::ONE, Vec3::Y, p, 1.0).is_none());
        assert!(Camera::new(Vec3::Y, Vec3::ZERO, Vec3::Y, p, 1.0).is_none());
        assert!(
            Camera::new(
                Vec3::Z,
                Vec3::ZERO,
                Vec3::Y,
                Projection::Perspective { fov_y: 0.0 },
                1.0
            )
            .is_none()
        );
    }

    #[test]
    fn projecting_and_rays_in_lanes_are_each_points_to_the_bit() {
        // Points all around both cameras: in front, behind, on the eye's plane and at the
        // eye itself, where `to_camera` falls back to zero.
        let mut seed = 12345u32;
        let mut next = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1 << 24) as f32 * 8.0 - 4.0
        };
        for c in both_projections() {
            let (mut behind, mut in_front) = (0, 0);
            for batch in 0..64 {
                let mut points = Lanes3::<8>::ZERO;
                for i in 0..8 {
                    let p = match (batch, i) {
                        (0, 0) => c.eye,
                        (0, 1) => c.eye + c.right,
                        _ => Vec3::new(next(), next(), next()),
                    };
                    points.set(i, p);
                }
                let lanes = c.project_lanes(&points);
                let (origins, directions) = c.ray_lanes(&lanes.u, &lanes.v);
                for i in 0..8 {
                    let p = points.get(i);
                    let (origin, direction) = c.ray(Vec2::new(lanes.u[i], lanes.v[i]));
                    assert_eq!(
                        origins.get(i).to_array().map(f32::to_bits),
                        origin.to_array().map(f32::to_bits)
                    );
                    assert_eq!(
                        directions.get(i).to_array().map(f32::to_bits),
                        direction.to_array().map(f32::to_bits)
                    );
                    let to = c.to_camera(p);
                    assert_eq!(
                        c.to_camera_lanes(&points)
                            .get(i)
                            .to_array()
                            .map(f32::to_bits),
                        to.to_array().map(f32::to_bits)
                    );
                    match c.project(p) {
                        Some(projected) => {
                            assert!(lanes.in_front[i]);
                            in_front += 1;
                            assert_eq!(lanes.u[i].to_bits(), projected.uv.x.to_bits());
                            assert_eq!(lanes.v[i].to_bits(), projected.uv.y.to_bits());
                            assert_eq!(lanes.depth[i].to_bits(), projected.depth.to_bits());
                        }
                        None => {
                            assert!(!lanes.in_front[i], "{p}");
                            behind += 1;
                        }
                    }
                }
            }
            let perspective = matches!(c.projection, Projection::Perspective { .. });
            assert!(
                in_front > 100 && (behind > 10) == perspective,
                "{in_front} {behind}"
            );
        }
    }
}
