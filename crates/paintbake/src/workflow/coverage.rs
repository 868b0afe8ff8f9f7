//! `paintbake coverage`: what is still unpainted, per layer and per texel, images of it,
//! and the views that would cover the rest.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::export::encode_png_srgb;
use crate::io::write_all_atomic;
use crate::pipeline::Progress;
use crate::scene::{PaintingKind, PaintingSpec, SceneFile};
use crate::visibility::View;

use super::counts::{Fractions, count_histogram, count_image, count_per_texel, fractions};
use super::surface::Surface;
use super::template::TemplateOptions;
use super::views::{Planned, ViewOptions, suggest_views};

use super::files::*;
use super::init::painting_spec;
use super::workspace::Workspace;

#[derive(Clone, Debug, PartialEq)]
pub struct CoverageOptions {
    /// How many extra views to suggest (default 3).
    pub suggest: usize,
    /// How suggestions are searched (default [`ViewOptions::default`]; the field of view
    /// and image size follow the scene's first painting).
    pub views: ViewOptions,
    /// Where the images go (default `coverage/` beside the scene).
    pub image_dir: Option<PathBuf>,
    /// Whether to write images at all (default true).
    pub images: bool,
    /// The longest side of the uncovered-region images, pixels (default 512).
    pub image_size: u32,
    /// Write the report as JSON here too (default none).
    pub json: Option<PathBuf>,
    /// Append the suggested views to the scene file as paintings (default false); then
    /// `paintbake template` writes their templates.
    pub add_suggestions: bool,
    /// The most uncovered samples the suggestion search scores (default 50,000; more are
    /// thinned evenly, keeping their area).
    pub sample_limit: usize,
}

impl Default for CoverageOptions {
    fn default() -> Self {
        CoverageOptions {
            suggest: 3,
            views: ViewOptions::default(),
            image_dir: None,
            images: true,
            image_size: 512,
            json: None,
            add_suggestions: false,
            sample_limit: 50_000,
        }
    }
}

/// The coverage report (printed by the CLI, and as JSON with `--json`).
#[derive(Clone, Debug, Serialize)]
pub struct CoverageReport {
    pub scene: PathBuf,
    pub resolution: u32,
    /// Surface area, m², and the part of it some ray from outside reaches.
    pub surface_area: f64,
    pub exterior_area: f64,
    /// Share of the surface area no painting covers (unreachable surface included).
    pub unpainted: f64,
    /// Share of the surface area no ray from outside reaches (never visible).
    pub unreachable: f64,
    /// What all paintings together cover.
    pub covered: Fractions,
    /// Per occlusion layer: what that layer's paintings cover, and all layers up to it.
    pub layers: Vec<LayerCoverage>,
    pub paintings: Vec<PaintingCoverage>,
    /// Share of the surface area covered by exactly k paintings, k = 0, 1, ...
    pub count_histogram: Vec<f64>,
    pub suggestions: Vec<Suggestion>,
    /// Images written, as paths.
    pub images: Vec<PathBuf>,
    pub seconds: f64,
}

/// Coverage of one occlusion layer.
#[derive(Clone, Debug, Serialize)]
pub struct LayerCoverage {
    pub layer: u32,
    pub paintings: Vec<String>,
    pub covered: Fractions,
    pub cumulative: Fractions,
}

/// Coverage by one painting.
#[derive(Clone, Debug, Serialize)]
pub struct PaintingCoverage {
    pub name: String,
    pub layer: u32,
    /// `painted`, `unpainted` (every shade image missing or still the untouched
    /// template), or `view-dependent` (not part of the base coat).
    pub state: String,
    /// Shade images still missing or untouched (they paint nothing).
    pub unpainted_images: Vec<String>,
    pub covered: Fractions,
}

/// A suggested view: a painting the scene has but nobody painted yet (`existing`), or a
/// new camera.
#[derive(Clone, Debug, Serialize)]
pub struct Suggestion {
    pub name: String,
    pub layer: u32,
    pub existing: bool,
    pub eye: [f32; 3],
    pub at: [f32; 3],
    pub up: [f32; 3],
    pub fov_y_deg: f32,
    /// The share of the exterior area it would add (from geometric visibility, before
    /// halo and mask, so painting it realises a little less).
    pub gain: f32,
    /// The `[[painting]]` entry to add to the scene file (empty for existing paintings).
    pub toml: String,
}

/// `paintbake coverage SCENE`: what is still unpainted, the count of covering paintings
/// per texel, images of the uncovered regions, and suggested views (module doc).
pub fn coverage(
    scene_path: &Path,
    options: &CoverageOptions,
    progress: &dyn Progress,
) -> Result<CoverageReport> {
    let start = Instant::now();
    let ws = Workspace::load(scene_path, 0)?;
    let texels = ws.texels();
    let resolution = texels.resolution;
    let mut surface = Surface::from_texels(&ws.geometry, &texels);
    surface.mark_exterior(&ws.bvh, &ws.geometry);
    let images = ws.painted_images()?;
    let paintings = &ws.scene.spec.paintings;

    progress.stage("coverage", paintings.len() as u64);
    let covered_by: Vec<Option<Vec<bool>>> = (0..paintings.len())
        .map(|i| {
            let baked = ws.bake_some(&texels, &images, |k| k == i);
            progress.step(&paintings[i].name);
            baked.map(|b| b.covered)
        })
        .collect();
    progress.done();
    let sets: Vec<&[bool]> = covered_by.iter().flatten().map(Vec::as_slice).collect();
    let counts = count_per_texel(resolution, &sets);
    let covered = fractions(&surface, |i| counts[i] > 0);

    let mut layer_numbers: Vec<u32> = paintings
        .iter()
        .filter(|p| p.kind == PaintingKind::Base)
        .map(|p| p.layer)
        .collect();
    layer_numbers.sort_unstable();
    layer_numbers.dedup();
    let union = |include: &dyn Fn(u32) -> bool| -> Fractions {
        let members: Vec<&[bool]> = covered_by
            .iter()
            .enumerate()
            .filter(|(i, c)| c.is_some() && include(paintings[*i].layer))
            .map(|(_, c)| c.as_deref().expect("filtered above"))
            .collect();
        fractions(&surface, |t| members.iter().any(|m| m[t]))
    };
    let layers = layer_numbers
        .iter()
        .map(|&layer| LayerCoverage {
            layer,
            paintings: paintings
                .iter()
                .filter(|p| p.kind == PaintingKind::Base && p.layer == layer)
                .map(|p| p.name.clone())
                .collect(),
            covered: union(&|l| l == layer),
            cumulative: union(&|l| l <= layer),
        })
        .collect();
    let painting_reports = paintings
        .iter()
        .enumerate()
        .map(|(i, p)| PaintingCoverage {
            name: p.name.clone(),
            layer: p.layer,
            state: if p.kind == PaintingKind::View {
                "view-dependent".into()
            } else if ws.painted(i) {
                "painted".into()
            } else {
                "unpainted".into()
            },
            unpainted_images: p
                .shades
                .iter()
                .zip(&ws.shades[i])
                .filter(|(_, f)| !f.state.painted())
                .map(|(s, _)| s.image.clone())
                .collect(),
            covered: covered_by[i]
                .as_ref()
                .map_or(Fractions::default(), |c| fractions(&surface, |t| c[t])),
        })
        .collect();

    // Suggestions target the exterior surface nothing covers yet.
    let reference = surface.exterior_area();
    let target = surface.subset(
        |i| {
            let t = &surface.samples.texels[i];
            surface.exterior[i] && counts[t.atlas_index(resolution)] == 0
        },
        options.sample_limit,
    );
    let first = paintings.first();
    let view_options = ViewOptions {
        fov_y_deg: first
            .and_then(|p| p.camera.fov_y_deg)
            .unwrap_or(options.views.fov_y_deg),
        max_angle_deg: ws.scene.spec.shading.max_angle_deg,
        occlusion: paintings.iter().all(|p| p.occlusion),
        image_size: ws
            .views
            .first()
            .map_or(options.views.image_size, |v| v.height),
        ..options.views.clone()
    };
    progress.stage("suggesting views", 1);
    let names: Vec<String> = paintings.iter().map(|p| p.name.clone()).collect();
    // Paintings the scene has but nobody painted yet are suggested like new views, so the
    // artist hears "paint 'left' next" rather than a new camera in the same place.
    let planned: Vec<Planned> = paintings
        .iter()
        .enumerate()
        .filter(|(i, p)| p.kind == PaintingKind::Base && !ws.painted(*i))
        .map(|(i, p)| Planned {
            name: p.name.clone(),
            view: ws.views[i],
            fov_y_deg: p.camera.fov_y_deg.unwrap_or(view_options.fov_y_deg),
        })
        .collect();
    let suggested = suggest_views(
        &ws.bvh,
        &ws.geometry,
        &target,
        reference,
        options.suggest,
        &planned,
        &names,
        &view_options,
    );
    progress.done();
    let mut shade_values: Vec<f32> = paintings
        .iter()
        .filter(|p| p.kind == PaintingKind::Base)
        .flat_map(|p| p.shades.iter().map(|s| s.value))
        .collect();
    shade_values.sort_by(f32::total_cmp);
    shade_values.dedup();
    if shade_values.is_empty() {
        shade_values = vec![0.0, 1.0];
    }
    let occlusion = view_options.occlusion;
    let suggestions: Vec<Suggestion> = suggested
        .iter()
        .map(|v| {
            let spec = painting_spec(v, &shade_values, occlusion);
            Suggestion {
                name: v.name.clone(),
                layer: v.layer,
                existing: v.existing,
                eye: spec.camera.eye,
                at: spec.camera.at,
                up: spec.camera.up,
                fov_y_deg: v.fov_y_deg,
                gain: v.gain,
                toml: if v.existing {
                    String::new()
                } else {
                    painting_toml(&spec)
                },
            }
        })
        .collect();

    // Images: the count atlas, and the uncovered regions from every painting's camera and
    // every suggestion's.
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let mut written = Vec::new();
    if options.images {
        let dir = options
            .image_dir
            .clone()
            .unwrap_or_else(|| ws.scene.resolve(COVERAGE_DIR));
        let union_covered: Vec<bool> = counts.iter().map(|&c| c > 0).collect();
        let count_png = encode_png_srgb(&count_image(&texels, &counts), resolution, resolution)?;
        files.push((dir.join("count.png"), count_png));
        let mut cameras: Vec<(String, View)> = paintings
            .iter()
            .zip(&ws.views)
            .map(|(p, v)| (p.name.clone(), *v))
            .collect();
        for s in suggested.iter().filter(|s| !s.existing) {
            cameras.push((
                format!("suggested_{}", s.name),
                View {
                    camera: s.camera,
                    width: view_options.image_size,
                    height: view_options.image_size,
                    layer: s.layer,
                    occlusion,
                },
            ));
        }
        progress.stage("coverage images", cameras.len() as u64);
        for (name, view) in cameras {
            let scale =
                (options.image_size.max(16) as f32 / view.width.max(view.height) as f32).min(1.0);
            let small = View {
                width: ((view.width as f32 * scale).round() as u32).max(1),
                height: ((view.height as f32 * scale).round() as u32).max(1),
                ..view
            };
            let image = super::counts::uncovered_image(
                &ws.bvh,
                &ws.geometry,
                &small,
                &union_covered,
                resolution,
                &ws.lighting,
                TemplateOptions::default().background,
            );
            files.push((
                dir.join(format!("{}_uncovered.png", file_stem(&name))),
                encode_png_srgb(&image.pixels, small.width, small.height)?,
            ));
            progress.step(&name);
        }
        progress.done();
        written = files.iter().map(|(p, _)| p.clone()).collect();
    }

    let total = surface.total_area();
    let report = CoverageReport {
        scene: scene_path.to_path_buf(),
        resolution,
        surface_area: total,
        exterior_area: reference,
        unpainted: 1.0 - covered.of_surface,
        unreachable: if total > 0.0 {
            ((total - reference) / total).max(0.0)
        } else {
            0.0
        },
        covered,
        layers,
        paintings: painting_reports,
        count_histogram: count_histogram(&surface, &counts),
        suggestions,
        images: written,
        seconds: start.elapsed().as_secs_f64(),
    };
    if let Some(path) = &options.json {
        let mut json = serde_json::to_vec_pretty(&report).expect("reports serialise");
        json.push(b'\n');
        files.push((path.clone(), json));
    }
    if options.add_suggestions && report.suggestions.iter().any(|s| !s.existing) {
        let text =
            std::fs::read_to_string(&ws.scene.file).map_err(|e| Error::io(&ws.scene.file, e))?;
        let mut extended = text.trim_end().to_string();
        extended.push_str("\n\n# Added by `paintbake coverage --add`.\n");
        for s in report.suggestions.iter().filter(|s| !s.existing) {
            extended.push_str(&s.toml);
            extended.push('\n');
        }
        // The extended file must still be a valid scene before it replaces the old one.
        SceneFile::parse(&extended, &ws.scene.file)?;
        files.push((ws.scene.file.clone(), extended.into_bytes()));
    }
    write_all_atomic(&files)?;
    Ok(report)
}

/// A painting as a `[[painting]]` entry of a scene file.
pub fn painting_toml(spec: &PaintingSpec) -> String {
    #[derive(Serialize)]
    struct One<'a> {
        painting: [&'a PaintingSpec; 1],
    }
    toml::to_string_pretty(&One { painting: [spec] }).expect("paintings serialise")
}
