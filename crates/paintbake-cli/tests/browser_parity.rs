//! The runtime shader in a real browser against the CPU reference renderer: a baked asset
//! rendered by `paintbake render` and by headless Chromium (WebGL2 on SwiftShader) through
//! three.js and shaders/paintbake-three.js (tools/viewer/parity.mjs), compared over the
//! object's pixels. The assets are the small demo and the Blender fixtures of testdata/
//! (a skinned, morphed, animated character of three materials on two meshes, the same with
//! mirrored UVs so that the bake adds TEXCOORD_2, and a skinned fox under a scale-100
//! armature beside an instanced stand, with bump), each painted with the demo's procedural
//! colours.
//!
//! Needs node, Debian's chromium and `npm ci --prefix tools/viewer`, which ./scripts/test.sh
//! installs. Without them this test fails (it never skips), naming that script.

use std::path::{Path, PathBuf};
use std::process::Command;

use paintbake::demo::{DemoOptions, surface_colour, write_demo};
use paintbake::document::Document;
use paintbake::export::encode_png_srgb;
use paintbake::mesh::gltf_load;
use paintbake::pipeline::{Quiet, views_of};
use paintbake::render::render_view;
use paintbake::scene::Scene;
use paintbake::visibility::SceneBvh;
use paintbake::workflow::views::ViewOptions;
use paintbake::workflow::{InitOptions, init};
use paintbake_tests::browser;
use paintbake_tests::glb::Glb;
use paintbake_tests::images::{changed_pixels, load_rgb};
use paintbake_tests::paths::{scratch_dir, test_output_root, workspace_root};
use paintbake_tests::process::{self, text};
use paintbake_tests::scenes::bake_default;
use serde_json::Value;

const WIDTH: u32 = 256;
const HEIGHT: u32 = 256;
const EYE: &str = "0,0.55,3.2";
/// 10° around the vertical axis from the demo's side pattern view (eye 3.2 along +X).
const SIDE_EYE: &str = "3.1514,0.55,0.5557";
const AT: &str = "0,0.55,0";
const FOV: &str = "24";
const LIGHT_DIR: &str = "-0.5,-0.6,-0.6";
/// Per channel, over the object's pixels, in 8-bit sRGB steps: the limits every shot meets.
const MAX_MEAN: f64 = 2.0;
const MAX_P99: u8 = 8;
/// The real assets' shots measure mean 0.17-0.30 and p99 1 (SwiftShader, three r187), so
/// they are held closer: a vertex stage that carried normals by three's skin matrix instead
/// of the inverse transpose of the placement measured p99 4-5 on the posed character, one
/// that left the fox's tangents unskinned p99 4-5 on its trotting legs, and both would pass
/// the general limits.
const REAL_MAX_MEAN: f64 = 0.6;
const REAL_MAX_P99: u8 = 3;

/// The character (1.8 m, facing +Z) seen from the front right, raised left arm included.
const CHARACTER_EYE: &str = "1.3,1.35,3.4";
const CHARACTER_AT: &str = "0,1.0,0";
const CHARACTER_FOV: &str = "38";
/// The character from behind, where its head hides the eyes.
const CHARACTER_BACK_EYE: &str = "-1.3,1.35,-3.4";
/// The fox on its stand (2.7 m long) and the stand's instance beside it.
const FOX_EYE: &str = "4.4,3.2,4.8";
const FOX_AT: &str = "1.1,0.5,0";
const FOX_FOV: &str = "42";
/// The fox's legs and body from its left front, close up.
const FOX_LEGS_EYE: &str = "1.9,0.9,1.7";
const FOX_LEGS_AT: &str = "0,0.75,0.1";
const FOX_LEGS_FOV: &str = "40";

/// Panics, naming ./scripts/test.sh, when a tool the test needs is missing.
fn require_tools(viewer: &Path) -> String {
    let hint = "run ./scripts/test.sh, which installs node, chromium and tools/viewer/node_modules";
    let packages = ["three", "playwright-core", "pngjs"];
    browser::require_tools("browser_parity", viewer, &packages, hint)
}

/// Runs `command`, panicking with its output when it fails; returns its stdout.
fn run(command: &mut Command, what: &str) -> String {
    text(&process::run(command, what).stdout)
}

/// The small demo, baked once for both views.
fn baked_demo() -> PathBuf {
    let dir = scratch_dir("browser_parity");
    let scene = write_demo(&dir, &DemoOptions::small()).expect("the demo scene is written");
    let glb = dir.join("vase.glb");
    bake_default(&scene, &glb).expect("the small demo bakes");
    glb
}

/// A camera and what each renderer is given.
struct Shot<'a> {
    case: &'a str,
    /// The file `paintbake render` draws.
    cpu_glb: &'a Path,
    /// The file the browser draws (the same, unless the browser poses it by animation).
    gpu_glb: &'a Path,
    eye: &'a str,
    at: &'a str,
    fov: &'a str,
    /// Plays the first animation to this time in the browser (PARITY_ANIMATION_TIME).
    animation_time: Option<f64>,
    /// The asset's own KHR lights and ambient instead of the test's directional light.
    asset_lights: bool,
    /// The limits (mean, p99) this shot is held to.
    limits: (f64, u8),
}

impl<'a> Shot<'a> {
    /// The demo vase from `eye`.
    fn demo(case: &'a str, glb: &'a Path, eye: &'a str) -> Self {
        Shot {
            case,
            cpu_glb: glb,
            gpu_glb: glb,
            eye,
            at: AT,
            fov: FOV,
            animation_time: None,
            asset_lights: false,
            limits: (MAX_MEAN, MAX_P99),
        }
    }
}

/// `paintbake render` of `glb` from the shot's camera with the test's light (or the
/// asset's), plus `extra`.
fn cpu_render(glb: &Path, out: &Path, shot: &Shot, extra: &[&str]) {
    let size = format!("{WIDTH}x{HEIGHT}");
    let light = format!("directional:{LIGHT_DIR}");
    let mut command = Command::new(env!("CARGO_BIN_EXE_paintbake"));
    command
        .args([
            "render".as_ref(),
            glb.as_os_str(),
            "-o".as_ref(),
            out.as_os_str(),
        ])
        .args([
            "--size", &size, "--eye", shot.eye, "--at", shot.at, "--fov", shot.fov,
        ])
        .args(["--spp", "4", "--background", "0,0,0"]);
    if !shot.asset_lights {
        command.args(["--light", &light, "--ambient", "0,0,0"]);
    }
    run(command.args(extra), "paintbake render");
}

/// What three made of the asset, as tools/viewer/parity.mjs reports it on stdout.
struct Rendered {
    report: String,
    summary: Value,
}

/// Renders the shot on the CPU and in Chromium; returns the report and the browser's
/// summary, or the report as the error (with the images written) when the limits are
/// exceeded.
fn compare(node: &str, viewer: &Path, shot: &Shot, dir: &Path) -> Result<Rendered, String> {
    let case = shot.case;
    let cpu_png = dir.join(format!("{case}_cpu.png"));
    cpu_render(shot.cpu_glb, &cpu_png, shot, &[]);

    let gpu_png = dir.join(format!("{case}_gpu.png"));
    let (w, h) = (WIDTH.to_string(), HEIGHT.to_string());
    let mut command = Command::new(node);
    command
        .current_dir(viewer)
        // 2x2 ordered supersampling, the CPU's --spp 4 pattern (parity.mjs's default).
        .env("PARITY_SUPERSAMPLE", "2")
        .env_remove("PARITY_ANIMATION_TIME")
        .arg(viewer.join("parity.mjs"))
        .args([shot.gpu_glb.as_os_str(), gpu_png.as_os_str()])
        .args([w.as_str(), h.as_str(), shot.eye, shot.at, shot.fov])
        .arg(if shot.asset_lights {
            "asset"
        } else {
            LIGHT_DIR
        });
    if let Some(t) = shot.animation_time {
        command.env("PARITY_ANIMATION_TIME", t.to_string());
    }
    let stdout = run(&mut command, "node tools/viewer/parity.mjs");
    let summary: Value = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("{case}: parity.mjs printed no summary ({e}): {stdout}"));

    let cpu = load_rgb(&cpu_png);
    let gpu = load_rgb(&gpu_png);
    assert_eq!(cpu.dimensions(), (WIDTH, HEIGHT), "CPU render size");
    assert_eq!(gpu.dimensions(), (WIDTH, HEIGHT), "browser render size");

    // Object pixels: where the CPU render is not the (black) background.
    let mut diffs: [Vec<u8>; 3] = Default::default();
    let mut difference = image::RgbImage::new(WIDTH, HEIGHT);
    for (x, y, c) in cpu.enumerate_pixels() {
        let g = gpu.get_pixel(x, y);
        let d: [u8; 3] = std::array::from_fn(|k| c[k].abs_diff(g[k]));
        // Amplified x8 so that small differences are visible.
        difference.put_pixel(x, y, image::Rgb(d.map(|v| v.saturating_mul(8))));
        if c.0 != [0, 0, 0] {
            for k in 0..3 {
                diffs[k].push(d[k]);
            }
        }
    }
    let count = diffs[0].len();
    assert!(
        count > (WIDTH * HEIGHT / 20) as usize,
        "{case}: the CPU render shows almost nothing of the asset ({count} object pixels)"
    );
    let mut report = Vec::new();
    let mut ok = true;
    for (k, channel) in diffs.iter_mut().enumerate() {
        channel.sort_unstable();
        let mean = channel.iter().map(|&v| v as f64).sum::<f64>() / channel.len() as f64;
        let p99 = channel[((channel.len() - 1) as f64 * 0.99).floor() as usize];
        let max = *channel.last().unwrap();
        let (max_mean, max_p99) = shot.limits;
        ok &= mean <= max_mean && p99 <= max_p99;
        report.push(format!(
            "  {}: mean {mean:.3}/255 (max {max_mean}), p99 {p99}/255 (max {max_p99}), max {max}/255",
            ["red", "green", "blue"][k]
        ));
    }
    let report = format!("{case} over {count} object pixels:\n{}", report.join("\n"));
    if ok {
        return Ok(Rendered { report, summary });
    }
    let failures = test_output_root().join("failures/browser_parity");
    std::fs::create_dir_all(&failures).unwrap();
    std::fs::copy(&cpu_png, failures.join(format!("{case}_cpu.png"))).unwrap();
    std::fs::copy(&gpu_png, failures.join(format!("{case}_gpu.png"))).unwrap();
    difference
        .save(failures.join(format!("{case}_difference_x8.png")))
        .expect("the difference image is written");
    Err(format!(
        "{report}\nimages ({case}_cpu.png, {case}_gpu.png, {case}_difference_x8.png) in {}",
        failures.display()
    ))
}

/// Runs every shot, then fails once with all the reports if any exceeds the limits.
fn compare_all(node: &str, viewer: &Path, dir: &Path, shots: &[Shot]) -> Vec<Value> {
    let mut reports = Vec::new();
    let mut summaries = Vec::new();
    let mut failed = false;
    for shot in shots {
        match compare(node, viewer, shot, dir) {
            Ok(rendered) => {
                reports.push(rendered.report);
                summaries.push(rendered.summary);
            }
            Err(report) => {
                failed = true;
                reports.push(report);
                summaries.push(Value::Null);
            }
        }
    }
    let reports = reports.join("\n");
    eprintln!("browser parity:\n{reports}");
    assert!(
        !failed,
        "the browser render differs from the CPU render:\n{reports}"
    );
    summaries
}

#[test]
fn browser_matches_cpu_renderer() {
    let root = workspace_root();
    let viewer = root.join("tools/viewer");
    let node = require_tools(&viewer);
    let glb = baked_demo();
    let dir = glb.parent().unwrap();

    // The side view: 10° from the view-dependent side pattern's eye, where eq. 4 gives it
    // weight 0.52, so the browser must blend it exactly as the CPU does. First make sure
    // the pattern really shows there (the comparison would pass without it otherwise).
    let side = Shot::demo("side_pattern", &glb, SIDE_EYE);
    let with_pattern = dir.join("side_check_with.png");
    let without_pattern = dir.join("side_check_without.png");
    cpu_render(&glb, &with_pattern, &side, &[]);
    cpu_render(&glb, &without_pattern, &side, &["--view-cutoff", "0.9999"]);
    let changed = changed_pixels(&with_pattern, &without_pattern);
    eprintln!("the side pattern changes {changed} pixels of the side view");
    assert!(
        changed > 500,
        "the side pattern shows in only {changed} pixels"
    );

    compare_all(&node, &viewer, dir, &[Shot::demo("front", &glb, EYE), side]);
}

// --- Real assets (testdata/, written by Blender's glTF exporter) ---

fn node_index(json: &Value, name: &str) -> usize {
    json["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .position(|n| n["name"] == name)
        .unwrap_or_else(|| panic!("no node {name}"))
}

/// The time of the key at which the first animation's LINEAR rotation of `node` turns
/// furthest from its first key (the wave's raised arm).
fn furthest_key_time(doc: &Document, node: usize) -> f64 {
    let animation = &doc.json["animations"][0];
    let channel = animation["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["target"]["node"] == node && c["target"]["path"] == "rotation")
        .expect("the animation turns the node");
    let sampler = &animation["samplers"][channel["sampler"].as_u64().unwrap() as usize];
    let floats = |key: &str| -> Vec<f32> {
        let index = sampler[key].as_u64().unwrap() as usize;
        doc.elements(index, key).unwrap().floats().unwrap()
    };
    let (times, values) = (floats("input"), floats("output"));
    let first = glam::Quat::from_slice(&values[0..4]);
    let angle = |k: usize| glam::Quat::from_slice(&values[4 * k..4 * k + 4]).angle_between(first);
    let key = (0..times.len())
        .max_by(|&a, &b| angle(a).total_cmp(&angle(b)))
        .unwrap();
    assert!(
        angle(key) > 0.5,
        "the animation hardly turns the node ({} rad)",
        angle(key)
    );
    times[key] as f64
}

/// Stores the first animation's pose at key time `t` in the nodes' TRS, as a viewer that
/// plays it to `t` poses them: a LINEAR channel takes its key at `t` (there must be one, so
/// that no interpolation rule is involved), a STEP channel its last key at or before `t`.
fn store_pose(doc: &Document, json: &mut Value, t: f64) {
    let animation = doc.json["animations"][0].clone();
    for channel in animation["channels"].as_array().unwrap() {
        let node = channel["target"]["node"].as_u64().unwrap() as usize;
        let path = channel["target"]["path"].as_str().unwrap();
        let sampler = &animation["samplers"][channel["sampler"].as_u64().unwrap() as usize];
        let read = |key: &str| -> Vec<f32> {
            let index = sampler[key].as_u64().unwrap() as usize;
            doc.elements(index, key).unwrap().floats().unwrap()
        };
        let (times, values) = (read("input"), read("output"));
        let width = values.len() / times.len();
        let key = match sampler["interpolation"].as_str().unwrap_or("LINEAR") {
            "STEP" => times.iter().rposition(|&k| k as f64 <= t).unwrap_or(0),
            "LINEAR" => times
                .iter()
                .position(|&k| (k as f64 - t).abs() < 1e-6)
                .unwrap_or_else(|| panic!("{path} of node {node} has no key at {t} s")),
            other => panic!("{other} interpolation is not needed by the fixtures"),
        };
        let value: Vec<f64> = values[key * width..(key + 1) * width]
            .iter()
            .map(|&v| v as f64)
            .collect();
        json["nodes"][node][path] = serde_json::json!(value);
    }
}

/// A procedural bump height at a surface point: bumps about 8 cm apart, as the artist's
/// bump painting would give them.
fn bump_height(p: glam::Vec3) -> f32 {
    let k = std::f32::consts::TAU / 0.08;
    0.5 + 0.4 * (k * p.x).sin() * (k * p.y).sin() * (k * p.z).cos()
}

/// `init` on `input`, every painting replaced by the demo's procedural colours (at the
/// painting's shade value, in the posed geometry), with `bump` a bump painting of
/// [`bump_height`] for every view too, and the bake into `dir/baked.glb`.
fn paint_and_bake(dir: &Path, input: &Path, bump: bool) -> PathBuf {
    let options = InitOptions {
        views: ViewOptions {
            count: 6,
            image_size: 256,
            ..Default::default()
        },
        shades: vec![0.0, 0.5, 1.0],
        painting_size: 256,
        resolution: 256,
        ..Default::default()
    };
    let project = dir.join("project");
    init(input, &project, &options, &Quiet).expect("init works on the artist's file");
    let scene_path = project.join("scene.toml");
    let scene = Scene::load(&scene_path).unwrap();
    let (mesh, _) = gltf_load::load(input).unwrap();
    let geometry = mesh.world();
    let bvh = SceneBvh::build(&geometry, Default::default());
    let views = views_of(&scene).unwrap();
    for (spec, view) in scene.spec.paintings.iter().zip(&views) {
        for shade in &spec.shades {
            let image = render_view(
                &bvh,
                &geometry,
                view,
                &|p, _| surface_colour(p, shade.value),
                glam::Vec3::splat(0.2),
            );
            let png = encode_png_srgb(&image.pixels, image.width, image.height).unwrap();
            std::fs::write(scene.resolve(&shade.image), png).unwrap();
        }
    }
    if bump {
        // Bump heights are data, so they go into float EXRs (linear, as the bump module of
        // tests/integration/ writes them), named in each painting of the scene file.
        let mut text = std::fs::read_to_string(&scene_path).unwrap();
        for (spec, view) in scene.spec.paintings.iter().zip(&views) {
            let image = render_view(
                &bvh,
                &geometry,
                view,
                &|p, _| glam::Vec3::splat(bump_height(p)),
                glam::Vec3::splat(0.5),
            );
            let pixels: Vec<f32> = image.pixels.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
            let file = format!("paintings/{}_bump.exr", spec.name);
            image::Rgb32FImage::from_raw(image.width, image.height, pixels)
                .unwrap()
                .save(project.join(&file))
                .unwrap();
            let line = format!("name = \"{}\"\n", spec.name);
            assert!(
                text.contains(&line),
                "init names the painting {}",
                spec.name
            );
            text = text.replacen(&line, &format!("{line}bump = \"{file}\"\n"), 1);
        }
        // 4 cm of relief per bump value (init writes the default 1 cm), so that the
        // tilted normals show clearly: up to 1.6 cm over bumps 8 cm apart.
        let depth = "bump_depth = 0.01\n";
        assert!(text.contains(depth), "init writes the default bump depth");
        text = text.replacen(depth, "bump_depth = 0.04\n", 1);
        std::fs::write(&scene_path, text).unwrap();
    }
    let output = dir.join("baked.glb");
    bake_default(&scene_path, &output).expect("the artist's file bakes");
    output
}

/// What the viewer page (tools/viewer) showed, as `parity.mjs --viewer` reports it.
fn viewer_check(
    node: &str,
    viewer: &Path,
    glb: &Path,
    out_prefix: &Path,
    animation_time: Option<f64>,
) -> Value {
    let mut command = Command::new(node);
    command
        .current_dir(viewer)
        .arg(viewer.join("parity.mjs"))
        .arg("--viewer")
        .args([glb.as_os_str(), out_prefix.as_os_str()])
        .args(["640", "480"]);
    if let Some(t) = animation_time {
        command.arg(t.to_string());
    }
    let stdout = run(&mut command, "node tools/viewer/parity.mjs --viewer");
    serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("parity.mjs --viewer printed no report ({e}): {stdout}"))
}

fn vec3_of(value: &Value) -> glam::DVec3 {
    let v: Vec<f64> = value
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    glam::DVec3::new(v[0], v[1], v[2])
}

/// The (min, max) of a bounds entry of the viewer's report.
fn bounds_of(value: &Value) -> (glam::DVec3, glam::DVec3) {
    (vec3_of(&value["min"]), vec3_of(&value["max"]))
}

/// The viewer frames `expected` bounds (min, max; metres): it measures them as posed and
/// aims the orbit camera at their centre from a distance that shows them whole.
fn assert_framed(report: &Value, expected: (glam::DVec3, glam::DVec3), what: &str) {
    let (min, max) = bounds_of(&report["rest"]["bounds"]);
    assert!(
        (min - expected.0).abs().max_element() < 0.01
            && (max - expected.1).abs().max_element() < 0.01,
        "{what}: the viewer measured {min} .. {max}, expected {} .. {}",
        expected.0,
        expected.1
    );
    let target = vec3_of(&report["rest"]["target"]);
    let camera = vec3_of(&report["rest"]["camera"]);
    assert!(
        (target - (min + max) / 2.0).length() < 1e-6,
        "{what}: aimed at {target}"
    );
    // The viewer's 35° field of view holds the bounding sphere at radius / sin(17.5°) x 1.1.
    let radius = (max - min).length() / 2.0;
    let distance = (camera - target).length();
    let expected_distance = radius / 17.5f64.to_radians().sin() * 1.1;
    assert!(
        (distance - expected_distance).abs() < 1e-3,
        "{what}: the camera is {distance} m from the target, expected {expected_distance} m"
    );
}

/// The browser's summary: what each painted draw reads, by material name.
fn painted_uvs(summary: &Value) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = summary["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|m| m["painted"].as_array().unwrap().iter())
        .map(|p| {
            (
                p["name"].as_str().unwrap().to_string(),
                p["uv"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    out.sort();
    out.dedup();
    out
}

fn pairs(list: &[(&str, &str)]) -> Vec<(String, String)> {
    list.iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

/// The character: its bake is drawn posed by its 'wave' animation, once by three's
/// AnimationMixer playing the unchanged file (the CPU drawing the file with that pose
/// stored in the joints) and once from the stored pose in both; the mirrored character,
/// whose body atlases live in the TEXCOORD_2 the bake adds, in that stored pose with its
/// shape key at full weight.
#[test]
fn browser_matches_cpu_renderer_on_the_rigged_characters() {
    let root = workspace_root();
    let viewer = root.join("tools/viewer");
    let node = require_tools(&viewer);
    let dir = scratch_dir("browser_parity_characters");

    let character_dir = dir.join("character");
    let baked = paint_and_bake(&character_dir, &root.join("testdata/character.glb"), false);
    let doc = Document::load(&baked).unwrap();
    let t = furthest_key_time(&doc, node_index(&doc.json, "arm.L"));
    let mut posed = Glb::read(&baked);
    store_pose(&doc, &mut posed.json, t);
    let posed_glb = character_dir.join("baked_posed.glb");
    posed.write(&posed_glb);

    // Blender's key light at 13,588 cd puts every lit point far past the lit level; at
    // 25 cd (I_d about 0.9 at the character) the gradient shows whether the browser reads
    // the KHR units back as `paintbake render` does.
    let mut dimmed = Glb::read(&baked);
    let key_light = &mut dimmed.json["extensions"]["KHR_lights_punctual"]["lights"][0];
    assert_eq!(key_light["type"], "point", "the fixture's key light");
    key_light["intensity"] = serde_json::json!(25.0);
    let dimmed_glb = character_dir.join("baked_key_light_25cd.glb");
    dimmed.write(&dimmed_glb);

    // The eyes without their extension: a material paintbake did not paint, which the
    // plugin leaves to three (and `paintbake render` shows in its base colour). Seen from
    // behind, where the head hides the eyes, the rest must still match.
    let mut plain_eyes = Glb::read(&baked);
    let eyes = plain_eyes.json["materials"]
        .as_array()
        .unwrap()
        .iter()
        .position(|m| m["name"] == "eyes")
        .unwrap();
    let removed = plain_eyes.json["materials"][eyes]["extensions"]
        .as_object_mut()
        .unwrap()
        .remove("PAINTBAKE_painted_shading");
    assert!(removed.is_some(), "the eyes were painted");
    let plain_eyes_glb = character_dir.join("baked_plain_eyes.glb");
    plain_eyes.write(&plain_eyes_glb);

    let mirrored_dir = dir.join("mirrored");
    let mirrored = paint_and_bake(
        &mirrored_dir,
        &root.join("testdata/character_mirrored.glb"),
        false,
    );
    let mirrored_doc = Document::load(&mirrored).unwrap();
    let mut mirrored_posed = Glb::read(&mirrored);
    store_pose(&mirrored_doc, &mut mirrored_posed.json, t);
    // The shape key 'bulge' at full weight instead of its 0.35: 8.5 cm on the belly.
    let body = mirrored_posed.json["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .position(|m| m["name"] == "body")
        .unwrap();
    mirrored_posed.json["meshes"][body]["weights"] = serde_json::json!([1.0]);
    let mirrored_glb = mirrored_dir.join("baked_posed.glb");
    mirrored_posed.write(&mirrored_glb);

    // The pose must change the picture, or the comparisons below would pass with a plugin
    // that leaves skinned meshes in their bind pose; and the eyes must be hidden from
    // behind, or the unpainted eyes' shot would compare three's glTF material too.
    let shot = |case, cpu_glb, gpu_glb, animation_time| Shot {
        case,
        cpu_glb,
        gpu_glb,
        eye: CHARACTER_EYE,
        at: CHARACTER_AT,
        fov: CHARACTER_FOV,
        animation_time,
        asset_lights: false,
        limits: (REAL_MAX_MEAN, REAL_MAX_P99),
    };
    let rest_png = dir.join("rest_check.png");
    let posed_png = dir.join("posed_check.png");
    cpu_render(&baked, &rest_png, &shot("rest", &baked, &baked, None), &[]);
    cpu_render(
        &posed_glb,
        &posed_png,
        &shot("posed", &posed_glb, &posed_glb, None),
        &[],
    );
    let changed = changed_pixels(&rest_png, &posed_png);
    eprintln!("the wave at {t} s changes {changed} pixels of the character");
    assert!(changed > 1000, "the wave changes only {changed} pixels");
    let back = |case, glb| Shot {
        eye: CHARACTER_BACK_EYE,
        ..shot(case, glb, glb, None)
    };
    let painted_back = dir.join("back_check_painted.png");
    let plain_back = dir.join("back_check_plain_eyes.png");
    cpu_render(&baked, &painted_back, &back("back", &baked), &[]);
    cpu_render(
        &plain_eyes_glb,
        &plain_back,
        &back("back", &plain_eyes_glb),
        &[],
    );
    let changed = changed_pixels(&painted_back, &plain_back);
    assert_eq!(changed, 0, "the eyes show from behind in {changed} pixels");

    let summaries = compare_all(
        &node,
        &viewer,
        &dir,
        &[
            shot("character_animated", &posed_glb, &baked, Some(t)),
            shot("character_posed", &posed_glb, &posed_glb, None),
            shot(
                "character_mirrored_posed",
                &mirrored_glb,
                &mirrored_glb,
                None,
            ),
            // Blender's point light 'key_light' (no paintbake terms), read back from KHR
            // units at the posed bounds' centre as `paintbake render` reads it.
            Shot {
                asset_lights: true,
                ..shot("character_key_light", &dimmed_glb, &dimmed_glb, None)
            },
            back("character_back_plain_eyes", &plain_eyes_glb),
        ],
    );
    // What three made of the files: every material painted, the body in its two
    // primitives, all skinned, the shape key at its weight, the mirrored body on uv2.
    for (summary, uv, weight) in [
        (&summaries[0], "uv", 0.35),
        (&summaries[1], "uv", 0.35),
        (&summaries[2], "uv2", 1.0),
    ] {
        assert_eq!(
            painted_uvs(summary),
            pairs(&[("cloth", uv), ("eyes", "uv"), ("skin", uv)]),
            "{summary}"
        );
        let meshes = summary["meshes"].as_array().unwrap();
        assert_eq!(meshes.len(), 3, "{summary}");
        assert!(meshes.iter().all(|m| m["skinned"] == true), "{summary}");
        let influences: Vec<f64> = meshes
            .iter()
            .flat_map(|m| m["morphInfluences"].as_array().unwrap().iter())
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(influences.len(), 2, "{summary}");
        assert!(
            influences.iter().all(|w| (w - weight).abs() < 1e-6),
            "{summary}"
        );
    }
    assert_eq!(summaries[0]["animation"], "wave");
    let plain = &summaries[4];
    assert_eq!(
        painted_uvs(plain),
        pairs(&[("cloth", "uv"), ("skin", "uv")]),
        "{plain}"
    );
    let kept: Vec<&Value> = plain["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|m| m["unpainted"].as_array().unwrap().iter())
        .collect();
    assert_eq!(kept.len(), 1, "{plain}");
    assert_eq!(kept[0]["name"], "eyes", "{plain}");
    assert!(
        kept[0]["type"]
            .as_str()
            .unwrap()
            .starts_with("MeshStandard")
            || kept[0]["type"]
                .as_str()
                .unwrap()
                .starts_with("MeshPhysical"),
        "the eyes keep three's glTF material: {plain}"
    );

    // The viewer page frames the (mirrored) character at its posed size
    // (testdata/README.md), shows the coverage of the body in TEXCOORD_2, plays the wave
    // when its checkbox is ticked (the raised hand reaches above the head), and puts the
    // rest pose back when it is unticked.
    let report = viewer_check(&node, &viewer, &mirrored, &dir.join("viewer"), Some(t));
    eprintln!("viewer: {report}");
    let status = report["status"].as_str().unwrap();
    assert!(
        status.contains("3 painted material(s)") && status.contains("3 skinned"),
        "{status}"
    );
    let rest = (
        glam::DVec3::new(-0.8, 0.0, -0.13),
        glam::DVec3::new(0.8, 1.8, 0.16),
    );
    assert_framed(&report, rest, "character");
    let mut channels: Vec<(String, u64)> = report["coverage"]
        .as_array()
        .unwrap_or_else(|| panic!("no coverage view: {report}"))
        .iter()
        .map(|c| {
            (
                c["mesh"].as_str().unwrap().to_string(),
                c["channel"].as_u64().unwrap(),
            )
        })
        .collect();
    channels.sort();
    let expected: Vec<(String, u64)> = [("body_1", 2), ("body_2", 2), ("eyes", 0)]
        .iter()
        .map(|(m, c)| (m.to_string(), *c))
        .collect();
    assert_eq!(channels, expected, "the coverage view's UV sets");
    assert_eq!(report["animated"]["playing"], true, "{report}");
    let (_, raised) = bounds_of(&report["animated"]["bounds"]);
    assert!(
        raised.y > rest.1.y + 0.05,
        "the wave does not raise the hand above the head: {raised}"
    );
    let animated_pixels = changed_pixels(
        &dir.join("viewer_rest.png"),
        &dir.join("viewer_animated.png"),
    );
    assert!(
        animated_pixels > 200,
        "the wave changes only {animated_pixels} pixels of the viewer"
    );
    assert_eq!(report["stopped"]["playing"], false, "{report}");
    assert_eq!(
        report["stopped"]["bounds"], report["rest"]["bounds"],
        "the rest pose is back"
    );
}

/// The fox: skinned under an armature of scale 100 (a client that places it by its node
/// shows it 100 times too big), on an unskinned stand that a second node places again
/// beside it (one mesh, two instances sharing one atlas), two materials on two meshes,
/// painted with bump so that both carry normal maps and tangents; drawn at rest and, close
/// up, trotting (three's AnimationMixer against the pose stored in the joints).
#[test]
fn browser_matches_cpu_renderer_on_the_fox_and_an_instanced_stand() {
    let root = workspace_root();
    let viewer = root.join("tools/viewer");
    let node = require_tools(&viewer);
    let dir = scratch_dir("browser_parity_fox");

    let mut input = Glb::read(&root.join("testdata/fox_stand.glb"));
    let stand = node_index(&input.json, "stand");
    let copy = serde_json::json!({
        "name": "stand_copy",
        "mesh": input.json["nodes"][stand]["mesh"],
        "translation": [2.2, 0.0, 0.3],
        "rotation": [0.0, 0.38268343, 0.0, 0.92387953],
    });
    let nodes = input.json["nodes"].as_array_mut().unwrap();
    nodes.push(copy);
    let copy_index = nodes.len() - 1;
    let scene = input.json["scene"].as_u64().unwrap_or(0) as usize;
    input.json["scenes"][scene]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!(copy_index));
    let fixture = dir.join("fox_two_stands.glb");
    input.write(&fixture);
    let baked = paint_and_bake(&dir, &fixture, true);
    // The bake adds tangents for the bump's normal maps; posed by the trot, the skinned
    // fox's tangents must turn with its legs as the CPU reference turns them.
    let doc = Document::load(&baked).unwrap();
    for mesh in doc.json["meshes"].as_array().unwrap() {
        let attributes = &mesh["primitives"][0]["attributes"];
        assert!(
            attributes["TANGENT"].is_u64(),
            "{} has no tangents",
            mesh["name"]
        );
    }
    let t = furthest_key_time(&doc, node_index(&doc.json, "leg.FL"));
    let mut posed = Glb::read(&baked);
    store_pose(&doc, &mut posed.json, t);
    let posed_glb = dir.join("baked_trot.glb");
    posed.write(&posed_glb);
    let fox_shot = |case, cpu_glb, gpu_glb, animation_time| Shot {
        case,
        cpu_glb,
        gpu_glb,
        eye: FOX_EYE,
        at: FOX_AT,
        fov: FOX_FOV,
        animation_time,
        asset_lights: false,
        limits: (REAL_MAX_MEAN, REAL_MAX_P99),
    };

    let summaries = compare_all(
        &node,
        &viewer,
        &dir,
        &[
            fox_shot("fox_instanced_stand", &baked, &baked, None),
            // Close to the trotting legs, whose bump relief turns with them.
            Shot {
                eye: FOX_LEGS_EYE,
                at: FOX_LEGS_AT,
                fov: FOX_LEGS_FOV,
                ..fox_shot("fox_trot_animated", &posed_glb, &baked, Some(t))
            },
        ],
    );
    let summary = &summaries[0];
    assert_eq!(
        painted_uvs(summary),
        pairs(&[("fur", "uv"), ("wood", "uv")]),
        "{summary}"
    );
    let meshes = summary["meshes"].as_array().unwrap();
    assert_eq!(
        meshes.iter().filter(|m| m["skinned"] == true).count(),
        1,
        "{summary}"
    );
    assert_eq!(
        summary["instancedGeometries"], 1,
        "the stand is drawn twice: {summary}"
    );

    // The viewer frames the fox by its joints (2.09 m long on the 0.3 m stand), not by its
    // node's scale of 100, with both stands; the copy's corner reaches x = 2.2 + 1.38.
    let report = viewer_check(&node, &viewer, &baked, &dir.join("viewer"), None);
    eprintln!("viewer: {report}");
    let corner = 0.6 * std::f64::consts::FRAC_1_SQRT_2 + 1.35 * std::f64::consts::FRAC_1_SQRT_2;
    let expected = (
        glam::DVec3::new(-0.6, 0.0, -1.35),
        glam::DVec3::new(2.2 + corner, 1.42, 0.3 + corner),
    );
    assert_framed(&report, expected, "fox and stands");
}

/// Lights a plain viewer renders right (issue 15): the small demo lit by a coloured
/// directional light, a point light and a spot light aimed at the vase, both with the
/// paper's attenuation, is loaded by three.js's own GLTFLoader with no paintbake plugin
/// (tools/viewer/lights.mjs). Each light alone on a white Lambertian probe at the vase's
/// centre must give the model's irradiance, pi I_d att(d_C), within 1% (the issue asks
/// for 10%; three gets within the half-float render target's 0.1%).
#[test]
fn plain_three_gives_the_models_irradiance() {
    let root = workspace_root();
    let viewer = root.join("tools/viewer");
    let node = require_tools(&viewer);
    let dir = scratch_dir("browser_parity_lights");
    let scene = write_demo(&dir, &DemoOptions::small()).expect("the demo scene is written");
    let text = std::fs::read_to_string(&scene).unwrap();
    // The demo's own key light and ambient come last in its file; these lights replace them.
    let own_lights = text
        .find("\n[[light]]")
        .expect("the demo scene has its key light");
    let lit = format!(
        "{}\n{}",
        &text[..own_lights + 1],
        r#"[[light]]
type = "directional"
direction = [-0.5, -0.6, -0.6]
color = [0.8, 0.7, 0.6]

[[light]]
type = "point"
position = [1.5, 2.0, 2.5]
color = [0.9, 1.0, 0.8]
attenuation = [0.5, 0.2, 0.1]

[[light]]
type = "spot"
position = [-2.0, 1.5, 1.0]
direction = [2.0, -1.0, -1.0]
color = [0.6, 0.8, 1.0]
cone_deg = [20.0, 30.0]
attenuation = [1.0, 0.3, 0.05]
"#
    );
    std::fs::write(&scene, lit).unwrap();
    let glb = dir.join("lights.glb");
    bake_default(&scene, &glb).expect("the lit demo bakes");

    let bytes = std::fs::read(&glb).unwrap();
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let centre = paintbake_tests::lights::mesh_centre(&json);
    let out = dir.join("three_lights.json");
    run(
        Command::new(&node)
            .current_dir(&viewer)
            .arg("lights.mjs")
            .arg(&glb)
            .arg(&out)
            .arg(format!("{},{},{}", centre[0], centre[1], centre[2])),
        "node lights.mjs",
    );
    let measured: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let lights = measured["lights"].as_array().unwrap();
    assert_eq!(
        lights.len(),
        3,
        "three found {} lights: {measured}",
        lights.len()
    );
    let mut report = Vec::new();
    let mut failed = false;
    for (kind, three_type) in [
        ("directional", "DirectionalLight"),
        ("point", "PointLight"),
        ("spot", "SpotLight"),
    ] {
        let index = (0..3)
            .find(|&i| json["extensions"]["KHR_lights_punctual"]["lights"][i]["type"] == kind)
            .unwrap_or_else(|| panic!("the bake wrote no {kind} light"));
        let want = paintbake_tests::lights::light_model(&json, index).irradiance;
        let light = lights
            .iter()
            .find(|l| l["type"] == three_type)
            .unwrap_or_else(|| panic!("three made no {three_type}: {measured}"));
        // A white Lambertian probe's radiance is E / pi.
        let got: [f64; 3] =
            std::array::from_fn(|k| std::f64::consts::PI * light["radiance"][k].as_f64().unwrap());
        let worst = paintbake_tests::lights::worst_ratio(got, want);
        failed |= worst > 0.01;
        report.push(format!(
            "  {kind}: irradiance {got:.4?} against the model's {want:.4?} ({:.2}% worst channel)",
            100.0 * worst
        ));
    }
    let report = report.join("\n");
    eprintln!(
        "three.js {} without the plugin, at the vase's centre:\n{report}",
        measured["three"]
    );
    assert!(
        !failed,
        "three's lights miss the model's irradiance by more than 1%:\n{report}"
    );
}
