//! `paintbake bench`: how long a bake takes, and how much of it is ray casting.
//!
//! For each atlas resolution the demo scene (or a given scene) is baked with every ray
//! logged; the same rays are then replayed through bare obvhs (no layer filters, no
//! projection, no sampling), in the same run and on the same machine state, so the
//! overhead around the ray casts is a ratio that a noisy shared machine cannot fake.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::accuracy::{Accuracy, measure};
use crate::demo::surface_colour;
use crate::error::Result;
use crate::pipeline::{JobOptions, Quiet, Timings, bake_scene, views_of};
use crate::scene::Scene;

/// One benchmark run.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRun {
    pub resolution: u32,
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
pub fn run(
    scene_path: &Path,
    resolutions: &[u32],
    demo: bool,
    work_dir: &Path,
) -> Result<Vec<BenchRun>> {
    let scene = Scene::load(scene_path)?;
    let views = views_of(&scene)?;
    let mut runs = Vec::new();
    for &resolution in resolutions {
        let options = JobOptions {
            resolution: Some(resolution),
            log_rays: true,
            ..Default::default()
        };
        let outcome = bake_scene(
            scene_path,
            &work_dir.join(format!("bench_{resolution}.glb")),
            &options,
            &Quiet,
        )?;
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
        "resolution  total_s  atlas_s  images_s  bvh_s  raster_s  bake_s  export_s      rays  raw_rays_s  bake/raw  psnr_lit_dB  coverage_seen\n",
    );
    for r in runs {
        let t = &r.timings;
        let (psnr, cov) = r
            .accuracy
            .as_ref()
            .map(|a| {
                (
                    format!("{:.2}", a.levels.last().map_or(0.0, |l| l.psnr)),
                    format!("{:.4}", a.coverage_of_seen),
                )
            })
            .unwrap_or(("-".into(), "-".into()));
        out += &format!(
            "{:>10}  {:>7.3}  {:>7.3}  {:>8.3}  {:>5.3}  {:>8.3}  {:>6.3}  {:>8.3}  {:>8}  {:>10.3}  {:>8.2}  {:>11}  {:>13}\n",
            r.resolution,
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
            cov
        );
    }
    out
}
