//! The built-in demo scene, made entirely in code: a lathed vase with two handles.
//!
//! Like the paper's vase (Figures 1, 3 and 4) it occludes itself: the handles hide part
//! of the body, so besides six layer-0 views (four sides, top, bottom) it has layer-1
//! views through the handles (paper section 3, "strip off layers"). Its paintings are
//! synthesised by rendering a procedural surface colour from each camera at shade values
//! 0, 0.5 and 1 ([`surface_colour`]); the same function evaluated at a texel's surface
//! point is the ground truth the accuracy tests compare the baked atlases with.
//!
//! It also shows the paper's two other appearance controls: every base painting has a
//! hand-painted far mip level ([`far_colour`], paper 4.1.3 and Figure 2), and a
//! view-dependent painting puts gold dots on the side seen from the right (paper 4.1.2 and
//! Figure 1).

mod lathe;
mod scene;
mod shapes;
mod truth;
mod vase;

pub use lathe::{
    ChartPlacement, SCALE_GUTTER, ScaleAtlasLayout, ScaleTessellation, pack_charts, scale_mesh,
    scale_mesh_with_layout,
};
pub use scene::{write_demo, write_demo_into, write_painted_scene};
pub use shapes::{approximate_area, axis_views, uv_sphere};
pub use truth::{
    far_colour, lit_colour, pattern_colour, pattern_mask, surface_colour, surface_colours,
};
pub use vase::vase_mesh;

use glam::Vec3;

use crate::camera::{Camera, Projection};
use crate::visibility::View;

/// Settings of the demo scene.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoOptions {
    /// Side of the square painting images, pixels (default 768).
    pub painting_size: u32,
    /// Atlas resolution written into the scene (default 1024: about the paintings' pixel
    /// density on the vase).
    pub resolution: u32,
    /// Around-the-axis segments of the lathe (default 96).
    pub segments: u32,
    /// A hand-painted far mip level for every base painting and shade value (paper
    /// 4.1.3, Figure 2): at this level the paintings show [`far_colour`] instead of
    /// reductions of the near paintings (default 3, a painting eight times smaller).
    pub far_level: Option<u32>,
    /// A view-dependent painting from the right side (paper Figure 1): a pattern of gold
    /// dots ([`pattern_mask`], [`pattern_colour`]) that only shows near that view
    /// (default on).
    pub side_pattern: bool,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            painting_size: 768,
            resolution: 1024,
            segments: 96,
            far_level: Some(3),
            side_pattern: true,
        }
    }
}

impl DemoOptions {
    /// A small version for quick tests: 256² paintings, 256² atlas.
    pub fn small() -> Self {
        DemoOptions {
            painting_size: 256,
            resolution: 256,
            segments: 48,
            ..Default::default()
        }
    }
}

/// The demo's shade values.
pub const SHADES: [f32; 3] = [0.0, 0.5, 1.0];

/// Period of the finest procedural detail, metres: about twenty texels of the default
/// 1024² atlas on the vase, so a one-texel misregistration shows in the PSNR.
pub const DETAIL_PERIOD: f32 = 0.04;

/// The side pattern's view: the right-hand side camera; cutoff d_m = 0.9 (it vanishes
/// about 26° away) and falloff f = 4.
pub fn side_pattern_view() -> DemoView {
    let c = demo_target();
    DemoView {
        name: "side_pattern",
        eye: c + Vec3::X * 3.2,
        at: c,
        up: Vec3::Y,
        layer: 0,
    }
}

/// A demo painting camera.
#[derive(Clone, Copy, Debug)]
pub struct DemoView {
    pub name: &'static str,
    pub eye: Vec3,
    pub at: Vec3,
    pub up: Vec3,
    pub layer: u32,
}

impl DemoView {
    /// This camera as a scene file writes it.
    pub fn camera_spec(&self) -> crate::scene::CameraSpec {
        crate::scene::CameraSpec::perspective(
            self.eye.to_array(),
            self.at.to_array(),
            self.up.to_array(),
            DEMO_FOV_DEG,
        )
    }

    /// The view of a square `size`² painting from this camera.
    pub fn view(&self, size: u32) -> View {
        let camera = Camera::new(
            self.eye,
            self.at,
            self.up,
            Projection::Perspective {
                fov_y: DEMO_FOV_DEG.to_radians(),
            },
            1.0,
        )
        .expect("demo cameras are valid");
        View {
            camera,
            width: size,
            height: size,
            layer: self.layer,
            occlusion: true,
        }
    }
}

/// The demo's painting cameras: six layer-0 views around the vase; four that look past
/// the body into each handle's opening, where the handles' inner sides face the body;
/// and two layer-1 views that peel the handles to reach the body behind them.
pub fn demo_views() -> Vec<DemoView> {
    let d = 3.2;
    let c = demo_target();
    let view = |name, eye, at, up, layer| DemoView {
        name,
        eye,
        at,
        up,
        layer,
    };
    let mut views = vec![
        view("front", c + Vec3::Z * d, c, Vec3::Y, 0),
        view("back", c - Vec3::Z * d, c, Vec3::Y, 0),
        view("right", c + Vec3::X * d, c, Vec3::Y, 0),
        view("left", c - Vec3::X * d, c, Vec3::Y, 0),
        view("top", c + Vec3::Y * d, c, -Vec3::Z, 0),
        view("bottom", c - Vec3::Y * d, c, Vec3::Z, 0),
    ];
    // Each handle's inner side faces the body; it is seen from the opposite side of the
    // vase, past the body, at about 60 degrees.
    let names = [
        ["right_handle_inside_front", "right_handle_inside_back"],
        ["left_handle_inside_front", "left_handle_inside_back"],
    ];
    for (side, names) in [1.0f32, -1.0].into_iter().zip(names) {
        let handle = Vec3::new(side * 0.36, 0.56, 0.0);
        for (z, name) in [1.0f32, -1.0].into_iter().zip(names) {
            let direction = Vec3::new(-side * 0.55, 0.0, z * 0.83).normalize();
            views.push(view(name, handle + direction * d, handle, Vec3::Y, 0));
        }
    }
    views.push(view("right_behind_handle", c + Vec3::X * d, c, Vec3::Y, 1));
    views.push(view("left_behind_handle", c - Vec3::X * d, c, Vec3::Y, 1));
    views
}

fn demo_target() -> Vec3 {
    Vec3::new(0.0, 0.55, 0.0)
}

/// The vertical field of view of every demo camera, degrees.
pub const DEMO_FOV_DEG: f32 = 24.0;
