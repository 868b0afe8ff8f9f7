//! Stability: the cases where painting-to-atlas methods classically fail, each with a
//! measured bound that is printed (`cargo test --release -p paintbake-tests --test
//! integration -- stability:: --nocapture`) and asserted. docs/stability.md lists them
//! with the figures of the last run.
//!
//! Geometry is built in code: small quad soups with hand-laid UVs for the visibility
//! cases (baked in memory, without files, so the numbers are free of 8-bit rounding), and
//! the demo's UV sphere and pathological meshes for the cases that go through the whole
//! pipeline (mesh.glb, PNG paintings, scene.toml, `bake_scene`). Bad files are made here
//! too, byte by byte where no encoder would write them.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3, Vec4};
use paintbake::accuracy::{Accuracy, measure};
use paintbake::asset::BakedAsset;
use paintbake::atlas::TexelGeometry;
use paintbake::bake::{self, BakeOptions, Baked, PaintingInput};
use paintbake::camera::{Camera, Projection};
use paintbake::demo::uv_sphere;
use paintbake::export::{encode_exr, encode_png_srgb, mesh_glb};
use paintbake::imaging::{Encoding, LinearImage};
use paintbake::mesh::Mesh;
use paintbake::mesh::gltf_load;
use paintbake::painting::PaintingImages;
use paintbake::pipeline::{Outcome, views_of};
use paintbake::render::{RenderSettings, render_asset, render_view};
use paintbake::scene::{
    AtlasSection, CameraSpec, PaintingSpec, Scene, SceneFile, ShadeSpec, ShadingSection, UvSource,
};
use paintbake::shading::Lighting;
use paintbake::visibility::{BvhPreset, RAY_EPSILON, SceneBvh, View, seen_texels};

use paintbake_tests::paths::{scratch_dir, workspace_root};
use paintbake_tests::png::png_claiming;
use paintbake_tests::scenes::bake_default;

/// Vertical field of view of every painting camera in these tests, degrees.
const FOV_DEG: f32 = 30.0;
/// The colour of what is not the surface in a painting: no baked texel may carry it.
const BACKGROUND: Vec3 = Vec3::new(1.0, 1.0, 0.0);
/// The occluder's colour in the silhouette test; the truth's red never exceeds 0.25.
const OCCLUDER: Vec3 = Vec3::new(1.0, 0.0, 1.0);
/// The dark painting is the lit one times this, so that every bake has two shade levels.
const DARK_SCALE: f32 = 0.25;

/// A smooth procedural surface colour (periods of about a metre, so bilinear filtering
/// itself adds almost no error), linear RGB with red in [0.05, 0.25].
fn truth(p: Vec3) -> Vec3 {
    Vec3::new(
        0.15 + 0.1 * (4.0 * p.x + 1.0).sin(),
        0.45 + 0.2 * (3.0 * p.y - 0.5).sin(),
        0.4 + 0.2 * (3.5 * p.z + 2.0 * p.x).cos(),
    )
}

/// The truth at shade value `shade`, as [`write_scene`] paints it.
fn truth_at(p: Vec3, shade: f32) -> Vec3 {
    truth(p) * (DARK_SCALE + (1.0 - DARK_SCALE) * shade)
}

fn camera(eye: Vec3, at: Vec3) -> Camera {
    // Views straight up or down need another up vector.
    let up = if (at - eye).normalize().cross(Vec3::Y).length() < 1e-3 {
        Vec3::Z
    } else {
        Vec3::Y
    };
    Camera::new(
        eye,
        at,
        up,
        Projection::Perspective {
            fov_y: FOV_DEG.to_radians(),
        },
        1.0,
    )
    .expect("test cameras are valid")
}

fn view(eye: Vec3, at: Vec3, size: u32) -> View {
    View {
        camera: camera(eye, at),
        width: size,
        height: size,
        layer: 0,
        occlusion: true,
    }
}

/// Largest channel difference.
fn max_channel(d: Vec3) -> f32 {
    d.abs().max_element()
}

/// Triangles with hand-laid UVs: one rectangle of the atlas per quad.
#[derive(Default)]
struct Soup {
    positions: Vec<Vec3>,
    uvs: Vec<Vec2>,
    indices: Vec<u32>,
}

impl Soup {
    /// A quad with `corners` counter-clockwise seen from its front, mapped onto the UV
    /// rectangle from `uv_min` to `uv_max`.
    fn quad(&mut self, corners: [Vec3; 4], uv_min: Vec2, uv_max: Vec2) -> &mut Self {
        let base = self.positions.len() as u32;
        self.positions.extend(corners);
        self.uvs.extend([
            Vec2::new(uv_min.x, uv_max.y),
            uv_max,
            Vec2::new(uv_max.x, uv_min.y),
            uv_min,
        ]);
        self.indices
            .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        self
    }

    fn mesh(&self, label: &str) -> Mesh {
        Mesh::single(
            label,
            self.positions.clone(),
            self.indices.clone(),
            Some(self.uvs.clone()),
        )
    }
}

/// The corners of an axis-aligned rectangle in the plane z = `z`, facing +Z.
fn rect_z(min: Vec2, max: Vec2, z: f32) -> [Vec3; 4] {
    [
        Vec3::new(min.x, min.y, z),
        Vec3::new(max.x, min.y, z),
        Vec3::new(max.x, max.y, z),
        Vec3::new(min.x, max.y, z),
    ]
}

/// A bake made in memory: paintings rendered from the mesh, no files.
struct MemoryBake {
    texels: TexelGeometry,
    baked: Baked,
}

impl MemoryBake {
    fn weight(&self, x: u32, y: u32) -> f32 {
        let weight = self
            .baked
            .weight
            .as_ref()
            .expect("the bake keeps its weight atlas");
        weight[(y * self.baked.resolution + x) as usize]
    }

    fn lit(&self, x: u32, y: u32) -> Vec3 {
        let level = self.baked.highest();
        level.texels.get((y * self.baked.resolution + x) as usize)
    }

    fn covered(&self, x: u32, y: u32) -> bool {
        self.baked.covered[(y * self.baked.resolution + x) as usize]
    }
}

/// Bakes `mesh` (which must carry UVs) from `views`, each painting being `colour`
/// rendered from its camera at shade 1 over [`BACKGROUND`].
fn bake_in_memory(
    mesh: &Mesh,
    views: &[View],
    resolution: u32,
    colour: &(dyn Fn(Vec3) -> Vec3 + Sync),
) -> MemoryBake {
    let geometry = mesh.world();
    let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
    let texels = TexelGeometry::rasterize(&geometry, resolution);
    let images: Vec<PaintingImages> = views
        .iter()
        .map(|v| {
            let lit = render_view(&bvh, &geometry, v, &|p, _| colour(p), BACKGROUND);
            PaintingImages::from_images(vec![(1.0, lit)], None)
        })
        .collect();
    let inputs: Vec<PaintingInput> = views
        .iter()
        .zip(&images)
        .map(|(v, images)| PaintingInput {
            name: "view",
            role: paintbake::bake::PaintingRole::Base,
            view: *v,
            images,
        })
        .collect();
    let baked = bake::bake(
        &geometry,
        &texels,
        &bvh,
        &inputs,
        &BakeOptions {
            weight_atlas: true,
            ..Default::default()
        },
        &|_| {},
    );
    MemoryBake { texels, baked }
}

/// One painting camera of a scene written by [`write_scene`].
struct NamedView {
    name: String,
    eye: Vec3,
    at: Vec3,
}

fn named(name: &str, eye: Vec3, at: Vec3) -> NamedView {
    NamedView {
        name: name.to_string(),
        eye,
        at,
    }
}

/// Views from the six axis directions and the eight cube corners at `distance`.
fn views_around(distance: f32) -> Vec<NamedView> {
    let mut views = Vec::new();
    for (i, d) in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z]
        .into_iter()
        .enumerate()
    {
        views.push(named(&format!("axis{i}"), d * distance, Vec3::ZERO));
    }
    for i in 0..8 {
        let d = Vec3::new(
            if i & 1 == 0 { 1.0 } else { -1.0 },
            if i & 2 == 0 { 1.0 } else { -1.0 },
            if i & 4 == 0 { 1.0 } else { -1.0 },
        )
        .normalize();
        views.push(named(&format!("corner{i}"), d * distance, Vec3::ZERO));
    }
    views
}

/// Writes a scene into `dir`: mesh.glb, a dark (shade 0) and a lit (shade 1) PNG per view
/// rendered from [`truth_at`], and scene.toml. Returns the scene file.
fn write_scene(
    dir: &Path,
    mesh: &Mesh,
    views: &[NamedView],
    painting_size: u32,
    resolution: u32,
    uv: UvSource,
) -> PathBuf {
    std::fs::write(dir.join("mesh.glb"), mesh_glb(mesh).unwrap()).unwrap();
    let geometry = mesh.world();
    let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
    let mut paintings = Vec::new();
    for v in views {
        let view = View {
            camera: camera(v.eye, v.at),
            width: painting_size,
            height: painting_size,
            layer: 0,
            occlusion: true,
        };
        let mut shades = Vec::new();
        for (shade, label) in [(0.0, "dark"), (1.0, "lit")] {
            let image = render_view(
                &bvh,
                &geometry,
                &view,
                &|p, _| truth_at(p, shade),
                BACKGROUND,
            );
            let file = format!("{}_{label}.png", v.name);
            let png = encode_png_srgb(&image.pixels, painting_size, painting_size).unwrap();
            std::fs::write(dir.join(&file), png).unwrap();
            shades.push(ShadeSpec::new(shade, file));
        }
        paintings.push(PaintingSpec::base(
            v.name.clone(),
            CameraSpec::perspective(
                v.eye.to_array(),
                v.at.to_array(),
                view.camera.up.to_array(),
                FOV_DEG,
            ),
            shades,
        ));
    }
    let scene = SceneFile {
        mesh: "mesh.glb".into(),
        atlas: AtlasSection {
            uv,
            resolution,
            padding: 2,
            materials: None,
        },
        shading: ShadingSection::default(),
        paintings,
        lights: Vec::new(),
        ambient: None,
    };
    let path = dir.join("scene.toml");
    std::fs::write(&path, scene.to_toml()).unwrap();
    path
}

/// What a pipeline bake of a [`write_scene`] scene achieved.
struct Measured {
    outcome: Outcome,
    accuracy: Accuracy,
    /// Of the interior texels that some view sees (frustum, facing, unoccluded) at a
    /// shading-normal angle its automatic mask weights (below 98% of α_m), the fraction
    /// the bake covers; and how many such texels there are.
    admitted_coverage: f64,
    admitted: usize,
    /// The largest channel error of a covered interior texel at the lit level.
    max_error: f32,
}

/// Bakes a scene written by [`write_scene`] and measures it against the truth.
fn bake_and_measure(scene: &Path) -> Measured {
    let out = scene.with_file_name("out.glb");
    let outcome = bake_default(scene, &out).expect("the scene bakes");
    assert!(out.is_file(), "no output written");
    let views = views_of(&Scene::load(scene).unwrap()).unwrap();
    let geometry = outcome.mesh.world();
    let accuracy = measure(
        outcome.baked(),
        outcome.texels(),
        &truth_at,
        Some((&outcome.bvh, &geometry, &views)),
    );
    let max_angle = 0.98 * BakeOptions::default().max_angle_deg.to_radians();
    let mut admitted = vec![false; outcome.texels().texels.len()];
    for v in &views {
        let seen = seen_texels(&outcome.bvh, &geometry, outcome.texels(), v);
        for ((a, t), seen) in admitted.iter_mut().zip(&outcome.texels().texels).zip(seen) {
            let angle = t
                .normal(&geometry)
                .dot(v.camera.to_camera(t.position))
                .clamp(-1.0, 1.0)
                .acos();
            *a |= seen && t.interior && angle < max_angle;
        }
    }
    let res = outcome.baked().resolution;
    let (mut count, mut covered, mut max_error) = (0, 0, 0f32);
    for (t, a) in outcome.texels().texels.iter().zip(&admitted) {
        let at = t.atlas_index(res);
        if *a {
            count += 1;
            covered += outcome.baked().covered[at] as usize;
        }
        if t.interior && outcome.baked().covered[at] {
            let got = outcome.baked().highest().texels.get(at);
            max_error = max_error.max(max_channel(got - truth_at(t.position, 1.0)));
        }
    }
    Measured {
        outcome,
        accuracy,
        admitted_coverage: covered as f64 / count.max(1) as f64,
        admitted: count,
        max_error,
    }
}

/// Prints the figures of a pipeline bake in one line per aspect.
fn print_bake(case: &str, m: &Measured) {
    let mesh = &m.outcome.report.mesh;
    println!(
        "{case}: {} triangles ({} degenerate), {} vertices ({} unreferenced), atlas {:?} with {} charts",
        mesh.triangles,
        mesh.degenerate_triangles,
        mesh.vertices,
        mesh.unreferenced_vertices,
        m.outcome.report.atlas.materials[0].source,
        m.outcome.report.atlas.materials[0].charts,
    );
    let lit = m.accuracy.levels.last().unwrap();
    println!(
        "{case}: coverage {:.4} of all surface texels, {:.4} of the {} the views see, {:.4} of the {} they see within the mask's angle; lit level {:.1} dB, p99 error {:.4}, max error {:.4} over {} texels",
        m.outcome.report.bake.coverage,
        m.accuracy.coverage_of_seen,
        m.accuracy.seen_texels,
        m.admitted_coverage,
        m.admitted,
        lit.psnr,
        lit.p99,
        m.max_error,
        lit.texels
    );
    for warning in &m.outcome.report.warnings {
        println!("{case}: warning: {warning}");
    }
}

// ---------------------------------------------------------------------------------------
// Grazing angles

/// A unit plane facing +Z seen from 0 to 88 degrees off its normal: the weight of every
/// texel is the automatic mask 1 - α/α_m of its own angle, so the mean weight falls
/// monotonically and smoothly to zero at α_m = 85°, and no texel that should have weight
/// loses it (acne).
#[test]
fn grazing_weights_fade_smoothly_without_acne() {
    let resolution = 64;
    let mut soup = Soup::default();
    soup.quad(
        rect_z(Vec2::splat(-0.5), Vec2::splat(0.5), 0.0),
        Vec2::splat(0.1),
        Vec2::splat(0.9),
    );
    let mesh = soup.mesh("plane");
    let max_angle = BakeOptions::default().max_angle_deg.to_radians();
    // Texels within a few centimetres of the plane's edge lie on its silhouette against
    // the background, where the halo may legitimately drop taps; they are not counted.
    let border = 0.06;
    let mut means = Vec::new();
    println!(
        "grazing: angle, mean weight, max |weight - (1 - α/α_m)|, zero-weight texels that should have weight"
    );
    for degrees in (0..=88).step_by(4) {
        let theta = (degrees as f32).to_radians();
        let eye = Vec3::new(theta.sin(), 0.0, theta.cos()) * 3.0;
        let bake = bake_in_memory(&mesh, &[view(eye, Vec3::ZERO, 256)], resolution, &truth);
        let (mut sum, mut count, mut deviation, mut acne) = (0.0, 0, 0f32, 0);
        for t in &bake.texels.texels {
            let p = t.position;
            if !t.interior || p.x.abs() > 0.5 - border || p.y.abs() > 0.5 - border {
                continue;
            }
            let alpha = Vec3::Z.dot((eye - p).normalize()).clamp(-1.0, 1.0).acos();
            let expected = (1.0 - alpha / max_angle).max(0.0);
            let w = bake.weight(t.x.into(), t.y.into());
            deviation = deviation.max((w - expected).abs());
            if expected > 1e-3 && w == 0.0 {
                acne += 1;
            }
            sum += w as f64;
            count += 1;
        }
        let mean = sum / count as f64;
        println!("grazing: {degrees:2}°  {mean:.4}  {deviation:.2e}  {acne}");
        assert_eq!(
            acne, 0,
            "{degrees}°: {acne} texels lost their weight (acne)"
        );
        assert!(
            deviation < 1e-3,
            "{degrees}°: weight deviates from the mask by {deviation}"
        );
        means.push((degrees, mean));
    }
    let steps: Vec<f64> = means.windows(2).map(|w| w[0].1 - w[1].1).collect();
    let max_step = steps.iter().cloned().fold(0.0, f64::max);
    // Neighbouring angles are 4° apart; the mask falls by 4/85 per 4° at the plane's centre.
    let bound = 1.25 * 4.0 / 85.0;
    println!("grazing: largest fall between neighbouring angles {max_step:.4} (bound {bound:.4})");
    assert!(
        steps.iter().all(|&s| s >= -1e-6),
        "the weight must not grow with the angle: {means:?}"
    );
    assert!(max_step <= bound, "the weight drops abruptly: {means:?}");
    assert!(means.last().unwrap().1 == 0.0, "88° is past α_m = 85°");
    assert!(means[means.len() - 2].1 > 0.0, "84° is inside α_m");
}

/// A tessellated sphere seen from one side: every texel up to the silhouette has the
/// weight of its own angle, and no texel is an isolated hole among weighted neighbours.
#[test]
fn grazing_sphere_rim_has_no_acne() {
    let resolution = 128;
    let mesh = uv_sphere(32, 0.5);
    let eye = Vec3::new(0.0, 0.0, 3.0);
    let bake = bake_in_memory(&mesh, &[view(eye, Vec3::ZERO, 256)], resolution, &truth);
    let max_angle = BakeOptions::default().max_angle_deg.to_radians();
    let (mut acne, mut isolated, mut considered) = (0, 0, 0);
    // The smallest angle at which a texel inside α_m has no weight, if any has none.
    let mut worst_missing: Option<f32> = None;
    let geometry = mesh.world();
    for t in bake.texels.texels.iter().filter(|t| t.interior) {
        let alpha = t
            .normal(&geometry)
            .dot((eye - t.position).normalize())
            .clamp(-1.0, 1.0)
            .acos();
        let w = bake.weight(t.x.into(), t.y.into());
        if w == 0.0 && alpha < max_angle {
            let degrees = alpha.to_degrees();
            worst_missing = Some(worst_missing.map_or(degrees, |m| m.min(degrees)));
        }
        // Up to 75°: beyond it the facets' own normals (7.5° apart) and the halo at the
        // silhouette legitimately decide, and the mask is below 0.12 anyway.
        if alpha.to_degrees() < 75.0 {
            considered += 1;
            acne += (w == 0.0) as usize;
        }
        if w == 0.0 {
            let neighbours_weighted = (-1i32..=1)
                .flat_map(|dy| (-1i32..=1).map(move |dx| (dx, dy)))
                .filter(|&d| d != (0, 0))
                .all(|(dx, dy)| {
                    let (x, y) = (t.x as i32 + dx, t.y as i32 + dy);
                    bake.texels
                        .at(x as u32, y as u32)
                        .is_some_and(|_| bake.weight(x as u32, y as u32) > 0.0)
                });
            isolated += neighbours_weighted as usize;
        }
    }
    println!(
        "grazing sphere: {acne} of {considered} texels under 75° without weight, {isolated} isolated zero-weight texels, smallest angle below α_m of a texel without weight (degrees) {worst_missing:?}"
    );
    assert_eq!(acne, 0, "acne below 75°");
    assert_eq!(isolated, 0, "isolated holes");
    assert!(worst_missing.is_none_or(|m| m > 75.0));
}

// ---------------------------------------------------------------------------------------
// Thin walls

/// A wall and a smaller parallel wall just behind it, both facing the camera: from any
/// direction the back wall is completely hidden, so it must get no weight at all, down to
/// gaps barely above the ray epsilon (RAY_EPSILON of the viewing distance); the front
/// wall keeps its texels (no acne from the same epsilon).
#[test]
fn thin_walls_do_not_leak() {
    let resolution = 128;
    let distance = 3.0;
    let directions = [
        Vec3::Z,
        Vec3::new(0.5, 0.0, 0.866),
        Vec3::new(-0.866, 0.0, 0.5),
        Vec3::new(0.4, 0.5, 1.0).normalize(),
    ];
    println!(
        "thin walls at {distance} m: gap, gap / (distance x RAY_EPSILON), worst back-wall texels with weight, worst front coverage"
    );
    for gap in [3e-3, 1e-3, 5e-4, 3.5e-4, 1e-4] {
        let mut soup = Soup::default();
        soup.quad(
            rect_z(Vec2::splat(-0.5), Vec2::splat(0.5), 0.0),
            Vec2::new(0.02, 0.02),
            Vec2::new(0.48, 0.48),
        );
        // Inset by 10 cm, so no part of it peeks out past the front wall's edge.
        soup.quad(
            rect_z(Vec2::splat(-0.4), Vec2::splat(0.4), -gap),
            Vec2::new(0.52, 0.02),
            Vec2::new(0.98, 0.48),
        );
        let mesh = soup.mesh("walls");
        let (mut worst_leak, mut worst_front) = (0usize, 1f64);
        for direction in directions {
            let bake = bake_in_memory(
                &mesh,
                &[view(direction * distance, Vec3::ZERO, 256)],
                resolution,
                &truth,
            );
            let (mut leak, mut front, mut front_total) = (0, 0, 0);
            for t in &bake.texels.texels {
                let back = t.position.z < -gap * 0.5;
                let w = bake.weight(t.x.into(), t.y.into());
                if back {
                    leak += (w > 0.0) as usize;
                } else if t.interior {
                    front_total += 1;
                    front += (w > 0.0) as usize;
                }
            }
            worst_leak = worst_leak.max(leak);
            worst_front = worst_front.min(front as f64 / front_total as f64);
        }
        let ratio = gap / (distance * RAY_EPSILON);
        println!("thin walls: {gap:.1e} m  {ratio:5.2}  {worst_leak}  {worst_front:.4}");
        if ratio > 1.1 {
            assert_eq!(
                worst_leak, 0,
                "{gap} m wall: the back wall is painted through it"
            );
            // Only the rim of the front wall (halo against the background) may be dropped.
            assert!(
                worst_front > 0.95,
                "{gap} m wall: front coverage {worst_front}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Occluding silhouettes

/// A box in front of a plane, painted in a colour the plane's truth never has: no texel
/// of the plane may take on the box's colour (or the background's) through bilinear taps
/// that straddle the box's silhouette, and no texel of the box the plane's.
#[test]
fn occluding_silhouettes_do_not_bleed() {
    let resolution = 256;
    let mut soup = Soup::default();
    soup.quad(
        rect_z(Vec2::splat(-1.0), Vec2::splat(1.0), 0.0),
        Vec2::splat(0.01),
        Vec2::splat(0.62),
    );
    // The box: 0.4 m wide, from 0.15 to 0.55 in front of the plane; six faces, outwards.
    let (lo, hi) = (Vec3::new(-0.1, -0.15, 0.15), Vec3::new(0.3, 0.25, 0.55));
    let c =
        |x: usize, y: usize, z: usize| Vec3::new([lo.x, hi.x][x], [lo.y, hi.y][y], [lo.z, hi.z][z]);
    let faces = [
        [c(0, 0, 1), c(1, 0, 1), c(1, 1, 1), c(0, 1, 1)], // +Z
        [c(1, 0, 0), c(0, 0, 0), c(0, 1, 0), c(1, 1, 0)], // -Z
        [c(1, 0, 1), c(1, 0, 0), c(1, 1, 0), c(1, 1, 1)], // +X
        [c(0, 0, 0), c(0, 0, 1), c(0, 1, 1), c(0, 1, 0)], // -X
        [c(0, 1, 1), c(1, 1, 1), c(1, 1, 0), c(0, 1, 0)], // +Y
        [c(0, 0, 0), c(1, 0, 0), c(1, 0, 1), c(0, 0, 1)], // -Y
    ];
    for (i, face) in faces.into_iter().enumerate() {
        let origin = if i < 3 {
            Vec2::new(0.65, 0.01 + i as f32 * 0.2)
        } else {
            Vec2::new(0.01 + (i - 3) as f32 * 0.2, 0.65)
        };
        soup.quad(face, origin, origin + Vec2::splat(0.17));
    }
    let mesh = soup.mesh("plane and box");
    let colour = |p: Vec3| if p.z > 0.05 { OCCLUDER } else { truth(p) };
    let views = [
        view(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 256),
        view(Vec3::new(1.6, 1.0, 2.4), Vec3::ZERO, 256),
        view(Vec3::new(-1.5, -0.5, 2.5), Vec3::ZERO, 256),
    ];
    let bake = bake_in_memory(&mesh, &views, resolution, &colour);
    let (mut plane_error, mut plane_texels, mut bled) = (0f32, 0, 0);
    let (mut box_error, mut box_texels) = (0f32, 0);
    for t in bake.texels.texels.iter().filter(|t| t.interior) {
        if !bake.covered(t.x.into(), t.y.into()) {
            continue;
        }
        let got = bake.lit(t.x.into(), t.y.into());
        if t.position.z.abs() < 1e-5 {
            let error = max_channel(got - truth(t.position));
            plane_error = plane_error.max(error);
            plane_texels += 1;
            bled += (got.x > 0.4) as usize;
        } else {
            box_error = box_error.max(max_channel(got - OCCLUDER));
            box_texels += 1;
        }
    }
    println!(
        "silhouettes: plane {plane_texels} covered texels, max error {plane_error:.2e}, {bled} with the occluder's red; box {box_texels} covered texels, max error {box_error:.2e}"
    );
    assert!(plane_texels > 10_000, "the plane is covered");
    assert_eq!(bled, 0, "the box's colour bled onto the plane");
    assert!(plane_error < 0.01, "plane error {plane_error}");
    assert!(box_texels > 1_000, "the box is covered");
    assert!(box_error < 0.01, "box error {box_error}");
}

// ---------------------------------------------------------------------------------------
// UV seams

/// Renders an asset with ambient light 1 and no lights, so every pixel shows the lit
/// atlas, and returns per pixel (rendered colour, surface point hit) for pixels whose
/// surface faces the camera by more than 60° of arc from the silhouette.
fn render_lit(glb: &Path, camera: Camera, size: u32) -> Vec<Option<(Vec3, Vec3)>> {
    let asset = BakedAsset::load(glb).expect("the .glb reads back");
    let bvh = SceneBvh::build(&asset.geometry, BvhPreset::MediumBuild);
    let settings = RenderSettings {
        width: size,
        height: size,
        camera,
        lighting: Lighting {
            ambient: Vec3::ONE,
            lights: Vec::new(),
        },
        spp: 1,
        background: Vec3::ZERO,
    };
    let frame = render_asset(&asset, &bvh, &settings);
    (0..size * size)
        .map(|i| {
            let uv = Vec2::new(
                ((i % size) as f32 + 0.5) / size as f32,
                ((i / size) as f32 + 0.5) / size as f32,
            );
            let (o, d) = camera.ray(uv);
            let (_, t) = bvh.closest_front_hit(o, d, f32::INFINITY)?;
            let p = o + d * t;
            // Only where the surface faces the camera well: pixels near the silhouette mix
            // surface and background by design.
            if p.normalize().dot(-d) < 0.5 {
                return None;
            }
            Some((frame.colour.pixels[i as usize].truncate(), p))
        })
        .collect()
}

/// A sphere whose UVs have a seam (the meridian at +X, u = 0 on one side and u = 1 on
/// the other) rendered across the seam: the colour step between neighbouring pixels
/// across the seam is no larger than the truth's own step plus a tolerance, and no larger
/// than steps elsewhere. The same with xatlas's seams, wherever they fall: the render
/// matches the truth everywhere.
#[test]
fn uv_seams_do_not_show_in_renders() {
    let dir = scratch_dir("stability_seam");
    let mesh = uv_sphere(32, 0.5);
    let scene = write_scene(
        &dir,
        &mesh,
        &views_around(2.5),
        256,
        512,
        UvSource::Existing,
    );
    let measured = bake_and_measure(&scene);
    print_bake("seam (existing UVs)", &measured);
    let size = 128;
    let seam_camera = camera(Vec3::new(2.2, 0.2, 0.0), Vec3::ZERO);
    let pixels = render_lit(&dir.join("out.glb"), seam_camera, size);
    // Azimuth of a sphere point in the UV sphere's parametrisation: 0 on the seam.
    let azimuth = |p: Vec3| (-p.z).atan2(p.x);
    let (mut seam_excess, mut away_excess, mut seam_pairs) = (0f32, 0f32, 0);
    let (mut seam_error, mut away_error) = (0f32, 0f32);
    for y in 0..size {
        for x in 0..size - 1 {
            let (Some((c0, p0)), Some((c1, p1))) = (
                pixels[(y * size + x) as usize],
                pixels[(y * size + x + 1) as usize],
            ) else {
                continue;
            };
            let (a0, a1) = (azimuth(p0), azimuth(p1));
            // The colour step beyond what the truth itself does between the two points.
            let excess = max_channel(c1 - c0) - max_channel(truth(p1) - truth(p0));
            let error = max_channel(c0 - truth(p0));
            if a0.signum() != a1.signum() && a0.abs() < 0.1 && a1.abs() < 0.1 {
                seam_pairs += 1;
                seam_excess = seam_excess.max(excess);
                seam_error = seam_error.max(error);
            } else if a0.abs() > 0.15 {
                away_excess = away_excess.max(excess);
                away_error = away_error.max(error);
            }
        }
    }
    println!(
        "seam (existing UVs): {seam_pairs} pixel pairs across the seam: largest excess step {seam_excess:.4} (elsewhere {away_excess:.4}), largest error {seam_error:.4} (elsewhere {away_error:.4})"
    );
    assert!(seam_pairs > 50, "the view must cross the seam");
    assert!(seam_excess < 0.01, "the seam shows: step {seam_excess}");
    assert!(seam_excess <= away_excess + 0.004);
    assert!(seam_error < 0.015, "error at the seam {seam_error}");

    // xatlas cuts its own seams; measure the whole render from two sides.
    let dir = scratch_dir("stability_seam_xatlas");
    let mut no_uvs = mesh.clone();
    no_uvs.parts[0].uvs = None;
    let scene = write_scene(
        &dir,
        &no_uvs,
        &views_around(2.5),
        256,
        512,
        UvSource::Xatlas,
    );
    let measured = bake_and_measure(&scene);
    print_bake("seam (xatlas)", &measured);
    let mut worst_step = 0f32;
    let mut worst_error = 0f32;
    for eye in [Vec3::new(2.2, 0.2, 0.0), Vec3::new(-1.2, 1.0, 1.6)] {
        let pixels = render_lit(&dir.join("out.glb"), camera(eye, Vec3::ZERO), size);
        for y in 0..size {
            for x in 0..size - 1 {
                let (Some((c0, p0)), Some((c1, _))) = (
                    pixels[(y * size + x) as usize],
                    pixels[(y * size + x + 1) as usize],
                ) else {
                    continue;
                };
                worst_error = worst_error.max(max_channel(c0 - truth(p0)));
                worst_step = worst_step.max(max_channel(c1 - c0));
            }
        }
    }
    println!(
        "seam (xatlas): largest error of any pixel {worst_error:.4}, largest neighbouring step {worst_step:.4}"
    );
    assert!(
        worst_error < 0.015,
        "xatlas seams show: error {worst_error}"
    );
}

// ---------------------------------------------------------------------------------------
// Pathological meshes, through the whole pipeline

/// The sphere of these tests without UVs (xatlas unwraps it).
fn bare_sphere() -> Mesh {
    let mut mesh = uv_sphere(16, 0.5);
    mesh.parts[0].uvs = None;
    mesh
}

/// Checks a pipeline bake of a pathological mesh: it covers what the views see within
/// the mask's angle, and matches the truth there. The error bounds allow for 8-bit PNG
/// paintings (one sRGB step is up to 0.005 in linear light); a texel that mixes in another
/// surface's or the background's colour is off by 0.1 or more.
fn assert_sane(case: &str, m: &Measured) {
    let lit = m.accuracy.levels.last().unwrap();
    assert!(
        m.admitted_coverage >= 0.995,
        "{case}: coverage of what the views see {}",
        m.admitted_coverage
    );
    assert!(lit.p99 <= 0.006, "{case}: p99 error {}", lit.p99);
    assert!(m.max_error <= 0.02, "{case}: max error {}", m.max_error);
}

/// Repeated indices, collinear vertices and coincident vertices make zero-area
/// triangles; with existing UVs, a triangle whose UVs collapse to a point has no texels.
/// All are counted and kept, none gets texels or blocks rays, the rest bakes normally.
#[test]
fn degenerate_and_zero_area_triangles_bake() {
    let baseline = uv_sphere(16, 0.5).stats().degenerate_triangles;
    let mut with_uvs = uv_sphere(16, 0.5);
    {
        let part = &mut with_uvs.parts[0];
        let n = part.positions.len() as u32;
        // Three collinear points, three coincident points, and a repeated index.
        for p in [
            Vec3::new(0.0, 0.0, 0.6),
            Vec3::new(0.1, 0.0, 0.6),
            Vec3::new(0.2, 0.0, 0.6),
            Vec3::new(0.3, 0.3, 0.3),
            Vec3::new(0.3, 0.3, 0.3),
            Vec3::new(0.3, 0.3, 0.3),
        ] {
            part.positions.push(p);
            part.normals.push(Vec3::Z);
            part.uvs.as_mut().unwrap().push(Vec2::new(0.97, 0.97));
        }
        part.indices
            .extend([n, n + 1, n + 2, n + 3, n + 4, n + 5, 0, 0, 40]);
        // A real triangle in front of the sphere whose UVs all coincide.
        for p in [
            Vec3::new(-0.2, -0.2, 0.7),
            Vec3::new(0.2, -0.2, 0.7),
            Vec3::new(0.0, 0.2, 0.7),
        ] {
            part.positions.push(p);
            part.normals.push(Vec3::Z);
            part.uvs.as_mut().unwrap().push(Vec2::new(0.98, 0.02));
        }
        part.indices.extend([n + 6, n + 7, n + 8]);
    }
    for (case, mesh, uv) in [
        (
            "degenerate (existing UVs)",
            with_uvs.clone(),
            UvSource::Existing,
        ),
        (
            "degenerate (xatlas)",
            {
                let mut m = with_uvs.clone();
                m.parts[0].uvs = None;
                m
            },
            UvSource::Xatlas,
        ),
    ] {
        let dir = scratch_dir(&format!("stability_{}", case.replace([' ', '(', ')'], "_")));
        let scene = write_scene(&dir, &mesh, &views_around(2.5), 128, 256, uv);
        let measured = bake_and_measure(&scene);
        print_bake(case, &measured);
        assert_eq!(
            measured.outcome.report.mesh.degenerate_triangles,
            baseline + 3,
            "{case}: the three zero-area triangles are counted"
        );
        // The UV-collapsed triangle hides part of the sphere from the +Z views and is
        // itself unpaintable, so what the views see is covered except its texel-less self.
        assert_sane(case, &measured);
    }
}

/// An unwelded sphere (every triangle has its own three vertices), extra unreferenced
/// duplicate vertices and triangles listed twice (coincident faces).
#[test]
fn duplicate_vertices_and_faces_bake() {
    let welded = bare_sphere();
    let part = &welded.parts[0];
    let mut positions: Vec<Vec3> = part
        .indices
        .iter()
        .map(|&i| part.positions[i as usize])
        .collect();
    let mut indices: Vec<u32> = (0..positions.len() as u32).collect();
    // Ten unreferenced copies of the first vertex.
    positions.extend(std::iter::repeat_n(positions[0], 10));
    // The first 40 triangles once more, on the same vertices.
    indices.extend_from_within(..120);
    let mesh = Mesh::single("duplicates", positions, indices, None);
    let dir = scratch_dir("stability_duplicates");
    let scene = write_scene(&dir, &mesh, &views_around(2.5), 128, 256, UvSource::Xatlas);
    let measured = bake_and_measure(&scene);
    print_bake("duplicates", &measured);
    assert_eq!(measured.outcome.report.mesh.unreferenced_vertices, 10);
    assert_sane("duplicates", &measured);
}

/// Three fins sharing one edge (an edge with three faces) and two triangles sharing
/// only a vertex (a bow tie).
#[test]
fn non_manifold_edges_bake() {
    let mut positions = vec![Vec3::new(0.0, -0.5, 0.0), Vec3::new(0.0, 0.5, 0.0)];
    let mut indices = Vec::new();
    for k in 0..3 {
        let a = (k as f32 * 120.0 + 15.0).to_radians();
        let outer = Vec3::new(a.cos(), 0.0, a.sin()) * 0.6;
        let n = positions.len() as u32;
        positions.push(outer + Vec3::new(0.0, -0.5, 0.0));
        positions.push(outer + Vec3::new(0.0, 0.5, 0.0));
        indices.extend([0, n, n + 1, 0, n + 1, 1]);
    }
    let centre = positions.len() as u32;
    positions.extend([
        Vec3::new(0.0, 0.8, 0.0),
        Vec3::new(-0.3, 0.7, 0.1),
        Vec3::new(-0.3, 0.9, 0.1),
        Vec3::new(0.3, 0.9, 0.1),
        Vec3::new(0.3, 0.7, 0.1),
    ]);
    indices.extend([
        centre,
        centre + 1,
        centre + 2,
        centre,
        centre + 3,
        centre + 4,
    ]);
    let mesh = Mesh::single("fins", positions, indices, None);
    let dir = scratch_dir("stability_non_manifold");
    let scene = write_scene(&dir, &mesh, &views_around(3.0), 128, 256, UvSource::Xatlas);
    let measured = bake_and_measure(&scene);
    print_bake("non-manifold", &measured);
    assert_sane("non-manifold", &measured);
}

/// Two quads crossing at right angles and a third through both, each cutting the others
/// along a line: the texels along the intersection lines are occluded or seen exactly as
/// the geometry says.
#[test]
fn intersecting_polygons_bake() {
    let mut soup = Soup::default();
    let quads = [
        // In the plane z = 0, facing +Z.
        [
            Vec3::new(-0.5, -0.5, 0.0),
            Vec3::new(0.5, -0.5, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(-0.5, 0.5, 0.0),
        ],
        // In the plane x = 0, facing +X.
        [
            Vec3::new(0.0, -0.5, 0.5),
            Vec3::new(0.0, -0.5, -0.5),
            Vec3::new(0.0, 0.5, -0.5),
            Vec3::new(0.0, 0.5, 0.5),
        ],
        // Tilted through both, facing up and towards +Z.
        [
            Vec3::new(-0.6, -0.3, 0.4),
            Vec3::new(0.6, -0.3, 0.4),
            Vec3::new(0.6, 0.3, -0.4),
            Vec3::new(-0.6, 0.3, -0.4),
        ],
    ];
    for (i, q) in quads.into_iter().enumerate() {
        let origin = Vec2::new(0.02 + 0.33 * i as f32, 0.02);
        soup.quad(q, origin, origin + Vec2::splat(0.3));
    }
    let mesh = soup.mesh("crossing");
    let dir = scratch_dir("stability_intersecting");
    let scene = write_scene(
        &dir,
        &mesh,
        &views_around(3.0),
        128,
        256,
        UvSource::Existing,
    );
    let measured = bake_and_measure(&scene);
    print_bake("intersecting", &measured);
    assert_sane("intersecting", &measured);
}

/// Painting cameras inside a closed mesh see only back faces: the bake completes, the
/// inside painting covers nothing, and the report says what is uncovered.
#[test]
fn camera_inside_the_mesh_is_reported_not_fatal() {
    let mesh = uv_sphere(16, 0.5);
    for (case, views) in [
        ("inside only", vec![named("inside", Vec3::ZERO, Vec3::Z)]),
        (
            "inside and outside",
            vec![
                named("inside", Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.1, 0.0, 1.0)),
                named("outside", Vec3::new(0.0, 0.0, 2.5), Vec3::ZERO),
            ],
        ),
        (
            "eye on the surface",
            vec![named("surface", Vec3::new(0.0, 0.0, 0.5), Vec3::ZERO)],
        ),
    ] {
        let dir = scratch_dir(&format!("stability_inside_{}", case.replace(' ', "_")));
        let scene = write_scene(&dir, &mesh, &views, 64, 64, UvSource::Existing);
        let out = dir.join("out.glb");
        let outcome = bake_default(&scene, &out)
            .unwrap_or_else(|e| panic!("{case}: the bake must complete: {e}"));
        let texels: Vec<(String, usize)> = outcome
            .report
            .bake
            .paintings
            .iter()
            .map(|p| (p.name.clone(), p.texels))
            .collect();
        println!(
            "camera inside ({case}): texels per painting {texels:?}, coverage {:.4}, warnings {:?}",
            outcome.report.bake.coverage, outcome.report.warnings
        );
        for (name, count) in &texels {
            if name != "outside" {
                assert_eq!(*count, 0, "{case}: '{name}' sees the sphere's inside");
            }
        }
        assert!(
            outcome
                .report
                .warnings
                .iter()
                .any(|w| w.contains("not covered")),
            "{case}: the uncovered texels are reported"
        );
        assert!(out.is_file());
    }
}

// ---------------------------------------------------------------------------------------
// Images: huge, tiny, zero-size, NaN and infinite

/// A 1 m plane facing +Z painted from +Z at 64² (two uniform shade images): the scene the
/// image cases break. Returns the scene file.
fn plane_scene(name: &str) -> PathBuf {
    let dir = scratch_dir(name);
    let mut soup = Soup::default();
    soup.quad(
        rect_z(Vec2::splat(-0.5), Vec2::splat(0.5), 0.0),
        Vec2::splat(0.05),
        Vec2::splat(0.95),
    );
    write_scene(
        &dir,
        &soup.mesh("plane"),
        &[named("front", Vec3::new(0.0, 0.0, 2.5), Vec3::ZERO)],
        64,
        64,
        UvSource::Existing,
    )
}

/// A zlib stream of a few zero bytes (stored, uncompressed), for hand-made PNGs.
const SOME_ZEROS_ZLIB: [u8; 16] = [
    0x78, 0x01, 0x01, 0x05, 0x00, 0xfa, 0xff, 0, 0, 0, 0, 0, 0x00, 0x05, 0x00, 0x01,
];

/// Bakes `scene` expecting a refusal whose message contains every needle, with nothing
/// written. Returns the message.
fn assert_refused(scene: &Path, needles: &[&str]) -> String {
    let out = scene.with_file_name("refused.glb");
    let error = match bake_default(scene, &out) {
        Ok(_) => panic!("{} was baked but must be refused", scene.display()),
        Err(e) => e.to_string(),
    };
    for needle in needles {
        assert!(error.contains(needle), "'{error}' lacks '{needle}'");
    }
    assert!(!out.exists(), "an output was written");
    error
}

#[test]
fn huge_images_are_refused_or_baked() {
    // A header claiming a gigapixel over a few bytes of data: refused before allocating.
    let scene = plane_scene("stability_huge_header");
    for (w, h) in [(1_000_000, 1_000_000), (u32::MAX / 4, 2), (70_000, 70_000)] {
        std::fs::write(
            scene.with_file_name("front_lit.png"),
            png_claiming(w, h, &SOME_ZEROS_ZLIB),
        )
        .unwrap();
        let message = assert_refused(
            &scene,
            &[
                "scene.toml",
                "painting 'front'",
                "shades[1].image",
                "front_lit.png",
            ],
        );
        println!("huge header {w}x{h}: {message}");
    }

    // A real, very wide image: 16384 x 64 pixels (aspect 256) for both shades. The camera
    // then sees almost 180° horizontally; the plane is a sliver in the middle.
    let scene = plane_scene("stability_huge_valid");
    let (w, h) = (16_384, 64);
    let dir = scene.parent().unwrap();
    for (file, value) in [("front_dark.png", 40u8), ("front_lit.png", 200)] {
        image::RgbaImage::from_pixel(w, h, image::Rgba([value, value, value, 255]))
            .save(dir.join(file))
            .unwrap();
    }
    let outcome = bake_default(&scene, &dir.join("out.glb")).expect("a large valid image bakes");
    println!(
        "huge valid {w}x{h}: {} texels painted, coverage {:.4}, warnings {:?}",
        outcome.report.bake.paintings[0].texels,
        outcome.report.bake.coverage,
        outcome.report.warnings
    );
    assert!(outcome.report.bake.paintings[0].texels > 0);
    let lit = outcome.baked().highest();
    assert!(lit.texels.linear().iter().all(|v| v.is_finite()));
}

#[test]
fn tiny_images_bake_and_cover_nothing_they_cannot_see() {
    // A 1x1 painting has no pixel whose bilinear taps are all real pixels except its very
    // centre, so it paints (almost) nothing; the bake completes and says so.
    let scene = plane_scene("stability_tiny");
    let dir = scene.parent().unwrap();
    for (file, value) in [("front_dark.png", 40u8), ("front_lit.png", 200)] {
        image::RgbaImage::from_pixel(1, 1, image::Rgba([value, value, value, 255]))
            .save(dir.join(file))
            .unwrap();
    }
    let outcome = bake_default(&scene, &dir.join("out.glb")).expect("a 1x1 painting bakes");
    let painted = outcome.report.bake.paintings[0].texels;
    println!(
        "tiny 1x1: {painted} texels painted of {}, warnings {:?}",
        outcome.report.bake.surface_texels, outcome.report.warnings
    );
    assert!(painted <= 4, "a 1x1 painting cannot paint {painted} texels");
    assert!(
        outcome
            .report
            .warnings
            .iter()
            .any(|w| w.contains("not covered"))
    );
    let lit = outcome.baked().highest();
    assert!(lit.texels.linear().iter().all(|v| v.is_finite()));
}

#[test]
fn zero_size_and_empty_images_are_refused() {
    let scene = plane_scene("stability_zero_size");
    let lit = scene.with_file_name("front_lit.png");
    for (case, bytes) in [
        ("zero width", png_claiming(0, 64, &SOME_ZEROS_ZLIB)),
        ("zero height", png_claiming(64, 0, &SOME_ZEROS_ZLIB)),
        ("zero by zero", png_claiming(0, 0, &SOME_ZEROS_ZLIB)),
        ("empty file", Vec::new()),
    ] {
        std::fs::write(&lit, bytes).unwrap();
        let message = assert_refused(
            &scene,
            &["painting 'front'", "shades[1].image", "front_lit.png"],
        );
        println!("zero-size ({case}): {message}");
    }
}

/// A painting's images decode in parallel, and the one reported of several broken ones is
/// the first in the scene file, whichever finished first.
#[test]
fn the_first_broken_image_in_the_scene_is_the_one_reported() {
    let scene = plane_scene("stability_first_broken");
    // Headers that read (so the bake gets as far as decoding) over too little data.
    for file in ["front_dark.png", "front_lit.png"] {
        std::fs::write(
            scene.with_file_name(file),
            png_claiming(64, 64, &SOME_ZEROS_ZLIB),
        )
        .unwrap();
    }
    for _ in 0..4 {
        let message = assert_refused(
            &scene,
            &["painting 'front'", "shades[0].image", "front_dark.png"],
        );
        assert!(!message.contains("shades[1]"), "{message}");
        println!("{message}");
    }
}

/// Writes a 64x64 RGBA float EXR that is `fill` everywhere except `odd` at one pixel.
fn write_exr(path: &Path, fill: Vec4, odd: Vec4) {
    let mut pixels = vec![fill; 64 * 64];
    pixels[64 * 10 + 10] = odd;
    // encode_exr writes RGB with alpha 1; write RGBA ourselves so alpha can be odd too.
    let image = image::Rgba32FImage::from_fn(64, 64, |x, y| {
        let v = pixels[(y * 64 + x) as usize];
        image::Rgba([v.x, v.y, v.z, v.w])
    });
    image.save(path).unwrap();
}

#[test]
fn nan_and_infinite_pixels_are_refused() {
    let scene = plane_scene("stability_nan_inf");
    let text = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(&scene, text.replace("front_lit.png", "front_lit.exr")).unwrap();
    let exr = scene.with_file_name("front_lit.exr");
    let fill = Vec4::new(0.5, 0.5, 0.5, 1.0);
    for (case, odd) in [
        ("NaN red", Vec4::new(f32::NAN, 0.5, 0.5, 1.0)),
        ("+Inf green", Vec4::new(0.5, f32::INFINITY, 0.5, 1.0)),
        ("-Inf blue", Vec4::new(0.5, 0.5, f32::NEG_INFINITY, 1.0)),
        ("NaN alpha", Vec4::new(0.5, 0.5, 0.5, f32::NAN)),
        ("+Inf alpha", Vec4::new(0.5, 0.5, 0.5, f32::INFINITY)),
    ] {
        write_exr(&exr, fill, odd);
        let message = assert_refused(
            &scene,
            &[
                "painting 'front'",
                "shades[1].image",
                "front_lit.exr",
                "NaN or infinite",
            ],
        );
        println!("non-finite ({case}): {message}");
    }
    // A sane EXR bakes, so the refusals above are about the values alone.
    write_exr(&exr, fill, fill);
    bake_default(&scene, &scene.with_file_name("ok.glb")).expect("a finite EXR bakes");
}

#[test]
fn absurdly_large_finite_pixels_do_not_overflow_the_bake() {
    // Finite but near f32::MAX: sums of such values (blending, gutter dilation, mip
    // filtering) overflow to infinity, so they must be refused like infinities.
    let scene = plane_scene("stability_huge_values");
    let text = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(&scene, text.replace("front_lit.png", "front_lit.exr")).unwrap();
    let exr = scene.with_file_name("front_lit.exr");
    let big = Vec4::new(3e38, 3e38, 3e38, 1.0);
    write_exr(&exr, big, big);
    let message = assert_refused(
        &scene,
        &["painting 'front'", "shades[1].image", "front_lit.exr"],
    );
    println!("huge finite values: {message}");
    // HDR values painters do use still bake, and stay finite.
    let hdr = Vec4::new(40.0, 2.0, 0.5, 1.0);
    write_exr(&exr, hdr, hdr);
    let outcome = bake_default(&scene, &scene.with_file_name("hdr.glb")).expect("an HDR EXR bakes");
    let lit = outcome.baked().highest();
    let brightest = lit.texels.linear().iter().map(|v| v.x).fold(0f32, f32::max);
    println!("HDR values: brightest baked red {brightest}");
    assert!(lit.texels.linear().iter().all(|v| v.is_finite()));
    assert!((brightest - 40.0).abs() < 1e-3);
}

// ---------------------------------------------------------------------------------------
// glTF files that try to escape their folder or lie about their sizes

/// A .gltf of one triangle whose buffer is at `uri` and whose sizes can be falsified.
fn triangle_gltf(
    uri: &str,
    byte_length: u64,
    view_length: u64,
    count: u64,
    view_offset: u64,
) -> String {
    serde_json::json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 } }] }],
        "accessors": [{
            "bufferView": 0, "componentType": 5126, "count": count, "type": "VEC3",
            "min": [0, 0, 0], "max": [1, 1, 0]
        }],
        "bufferViews": [{ "buffer": 0, "byteOffset": view_offset, "byteLength": view_length }],
        "buffers": [{ "uri": uri, "byteLength": byte_length }]
    })
    .to_string()
}

/// The 36 bytes of one triangle's positions.
fn triangle_bytes() -> Vec<u8> {
    [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect()
}

#[test]
fn gltf_uris_that_leave_the_folder_are_refused() {
    let root = scratch_dir("stability_uris");
    let dir = root.join("meshes");
    std::fs::create_dir_all(&dir).unwrap();
    // The file the URIs aim at exists and is a valid buffer, so only the check refuses.
    std::fs::write(root.join("secret.bin"), triangle_bytes()).unwrap();
    std::fs::write(dir.join("local.bin"), triangle_bytes()).unwrap();
    let absolute = root.join("secret.bin").display().to_string();
    let control = dir.join("control.gltf");
    std::fs::write(&control, triangle_gltf("local.bin", 36, 36, 3, 0)).unwrap();
    let (mesh, _) = gltf_load::load(&control).expect("a URI inside the folder loads");
    assert_eq!(mesh.triangle_count(), 1);
    for uri in [
        "../secret.bin".to_string(),
        "./../secret.bin".into(),
        "sub/../../secret.bin".into(),
        "%2e%2e/secret.bin".into(),
        "%2E%2E%2Fsecret.bin".into(),
        absolute.clone(),
        format!("file://{absolute}"),
        "http://127.0.0.1:1/secret.bin".into(),
    ] {
        let file = dir.join("escape.gltf");
        std::fs::write(&file, triangle_gltf(&uri, 36, 36, 3, 0)).unwrap();
        let message = gltf_load::load(&file)
            .err()
            .unwrap_or_else(|| panic!("'{uri}' was followed"))
            .to_string();
        println!("URI '{uri}': {message}");
        assert!(message.contains("escape.gltf"), "{message}");
        assert!(
            message.contains("leaves the file's folder") || message.contains("unsupported scheme"),
            "{message}"
        );
    }
}

#[test]
fn gltf_with_absurd_lengths_is_refused() {
    let dir = scratch_dir("stability_lengths");
    use base64::Engine;
    let data = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(triangle_bytes())
    );
    let huge = 1u64 << 52;
    let control = dir.join("control.gltf");
    std::fs::write(&control, triangle_gltf(&data, 36, 36, 3, 0)).unwrap();
    gltf_load::load(&control).expect("the honest file loads");
    for (case, text, needle) in [
        (
            "buffer byteLength 2^52",
            triangle_gltf(&data, huge, 36, 3, 0),
            "declares",
        ),
        (
            "bufferView byteLength 2^52",
            triangle_gltf(&data, 36, huge, 3, 0),
            "past the end",
        ),
        (
            "bufferView byteOffset 2^52",
            triangle_gltf(&data, 36, 36, 3, huge),
            "past the end",
        ),
        (
            "bufferView offset + length overflow",
            triangle_gltf(&data, 36, u64::MAX / 2 + 1, 3, u64::MAX / 2 + 1),
            "",
        ),
        (
            "accessor count 2^52",
            triangle_gltf(&data, 36, 36, huge, 0),
            "do not fit",
        ),
        (
            "accessor count 4",
            triangle_gltf(&data, 36, 36, 4, 0),
            "do not fit",
        ),
    ] {
        let file = dir.join("absurd.gltf");
        std::fs::write(&file, text).unwrap();
        let message = gltf_load::load(&file)
            .err()
            .unwrap_or_else(|| panic!("{case}: loaded"))
            .to_string();
        println!("{case}: {message}");
        assert!(
            message.contains("absurd.gltf") && message.contains(needle),
            "{message}"
        );
    }

    // A .glb whose headers lie: the JSON and BIN chunks and the file claim 4 GiB, or the
    // file claims less than its own 12-byte header (found by fuzzing: the gltf crate's
    // unchecked subtraction overflowed).
    let glb = mesh_glb(&uv_sphere(4, 0.5)).unwrap();
    let json_length = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    for (case, at, value, needle) in [
        (
            "JSON chunk length",
            12,
            0xFFFF_FFF0u32,
            "a GLB chunk of 4294967280 bytes runs past the file",
        ),
        (
            "BIN chunk length",
            20 + json_length,
            0xFFFF_FFF0,
            "runs past the file",
        ),
        ("file length", 8, 0xFFFF_FFF0, "but the file has"),
        ("file length", 8, 0, "but the file has"),
        ("file length", 8, 11, "but the file has"),
    ] {
        let mut bad = glb.clone();
        bad[at..at + 4].copy_from_slice(&value.to_le_bytes());
        let message = gltf_load::from_bytes(&bad, Path::new("lying.glb"), &mut |_| unreachable!())
            .err()
            .unwrap_or_else(|| panic!("{case}: loaded"))
            .to_string();
        println!("glb {case} {value:#x}: {message}");
        assert!(
            message.starts_with("lying.glb: ") && message.contains(needle),
            "{message}"
        );
    }
}

/// A .gltf of one triangle with POSITION (accessor 0), NORMAL (1) and u16 indices (2) in
/// one base64 buffer, for tests that falsify one property at a time.
fn triangle_with_normals() -> serde_json::Value {
    use base64::Engine;
    let mut bin = triangle_bytes();
    bin.extend(
        [0f32, 0.0, 1.0]
            .repeat(3)
            .iter()
            .flat_map(|v| v.to_le_bytes()),
    );
    bin.extend([0u16, 1, 2, 0].iter().flat_map(|v| v.to_le_bytes()));
    serde_json::json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0, "NORMAL": 1 }, "indices": 2 }] }],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
              "min": [0, 0, 0], "max": [1, 1, 0] },
            { "bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3" },
            { "bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR" }
        ],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 36 },
            { "buffer": 0, "byteOffset": 36, "byteLength": 36 },
            { "buffer": 0, "byteOffset": 72, "byteLength": 6 }
        ],
        "buffers": [{
            "uri": format!("data:application/octet-stream;base64,{}",
                           base64::engine::general_purpose::STANDARD.encode(&bin)),
            "byteLength": bin.len()
        }]
    })
}

/// Accessors whose type, count, stride or existence the gltf crates trust: each of these
/// panicked in the loader or was read as garbage (the first and the missing accessor were
/// found by fuzzing, docs/fuzzing.md) and must be refused; node transforms that overflow
/// the float range likewise.
#[test]
fn gltf_with_wrong_accessor_types_is_refused() {
    let honest = triangle_with_normals();
    let (mesh, _) = gltf_load::from_bytes(
        honest.to_string().as_bytes(),
        Path::new("honest.gltf"),
        &mut |_| unreachable!(),
    )
    .expect("the honest file loads");
    assert_eq!(mesh.triangle_count(), 1);
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 10] = [
        (
            "NORMAL declared VEC2",
            |j| j["accessors"][1]["type"] = "VEC2".into(),
            "NORMAL: accessor 1 is VEC2, but must be VEC3",
        ),
        (
            "NORMAL VEC2 with byteStride 8",
            |j| {
                j["accessors"][1]["type"] = "VEC2".into();
                j["bufferViews"][1]["byteStride"] = 8.into();
            },
            "NORMAL: accessor 1 is VEC2, but must be VEC3",
        ),
        (
            "indices of FLOAT",
            |j| j["accessors"][2]["componentType"] = 5126.into(),
            "indices: accessor 2:",
        ),
        (
            "indices declared VEC2",
            |j| j["accessors"][2]["type"] = "VEC2".into(),
            "indices: accessor 2: 3 elements at offset 0 do not fit",
        ),
        (
            "POSITION count 0",
            |j| j["accessors"][0]["count"] = 0.into(),
            "count 0",
        ),
        (
            "POSITION refers to a missing accessor",
            |j| j["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 9.into(),
            "POSITION: accessor 9: does not exist (the file has 3 accessors)",
        ),
        (
            "POSITION byteStride 4",
            |j| j["bufferViews"][0]["byteStride"] = 4.into(),
            "byteStride 4",
        ),
        (
            "world transform overflows",
            |j| {
                j["nodes"] = serde_json::json!([
                    { "children": [1], "scale": [1e30, 1e30, 1e30] },
                    { "mesh": 0, "scale": [1e30, 1e30, 1e30] }
                ]);
            },
            "past the float range",
        ),
        (
            "POSITION overflows in world space",
            |j| {
                j["nodes"][0] = serde_json::json!(
                    { "mesh": 0, "scale": [1e38, 1e38, 1e38], "translation": [3e38, 0, 0] });
            },
            "in world space, beyond ±1e12 m",
        ),
        (
            "POSITION beyond 1e12 m in world space",
            |j| j["nodes"][0] = serde_json::json!({ "mesh": 0, "scale": [2e12, 1, 1] }),
            "in world space, beyond ±1e12 m",
        ),
    ];
    for (case, edit, needle) in cases {
        let mut json = honest.clone();
        edit(&mut json);
        let message = gltf_load::from_bytes(
            json.to_string().as_bytes(),
            Path::new("wrong.gltf"),
            &mut |_| unreachable!(),
        )
        .err()
        .unwrap_or_else(|| panic!("{case}: loaded"))
        .to_string();
        println!("{case}: {message}");
        assert!(
            message.starts_with("wrong.gltf: ") && message.contains(needle),
            "{message}"
        );
    }

    // A planet-sized mesh (a million kilometres) is still accepted.
    let mut json = honest.clone();
    json["nodes"][0] = serde_json::json!({ "mesh": 0, "scale": [1e9, 1e9, 1e9] });
    gltf_load::from_bytes(
        json.to_string().as_bytes(),
        Path::new("big.gltf"),
        &mut |_| unreachable!(),
    )
    .expect("coordinates of 1e9 m load");

    // A primitive with fewer than three indices makes no triangle: it is skipped (and
    // counted) rather than kept as an empty part, which would export as empty accessors.
    let mut json = honest.clone();
    json["accessors"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!(
        { "bufferView": 2, "componentType": 5123, "count": 2, "type": "SCALAR" }));
    let primitives = json["meshes"][0]["primitives"].as_array_mut().unwrap();
    primitives.insert(
        0,
        serde_json::json!({ "attributes": { "POSITION": 0 }, "indices": 3 }),
    );
    let (mesh, stats) = gltf_load::from_bytes(
        json.to_string().as_bytes(),
        Path::new("short.gltf"),
        &mut |_| unreachable!(),
    )
    .expect("a file with one usable primitive loads");
    println!(
        "two indices: {} part(s), {} primitive(s) skipped",
        mesh.parts.len(),
        stats.skipped_primitives
    );
    assert_eq!((mesh.parts.len(), stats.skipped_primitives), (1, 1));
    let glb = mesh_glb(&mesh).unwrap();
    gltf_load::from_bytes(&glb, Path::new("again.glb"), &mut |_| unreachable!())
        .expect("it exports and loads again");
}

// ---------------------------------------------------------------------------------------
// Truncated files

#[test]
fn truncated_files_are_refused_cleanly() {
    // Every prefix of a small .glb.
    let glb = mesh_glb(&uv_sphere(4, 0.5)).unwrap();
    gltf_load::from_bytes(&glb, Path::new("whole.glb"), &mut |_| unreachable!()).expect("whole");
    let mut refused = 0;
    for n in 0..glb.len() {
        let result = gltf_load::from_bytes(&glb[..n], Path::new("cut.glb"), &mut |_| {
            panic!("a .glb never reads external files here")
        });
        let message = result
            .err()
            .unwrap_or_else(|| panic!("{n} bytes loaded"))
            .to_string();
        assert!(message.starts_with("cut.glb: "), "{message}");
        refused += 1;
    }
    println!(
        "truncated .glb: {refused} of {} prefixes refused",
        glb.len()
    );

    // Every prefix of a PNG and every seventh of an EXR.
    let image = LinearImage::filled(16, 16, Vec4::new(0.2, 0.4, 0.6, 1.0));
    let png = encode_png_srgb(&image.pixels, 16, 16).unwrap();
    let exr = encode_exr(&image.pixels, 16, 16).unwrap();
    for (kind, bytes, step) in [("png", &png, 1), ("exr", &exr, 7)] {
        let (mut refused, mut tested) = (0, 0);
        for n in (0..bytes.len()).step_by(step) {
            let name = PathBuf::from(format!("cut.{kind}"));
            tested += 1;
            match LinearImage::decode(&bytes[..n], &name, Encoding::Srgb) {
                Err(e) => {
                    assert!(e.to_string().starts_with(&format!("cut.{kind}: ")), "{e}");
                    refused += 1;
                }
                // A decoder may accept a file missing only its trailer; then it must
                // have read every pixel.
                Ok(decoded) => assert_eq!((decoded.width, decoded.height), (16, 16)),
            }
        }
        println!(
            "truncated .{kind}: {refused} of {tested} prefixes refused, the rest decoded whole"
        );
        assert!(refused as f32 >= 0.9 * tested as f32);
    }

    // Every prefix of a scene, as TOML and as JSON: parsed or refused naming the file.
    let scene = plane_scene("stability_truncated_scene");
    let toml_text = std::fs::read_to_string(&scene).unwrap();
    let spec = Scene::load(&scene).unwrap().spec;
    let json_text = serde_json::to_string_pretty(&spec).unwrap();
    for (name, text) in [("scene.toml", &toml_text), ("scene.json", &json_text)] {
        let (mut refused, mut parsed) = (0, 0);
        for n in (0..=text.len()).filter(|&n| text.is_char_boundary(n)) {
            match SceneFile::parse(&text[..n], Path::new(name)) {
                Ok(_) => parsed += 1,
                Err(e) => {
                    assert!(e.to_string().starts_with(&format!("{name}: ")), "{e}");
                    refused += 1;
                }
            }
        }
        println!("truncated {name}: {refused} prefixes refused, {parsed} parsed");
        assert!(parsed >= 1, "the whole file parses");
    }
}

// ---------------------------------------------------------------------------------------
// Fuzzing regressions

use crate::fuzz_checks;

/// The inputs the fuzzer found failing for one target, from
/// `testdata/regressions/<folder>/` (testdata/regressions/README.md says what each is);
/// an absent folder has none.
fn fuzz_findings(folder: &str) -> Vec<(String, Vec<u8>)> {
    let dir = workspace_root().join("testdata/regressions").join(folder);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<std::path::PathBuf> = entries.map(|e| e.unwrap().path()).collect();
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (name, bytes)
        })
        .collect()
}

#[test]
fn fuzz_regressions_pass_the_fuzz_checks() {
    let scene_findings = fuzz_findings("scene_parser");
    let mesh_findings = fuzz_findings("mesh_loader");
    let release_only = fuzz_findings("mesh_loader_release_only");
    // The committed findings are there: a moved folder would make this test pass without
    // replaying anything.
    assert!(
        mesh_findings.len() >= 5 && !release_only.is_empty(),
        "testdata/regressions/mesh_loader* hold {} and {} files",
        mesh_findings.len(),
        release_only.len()
    );
    let dir = scratch_dir("stability_fuzz_regressions");
    fuzz_checks::write_scene_files(&dir);
    for (name, input) in &scene_findings {
        println!("scene_parser regression: {name}");
        fuzz_checks::scene(input, &dir);
    }
    for (name, input) in &mesh_findings {
        println!("mesh_loader regression: {name}");
        fuzz_checks::mesh(input);
    }
    for (name, input) in &release_only {
        if cfg!(debug_assertions) {
            println!(
                "mesh_loader regression: {name}: skipped in debug builds (testdata/regressions/README.md)"
            );
        } else {
            println!("mesh_loader regression: {name} (release only)");
            fuzz_checks::mesh(input);
        }
    }
    // The checks themselves on inputs that reach every branch: a valid scene (parse,
    // round trip, validation), a valid mesh with UVs (load, BVH, export, raster).
    let scene = plane_scene("stability_fuzz_checks_scene");
    fuzz_checks::scene(&std::fs::read(&scene).unwrap(), &dir);
    fuzz_checks::mesh(&mesh_glb(&uv_sphere(4, 0.5)).unwrap());
    println!(
        "fuzz regressions: {} scene and {} mesh inputs replayed",
        scene_findings.len(),
        mesh_findings.len() + release_only.len()
    );
}
