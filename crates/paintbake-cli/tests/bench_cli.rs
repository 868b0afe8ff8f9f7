//! `paintbake bench` through the real binary on a small demo scene: one CSV row per
//! variant of the sweep, a chart PNG, and the baseline measured for every run.

use std::process::Command;

use paintbake::demo::{DemoOptions, write_demo};
use paintbake_tests::paths::scratch_dir;

#[test]
fn bench_writes_a_row_per_variant_and_a_chart() {
    let dir = scratch_dir("bench_cli");
    let options = DemoOptions {
        painting_size: 96,
        resolution: 64,
        segments: 24,
        far_level: None,
        side_pattern: false,
    };
    let scene = write_demo(&dir.join("scene"), &options).unwrap();
    let paintings = std::fs::read_to_string(&scene)
        .unwrap()
        .matches("[[painting]]")
        .count() as u64;
    let (csv, chart) = (dir.join("bench.csv"), dir.join("bench.png"));
    let output = Command::new(env!("CARGO_BIN_EXE_paintbake"))
        .args(["bench", scene.to_str().unwrap(), "--resolutions", "64,128"])
        .args(["--samples", "1,4", "--filters", "bilinear,nearest"])
        .args([
            "--visibility",
            "depth_prepass,ray_cast",
            "--bvh",
            "medium_build",
        ])
        .arg("--csv")
        .arg(&csv)
        .arg("--chart")
        .arg(&chart)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "bench failed: {}{}",
        stdout,
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // Per resolution: default, 4 samples, nearest, ray casts.
    assert_eq!(rows.len(), 8, "{text}");
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    // Each row says which build of the resampling loops it timed: the AVX2 one where the
    // CPU has AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    let wide =
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    let wide = false;
    let instructions = if wide { "avx2+fma" } else { "portable" };
    for row in &rows {
        assert_eq!(row[column("tile_instructions")], instructions, "{row:?}");
        let bake: f64 = row[column("bake_s")].parse().unwrap();
        let baseline: f64 = row[column("baseline_s")].parse().unwrap();
        let ratio: f64 = row[column("bake_over_baseline")].parse().unwrap();
        assert!(bake > 0.0 && baseline > 0.0);
        assert!((ratio - bake / baseline).abs() <= 0.01 * ratio, "{row:?}");
        let texels: u64 = row[column("surface_texels")].parse().unwrap();
        let baseline_rays: u64 = row[column("baseline_rays")].parse().unwrap();
        assert_eq!(
            baseline_rays,
            texels * paintings,
            "one ray per texel per painting"
        );
    }
    // The ray-cast reference casts far more rays than the pre-pass.
    let rays = |label: &str, res: &str| -> u64 {
        rows.iter()
            .find(|r| r[column("label")] == label && r[0] == res)
            .unwrap()[column("rays")]
        .parse()
        .unwrap()
    };
    assert!(rays("ray_cast", "128") > 4 * rays("default", "128"));
    let png = image::open(&chart).expect("the chart decodes").to_rgb8();
    assert_eq!((png.width(), png.height()), (1600, 700));
    assert!(stdout.contains("atlas generated once"));
}
