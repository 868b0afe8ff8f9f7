//! `paintbake bench`: how long a bake takes, and how much of it is ray casting.
//!
//! For each atlas resolution the demo scene (or a given scene) is baked with every ray
//! logged; the same rays are then replayed through bare obvhs (no layer filters, no
//! projection, no sampling), in the same run and on the same machine state, so the
//! overhead around the ray casts is a ratio that a noisy shared machine cannot fake.
//! The grid runs every resolution with every requested BVH build preset; each run's peak
//! memory comes from the caller (`peak_memory`), which resets and reads the process's
//! high-water mark around it.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::accuracy::{Accuracy, measure};
use crate::demo::surface_colour;
use crate::error::Result;
use crate::pipeline::{JobOptions, Quiet, Timings, bake_scene, views_of};
use crate::scene::Scene;
use crate::visibility::BvhPreset;

/// One benchmark run.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRun {
    pub resolution: u32,
    pub bvh: BvhPreset,
    /// Peak resident memory of the run, bytes, when the caller can measure it.
    pub peak_memory: Option<u64>,
    pub timings: Timings,
    pub rays: u64,
    /// Seconds to replay the same rays through bare obvhs.
    pub raw_ray_seconds: f64,
    /// Bake-stage seconds over raw ray seconds: the cost of everything around the rays.
    pub bake_over_raw_rays: f64,
    /// Accuracy against the demo's procedural truth (demo scene only).
    pub accuracy: Option<Accuracy>,
}

/// Bakes `scene` (written by [`crate::demo::write_demo`] when `demo` is true) at each
/// resolution into `work_dir`, measuring as described in the module doc.
/// `peak_memory` is called before a run with `true` (reset the high-water mark) and
/// after it with `false` (read it).
pub fn run(
    scene_path: &Path,
    resolutions: &[u32],
    presets: &[BvhPreset],
    demo: bool,
    work_dir: &Path,
    peak_memory: &dyn Fn(bool) -> Option<u64>,
) -> Result<Vec<BenchRun>> {
    let scene = Scene::load(scene_path)?;
    let views = views_of(&scene)?;
    let mut runs = Vec::new();
    for (&resolution, &bvh) in resolutions
        .iter()
        .flat_map(|r| presets.iter().map(move |p| (r, p)))
    {
        let mut options = JobOptions {
            resolution: Some(resolution),
            log_rays: true,
            ..Default::default()
        };
        options.bake.bvh = bvh;
        peak_memory(true);
        let outcome = bake_scene(
            scene_path,
            &work_dir.join(format!("bench_{resolution}.glb")),
            &options,
            &Quiet,
        )?;
        let peak = peak_memory(false);
        let rays = outcome.bvh.take_log();
        let start = Instant::now();
        let hits = outcome.bvh.replay(&rays);
        let raw = start.elapsed().as_secs_f64();
        // Keeps the replay from being optimised away and documents what it computed.
        std::hint::black_box(hits);
        let accuracy = demo.then(|| {
            let geometry = outcome.mesh.world();
            measure(
                &outcome.baked,
                &outcome.texels,
                &surface_colour,
                Some((&outcome.bvh, &geometry, &views)),
            )
        });
        runs.push(BenchRun {
            resolution,
            bvh,
            peak_memory: peak,
            rays: rays.len() as u64,
            raw_ray_seconds: raw,
            bake_over_raw_rays: outcome.report.timings.bake / raw.max(1e-9),
            timings: outcome.report.timings,
            accuracy,
        });
    }
    Ok(runs)
}

/// A plain-text table of runs.
pub fn table(runs: &[BenchRun]) -> String {
    let mut out = String::from(
        "resolution  bvh              total_s  atlas_s  images_s  bvh_s  raster_s  bake_s  export_s      rays  raw_rays_s  bake/raw  psnr_lit_dB  coverage_seen  peak_MiB\n",
    );
    for r in runs {
        let t = &r.timings;
        let (psnr, cov) = accuracy_cells(r, 2, 4).unwrap_or(("-".into(), "-".into()));
        out += &format!(
            "{:>10}  {:<15}  {:>7.3}  {:>7.3}  {:>8.3}  {:>5.3}  {:>8.3}  {:>6.3}  {:>8.3}  {:>8}  {:>10.3}  {:>8.2}  {:>11}  {:>13}  {:>8}\n",
            r.resolution,
            preset_name(r.bvh),
            t.total,
            t.atlas,
            t.images,
            t.bvh,
            t.rasterize,
            t.bake,
            t.export,
            r.rays,
            r.raw_ray_seconds,
            r.bake_over_raw_rays,
            psnr,
            cov,
            r.peak_memory
                .map_or("-".to_string(), |b| format!("{:.0}", b as f64 / 1048576.0))
        );
    }
    out
}

/// The lit level's PSNR and the coverage of what the views see, formatted with the given
/// decimals, for runs measured against the demo's truth.
fn accuracy_cells(
    run: &BenchRun,
    psnr_decimals: usize,
    coverage_decimals: usize,
) -> Option<(String, String)> {
    let a = run.accuracy.as_ref()?;
    Some((
        format!(
            "{:.psnr_decimals$}",
            a.levels.last().map_or(0.0, |l| l.psnr)
        ),
        format!("{:.coverage_decimals$}", a.coverage_of_seen),
    ))
}

/// The preset's name as the scene/CLI spell it.
pub fn preset_name(preset: BvhPreset) -> &'static str {
    match preset {
        BvhPreset::FastestBuild => "fastest_build",
        BvhPreset::VeryFastBuild => "very_fast_build",
        BvhPreset::FastBuild => "fast_build",
        BvhPreset::MediumBuild => "medium_build",
        BvhPreset::SlowBuild => "slow_build",
    }
}

/// The runs as CSV, one row per run (for charts and regression tracking).
pub fn csv(runs: &[BenchRun]) -> String {
    let mut out = String::from(
        "resolution,bvh,total_s,atlas_s,images_s,bvh_s,rasterize_s,bake_s,export_s,rays,raw_rays_s,bake_over_raw,psnr_lit_db,coverage_seen,peak_memory_bytes\n",
    );
    for r in runs {
        let t = &r.timings;
        let (psnr, coverage) = accuracy_cells(r, 3, 5).unwrap_or_default();
        out += &format!(
            "{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.4},{:.3},{},{},{}\n",
            r.resolution,
            preset_name(r.bvh),
            t.total,
            t.atlas,
            t.images,
            t.bvh,
            t.rasterize,
            t.bake,
            t.export,
            r.rays,
            r.raw_ray_seconds,
            r.bake_over_raw_rays,
            psnr,
            coverage,
            r.peak_memory.map_or(String::new(), |b| b.to_string())
        );
    }
    out
}
