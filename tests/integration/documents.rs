//! The inputs real pipelines produce, the UV rule as the bake applies it, and what the
//! exporter writes back: documents made in code, one property at a time.
//!
//! Each case writes a small glTF (a quad of two triangles, or two quads) in the form under
//! test, bakes it with one orthographic painting from the front, and checks what the
//! issue asks: quantised, sparse, non-indexed, strip, fan, external and data-URI inputs all
//! load and bake; compressed geometry is refused with the way out; the UV rule decides as
//! written and the report says why; nothing painted gives the input back value for value;
//! instances share their primitive's texels.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use paintbake::atlas::AtlasSource;
use paintbake::document::Document;
use paintbake::mesh::gltf_load;
use paintbake::pipeline::Outcome;
use serde_json::{Value, json};

use paintbake_tests::paths::scratch_dir;
use paintbake_tests::scenes::bake_default;
use paintbake_tests::validator::validate_gltf;

/// A unit quad facing +Z at z = 0 from (-0.5,-0.5) to (0.5,0.5): positions, normals, UVs.
fn quad(uv_min: [f32; 2], uv_max: [f32; 2]) -> (Vec<[f32; 3]>, Vec<[f32; 2]>) {
    let p = vec![
        [-0.5, -0.5, 0.0],
        [0.5, -0.5, 0.0],
        [0.5, 0.5, 0.0],
        [-0.5, 0.5, 0.0],
    ];
    // glTF's v runs down the image: the quad's bottom has the larger v.
    let uv = vec![
        [uv_min[0], uv_max[1]],
        [uv_max[0], uv_max[1]],
        [uv_max[0], uv_min[1]],
        [uv_min[0], uv_min[1]],
    ];
    (p, uv)
}

/// Appends `bytes` as a buffer view of `bin`; returns its index in `views`.
fn view(bin: &mut Vec<u8>, views: &mut Vec<Value>, bytes: &[u8]) -> usize {
    bin.resize(bin.len().next_multiple_of(4), 0);
    views.push(json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len() }));
    bin.extend_from_slice(bytes);
    views.len() - 1
}

fn f32s(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

/// A document of one quad primitive with float POSITION/NORMAL/TEXCOORD_0 and u16
/// indices; `bin` is returned beside the JSON (no buffers entry yet).
fn quad_document(uv_min: [f32; 2], uv_max: [f32; 2]) -> (Value, Vec<u8>) {
    let (p, uv) = quad(uv_min, uv_max);
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let pos = view(&mut bin, &mut views, &f32s(p.iter().flatten().copied()));
    let nor = view(&mut bin, &mut views, &f32s([0.0, 0.0, 1.0].repeat(4)));
    let tex = view(&mut bin, &mut views, &f32s(uv.iter().flatten().copied()));
    let idx = view(
        &mut bin,
        &mut views,
        &[0u16, 1, 2, 0, 2, 3]
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect::<Vec<_>>(),
    );
    let json = json!({
        "asset": { "version": "2.0", "generator": "paintbake tests", "copyright": "CC0" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "name": "quad", "mesh": 0, "extras": { "kept": [1, 2, 3] } }],
        "meshes": [{ "name": "quad", "primitives": [{
            "attributes": { "POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2 }, "indices": 3, "material": 0 }] }],
        "materials": [{ "name": "paint", "doubleSided": true, "emissiveFactor": [0.1, 0.2, 0.3],
                        "extensions": { "VENDOR_unknown": { "keep": "me" } } }],
        "extensionsUsed": ["VENDOR_unknown"],
        "accessors": [
            { "bufferView": pos, "componentType": 5126, "count": 4, "type": "VEC3",
              "min": [-0.5, -0.5, 0.0], "max": [0.5, 0.5, 0.0] },
            { "bufferView": nor, "componentType": 5126, "count": 4, "type": "VEC3" },
            { "bufferView": tex, "componentType": 5126, "count": 4, "type": "VEC2" },
            { "bufferView": idx, "componentType": 5123, "count": 6, "type": "SCALAR" }
        ],
        "bufferViews": views,
    });
    (json, bin)
}

/// Writes `json` + `bin` as a .glb at `path`.
fn write_glb(path: &Path, mut json: Value, bin: &[u8]) {
    let mut bin = bin.to_vec();
    bin.resize(bin.len().next_multiple_of(4), 0);
    json["buffers"] = json!([{ "byteLength": bin.len() }]);
    std::fs::write(
        path,
        paintbake::export::package::glb_bytes(&json, &bin).unwrap(),
    )
    .unwrap();
}

/// A scene of one orthographic painting from +Z, in `dir` with the mesh `mesh`; the
/// painting is a smooth gradient so that texels can be told apart.
fn write_scene(dir: &Path, mesh: &str, uv: &str, extra_atlas: &str) -> PathBuf {
    let size = 64u32;
    for (name, scale) in [("dark.png", 0.2f32), ("lit.png", 1.0)] {
        let image = image::RgbImage::from_fn(size, size, |x, y| {
            let r = (x as f32 / size as f32 * 200.0 * scale) as u8;
            let g = (y as f32 / size as f32 * 200.0 * scale) as u8;
            image::Rgb([r, g, (100.0 * scale) as u8])
        });
        image.save(dir.join(name)).unwrap();
    }
    let scene = format!(
        r#"mesh = "{mesh}"
[atlas]
uv = "{uv}"
resolution = 64
padding = 2
{extra_atlas}
[[painting]]
name = "front"
camera = {{ eye = [0, 0, 2], at = [0, 0, 0], ortho_height = 1.2 }}
shades = [ {{ value = 0.0, image = "dark.png" }}, {{ value = 1.0, image = "lit.png" }} ]
"#
    );
    let path = dir.join("scene.toml");
    std::fs::write(&path, scene).unwrap();
    path
}

fn bake(dir: &Path, scene: &Path) -> Outcome {
    bake_default(scene, &dir.join("out.glb")).unwrap_or_else(|e| panic!("{}: {e}", scene.display()))
}

#[test]
fn quantised_sparse_unindexed_strip_and_fan_inputs_load_and_bake() {
    type Edit = fn(&mut Value, &mut Vec<u8>);
    let cases: [(&str, Edit); 6] = [
        ("float (reference)", |_, _| {}),
        (
            "KHR_mesh_quantization: i16 positions, i8 normals, u16 UVs",
            |json, bin| {
                let mut views: Vec<Value> = json["bufferViews"].as_array().unwrap().clone();
                let positions: Vec<u8> = [
                    [-1i16, -1, 0, 0],
                    [1, -1, 0, 0],
                    [1, 1, 0, 0],
                    [-1, 1, 0, 0],
                ]
                .iter()
                .flatten()
                .flat_map(|c| (c * 32767).to_le_bytes())
                .collect();
                let p = view(bin, &mut views, &positions);
                let n = view(bin, &mut views, &[0u8, 0, 127, 0].repeat(4));
                // 0.1 and 0.9 of 65535: the reference's UVs.
                let uvs: Vec<u8> = [
                    [6554u16, 58982],
                    [58982, 58982],
                    [58982, 6554],
                    [6554, 6554],
                ]
                .iter()
                .flatten()
                .flat_map(|c| c.to_le_bytes())
                .collect();
                let t = view(bin, &mut views, &uvs);
                // Vertex attributes must be 4-byte aligned: padded strides.
                views[p]["byteStride"] = json!(8);
                views[n]["byteStride"] = json!(4);
                json["bufferViews"] = json!(views);
                let accessors = json["accessors"].as_array_mut().unwrap();
                accessors[0] = json!({ "bufferView": p, "componentType": 5122, "normalized": true, "count": 4,
                                   "type": "VEC3", "min": [-32767, -32767, 0], "max": [32767, 32767, 0] });
                accessors[1] = json!({ "bufferView": n, "componentType": 5120, "normalized": true, "count": 4, "type": "VEC3" });
                accessors[2] = json!({ "bufferView": t, "componentType": 5123, "normalized": true, "count": 4, "type": "VEC2" });
                // The quantised quad spans -0.5..0.5 through the node's scale.
                json["nodes"][0]["scale"] = json!([0.5, 0.5, 1.0]);
                json["extensionsUsed"]
                    .as_array_mut()
                    .unwrap()
                    .push(json!("KHR_mesh_quantization"));
                json["extensionsRequired"] = json!(["KHR_mesh_quantization"]);
            },
        ),
        ("sparse TEXCOORD_0 over zeros", |json, bin| {
            let mut views: Vec<Value> = json["bufferViews"].as_array().unwrap().clone();
            let indices = view(bin, &mut views, &[0u8, 1, 2, 3]);
            let (_, uv) = quad([0.1, 0.1], [0.9, 0.9]);
            let values = view(bin, &mut views, &f32s(uv.iter().flatten().copied()));
            json["bufferViews"] = json!(views);
            json["accessors"][2] = json!({ "componentType": 5126, "count": 4, "type": "VEC2",
                "sparse": { "count": 4, "indices": { "bufferView": indices, "componentType": 5121 },
                            "values": { "bufferView": values } } });
        }),
        ("non-indexed", |json, bin| {
            let (p, uv) = quad([0.1, 0.1], [0.9, 0.9]);
            let order = [0usize, 1, 2, 0, 2, 3];
            let mut views: Vec<Value> = json["bufferViews"].as_array().unwrap().clone();
            let pv = view(bin, &mut views, &f32s(order.iter().flat_map(|&i| p[i])));
            let nv = view(bin, &mut views, &f32s([0.0, 0.0, 1.0].repeat(6)));
            let tv = view(bin, &mut views, &f32s(order.iter().flat_map(|&i| uv[i])));
            json["bufferViews"] = json!(views);
            let accessors = json["accessors"].as_array_mut().unwrap();
            accessors[0] = json!({ "bufferView": pv, "componentType": 5126, "count": 6, "type": "VEC3",
                                   "min": [-0.5, -0.5, 0.0], "max": [0.5, 0.5, 0.0] });
            accessors[1] =
                json!({ "bufferView": nv, "componentType": 5126, "count": 6, "type": "VEC3" });
            accessors[2] =
                json!({ "bufferView": tv, "componentType": 5126, "count": 6, "type": "VEC2" });
            json["meshes"][0]["primitives"][0]
                .as_object_mut()
                .unwrap()
                .remove("indices");
        }),
        ("triangle strip", |json, bin| {
            let mut views: Vec<Value> = json["bufferViews"].as_array().unwrap().clone();
            let strip = view(
                bin,
                &mut views,
                &[0u16, 1, 3, 2]
                    .iter()
                    .flat_map(|i| i.to_le_bytes())
                    .collect::<Vec<_>>(),
            );
            json["bufferViews"] = json!(views);
            json["accessors"][3] =
                json!({ "bufferView": strip, "componentType": 5123, "count": 4, "type": "SCALAR" });
            json["meshes"][0]["primitives"][0]["mode"] = json!(5);
        }),
        ("triangle fan", |json, bin| {
            let mut views: Vec<Value> = json["bufferViews"].as_array().unwrap().clone();
            let fan = view(
                bin,
                &mut views,
                &[0u16, 1, 2, 3]
                    .iter()
                    .flat_map(|i| i.to_le_bytes())
                    .collect::<Vec<_>>(),
            );
            json["bufferViews"] = json!(views);
            json["accessors"][3] =
                json!({ "bufferView": fan, "componentType": 5123, "count": 4, "type": "SCALAR" });
            json["meshes"][0]["primitives"][0]["mode"] = json!(6);
        }),
    ];
    let mut reference: Option<Vec<glam::Vec3>> = None;
    for (case, edit) in cases {
        let dir = scratch_dir(&format!(
            "documents_input_{}",
            case.split(':')
                .next()
                .unwrap()
                .replace([' ', '('], "_")
                .replace(')', "")
        ));
        let (mut json, mut bin) = quad_document([0.1, 0.1], [0.9, 0.9]);
        edit(&mut json, &mut bin);
        write_glb(&dir.join("mesh.glb"), json, &bin);
        let scene = write_scene(&dir, "mesh.glb", "existing", "");
        let outcome = bake(&dir, &scene);
        let baked = outcome.baked();
        println!(
            "{case}: {} triangles, coverage {:.4}",
            outcome.report.mesh.triangles, baked.stats.coverage
        );
        assert_eq!(outcome.report.mesh.triangles, 2, "{case}");
        assert!(
            baked.stats.coverage > 0.99,
            "{case}: coverage {}",
            baked.stats.coverage
        );
        validate_gltf(&dir.join("out.glb")).assert_clean();
        // Every form is the same quad in the same UVs: the lit atlas agrees with the float
        // reference within 8-bit quantisation of the inputs.
        let lit = baked.highest().texels.linear().into_owned();
        match &reference {
            None => reference = Some(lit),
            Some(r) => {
                let worst = r
                    .iter()
                    .zip(&lit)
                    .map(|(a, b)| (*a - *b).abs().max_element())
                    .fold(0f32, f32::max);
                assert!(
                    worst < 0.02,
                    "{case}: differs from the float reference by {worst}"
                );
            }
        }
    }
}

#[test]
fn gltf_with_external_and_data_uri_files_loads_and_bakes_to_both_layouts() {
    let dir = scratch_dir("documents_external");
    let (mut json, bin) = quad_document([0.1, 0.1], [0.9, 0.9]);
    std::fs::create_dir_all(dir.join("side")).unwrap();
    std::fs::write(dir.join("side/quad data.bin"), &bin).unwrap();
    json["buffers"] = json!([{ "byteLength": bin.len(), "uri": "side/quad%20data.bin" }]);
    // An artist's texture in a file, and one as a data URI.
    let png = image::RgbImage::from_pixel(4, 4, image::Rgb([200, 10, 10]));
    png.save(dir.join("side/albedo.png")).unwrap();
    let mut bytes = Vec::new();
    image::DynamicImage::ImageRgb8(png)
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .unwrap();
    let data_uri = format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bytes)
    );
    json["images"] = json!([{ "uri": "side/albedo.png" }, { "uri": data_uri }]);
    json["textures"] = json!([{ "source": 0 }, { "source": 1 }]);
    json["materials"][0]["occlusionTexture"] = json!({ "index": 1 });
    std::fs::write(
        dir.join("mesh.gltf"),
        serde_json::to_vec_pretty(&json).unwrap(),
    )
    .unwrap();
    let scene = write_scene(&dir, "mesh.gltf", "existing", "");
    let outcome = bake(&dir, &scene);
    assert!(outcome.baked().stats.coverage > 0.99);
    validate_gltf(&dir.join("out.glb")).assert_clean();
    // The .glb carries the artist's images inside it.
    let out = Document::load(&dir.join("out.glb")).unwrap();
    for image in 0..2 {
        let (bytes, _) = out
            .image_bytes(image, &mut |_| panic!("the .glb reads no file"))
            .unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "image {image} is embedded");
    }
    // As .gltf + files into another folder, the artist's image file travels with it.
    let elsewhere = dir.join("elsewhere");
    bake_default(&scene, &elsewhere.join("baked.gltf")).unwrap();
    assert!(elsewhere.join("side/albedo.png").is_file());
    assert!(elsewhere.join("baked.bin").is_file());
    assert!(elsewhere.join("baked_paint_lit.png").is_file());
    validate_gltf(&elsewhere.join("baked.gltf")).assert_clean();
}

#[test]
fn compressed_geometry_is_refused_with_the_way_out() {
    for name in ["KHR_draco_mesh_compression", "EXT_meshopt_compression"] {
        let (mut json, bin) = quad_document([0.1, 0.1], [0.9, 0.9]);
        json["extensionsUsed"] = json!([name]);
        json["extensionsRequired"] = json!([name]);
        json["buffers"] = json!([{ "byteLength": bin.len() }]);
        let glb = paintbake::export::package::glb_bytes(&json, &bin).unwrap();
        let err = gltf_load::from_bytes(&glb, Path::new("packed.glb"), &mut |_| unreachable!())
            .unwrap_err()
            .to_string();
        println!("{name}: {err}");
        assert!(
            err.starts_with("packed.glb: ") && err.contains(name) && err.contains("decompress"),
            "{err}"
        );
    }
}

/// Bakes a quad whose UVs are `uvs` (four corners) under a sampler with `wrap` and
/// returns the report's atlas decision for its material.
fn decide(
    case: &str,
    uvs: [[f32; 2]; 4],
    wrap: Option<u32>,
    second_uvs: Option<[[f32; 2]; 4]>,
    uv: &str,
) -> Result<paintbake::atlas::MaterialAtlas, String> {
    let dir = scratch_dir(&format!("documents_rule_{case}_{uv}"));
    let (mut json, mut bin) = quad_document([0.1, 0.1], [0.9, 0.9]);
    let mut views: Vec<Value> = json["bufferViews"].as_array().unwrap().clone();
    let t = view(&mut bin, &mut views, &f32s(uvs.iter().flatten().copied()));
    json["accessors"][2] =
        json!({ "bufferView": t, "componentType": 5126, "count": 4, "type": "VEC2" });
    if let Some(second) = second_uvs {
        // A second quad beside the first, in the same material, with its own UVs.
        let (p, _) = quad([0.0, 0.0], [1.0, 1.0]);
        let moved: Vec<f32> = p.iter().flat_map(|v| [v[0] + 1.5, v[1], v[2]]).collect();
        let pv = view(&mut bin, &mut views, &f32s(moved));
        let tv = view(
            &mut bin,
            &mut views,
            &f32s(second.iter().flatten().copied()),
        );
        let accessors = json["accessors"].as_array_mut().unwrap();
        accessors.push(
            json!({ "bufferView": pv, "componentType": 5126, "count": 4, "type": "VEC3",
                                "min": [1.0, -0.5, 0.0], "max": [2.0, 0.5, 0.0] }),
        );
        accessors
            .push(json!({ "bufferView": tv, "componentType": 5126, "count": 4, "type": "VEC2" }));
        let (p_index, t_index) = (accessors.len() - 2, accessors.len() - 1);
        json["meshes"][0]["primitives"].as_array_mut().unwrap().push(json!({
            "attributes": { "POSITION": p_index, "NORMAL": 1, "TEXCOORD_0": t_index }, "indices": 3, "material": 0 }));
    }
    json["bufferViews"] = json!(views);
    if let Some(wrap) = wrap {
        json["samplers"] = json!([{ "wrapS": wrap, "wrapT": wrap }]);
        json["images"] = json!([{ "uri": "albedo.png" }]);
        json["textures"] = json!([{ "source": 0, "sampler": 0 }]);
        json["materials"][0]["pbrMetallicRoughness"] =
            json!({ "baseColorTexture": { "index": 0 } });
        image::RgbImage::from_pixel(2, 2, image::Rgb([9, 9, 9]))
            .save(dir.join("albedo.png"))
            .unwrap();
    }
    write_glb(&dir.join("mesh.glb"), json, &bin);
    let scene = write_scene(&dir, "mesh.glb", uv, "");
    match bake_default(&scene, &dir.join("out.glb")) {
        Ok(outcome) => {
            let m = outcome.report.atlas.materials[0].clone();
            println!(
                "{case} ({uv}): TEXCOORD_{} {:?}: {}",
                m.texcoord, m.source, m.reason
            );
            Ok(m)
        }
        Err(e) => {
            println!("{case} ({uv}): error: {e}");
            assert!(
                !dir.join("out.glb").exists(),
                "{case}: nothing is written on an error"
            );
            Err(e.to_string())
        }
    }
}

#[test]
fn the_uv_rule_decides_per_material_and_says_why() {
    let inside = [[0.1, 0.9], [0.9, 0.9], [0.9, 0.1], [0.1, 0.1]];
    let wrapped = [[-0.05, 0.9], [0.7, 0.9], [0.7, 0.1], [-0.05, 0.1]];
    // Wrapped under REPEAT: the artist's UVs hold the atlas, addresses wrap.
    let m = decide("wrapped", wrapped, Some(10497), None, "auto").unwrap();
    assert_eq!((m.source, m.texcoord), (AtlasSource::Existing, 0));
    assert_eq!(m.wrap[0], paintbake::atlas::Wrap::Repeat);
    assert!(
        m.reason.contains("wrap under the REPEAT sampler"),
        "{}",
        m.reason
    );
    // The same under CLAMP_TO_EDGE: kept, clamped.
    let m = decide("clamped", wrapped, Some(33071), None, "auto").unwrap();
    assert_eq!(m.source, AtlasSource::Existing);
    assert!(
        m.reason.contains("clamp under the CLAMP_TO_EDGE sampler"),
        "{}",
        m.reason
    );
    // Two quads on the same UVs: overlapping, so xatlas makes TEXCOORD_1.
    let m = decide("overlapping", inside, None, Some(inside), "auto").unwrap();
    assert_eq!((m.source, m.texcoord), (AtlasSource::Xatlas, 1));
    assert!(m.reason.contains("overlapping charts"), "{}", m.reason);
    // The second quad mirrored onto the first: named as mirrored.
    let mirrored = [[0.9, 0.9], [0.1, 0.9], [0.1, 0.1], [0.9, 0.1]];
    let m = decide("mirrored", inside, None, Some(mirrored), "auto").unwrap();
    assert_eq!(m.source, AtlasSource::Xatlas);
    assert!(m.reason.contains("mirrored"), "{}", m.reason);
    // UDIM: the second quad in tile 1002.
    let udim = [[1.1, 0.9], [1.9, 0.9], [1.9, 0.1], [1.1, 0.1]];
    let m = decide("multi_tile", inside, None, Some(udim), "auto").unwrap();
    assert_eq!(m.source, AtlasSource::Xatlas);
    assert!(m.reason.contains("UDIM 1001, 1002"), "{}", m.reason);
    // uv = "existing" refuses such UVs naming the material, the count and what to do.
    let err = decide("overlapping", inside, None, Some(inside), "existing").unwrap_err();
    assert!(
        err.contains("material 'paint'")
            && err.contains("texels are claimed by two triangles")
            && err.contains("uv = \"auto\""),
        "{err}"
    );
}

#[test]
fn missing_uvs_get_a_generated_set_and_nothing_painted_gives_the_input_back() {
    // Without TEXCOORD_0 the generated set is TEXCOORD_0 itself (the first free one).
    let dir = scratch_dir("documents_missing");
    let (mut json, bin) = quad_document([0.1, 0.1], [0.9, 0.9]);
    json["meshes"][0]["primitives"][0]["attributes"]
        .as_object_mut()
        .unwrap()
        .remove("TEXCOORD_0");
    write_glb(&dir.join("mesh.glb"), json, &bin);
    let scene = write_scene(&dir, "mesh.glb", "auto", "");
    let outcome = bake(&dir, &scene);
    let m = &outcome.report.atlas.materials[0];
    println!(
        "missing: TEXCOORD_{} {:?}: {}",
        m.texcoord, m.source, m.reason
    );
    assert_eq!((m.source, m.texcoord), (AtlasSource::Xatlas, 0));
    assert!(m.reason.contains("missing"), "{}", m.reason);
    validate_gltf(&dir.join("out.glb")).assert_clean();

    // `[atlas] materials = []`: nothing to paint, the document comes back value for value.
    let dir = scratch_dir("documents_nothing");
    let (json, bin) = quad_document([0.1, 0.1], [0.9, 0.9]);
    write_glb(&dir.join("mesh.glb"), json.clone(), &bin);
    let scene = write_scene(&dir, "mesh.glb", "auto", "materials = []");
    bake(&dir, &scene);
    let input = Document::load(&dir.join("mesh.glb")).unwrap();
    let output = Document::load(&dir.join("out.glb")).unwrap();
    assert_eq!(
        output.json, input.json,
        "nothing painted: the same document"
    );
    assert_eq!(output.buffers, input.buffers, "and the same binary data");
}

#[test]
fn instances_share_their_primitives_texels() {
    // One quad mesh placed by two nodes side by side; the painting sees only the left one
    // (the right one is outside its frame), yet both instances show the same texels, and
    // the report counts the second instance's surface points.
    let dir = scratch_dir("documents_instances");
    let (mut json, bin) = quad_document([0.1, 0.1], [0.9, 0.9]);
    json["nodes"] = json!([
        { "name": "left", "mesh": 0 },
        { "name": "right", "mesh": 0, "translation": [5.0, 0.0, 0.0] }
    ]);
    json["scenes"] = json!([{ "nodes": [0, 1] }]);
    write_glb(&dir.join("mesh.glb"), json, &bin);
    let scene = write_scene(&dir, "mesh.glb", "existing", "");
    let outcome = bake(&dir, &scene);
    assert_eq!(outcome.report.mesh.instanced_parts, 1);
    let baked = outcome.baked();
    assert!(
        baked.stats.instance_points > 0,
        "the second instance's points are baked"
    );
    assert!(
        baked.stats.coverage > 0.99,
        "seen on one instance is covered for both"
    );
    // The output still has one mesh placed twice, with one material.
    let out = Document::load(&dir.join("out.glb")).unwrap();
    assert_eq!(out.json["meshes"].as_array().unwrap().len(), 1);
    assert_eq!(out.json["nodes"][1]["mesh"], 0);
    validate_gltf(&dir.join("out.glb")).assert_clean();
}
