//! The façade: one call from a loaded document and paintings in memory to the baked
//! document (the library's entry point for tools and asset pipelines).
//!
//! [`bake_document`] does, in the only order that works: pose the mesh as a viewer shows
//! it, build the BVH, prepare every painting's visibility once, find the materials the
//! paintings see, give each painted material its atlas by the UV rule (xatlas where the
//! artist's UVs cannot hold one), tangents where a bump image asks for a normal map,
//! rasterise and bake each material's texels, the hand-painted mip chains, and the edits
//! to the document. It reads and writes no files; [`crate::pipeline`] is the file-to-file
//! job around it. [`BakeSettings::from_scene`] is the one mapping from a scene file to
//! these settings.

use std::time::Instant;

use glam::Vec3;

use crate::atlas::texels::AtlasTriangles;
use crate::atlas::{self, AtlasReport, MaterialAtlas, MaterialKey, TexelGeometry};
use crate::bake::{
    self, BakeOptions, BakeStats, Baked, PaintingInput, PaintingRole, PaintingSource,
};
use crate::document::Document;
use crate::error::{Error, Result};
use crate::export::edit::{Edited, PaintedMaterial};
use crate::export::{ExportSettings, NamedCamera};
use crate::mesh::{Mesh, MeshStats, WorldGeometry, gltf_load};
use crate::painting::PaintingImages;
use crate::scene::{BlendMode, Scene, UvSource};
use crate::shading::Light;
use crate::visibility::{SceneBvh, View};

/// A painting in memory: what the artist painted, from where, for what.
pub struct Painting {
    pub name: String,
    pub role: PaintingRole,
    pub view: View,
    pub images: PaintingImages,
}

/// Everything a bake needs besides the document and the paintings.
#[derive(Clone, Debug)]
pub struct BakeSettings {
    /// Atlas side in texels.
    pub resolution: u32,
    /// Gutter texels between generated charts.
    pub padding: u32,
    pub uv: UvSource,
    /// The materials to paint by name (`None`: every material some painting sees).
    pub materials: Option<Vec<String>>,
    pub blend: BlendMode,
    pub lights: Vec<Light>,
    pub ambient: Vec3,
    pub cameras: Vec<NamedCamera>,
    /// The bake's own options; `max_angle_deg`, `shininess` and `bump_depth` come from
    /// the scene's `shading`.
    pub bake: BakeOptions,
    /// Where generated atlases are kept between runs (the scene's `.paintbake/`).
    pub atlas_cache: Option<atlas::AtlasCache>,
}

impl Default for BakeSettings {
    /// A scene file's defaults: 1024² atlas, padding 4, `uv = "auto"`, every material
    /// some painting sees, no lights, no atlas cache.
    fn default() -> Self {
        let atlas = crate::scene::AtlasSection::default();
        let shading = crate::scene::ShadingSection::default();
        BakeSettings {
            resolution: atlas.resolution,
            padding: atlas.padding,
            uv: atlas.uv,
            materials: None,
            blend: shading.blend,
            lights: Vec::new(),
            ambient: Vec3::ZERO,
            cameras: Vec::new(),
            bake: BakeOptions {
                max_angle_deg: shading.max_angle_deg,
                shininess: shading.shininess,
                bump_depth: shading.bump_depth,
                ..Default::default()
            },
            atlas_cache: None,
        }
    }
}

impl BakeSettings {
    /// The settings a scene file asks for, at `resolution` (the scene's own unless the
    /// caller overrides it), with `bake` as the starting options.
    pub fn from_scene(scene: &Scene, resolution: u32, bake: &BakeOptions) -> Self {
        let spec = &scene.spec;
        BakeSettings {
            resolution,
            padding: spec.atlas.padding,
            uv: spec.atlas.uv,
            materials: spec.atlas.materials.clone(),
            blend: spec.shading.blend,
            lights: spec.lights.iter().map(Light::from_spec).collect(),
            ambient: spec.ambient.as_ref().map_or(Vec3::ZERO, |a| a.color.into()),
            cameras: spec
                .paintings
                .iter()
                .map(|p| NamedCamera {
                    name: p.name.clone(),
                    eye: p.camera.eye,
                    at: p.camera.at,
                    up: p.camera.up,
                    fov_y_deg: p.camera.fov_y_deg,
                    ortho_height: p.camera.ortho_height,
                })
                .collect(),
            bake: BakeOptions {
                max_angle_deg: spec.shading.max_angle_deg,
                shininess: spec.shading.shininess,
                bump_depth: spec.shading.bump_depth,
                ..bake.clone()
            },
            atlas_cache: Some(atlas::AtlasCache::beside(&scene.file)),
        }
    }
}

/// The role of painting `index` of a scene (view paintings carry their validated fade).
pub fn painting_role(scene: &Scene, index: usize) -> PaintingRole {
    let spec = &scene.spec.paintings[index];
    match spec.kind {
        crate::scene::PaintingKind::Base => PaintingRole::Base,
        crate::scene::PaintingKind::View => PaintingRole::View(bake::ViewEffect {
            eye: spec.camera.eye.into(),
            at: spec.camera.at.into(),
            // Validated: view paintings always have both.
            cutoff: spec.cutoff.unwrap_or(0.9),
            falloff: spec.falloff.unwrap_or(4.0),
        }),
    }
}

/// One painted material's bake.
pub struct MaterialBake {
    pub atlas: MaterialAtlas,
    pub triangles: AtlasTriangles,
    pub baked: Baked,
    /// The texel geometry of the bake, made again when asked for ([`Self::texels`]). It is
    /// the largest thing a bake makes besides its atlases (32 bytes per surface texel, 1.6
    /// GiB at 8192²) and nothing after the bake needs it, so the bake drops it before the
    /// export instead of holding it to the end; rasterising is deterministic, so the
    /// texels made again are the ones the bake used.
    texels: std::sync::OnceLock<TexelGeometry>,
}

impl MaterialBake {
    /// The material's texels at the bake's resolution; `geometry` is the bake's own
    /// ([`BakeOutput::geometry`]).
    pub fn texels(&self, geometry: &WorldGeometry) -> &TexelGeometry {
        self.texels.get_or_init(|| {
            TexelGeometry::rasterize_atlas(geometry, self.baked.resolution, &self.triangles)
        })
    }
}

/// Seconds per stage of [`bake_document`].
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct StageTimes {
    /// Loading the paintings' images, which the bake does one batch at a time.
    pub images: f64,
    pub bvh: f64,
    pub visibility: f64,
    pub atlas: f64,
    pub rasterize: f64,
    pub bake: f64,
    /// Core-seconds of the visibility and bake stages, image loading left out (0 where
    /// the platform does not tell).
    pub bake_cpu: f64,
    pub export: f64,
}

/// Everything a bake produced.
pub struct BakeOutput {
    /// The mesh after the atlas step (generated UVs, splits, tangents).
    pub mesh: Mesh,
    pub mesh_stats: MeshStats,
    pub geometry: WorldGeometry,
    pub bvh: SceneBvh,
    pub atlas: AtlasReport,
    pub materials: Vec<MaterialBake>,
    /// The baked document, ready to package.
    pub edited: Edited,
    pub warnings: Vec<String>,
    pub times: StageTimes,
    /// Rays cast in all, from preparing the paintings' visibility to the last mip level.
    pub rays_cast: u64,
}

impl BakeOutput {
    /// The bake's figures summed over the painted materials.
    pub fn total_stats(&self) -> BakeStats {
        let mut total = BakeStats::default();
        for m in &self.materials {
            let s = &m.baked.stats;
            total.surface_texels += s.surface_texels;
            total.covered_texels += s.covered_texels;
            total.uncovered_texels += s.uncovered_texels;
            total.overlapping_texels += s.overlapping_texels;
            total.instance_points += s.instance_points;
            for p in &s.paintings {
                match total.paintings.iter_mut().find(|t| t.name == p.name) {
                    Some(t) => {
                        t.texels += p.texels;
                        t.seconds += p.seconds;
                    }
                    None => total.paintings.push(p.clone()),
                }
            }
        }
        total.rays_cast = self.rays_cast;
        // Every material's bake asks the same CPU with the same options.
        total.tile_instructions = self
            .materials
            .first()
            .map_or("", |m| m.baked.stats.tile_instructions);
        total.coverage = if total.surface_texels > 0 {
            total.covered_texels as f64 / total.surface_texels as f64
        } else {
            0.0
        };
        total
    }
}

/// Bakes `paintings` onto the asset of `doc` (module doc). `on_stage` is told each stage's
/// name as it starts (for progress output).
pub fn bake_document(
    doc: &Document,
    paintings: &[Painting],
    settings: &BakeSettings,
    on_stage: &(dyn Fn(&str) + Sync),
) -> Result<BakeOutput> {
    let inputs: Vec<PaintingInput> = paintings
        .iter()
        .map(|p| PaintingInput {
            name: &p.name,
            role: p.role,
            view: p.view,
            images: &p.images,
        })
        .collect();
    bake_document_from(doc, &bake::InMemory::new(&inputs), settings, on_stage)
}

/// [`bake_document`] with the paintings loaded on demand from `source`: the bake takes a
/// bounded few at a time ([`bake::stream`]), so memory does not grow with their number.
pub fn bake_document_from(
    doc: &Document,
    source: &dyn PaintingSource,
    settings: &BakeSettings,
    on_stage: &(dyn Fn(&str) + Sync),
) -> Result<BakeOutput> {
    let summaries = source.summaries();
    if !summaries.iter().any(|p| p.is_base()) {
        return Err(Error::invalid(
            "paintings",
            "a bake needs at least one base painting",
        ));
    }
    let mut times = StageTimes::default();
    let mut warnings = Vec::new();
    let (mut mesh, mesh_stats) = gltf_load::from_document(doc)?;

    on_stage("building the BVH");
    let t = Instant::now();
    let geometry = mesh.world();
    let bvh = SceneBvh::build(&geometry, settings.bake.bvh);
    times.bvh = t.elapsed().as_secs_f64();
    let rays_before = bvh.rays_cast();

    // Visibility depends on the posed triangles only, which the atlas step keeps in
    // order (it splits vertices, never triangles), so it is prepared here, and kept for
    // the bake as far as memory allows.
    on_stage("preparing the paintings' visibility");
    let t = Instant::now();
    let cpu = bake::process_cpu_seconds();
    let (seen, visibility) = bake::seen_triangles(&geometry, &bvh, summaries, &settings.bake);
    times.visibility = t.elapsed().as_secs_f64();
    let visibility_cpu = cpu
        .zip(bake::process_cpu_seconds())
        .map_or(0.0, |(a, b)| b - a);
    let painted = painted_materials(doc, &mesh, &geometry, &seen, settings.materials.as_deref())?;
    if painted.is_empty() && settings.materials.is_none() {
        warnings.push(
            "no painting sees any surface of the mesh: it is not covered at all, and the output is the input document unchanged; check the painting cameras (eye, at, fov, layer)"
                .into(),
        );
    }

    on_stage("preparing the atlases");
    let t = Instant::now();
    let atlas_report = atlas::prepare(
        &mut mesh,
        Some(doc),
        &painted,
        &atlas::AtlasOptions {
            source: settings.uv,
            resolution: settings.resolution,
            padding: settings.padding,
            cache: settings.atlas_cache.as_ref(),
            progress: Some(on_stage),
        },
    )?;
    times.atlas = t.elapsed().as_secs_f64();

    // A normal map needs tangents of the final atlas UVs (MikkTSpace, the glTF
    // convention); without bump images no tangents are written at all.
    let with_bump = summaries.iter().any(|p| p.is_base() && p.has_bump);
    if with_bump {
        for material in &atlas_report.materials {
            for &p in &material.parts {
                if mesh.parts[p].instance_of.is_some() {
                    continue;
                }
                let split = crate::mesh::tangents::generate(&mut mesh.parts[p]);
                // Instances share the primitive: they take the same split and tangents.
                for &q in &material.parts {
                    if mesh.parts[q].instance_of != Some(p) {
                        continue;
                    }
                    if let Some(xref) = &split {
                        let indices = mesh.parts[p].indices.clone();
                        mesh.parts[q].remap_vertices(xref, indices);
                    }
                    mesh.parts[q].tangents = mesh.parts[p].tangents.clone();
                }
            }
        }
    }
    let geometry = mesh.world();

    let triangles: Vec<AtlasTriangles> = atlas_report
        .materials
        .iter()
        .map(|material| AtlasTriangles::of_material(&mesh, &geometry, material))
        .collect();
    let mut atlases = Vec::with_capacity(triangles.len());
    for (material, triangles) in atlas_report.materials.iter().zip(&triangles) {
        on_stage(&format!("rasterising material '{}'", material.name));
        let t = Instant::now();
        let texels = TexelGeometry::rasterize_atlas(&geometry, settings.resolution, triangles);
        times.rasterize += t.elapsed().as_secs_f64();
        atlases.push((triangles, texels));
    }
    on_stage("baking the paintings");
    let t = Instant::now();
    let cpu = bake::process_cpu_seconds();
    // The bake takes the texels and drops them as soon as it is done with them; callers
    // that want them later make them again ([`MaterialBake::texels`]).
    let (baked, stream_times) = bake::bake_atlases(
        &geometry,
        &bvh,
        source,
        &settings.bake,
        atlases,
        Some(&visibility),
    )?;
    drop(visibility);
    times.images = stream_times.images;
    times.bake = t.elapsed().as_secs_f64() - stream_times.images;
    let bake_cpu = cpu
        .zip(bake::process_cpu_seconds())
        .map_or(0.0, |(a, b)| b - a);
    times.bake_cpu = visibility_cpu + bake_cpu - stream_times.images_cpu;
    let mut materials = Vec::with_capacity(atlas_report.materials.len());
    for ((material, triangles), baked) in atlas_report.materials.iter().zip(triangles).zip(baked) {
        if baked.stats.overlapping_texels > 0 {
            warnings.push(format!(
                "material '{}': {} texels are claimed by overlapping UV triangles; such texels show only one of them",
                material.name, baked.stats.overlapping_texels
            ));
        }
        if baked.stats.covered_texels == 0 {
            warnings.push(format!(
                "material '{}' is not covered by any painting: none of its {} surface texels has paint, so its atlases are flat grey; add a view that sees it, or leave it out with [atlas] materials",
                material.name, baked.stats.surface_texels
            ));
        } else if baked.stats.uncovered_texels > 0 {
            warnings.push(format!(
                "material '{}': {} surface texels ({:.3}%) are not covered by any painting; they were filled from their neighbours",
                material.name,
                baked.stats.uncovered_texels,
                100.0 * (1.0 - baked.stats.coverage)
            ));
        }
        materials.push(MaterialBake {
            atlas: material.clone(),
            triangles,
            baked,
            texels: std::sync::OnceLock::new(),
        });
    }

    on_stage("editing the document");
    let t = Instant::now();
    let (min, max) = geometry.bounds();
    let export_settings = ExportSettings {
        blend: settings.blend,
        shininess: settings.bake.shininess,
        lights: settings.lights.clone(),
        centre: (min + max) * 0.5,
        ambient: settings.ambient,
        cameras: settings.cameras.clone(),
    };
    let painted: Vec<PaintedMaterial> = materials
        .iter()
        .map(|m| PaintedMaterial {
            atlas: &m.atlas,
            baked: &m.baked,
        })
        .collect();
    let edited = crate::export::build(doc, &mesh, &painted, &export_settings)?;
    times.export = t.elapsed().as_secs_f64();
    let rays_cast = bvh.rays_cast() - rays_before;
    Ok(BakeOutput {
        mesh,
        mesh_stats,
        geometry,
        bvh,
        atlas: atlas_report,
        materials,
        edited,
        warnings,
        times,
        rays_cast,
    })
}

/// The materials to paint: the scene's list by name, or every material with a triangle
/// some painting sees, in the order the mesh's parts first use them.
fn painted_materials(
    doc: &Document,
    mesh: &Mesh,
    geometry: &WorldGeometry,
    seen: &[bool],
    chosen: Option<&[String]>,
) -> Result<Vec<MaterialKey>> {
    let keys = atlas::material_keys(mesh);
    if let Some(chosen) = chosen {
        let names: Vec<(MaterialKey, String)> = keys
            .iter()
            .map(|&k| (k, atlas::material_name(Some(doc), k)))
            .collect();
        let mut out = Vec::new();
        for (i, name) in chosen.iter().enumerate() {
            let matching: Vec<MaterialKey> = names
                .iter()
                .filter(|(_, n)| n == name)
                .map(|(k, _)| *k)
                .collect();
            if matching.is_empty() {
                let all: Vec<&str> = names.iter().map(|(_, n)| n.as_str()).collect();
                return Err(Error::invalid(
                    format!("atlas.materials[{i}]"),
                    format!(
                        "no material of the mesh is named '{name}' (it has: {})",
                        all.join(", ")
                    ),
                ));
            }
            for k in matching {
                if !out.contains(&k) {
                    out.push(k);
                }
            }
        }
        return Ok(out);
    }
    let mut seen_keys = Vec::new();
    for (t, &s) in seen.iter().enumerate() {
        if s {
            let key = mesh.parts[geometry.triangle_part[t] as usize].material;
            if !seen_keys.contains(&key) {
                seen_keys.push(key);
            }
        }
    }
    Ok(keys.into_iter().filter(|k| seen_keys.contains(k)).collect())
}
