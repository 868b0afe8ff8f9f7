//! The bake job from files to files: the IO edge around the pure core.
//!
//! `Scene file -> Scene -> Mesh -> atlas -> TexelGeometry -> bake -> export`, timing each
//! stage for the report (DESIGN "Data flow of a bake"). Nothing is written until every
//! stage has succeeded, and every write is atomic.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::atlas::{AtlasReport, TexelGeometry};
use crate::bake::{BakeOptions, BakeStats, Baked};
use crate::bake::{PaintingSource, PaintingSummary};
use crate::baker::{BakeSettings, MaterialBake, bake_document_from, painting_role};
use crate::camera::Camera;
use crate::document::{Document, file_reader};
use crate::error::{Error, Result};
use crate::export;
use crate::io::write_all_atomic;
use crate::mesh::{Mesh, MeshStats, WorldGeometry, gltf_load};
use crate::painting::PaintingImages;
use crate::scene::{Scene, camera_projection};
use crate::visibility::{SceneBvh, View};

/// What the caller asks of a bake beyond the scene file.
#[derive(Clone, Debug, Default)]
pub struct JobOptions {
    /// Overrides `atlas.resolution`.
    pub resolution: Option<u32>,
    /// Chooses the resolution from the paintings' pixel density instead
    /// ([`suggest_resolution`]; `--resolution auto`). Wins over `resolution`.
    pub auto_resolution: bool,
    /// Folder for every atlas as EXR and PNG plus the coverage image.
    pub exr_dir: Option<PathBuf>,
    /// Where to write the JSON report.
    pub report: Option<PathBuf>,
    /// Folder for every atlas as a KTX2 file (Basis Universal UASTC) with its full mip
    /// chain, named by material and role (for engines that wire textures by file name).
    pub ktx2_dir: Option<PathBuf>,
    /// Whether the asset itself references KTX2 textures through `KHR_texture_basisu`
    /// (`--ktx2`, `--ktx2-only`).
    pub ktx2: export::basisu::Ktx2Mode,
    /// Add `VRMC_materials_mtoon` to every painted material (`--mtoon`).
    pub mtoon: bool,
    pub bake: BakeOptions,
    /// The memory the bake may use, bytes (`--max-memory`); `None`: what the machine
    /// has available ([`crate::limits::available_memory`]).
    pub max_memory: Option<u64>,
    /// Write the `--exr` and `--ktx2` folders even when paintbake did not write them
    /// before, or their files were changed since (`--force`).
    pub force: bool,
    /// Refuse a bake that covers no texel (an error naming what to check) instead of
    /// writing it with a warning. The command line sets it: there such a bake is a
    /// silent, useless success; library callers (tests of what cannot be seen) read the
    /// warning in the report.
    pub refuse_empty: bool,
}

/// Seconds spent in each stage.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    pub parse: f64,
    pub mesh: f64,
    pub atlas: f64,
    pub images: f64,
    pub bvh: f64,
    pub rasterize: f64,
    pub bake: f64,
    /// Core-seconds of the bake stage (all threads; 0 where the platform does not tell).
    pub bake_cpu: f64,
    pub export: f64,
    pub total: f64,
}

/// The JSON report (SPEC "Output"): coverage, texels per painting, mesh checks, timings.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub scene: PathBuf,
    pub output: PathBuf,
    pub resolution: u32,
    /// How `--resolution auto` chose `resolution`, when it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resolution_suggestion: Option<ResolutionSuggestion>,
    pub shade_levels: Vec<f32>,
    pub mesh: MeshStats,
    pub atlas: AtlasReport,
    /// Summed over the painted materials.
    pub bake: BakeStats,
    /// Per painted material.
    pub materials: Vec<MaterialReport>,
    /// Per KTX2 texture (`--ktx2`): sizes and PSNR against the PNG.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ktx2: Vec<export::basisu::Ktx2Report>,
    /// Per painted material (`--mtoon`): the fitted MToon factors and their error.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mtoon: Vec<export::mtoon::MtoonFit>,
    pub timings: Timings,
    pub warnings: Vec<String>,
}

/// One painted material's figures.
#[derive(Clone, Debug, Serialize)]
pub struct MaterialReport {
    pub name: String,
    pub bake: BakeStats,
}

/// Everything a bake produced, for callers that inspect it (tests, benchmarks).
pub struct Outcome {
    pub report: Report,
    /// The mesh after the atlas step, and its world geometry.
    pub mesh: Mesh,
    pub geometry: WorldGeometry,
    /// Per painted material: its atlas, texels and bake.
    pub materials: Vec<MaterialBake>,
    pub bvh: SceneBvh,
}

impl Outcome {
    /// The first painted material's bake (the only one for meshes without materials).
    pub fn baked(&self) -> &Baked {
        &self.materials[0].baked
    }

    /// The first painted material's texels (made again on first use, see
    /// [`MaterialBake::texels`]).
    pub fn texels(&self) -> &TexelGeometry {
        self.materials[0].texels(&self.geometry)
    }

    /// The painted material called `name`.
    pub fn material(&self, name: &str) -> Option<&MaterialBake> {
        self.materials.iter().find(|m| m.atlas.name == name)
    }
}

/// Progress callbacks for long stages; the CLI draws bars, libraries pass [`Quiet`].
pub trait Progress: Sync {
    fn stage(&self, _name: &str, _steps: u64) {}
    fn step(&self, _what: &str) {}
    fn done(&self) {}
}

/// No progress output.
pub struct Quiet;
impl Progress for Quiet {}

/// Bakes `scene_path` into `output` (.glb, or .gltf + files beside it).
pub fn bake_scene(
    scene_path: &Path,
    output: &Path,
    options: &JobOptions,
    progress: &dyn Progress,
) -> Result<Outcome> {
    let total = Instant::now();
    let mut timings = Timings::default();

    let t = Instant::now();
    let (scene, mut warnings) = painted_only(Scene::load(scene_path)?)?;
    let resolution = options.resolution.unwrap_or(scene.spec.atlas.resolution);
    if !(16..=crate::scene::MAX_RESOLUTION).contains(&resolution) {
        return Err(Error::invalid(
            "resolution",
            format!(
                "{resolution} is outside 16..={}",
                crate::scene::MAX_RESOLUTION
            ),
        ));
    }
    let extension = output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(extension.as_deref(), Some("glb") | Some("gltf")) {
        return Err(Error::invalid(
            output.display().to_string(),
            "the output must end in .glb or .gltf",
        ));
    }
    timings.parse = t.elapsed().as_secs_f64();

    // What is written is checked before anything is baked: a folder or pipe as the
    // output, and folders paintbake does not own, are refused now and not after minutes.
    crate::io::check_writable_path(output)?;
    if let Some(report) = &options.report {
        crate::io::check_writable_path(report)?;
    }
    let exr_folder = options
        .exr_dir
        .as_deref()
        .map(|d| crate::io::OwnedFolder::open(d, "--exr", options.force))
        .transpose()?;
    let ktx2_folder = options
        .ktx2_dir
        .as_deref()
        .map(|d| crate::io::OwnedFolder::open(d, "--ktx2", options.force))
        .transpose()?;

    let t = Instant::now();
    let document = Document::load(&scene.mesh_path)?;
    crate::limits::check_triangles(&document)?;
    timings.mesh = t.elapsed().as_secs_f64();
    let inputs = input_files(&scene, &document);
    let mut early: Vec<PathBuf> = vec![output.to_path_buf()];
    early.extend(options.report.clone());
    early.extend(side_files(output));
    check_outputs(&early, &inputs)?;

    // The memory the bake will need, from image headers and accessor counts, before any
    // painting is decoded or atlas allocated.
    let painting_pixels = crate::painting::check_painting_sizes(&scene)?;
    if !options.auto_resolution {
        let what = if options.resolution.is_some() {
            "--resolution".to_string()
        } else {
            format!("{}: atlas.resolution", scene.file.display())
        };
        crate::limits::check_bake_memory(
            &bake_size(&scene, &document, resolution, painting_pixels),
            options.max_memory,
            &what,
        )?;
    }

    // The paintings are streamed through the bake ([`crate::bake::stream`]): only their
    // image headers are read here, for the views' sizes and the mip warnings.
    let t = Instant::now();
    let headers = painting_headers(&scene)?;
    let header_seconds = t.elapsed().as_secs_f64();

    let suggestion = if options.auto_resolution {
        let (mesh, _) = gltf_load::from_document(&document)?;
        let sizes: Vec<(u32, u32)> = headers.iter().map(|h| h.size).collect();
        Some(suggest_resolution(&scene, &mesh, &sizes))
    } else {
        None
    };
    let resolution = suggestion.map_or(resolution, |s| s.resolution);
    if options.auto_resolution {
        crate::limits::check_bake_memory(
            &bake_size(&scene, &document, resolution, painting_pixels),
            options.max_memory,
            "--resolution auto",
        )?;
    }

    let sizes: Vec<(u32, u32)> = headers.iter().map(|h| h.size).collect();
    let views = build_views(&scene, &sizes)?;
    warnings.extend(mip_warnings(&scene, &headers, resolution));
    let source = FilePaintings::new(&scene, views);
    let mut settings = BakeSettings::from_scene(&scene, resolution, &options.bake);
    // The weight atlas is a diagnostic of the `--exr` folder alone, and compact colour
    // atlases serve PNGs alone: EXR, KTX2's mip chains and MToon's fit read floats.
    settings.bake.weight_atlas = exr_folder.is_some();
    settings.bake.compact_colour &= exr_folder.is_none()
        && ktx2_folder.is_none()
        && options.ktx2 == export::basisu::Ktx2Mode::Off
        && !options.mtoon;
    progress.stage("baking", 0);
    let baked = bake_document_from(&document, &source, &settings, &|stage| progress.step(stage))
        .map_err(|e| scene_context(&scene, e))?;
    progress.done();
    timings.images = header_seconds + baked.times.images;
    warnings.extend(source.transparent_warnings());
    if let Err(empty) = check_coverage(&scene, &baked, &warnings) {
        if options.refuse_empty {
            return Err(empty);
        }
        warnings.push(format!("nothing was painted: {empty}"));
    }
    warnings.extend(baked.warnings.iter().cloned());
    timings.bvh = baked.times.bvh;
    timings.atlas = baked.times.atlas;
    timings.rasterize = baked.times.rasterize;
    timings.bake = baked.times.visibility + baked.times.bake;
    timings.bake_cpu = baked.times.bake_cpu;

    let t = Instant::now();
    let mut edited = baked.edited.clone();
    let mut mtoon = Vec::new();
    if options.mtoon {
        for material in &baked.materials {
            let fit = export::mtoon::fit(&material.atlas.name, &material.baked);
            let index = export::basisu::material_index(&edited.json, &material.atlas)?;
            export::mtoon::attach(&mut edited.json, index, &fit)?;
            mtoon.push(fit);
        }
    }
    let ktx2 = if options.ktx2 != export::basisu::Ktx2Mode::Off || ktx2_folder.is_some() {
        let mut jobs = Vec::new();
        for material in &baked.materials {
            for job in export::basisu::jobs(&edited.json, material)? {
                jobs.push((material.atlas.name.clone(), job));
            }
        }
        let png_bytes = |texture: usize| -> usize {
            let source = edited.json["textures"][texture]["source"].as_u64();
            edited
                .new_images
                .iter()
                .find(|i| Some(i.index as u64) == source)
                .map_or(0, |i| i.bytes.len())
        };
        export::basisu::encode_jobs(jobs, &png_bytes)?
    } else {
        Vec::new()
    };
    export::basisu::attach(&mut edited, &ktx2, options.ktx2)?;
    let mut files =
        crate::export::package::files(edited, &document, output, &mut file_reader(&document.path))?;
    if let Some(folder) = &exr_folder {
        let mut written = Vec::new();
        for material in &baked.materials {
            written.extend(exr_files(
                &folder.dir,
                &material.atlas.name,
                &material.baked,
            )?);
        }
        folder.check(&written.iter().map(|(p, _)| p.as_path()).collect::<Vec<_>>())?;
        written.push(folder.manifest(&written));
        files.extend(written);
    }
    if let Some(folder) = &ktx2_folder {
        let mut written: Vec<(PathBuf, Vec<u8>)> = ktx2
            .iter()
            .map(|e| (folder.dir.join(&e.file), e.bytes.clone()))
            .collect();
        folder.check(&written.iter().map(|(p, _)| p.as_path()).collect::<Vec<_>>())?;
        written.push(folder.manifest(&written));
        files.extend(written);
    }
    timings.export = baked.times.export + t.elapsed().as_secs_f64();
    timings.total = total.elapsed().as_secs_f64();

    let report = Report {
        scene: scene_path.to_path_buf(),
        output: output.to_path_buf(),
        resolution,
        resolution_suggestion: suggestion,
        shade_levels: baked
            .materials
            .first()
            .map(|m| m.baked.levels.iter().map(|l| l.shade).collect())
            .unwrap_or_default(),
        mesh: baked.mesh_stats.clone(),
        atlas: baked.atlas.clone(),
        bake: baked.total_stats(),
        materials: baked
            .materials
            .iter()
            .map(|m| MaterialReport {
                name: m.atlas.name.clone(),
                bake: m.baked.stats.clone(),
            })
            .collect(),
        ktx2: ktx2.into_iter().map(|e| e.report).collect(),
        mtoon,
        timings,
        warnings,
    };
    if let Some(path) = &options.report {
        files.push((
            path.clone(),
            serde_json::to_vec_pretty(&report).expect("reports serialise"),
        ));
    }
    let outputs: Vec<PathBuf> = files.iter().map(|(p, _)| p.clone()).collect();
    check_outputs(&outputs, &inputs)?;
    write_all_atomic(&files)?;
    Ok(Outcome {
        report,
        mesh: baked.mesh,
        geometry: baked.geometry,
        materials: baked.materials,
        bvh: baked.bvh,
    })
}

/// The scene as the artist has painted it: what `paintbake template` wrote and nobody
/// changed since (by the templates' manifest) is not paint. An untouched mask is the
/// automatic mask it depicts, so the painting uses the automatic mask itself (exact, not an
/// 8-bit picture of it); an untouched shade image is left out of its painting, and a
/// painting with no painted shade image is left out of the bake, with a warning naming
/// it. Scenes without a manifest are taken as they are.
pub fn painted_only(mut scene: Scene) -> Result<(Scene, Vec<String>)> {
    use crate::workflow::manifest::{FileState, Manifest, key_of};
    let manifest = Manifest::load(scene.dir())?;
    let mut warnings = Vec::new();
    if manifest.files.is_empty() {
        return Ok((scene, warnings));
    }
    let dir = scene.dir().to_path_buf();
    let untouched = |relative: &str| -> bool {
        let bytes = std::fs::read(dir.join(relative)).ok();
        manifest.state(&key_of(relative), bytes.as_deref()) == FileState::Untouched
    };
    let mut kept = Vec::new();
    for mut painting in std::mem::take(&mut scene.spec.paintings) {
        if painting.mask.as_deref().is_some_and(untouched) {
            painting.mask = None;
        }
        let (painted, templates): (Vec<_>, Vec<_>) = painting
            .shades
            .iter()
            .cloned()
            .partition(|s| !untouched(&s.image));
        if painted.is_empty() {
            warnings.push(format!(
                "painting '{}' is still its template ({}); it is left out of the bake: paint it, or remove it from the scene",
                painting.name,
                templates.iter().map(|s| s.image.as_str()).collect::<Vec<_>>().join(", ")
            ));
            continue;
        }
        for t in &templates {
            warnings.push(format!(
                "painting '{}': {} is still its template; that shade value is left out of the painting",
                painting.name, t.image
            ));
        }
        painting
            .mips
            .retain(|m| painted.iter().any(|s| s.value == m.value));
        painting.shades = painted;
        kept.push(painting);
    }
    scene.spec.paintings = kept;
    if !scene
        .spec
        .paintings
        .iter()
        .any(|p| p.kind == crate::scene::PaintingKind::Base)
    {
        return Err(Error::Scene {
            file: scene.file.clone(),
            painting: None,
            field: "painting".into(),
            message: "no base painting is painted yet: every one is still the template `paintbake template` wrote".into(),
        });
    }
    Ok((scene, warnings))
}

/// Errors about scene-level settings from the façade name the scene file; atlas errors
/// name the mesh they are about.
fn scene_context(scene: &Scene, error: Error) -> Error {
    match error {
        Error::Invalid { what, message } if what.starts_with("atlas.") => Error::Scene {
            file: scene.file.clone(),
            painting: None,
            field: what,
            message,
        },
        Error::Atlas { message } => Error::Mesh {
            file: scene.mesh_path.clone(),
            message: format!("atlas: {message}"),
        },
        other => other,
    }
}

/// What decides the bake's memory, for [`crate::limits::check_bake_memory`]: per painted
/// material one atlas per base shade value, per view painting its levels and mask, and
/// four derived atlases.
fn bake_size(
    scene: &Scene,
    document: &Document,
    resolution: u32,
    painting_pixels: u64,
) -> crate::limits::BakeSize {
    use crate::scene::PaintingKind;
    let mut base: Vec<f32> = Vec::new();
    let (mut view_shades, mut view_masks) = (0u64, 0u64);
    let (mut bump, mut shininess) = (false, false);
    for p in &scene.spec.paintings {
        match p.kind {
            PaintingKind::Base => {
                for s in &p.shades {
                    if !base.contains(&s.value) {
                        base.push(s.value);
                    }
                }
                bump |= p.bump.is_some();
                shininess |= p.shininess.is_some();
            }
            PaintingKind::View => {
                view_shades += p.shades.len() as u64;
                view_masks += 1;
            }
        }
    }
    let in_file = document.root.materials.len().max(1) as u64;
    let materials = scene
        .spec
        .atlas
        .materials
        .as_ref()
        .map_or(in_file, |m| (m.len() as u64).clamp(1, in_file));
    crate::limits::BakeSize {
        resolution,
        materials,
        // The normal map is a colour atlas; its height atlas, like shininess, one channel.
        colour_layers: base.len() as u64 + view_shades + bump as u64,
        scalar_layers: 2 + view_masks + bump as u64 + shininess as u64,
        painting_pixels,
        triangles: crate::limits::document_triangles(document),
    }
}

/// Refuses a bake that covers no texel at all: writing it would be a silent, useless
/// success. The message says what usually causes it.
fn check_coverage(
    scene: &Scene,
    baked: &crate::baker::BakeOutput,
    warnings: &[String],
) -> Result<()> {
    let stats = baked.total_stats();
    if stats.coverage > 0.0 {
        return Ok(());
    }
    let mesh = &baked.mesh_stats;
    let g = &baked.geometry;
    let uv_area: f32 = g
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| g.uvs[i as usize]);
            0.5 * (b - a).perp_dot(c - a).abs()
        })
        .sum();
    let mut message = format!(
        "the bake covers no texel of the atlas (coverage 0%), so nothing would be painted; \
         check that the cameras look at the mesh, that the paintings are not transparent, \
         and that the mesh has area and UVs ({} triangles, {} of them degenerate)",
        mesh.triangles, mesh.degenerate_triangles
    );
    if uv_area.is_nan() || uv_area <= 0.0 {
        message.push_str(
            "; its UVs have no area (every triangle's UVs collapse to a point or a line): fix them, or set atlas.uv = \"xatlas\" to generate new ones",
        );
    }
    for warning in warnings {
        message.push_str("; ");
        message.push_str(warning);
    }
    Err(Error::Scene {
        file: scene.file.clone(),
        painting: None,
        field: "painting".into(),
        message,
    })
}

/// Every file a bake reads: the scene, the mesh and the files its URIs name, and every
/// painting image.
pub fn input_files(scene: &Scene, document: &Document) -> Vec<PathBuf> {
    let mut inputs = vec![scene.file.clone(), scene.mesh_path.clone()];
    inputs.extend(document.external_files());
    for p in &scene.spec.paintings {
        let images = p
            .shades
            .iter()
            .map(|s| &s.image)
            .chain(p.mask.iter())
            .chain(p.bump.iter())
            .chain(p.shininess.iter())
            .chain(p.mips.iter().map(|m| &m.image));
        inputs.extend(images.map(|i| scene.resolve(i)));
    }
    inputs
}

/// The files a .gltf output will be written with that are known before the bake: its
/// `.bin` beside it (the baked images' names depend on the bake and are checked after
/// it). A .glb has none.
fn side_files(output: &Path) -> Vec<PathBuf> {
    let gltf = output
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf"));
    let stem = output
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("paintbake");
    if !gltf {
        return Vec::new();
    }
    vec![output.with_file_name(format!("{stem}.bin"))]
}

/// Refuses to write over an input: an output that is (by device and inode, through any
/// link) one of the inputs, or two outputs that are one file.
pub fn check_outputs(outputs: &[PathBuf], inputs: &[PathBuf]) -> Result<()> {
    let identity = |p: &Path| -> Option<(u64, u64)> {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
    };
    let absolute =
        |p: &Path| -> PathBuf { std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()) };
    let input_ids: Vec<(PathBuf, Option<(u64, u64)>)> =
        inputs.iter().map(|p| (absolute(p), identity(p))).collect();
    let mut seen: Vec<PathBuf> = Vec::new();
    for output in outputs {
        let path = absolute(output);
        if let Some(id) = identity(output)
            && let Some((input, _)) = input_ids.iter().find(|(_, i)| *i == Some(id))
        {
            return Err(Error::invalid(
                output.display().to_string(),
                format!(
                    "this output would replace the input {}; choose another output path",
                    input.display()
                ),
            ));
        }
        if let Some((input, _)) = input_ids.iter().find(|(p, _)| *p == path) {
            return Err(Error::invalid(
                output.display().to_string(),
                format!(
                    "this output would replace the input {}; choose another output path",
                    input.display()
                ),
            ));
        }
        if seen.contains(&path) {
            return Err(Error::invalid(
                output.display().to_string(),
                "two outputs of this bake would be the same file",
            ));
        }
        seen.push(path);
    }
    Ok(())
}

/// Every atlas of one material as EXR (linear) and PNG in `dir`, named
/// `<material>_shade_D`, `<material>_view_NAME_...`, plus shininess, height, normal,
/// coverage and the summed weight. The files are listed first and encoded in parallel:
/// one after another they were a third of the demo's export time.
fn exr_files(dir: &Path, material: &str, baked: &Baked) -> Result<Vec<(PathBuf, Vec<u8>)>> {
    let res = baked.resolution;
    let material = file_safe(material);
    let grey = crate::imaging::grey_texels;
    let mut jobs: Vec<(String, SideFile)> = Vec::new();
    for level in &baked.levels {
        let stem = format!("{material}_shade_{:.3}", level.shade);
        jobs.push((format!("{stem}.exr"), SideFile::ExrColour(&level.texels)));
        jobs.push((format!("{stem}.png"), SideFile::Srgb(&level.texels)));
    }
    if let Some(shininess) = &baked.shininess {
        jobs.push((
            format!("{material}_shininess.png"),
            SideFile::Grey(shininess),
        ));
    }
    for view in &baked.views {
        let stem = format!("{material}_view_{}", file_safe(&view.name));
        jobs.push((format!("{stem}_mask.png"), SideFile::Grey(&view.mask)));
        for level in &view.levels {
            let level_stem = format!("{stem}_shade_{:.3}", level.shade);
            jobs.push((
                format!("{level_stem}.exr"),
                SideFile::ExrColour(&level.texels),
            ));
            jobs.push((format!("{level_stem}.png"), SideFile::Srgb(&level.texels)));
        }
    }
    let height = baked.height.as_deref().map(grey);
    if let Some(height) = &height {
        jobs.push((format!("{material}_height.exr"), SideFile::Exr(height)));
    }
    if let Some(normals) = &baked.normals {
        jobs.push((format!("{material}_normal.png"), SideFile::Linear(normals)));
    }
    let coverage = export::coverage_values(baked);
    jobs.push((
        format!("{material}_coverage.png"),
        SideFile::Grey(&coverage),
    ));
    let weight = baked.weight.as_deref().map(grey);
    if let Some(weight) = &weight {
        jobs.push((format!("{material}_weight.exr"), SideFile::Exr(weight)));
    }
    jobs.into_par_iter()
        .with_max_len(1)
        .map(|(name, file)| Ok((dir.join(name), file.encode(res)?)))
        .collect()
}

/// One file of [`exr_files`]: what it holds and how it is encoded. The PNGs are copies to
/// look at beside the linear EXR masters, not what ships, so they are compressed fast
/// (`export::PngCompression`).
enum SideFile<'a> {
    Exr(&'a [glam::Vec4]),
    /// A colour atlas, written with its alpha of 1.
    ExrColour(&'a crate::bake::ColourTexels),
    Srgb(&'a crate::bake::ColourTexels),
    Linear(&'a [glam::Vec4]),
    Grey(&'a [f32]),
}

impl SideFile<'_> {
    fn encode(&self, res: u32) -> Result<Vec<u8>> {
        let fast = export::PngCompression::Fast;
        match self {
            SideFile::Exr(texels) => export::encode_exr(texels, res, res),
            SideFile::ExrColour(texels) => export::encode_exr(&texels.linear(), res, res),
            SideFile::Srgb(texels) => {
                export::encode_png_rgb8_with(&texels.srgb8(res as usize), res, res, fast)
            }
            SideFile::Linear(texels) => export::encode_png_linear(texels, res, res),
            SideFile::Grey(values) => export::encode_png_grey_with(values, res, res, fast),
        }
    }
}

/// A painting name as a file-name part: letters, digits, '-' and '_' kept, the rest '_'.
fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// An atlas resolution chosen from what the paintings hold.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ResolutionSuggestion {
    pub resolution: u32,
    /// The finest base painting's pixel size at its at point, scene units.
    pub pixel_size: f32,
    pub surface_area: f32,
    /// The fraction of the atlas the charts are expected to fill: measured from existing
    /// UVs, 0.5 for xatlas (docs/uv-unwrapping.md measured 47-53%).
    pub utilization: f32,
}

/// The atlas resolution at which one texel is about the size of the finest base
/// painting's pixel (at the painting's at point): texels = area / (pixel² × utilisation),
/// rounded up to a power of two in 64..=8192. Finer atlases store nothing the paintings
/// hold; coarser ones lose painted detail.
pub fn suggest_resolution(
    scene: &Scene,
    mesh: &Mesh,
    sizes: &[(u32, u32)],
) -> ResolutionSuggestion {
    let geometry = mesh.world();
    let area_of = |t: &[u32; 3], p: &dyn Fn(u32) -> glam::Vec3| {
        let [a, b, c] = t.map(p);
        0.5 * (b - a).cross(c - a).length()
    };
    let surface_area: f32 = geometry
        .triangles
        .iter()
        .map(|t| area_of(t, &|i| geometry.positions[i as usize]))
        .sum();
    let utilization = if mesh.has_uvs() && scene.spec.atlas.uv != crate::scene::UvSource::Xatlas {
        let uv_area: f32 = geometry
            .triangles
            .iter()
            .map(|t| area_of(t, &|i| geometry.uvs[i as usize].extend(0.0)))
            .sum();
        uv_area.clamp(0.05, 1.0)
    } else {
        0.5
    };
    let pixel_size = scene
        .spec
        .paintings
        .iter()
        .zip(sizes)
        .filter(|(p, _)| p.kind == crate::scene::PaintingKind::Base)
        .map(|(p, &(_, height))| {
            let c = &p.camera;
            let visible_height = match (c.ortho_height, c.fov_y_deg) {
                (Some(h), _) => h,
                (None, fov) => {
                    let distance = (glam::Vec3::from(c.eye) - glam::Vec3::from(c.at)).length();
                    2.0 * distance * (fov.unwrap_or(30.0).to_radians() * 0.5).tan()
                }
            };
            visible_height / height.max(1) as f32
        })
        .fold(f32::INFINITY, f32::min);
    let texels = surface_area / (pixel_size * pixel_size * utilization);
    let side = texels.sqrt();
    let resolution = if side.is_finite() {
        (side.ceil() as u32).clamp(64, 8192).next_power_of_two()
    } else {
        scene.spec.atlas.resolution
    };
    ResolutionSuggestion {
        resolution,
        pixel_size,
        surface_area,
        utilization,
    }
}

/// Warnings about hand-painted mip levels: gaps between hand-painted levels of one shade
/// value (the levels in between derive from the one above), images whose size is not the
/// painting's size halved that many times (they are resampled anyway), and levels beyond
/// the atlas's chain (ignored).
fn mip_warnings(scene: &Scene, headers: &[PaintingHeader], resolution: u32) -> Vec<String> {
    let mut warnings = Vec::new();
    let levels = crate::mips::level_count(resolution);
    for (spec, header) in scene.spec.paintings.iter().zip(headers) {
        let (width, height) = header.size;
        for (j, (level, value, image)) in header.mips.iter().enumerate() {
            if *level >= levels {
                warnings.push(format!(
                    "painting '{}': mips[{j}]: level {level} is beyond the {resolution}² atlas's last level {}; it is ignored",
                    spec.name,
                    levels - 1
                ));
                continue;
            }
            let expected = (
                crate::mips::level_size(width, *level),
                crate::mips::level_size(height, *level),
            );
            if *image != expected {
                warnings.push(format!(
                    "painting '{}': mips[{j}]: level {level} is {}x{}, not {}x{} (the painting's size halved {level} times); it is resampled",
                    spec.name, image.0, image.1, expected.0, expected.1
                ));
            }
            let hand_painted = |l: u32| {
                header
                    .mips
                    .iter()
                    .any(|(ml, mv, _)| *ml == l && *mv == *value)
            };
            let below = *level > 1 && !hand_painted(level - 1);
            let painted_above = header
                .mips
                .iter()
                .any(|(l, v, _)| *v == *value && *l < *level);
            if below && painted_above {
                warnings.push(format!(
                    "painting '{}': mips[{j}]: hand-painted level {level} of shade {value} skips level {}; the levels in between derive from the hand-painted level above",
                    spec.name,
                    level - 1
                ));
            }
        }
    }
    warnings
}

/// What a painting's image headers say: the size of its largest shade image, and each
/// hand-painted mip level's (level, shade value, size), in the scene's order.
struct PaintingHeader {
    size: (u32, u32),
    mips: Vec<(u32, f32, (u32, u32))>,
}

/// Pixels a header may claim before the painting is loaded whole to check it: beyond this
/// the decoder's own limits decide (a header can claim a gigapixel over a few bytes), so
/// the bake never sizes buffers from an unchecked header.
const HEADER_TRUSTED_PIXELS: u64 = 1 << 26;

/// The headers of every painting's images. Where a header cannot be read, or claims more
/// than [`HEADER_TRUSTED_PIXELS`], the painting is loaded whole instead, so that its error
/// (or its true size) is the one loading reports.
fn painting_headers(scene: &Scene) -> Result<Vec<PaintingHeader>> {
    (0..scene.spec.paintings.len())
        .into_par_iter()
        .map(|i| {
            let spec = &scene.spec.paintings[i];
            let dims = |file: &str| {
                image::image_dimensions(scene.resolve(file))
                    .ok()
                    .filter(|&(w, h)| w as u64 * h as u64 <= HEADER_TRUSTED_PIXELS)
            };
            let shade_sizes: Option<Vec<(u32, u32)>> =
                spec.shades.iter().map(|s| dims(&s.image)).collect();
            let mip_sizes: Option<Vec<(u32, u32)>> =
                spec.mips.iter().map(|m| dims(&m.image)).collect();
            match (shade_sizes, mip_sizes) {
                (Some(shades), Some(mips)) => {
                    let mut size = (0, 0);
                    // In u64: image headers may claim sizes whose product overflows u32.
                    for s in shades {
                        if s.0 as u64 * s.1 as u64 > size.0 as u64 * size.1 as u64 {
                            size = s;
                        }
                    }
                    Ok(PaintingHeader {
                        size,
                        mips: spec
                            .mips
                            .iter()
                            .zip(mips)
                            .map(|(m, d)| (m.level, m.value, d))
                            .collect(),
                    })
                }
                _ => {
                    let images = PaintingImages::load(scene, i)?;
                    Ok(PaintingHeader {
                        size: images.size(),
                        mips: images
                            .mips
                            .iter()
                            .map(|(l, v, image)| (*l, *v, (image.width, image.height)))
                            .collect(),
                    })
                }
            }
        })
        .collect()
}

/// A scene's paintings read from their files when the bake asks for them.
struct FilePaintings<'a> {
    scene: &'a Scene,
    summaries: Vec<PaintingSummary>,
    /// The paintings found transparent in every shade image (alpha 0 everywhere) as they
    /// were loaded: they paint nothing, which is almost always an export mistake.
    transparent: std::sync::Mutex<std::collections::BTreeSet<usize>>,
}

impl<'a> FilePaintings<'a> {
    fn new(scene: &'a Scene, views: Vec<View>) -> Self {
        let summaries = scene
            .spec
            .paintings
            .iter()
            .zip(views)
            .enumerate()
            .map(|(i, (spec, view))| {
                let mut shades: Vec<f32> = spec.shades.iter().map(|s| s.value).collect();
                shades.sort_by(f32::total_cmp);
                PaintingSummary {
                    name: spec.name.clone(),
                    role: painting_role(scene, i),
                    view,
                    shades,
                    has_shininess: spec.shininess.is_some(),
                    has_bump: spec.bump.is_some(),
                    first_hand_painted_level: spec.mips.iter().map(|m| m.level).min(),
                }
            })
            .collect();
        FilePaintings {
            scene,
            summaries,
            transparent: Default::default(),
        }
    }

    /// A warning for each painting the bake found transparent everywhere, in scene order.
    fn transparent_warnings(&self) -> Vec<String> {
        let found = self
            .transparent
            .lock()
            .map(|t| t.clone())
            .unwrap_or_default();
        found
            .into_iter()
            .map(|i| {
                format!(
                    "painting '{}' is fully transparent in every shade image (alpha 0 everywhere), so it paints nothing: re-export its images with their alpha, or remove it",
                    self.scene.spec.paintings[i].name
                )
            })
            .collect()
    }
}

impl PaintingSource for FilePaintings<'_> {
    fn summaries(&self) -> &[PaintingSummary] {
        &self.summaries
    }

    fn load(&self, index: usize) -> Result<std::borrow::Cow<'_, PaintingImages>> {
        let images = PaintingImages::load(self.scene, index)?;
        let transparent = images
            .shades
            .iter()
            .all(|(_, image)| image.pixels.iter().all(|p| p.w == 0.0));
        if transparent && let Ok(mut found) = self.transparent.lock() {
            found.insert(index);
        }
        Ok(std::borrow::Cow::Owned(images))
    }
}

/// The views of a scene's paintings, given each painting's image size.
pub fn build_views(scene: &Scene, sizes: &[(u32, u32)]) -> Result<Vec<View>> {
    let mut views = Vec::new();
    for (i, (spec, &(width, height))) in scene.spec.paintings.iter().zip(sizes).enumerate() {
        let projection = camera_projection(&spec.camera).map_err(|(field, message)| {
            scene.painting_error(i, &format!("camera.{field}"), message)
        })?;
        let camera = Camera::new(
            spec.camera.eye.into(),
            spec.camera.at.into(),
            spec.camera.up.into(),
            projection,
            width as f32 / height as f32,
        )
        .ok_or_else(|| scene.painting_error(i, "camera", "the camera cannot be built"))?;
        views.push(View {
            camera,
            width,
            height,
            layer: spec.layer,
            occlusion: spec.occlusion,
        });
    }
    Ok(views)
}

/// The views of a scene's paintings, reading only the image headers for their sizes.
pub fn views_of(scene: &Scene) -> Result<Vec<View>> {
    let mut sizes = Vec::new();
    for (i, spec) in scene.spec.paintings.iter().enumerate() {
        let mut best = (0, 0);
        for (j, shade) in spec.shades.iter().enumerate() {
            let path = scene.resolve(&shade.image);
            let size = image::image_dimensions(&path).map_err(|e| {
                scene.painting_error(i, &format!("shades[{j}].image"), e.to_string())
            })?;
            // In u64: image headers may claim sizes whose product overflows u32.
            if size.0 as u64 * size.1 as u64 > best.0 as u64 * best.1 as u64 {
                best = size;
            }
        }
        sizes.push(best);
    }
    build_views(scene, &sizes)
}
