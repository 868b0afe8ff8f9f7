//! `paintbake init`: from the artist's mesh to a scene with views and templates.

use std::path::{Component, Path, PathBuf};
use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use crate::atlas::{self, TexelGeometry};
use crate::document::Document;
use crate::error::{Error, Result};
use crate::io::write_all_atomic;
use crate::pipeline::Progress;
use crate::scene::{
    AtlasSection, CameraSpec, PaintingSpec, Scene, SceneFile, ShadeSpec, ShadingSection, UvSource,
};
use crate::visibility::{BvhPreset, SceneBvh};

use super::manifest::Manifest;
use super::surface::Surface;
use super::template::TemplateOptions;
use super::topology::Topology;
use super::views::{ChosenView, ViewOptions, choose_views};

use super::files::*;
use super::templates::{TemplateJob, TemplateOutcome, stage_templates};
use super::workspace::{Workspace, read_optional, sheet_mesh};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Occlusion {
    /// Off for plant-like meshes ([`Topology::plant_like`]), on otherwise.
    #[default]
    Auto,
    On,
    Off,
}

/// What `init` does, with documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct InitOptions {
    /// How views are chosen (default [`ViewOptions::default`]: six base views, up to four
    /// layer-1 views).
    pub views: ViewOptions,
    /// The shade values every painting gets an image for (default 0 and 1, the paper's
    /// "one dark and one light").
    pub shades: Vec<f32>,
    /// Side of the square painting images, pixels (default 768).
    pub painting_size: u32,
    /// Atlas resolution written into the scene and used for unwrapping (default 1024).
    pub resolution: u32,
    /// Gutter texels between charts (default 4).
    pub padding: u32,
    /// Whether the paintings use occlusion culling (default [`Occlusion::Auto`]).
    pub occlusion: Occlusion,
    /// Atlas resolution of the surface samples the views are scored on (default 256:
    /// about 40,000 samples on a typical atlas, enough to tell views apart).
    pub sample_resolution: u32,
    /// Replace an existing scene.toml (default false). Images the artist changed are
    /// kept all the same.
    pub force: bool,
    pub template: TemplateOptions,
}

impl Default for InitOptions {
    fn default() -> Self {
        InitOptions {
            views: ViewOptions::default(),
            shades: vec![0.0, 1.0],
            painting_size: 768,
            resolution: 1024,
            padding: 4,
            occlusion: Occlusion::Auto,
            sample_resolution: 256,
            force: false,
            template: TemplateOptions::default(),
        }
    }
}

/// What `init` did.
#[derive(Clone, Debug, Serialize)]
pub struct InitOutcome {
    pub scene: PathBuf,
    /// The mesh as the scene names it.
    pub mesh: String,
    /// Whether some material's atlas had to be generated (xatlas).
    pub unwrapped: bool,
    /// Per material, how its atlas was decided.
    pub atlases: Vec<atlas::MaterialAtlas>,
    pub topology: Topology,
    pub occlusion: bool,
    /// Share of the surface area that no ray from outside reaches.
    pub unreachable: f64,
    pub views: Vec<InitView>,
    pub templates: TemplateOutcome,
    pub seconds: f64,
}

/// One chosen view as `init` reports it.
#[derive(Clone, Debug, Serialize)]
pub struct InitView {
    pub name: String,
    pub layer: u32,
    /// Share of the exterior area this view added when it was chosen.
    pub gain: f32,
}

fn validate_init(options: &InitOptions) -> Result<()> {
    if options.shades.is_empty() {
        return Err(Error::invalid("--shades", "give at least one shade value"));
    }
    for (k, &v) in options.shades.iter().enumerate() {
        if !(0.0..=1.0).contains(&v) {
            return Err(Error::invalid(
                "--shades",
                format!("shade value {v} is outside [0, 1]"),
            ));
        }
        if options.shades[..k].contains(&v) {
            return Err(Error::invalid(
                "--shades",
                format!("shade value {v} is repeated"),
            ));
        }
    }
    if !(1..=64).contains(&options.views.count) {
        return Err(Error::invalid(
            "--views",
            format!("{} is outside 1..=64", options.views.count),
        ));
    }
    if !(16..=16384).contains(&options.painting_size) {
        return Err(Error::invalid(
            "--size",
            format!("{} is outside 16..=16384", options.painting_size),
        ));
    }
    if !(16..=crate::scene::MAX_RESOLUTION).contains(&options.resolution) {
        return Err(Error::invalid(
            "--resolution",
            format!(
                "{} is outside 16..={}",
                options.resolution,
                crate::scene::MAX_RESOLUTION
            ),
        ));
    }
    if options.padding > options.resolution / 8 {
        return Err(Error::invalid(
            "--padding",
            format!(
                "{} texels is more than an eighth of the atlas",
                options.padding
            ),
        ));
    }
    let fov = options.views.fov_y_deg;
    if !(fov > 1.0 && fov < 170.0) {
        return Err(Error::invalid(
            "--fov",
            format!("{fov} is outside (1, 170)"),
        ));
    }
    Ok(())
}

/// An existing path made absolute with its symlinks resolved; for a path that does not
/// exist yet, its nearest existing ancestor resolved and the rest appended.
fn resolved(path: &Path) -> Result<PathBuf> {
    let absolute = std::path::absolute(path).map_err(|e| Error::io(path, e))?;
    let mut existing = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = existing.canonicalize() {
            let mut out = real;
            for part in rest.iter().rev() {
                out.push(part);
            }
            return Ok(out);
        }
        match (existing.parent(), existing.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                existing = parent;
            }
            _ => return Ok(absolute),
        }
    }
}

/// `target` relative to folder `from` (both resolved), with `/` separators, or `target`
/// itself when they share no root.
fn relative_to(from: &Path, target: &Path) -> String {
    let from: Vec<Component> = from.components().collect();
    let to: Vec<Component> = target.components().collect();
    let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return target.to_string_lossy().into_owned();
    }
    let mut parts: Vec<String> = vec!["..".into(); from.len() - common];
    parts.extend(
        to[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    parts.join("/")
}

/// The scene's name for the artist's mesh: its path relative to the scene folder when it
/// lies inside it; otherwise a byte-exact copy in the folder (a .gltf with its buffer and
/// image files), so that the scene is self-contained and every path stays inside its
/// folder. A different file already there by that name is kept unless `force`.
fn scene_mesh(
    document: &Document,
    mesh_path: &Path,
    dir: &Path,
    force: bool,
    files: &mut Vec<(PathBuf, Vec<u8>)>,
) -> Result<String> {
    let (dir_resolved, mesh_resolved) = (resolved(dir)?, resolved(mesh_path)?);
    if mesh_resolved.starts_with(&dir_resolved) {
        return Ok(relative_to(&dir_resolved, &mesh_resolved));
    }
    let name = mesh_path
        .file_name()
        .ok_or_else(|| Error::invalid(mesh_path.display().to_string(), "names no file"))?
        .to_string_lossy()
        .into_owned();
    let source_dir = mesh_path.parent().unwrap_or(Path::new(""));
    let mut copies = vec![(name.clone(), crate::document::read_limited(mesh_path)?)];
    let uris = document
        .root
        .buffers
        .iter()
        .filter_map(|b| b.uri.as_deref())
        .chain(document.root.images.iter().filter_map(|i| i.uri.as_deref()))
        .filter(|u| !u.starts_with("data:"));
    for uri in uris {
        let relative = crate::document::checked_relative_uri(uri).map_err(|m| document.error(m))?;
        let bytes = crate::document::read_limited(&source_dir.join(&relative))?;
        copies.push((relative.to_string_lossy().into_owned(), bytes));
    }
    for (relative, bytes) in copies {
        let target = dir.join(&relative);
        if let Some(existing) = read_optional(&target)?
            && existing != bytes
            && !force
        {
            return Err(Error::invalid(
                target.display().to_string(),
                format!(
                    "a different file is already here; init copies {} to this name (pass --force to replace it)",
                    mesh_path.display()
                ),
            ));
        }
        files.push((target, bytes));
    }
    Ok(name)
}

/// `paintbake init MESH -o DIR`: gives every material its atlas (generated ones cached in
/// `DIR/.paintbake/`), copies the mesh into DIR when it lies elsewhere, chooses the views,
/// and writes `DIR/scene.toml` with the templates of every painting (module doc).
pub fn init(
    mesh_path: &Path,
    dir: &Path,
    options: &InitOptions,
    progress: &dyn Progress,
) -> Result<InitOutcome> {
    let start = Instant::now();
    validate_init(options)?;
    let scene_path = dir.join("scene.toml");
    if scene_path.exists() && !options.force {
        return Err(Error::invalid(
            scene_path.display().to_string(),
            "a scene already exists here; pass --force to replace it (images the artist changed are kept)",
        ));
    }
    let document = Document::load(mesh_path)?;
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();

    // Every material gets its atlas by the UV rule: the artist's UVs where they hold one,
    // otherwise a generated set (cached beside the scene, so later bakes do not unwrap
    // again). The scene names the artist's file itself; nothing of it is rewritten.
    let section = AtlasSection {
        uv: UvSource::Auto,
        resolution: options.resolution,
        padding: options.padding,
        materials: None,
    };
    // A spinner with xatlas's stages, when it runs: on a large mesh it takes minutes.
    progress.stage("preparing the atlases", 0);
    let (mesh, atlas_report) = sheet_mesh(
        &document,
        &section,
        &atlas::AtlasCache::beside(&scene_path),
        Some(&|message| progress.step(message)),
    )?;
    progress.done();
    let unwrapped = atlas_report
        .materials
        .iter()
        .any(|m| m.source == atlas::AtlasSource::Xatlas);
    let mesh_ref = scene_mesh(&document, mesh_path, dir, options.force, &mut files)?;

    let geometry = mesh.world();
    let topology = super::topology::analyse(&geometry);
    let occlusion = match options.occlusion {
        Occlusion::Auto => !topology.plant_like(),
        Occlusion::On => true,
        Occlusion::Off => false,
    };
    progress.stage("choosing views", 1);
    let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
    let samples = TexelGeometry::rasterize(&geometry, options.sample_resolution.max(16));
    let mut surface = Surface::from_texels(&geometry, &samples);
    surface.mark_exterior(&bvh, &geometry);
    let view_options = ViewOptions {
        occlusion,
        image_size: options.painting_size,
        ..options.views.clone()
    };
    let chosen = choose_views(&bvh, &geometry, &surface, &view_options);
    progress.done();
    drop(bvh);

    let spec = SceneFile {
        mesh: mesh_ref.clone(),
        atlas: section,
        shading: ShadingSection {
            max_angle_deg: view_options.max_angle_deg,
            ..Default::default()
        },
        paintings: chosen
            .iter()
            .map(|v| painting_spec(v, &options.shades, occlusion))
            .collect(),
        lights: Vec::new(),
        ambient: None,
    };
    let header = format!(
        "# A paintbake scene written by `paintbake init` for {}: {} views ({} on layer 1).\n\
         # Paint the images in paintings/ over their templates (templates/<name>_paintable.png\n\
         # marks what each view can paint; paintings/<name>_mask.png is its editable mask), then:\n\
         #   paintbake coverage scene.toml    # what is still unpainted, and views that would cover it\n\
         #   paintbake template scene.toml    # refresh the untouched templates with what is painted\n\
         #   paintbake bake scene.toml -o out.glb\n\n",
        mesh_path.display(),
        chosen.len(),
        chosen.iter().filter(|v| v.layer > 0).count()
    );
    files.push((
        scene_path.clone(),
        format!("{header}{}", spec.to_toml()).into_bytes(),
    ));

    let scene = Scene {
        file: scene_path.clone(),
        mesh_path: dir.join(&mesh_ref),
        spec,
    };
    let manifest = Manifest::load(dir)?;
    let ws = Workspace::new(scene, &mesh, manifest, Some(options.painting_size), 0)?;
    let all: Vec<usize> = (0..ws.views.len()).collect();
    let job = TemplateJob {
        painting: None,
        force: false,
        options: options.template.clone(),
        default_size: options.painting_size,
    };
    let staged = stage_templates(&ws, &all, &job, progress)?;
    files.extend(staged.files);
    write_all_atomic(&files)?;

    let total = surface.total_area().max(1e-30);
    Ok(InitOutcome {
        scene: scene_path,
        mesh: mesh_ref,
        unwrapped,
        atlases: atlas_report.materials,
        topology,
        occlusion,
        unreachable: (total - surface.exterior_area()).max(0.0) / total,
        views: chosen
            .iter()
            .map(|v| InitView {
                name: v.name.clone(),
                layer: v.layer,
                gain: v.gain,
            })
            .collect(),
        templates: staged.outcome,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The scene entry of a chosen view, with its images where `init` puts them.
pub fn painting_spec(view: &ChosenView, shades: &[f32], occlusion: bool) -> PaintingSpec {
    let mut values = shades.to_vec();
    values.sort_by(f32::total_cmp);
    PaintingSpec {
        layer: view.layer,
        mask: Some(mask_file(&view.name)),
        occlusion,
        ..PaintingSpec::base(
            view.name.clone(),
            CameraSpec::perspective(
                round_vec(view.camera.eye),
                round_vec(view.camera.at),
                round_vec(view.camera.up),
                view.fov_y_deg,
            ),
            values
                .iter()
                .map(|&value| ShadeSpec::new(value, shade_file(&view.name, value)))
                .collect(),
        )
    }
}

/// Camera coordinates rounded to 0.1 mm, so the scene file stays readable; the templates
/// are rendered from the rounded camera, so they match the file exactly.
fn round_vec(v: Vec3) -> [f32; 3] {
    v.to_array().map(|x| (x * 1e4).round() / 1e4)
}
