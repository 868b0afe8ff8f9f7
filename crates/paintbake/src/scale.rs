//! The scale grid: how a bake's time and memory grow with triangles and with texels.
//!
//! Two sweeps over the demo vase at sizes the demo itself never reaches:
//! - triangles (default 1k, 10k, 100k, 1M) at one atlas resolution (default 2048²);
//! - atlas resolution (default 512² to 8192²) at one mesh (default 100k triangles);
//! - paintings (default 13 to 1000) at one mesh (default 10k triangles) and atlas
//!   (default 512²): the demo's base paintings over and over and its view painting once,
//!   so peak memory shows whether it grows with the number of paintings (the bake streams
//!   them, it should not).
//!
//! Each mesh is [`crate::demo::scale_mesh`]: the vase's shape with its own lathe UVs, so
//! no xatlas run is needed (or timed) and every resolution uses the same charts. Its scene
//! is written like the demo's ([`crate::demo::write_painted_scene`]): all demo views and
//! the side pattern, painted from that very mesh, only with smaller paintings (default
//! 512²) to keep writing the scenes quick. Writing a scene is not measured.
//!
//! What is measured, per run: one [`bake_scene`] from the scene file to a .glb in the
//! work folder, exactly as `paintbake bake` does it (parse, mesh load, atlas check,
//! paintings, BVH, rasterisation, bake with hand-painted mip chains, PNG and glTF
//! encoding, the atomic write). Its stage timings are [`Timings`]; `peak_memory` is the
//! process's resident high-water mark over the run, from the caller (reset before, read
//! after; Linux's VmHWM in the CLI), so it includes whatever the process held before the
//! run. Rays are counted by the BVH, not logged, so counting costs no memory. The growth
//! exponent of a row is log(time ratio) / log(size ratio) against the previous row of its
//! sweep: 1 means linear in triangles (or texels), 0 means independent of them.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::demo::{DemoOptions, demo_views, scale_mesh, write_painted_scene};
use crate::error::Result;
use crate::pipeline::{JobOptions, Quiet, Timings, bake_scene};
use crate::scene::UvSource;

/// What the grid runs.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleOptions {
    /// Target triangle counts of the triangle sweep.
    pub triangles: Vec<u32>,
    /// The atlas resolution of the triangle sweep.
    pub triangle_sweep_resolution: u32,
    /// Atlas resolutions of the resolution sweep.
    pub resolutions: Vec<u32>,
    /// The target triangle count of the resolution sweep's mesh.
    pub resolution_sweep_triangles: u32,
    /// Side of the square paintings, pixels.
    pub painting_size: u32,
    /// Painting counts of the paintings sweep (empty: no such sweep).
    pub paintings: Vec<usize>,
    /// The mesh and atlas resolution of the paintings sweep.
    pub paintings_sweep_triangles: u32,
    pub paintings_sweep_resolution: u32,
}

impl Default for ScaleOptions {
    fn default() -> Self {
        ScaleOptions {
            triangles: vec![1_000, 10_000, 100_000, 1_000_000],
            triangle_sweep_resolution: 2048,
            resolutions: vec![512, 1024, 2048, 4096, 8192],
            resolution_sweep_triangles: 100_000,
            painting_size: 512,
            paintings: vec![13, 100, 300, 1000],
            paintings_sweep_triangles: 10_000,
            paintings_sweep_resolution: 512,
        }
    }
}

/// Which sweep a run belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sweep {
    Triangles,
    Resolution,
    Paintings,
}

/// One run of the grid.
#[derive(Clone, Debug, Serialize)]
pub struct ScaleRun {
    pub sweep: Sweep,
    /// Triangles of the mesh as loaded.
    pub triangles: usize,
    pub vertices: usize,
    pub resolution: u32,
    /// Paintings of the scene.
    pub paintings: usize,
    /// Texels whose centre lies on the surface.
    pub surface_texels: usize,
    /// Every texel the bake computes (surface texels and their one-texel rim).
    pub baked_texels: usize,
    pub timings: Timings,
    /// Peak resident memory over the run, bytes, when the caller can measure it.
    pub peak_memory: Option<u64>,
    pub rays: u64,
    /// Total-time growth against the previous run of the same sweep (see the module doc).
    pub growth: Option<f64>,
}

/// Writes the scale scene of about `target_triangles` into `dir` (mesh.glb, paintings of
/// `painting_size`², scene.toml with the mesh's own UVs at `resolution`). Returns the
/// scene file's path.
pub fn write_scale_scene(
    dir: &Path,
    target_triangles: u32,
    resolution: u32,
    painting_size: u32,
) -> Result<PathBuf> {
    let mesh = scale_mesh(target_triangles);
    let options = DemoOptions {
        painting_size,
        resolution,
        ..Default::default()
    };
    write_painted_scene(dir, &mesh, &demo_views(), &options, UvSource::Existing)
}

/// Runs the grid in `work_dir` (one scene folder per mesh, reused by both sweeps).
/// `peak_memory` is called before a run with `true` (reset the high-water mark) and after
/// it with `false` (read it); `report` hears each run as it finishes.
pub fn run(
    options: &ScaleOptions,
    work_dir: &Path,
    peak_memory: &dyn Fn(bool) -> Option<u64>,
    report: &dyn Fn(&ScaleRun),
) -> Result<Vec<ScaleRun>> {
    let mut scenes: Vec<(u32, PathBuf)> = Vec::new();
    let mut scene_for = |triangles: u32| -> Result<PathBuf> {
        if let Some((_, path)) = scenes.iter().find(|(t, _)| *t == triangles) {
            return Ok(path.clone());
        }
        let dir = work_dir.join(format!("scale_{triangles}"));
        let path = write_scale_scene(
            &dir,
            triangles,
            options.triangle_sweep_resolution,
            options.painting_size,
        )?;
        scenes.push((triangles, path.clone()));
        Ok(path)
    };
    // (sweep, triangles, resolution, paintings; 0 paintings: the scene's own).
    let grid: Vec<(Sweep, u32, u32, usize)> = options
        .triangles
        .iter()
        .map(|&t| (Sweep::Triangles, t, options.triangle_sweep_resolution, 0))
        .chain(
            options
                .resolutions
                .iter()
                .map(|&r| (Sweep::Resolution, options.resolution_sweep_triangles, r, 0)),
        )
        .chain(options.paintings.iter().map(|&p| {
            (
                Sweep::Paintings,
                options.paintings_sweep_triangles,
                options.paintings_sweep_resolution,
                p,
            )
        }))
        .collect();
    let mut runs: Vec<ScaleRun> = Vec::new();
    for (sweep, triangles, resolution, paintings) in grid {
        let mut scene = scene_for(triangles)?;
        if paintings > 0 {
            scene = repeat_paintings(&scene, paintings)?;
        }
        let output = work_dir.join(format!("scale_{triangles}_{resolution}_{paintings}.glb"));
        // Measured as the command line bakes: colour atlases compact once finished.
        let job = JobOptions {
            resolution: Some(resolution),
            bake: crate::bake::BakeOptions {
                compact_colour: true,
                ..Default::default()
            },
            ..Default::default()
        };
        peak_memory(true);
        let outcome = bake_scene(&scene, &output, &job, &Quiet)?;
        let peak = peak_memory(false);
        let report_of = &outcome.report;
        let mut run = ScaleRun {
            sweep,
            triangles: report_of.mesh.triangles,
            vertices: report_of.mesh.vertices,
            resolution,
            paintings: outcome.report.bake.paintings.len(),
            surface_texels: outcome.baked().stats.surface_texels,
            baked_texels: outcome.texels().texels.len(),
            timings: report_of.timings.clone(),
            peak_memory: peak,
            rays: outcome.bvh.rays_cast(),
            growth: None,
        };
        drop(outcome);
        // The baked file is only written to be timed; it can be large at 8192².
        std::fs::remove_file(&output).ok();
        if let Some(previous) = runs.last().filter(|p| p.sweep == sweep) {
            run.growth = growth(previous, &run);
        }
        report(&run);
        runs.push(run);
    }
    Ok(runs)
}

/// A copy of the scene `scene` beside it with `count` paintings: its base paintings over
/// and over (renamed, the same images), and its view-dependent paintings once. A view
/// painting is an output as well as an input (its own mask and shade atlases), so
/// repeating it would measure more outputs, not more paintings streamed through one set.
fn repeat_paintings(scene: &Path, count: usize) -> Result<PathBuf> {
    use crate::scene::PaintingKind;
    let loaded = crate::scene::Scene::load(scene)?;
    let mut spec = loaded.spec.clone();
    let (base, views): (Vec<_>, Vec<_>) = std::mem::take(&mut spec.paintings)
        .into_iter()
        .partition(|p| p.kind == PaintingKind::Base);
    if base.is_empty() {
        return Err(crate::error::Error::invalid(
            scene.display().to_string(),
            "the paintings sweep repeats base paintings, and this scene has none",
        ));
    }
    let repeated = count.saturating_sub(views.len()).max(1);
    spec.paintings = (0..repeated)
        .map(|i| {
            let mut p = base[i % base.len()].clone();
            p.name = format!("{}_{}", p.name, i);
            p
        })
        .chain(views)
        .collect();
    let path = loaded.dir().join(format!("scene_{count}_paintings.toml"));
    crate::io::write_atomic(&path, spec.to_toml().as_bytes())?;
    Ok(path)
}

/// log(total time ratio) / log(size ratio) between two runs of one sweep, the size being
/// triangles, surface texels or paintings.
fn growth(previous: &ScaleRun, run: &ScaleRun) -> Option<f64> {
    let (a, b) = match run.sweep {
        Sweep::Triangles => (previous.triangles as f64, run.triangles as f64),
        Sweep::Resolution => (previous.surface_texels as f64, run.surface_texels as f64),
        Sweep::Paintings => (previous.paintings as f64, run.paintings as f64),
    };
    let (ta, tb) = (previous.timings.total, run.timings.total);
    (a > 0.0 && b > a * 1.01 && ta > 0.0 && tb > 0.0).then(|| (tb / ta).ln() / (b / a).ln())
}

/// A plain-text table of runs.
pub fn table(runs: &[ScaleRun]) -> String {
    let mut out = String::from(
        "sweep       triangles  resolution  paintings  surface_texels  total_s  mesh_s  images_s  bvh_s  raster_s  bake_s  export_s        rays  peak_MiB  growth\n",
    );
    for r in runs {
        let t = &r.timings;
        out += &format!(
            "{:<10}  {:>9}  {:>10}  {:>9}  {:>14}  {:>7.2}  {:>6.2}  {:>8.2}  {:>5.2}  {:>8.2}  {:>6.2}  {:>8.2}  {:>10}  {:>8}  {:>6}\n",
            match r.sweep {
                Sweep::Triangles => "triangles",
                Sweep::Resolution => "resolution",
                Sweep::Paintings => "paintings",
            },
            r.triangles,
            r.resolution,
            r.paintings,
            r.surface_texels,
            t.total,
            t.mesh,
            t.images,
            t.bvh,
            t.rasterize,
            t.bake,
            t.export,
            r.rays,
            r.peak_memory
                .map_or("-".to_string(), |b| format!("{:.0}", b as f64 / 1048576.0)),
            r.growth.map_or("-".to_string(), |g| format!("{g:.2}")),
        );
    }
    out
}

/// The runs as CSV, one row per run.
pub fn csv(runs: &[ScaleRun]) -> String {
    let mut out = String::from(
        "sweep,triangles,vertices,resolution,paintings,surface_texels,baked_texels,parse_s,mesh_s,atlas_s,images_s,bvh_s,rasterize_s,bake_s,export_s,total_s,rays,peak_memory_bytes,growth\n",
    );
    for r in runs {
        let t = &r.timings;
        out += &format!(
            "{},{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{}\n",
            match r.sweep {
                Sweep::Triangles => "triangles",
                Sweep::Resolution => "resolution",
                Sweep::Paintings => "paintings",
            },
            r.triangles,
            r.vertices,
            r.resolution,
            r.paintings,
            r.surface_texels,
            r.baked_texels,
            t.parse,
            t.mesh,
            t.atlas,
            t.images,
            t.bvh,
            t.rasterize,
            t.bake,
            t.export,
            t.total,
            r.rays,
            r.peak_memory.map_or(String::new(), |b| b.to_string()),
            r.growth.map_or(String::new(), |g| format!("{g:.3}")),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_grid_produces_sane_rows() {
        let dir = std::env::temp_dir().join(format!("paintbake-scale-test-{}", std::process::id()));
        let options = ScaleOptions {
            triangles: vec![1_000],
            triangle_sweep_resolution: 128,
            resolutions: vec![64, 128],
            resolution_sweep_triangles: 1_000,
            painting_size: 64,
            paintings: vec![26],
            paintings_sweep_triangles: 1_000,
            paintings_sweep_resolution: 64,
        };
        let calls = std::cell::Cell::new(0);
        let peak = |reset: bool| {
            calls.set(calls.get() + 1);
            (!reset).then_some(1u64 << 20)
        };
        let runs = run(&options, &dir, &peak, &|_| {}).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        assert_eq!(runs.len(), 4);
        assert_eq!(calls.get(), 8, "reset and read around every run");
        assert_eq!(runs[3].sweep, Sweep::Paintings);
        assert_eq!(runs[3].paintings, 26, "the demo's thirteen paintings twice");
        for r in &runs {
            assert!((800..=1200).contains(&r.triangles), "{r:?}");
            assert!(r.surface_texels > 0 && r.baked_texels >= r.surface_texels);
            assert!(r.rays > 0);
            assert!(r.timings.total >= r.timings.bake && r.timings.bake > 0.0);
            assert_eq!(r.peak_memory, Some(1 << 20));
        }
        assert_eq!(runs[0].sweep, Sweep::Triangles);
        assert_eq!(runs[0].growth, None);
        assert!(runs[1].sweep == Sweep::Resolution && runs[1].growth.is_none());
        assert!(
            runs[2].growth.is_some(),
            "the second resolution has a growth"
        );
        // Four times the texels at 128² than at 64² (the charts are the same).
        let ratio = runs[2].surface_texels as f64 / runs[1].surface_texels as f64;
        assert!((3.5..4.5).contains(&ratio), "texel ratio {ratio}");
        let text = table(&runs);
        assert_eq!(text.lines().count(), 5);
        assert_eq!(csv(&runs).lines().count(), 5);
    }
}
