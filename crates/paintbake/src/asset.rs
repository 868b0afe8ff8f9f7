//! Reading a baked asset back: the .glb (or .gltf) that `paintbake bake` writes.
//!
//! The CPU reference renderer works from the file, never from in-memory bake state, so
//! it sees exactly what a glTF viewer sees: the geometry with node transforms, the
//! `PAINTBAKE_painted_shading` extension's shade levels, blend mode and shininess, the
//! KHR_lights_punctual lights and the painting cameras in `asset.extras.paintbake`.

use std::path::Path;

use glam::Vec3;
use serde_json::Value;

use crate::error::{Error, Result};
use crate::export::{AssetExtras, EXTENSION, LightExtras, NamedCamera};
use crate::imaging::{Encoding, LinearImage, MipChain};
use crate::mesh::gltf_load::{file_reader, from_bytes, load_buffers};
use crate::mesh::{Mesh, WorldGeometry};
use crate::scene::BlendMode;
use crate::shading::{Light, LightKind, Lighting};

/// One shade level of the asset: its value and its atlas with mip levels.
#[derive(Clone, Debug)]
pub struct ShadeLevel {
    pub shade: f32,
    pub atlas: MipChain,
}

/// A view-dependent painting of the asset (the extension's `viewPaintings` entry).
#[derive(Clone, Debug)]
pub struct AssetView {
    pub name: String,
    pub eye: Vec3,
    pub at: Vec3,
    /// d_m and f of paper eq. 4; a viewer may change them to preview the fade.
    pub cutoff: f32,
    pub falloff: f32,
    pub mask: MipChain,
    /// Sorted by shade.
    pub levels: Vec<ShadeLevel>,
}

impl AssetView {
    pub fn shades(&self) -> Vec<f32> {
        self.levels.iter().map(|l| l.shade).collect()
    }
}

/// A baked asset as a viewer sees it.
#[derive(Clone, Debug)]
pub struct BakedAsset {
    pub mesh: Mesh,
    pub geometry: WorldGeometry,
    /// Sorted by shade.
    pub levels: Vec<ShadeLevel>,
    pub blend: BlendMode,
    pub shininess_factor: f32,
    /// The shininess atlas (exponent = 255 × red), when the asset has one.
    pub shininess: Option<MipChain>,
    /// The material's `normalTexture` (tangent-space, linear), when it has one; the
    /// geometry then carries tangents.
    pub normal_map: Option<MipChain>,
    pub lighting: Lighting,
    pub cameras: Vec<NamedCamera>,
    /// View-dependent paintings, in file order.
    pub views: Vec<AssetView>,
}

impl BakedAsset {
    /// Reads a .glb or .gltf written by paintbake.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let mut read = file_reader(path);
        let (mut mesh, _) = from_bytes(&bytes, path, &mut read)?;
        let error = |message: String| Error::Mesh {
            file: path.to_path_buf(),
            message,
        };
        let gltf = gltf::Gltf::from_slice(&bytes)
            .map_err(|e| error(format!("not a valid glTF file: {e}")))?;
        let buffers = load_buffers(&gltf, path, &mut read)?;
        let material = gltf
            .materials()
            .find(|m| m.extension_value(EXTENSION).is_some())
            .ok_or_else(|| error(format!("no material carries the {EXTENSION} extension")))?;
        let ext = material.extension_value(EXTENSION).expect("checked above");

        let mut image_bytes = |texture: u64| -> Result<(Vec<u8>, String)> {
            let texture = gltf
                .textures()
                .nth(texture as usize)
                .ok_or_else(|| error(format!("texture {texture} does not exist")))?;
            match texture.source().source() {
                gltf::image::Source::View { view, .. } => {
                    let data = &buffers[view.buffer().index()];
                    let range = view.offset()..view.offset() + view.length();
                    let slice = data.get(range).ok_or_else(|| {
                        error(format!(
                            "image {} runs past its buffer",
                            texture.source().index()
                        ))
                    })?;
                    Ok((
                        slice.to_vec(),
                        format!("image {}", texture.source().index()),
                    ))
                }
                gltf::image::Source::Uri { uri, .. } => Ok((read(uri)?, uri.to_string())),
            }
        };

        let mut read_levels = |entries: &Value, what: &str| -> Result<Vec<ShadeLevel>> {
            let mut levels = Vec::new();
            for level in entries
                .as_array()
                .ok_or_else(|| error(format!("{what}: shadeLevels is missing")))?
            {
                let shade = level["shade"]
                    .as_f64()
                    .ok_or_else(|| error(format!("{what}: a shade level lacks `shade`")))?
                    as f32;
                let index = level["texture"]["index"]
                    .as_u64()
                    .ok_or_else(|| error(format!("{what}: a shade level lacks `texture.index`")))?;
                levels.push(ShadeLevel {
                    shade,
                    atlas: read_chain(
                        path,
                        &mut image_bytes,
                        index,
                        &level["texture"]["mipLevels"],
                        Encoding::Srgb,
                    )?,
                });
            }
            if levels.is_empty() {
                return Err(error(format!("{what} has no shade levels")));
            }
            levels.sort_by(|a, b| a.shade.total_cmp(&b.shade));
            Ok(levels)
        };
        let levels = read_levels(&ext["shadeLevels"], "the extension")?;
        let mut view_specs = Vec::new();
        for (k, view) in ext["viewPaintings"]
            .as_array()
            .into_iter()
            .flatten()
            .enumerate()
        {
            let what = format!("viewPaintings[{k}]");
            let vec3 = |field: &str| -> Result<Vec3> {
                let v: Option<Vec<f32>> = serde_json::from_value(view[field].clone()).ok();
                match v.as_deref() {
                    Some(&[x, y, z]) => Ok(Vec3::new(x, y, z)),
                    _ => Err(error(format!("{what}.{field} is not three numbers"))),
                }
            };
            let number = |field: &str| -> Result<f32> {
                view[field]
                    .as_f64()
                    .map(|v| v as f32)
                    .ok_or_else(|| error(format!("{what}.{field} is missing")))
            };
            let mask_index = view["maskTexture"]["index"]
                .as_u64()
                .ok_or_else(|| error(format!("{what}.maskTexture is missing")))?;
            view_specs.push((
                view["name"].as_str().unwrap_or_default().to_string(),
                vec3("eye")?,
                vec3("at")?,
                number("cutoff")?,
                number("falloff")?,
                mask_index,
                read_levels(&view["shadeLevels"], &what)?,
            ));
        }
        let blend = match ext["blend"].as_str() {
            Some("luminance") => BlendMode::Luminance,
            _ => BlendMode::PerChannel,
        };
        let shininess_factor = ext["shininessFactor"].as_f64().unwrap_or(32.0) as f32;
        let shininess = match ext["shininessTexture"]["index"].as_u64() {
            Some(index) => {
                let (bytes, name) = image_bytes(index)?;
                Some(MipChain::new(LinearImage::decode(
                    &bytes,
                    &path.join(&name),
                    Encoding::Linear,
                )?))
            }
            None => None,
        };

        let normal_map = match material.normal_texture() {
            Some(info) => {
                let (bytes, name) = image_bytes(info.texture().index() as u64)?;
                Some(MipChain::new(LinearImage::decode(
                    &bytes,
                    &path.join(&name),
                    Encoding::Linear,
                )?))
            }
            None => None,
        };
        if normal_map.is_some() {
            // glTF: without TANGENT, clients compute MikkTSpace tangents themselves.
            for part in &mut mesh.parts {
                if part.tangents.is_none() {
                    crate::mesh::tangents::generate(part);
                }
            }
        }

        let mut views = Vec::new();
        for (k, (name, eye, at, cutoff, falloff, mask_index, levels)) in
            view_specs.into_iter().enumerate()
        {
            let mips = &ext["viewPaintings"][k]["maskTexture"]["mipLevels"];
            views.push(AssetView {
                name,
                eye,
                at,
                cutoff,
                falloff,
                mask: read_chain(path, &mut image_bytes, mask_index, mips, Encoding::Linear)?,
                levels,
            });
        }

        let extras: AssetExtras = gltf
            .document
            .as_json()
            .asset
            .extras
            .as_ref()
            .and_then(|raw| serde_json::from_str::<Value>(raw.get()).ok())
            .and_then(|v| serde_json::from_value(v["paintbake"].clone()).ok())
            .unwrap_or_default();
        let lights = read_lights(&gltf);
        Ok(BakedAsset {
            geometry: mesh.world(),
            mesh,
            levels,
            blend,
            shininess_factor,
            shininess,
            normal_map,
            lighting: Lighting {
                ambient: extras.ambient.into(),
                lights,
            },
            cameras: extras.cameras,
            views,
        })
    }

    /// The shade values of the levels, in order.
    pub fn shades(&self) -> Vec<f32> {
        self.levels.iter().map(|l| l.shade).collect()
    }
}

/// The mip chain of texture `index`: its own level 0 and, when the entry lists
/// `mipLevels` (a custom chain, docs/conventions.md), those textures as levels 1..;
/// otherwise the automatic box chain a viewer's generateMipmap makes.
fn read_chain(
    path: &Path,
    image_bytes: &mut impl FnMut(u64) -> Result<(Vec<u8>, String)>,
    index: u64,
    mip_levels: &Value,
    encoding: Encoding,
) -> Result<MipChain> {
    let mut decode = |index: u64| -> Result<LinearImage> {
        let (bytes, name) = image_bytes(index)?;
        LinearImage::decode(&bytes, &path.join(&name), encoding)
    };
    let base = decode(index)?;
    let Some(entries) = mip_levels.as_array() else {
        return Ok(MipChain::new(base));
    };
    let mut levels = vec![base];
    for entry in entries {
        let index = entry["index"].as_u64().ok_or_else(|| Error::Mesh {
            file: path.to_path_buf(),
            message: "an entry of `mipLevels` lacks `index`".into(),
        })?;
        levels.push(decode(index)?);
    }
    Ok(MipChain::from_levels(levels))
}

/// The KHR_lights_punctual lights placed by the default scene's nodes, with paintbake's
/// exact terms from their `extras` when present. Lights from other tools get colour ×
/// intensity for I_d and I_s and no distance falloff (c0 = 1): KHR's physical inverse-square
/// law in candela has no meaning for shade values, and the runtime plugin does the same.
fn read_lights(gltf: &gltf::Gltf) -> Vec<Light> {
    let Some(scene) = gltf.default_scene().or_else(|| gltf.scenes().next()) else {
        return Vec::new();
    };
    let mut lights = Vec::new();
    let mut stack: Vec<(gltf::Node, glam::Mat4)> =
        scene.nodes().map(|n| (n, glam::Mat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let world = parent * glam::Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(light) = node.light() {
            let (_, rotation, translation) = world.to_scale_rotation_translation();
            let direction = (rotation * -Vec3::Z).normalize_or(-Vec3::Z);
            let extras: Option<LightExtras> = light
                .extras()
                .as_ref()
                .and_then(|raw| serde_json::from_str::<Value>(raw.get()).ok())
                .and_then(|v| serde_json::from_value(v["paintbake"].clone()).ok());
            let colour = Vec3::from(light.color()) * light.intensity();
            let kind = match light.kind() {
                gltf::khr_lights_punctual::Kind::Point => LightKind::Point,
                gltf::khr_lights_punctual::Kind::Directional => LightKind::Directional,
                gltf::khr_lights_punctual::Kind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } => LightKind::Spot {
                    cos_inner: inner_cone_angle.cos(),
                    cos_outer: outer_cone_angle.cos(),
                },
            };
            lights.push((
                light.index(),
                Light {
                    kind,
                    position: translation,
                    direction,
                    diffuse: extras.as_ref().map_or(colour, |e| e.diffuse.into()),
                    specular: extras.as_ref().map_or(colour, |e| e.specular.into()),
                    attenuation: extras.as_ref().map_or([1.0, 0.0, 0.0], |e| e.attenuation),
                },
            ));
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    // In the order of the file's light list, as the scene file declared them.
    lights.sort_by_key(|(index, _)| *index);
    lights.into_iter().map(|(_, light)| light).collect()
}
