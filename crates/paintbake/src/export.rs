//! Writing the baked asset: .glb (or .gltf + files), atlases as PNG and EXR, coverage.
//!
//! The glTF keeps the input's nodes, with one new mesh per mesh-bearing node (so that
//! each instance owns its atlas region), TEXCOORD_0 = atlas UVs and one material whose
//! core `baseColorTexture` is the highest shade level, so plain viewers show the lit
//! painting. The `PAINTBAKE_painted_shading` extension (SPEC "Output") carries every shade
//! level; it is listed in `extensionsUsed` only, never in `extensionsRequired`. Only what
//! the scene uses is written. Encoding is pure; [`crate::io`] does the atomic writes.

use glam::{Vec2, Vec3, Vec4};
use serde_json::{Value, json};

use crate::bake::Baked;
use crate::error::{Error, Result};
use crate::imaging::linear_to_srgb8;
use crate::mesh::Mesh;
use crate::scene::BlendMode;
use crate::shading::{Light, LightKind};

/// The extension's name, as registered in `extensionsUsed`.
pub const EXTENSION: &str = "PAINTBAKE_painted_shading";

/// What goes into the exported file besides the mesh and atlases.
#[derive(Clone, Debug, Default)]
pub struct ExportSettings {
    pub blend: BlendMode,
    /// The default specular exponent (`shininessFactor`).
    pub shininess: f32,
    /// Scene lights, written as KHR_lights_punctual with paintbake's exact parameters
    /// (I_d, I_s, attenuation) in the light's `extras`.
    pub lights: Vec<Light>,
    /// I_a, written in the asset's `extras.paintbake.ambient`.
    pub ambient: Vec3,
    /// The painting cameras by name, in `extras.paintbake.cameras`, so `paintbake render
    /// --camera NAME` can look through them.
    pub cameras: Vec<NamedCamera>,
}

/// A painting camera recorded in the exported file.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NamedCamera {
    pub name: String,
    pub eye: [f32; 3],
    pub at: [f32; 3],
    pub up: [f32; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_y_deg: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ortho_height: Option<f32>,
}

/// The `extras.paintbake` object of an exported asset.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AssetExtras {
    #[serde(default)]
    pub ambient: [f32; 3],
    #[serde(default)]
    pub cameras: Vec<NamedCamera>,
}

/// The `extras.paintbake` object of an exported light.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LightExtras {
    pub diffuse: [f32; 3],
    pub specular: [f32; 3],
    pub attenuation: [f32; 3],
}

/// A glTF document with its binary payload, before choosing .glb or .gltf packaging.
#[derive(Clone, Debug)]
pub struct GltfAsset {
    pub json: Value,
    /// The binary buffer: geometry, then (for .glb) images.
    pub bin: Vec<u8>,
}

/// Encodes a linear atlas as an 8-bit sRGB RGB PNG.
pub fn encode_png_srgb(texels: &[Vec4], width: u32, height: u32) -> Result<Vec<u8>> {
    let rgb: Vec<u8> = texels
        .iter()
        .flat_map(|t| {
            [
                linear_to_srgb8(t.x),
                linear_to_srgb8(t.y),
                linear_to_srgb8(t.z),
            ]
        })
        .collect();
    encode_png(&rgb, width, height, image::ExtendedColorType::Rgb8)
}

/// Encodes linear data in [0,1] (normal maps) as an 8-bit RGB PNG without the sRGB curve.
pub fn encode_png_linear(texels: &[Vec4], width: u32, height: u32) -> Result<Vec<u8>> {
    let rgb: Vec<u8> = texels
        .iter()
        .flat_map(|t| [t.x, t.y, t.z].map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8))
        .collect();
    encode_png(&rgb, width, height, image::ExtendedColorType::Rgb8)
}

/// Encodes single-channel linear values in [0,1] as an 8-bit grey PNG (no sRGB curve).
pub fn encode_png_grey(values: &[f32], width: u32, height: u32) -> Result<Vec<u8>> {
    let grey: Vec<u8> = values
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
        .collect();
    encode_png(&grey, width, height, image::ExtendedColorType::L8)
}

fn encode_png(
    data: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(data, width, height, color)
        .map_err(|e| Error::invalid("png", e.to_string()))?;
    Ok(out)
}

/// Encodes linear RGBA floats as an OpenEXR file.
pub fn encode_exr(texels: &[Vec4], width: u32, height: u32) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    let data: Vec<f32> = texels.iter().flat_map(|t| t.to_array()).collect();
    let mut out = std::io::Cursor::new(Vec::new());
    image::codecs::openexr::OpenExrEncoder::new(&mut out)
        .write_image(
            bytemuck_f32(&data),
            width,
            height,
            image::ExtendedColorType::Rgba32F,
        )
        .map_err(|e| Error::invalid("exr", e.to_string()))?;
    Ok(out.into_inner())
}

fn bytemuck_f32(data: &[f32]) -> &[u8] {
    // SAFETY: f32 has no padding and any byte pattern of it is a valid u8 sequence.
    unsafe { std::slice::from_raw_parts(data.as_ptr() as *const u8, std::mem::size_of_val(data)) }
}

/// The coverage image: 1 where a painting covers the texel, 0 elsewhere.
pub fn coverage_values(baked: &Baked) -> Vec<f32> {
    baked
        .covered
        .iter()
        .map(|&c| if c { 1.0 } else { 0.0 })
        .collect()
}

/// One atlas image of the asset, before encoding: borrowed from the bake, so listing them
/// costs nothing and [`Image::encode`] can run them in parallel.
#[derive(Clone, Copy)]
enum Image<'a> {
    /// Linear colour, written sRGB.
    Srgb(&'a [Vec4], u32),
    /// Linear data in [0,1] (normal maps), written without the sRGB curve.
    Linear(&'a [Vec4], u32),
    /// One linear channel.
    Grey(&'a [f32], u32),
    /// 1 where covered, 0 elsewhere.
    Coverage(&'a [bool], u32),
}

impl Image<'_> {
    fn encode(self) -> Result<Vec<u8>> {
        match self {
            Image::Srgb(texels, size) => encode_png_srgb(texels, size, size),
            Image::Linear(texels, size) => encode_png_linear(texels, size, size),
            Image::Grey(values, size) => encode_png_grey(values, size, size),
            Image::Coverage(covered, size) => {
                let grey: Vec<u8> = covered.iter().map(|&c| if c { 255 } else { 0 }).collect();
                encode_png(&grey, size, size, image::ExtendedColorType::L8)
            }
        }
    }
}

/// Builds the asset. Images are given as PNG bytes in texture order: index 0 is the
/// highest shade level, then the other levels from the lowest up, then coverage, then the
/// shininess and normal maps when the bake has them, then each view painting's mask and
/// levels.
///
/// The images are listed first and encoded afterwards, in parallel: at 8192² one PNG
/// takes seconds, and an asset holds half a dozen full-size ones.
pub fn build(
    mesh: &Mesh,
    baked: &Baked,
    settings: &ExportSettings,
) -> Result<(GltfAsset, Vec<Vec<u8>>)> {
    use rayon::prelude::*;
    let res = baked.resolution;
    let mut images = vec![Image::Srgb(&baked.highest().texels, res)];
    let mut shade_levels = Vec::new();
    let top = baked.levels.len() - 1;
    for (i, level) in baked.levels.iter().enumerate() {
        let texture = if i == top {
            0
        } else {
            images.push(Image::Srgb(&level.texels, res));
            images.len() - 1
        };
        let mut entry = json!({ "shade": level.shade, "texture": { "index": texture } });
        add_mip_levels(
            &mut entry["texture"],
            &mut images,
            &level.mips,
            res,
            Image::Srgb,
        );
        shade_levels.push(entry);
    }
    images.push(Image::Coverage(&baked.covered, res));
    let coverage_texture = images.len() - 1;
    let shininess_texture = match &baked.shininess {
        Some(values) => {
            images.push(Image::Grey(values, res));
            Some(images.len() - 1)
        }
        None => None,
    };
    let normal_texture = match &baked.normals {
        Some(normals) => {
            images.push(Image::Linear(normals, res));
            Some(images.len() - 1)
        }
        None => None,
    };

    // View-dependent paintings (paper 4.1.2): a linear mask and sRGB colour per level.
    let mut view_paintings = Vec::new();
    for view in &baked.views {
        images.push(Image::Grey(&view.mask, res));
        let mut mask_texture = json!({ "index": images.len() - 1 });
        add_mip_levels(
            &mut mask_texture,
            &mut images,
            &view.mask_mips,
            res,
            Image::Grey,
        );
        let mut levels = Vec::new();
        for level in &view.levels {
            images.push(Image::Srgb(&level.texels, res));
            let mut entry =
                json!({ "shade": level.shade, "texture": { "index": images.len() - 1 } });
            add_mip_levels(
                &mut entry["texture"],
                &mut images,
                &level.mips,
                res,
                Image::Srgb,
            );
            levels.push(entry);
        }
        view_paintings.push(json!({
            "name": view.name,
            "eye": view.effect.eye.to_array(),
            "at": view.effect.at.to_array(),
            "cutoff": view.effect.cutoff,
            "falloff": view.effect.falloff,
            "maskTexture": mask_texture,
            "shadeLevels": levels,
        }));
    }
    // Largest first, so that a big image is not left to run alone at the end.
    let mut order: Vec<usize> = (0..images.len()).collect();
    order.sort_by_key(|&i| {
        std::cmp::Reverse(match images[i] {
            Image::Srgb(_, size)
            | Image::Linear(_, size)
            | Image::Grey(_, size)
            | Image::Coverage(_, size) => size,
        })
    });
    let mut encoded: Vec<(usize, Vec<u8>)> = order
        .into_par_iter()
        .with_max_len(1)
        .map(|i| Ok((i, images[i].encode()?)))
        .collect::<Result<_>>()?;
    encoded.sort_by_key(|(i, _)| *i);
    let pngs: Vec<Vec<u8>> = encoded.into_iter().map(|(_, png)| png).collect();

    let mut writer = BufferWriter::default();
    let (nodes, meshes) = write_nodes(mesh, &mut writer, Some(0))?;

    let mut extension = json!({
        "shadeLevels": shade_levels,
        "blend": settings.blend.as_str(),
        "shininessFactor": settings.shininess,
        "coverageTexture": { "index": coverage_texture },
    });
    if let Some(index) = shininess_texture {
        // Exponent = 255 × red, linear data (docs/conventions.md).
        extension["shininessTexture"] = json!({ "index": index });
    }
    if !view_paintings.is_empty() {
        extension["viewPaintings"] = Value::Array(view_paintings);
    }
    let mut material = json!({
        "name": "paintbake",
        "pbrMetallicRoughness": {
            "baseColorTexture": { "index": 0 },
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0
        },
        "extensions": { EXTENSION: extension }
    });
    if let Some(index) = normal_texture {
        // The core normal map, so plain viewers light the bumps too; its tangents are the
        // primitives' TANGENT attributes (MikkTSpace).
        material["normalTexture"] = json!({ "index": index });
    }
    let textures: Vec<Value> = (0..pngs.len())
        .map(|i| json!({ "sampler": 0, "source": i }))
        .collect();
    let mut nodes = nodes;
    let mut roots = mesh.roots.clone();
    let mut extensions_used = vec![EXTENSION];
    let mut root_extensions = serde_json::Map::new();
    if !settings.lights.is_empty() {
        extensions_used.push("KHR_lights_punctual");
        let mut lights = Vec::new();
        for (i, light) in settings.lights.iter().enumerate() {
            lights.push(khr_light(light));
            roots.push(nodes.len());
            nodes.push(light_node(light, i));
        }
        root_extensions.insert("KHR_lights_punctual".into(), json!({ "lights": lights }));
    }
    let extras = AssetExtras {
        ambient: settings.ambient.to_array(),
        cameras: settings.cameras.clone(),
    };
    let mut json = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("paintbake ", env!("CARGO_PKG_VERSION")),
            "extras": { "paintbake": extras }
        },
        "extensionsUsed": extensions_used,
        "scene": 0,
        "scenes": [{ "nodes": roots }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [material],
        "textures": textures,
        // Trilinear filtering and clamped edges: atlases do not tile.
        "samplers": [{ "magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071 }],
        "accessors": writer.accessors,
        "bufferViews": writer.views,
    });
    if !root_extensions.is_empty() {
        json["extensions"] = Value::Object(root_extensions);
    }
    Ok((
        GltfAsset {
            json,
            bin: writer.bin,
        },
        pngs,
    ))
}

/// Adds a custom mip chain (levels 1.., each half the size of the one before) to a
/// texture reference of the extension as `"mipLevels": [{ "index": t1 }, ...]`, one PNG texture per level, so
/// viewers can upload exactly these levels (docs/conventions.md). Nothing for an
/// automatic chain.
fn add_mip_levels<'a, T>(
    entry: &mut Value,
    images: &mut Vec<Image<'a>>,
    mips: &'a [Vec<T>],
    res: u32,
    image: impl Fn(&'a [T], u32) -> Image<'a>,
) {
    if mips.is_empty() {
        return;
    }
    let mut levels = Vec::new();
    for (i, texels) in mips.iter().enumerate() {
        let size = crate::mips::level_size(res, i as u32 + 1);
        images.push(image(texels, size));
        levels.push(json!({ "index": images.len() - 1 }));
    }
    entry["mipLevels"] = Value::Array(levels);
}

/// Writes the node tree and one mesh per mesh-bearing node; primitives use `material`.
fn write_nodes(
    mesh: &Mesh,
    writer: &mut BufferWriter,
    material: Option<usize>,
) -> Result<(Vec<Value>, Vec<Value>)> {
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    for node in &mesh.nodes {
        let mut json_node = serde_json::Map::new();
        if let Some(name) = &node.name {
            json_node.insert("name".into(), json!(name));
        }
        if node.local_from_parent != glam::Mat4::IDENTITY {
            json_node.insert(
                "matrix".into(),
                json!(node.local_from_parent.to_cols_array()),
            );
        }
        if !node.children.is_empty() {
            json_node.insert("children".into(), json!(node.children));
        }
        if !node.parts.is_empty() {
            let mut primitives = Vec::new();
            for &p in &node.parts {
                let part = &mesh.parts[p];
                let mut attributes = serde_json::Map::new();
                attributes.insert("POSITION".into(), json!(writer.vec3(&part.positions, true)));
                attributes.insert("NORMAL".into(), json!(writer.vec3(&part.normals, false)));
                match (&part.uvs, material) {
                    (Some(uvs), _) => {
                        attributes.insert("TEXCOORD_0".into(), json!(writer.vec2(uvs)));
                    }
                    (None, Some(_)) => {
                        return Err(Error::atlas(format!(
                            "{} has no atlas UVs to export",
                            part.label
                        )));
                    }
                    (None, None) => {}
                }
                if let Some(tangents) = &part.tangents {
                    attributes.insert("TANGENT".into(), json!(writer.vec4(tangents)));
                }
                let indices = writer.indices(&part.indices, part.positions.len());
                let mut primitive =
                    json!({ "attributes": attributes, "indices": indices, "mode": 4 });
                if let Some(m) = material {
                    primitive["material"] = json!(m);
                }
                primitives.push(primitive);
            }
            json_node.insert("mesh".into(), json!(meshes.len()));
            meshes.push(
                json!({ "name": node.name.clone().unwrap_or_default(), "primitives": primitives }),
            );
        }
        nodes.push(Value::Object(json_node));
    }
    Ok((nodes, meshes))
}

/// A .glb of the geometry alone (nodes, positions, normals, UVs where present), as the
/// demo writes its mesh and `init` will write unwrapped meshes.
pub fn mesh_glb(mesh: &Mesh) -> Result<Vec<u8>> {
    let mut writer = BufferWriter::default();
    let (nodes, meshes) = write_nodes(mesh, &mut writer, None)?;
    let json = json!({
        "asset": { "version": "2.0", "generator": concat!("paintbake ", env!("CARGO_PKG_VERSION")) },
        "scene": 0,
        "scenes": [{ "nodes": mesh.roots }],
        "nodes": nodes,
        "meshes": meshes,
        "accessors": writer.accessors,
        "bufferViews": writer.views,
    });
    Ok(to_glb(
        &GltfAsset {
            json,
            bin: writer.bin,
        },
        &[],
    ))
}

/// Packages as a binary .glb with the images embedded in the BIN chunk.
///
/// The image offsets are laid out first and the bytes copied once, straight into the
/// file: at 8192² the images are hundreds of megabytes, and a BIN chunk assembled on its
/// own would hold them a second time.
pub fn to_glb(asset: &GltfAsset, pngs: &[Vec<u8>]) -> Vec<u8> {
    let padded = |n: usize| n.next_multiple_of(4);
    let mut json = asset.json.clone();
    let mut views = json["bufferViews"].as_array().cloned().unwrap_or_default();
    let mut images = Vec::new();
    let mut bin_len = padded(asset.bin.len());
    for png in pngs {
        views.push(json!({ "buffer": 0, "byteOffset": bin_len, "byteLength": png.len() }));
        images.push(json!({ "bufferView": views.len() - 1, "mimeType": "image/png" }));
        bin_len = padded(bin_len + png.len());
    }
    json["bufferViews"] = Value::Array(views);
    if !images.is_empty() {
        json["images"] = Value::Array(images);
    }
    json["buffers"] = json!([{ "byteLength": bin_len }]);

    let mut json_bytes = serde_json::to_vec(&json).expect("JSON always serialises");
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin_len;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin_len as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    let bin_start = out.len();
    out.extend_from_slice(&asset.bin);
    for png in pngs {
        out.resize(bin_start + padded(out.len() - bin_start), 0);
        out.extend_from_slice(png);
    }
    out.resize(bin_start + bin_len, 0);
    debug_assert_eq!(out.len(), total);
    out
}

/// Packages as .gltf JSON plus a .bin and one PNG per image, named after `stem`.
/// Returns (file name, bytes) pairs; the first is the .gltf.
pub fn to_gltf_files(asset: &GltfAsset, pngs: &[Vec<u8>], stem: &str) -> Vec<(String, Vec<u8>)> {
    let mut json = asset.json.clone();
    let bin_name = format!("{stem}.bin");
    json["buffers"] = json!([{ "byteLength": asset.bin.len(), "uri": bin_name }]);
    let mut files = vec![(String::new(), Vec::new()), (bin_name, asset.bin.clone())];
    let mut images = Vec::new();
    for (i, png) in pngs.iter().enumerate() {
        let name = format!("{stem}_texture{i}.png");
        images.push(json!({ "uri": name }));
        files.push((name, png.clone()));
    }
    if !images.is_empty() {
        json["images"] = Value::Array(images);
    }
    files[0] = (
        format!("{stem}.gltf"),
        serde_json::to_vec_pretty(&json).expect("JSON always serialises"),
    );
    files
}

fn align4(bin: &mut Vec<u8>) {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
}

/// Appends vertex and index data to one buffer, one view per accessor.
#[derive(Default)]
struct BufferWriter {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl BufferWriter {
    fn view(&mut self, bytes: &[u8], target: u32) -> usize {
        align4(&mut self.bin);
        self.views.push(json!({
            "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len(), "target": target
        }));
        self.bin.extend_from_slice(bytes);
        self.views.len() - 1
    }

    fn floats(
        &mut self,
        values: &[f32],
        count: usize,
        kind: &str,
        min_max: Option<(Vec<f32>, Vec<f32>)>,
    ) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, 34962);
        let mut accessor =
            json!({ "bufferView": view, "componentType": 5126, "count": count, "type": kind });
        if let Some((min, max)) = min_max {
            accessor["min"] = json!(min);
            accessor["max"] = json!(max);
        }
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    fn vec3(&mut self, values: &[Vec3], with_bounds: bool) -> usize {
        let flat: Vec<f32> = values.iter().flat_map(|v| v.to_array()).collect();
        let bounds = with_bounds.then(|| {
            let min = values
                .iter()
                .fold(Vec3::splat(f32::INFINITY), |a, b| a.min(*b));
            let max = values
                .iter()
                .fold(Vec3::splat(f32::NEG_INFINITY), |a, b| a.max(*b));
            (min.to_array().to_vec(), max.to_array().to_vec())
        });
        self.floats(&flat, values.len(), "VEC3", bounds)
    }

    fn vec4(&mut self, values: &[Vec4]) -> usize {
        let flat: Vec<f32> = values.iter().flat_map(|v| v.to_array()).collect();
        self.floats(&flat, values.len(), "VEC4", None)
    }

    fn vec2(&mut self, values: &[Vec2]) -> usize {
        let flat: Vec<f32> = values.iter().flat_map(|v| v.to_array()).collect();
        self.floats(&flat, values.len(), "VEC2", None)
    }

    fn indices(&mut self, indices: &[u32], vertex_count: usize) -> usize {
        // 16-bit indices where they suffice halve the index data.
        let (bytes, component): (Vec<u8>, u32) = if vertex_count <= u16::MAX as usize {
            (
                indices
                    .iter()
                    .flat_map(|&i| (i as u16).to_le_bytes())
                    .collect(),
                5123,
            )
        } else {
            (indices.iter().flat_map(|i| i.to_le_bytes()).collect(), 5125)
        };
        let view = self.view(&bytes, 34963);
        self.accessors.push(json!({
            "bufferView": view, "componentType": component, "count": indices.len(), "type": "SCALAR"
        }));
        self.accessors.len() - 1
    }
}

/// A KHR_lights_punctual light: colour normalised to [0,1] with the scale as intensity,
/// and paintbake's exact terms in `extras` (KHR's physical falloff differs from c0..c2).
fn khr_light(light: &Light) -> Value {
    let scale = light.diffuse.max_element();
    let color = if scale > 0.0 {
        light.diffuse / scale
    } else {
        Vec3::ONE
    };
    let extras = LightExtras {
        diffuse: light.diffuse.to_array(),
        specular: light.specular.to_array(),
        attenuation: light.attenuation,
    };
    let mut value = json!({
        "color": color.to_array(),
        "intensity": scale,
        "extras": { "paintbake": extras }
    });
    match light.kind {
        LightKind::Point => value["type"] = json!("point"),
        LightKind::Directional => value["type"] = json!("directional"),
        LightKind::Spot {
            cos_inner,
            cos_outer,
        } => {
            value["type"] = json!("spot");
            let outer = cos_outer
                .clamp(-1.0, 1.0)
                .acos()
                .min(std::f32::consts::FRAC_PI_2);
            let inner = cos_inner.clamp(-1.0, 1.0).acos().min(outer * 0.999);
            value["spot"] = json!({ "innerConeAngle": inner, "outerConeAngle": outer });
        }
    }
    value
}

/// The node that places light `index`: KHR lights shine down their node's -Z.
fn light_node(light: &Light, index: usize) -> Value {
    let rotation = glam::Quat::from_rotation_arc(-Vec3::Z, light.direction.normalize_or(-Vec3::Z));
    let mut node = json!({
        "name": format!("light {index}"),
        "extensions": { "KHR_lights_punctual": { "light": index } }
    });
    if light.kind != LightKind::Directional {
        node["translation"] = json!(light.position.to_array());
    }
    if rotation.abs_diff_eq(glam::Quat::IDENTITY, 1e-7) {
        return node;
    }
    node["rotation"] = json!(rotation.normalize().to_array());
    node
}
