//! Bump mapping end to end (paper 4.1.1): a painted height ramp is baked into a
//! tangent-space normal map with MikkTSpace tangents, exported, read back and rendered;
//! the rendered shade value must change exactly where the ramp is and by what the tilted
//! normal predicts, and nowhere else. The exported tangents must pass the glTF-Validator.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use paintbake::asset::BakedAsset;
use paintbake::camera::{Camera, Projection};
use paintbake::export::mesh_glb;
use paintbake::mesh::Mesh;
use paintbake::render::{RenderSettings, render_asset};
use paintbake::scene::{
    AtlasSection, CameraSpec, LightSpec, LightType, PaintingSpec, SceneFile, ShadeSpec,
    ShadingSection, UvSource,
};
use paintbake::visibility::SceneBvh;

use paintbake_tests::paths::scratch_dir;
use paintbake_tests::scenes::bake_default;
use paintbake_tests::validator::validate_gltf;

/// Pixels of the painting images (square, covering the unit quad exactly).
const PAINTING: u32 = 256;
/// Scene units of height for a bump value of 1.
const DEPTH: f32 = 0.25;
/// The ramps rise over [RAMP_START, RAMP_END] in x and, separately, in y.
const RAMP_START: f32 = 0.375;
const RAMP_END: f32 = 0.625;
/// Where the ramps are measured: this far inside their ends, so that the finite
/// differences and bilinear filtering at the ramps' kinks stay out of the measurement.
const MARGIN: f32 = 0.03;

/// The unit quad in the XY plane facing +Z, as a 4×4 grid, with UVs filling 90% of the
/// atlas (glTF's v runs down, so v grows as y falls).
fn quad() -> Mesh {
    let cells = 4;
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    for j in 0..=cells {
        for i in 0..=cells {
            let (x, y) = (i as f32 / cells as f32, j as f32 / cells as f32);
            positions.push(Vec3::new(x, y, 0.0));
            uvs.push(Vec2::new(0.05 + 0.9 * x, 0.05 + 0.9 * (1.0 - y)));
        }
    }
    let mut indices = Vec::new();
    let row = cells + 1;
    for j in 0..cells {
        for i in 0..cells {
            let a = j * row + i;
            indices.extend([a, a + 1, a + row + 1, a, a + row + 1, a + row]);
        }
    }
    Mesh::single("quad", positions, indices, Some(uvs))
}

fn ramp(t: f32) -> f32 {
    ((t - RAMP_START) / (RAMP_END - RAMP_START)).clamp(0.0, 1.0)
}

/// The painted height at world (x, y): a ramp in x plus a ramp in y, each rising by 1.
fn height(x: f32, y: f32) -> f32 {
    0.5 * (ramp(x) + ramp(y))
}

/// The normal the bump predicts at (x, y): n' = normalize(-∂h/∂x, -∂h/∂y, 1) on the
/// ramps' straight parts, with h in scene units.
fn predicted_normal(x: f32, y: f32) -> Vec3 {
    let slope = 0.5 * DEPTH / (RAMP_END - RAMP_START);
    let inside = |t: f32| t > RAMP_START && t < RAMP_END;
    let sx = if inside(x) { slope } else { 0.0 };
    let sy = if inside(y) { slope } else { 0.0 };
    Vec3::new(-sx, -sy, 1.0).normalize()
}

/// Which part of the quad (x, y) is in, or None near a ramp's kink.
fn region(x: f32, y: f32) -> Option<&'static str> {
    let class = |t: f32| {
        if !(RAMP_START - MARGIN..=RAMP_END + MARGIN).contains(&t) {
            Some(false)
        } else if (RAMP_START + MARGIN..RAMP_END - MARGIN).contains(&t) {
            Some(true)
        } else {
            None
        }
    };
    // Keep away from the quad's border too, where the painting's frustum ends.
    if !(0.05..0.95).contains(&x) || !(0.05..0.95).contains(&y) {
        return None;
    }
    Some(match (class(x)?, class(y)?) {
        (false, false) => "flat",
        (true, false) => "x ramp",
        (false, true) => "y ramp",
        (true, true) => "both ramps",
    })
}

fn front_camera() -> CameraSpec {
    CameraSpec {
        eye: [0.5, 0.5, 2.0],
        at: [0.5, 0.5, 0.0],
        up: [0.0, 1.0, 0.0],
        fov_y_deg: None,
        ortho_height: Some(1.0),
    }
}

/// The light: directional, arriving from +X +Y +Z, diffuse only.
fn light_direction() -> Vec3 {
    -Vec3::new(1.0, 1.0, 1.5).normalize()
}

/// Writes and bakes the quad with uniform dark and lit paintings and, when `with_bump`,
/// the ramp as a float EXR bump image. Returns the .glb.
fn bake_quad(name: &str, with_bump: bool) -> PathBuf {
    let dir = scratch_dir(name);
    std::fs::write(dir.join("mesh.glb"), mesh_glb(&quad()).unwrap()).unwrap();
    for (file, colour) in [("dark.png", [40u8, 40, 60]), ("lit.png", [230, 220, 200])] {
        image::RgbImage::from_pixel(PAINTING, PAINTING, image::Rgb(colour))
            .save(dir.join(file))
            .unwrap();
    }
    // Float heights: an 8-bit ramp would step every quarter pixel and make the slope
    // noisy, which is a property of the input, not of the bake.
    let bump = image::Rgb32FImage::from_fn(PAINTING, PAINTING, |px, py| {
        let x = (px as f32 + 0.5) / PAINTING as f32;
        let y = 1.0 - (py as f32 + 0.5) / PAINTING as f32;
        let h = height(x, y);
        image::Rgb([h, h, h])
    });
    bump.save(dir.join("bump.exr")).unwrap();
    let scene = SceneFile {
        mesh: "mesh.glb".into(),
        atlas: AtlasSection {
            uv: UvSource::Existing,
            resolution: 256,
            padding: 2,
            materials: None,
        },
        shading: ShadingSection {
            bump_depth: DEPTH,
            ..Default::default()
        },
        paintings: vec![PaintingSpec {
            bump: with_bump.then(|| "bump.exr".to_string()),
            ..PaintingSpec::base(
                "front",
                front_camera(),
                vec![
                    ShadeSpec::new(0.0, "dark.png"),
                    ShadeSpec::new(1.0, "lit.png"),
                ],
            )
        }],
        lights: vec![LightSpec {
            kind: LightType::Directional,
            position: None,
            direction: Some(light_direction().to_array()),
            color: [1.0, 1.0, 1.0],
            intensity: 1.0,
            specular: Some([0.0, 0.0, 0.0]),
            attenuation: [1.0, 0.0, 0.0],
            cone_deg: None,
        }],
        ambient: None,
    };
    std::fs::write(dir.join("scene.toml"), scene.to_toml()).unwrap();
    let out = dir.join("quad.glb");
    bake_default(&dir.join("scene.toml"), &out).expect("the quad bakes");
    out
}

/// Renders the shade value s (grey) of the asset from the painting's camera.
fn render_shade(glb: &Path, size: u32) -> (BakedAsset, paintbake::imaging::LinearImage) {
    let asset = BakedAsset::load(glb).expect("the .glb reads back");
    let bvh = SceneBvh::build(&asset.geometry, Default::default());
    let spec = front_camera();
    let camera = Camera::new(
        spec.eye.into(),
        spec.at.into(),
        spec.up.into(),
        Projection::Orthographic { height: 1.0 },
        1.0,
    )
    .unwrap();
    let settings = RenderSettings {
        width: size,
        height: size,
        camera,
        lighting: asset.lighting.clone(),
        spp: 1,
        background: Vec3::ZERO,
    };
    let frame = render_asset(&asset, &bvh, &settings);
    (asset, frame.shade)
}

#[test]
fn a_painted_bump_ramp_tilts_the_shading_normal_where_and_as_predicted() {
    let glb = bake_quad("bump_ramp", true);
    validate_gltf(&glb).assert_clean();

    // The file carries what a viewer needs: a normal texture and unit tangents.
    let gltf = gltf::Gltf::open(&glb).unwrap();
    let material = gltf.materials().next().unwrap();
    assert!(
        material.normal_texture().is_some(),
        "normalTexture is written"
    );
    let primitive = gltf.meshes().next().unwrap().primitives().next().unwrap();
    assert!(
        primitive.get(&gltf::Semantic::Tangents).is_some(),
        "TANGENT is written"
    );

    let size = 128;
    let (asset, shade) = render_shade(&glb, size);
    assert!(asset.first().normal_map.is_some());
    let l = -light_direction();
    let mut errors: std::collections::BTreeMap<&str, Vec<f32>> = Default::default();
    for py in 0..size {
        for px in 0..size {
            let x = (px as f32 + 0.5) / size as f32;
            let y = 1.0 - (py as f32 + 0.5) / size as f32;
            let Some(region) = region(x, y) else { continue };
            let want = predicted_normal(x, y).dot(l).max(0.0);
            let got = shade.get(px, py).x;
            errors.entry(region).or_default().push((got - want).abs());
        }
    }
    assert_eq!(
        errors.len(),
        4,
        "every region is measured: {:?}",
        errors.keys()
    );
    for (region, errs) in &errors {
        let mean = errs.iter().sum::<f32>() / errs.len() as f32;
        let max = errs.iter().copied().fold(0.0, f32::max);
        let want = {
            let (x, y) = match *region {
                "flat" => (0.2, 0.2),
                "x ramp" => (0.5, 0.2),
                "y ramp" => (0.2, 0.5),
                _ => (0.5, 0.5),
            };
            predicted_normal(x, y).dot(l)
        };
        println!(
            "{region:>10}: predicted s {want:.4}, mean |error| {mean:.5}, max {max:.5} over {} pixels",
            errs.len()
        );
        // 8-bit normals quantise each component by up to 1/510, which moves s by up to
        // about 0.004; a wrong slope, sign or frame moves it by 0.1 or more.
        assert!(mean < 0.004, "{region}: mean error {mean}");
        assert!(max < 0.008, "{region}: max error {max}");
    }
}

#[test]
fn without_a_bump_image_nothing_tilts_and_no_tangents_are_written() {
    let glb = bake_quad("bump_none", false);
    let gltf = gltf::Gltf::open(&glb).unwrap();
    assert!(gltf.materials().next().unwrap().normal_texture().is_none());
    let primitive = gltf.meshes().next().unwrap().primitives().next().unwrap();
    assert!(primitive.get(&gltf::Semantic::Tangents).is_none());

    let size = 64;
    let (_, shade) = render_shade(&glb, size);
    let flat = Vec3::Z.dot(-light_direction());
    let mut worst = 0f32;
    for py in 4..size - 4 {
        for px in 4..size - 4 {
            worst = worst.max((shade.get(px, py).x - flat).abs());
        }
    }
    println!("no bump: max |s - flat| {worst:.6}");
    assert!(
        worst < 1e-4,
        "flat shading everywhere without bump: {worst}"
    );
}

#[test]
fn bad_bump_input_names_the_field_and_writes_nothing() {
    let glb = bake_quad("bump_bad", true);
    let dir = glb.parent().unwrap().to_path_buf();
    let scene_text = std::fs::read_to_string(dir.join("scene.toml")).unwrap();
    let try_bake = |case: &str, text: &str| -> String {
        let scene = dir.join(format!("{case}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = dir.join(format!("{case}.glb"));
        let Err(error) = bake_default(&scene, &out) else {
            panic!("{case}: the scene must be refused");
        };
        let error = error.to_string();
        assert!(!out.exists(), "{case}: nothing is written");
        error
    };

    let zero_depth = scene_text.replace("bump_depth = 0.25", "bump_depth = 0.0");
    assert_ne!(zero_depth, scene_text, "the scene spells bump_depth out");
    let error = try_bake("zero_depth", &zero_depth);
    assert!(error.contains("shading.bump_depth"), "{error}");

    // A bump image of another aspect than the shade images cannot be registered to them.
    image::Rgb32FImage::new(PAINTING, PAINTING / 2)
        .save(dir.join("wide_bump.exr"))
        .unwrap();
    let error = try_bake(
        "wide_bump",
        &scene_text.replace("bump.exr", "wide_bump.exr"),
    );
    assert!(
        error.contains("bump") && error.contains("aspect"),
        "{error}"
    );
}
