//! The exporter's edits to the input document (SPEC "Output": the input document with
//! additions).
//!
//! The JSON is edited as read, so every value the bake does not set stays exactly as the
//! artist's tool wrote it; what is added is appended (images, textures, a sampler,
//! accessors, light nodes), so every existing index keeps its meaning. The one structural
//! change is packaging: every buffer is merged into one binary buffer (the GLB's BIN chunk
//! or one .bin), the buffer views re-pointed at it, byte for byte the same data.
//!
//! Per painted material the edits are, and nothing else:
//! - images and textures for every atlas, named `<material>_lit`, `<material>_shade_<d>`,
//!   `<material>_coverage`, ... with one new sampler per wrap mode;
//! - on the material: `pbrMetallicRoughness.baseColorTexture` = the lit atlas (the base
//!   colour factor's RGB set to 1, since the painting is the colour; its alpha kept),
//!   `normalTexture` when bump images made a normal map, and the
//!   `PAINTBAKE_painted_shading` extension. Primitives without a material get a new one;
//! - on its primitives: a generated TEXCOORD_n, TANGENT for a normal map, and where the
//!   atlas split vertices, every attribute, morph target and the indices re-written
//!   through the split (the old accessors stay in the document, unreferenced).

use glam::{Vec2, Vec4};
use gltf_json::accessor::{ComponentType, Type};
use rayon::prelude::*;
use serde_json::{Map, Value, json};

use super::{ExportSettings, lights};
use crate::atlas::{AtlasSource, MaterialAtlas, Wrap};
use crate::bake::{Baked, ColourTexels};
use crate::document::Document;
use crate::document::accessor::{Elements, component_size, element_size};
use crate::error::{Error, Result};
use crate::extension::{
    AssetExtras, EXTENSION, EXTRAS_KEY, MipLevelRef, PaintedShading, ShadeLevelRef, TextureRef,
    ViewPaintingRef,
};
use crate::mesh::Mesh;

/// One painted material of the bake: its atlas and what was baked into it.
#[derive(Clone, Copy)]
pub struct PaintedMaterial<'a> {
    pub atlas: &'a MaterialAtlas,
    pub baked: &'a Baked,
}

/// An image the bake added, before packaging places it in the binary buffer or a file.
#[derive(Clone, Debug)]
pub struct NewImage {
    /// Its index in the document's `images`.
    pub index: usize,
    /// Its name (also the file name's stem for .gltf output).
    pub name: String,
    /// The encoded image: PNG from [`build`], KTX2 where `--ktx2` added or replaced it
    /// ([`super::basisu::attach`]).
    pub bytes: Vec<u8>,
    /// `image/png` or `image/ktx2`; packaging writes it and names .gltf side files by it.
    pub mime_type: &'static str,
}

/// The edited document: JSON, the one binary buffer, and the images the bake added.
#[derive(Clone, Debug)]
pub struct Edited {
    pub json: Value,
    pub bin: Vec<u8>,
    pub new_images: Vec<NewImage>,
}

/// Builds the edited document of `doc` with `materials` painted. `mesh` is the loaded
/// mesh after the atlas step (its parts' splits, generated UVs and tangents).
pub fn build(
    doc: &Document,
    mesh: &Mesh,
    materials: &[PaintedMaterial],
    settings: &ExportSettings,
) -> Result<Edited> {
    let mut writer = Writer::merge_buffers(doc);
    if materials.is_empty() {
        return Ok(Edited {
            json: writer.json,
            bin: writer.bin,
            new_images: Vec::new(),
        });
    }

    // Every atlas image of every material, encoded in parallel (largest first, so that a
    // big image does not run alone at the end). Huge images take turns instead: each is
    // encoded from an 8-bit copy of itself, and two such copies at once were the peak of
    // an 8192² bake.
    let mut listed: Vec<(usize, String, AtlasImage)> = Vec::new();
    let mut plans = Vec::new();
    for (m, painted) in materials.iter().enumerate() {
        plans.push(plan_material(painted, m, &mut listed));
    }
    let mut order: Vec<usize> = (0..listed.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(listed[i].2.size()));
    let (huge, rest): (Vec<usize>, Vec<usize>) = order
        .into_iter()
        .partition(|&i| listed[i].2.copy_bytes() >= HUGE_COPY_BYTES);
    let encode = |i: usize| -> Result<(usize, Vec<u8>)> { Ok((i, listed[i].2.encode()?)) };
    let (huge, rest) = rayon::join(
        || huge.into_iter().map(encode).collect::<Result<Vec<_>>>(),
        || {
            rest.into_par_iter()
                .with_max_len(1)
                .map(encode)
                .collect::<Result<Vec<_>>>()
        },
    );
    let mut encoded: Vec<(usize, Vec<u8>)> = huge?;
    encoded.extend(rest?);
    encoded.sort_by_key(|(i, _)| *i);

    // Images and textures: one of each per atlas, appended in listing order.
    let mut samplers = std::collections::HashMap::new();
    let mut texture_of = Vec::with_capacity(listed.len());
    let mut new_images = Vec::with_capacity(listed.len());
    for ((m, name, _), (_, bytes)) in listed.iter().zip(encoded) {
        let wrap = materials[*m].atlas.wrap;
        let sampler = *samplers
            .entry(wrap)
            .or_insert_with(|| writer.push("samplers", sampler_json(wrap)));
        let image = writer.push("images", json!({ "name": name, "mimeType": "image/png" }));
        new_images.push(NewImage {
            index: image,
            name: name.clone(),
            bytes,
            mime_type: "image/png",
        });
        texture_of.push(writer.push(
            "textures",
            json!({ "name": name, "sampler": sampler, "source": image }),
        ));
    }

    for (painted, plan) in materials.iter().zip(&plans) {
        let texcoord = painted.atlas.texcoord;
        let texture = |slot: usize| -> TextureRef {
            TextureRef {
                index: texture_of[slot] as u32,
                tex_coord: texcoord,
                mip_levels: Vec::new(),
            }
        };
        let with_mips = |slot: &ImageSlot| -> TextureRef {
            TextureRef {
                mip_levels: slot
                    .mips
                    .iter()
                    .map(|&s| MipLevelRef {
                        index: texture_of[s] as u32,
                    })
                    .collect(),
                ..texture(slot.level0)
            }
        };
        let extension = PaintedShading {
            shade_levels: plan
                .levels
                .iter()
                .map(|(shade, slot)| ShadeLevelRef {
                    shade: *shade,
                    texture: with_mips(slot),
                })
                .collect(),
            blend: settings.blend,
            shininess_texture: plan.shininess.map(texture),
            shininess_factor: settings.shininess,
            coverage_texture: Some(texture(plan.coverage)),
            view_paintings: plan
                .views
                .iter()
                .zip(&painted.baked.views)
                .map(|(view, baked)| ViewPaintingRef {
                    name: baked.name.clone(),
                    eye: baked.effect.eye.to_array(),
                    at: baked.effect.at.to_array(),
                    cutoff: baked.effect.cutoff,
                    falloff: baked.effect.falloff,
                    mask_texture: with_mips(&view.mask),
                    shade_levels: view
                        .levels
                        .iter()
                        .map(|(shade, slot)| ShadeLevelRef {
                            shade: *shade,
                            texture: with_mips(slot),
                        })
                        .collect(),
                })
                .collect(),
        };
        let lit = plan.levels.last().expect("a bake has a level").1.level0;
        let material = edit_material(
            &mut writer,
            painted.atlas,
            texture(lit),
            plan.normal.map(texture),
            &extension,
        )?;
        edit_primitives(
            &mut writer,
            doc,
            mesh,
            painted.atlas,
            material,
            plan.normal.is_some(),
        )?;
    }
    add_extension_used(&mut writer.json, EXTENSION);
    add_lights(&mut writer, doc, settings);
    add_asset_extras(&mut writer.json, settings);
    Ok(Edited {
        json: writer.json,
        bin: writer.bin,
        new_images,
    })
}

/// Where one atlas (and its custom mip levels) sits in the image list.
struct ImageSlot {
    level0: usize,
    mips: Vec<usize>,
}

struct ViewSlots {
    mask: ImageSlot,
    levels: Vec<(f32, ImageSlot)>,
}

/// The images of one material, as indices into the image list.
struct MaterialPlan {
    levels: Vec<(f32, ImageSlot)>,
    coverage: usize,
    shininess: Option<usize>,
    normal: Option<usize>,
    views: Vec<ViewSlots>,
}

/// One atlas image before encoding: borrowed from the bake, so listing them costs
/// nothing and they can be encoded in parallel.
#[derive(Clone, Copy)]
enum AtlasImage<'a> {
    /// Colour, written sRGB.
    Srgb(&'a ColourTexels, u32),
    /// Linear data in [0,1] (normal maps), written without the sRGB curve.
    Linear(&'a [Vec4], u32),
    /// One linear channel.
    Grey(&'a [f32], u32),
    /// 1 where covered, 0 elsewhere.
    Coverage(&'a [bool], u32),
}

/// Bytes of an image's 8-bit copy from which the image is encoded one at a time: an 8192²
/// colour atlas (192 MiB) is, a 4096² one (48 MiB) is not.
const HUGE_COPY_BYTES: usize = 128 << 20;

impl AtlasImage<'_> {
    /// Bytes of the 8-bit copy the encoder is given.
    fn copy_bytes(self) -> usize {
        let texels = (self.size() as usize).pow(2);
        match self {
            // Compact colour is its own 8-bit copy.
            AtlasImage::Srgb(ColourTexels::Srgb8(_), _) => 0,
            AtlasImage::Srgb(..) | AtlasImage::Linear(..) => texels * 3,
            AtlasImage::Grey(..) | AtlasImage::Coverage(..) => texels,
        }
    }

    fn size(self) -> u32 {
        match self {
            AtlasImage::Srgb(_, s)
            | AtlasImage::Linear(_, s)
            | AtlasImage::Grey(_, s)
            | AtlasImage::Coverage(_, s) => s,
        }
    }

    fn encode(self) -> Result<Vec<u8>> {
        match self {
            AtlasImage::Srgb(texels, size) => {
                let bytes = texels.srgb8(size as usize);
                super::encode_png_rgb8_with(&bytes, size, size, super::PngCompression::Small)
            }
            AtlasImage::Linear(texels, size) => super::encode_png_linear(texels, size, size),
            AtlasImage::Grey(values, size) => super::encode_png_grey(values, size, size),
            AtlasImage::Coverage(covered, size) => {
                let grey: Vec<u8> = covered.iter().map(|&c| if c { 255 } else { 0 }).collect();
                super::encode_png(&grey, size, size, image::ExtendedColorType::L8)
            }
        }
    }
}

/// A shade value as written in names: `0`, `0.5`, `1`.
pub fn shade_label(shade: f32) -> String {
    format!("{shade}")
}

/// Lists the images of material `m` (index into the bake's materials) into `listed`.
fn plan_material<'a>(
    painted: &PaintedMaterial<'a>,
    m: usize,
    listed: &mut Vec<(usize, String, AtlasImage<'a>)>,
) -> MaterialPlan {
    let baked = painted.baked;
    let res = baked.resolution;
    let material = &painted.atlas.name;
    let mut add = |name: String, image: AtlasImage<'a>| -> usize {
        listed.push((m, name, image));
        listed.len() - 1
    };
    fn chain<'a, M>(
        add: &mut impl FnMut(String, AtlasImage<'a>) -> usize,
        name: &str,
        level0: AtlasImage<'a>,
        mips: &'a [M],
        res: u32,
        image: impl Fn(&'a M, u32) -> AtlasImage<'a>,
    ) -> ImageSlot {
        let level0 = add(name.to_string(), level0);
        let mips = mips
            .iter()
            .enumerate()
            .map(|(i, texels)| {
                let level = i as u32 + 1;
                add(
                    format!("{name}_mip{level}"),
                    image(texels, crate::mips::level_size(res, level)),
                )
            })
            .collect();
        ImageSlot { level0, mips }
    }
    let top = baked.levels.len() - 1;
    let levels = baked
        .levels
        .iter()
        .enumerate()
        .map(|(i, level)| {
            let name = if i == top {
                format!("{material}_lit")
            } else {
                format!("{material}_shade_{}", shade_label(level.shade))
            };
            let slot = chain(
                &mut add,
                &name,
                AtlasImage::Srgb(&level.texels, res),
                &level.mips,
                res,
                AtlasImage::Srgb,
            );
            (level.shade, slot)
        })
        .collect();
    let coverage = add(
        format!("{material}_coverage"),
        AtlasImage::Coverage(&baked.covered, res),
    );
    let shininess = baked.shininess.as_ref().map(|values| {
        add(
            format!("{material}_shininess"),
            AtlasImage::Grey(values, res),
        )
    });
    let normal = baked.normals.as_ref().map(|normals| {
        add(
            format!("{material}_normal"),
            AtlasImage::Linear(normals, res),
        )
    });
    let views = baked
        .views
        .iter()
        .map(|view| {
            let stem = format!("{material}_view_{}", view.name);
            let mask = chain(
                &mut add,
                &format!("{stem}_mask"),
                AtlasImage::Grey(&view.mask, res),
                &view.mask_mips,
                res,
                |mask, size| AtlasImage::Grey(mask, size),
            );
            let levels = view
                .levels
                .iter()
                .map(|level| {
                    let slot = chain(
                        &mut add,
                        &format!("{stem}_shade_{}", shade_label(level.shade)),
                        AtlasImage::Srgb(&level.texels, res),
                        &level.mips,
                        res,
                        AtlasImage::Srgb,
                    );
                    (level.shade, slot)
                })
                .collect();
            ViewSlots { mask, levels }
        })
        .collect();
    MaterialPlan {
        levels,
        coverage,
        shininess,
        normal,
        views,
    }
}

/// The sampler of the bake's textures: trilinear, wrapping as the atlas does.
fn sampler_json(wrap: [Wrap; 2]) -> Value {
    let gl = |w: Wrap| match w {
        Wrap::Clamp => 33071,
        Wrap::Repeat => 10497,
    };
    json!({ "magFilter": 9729, "minFilter": 9987, "wrapS": gl(wrap[0]), "wrapT": gl(wrap[1]) })
}

/// A textureInfo for the core material slots.
fn texture_info(texture: &TextureRef) -> Value {
    let mut info = json!({ "index": texture.index });
    if texture.tex_coord != 0 {
        info["texCoord"] = json!(texture.tex_coord);
    }
    info
}

/// Sets the painted material's core textures and extension; returns its index (a new
/// material for primitives that had none).
fn edit_material(
    writer: &mut Writer,
    atlas: &MaterialAtlas,
    lit: TextureRef,
    normal: Option<TextureRef>,
    extension: &PaintedShading,
) -> Result<usize> {
    let extension = crate::extension::to_clean_json(extension);
    let index = match atlas.material {
        Some(index) => index,
        None => writer.push(
            "materials",
            json!({ "name": atlas.name, "pbrMetallicRoughness": { "metallicFactor": 0.0, "roughnessFactor": 1.0 } }),
        ),
    };
    let material = writer.json["materials"]
        .get_mut(index)
        .and_then(Value::as_object_mut)
        .ok_or_else(|| Error::invalid("export", format!("material {index} is not an object")))?;
    let pbr = object_entry(material, "pbrMetallicRoughness");
    pbr.insert("baseColorTexture".into(), texture_info(&lit));
    // The painting is the colour: a base colour factor would tint it. Its alpha (the
    // material's opacity) is the artist's and stays.
    if let Some(factor) = pbr.get_mut("baseColorFactor").and_then(Value::as_array_mut)
        && factor.len() == 4
    {
        for c in factor.iter_mut().take(3) {
            *c = json!(1.0);
        }
    }
    if let Some(normal) = normal {
        material.insert("normalTexture".into(), texture_info(&normal));
    }
    object_entry(material, "extensions").insert(EXTENSION.into(), extension);
    Ok(index)
}

/// The object at `key` of `object`, created empty when absent (or not an object).
fn object_entry<'a>(object: &'a mut Map<String, Value>, key: &str) -> &'a mut Map<String, Value> {
    let entry = object.entry(key).or_insert_with(|| json!({}));
    if !entry.is_object() {
        *entry = json!({});
    }
    entry.as_object_mut().expect("made an object above")
}

/// What the atlas forces on the material's primitives: the material for primitives that
/// had none, a generated TEXCOORD_n, TANGENT for a normal map, and every attribute
/// re-written through vertex splits. Each primitive is edited once, however many nodes
/// place it.
fn edit_primitives(
    writer: &mut Writer,
    doc: &Document,
    mesh: &Mesh,
    atlas: &MaterialAtlas,
    material: usize,
    with_tangents: bool,
) -> Result<()> {
    for &p in &atlas.parts {
        let part = &mesh.parts[p];
        if part.instance_of.is_some() {
            continue;
        }
        let Some(source) = &part.source else {
            return Err(Error::invalid(
                "export",
                format!("{} was not loaded from the document", part.label),
            ));
        };
        let label = &part.label;
        let mut primitive =
            writer.json["meshes"][source.mesh]["primitives"][source.primitive].take();
        if atlas.material.is_none() {
            primitive["material"] = json!(material);
        }
        if let Some(remap) = &source.remap {
            let mut attributes = primitive["attributes"]
                .as_object()
                .cloned()
                .unwrap_or_default();
            for (name, accessor) in attributes.iter_mut() {
                *accessor =
                    json!(writer.gathered(doc, accessor, remap, &format!("{label}: {name}"))?);
            }
            primitive["attributes"] = Value::Object(attributes);
            if let Some(targets) = primitive.get_mut("targets").and_then(Value::as_array_mut) {
                for (k, target) in targets.iter_mut().enumerate() {
                    if let Some(target) = target.as_object_mut() {
                        for (name, accessor) in target.iter_mut() {
                            *accessor = json!(writer.gathered(
                                doc,
                                accessor,
                                remap,
                                &format!("{label}: targets[{k}].{name}")
                            )?);
                        }
                    }
                }
            }
            primitive["indices"] = json!(writer.indices(&part.indices, part.positions.len()));
            // The split triangles are a list, whatever the input's strips or fans were.
            if let Some(object) = primitive.as_object_mut() {
                object.remove("mode");
            }
        }
        let attributes = primitive["attributes"]
            .as_object_mut()
            .ok_or_else(|| Error::invalid("export", format!("{label} has no attributes")))?;
        if atlas.source == AtlasSource::Xatlas {
            // The generated set, and copies of the last set before it where a primitive
            // has fewer sets than the material's others (TEXCOORD_n must be contiguous).
            for n in 0..=atlas.texcoord {
                let key = format!("TEXCOORD_{n}");
                if attributes.contains_key(&key) {
                    continue;
                }
                let uvs = &source.uv_sets[n as usize];
                attributes.insert(key, json!(writer.vec2(uvs)));
            }
        }
        if with_tangents && let Some(tangents) = &part.tangents {
            attributes.insert("TANGENT".into(), json!(writer.vec4(tangents)));
        }
        writer.json["meshes"][source.mesh]["primitives"][source.primitive] = primitive;
    }
    Ok(())
}

/// Adds `name` to `extensionsUsed` unless it is there (never to extensionsRequired).
pub(crate) fn add_extension_used(json: &mut Value, name: &str) {
    let used = json
        .as_object_mut()
        .expect("a document is an object")
        .entry("extensionsUsed")
        .or_insert_with(|| json!([]));
    if let Some(list) = used.as_array_mut()
        && !list.iter().any(|v| v == name)
    {
        list.push(json!(name));
    }
}

/// The scene's lights as KHR_lights_punctual lights on new nodes of the default scene,
/// after any lights the document already has.
fn add_lights(writer: &mut Writer, doc: &Document, settings: &ExportSettings) {
    if settings.lights.is_empty() {
        return;
    }
    add_extension_used(&mut writer.json, "KHR_lights_punctual");
    let root = writer
        .json
        .as_object_mut()
        .expect("a document is an object");
    let extensions = object_entry(root, "extensions");
    let khr = object_entry(extensions, "KHR_lights_punctual");
    let list = khr.entry("lights").or_insert_with(|| json!([]));
    if !list.is_array() {
        *list = json!([]);
    }
    let list = list.as_array_mut().expect("made an array above");
    let first = list.len();
    for light in &settings.lights {
        list.push(lights::khr_light(light, settings.centre));
    }
    let scene = doc.default_scene().unwrap_or(0);
    for (k, light) in settings.lights.iter().enumerate() {
        let node = writer.push("nodes", lights::light_node(light, first + k));
        let scene = &mut writer.json["scenes"][scene];
        if let Some(object) = scene.as_object_mut() {
            let nodes = object.entry("nodes").or_insert_with(|| json!([]));
            if let Some(nodes) = nodes.as_array_mut() {
                nodes.push(json!(node));
            }
        }
    }
}

/// Records the ambient term and painting cameras in `asset.extras.paintbake`, beside any
/// extras the asset has. Extras that are not an object are left alone (there is no room
/// for a key in them); the renderer then falls back to no ambient.
fn add_asset_extras(json: &mut Value, settings: &ExportSettings) {
    let extras = AssetExtras {
        ambient: settings.ambient.to_array(),
        cameras: settings.cameras.clone(),
    };
    let asset = &mut json["asset"];
    let Some(asset) = asset.as_object_mut() else {
        return;
    };
    let slot = asset.entry("extras").or_insert_with(|| json!({}));
    if let Some(object) = slot.as_object_mut() {
        object.insert(EXTRAS_KEY.into(), crate::extension::to_clean_json(&extras));
    }
}

/// The document being edited and its one binary buffer.
struct Writer {
    json: Value,
    bin: Vec<u8>,
}

impl Writer {
    /// The document with every buffer merged into one: each buffer's bytes (exactly its
    /// byteLength) at a 16-byte aligned offset, and every buffer view re-pointed. A single
    /// buffer keeps its offsets; the buffers array is set at packaging.
    fn merge_buffers(doc: &Document) -> Self {
        let mut json = doc.json.clone();
        let mut bin = Vec::new();
        let mut base = Vec::with_capacity(doc.buffers.len());
        for (buffer, declared) in doc.buffers.iter().zip(&doc.root.buffers) {
            bin.resize(bin.len().next_multiple_of(16), 0);
            base.push(bin.len() as u64);
            bin.extend_from_slice(&buffer[..declared.byte_length.0 as usize]);
        }
        if let Some(views) = json["bufferViews"].as_array_mut() {
            for view in views {
                let buffer = view["buffer"].as_u64().unwrap_or(0) as usize;
                let offset = base.get(buffer).copied().unwrap_or(0);
                if buffer != 0 || offset != 0 {
                    view["buffer"] = json!(0);
                    let own = view["byteOffset"].as_u64().unwrap_or(0);
                    view["byteOffset"] = json!(own + offset);
                }
            }
        }
        Writer { json, bin }
    }

    /// Appends `value` to the top-level array `array` (created when absent); returns its
    /// index.
    fn push(&mut self, array: &str, value: Value) -> usize {
        let root = self.json.as_object_mut().expect("a document is an object");
        let list = root.entry(array).or_insert_with(|| json!([]));
        if !list.is_array() {
            *list = json!([]);
        }
        let list = list.as_array_mut().expect("made an array above");
        list.push(value);
        list.len() - 1
    }

    /// Appends `bytes` as a buffer view.
    fn view(&mut self, bytes: &[u8], target: u32, stride: Option<usize>) -> usize {
        self.bin.resize(self.bin.len().next_multiple_of(4), 0);
        let mut view = json!({
            "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len(), "target": target
        });
        if let Some(stride) = stride {
            view["byteStride"] = json!(stride);
        }
        self.bin.extend_from_slice(bytes);
        self.push("bufferViews", view)
    }

    /// Appends a vertex attribute accessor for `elements`, with min/max when `bounds`.
    /// Elements that are not a multiple of four bytes get a padded stride, as glTF
    /// requires of vertex attributes.
    fn attribute(&mut self, elements: &Elements, bounds: bool) -> usize {
        let size = element_size(elements.component, elements.kind);
        let stride = size.next_multiple_of(4);
        let view = if stride == size {
            self.view(&elements.bytes, 34962, None)
        } else {
            let mut padded = Vec::with_capacity(elements.count * stride);
            for element in elements.bytes.chunks_exact(size) {
                padded.extend_from_slice(element);
                padded.resize(padded.len() + stride - size, 0);
            }
            self.view(&padded, 34962, Some(stride))
        };
        let mut accessor = json!({
            "bufferView": view,
            "componentType": component_code(elements.component),
            "count": elements.count,
            "type": crate::document::accessor::type_name(elements.kind),
        });
        if elements.normalized {
            accessor["normalized"] = json!(true);
        }
        if bounds && let Some((min, max)) = elements.bounds() {
            accessor["min"] = json!(min);
            accessor["max"] = json!(max);
        }
        self.push("accessors", accessor)
    }

    /// A new accessor holding accessor `old`'s elements gathered through `remap`; min/max
    /// are written when the old one had them, and always for positions.
    fn gathered(
        &mut self,
        doc: &Document,
        old: &Value,
        remap: &[u32],
        what: &str,
    ) -> Result<usize> {
        let index = old
            .as_u64()
            .ok_or_else(|| doc.error(format!("{what}: the accessor index is not a number")))?
            as usize;
        let elements = doc.elements(index, what)?;
        if let Some(&bad) = remap.iter().find(|&&v| v as usize >= elements.count) {
            return Err(doc.error(format!(
                "{what}: accessor {index} has {} elements, fewer than vertex {bad} needs",
                elements.count
            )));
        }
        let had_bounds = doc.json["accessors"][index].get("min").is_some();
        let bounds = had_bounds || what.ends_with("POSITION");
        Ok(self.attribute(&elements.gather(remap), bounds))
    }

    fn floats(&mut self, values: Vec<f32>, count: usize, kind: Type) -> usize {
        let bytes = bytemuck::cast_slice(&values).to_vec();
        self.attribute(
            &Elements {
                component: ComponentType::F32,
                kind,
                normalized: false,
                count,
                bytes,
            },
            false,
        )
    }

    fn vec2(&mut self, values: &[Vec2]) -> usize {
        let flat: Vec<f32> = values.iter().flat_map(|v| v.to_array()).collect();
        self.floats(flat, values.len(), Type::Vec2)
    }

    fn vec4(&mut self, values: &[Vec4]) -> usize {
        let flat: Vec<f32> = values.iter().flat_map(|v| v.to_array()).collect();
        self.floats(flat, values.len(), Type::Vec4)
    }

    /// An index accessor, 16-bit where the vertex count allows.
    fn indices(&mut self, indices: &[u32], vertex_count: usize) -> usize {
        let (bytes, component): (Vec<u8>, ComponentType) = if vertex_count <= u16::MAX as usize {
            (
                indices
                    .iter()
                    .flat_map(|&i| (i as u16).to_le_bytes())
                    .collect(),
                ComponentType::U16,
            )
        } else {
            (
                indices.iter().flat_map(|i| i.to_le_bytes()).collect(),
                ComponentType::U32,
            )
        };
        debug_assert_eq!(bytes.len(), indices.len() * component_size(component));
        let view = self.view(&bytes, 34963, None);
        self.push(
            "accessors",
            json!({
                "bufferView": view, "componentType": component_code(component),
                "count": indices.len(), "type": "SCALAR"
            }),
        )
    }
}

/// The GL enum of a component type.
fn component_code(component: ComponentType) -> u32 {
    match component {
        ComponentType::I8 => 5120,
        ComponentType::U8 => 5121,
        ComponentType::I16 => 5122,
        ComponentType::U16 => 5123,
        ComponentType::U32 => 5125,
        ComponentType::F32 => 5126,
    }
}
