//! View-dependent paintings (paper 4.1.2, eq. 3-4; SPEC "View-dependent paintings"),
//! baked, exported, read back and rendered: from the painting's own eye it replaces the
//! base coat where its mask is 1, beyond the cutoff angle it contributes nothing, and in
//! between its weight follows equation 4.

use std::path::PathBuf;

use glam::{Vec2, Vec3};
use paintbake::asset::BakedAsset;
use paintbake::camera::{Camera, Projection};
use paintbake::demo::{axis_views, uv_sphere};
use paintbake::export::mesh_glb;
use paintbake::imaging::{LinearImage, srgb_to_linear};
use paintbake::render::{RenderSettings, render_asset};
use paintbake::scene::{
    AmbientSpec, AtlasSection, CameraSpec, LightSpec, LightType, PaintingKind, PaintingSpec,
    SceneFile, ShadeSpec, ShadingSection, UvSource,
};
use paintbake::shading::view_weight;
use paintbake::visibility::SceneBvh;

use paintbake_tests::paths::scratch_dir;
use paintbake_tests::scenes::bake_default;
use paintbake_tests::validator::validate_gltf;

const DARK: [u8; 3] = [30, 60, 120];
const LIT: [u8; 3] = [240, 200, 90];
/// The view painting's colour: far from both base colours in green.
const VIEW: [u8; 3] = [20, 230, 40];
const RADIUS: f32 = 0.5;
const CUTOFF: f32 = 0.9;
const FALLOFF: f32 = 4.0;
/// The view painting's eye: on +X, looking at the centre.
const VIEW_EYE: Vec3 = Vec3::new(2.5, 0.0, 0.0);

fn linear(c: [u8; 3]) -> Vec3 {
    Vec3::from(c.map(|v| srgb_to_linear(v as f32 / 255.0)))
}

/// Bakes the two-shade sphere, with the uniform view painting from +X when `with_view`.
fn bake(name: &str, with_view: bool) -> PathBuf {
    let dir = scratch_dir(name);
    std::fs::write(
        dir.join("mesh.glb"),
        mesh_glb(&uv_sphere(48, RADIUS)).unwrap(),
    )
    .unwrap();
    for (file, colour) in [("dark.png", DARK), ("lit.png", LIT), ("view.png", VIEW)] {
        image::RgbImage::from_pixel(128, 128, image::Rgb(colour))
            .save(dir.join(file))
            .unwrap();
    }
    // A user mask of 1: the view painting's weight is then visibility × w_v exactly.
    image::GrayImage::from_pixel(128, 128, image::Luma([255]))
        .save(dir.join("white.png"))
        .unwrap();
    let base = |name: &str, eye: Vec3, up: Vec3| {
        PaintingSpec::base(
            name,
            CameraSpec::perspective(eye.to_array(), [0.0; 3], up.to_array(), 30.0),
            vec![
                ShadeSpec::new(0.0, "dark.png"),
                ShadeSpec::new(1.0, "lit.png"),
            ],
        )
    };
    let mut paintings: Vec<PaintingSpec> = axis_views(2.5)
        .into_iter()
        .map(|v| base(v.name, v.eye, v.up))
        .collect();
    if with_view {
        paintings.push(PaintingSpec {
            kind: PaintingKind::View,
            shades: vec![ShadeSpec::new(1.0, "view.png")],
            mask: Some("white.png".into()),
            cutoff: Some(CUTOFF),
            falloff: Some(FALLOFF),
            ..base("side", VIEW_EYE, Vec3::Y)
        });
    }
    let scene = SceneFile {
        mesh: "mesh.glb".into(),
        atlas: AtlasSection {
            uv: UvSource::Existing,
            resolution: 128,
            padding: 2,
            materials: None,
        },
        shading: ShadingSection::default(),
        paintings,
        lights: vec![LightSpec {
            kind: LightType::Directional,
            position: None,
            direction: Some([-0.6, -0.3, -0.75]),
            color: [0.8, 0.8, 0.8],
            intensity: 1.0,
            specular: Some([0.0; 3]),
            attenuation: [1.0, 0.0, 0.0],
            cone_deg: None,
        }],
        ambient: Some(AmbientSpec {
            color: [0.1, 0.1, 0.1],
        }),
    };
    std::fs::write(dir.join("scene.toml"), scene.to_toml()).unwrap();
    let out = dir.join("sphere.glb");
    bake_default(&dir.join("scene.toml"), &out).expect("the sphere bakes");
    validate_gltf(&out).assert_clean();
    out
}

/// An eye on the circle through VIEW_EYE around the Y axis, `degrees` away from it.
fn eye_at(degrees: f32) -> Vec3 {
    let r = degrees.to_radians();
    Vec3::new(r.cos(), 0.0, r.sin()) * VIEW_EYE.length()
}

fn camera(eye: Vec3) -> Camera {
    Camera::new(
        eye,
        Vec3::ZERO,
        Vec3::Y,
        Projection::Perspective { fov_y: 0.6 },
        1.0,
    )
    .unwrap()
}

const SIZE: u32 = 64;

fn render(asset: &BakedAsset, eye: Vec3) -> LinearImage {
    let bvh = SceneBvh::build(&asset.geometry, Default::default());
    let settings = RenderSettings {
        width: SIZE,
        height: SIZE,
        camera: camera(eye),
        lighting: asset.lighting.clone(),
        spp: 1,
        background: Vec3::ZERO,
    };
    render_asset(asset, &bvh, &settings).colour
}

/// Pixels whose sphere point the view painting sees well (within 35° of +X, so its mask
/// is exactly 1 there) and the rendering eye sees head-on enough to avoid silhouettes.
fn well_seen_pixels(eye: Vec3) -> Vec<(u32, u32)> {
    let camera = camera(eye);
    let mut pixels = Vec::new();
    for y in 0..SIZE {
        for x in 0..SIZE {
            let uv = Vec2::new(
                (x as f32 + 0.5) / SIZE as f32,
                (y as f32 + 0.5) / SIZE as f32,
            );
            let (o, d) = camera.ray(uv);
            let b = o.dot(d);
            let disc = b * b - (o.length_squared() - RADIUS * RADIUS);
            if disc <= 0.0 {
                continue;
            }
            let n = (o + d * (-b - disc.sqrt())).normalize();
            if n.x > 35f32.to_radians().cos() && n.dot(-d) > 0.5 {
                pixels.push((x, y));
            }
        }
    }
    pixels
}

#[test]
fn a_view_painting_replaces_fades_and_vanishes_as_equation_4_says() {
    let with_view = BakedAsset::load(&bake("view_painting", true)).unwrap();
    let base_only = BakedAsset::load(&bake("view_painting_base", false)).unwrap();
    assert_eq!(
        with_view.first().views.len(),
        1,
        "viewPaintings is read back"
    );
    assert_eq!(
        base_only.first().views.len(),
        0,
        "no viewPaintings without view paintings"
    );
    let view_colour = linear(VIEW);

    // From its own eye: the view colour where the mask is 1.
    let own = render(&with_view, VIEW_EYE);
    let pixels = well_seen_pixels(VIEW_EYE);
    assert!(pixels.len() > 300, "{} pixels measured", pixels.len());
    let mean = pixels
        .iter()
        .map(|&(x, y)| (own.get(x, y).truncate() - view_colour).abs().max_element())
        .sum::<f32>()
        / pixels.len() as f32;
    println!(
        "own eye: mean |render - view colour| {mean:.5} over {} pixels",
        pixels.len()
    );
    assert!(
        mean < 2.0 / 255.0,
        "own-eye render differs from the view painting: {mean}"
    );

    // In between: the weight recovered from the render follows eq. 4; beyond the cutoff
    // (acos 0.9 ≈ 25.8°) the render equals the base-only render.
    for degrees in [5.0f32, 10.0, 15.0, 20.0, 24.0, 30.0, 60.0] {
        let eye = eye_at(degrees);
        let want = view_weight(VIEW_EYE, Vec3::ZERO, CUTOFF, FALLOFF, eye);
        let (mixed, base) = (render(&with_view, eye), render(&base_only, eye));
        let pixels = well_seen_pixels(eye);
        let mut worst = 0f32;
        let mut recovered = Vec::new();
        for &(x, y) in &pixels {
            let (c, b) = (mixed.get(x, y).truncate(), base.get(x, y).truncate());
            // colour = w · view + (1 - w) · base, per channel; green separates them most.
            let w = (c.y - b.y) / (view_colour.y - b.y);
            recovered.push(w);
            worst = worst.max((w - want).abs());
        }
        let mean = recovered.iter().sum::<f32>() / recovered.len() as f32;
        println!(
            "{degrees:>4}°: eq. 4 weight {want:.4}, recovered mean {mean:.4}, worst |error| {worst:.4} over {} pixels",
            pixels.len()
        );
        assert!(pixels.len() > 100);
        assert!(worst < 0.01, "{degrees}°: weight off by {worst}");
        if want == 0.0 {
            let diff = pixels
                .iter()
                .map(|&(x, y)| (mixed.get(x, y) - base.get(x, y)).abs().max_element())
                .fold(0.0, f32::max);
            assert_eq!(
                diff, 0.0,
                "{degrees}°: beyond the cutoff the render is the base"
            );
        }
    }
}

#[test]
fn hand_painted_levels_that_skip_levels_are_warned_about() {
    use paintbake::scene::MipSpec;
    let glb = bake("mip_warnings", false);
    let dir = glb.parent().unwrap();
    // Levels 1 and 3 of the lit image of painting "px" painted, level 2 not; and a level
    // 3 image of the wrong size.
    for (file, size) in [
        ("lit_l1.png", 64),
        ("lit_l3.png", 16),
        ("lit_l3_big.png", 20),
    ] {
        image::RgbImage::from_pixel(size, size, image::Rgb([255, 0, 0]))
            .save(dir.join(file))
            .unwrap();
    }
    let mut scene = paintbake::scene::Scene::load(&dir.join("scene.toml"))
        .unwrap()
        .spec;
    scene.paintings[0].mips = vec![
        MipSpec {
            level: 1,
            value: 1.0,
            image: "lit_l1.png".into(),
        },
        MipSpec {
            level: 3,
            value: 1.0,
            image: "lit_l3.png".into(),
        },
    ];
    scene.paintings[1].mips = vec![MipSpec {
        level: 3,
        value: 1.0,
        image: "lit_l3_big.png".into(),
    }];
    std::fs::write(dir.join("mips.toml"), scene.to_toml()).unwrap();
    let outcome =
        bake_default(&dir.join("mips.toml"), &dir.join("mips.glb")).expect("the scene bakes");
    let warnings = outcome.report.warnings.join("\n");
    println!("{warnings}");
    assert!(
        warnings.contains("painting 'px'") && warnings.contains("skips level 2"),
        "{warnings}"
    );
    assert!(
        warnings.contains("painting 'nx'") && warnings.contains("20x20, not 16x16"),
        "{warnings}"
    );
    // The custom chain reaches the file: level 1 of the lit atlas is red where px paints.
    let asset = BakedAsset::load(&dir.join("mips.glb")).unwrap();
    let lit = asset.first().levels.last().unwrap();
    assert_eq!(lit.atlas.levels[1].width, 64);
    let reddest = lit.atlas.levels[1]
        .pixels
        .iter()
        .map(|p| p.x - p.y.max(p.z))
        .fold(f32::MIN, f32::max);
    assert!(
        reddest > 0.9,
        "the hand-painted red level shows in atlas level 1: {reddest}"
    );
}
