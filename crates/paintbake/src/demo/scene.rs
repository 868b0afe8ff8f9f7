//! Writing a painted scene: the mesh, a rendering of the truth from every view at every
//! shade value (with the far level and the side pattern), and scene.toml.

use std::path::{Path, PathBuf};

use glam::Vec3;
use rayon::prelude::*;

use super::*;
use crate::error::Result;
use crate::export::{PngCompression, encode_png_grey_with, encode_png_rgb8_with, mesh_glb};
use crate::io::write_all_atomic;
use crate::mesh::Mesh;
use crate::render::{render_hits, render_hits_srgb8_each, view_hits};
use crate::scene::{
    AtlasSection, MipSpec, PaintingKind, PaintingSpec, SceneFile, ShadeSpec, ShadingSection,
    UvSource,
};
use crate::visibility::{BvhPreset, SceneBvh, View};

/// Writes the demo scene into `dir`: mesh.glb, one PNG per painting and shade value, and
/// scene.toml. Returns the scene file's path.
pub fn write_demo(dir: &Path, options: &DemoOptions) -> Result<PathBuf> {
    write_painted_scene(
        dir,
        &demo_mesh(options),
        &demo_views(),
        options,
        UvSource::Auto,
    )
}

/// The demo's vase with its own lathe UVs (the scale mesh's parametrisation at the demo's
/// tessellation), so the demo unwraps nothing: xatlas took 8 of the demo's 9 seconds.
fn demo_mesh(options: &DemoOptions) -> Mesh {
    scale_mesh_with_layout(
        ScaleTessellation::with_segments(options.segments),
        SCALE_GUTTER,
    )
    .0
}

/// [`write_demo`] for `paintbake demo DIR`: into a folder that is new or that the demo
/// wrote before, never over a file changed since it wrote it (the folder's manifest,
/// [`crate::io::OwnedFolder`]). `later` are the files the demo's bake will write there;
/// they are checked now, so that nothing is written when one of them would be refused.
pub fn write_demo_into(
    folder: &mut crate::io::OwnedFolder,
    options: &DemoOptions,
    later: &[&Path],
) -> Result<PathBuf> {
    folder.check(later)?;
    let (scene, files) = painted_scene_files(
        &folder.dir,
        &demo_mesh(options),
        &demo_views(),
        options,
        UvSource::Auto,
    )?;
    folder.write(files)?;
    Ok(scene)
}

/// Writes a scene for any mesh whose paintings are renderings of [`surface_colour`] from
/// `views` at the [`SHADES`]: mesh.glb, the paintings and scene.toml. Tests use it to build
/// scenes with known truth around procedural meshes.
pub fn write_painted_scene(
    dir: &Path,
    mesh: &Mesh,
    views: &[DemoView],
    options: &DemoOptions,
    uv: UvSource,
) -> Result<PathBuf> {
    let (scene, files) = painted_scene_files(dir, mesh, views, options, uv)?;
    write_all_atomic(&files)?;
    Ok(scene)
}

/// A scene file's path and every file of its scene, in memory.
type SceneFiles = (PathBuf, Vec<(PathBuf, Vec<u8>)>);

/// The files of [`write_painted_scene`] and the scene file's path, in memory.
fn painted_scene_files(
    dir: &Path,
    mesh: &Mesh,
    views: &[DemoView],
    options: &DemoOptions,
    uv: UvSource,
) -> Result<SceneFiles> {
    let geometry = mesh.world();
    let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
    let size = options.painting_size;
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![(dir.join("mesh.glb"), mesh_glb(mesh)?)];

    let rendered: Vec<Vec<(String, Vec<u8>)>> = views
        .par_iter()
        .map(|v| {
            let view = v.view(size);
            // One cast of the view's rays serves every shade value (and the far level's
            // rays are cast once at its own size): the rays were 40% of the demo's time.
            let hits = view_hits(&bvh, &geometry, &view);
            let rendered =
                render_hits_srgb8_each(&hits, &view, &|p, _| surface_colours(p), Vec3::splat(0.18));
            let mut images = SHADES
                .iter()
                .zip(rendered)
                .map(|(&shade, rgb)| {
                    let png = encode_png_rgb8_with(&rgb, size, size, PngCompression::Fast)?;
                    Ok((format!("{}_{}.png", v.name, shade_label(shade)), png))
                })
                .collect::<Result<Vec<_>>>()?;
            if let Some(level) = options.far_level {
                // The far level is painted at the painting's size halved `level` times.
                let far = crate::mips::level_size(size, level);
                let far_view = View {
                    width: far,
                    height: far,
                    ..view
                };
                let far_hits = view_hits(&bvh, &geometry, &far_view);
                let rendered = render_hits_srgb8_each(
                    &far_hits,
                    &far_view,
                    &|p, _| SHADES.map(|shade| far_colour(p, shade)),
                    Vec3::splat(0.18),
                );
                for (&shade, rgb) in SHADES.iter().zip(rendered) {
                    let png = encode_png_rgb8_with(&rgb, far, far, PngCompression::Fast)?;
                    images.push((format!("{}_{}_far.png", v.name, shade_label(shade)), png));
                }
            }
            Ok(images)
        })
        .collect::<Result<_>>()?;

    let mut paintings = Vec::new();
    for (v, images) in views.iter().zip(rendered) {
        let shades = SHADES
            .iter()
            .zip(&images)
            .map(|(&value, (file, _))| ShadeSpec::new(value, file.clone()))
            .collect();
        let mips = match options.far_level {
            Some(level) => SHADES
                .iter()
                .zip(&images[SHADES.len()..])
                .map(|(&value, (file, _))| MipSpec {
                    level,
                    value,
                    image: file.clone(),
                })
                .collect(),
            None => Vec::new(),
        };
        for (file, png) in images {
            files.push((dir.join(file), png));
        }
        paintings.push(PaintingSpec {
            layer: v.layer,
            mips,
            ..PaintingSpec::base(v.name, v.camera_spec(), shades)
        });
    }
    if options.side_pattern {
        let (painting, pattern_files) = side_pattern_painting(&bvh, &geometry, size)?;
        paintings.push(painting);
        files.extend(pattern_files.into_iter().map(|(f, b)| (dir.join(f), b)));
    }
    let scene = SceneFile {
        mesh: "mesh.glb".into(),
        atlas: AtlasSection {
            uv,
            resolution: options.resolution,
            padding: 4,
            materials: None,
        },
        shading: ShadingSection::default(),
        paintings,
        // A key light from the upper front right and a little ambient, so that every
        // viewer (plain ones through KHR_lights_punctual, docs/conventions.md) shows the
        // vase lit; `paintbake render` without --light uses them too.
        lights: vec![crate::scene::LightSpec {
            kind: crate::scene::LightType::Directional,
            position: None,
            direction: Some([-0.5, -0.6, -0.6]),
            color: [1.0, 1.0, 1.0],
            intensity: 1.0,
            specular: None,
            attenuation: [1.0, 0.0, 0.0],
            cone_deg: None,
        }],
        ambient: Some(crate::scene::AmbientSpec {
            color: [0.05, 0.05, 0.05],
        }),
    };
    let scene_path = dir.join("scene.toml");
    let header = format!(
        "# A paintbake scene painted from {} views at three shade values, written by paintbake.\n# Bake it with `paintbake bake scene.toml -o out.glb`.\n\n",
        views.len()
    );
    files.push((
        scene_path.clone(),
        format!("{header}{}", scene.to_toml()).into_bytes(),
    ));
    Ok((scene_path, files))
}

/// A file name (relative to the scene folder) and its bytes.
type NamedFile = (String, Vec<u8>);

/// The view-dependent side painting: its mask image (the dot pattern where the view sees
/// the surface) and its colour at shades 0 and 1.
fn side_pattern_painting(
    bvh: &SceneBvh,
    geometry: &crate::mesh::WorldGeometry,
    size: u32,
) -> Result<(PaintingSpec, Vec<NamedFile>)> {
    let v = side_pattern_view();
    let view = v.view(size);
    let hits = view_hits(bvh, geometry, &view);
    let mask = render_hits(
        &hits,
        &view,
        &|p, _| Vec3::splat(pattern_mask(p)),
        Vec3::ZERO,
    );
    let grey: Vec<f32> = mask.pixels.iter().map(|p| p.x).collect();
    let mut files = vec![(
        format!("{}_mask.png", v.name),
        encode_png_grey_with(&grey, size, size, PngCompression::Fast)?,
    )];
    let values = [0.0, 1.0];
    let rendered = render_hits_srgb8_each(
        &hits,
        &view,
        &|_, _| values.map(pattern_colour),
        Vec3::splat(0.18),
    );
    let mut shades = Vec::new();
    for (shade, rgb) in values.into_iter().zip(rendered) {
        let file = format!("{}_{}.png", v.name, shade_label(shade));
        files.push((
            file.clone(),
            encode_png_rgb8_with(&rgb, size, size, PngCompression::Fast)?,
        ));
        shades.push(ShadeSpec::new(shade, file));
    }
    let painting = PaintingSpec {
        kind: PaintingKind::View,
        mask: Some(format!("{}_mask.png", v.name)),
        cutoff: Some(0.9),
        falloff: Some(4.0),
        ..PaintingSpec::base(v.name, v.camera_spec(), shades)
    };
    Ok((painting, files))
}

fn shade_label(shade: f32) -> String {
    if shade == 0.0 {
        "dark".into()
    } else if shade == 1.0 {
        "lit".into()
    } else if shade == 0.5 {
        "half".into()
    } else {
        format!("{:03}", (shade * 100.0).round() as u32)
    }
}
