//! The CPU reference renderer against closed forms: a sphere painted with two uniform
//! shade images, lit by one light, must show exactly the lighting model and the
//! bracketing lerp of SPEC "Lighting" (with the clamp at both ends, per channel and in
//! luminance mode), read back from the exported .glb.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use paintbake::asset::BakedAsset;
use paintbake::camera::{Camera, Projection};
use paintbake::demo::{axis_views, uv_sphere};
use paintbake::export::mesh_glb;
use paintbake::imaging::srgb_to_linear;
use paintbake::render::{RenderSettings, render_asset};
use paintbake::scene::{
    AmbientSpec, AtlasSection, BlendMode, CameraSpec, LightSpec, LightType, PaintingSpec,
    SceneFile, ShadeSpec, ShadingSection, UvSource,
};
use paintbake::shading::{Light, Lighting};
use paintbake::visibility::SceneBvh;

use paintbake_tests::paths::scratch_dir;
use paintbake_tests::scenes::bake_default;
use paintbake_tests::validator::validate_gltf;

const DARK: [u8; 3] = [30, 60, 120];
const LIT: [u8; 3] = [240, 200, 90];
const RADIUS: f32 = 0.5;
const SHININESS: f32 = 16.0;

/// Writes and bakes the two-shade sphere with `lights`; returns the .glb.
fn bake_sphere(name: &str, blend: BlendMode, lights: Vec<LightSpec>, ambient: [f32; 3]) -> PathBuf {
    bake_shiny_sphere(name, blend, lights, ambient, None)
}

/// As [`bake_sphere`], with every painting carrying a uniform shininess image of 8-bit
/// value `shininess` when given.
fn bake_shiny_sphere(
    name: &str,
    blend: BlendMode,
    lights: Vec<LightSpec>,
    ambient: [f32; 3],
    shininess: Option<u8>,
) -> PathBuf {
    let dir = scratch_dir(name);
    let mesh = uv_sphere(48, RADIUS);
    std::fs::write(dir.join("mesh.glb"), mesh_glb(&mesh).unwrap()).unwrap();
    for (file, colour) in [("dark.png", DARK), ("lit.png", LIT)] {
        image::RgbImage::from_pixel(128, 128, image::Rgb(colour))
            .save(dir.join(file))
            .unwrap();
    }
    if let Some(value) = shininess {
        let shiny = image::GrayImage::from_pixel(128, 128, image::Luma([value]));
        shiny.save(dir.join("shiny.png")).unwrap();
    }
    let paintings = axis_views(2.5)
        .into_iter()
        .map(|v| PaintingSpec {
            shininess: shininess.map(|_| "shiny.png".to_string()),
            ..PaintingSpec::base(
                v.name,
                CameraSpec::perspective(v.eye.to_array(), v.at.to_array(), v.up.to_array(), 30.0),
                vec![
                    ShadeSpec::new(0.0, "dark.png"),
                    ShadeSpec::new(1.0, "lit.png"),
                ],
            )
        })
        .collect();
    let scene = SceneFile {
        mesh: "mesh.glb".into(),
        atlas: AtlasSection {
            uv: UvSource::Existing,
            resolution: 128,
            padding: 2,
            materials: None,
        },
        shading: ShadingSection {
            blend,
            max_angle_deg: 85.0,
            shininess: SHININESS,
            ..Default::default()
        },
        paintings,
        lights,
        ambient: Some(AmbientSpec { color: ambient }),
    };
    std::fs::write(dir.join("scene.toml"), scene.to_toml()).unwrap();
    let out = dir.join("sphere.glb");
    bake_default(&dir.join("scene.toml"), &out).expect("the sphere bakes");
    out
}

fn linear(c: [u8; 3]) -> Vec3 {
    Vec3::from(c.map(|v| srgb_to_linear(v as f32 / 255.0)))
}

/// The closed form at the analytic sphere point a pixel centre sees, or None off the
/// sphere or near its silhouette (where facets and the halo legitimately differ).
fn expected(
    camera: &Camera,
    uv: Vec2,
    lighting: &Lighting,
    blend: BlendMode,
    exponent: f32,
) -> Option<Vec3> {
    let (o, d) = camera.ray(uv);
    let b = o.dot(d);
    let disc = b * b - (o.length_squared() - RADIUS * RADIUS);
    if disc <= 0.0 {
        return None;
    }
    let p = o + d * (-b - disc.sqrt());
    let n = p.normalize();
    if n.dot(-d) < 0.3 {
        return None;
    }
    let v = (camera.eye - p).normalize();
    let mut s = lighting.ambient;
    for light in &lighting.lights {
        let (l, att) = light.incidence(p);
        let r = 2.0 * n.dot(l) * n - l;
        let spec = if n.dot(l) > 0.0 {
            r.dot(v).max(0.0).powf(exponent)
        } else {
            0.0
        };
        s += att * (light.diffuse * n.dot(l).max(0.0) + light.specular * spec);
    }
    let (dark, lit) = (linear(DARK), linear(LIT));
    Some(match blend {
        BlendMode::PerChannel => {
            dark.lerp(lit, 0.0) + (lit - dark) * s.clamp(Vec3::ZERO, Vec3::ONE)
        }
        BlendMode::Luminance => dark.lerp(lit, ((s.x + s.y + s.z) / 3.0).clamp(0.0, 1.0)),
    })
}

/// The camera every comparison renders from: +Z, two radii away, looking at the sphere.
fn front_camera() -> Camera {
    Camera::new(
        Vec3::new(0.0, 0.0, 2.0),
        Vec3::ZERO,
        Vec3::Y,
        Projection::Perspective { fov_y: 0.6 },
        1.0,
    )
    .unwrap()
}

/// Renders the asset from +Z and returns (mean, 99th percentile) absolute error over the
/// pixels where the closed form applies, and how many there were.
fn compare(glb: &Path, blend: BlendMode) -> (f32, f32, usize) {
    compare_with_exponent(glb, blend, SHININESS)
}

fn compare_with_exponent(glb: &Path, blend: BlendMode, exponent: f32) -> (f32, f32, usize) {
    let asset = BakedAsset::load(glb).expect("the .glb reads back");
    let bvh = SceneBvh::build(&asset.geometry, Default::default());
    let camera = front_camera();
    let (w, h) = (96, 96);
    let settings = RenderSettings {
        width: w,
        height: h,
        camera,
        lighting: asset.lighting.clone(),
        spp: 1,
        background: Vec3::ZERO,
    };
    let frame = render_asset(&asset, &bvh, &settings);
    let mut errors = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let uv = Vec2::new((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
            if let Some(want) = expected(&camera, uv, &asset.lighting, blend, exponent) {
                let got = frame.colour.get(x, y).truncate();
                errors.push((got - want).abs().max_element());
            }
        }
    }
    errors.sort_by(f32::total_cmp);
    let mean = errors.iter().sum::<f32>() / errors.len() as f32;
    (mean, errors[errors.len() * 99 / 100], errors.len())
}

fn light(
    kind: LightType,
    position: Option<[f32; 3]>,
    direction: Option<[f32; 3]>,
    color: [f32; 3],
) -> LightSpec {
    LightSpec {
        kind,
        position,
        direction,
        color,
        intensity: 1.0,
        specular: Some([0.5, 0.5, 0.5]),
        attenuation: [1.0, 0.0, 0.0],
        cone_deg: None,
    }
}

#[test]
fn one_directional_light_matches_the_closed_form() {
    let glb = bake_sphere(
        "render_directional",
        BlendMode::PerChannel,
        vec![light(
            LightType::Directional,
            None,
            Some([-1.0, -0.6, -1.0]),
            [1.0, 0.9, 0.8],
        )],
        [0.05, 0.05, 0.05],
    );
    validate_gltf(&glb).assert_clean();
    let asset = BakedAsset::load(&glb).unwrap();
    let written = Light::from_spec(&light(
        LightType::Directional,
        None,
        Some([-1.0, -0.6, -1.0]),
        [1.0, 0.9, 0.8],
    ));
    assert_eq!(
        asset.lighting.lights.len(),
        1,
        "the light reads back from KHR_lights_punctual"
    );
    let read = asset.lighting.lights[0];
    assert!((read.direction - written.direction).length() < 1e-5);
    assert!((read.diffuse - written.diffuse).length() < 1e-6);
    assert_eq!(asset.lighting.ambient, Vec3::splat(0.05));
    let (mean, p99, n) = compare(&glb, BlendMode::PerChannel);
    println!("directional: mean {mean:.5}, p99 {p99:.5} over {n} pixels");
    assert!(n > 3000);
    assert!(mean < 0.004 && p99 < 0.02, "mean {mean}, p99 {p99}");
}

#[test]
fn shade_values_clamp_below_the_lowest_and_above_the_highest_level() {
    // Ambient 1.5: s > 1 everywhere, so the lit painting shows unchanged.
    let bright = bake_sphere(
        "render_clamp_high",
        BlendMode::PerChannel,
        Vec::new(),
        [1.5, 1.5, 1.5],
    );
    let (mean, p99, _) = compare(&bright, BlendMode::PerChannel);
    assert!(
        mean < 0.003 && p99 < 0.01,
        "above the top level: mean {mean}, p99 {p99}"
    );
    // No light at all: s = 0, the dark painting.
    let dark = bake_sphere(
        "render_clamp_low",
        BlendMode::PerChannel,
        Vec::new(),
        [0.0, 0.0, 0.0],
    );
    let (mean, p99, _) = compare(&dark, BlendMode::PerChannel);
    assert!(
        mean < 0.003 && p99 < 0.01,
        "below the bottom level: mean {mean}, p99 {p99}"
    );
}

#[test]
fn luminance_mode_uses_one_weight_for_all_channels() {
    // A strongly coloured light separates the two modes.
    let lights = vec![light(
        LightType::Directional,
        None,
        Some([0.0, 0.0, -1.0]),
        [1.0, 0.1, 0.1],
    )];
    let glb = bake_sphere(
        "render_luminance",
        BlendMode::Luminance,
        lights,
        [0.0, 0.0, 0.0],
    );
    let (mean, p99, _) = compare(&glb, BlendMode::Luminance);
    assert!(
        mean < 0.004 && p99 < 0.02,
        "luminance: mean {mean}, p99 {p99}"
    );
    // The per-channel closed form is far from this render: the modes really differ.
    let asset = BakedAsset::load(&glb).unwrap();
    let camera = front_camera();
    let centre = Vec2::splat(0.5);
    let per_channel = expected(
        &camera,
        centre,
        &asset.lighting,
        BlendMode::PerChannel,
        SHININESS,
    )
    .unwrap();
    let luminance = expected(
        &camera,
        centre,
        &asset.lighting,
        BlendMode::Luminance,
        SHININESS,
    )
    .unwrap();
    assert!((per_channel - luminance).abs().max_element() > 0.1);
}

#[test]
fn point_attenuation_and_spot_cones_behave_as_specified() {
    let mut point = light(
        LightType::Point,
        Some([0.0, 0.0, 1.5]),
        None,
        [2.0, 2.0, 2.0],
    );
    point.attenuation = [0.5, 0.5, 0.5];
    let mut spot = light(
        LightType::Spot,
        Some([1.5, 0.0, 1.5]),
        Some([-1.0, 0.0, -1.0]),
        [1.0, 1.0, 1.0],
    );
    spot.cone_deg = Some([8.0, 14.0]);
    let glb = bake_sphere(
        "render_point_spot",
        BlendMode::PerChannel,
        vec![point, spot],
        [0.02, 0.02, 0.02],
    );
    validate_gltf(&glb).assert_clean();
    let (mean, p99, n) = compare(&glb, BlendMode::PerChannel);
    println!("point + spot: mean {mean:.5}, p99 {p99:.5} over {n} pixels");
    assert!(mean < 0.004 && p99 < 0.03, "mean {mean}, p99 {p99}");
    // The spot lights only its cone: a point well outside it gets nothing from it.
    let asset = BakedAsset::load(&glb).unwrap();
    let spot = asset.lighting.lights[1];
    // 20.7 degrees off its axis, beyond the 14-degree outer cone.
    let (_, att) = spot.incidence(Vec3::new(0.0, 0.8, 0.0));
    assert_eq!(att, 0.0);
    // On its axis, inside the inner cone: only the (unit) distance attenuation.
    let (_, att) = spot.incidence(Vec3::ZERO);
    assert!((att - 1.0).abs() < 1e-6);
}

#[test]
fn a_painted_shininess_image_sets_the_specular_exponent() {
    // A light from behind the camera puts a highlight in the middle of the sphere.
    let lights = vec![light(
        LightType::Directional,
        None,
        Some([0.0, 0.0, -1.0]),
        [0.3, 0.3, 0.3],
    )];
    let glb = bake_shiny_sphere(
        "render_shininess",
        BlendMode::PerChannel,
        lights,
        [0.0, 0.0, 0.0],
        Some(64),
    );
    validate_gltf(&glb).assert_clean();
    let asset = BakedAsset::load(&glb).unwrap();
    let atlas = asset
        .first()
        .shininess
        .as_ref()
        .expect("the shininess atlas is exported");
    // Every texel holds the painted value (64/255), gutters included.
    assert!(
        atlas.levels[0]
            .pixels
            .iter()
            .all(|p| (p.x * 255.0 - 64.0).abs() < 0.51)
    );
    let (mean, p99, _) = compare_with_exponent(&glb, BlendMode::PerChannel, 64.0);
    println!("shininess 64: mean {mean:.5}, p99 {p99:.5}");
    assert!(mean < 0.004 && p99 < 0.02, "mean {mean}, p99 {p99}");
    // The default exponent would give a visibly different highlight.
    let (mean_default, _, _) = compare_with_exponent(&glb, BlendMode::PerChannel, SHININESS);
    assert!(
        mean_default > 4.0 * mean,
        "exponent made no difference: {mean_default} vs {mean}"
    );
}
