//! `paintbake bench`: how long a bake takes against how accurate it is, and against the
//! plainest way to get its visibility.
//!
//! The grid bakes the demo scene (or a given scene) with variations of the settings that
//! trade speed for accuracy: atlas resolution, samples per texel, painting filter,
//! visibility method and BVH build preset. Each run's atlases are compared with the demo's
//! procedural truth (PSNR of the lit level, coverage of what the views see). The baseline,
//! measured in the same run on the same machine state so that a shared machine's noise
//! cancels, is casting one occlusion ray from every painting's eye to every texel through
//! bare obvhs (`SceneBvh::rays_to_every_texel`): a bake/baseline ratio below 1 means the
//! whole bake stage, resampling and blending included, costs less than that visibility
//! alone would. The atlas is generated once, at the grid's smallest resolution, and reused
//! by every run (as `paintbake init` caches it for artists), so runs time the bake and not
//! xatlas. Each run's peak memory comes from the caller (`peak_memory`), which resets and
//! reads the process's high-water mark around it.
//!
//! Wall times on a shared machine move with whatever else runs; core-seconds (all
//! threads, [`crate::bake::process_cpu_seconds`]) of the bake stage and of the baseline
//! move much less, so each run also reports the bake's core-nanoseconds per surface
//! texel per painting and the bake/baseline ratio of core-seconds.
//!
//! With a peer ([`Peer::Blender`]), each resolution's default bake is also done by
//! Blender 4.5's own means, Cycles EMIT bakes of every painting projected from its
//! camera (tools/bpy/peer_bake.py, one bake per painting and shade plus one for the
//! painting's weight), in the same run on the same atlas, and both are measured against
//! the truth over the texels both cover.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::accuracy::{Accuracy, measure_with_seen, seen_by_any};
use crate::bake::BakeOptions;
use crate::demo::surface_colour;
use crate::error::{Error, Result};
use crate::pipeline::{JobOptions, Quiet, Timings, bake_scene, views_of};
use crate::sampling::PaintingFilter;
use crate::scene::Scene;
use crate::visibility::{BvhPreset, VisibilityMethod};

/// The settings one run varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Variant {
    pub resolution: u32,
    pub samples_per_texel: u32,
    pub filter: PaintingFilter,
    pub visibility: VisibilityMethod,
    pub bvh: BvhPreset,
}

impl Variant {
    /// The defaults at `resolution`.
    pub fn default_at(resolution: u32) -> Self {
        let d = BakeOptions::default();
        Variant {
            resolution,
            samples_per_texel: d.samples_per_texel(),
            filter: d.filter,
            visibility: d.visibility,
            bvh: d.bvh,
        }
    }

    /// Whether this is the default setting (at any resolution).
    pub fn is_default(&self) -> bool {
        *self == Variant::default_at(self.resolution)
    }

    /// A short label naming what differs from the defaults ("default" when nothing does).
    pub fn label(&self) -> String {
        let d = Variant::default_at(self.resolution);
        let mut parts = Vec::new();
        if self.samples_per_texel != d.samples_per_texel {
            parts.push(format!("{} samples", self.samples_per_texel));
        }
        if self.filter != d.filter {
            parts.push(self.filter.name().to_string());
        }
        if self.visibility != d.visibility {
            parts.push(visibility_name(self.visibility).to_string());
        }
        if self.bvh != d.bvh {
            parts.push(preset_name(self.bvh).to_string());
        }
        if parts.is_empty() {
            "default".into()
        } else {
            parts.join(" + ")
        }
    }

    fn options(&self) -> BakeOptions {
        BakeOptions {
            bvh: self.bvh,
            filter: self.filter,
            visibility: self.visibility,
            samples_per_edge: if self.samples_per_texel >= 4 { 2 } else { 1 },
            ..BakeOptions::default()
        }
    }
}

/// What the grid varies. `sweep` varies one setting at a time from the defaults at every
/// resolution; otherwise every combination runs.
#[derive(Clone, Debug)]
pub struct Grid {
    pub resolutions: Vec<u32>,
    pub samples_per_texel: Vec<u32>,
    pub filters: Vec<PaintingFilter>,
    pub visibility: Vec<VisibilityMethod>,
    pub presets: Vec<BvhPreset>,
    pub sweep: bool,
    /// Another tool doing the same job, timed beside each resolution's default bake.
    pub peer: Option<Peer>,
}

/// A peer of `paintbake bench`: another tool's way to bake the same paintings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Peer {
    /// Blender 4.5's Cycles EMIT bakes, driven through its Python module (bpy).
    Blender,
}

/// The peer's run at one resolution, beside paintbake's default bake of it.
#[derive(Clone, Debug, Serialize)]
pub struct PeerRun {
    pub peer: Peer,
    pub resolution: u32,
    /// Seconds in the peer's bakes alone (what its user waits for), and their number.
    pub bake_seconds: f64,
    pub bakes: u32,
    /// The peer's whole run (interpreter start, import, materials, bakes, blending).
    pub total_seconds: f64,
    /// paintbake's bake stage in the same run.
    pub paintbake_seconds: f64,
    /// `bake_seconds / paintbake_seconds`.
    pub speedup: f64,
    /// Lit-level PSNR against the truth over the interior texels both cover.
    pub peer_psnr: f64,
    pub paintbake_psnr: f64,
    /// The texels that comparison is over, and each tool's covered share of the surface.
    pub common_texels: usize,
    pub peer_coverage: f64,
    pub paintbake_coverage: f64,
}

impl Grid {
    /// The variants to run, defaults first at each resolution, without repeats.
    pub fn variants(&self) -> Vec<Variant> {
        let mut out: Vec<Variant> = Vec::new();
        let mut push = |v: Variant| {
            if !out.contains(&v) {
                out.push(v);
            }
        };
        for &resolution in &self.resolutions {
            let base = Variant::default_at(resolution);
            if self.sweep {
                push(base);
                for &samples_per_texel in &self.samples_per_texel {
                    push(Variant {
                        samples_per_texel,
                        ..base
                    });
                }
                for &filter in &self.filters {
                    push(Variant { filter, ..base });
                }
                for &visibility in &self.visibility {
                    push(Variant { visibility, ..base });
                }
                for &bvh in &self.presets {
                    push(Variant { bvh, ..base });
                }
            } else {
                for &samples_per_texel in &self.samples_per_texel {
                    for &filter in &self.filters {
                        for &visibility in &self.visibility {
                            for &bvh in &self.presets {
                                push(Variant {
                                    resolution,
                                    samples_per_texel,
                                    filter,
                                    visibility,
                                    bvh,
                                });
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// One benchmark run.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRun {
    pub variant: Variant,
    pub label: String,
    pub triangles: usize,
    /// Texels on the surface (interior and rim) at this resolution.
    pub surface_texels: usize,
    /// Peak resident memory of the run, bytes, when the caller can measure it.
    pub peak_memory: Option<u64>,
    pub timings: Timings,
    /// Rays the bake cast (visibility rays and, for ray-cast first-hit buffers, pixels).
    pub rays: u64,
    /// Rays of the baseline: one per texel per painting.
    pub baseline_rays: u64,
    /// Seconds of the baseline at this resolution (measured once per resolution).
    pub baseline_seconds: f64,
    /// Bake-stage seconds over baseline seconds.
    pub bake_over_baseline: f64,
    /// Paintings of the scene.
    pub paintings: usize,
    /// Core-seconds of the bake stage and of the baseline, and their ratio.
    pub bake_cpu_seconds: f64,
    pub baseline_cpu_seconds: f64,
    pub cpu_bake_over_baseline: f64,
    /// Bake-stage core-nanoseconds per surface texel per painting.
    pub core_ns_per_texel_painting: f64,
    /// The build of the resampling loops that ran ([`crate::bake::BakeStats::tile_instructions`]).
    pub tile_instructions: &'static str,
    /// The peer's run beside this one (default settings only, when a peer is asked for).
    pub peer: Option<PeerRun>,
    /// Accuracy against the demo's procedural truth (demo scene only).
    pub accuracy: Option<Accuracy>,
}

/// Runs `grid` on `scene_path` (the demo, with its procedural truth, when `demo` is true),
/// writing scratch files into `work_dir`. `peak_memory` is called before a run with `true`
/// (reset the high-water mark) and after it with `false` (read it); `on_run` after each run.
pub fn run(
    scene_path: &Path,
    grid: &Grid,
    demo: bool,
    work_dir: &Path,
    peak_memory: &dyn Fn(bool) -> Option<u64>,
    on_run: &dyn Fn(&BenchRun),
) -> Result<(Vec<BenchRun>, f64)> {
    let variants = grid.variants();
    let smallest = variants.iter().map(|v| v.resolution).min().unwrap_or(1024);
    let (cached_scene, atlas_seconds) = cache_atlas(scene_path, smallest, work_dir)?;
    let scene = Scene::load(&cached_scene)?;
    let views = views_of(&scene)?;
    let mut runs: Vec<BenchRun> = Vec::new();
    // Per resolution: the baseline's seconds and rays, and the views' seen texels (the
    // atlas is the same for every variant at one resolution).
    let mut baselines: Vec<(u32, f64, u64, f64)> = Vec::new();
    let mut seen_sets: Vec<(u32, Vec<bool>)> = Vec::new();
    for variant in variants {
        let options = JobOptions {
            resolution: Some(variant.resolution),
            bake: variant.options(),
            ..Default::default()
        };
        peak_memory(true);
        let outcome = bake_scene(
            &cached_scene,
            &work_dir.join(format!("bench_{}.glb", variant.resolution)),
            &options,
            &Quiet,
        )?;
        let peak = peak_memory(false);
        let (_, baseline_seconds, baseline_rays, baseline_cpu) =
            match baselines.iter().find(|b| b.0 == variant.resolution) {
                Some(b) => *b,
                None => {
                    let start = Instant::now();
                    let cpu = crate::bake::process_cpu_seconds();
                    let hits = outcome
                        .bvh
                        .rays_to_every_texel(&outcome.texels().texels, &views);
                    let seconds = start.elapsed().as_secs_f64();
                    let cpu = cpu
                        .zip(crate::bake::process_cpu_seconds())
                        .map_or(0.0, |(a, b)| b - a);
                    std::hint::black_box(hits);
                    let rays = (outcome.texels().texels.len() * views.len()) as u64;
                    baselines.push((variant.resolution, seconds, rays, cpu));
                    (variant.resolution, seconds, rays, cpu)
                }
            };
        let geometry = outcome.mesh.world();
        let accuracy = demo.then(|| {
            if !seen_sets.iter().any(|(r, _)| *r == variant.resolution) {
                let seen = seen_by_any(&outcome.bvh, &geometry, outcome.texels(), &views);
                seen_sets.push((variant.resolution, seen));
            }
            let seen = seen_sets
                .iter()
                .find(|(r, _)| *r == variant.resolution)
                .map(|(_, s)| s.as_slice());
            measure_with_seen(outcome.baked(), outcome.texels(), &surface_colour, seen)
        });
        let peer = match grid.peer {
            Some(Peer::Blender) if variant.is_default() && demo => Some(blender_peer(
                &scene,
                &outcome,
                &work_dir.join(format!("bench_{}.glb", variant.resolution)),
                work_dir,
                seen_sets
                    .iter()
                    .find(|(r, _)| *r == variant.resolution)
                    .map(|(_, s)| s.as_slice()),
            )?),
            _ => None,
        };
        let surface = outcome.report.bake.surface_texels.max(1);
        let paintings = scene.spec.paintings.len();
        let bake_cpu = outcome.report.timings.bake_cpu;
        let run = BenchRun {
            variant,
            label: variant.label(),
            paintings,
            bake_cpu_seconds: bake_cpu,
            baseline_cpu_seconds: baseline_cpu,
            cpu_bake_over_baseline: bake_cpu / baseline_cpu.max(1e-9),
            core_ns_per_texel_painting: bake_cpu * 1e9 / (surface as f64 * paintings.max(1) as f64),
            tile_instructions: outcome.report.bake.tile_instructions,
            peer,
            triangles: geometry.triangles.len(),
            surface_texels: outcome.texels().texels.len(),
            peak_memory: peak,
            rays: outcome.report.bake.rays_cast,
            baseline_rays,
            baseline_seconds,
            bake_over_baseline: outcome.report.timings.bake / baseline_seconds.max(1e-9),
            timings: outcome.report.timings,
            accuracy,
        };
        on_run(&run);
        runs.push(run);
    }
    Ok((runs, atlas_seconds))
}

/// The peer script, written into the work folder so the bench runs wherever the binary is.
const PEER_SCRIPT: &str = include_str!("../../../tools/bpy/peer_bake.py");

/// The Python interpreter that has Blender's module: `PYTHON`, or `python3`.
fn python() -> String {
    std::env::var("PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Whether `python()` can import bpy, or the message telling how to get it.
pub fn check_blender() -> Result<()> {
    let ok = std::process::Command::new(python())
        .args(["-c", "import bpy"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(
            "--peer blender",
            format!(
                "Blender's Python module (bpy 4.5) is not importable by '{}'; install it with `bash scripts/install_bpy.sh`",
                python()
            ),
        ))
    }
}

/// Runs the Blender peer on the baked file `baked_file` of `outcome` (its mesh carries the
/// atlas UVs), reads its atlases back and measures both bakes over the texels both cover.
fn blender_peer(
    scene: &Scene,
    outcome: &crate::pipeline::Outcome,
    baked_file: &Path,
    work_dir: &Path,
    seen: Option<&[bool]>,
) -> Result<PeerRun> {
    check_blender()?;
    let material = &outcome.materials[0];
    let resolution = material.baked.resolution;
    let views = views_of(scene)?;
    let paintings: Vec<serde_json::Value> = scene
        .spec
        .paintings
        .iter()
        .zip(&views)
        .filter(|(p, _)| p.kind == crate::scene::PaintingKind::Base)
        .map(|(p, v)| {
            serde_json::json!({
                "name": p.name,
                "eye": p.camera.eye,
                "at": p.camera.at,
                "up": p.camera.up,
                "fov_y_deg": p.camera.fov_y_deg,
                "ortho_height": p.camera.ortho_height,
                "width": v.width,
                "height": v.height,
                "shades": p.shades.iter().map(|s| serde_json::json!({
                    "value": s.value,
                    "image": scene.resolve(&s.image),
                })).collect::<Vec<_>>(),
                "mask": p.mask.as_ref().map(|m| scene.resolve(m)),
            })
        })
        .collect();
    let levels: Vec<f32> = material.baked.levels.iter().map(|l| l.shade).collect();
    let out = work_dir.join(format!("peer_{resolution}"));
    let job = serde_json::json!({
        "mesh": std::path::absolute(baked_file).unwrap_or_else(|_| baked_file.to_path_buf()),
        "texcoord": material.atlas.texcoord,
        "resolution": resolution,
        "margin": scene.spec.atlas.padding,
        "max_angle_deg": scene.spec.shading.max_angle_deg,
        "levels": levels,
        "paintings": paintings,
        "threads": rayon::current_num_threads(),
        "out": out,
    });
    let job_path = work_dir.join(format!("peer_{resolution}.json"));
    crate::io::write_atomic(&job_path, job.to_string().as_bytes())?;
    let script = work_dir.join("peer_bake.py");
    crate::io::write_atomic(&script, PEER_SCRIPT.as_bytes())?;
    let start = Instant::now();
    let output = std::process::Command::new(python())
        .arg(&script)
        .arg(&job_path)
        .output()
        .map_err(|e| Error::io(&script, e))?;
    let total_seconds = start.elapsed().as_secs_f64();
    if !output.status.success() {
        return Err(Error::invalid(
            "--peer blender",
            format!(
                "the Blender peer failed: {}",
                String::from_utf8_lossy(&output.stderr)
                    .lines()
                    .rev()
                    .take(5)
                    .collect::<Vec<_>>()
                    .join(" | ")
            ),
        ));
    }
    let report_path = out.join("peer.json");
    let report: serde_json::Value = serde_json::from_slice(
        &std::fs::read(&report_path).map_err(|e| Error::io(&report_path, e))?,
    )
    .map_err(|e| Error::invalid(report_path.display().to_string(), e.to_string()))?;
    // The peer's atlases as a bake, so the same accuracy measure applies.
    let size = (resolution * resolution) as usize;
    let mut peer_levels = Vec::new();
    let mut peer_covered = vec![false; size];
    for (i, &shade) in levels.iter().enumerate() {
        let path = out.join(format!("peer_level_{i}.f32"));
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        if bytes.len() != size * 16 {
            return Err(Error::invalid(
                path.display().to_string(),
                "the peer's atlas has the wrong size",
            ));
        }
        let texels: Vec<glam::Vec4> = bytes
            .chunks_exact(16)
            .map(|c| {
                let f = |k: usize| {
                    f32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]])
                };
                glam::Vec4::new(f(0), f(1), f(2), f(3))
            })
            .collect();
        for (c, t) in peer_covered.iter_mut().zip(&texels) {
            *c |= t.w > 1e-4;
        }
        peer_levels.push(crate::bake::ShadeAtlas {
            shade,
            texels: crate::bake::ColourTexels::Linear(
                texels.iter().map(|t| t.truncate()).collect(),
            ),
            mips: Vec::new(),
        });
    }
    let peer_baked = crate::bake::Baked {
        resolution,
        levels: peer_levels,
        shininess: None,
        height: None,
        normals: None,
        views: Vec::new(),
        weight: None,
        covered: peer_covered,
        // The peer bakes onto the same atlas.
        surface: material.baked.surface.clone(),
        stats: Default::default(),
    };
    let texels = material.texels(&outcome.geometry);
    let at = |t: &crate::atlas::Texel| t.atlas_index(resolution);
    let common: Vec<bool> = texels
        .texels
        .iter()
        .enumerate()
        .map(|(i, t)| {
            material.baked.covered[at(t)] && peer_baked.covered[at(t)] && seen.is_none_or(|s| s[i])
        })
        .collect();
    let lit = |a: &Accuracy| a.levels.last().map_or(0.0, |l| l.psnr);
    let peer_accuracy =
        crate::accuracy::measure_where(&peer_baked, texels, &surface_colour, &common);
    let ours = crate::accuracy::measure_where(&material.baked, texels, &surface_colour, &common);
    let interior = texels.texels.iter().filter(|t| t.interior).count().max(1) as f64;
    let coverage = |b: &crate::bake::Baked| {
        texels
            .texels
            .iter()
            .filter(|t| t.interior && b.covered[at(t)])
            .count() as f64
            / interior
    };
    let bake_seconds = report["bake_seconds"].as_f64().unwrap_or(0.0);
    let paintbake_seconds = outcome.report.timings.bake;
    Ok(PeerRun {
        peer: Peer::Blender,
        resolution,
        bake_seconds,
        bakes: report["bakes"].as_u64().unwrap_or(0) as u32,
        total_seconds,
        paintbake_seconds,
        speedup: bake_seconds / paintbake_seconds.max(1e-9),
        peer_psnr: lit(&peer_accuracy),
        paintbake_psnr: lit(&ours),
        common_texels: peer_accuracy.seen_texels,
        peer_coverage: coverage(&peer_baked),
        paintbake_coverage: coverage(&material.baked),
    })
}

/// The peer runs as CSV.
pub fn peer_csv(runs: &[BenchRun]) -> String {
    let mut out = String::from(
        "peer,resolution,peer_bake_s,peer_bakes,peer_total_s,paintbake_bake_s,speedup,peer_psnr_lit_db,paintbake_psnr_lit_db,common_texels,peer_coverage,paintbake_coverage\n",
    );
    for p in runs.iter().filter_map(|r| r.peer.as_ref()) {
        out += &format!(
            "blender,{},{:.4},{},{:.4},{:.4},{:.2},{:.3},{:.3},{},{:.4},{:.4}\n",
            p.resolution,
            p.bake_seconds,
            p.bakes,
            p.total_seconds,
            p.paintbake_seconds,
            p.speedup,
            p.peer_psnr,
            p.paintbake_psnr,
            p.common_texels,
            p.peer_coverage,
            p.paintbake_coverage
        );
    }
    out
}

/// The peer runs as a plain-text table.
pub fn peer_table(runs: &[BenchRun]) -> String {
    let mut out = format!(
        "{:>6}  {:>12}  {:>6}  {:>12}  {:>8}  {:>13}  {:>19}  {:>14}\n",
        "res",
        "blender_s",
        "bakes",
        "paintbake_s",
        "speedup",
        "blender_dB",
        "paintbake_dB",
        "common_texels"
    );
    for p in runs.iter().filter_map(|r| r.peer.as_ref()) {
        out += &format!(
            "{:>6}  {:>12.3}  {:>6}  {:>12.3}  {:>7.1}x  {:>13.2}  {:>19.2}  {:>14}\n",
            p.resolution,
            p.bake_seconds,
            p.bakes,
            p.paintbake_seconds,
            p.speedup,
            p.peer_psnr,
            p.paintbake_psnr,
            p.common_texels
        );
    }
    out
}

/// Generates the scene's atlas once at `resolution` (unless its mesh has usable UVs) and
/// writes a copy of the scene whose mesh carries those UVs; returns it and the seconds the
/// atlas took.
fn cache_atlas(scene_path: &Path, resolution: u32, work_dir: &Path) -> Result<(PathBuf, f64)> {
    let scene = Scene::load(scene_path)?;
    let document = crate::document::Document::load(&scene.mesh_path)?;
    let (mut mesh, _) = crate::mesh::gltf_load::from_document(&document)?;
    let start = Instant::now();
    let keys = crate::atlas::material_keys(&mesh);
    crate::atlas::prepare(
        &mut mesh,
        Some(&document),
        &keys,
        &crate::atlas::AtlasOptions {
            source: scene.spec.atlas.uv,
            resolution,
            padding: scene.spec.atlas.padding,
            cache: None,
            progress: None,
        },
    )?;
    let seconds = start.elapsed().as_secs_f64();
    // Beside the scene, so that its relative image paths still resolve.
    let dir = scene.dir().to_path_buf();
    let mesh_path = dir.join("bench_mesh_with_uvs.glb");
    crate::io::write_atomic(&mesh_path, &crate::export::mesh_glb(&mesh)?)?;
    let mut spec = scene.spec.clone();
    spec.mesh = "bench_mesh_with_uvs.glb".into();
    let cached = dir.join("bench_scene.toml");
    crate::io::write_atomic(&cached, spec.to_toml().as_bytes())?;
    if !work_dir.exists() {
        std::fs::create_dir_all(work_dir).map_err(|e| Error::io(work_dir, e))?;
    }
    Ok((cached, seconds))
}

/// Linux's peak resident set size (VmHWM) for [`run`]'s `peak_memory`: `reset` writes 5
/// to /proc/self/clear_refs (and returns `None`); otherwise the high-water mark in bytes.
/// `None` where /proc does not offer it.
pub fn peak_memory(reset: bool) -> Option<u64> {
    if reset {
        std::fs::write("/proc/self/clear_refs", "5").ok()?;
        return None;
    }
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The header of [`table`].
pub fn table_header() -> String {
    format!(
        "{:>6}  {:<34}  {:>7}  {:>7}  {:>8}  {:>8}  {:>7}  {:>7}  {:>10}  {:>8}  {:>10}  {:>7}  {:>11}  {:>9}  {:>8}\n",
        "res",
        "variant",
        "bake_s",
        "bake_cs",
        "ns/t/p",
        "cpu_ratio",
        "total_s",
        "rays",
        "baseline_s",
        "ratio",
        "texels",
        "psnr_dB",
        "coverage_%",
        "export_s",
        "peak_MiB"
    )
}

/// One line of the plain-text table.
pub fn table_row(r: &BenchRun) -> String {
    let t = &r.timings;
    let (psnr, cov) = accuracy_cells(r, 2, 3).unwrap_or(("-".into(), "-".into()));
    format!(
        "{:>6}  {:<34}  {:>7.3}  {:>8.3}  {:>7.0}  {:>7.3}  {:>7.3}  {:>8}  {:>10.3}  {:>8.3}  {:>10}  {:>7}  {:>11}  {:>9.3}  {:>8}\n",
        r.variant.resolution,
        r.label,
        t.bake,
        r.bake_cpu_seconds,
        r.core_ns_per_texel_painting,
        r.cpu_bake_over_baseline,
        t.total,
        r.rays,
        r.baseline_seconds,
        r.bake_over_baseline,
        r.surface_texels,
        psnr,
        cov,
        t.export,
        r.peak_memory
            .map_or("-".to_string(), |b| format!("{:.0}", b as f64 / 1048576.0))
    )
}

/// A plain-text table of runs.
pub fn table(runs: &[BenchRun]) -> String {
    let mut out = table_header();
    for r in runs {
        out += &table_row(r);
    }
    out
}

/// The lit level's PSNR and the coverage of what the views see (in %), formatted with
/// the given decimals, for runs measured against the demo's truth.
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
        format!("{:.coverage_decimals$}", 100.0 * a.coverage_of_seen),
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

/// The visibility method's name as the CLI spells it.
pub fn visibility_name(method: VisibilityMethod) -> &'static str {
    match method {
        VisibilityMethod::RayCast => "ray_cast",
        VisibilityMethod::DepthPrepass => "depth_prepass",
    }
}

/// The runs as CSV, one row per run (for charts and regression tracking).
pub fn csv(runs: &[BenchRun]) -> String {
    let mut out = String::from(
        "resolution,samples_per_texel,filter,visibility,bvh,label,triangles,surface_texels,total_s,images_s,bvh_s,rasterize_s,bake_s,export_s,rays,baseline_rays,baseline_s,bake_over_baseline,psnr_lit_db,coverage_seen_percent,peak_memory_bytes,paintings,bake_cpu_s,baseline_cpu_s,cpu_bake_over_baseline,core_ns_per_texel_painting,tile_instructions\n",
    );
    for r in runs {
        let t = &r.timings;
        let v = &r.variant;
        let (psnr, coverage) = accuracy_cells(r, 3, 4).unwrap_or_default();
        out += &format!(
            "{},{},{},{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{:.6},{:.4},{},{},{},{},{:.3},{:.3},{:.4},{:.1},{}\n",
            v.resolution,
            v.samples_per_texel,
            v.filter.name(),
            visibility_name(v.visibility),
            preset_name(v.bvh),
            r.label,
            r.triangles,
            r.surface_texels,
            t.total,
            t.images,
            t.bvh,
            t.rasterize,
            t.bake,
            t.export,
            r.rays,
            r.baseline_rays,
            r.baseline_seconds,
            r.bake_over_baseline,
            psnr,
            coverage,
            r.peak_memory.map_or(String::new(), |b| b.to_string()),
            r.paintings,
            r.bake_cpu_seconds,
            r.baseline_cpu_seconds,
            r.cpu_bake_over_baseline,
            r.core_ns_per_texel_painting,
            r.tile_instructions
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sweep_varies_one_setting_at_a_time_without_repeats() {
        let grid = Grid {
            resolutions: vec![512, 1024],
            samples_per_texel: vec![1, 4],
            filters: PaintingFilter::ALL.to_vec(),
            visibility: vec![VisibilityMethod::RayCast, VisibilityMethod::DepthPrepass],
            presets: vec![BvhPreset::MediumBuild, BvhPreset::FastestBuild],
            sweep: true,
            peer: None,
        };
        let variants = grid.variants();
        // Per resolution: default, 4 samples, nearest, footprint, ray casts, fastest build.
        assert_eq!(variants.len(), 12);
        assert!(variants[0].is_default() && variants[6].is_default());
        assert_eq!(variants[1].label(), "4 samples");
        assert_eq!(variants[5].label(), "fastest_build");
        let full = Grid {
            sweep: false,
            ..grid
        };
        assert_eq!(full.variants().len(), 2 * 2 * 3 * 2 * 2);
    }
}
