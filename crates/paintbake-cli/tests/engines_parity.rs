//! Issue 16 in a real browser: what engines make of `--ktx2` and `--mtoon` output, through
//! tools/viewer/engines.mjs in headless Chromium (WebGL2 on SwiftShader).
//!
//! - three.js with KTX2Loader (the Basis transcoder of the three npm package) renders the
//!   KTX2 textures like the PNG fallback of the same asset.
//! - three's KTX2Loader reads every level of a shade atlas back, and the hand-painted far
//!   level is the artist's after transcoding, not the automatic level it replaced.
//! - three-vrm (`@pixiv/three-vrm`) renders the `--mtoon` fallback of a two-level scene like
//!   `paintbake render` under one directional light, and the file passes the validator.
//!
//! Needs node, Debian's chromium and `npm ci --prefix tools/viewer`, which ./scripts/test.sh
//! installs. Without them this test fails (it never skips), naming that script.

use std::path::{Path, PathBuf};
use std::process::Command;

use paintbake::demo::{DemoOptions, write_demo};
use paintbake::export::basisu::Ktx2Mode;
use paintbake::ktx2::{Encoding, level_bytes};
use paintbake::pipeline::{JobOptions, Quiet, bake_scene};
use paintbake_tests::browser;
use paintbake_tests::paths::{scratch_dir, workspace_root};
use paintbake_tests::scenes::two_level_demo;
use paintbake_tests::validator::validate_gltf;
use serde_json::Value;

const SIZE: &str = "256";
const EYE: &str = "0,0.55,3.2";
const AT: &str = "0,0.55,0";
const FOV: &str = "24";
const LIGHT_DIR: &str = "-0.5,-0.6,-0.6";
/// The demo's hand-painted level (DemoOptions::far_level's default).
const FAR_LEVEL: usize = 3;

/// Panics, naming ./scripts/test.sh, when a tool the test needs is missing; returns node.
fn require_tools(viewer: &Path) -> String {
    let hint = "run ./scripts/test.sh, which installs node, chromium and tools/viewer/node_modules";
    let packages = ["three", "@pixiv/three-vrm", "playwright-core", "pngjs"];
    browser::require_tools("engines_parity", viewer, &packages, hint)
}

/// Runs tools/viewer/engines.mjs with `args`, panicking with its output when it fails;
/// returns the JSON it prints.
fn engines(args: &[&str]) -> Value {
    let viewer = workspace_root().join("tools/viewer");
    let node = require_tools(&viewer);
    let output = Command::new(node)
        .current_dir(&viewer)
        .arg(viewer.join("engines.mjs"))
        .args(args)
        .output()
        .expect("node starts");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "engines.mjs {args:?} failed ({}):\n--- stdout\n{stdout}\n--- stderr\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("engines.mjs printed no JSON ({e}): {stdout}"))
}

/// Renders `glb` in the browser (`render png|ktx2` or `vrm`) from the test's camera.
fn browser_render(mode: &[&str], glb: &Path, out: &Path) -> Value {
    let (glb, out) = (glb.to_str().unwrap(), out.to_str().unwrap());
    let mut args = mode.to_vec();
    args.extend([glb, out, SIZE, SIZE, EYE, AT, FOV, LIGHT_DIR]);
    engines(&args)
}

/// `paintbake render` of `glb` from the test's camera under the test's light only.
fn cpu_render(glb: &Path, out: &Path) {
    let light = format!("directional:{LIGHT_DIR}");
    let size = format!("{SIZE}x{SIZE}");
    let status = Command::new(env!("CARGO_BIN_EXE_paintbake"))
        .arg("render")
        .arg(glb)
        .arg("-o")
        .arg(out)
        .args(["--size", &size, "--eye", EYE, "--at", AT, "--fov", FOV])
        .args(["--light", &light, "--ambient", "0,0,0"])
        .args(["--spp", "4", "--background", "0,0,0"])
        .status()
        .expect("paintbake starts");
    assert!(status.success(), "paintbake render {}", glb.display());
}

/// Mean and 99th percentile of |a - b| per channel (8-bit steps) over the pixels where
/// `mask` is not black (the object), and how many pixels that is.
fn difference(a: &Path, b: &Path, mask: &Path) -> (f64, u8, usize) {
    let load = |p: &Path| image::open(p).unwrap().to_rgb8();
    let (a, b, mask) = (load(a), load(b), load(mask));
    let mut d: Vec<u8> = Vec::new();
    for ((p, q), m) in a.pixels().zip(b.pixels()).zip(mask.pixels()) {
        if m.0 != [0, 0, 0] {
            d.extend((0..3).map(|k| p[k].abs_diff(q[k])));
        }
    }
    assert!(
        d.len() > 3 * 256 * 256 / 20,
        "the object shows in the render"
    );
    let mean = d.iter().map(|&v| f64::from(v)).sum::<f64>() / d.len() as f64;
    d.sort_unstable();
    (mean, d[(d.len() - 1) * 99 / 100], d.len() / 3)
}

/// The small demo baked with `--ktx2 DIR` (the PNGs kept as fallback), once for every
/// test that reads it: tests run in parallel, and two bakes into one folder would race.
fn ktx2_demo() -> &'static (PathBuf, paintbake::pipeline::Outcome) {
    static BAKED: std::sync::OnceLock<(PathBuf, paintbake::pipeline::Outcome)> =
        std::sync::OnceLock::new();
    BAKED.get_or_init(|| {
        let dir = scratch_dir("engines_parity_ktx2");
        let scene = write_demo(&dir, &DemoOptions::small()).expect("the demo scene is written");
        let glb = dir.join("vase.glb");
        let options = JobOptions {
            ktx2: Ktx2Mode::WithPng,
            ktx2_dir: Some(dir.join("ktx2")),
            ..Default::default()
        };
        let outcome = bake_scene(&scene, &glb, &options, &Quiet).expect("the small demo bakes");
        (glb, outcome)
    })
}

#[test]
fn three_renders_the_ktx2_textures_like_the_pngs() {
    let (glb, _) = ktx2_demo();
    let dir = glb.parent().unwrap();
    let (png, ktx2, cpu) = (
        dir.join("three_png.png"),
        dir.join("three_ktx2.png"),
        dir.join("cpu.png"),
    );
    let png_summary = browser_render(&["render", "png"], glb, &png);
    let summary = browser_render(&["render", "ktx2"], glb, &ktx2);
    cpu_render(glb, &cpu);
    eprintln!("png: {png_summary}\nktx2: {summary}");
    // Without KTX2Loader three takes the PNG; with it, every shade texture is the KTX2
    // transcoded to a GPU format, with its whole chain from the file.
    let textures = |s: &Value| s["materials"][0]["textures"].as_array().unwrap().clone();
    assert!(
        textures(&png_summary)
            .iter()
            .all(|t| t["compressed"] == false)
    );
    let shade: Vec<Value> = textures(&summary)
        .into_iter()
        .filter(|t| t["uniform"].as_str().unwrap().contains("evel"))
        .collect();
    assert!(!shade.is_empty(), "the summary lists the shade textures");
    for t in &shade {
        assert_eq!(t["compressed"], true, "{t}");
        assert_eq!(t["levels"], 9, "a 256² chain down to 1×1: {t}");
    }
    let (mean, p99, pixels) = difference(&ktx2, &png, &cpu);
    let (cpu_mean, cpu_p99, _) = difference(&ktx2, &cpu, &cpu);
    eprintln!(
        "KTX2 vs PNG in three over {pixels} pixels: mean {mean:.3}/255, p99 {p99}/255; \
         KTX2 in three vs paintbake render: mean {cpu_mean:.3}/255, p99 {cpu_p99}/255"
    );
    // Issue 16 allows a mean of 4/255; UASTC transcoded to BC7 (SwiftShader's choice)
    // measures 0.31/255, p99 1, so the test holds it to twice that (a level in the wrong
    // colour space measures over 10).
    assert!(mean <= 0.6, "KTX2 vs PNG: mean {mean:.3}/255");
    assert!(p99 <= 2, "KTX2 vs PNG: p99 {p99}/255");
    // Against the CPU reference it measures 0.41/255, p99 2: held to browser_parity's
    // real-asset limits.
    assert!(
        cpu_mean <= 0.6 && cpu_p99 <= 3,
        "KTX2 vs CPU: {cpu_mean:.3}, {cpu_p99}"
    );
}

#[test]
fn three_reads_every_level_and_the_hand_painted_one_is_the_artists() {
    let (glb, outcome) = ktx2_demo();
    let baked = outcome.baked();
    let res = baked.resolution;
    let lit = baked.levels.last().expect("a level");
    let file = glb
        .parent()
        .unwrap()
        .join(format!("ktx2/painted_shade_{:.3}.ktx2", lit.shade));
    let out = glb.parent().unwrap().join("three_levels");
    let read = engines(&["levels", file.to_str().unwrap(), out.to_str().unwrap()]);
    eprintln!("{read}");
    assert_eq!(read["colorSpace"], "srgb", "a colour atlas is sRGB");
    let levels = read["levels"].as_array().unwrap();
    assert_eq!(levels.len() as u32, paintbake::mips::level_count(res));
    for (i, level) in levels.iter().enumerate() {
        let size = paintbake::mips::level_size(res, i as u32);
        assert_eq!(
            (level["width"].as_u64(), level["height"].as_u64()),
            (Some(size.into()), Some(size.into()))
        );
    }
    let decoded = |i: usize| {
        image::open(out.join(format!("level_{i}.png")))
            .unwrap()
            .to_rgba8()
            .into_raw()
    };
    let mean_abs = |a: &[u8], b: &[u8]| {
        let d = a.chunks_exact(4).zip(b.chunks_exact(4));
        let sum: f64 = d
            .map(|(x, y)| (0..3).map(|c| f64::from(x[c].abs_diff(y[c]))).sum::<f64>())
            .sum();
        sum / (a.len() / 4 * 3) as f64
    };
    let level0 = level_bytes(&lit.texels.linear(), Encoding::Srgb);
    let painted = level_bytes(&lit.mips[FAR_LEVEL - 1].linear(), Encoding::Srgb);
    let coverage: Vec<f32> = baked.covered.iter().map(|&c| c as u8 as f32).collect();
    let automatic = paintbake::mips::coverage_chain(&lit.texels.linear(), &coverage, res);
    let automatic = level_bytes(&automatic[FAR_LEVEL].texels, Encoding::Srgb);
    let far = decoded(FAR_LEVEL);
    let (to_level0, to_painted, to_automatic) = (
        mean_abs(&level0, &decoded(0)),
        mean_abs(&painted, &far),
        mean_abs(&automatic, &far),
    );
    eprintln!(
        "three's transcoding: level 0 {to_level0:.3}/255 from the atlas; level {FAR_LEVEL} \
         {to_painted:.3}/255 from the hand-painted level, {to_automatic:.3}/255 from the automatic one"
    );
    // Measured 0.23/255 and 0.52/255 (the codec's error); the automatic level is 27/255 off.
    assert!(to_level0 < 0.5, "level 0: {to_level0}");
    assert!(to_painted < 1.0, "level {FAR_LEVEL}: {to_painted}");
    assert!(to_automatic > 8.0 * to_painted, "automatic {to_automatic}");
}

#[test]
fn three_vrm_renders_the_mtoon_fallback_like_paintbake() {
    let dir = scratch_dir("engines_parity_mtoon");
    let scene = two_level_demo(&dir);
    let glb = dir.join("vase.glb");
    let options = JobOptions {
        mtoon: true,
        ..Default::default()
    };
    let outcome = bake_scene(&scene, &glb, &options, &Quiet).expect("the scene bakes");
    let fit = &outcome.report.mtoon[0];
    assert_eq!(fit.levels, [0.0, 1.0]);
    assert!(fit.exact);
    let report = validate_gltf(&glb);
    assert_eq!(report.errors, 0, "validator:\n{}", report.listing(0));

    let (vrm, cpu) = (dir.join("three_vrm.png"), dir.join("cpu.png"));
    let summary = engines(&[
        "vrm",
        glb.to_str().unwrap(),
        vrm.to_str().unwrap(),
        SIZE,
        SIZE,
        EYE,
        AT,
        FOV,
        LIGHT_DIR,
    ]);
    cpu_render(&glb, &cpu);
    eprintln!("{summary}");
    let material = &summary["materials"][0];
    assert_eq!(
        material["isMToon"], true,
        "three-vrm made an MToonMaterial: {material}"
    );
    let toony = material["shadingToonyFactor"].as_f64().unwrap();
    assert!((toony - f64::from(fit.shading_toony_factor)).abs() < 1e-6);
    let (mean, p99, pixels) = difference(&vrm, &cpu, &cpu);
    eprintln!(
        "three-vrm vs paintbake render over {pixels} pixels: mean {mean:.3}/255, p99 {p99}/255"
    );
    // Issue 16 allows a mean of 6/255. The fit is exact for two levels, so what remains is
    // the painted shading's specular highlight, which MToon does not have: measured mean
    // 0.71/255, p99 10/255; with the asset's own light left in the scene beside the test's
    // it was 47/255.
    assert!(mean <= 1.5, "three-vrm vs CPU: mean {mean:.3}/255");
    assert!(p99 <= 12, "three-vrm vs CPU: p99 {p99}/255");
    assert_eq!(
        summary["assetLightsRemoved"], 1,
        "the asset's light was taken out"
    );
}
