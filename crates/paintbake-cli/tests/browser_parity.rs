//! The runtime shader in a real browser against the CPU reference renderer: the small demo,
//! baked, rendered by `paintbake render` and by headless Chromium (WebGL2 on SwiftShader)
//! through three.js and shaders/paintbake-three.js (tools/viewer/parity.mjs), compared over
//! the object's pixels.
//!
//! Needs node, Debian's chromium and `npm ci --prefix tools/viewer`, which ./scripts/test.sh
//! installs. Without them this test fails (it never skips), naming that script.

use std::path::Path;
use std::process::Command;

use paintbake::demo::{DemoOptions, write_demo};
use support::{scratch_dir, test_output_root, workspace_root};

// The library's integration-test helpers (test output folders, the workspace root).
#[path = "../../paintbake/tests/support/mod.rs"]
mod support;

const WIDTH: u32 = 256;
const HEIGHT: u32 = 256;
const EYE: &str = "0,0.55,3.2";
/// 10° around the vertical axis from the demo's side pattern view (eye 3.2 along +X).
const SIDE_EYE: &str = "3.1514,0.55,0.5557";
const AT: &str = "0,0.55,0";
const FOV: &str = "24";
const LIGHT_DIR: &str = "-0.5,-0.6,-0.6";
/// Per channel, over the object's pixels, in 8-bit sRGB steps.
const MAX_MEAN: f64 = 2.0;
const MAX_P99: u8 = 8;

/// Panics, naming ./scripts/test.sh, when a tool the test needs is missing.
fn require_tools(viewer: &Path) -> String {
    let hint = "run ./scripts/test.sh, which installs node, chromium and tools/viewer/node_modules";
    let node = std::env::var("PAINTBAKE_NODE").unwrap_or_else(|_| "node".into());
    match Command::new(&node).arg("--version").output() {
        Ok(out) if out.status.success() => {}
        _ => panic!("browser_parity needs node (`{node}` did not run); {hint}"),
    }
    let chromium =
        std::env::var("PAINTBAKE_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    assert!(
        Path::new(&chromium).exists(),
        "browser_parity needs Debian's chromium at {chromium}; {hint}"
    );
    for package in ["three", "playwright-core", "pngjs"] {
        let dir = viewer.join("node_modules").join(package);
        assert!(
            dir.join("package.json").exists(),
            "browser_parity needs {}; {hint}",
            dir.display()
        );
    }
    node
}

fn run(command: &mut Command, what: &str) {
    let output = command
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        output.status.success(),
        "{what} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

fn load_rgb(path: &Path) -> image::RgbImage {
    image::open(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .to_rgb8()
}

/// The small demo, baked once for both views.
fn baked_demo() -> std::path::PathBuf {
    let dir = scratch_dir("browser_parity");
    let scene = write_demo(&dir, &DemoOptions::small()).expect("the demo scene is written");
    let glb = dir.join("vase.glb");
    paintbake::pipeline::bake_scene(
        &scene,
        &glb,
        &Default::default(),
        &paintbake::pipeline::Quiet,
    )
    .expect("the small demo bakes");
    glb
}

/// `paintbake render` of the asset from `eye` with the test's light, plus `extra` flags.
fn cpu_render(glb: &Path, out: &Path, eye: &str, extra: &[&str]) {
    let size = format!("{WIDTH}x{HEIGHT}");
    let light = format!("directional:{LIGHT_DIR}");
    run(
        Command::new(env!("CARGO_BIN_EXE_paintbake"))
            .args([
                "render".as_ref(),
                glb.as_os_str(),
                "-o".as_ref(),
                out.as_os_str(),
            ])
            .args(["--size", &size, "--eye", eye, "--at", AT, "--fov", FOV])
            .args(["--light", &light, "--ambient", "0,0,0", "--spp", "4"])
            .args(["--background", "0,0,0"])
            .args(extra),
        "paintbake render",
    );
}

/// Renders `case` from `eye` on the CPU and in Chromium; returns the report, or the
/// report as the error (with the images written) when the limits are exceeded.
fn compare_case(
    node: &str,
    viewer: &Path,
    glb: &Path,
    case: &str,
    eye: &str,
) -> Result<String, String> {
    let dir = glb.parent().unwrap();
    let cpu_png = dir.join(format!("{case}_cpu.png"));
    cpu_render(glb, &cpu_png, eye, &[]);

    let gpu_png = dir.join(format!("{case}_gpu.png"));
    let (w, h) = (WIDTH.to_string(), HEIGHT.to_string());
    run(
        Command::new(node)
            .current_dir(viewer)
            // 2x2 ordered supersampling, the CPU's --spp 4 pattern (parity.mjs's default).
            .env("PARITY_SUPERSAMPLE", "2")
            .arg(viewer.join("parity.mjs"))
            .args([glb.as_os_str(), gpu_png.as_os_str()])
            .args([w.as_str(), h.as_str(), eye, AT, FOV, LIGHT_DIR]),
        "node tools/viewer/parity.mjs",
    );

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
        "{case}: the CPU render shows almost nothing of the vase ({count} object pixels)"
    );
    let mut report = Vec::new();
    let mut ok = true;
    for (k, channel) in diffs.iter_mut().enumerate() {
        channel.sort_unstable();
        let mean = channel.iter().map(|&v| v as f64).sum::<f64>() / channel.len() as f64;
        let p99 = channel[((channel.len() - 1) as f64 * 0.99).floor() as usize];
        let max = *channel.last().unwrap();
        ok &= mean <= MAX_MEAN && p99 <= MAX_P99;
        report.push(format!(
            "  {}: mean {mean:.3}/255 (max {MAX_MEAN}), p99 {p99}/255 (max {MAX_P99}), max {max}/255",
            ["red", "green", "blue"][k]
        ));
    }
    let report = format!("{case} over {count} object pixels:\n{}", report.join("\n"));
    if ok {
        return Ok(report);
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

#[test]
fn browser_matches_cpu_renderer() {
    let root = workspace_root();
    let viewer = root.join("tools/viewer");
    let node = require_tools(&viewer);
    let glb = baked_demo();

    // The side view: 10° from the view-dependent side pattern's eye, where eq. 4 gives it
    // weight 0.52, so the browser must blend it exactly as the CPU does. First make sure
    // the pattern really shows there (the comparison would pass without it otherwise).
    let dir = glb.parent().unwrap();
    let with_pattern = dir.join("side_check_with.png");
    let without_pattern = dir.join("side_check_without.png");
    cpu_render(&glb, &with_pattern, SIDE_EYE, &[]);
    cpu_render(
        &glb,
        &without_pattern,
        SIDE_EYE,
        &["--view-cutoff", "0.9999"],
    );
    let (a, b) = (load_rgb(&with_pattern), load_rgb(&without_pattern));
    let changed = a
        .pixels()
        .zip(b.pixels())
        .filter(|(p, q)| (0..3).any(|k| p[k].abs_diff(q[k]) > 16))
        .count();
    eprintln!("the side pattern changes {changed} pixels of the side view");
    assert!(
        changed > 500,
        "the side pattern shows in only {changed} pixels"
    );

    let mut reports = Vec::new();
    let mut failed = false;
    for (case, eye) in [("front", EYE), ("side_pattern", SIDE_EYE)] {
        match compare_case(&node, &viewer, &glb, case, eye) {
            Ok(report) => reports.push(report),
            Err(report) => {
                failed = true;
                reports.push(report);
            }
        }
    }
    let reports = reports.join("\n");
    eprintln!("browser parity:\n{reports}");
    assert!(
        !failed,
        "the browser render differs from the CPU render:\n{reports}"
    );
}
