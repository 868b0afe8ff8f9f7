//! Real assets from the real tool (testdata/, made by testdata/blender/make_fixtures.py
//! with Blender's glTF exporter): a rigged, animated character of two meshes and three
//! materials with a shape key, the same with mirrored body UVs, and a skinned fox whose
//! armature carries a scale of 100, on a stand. Each is painted from `init`'s views with
//! paintings rendered from a procedural truth in the posed geometry, baked, and then
//! checked the way a game artist would check it: the atlases against the truth, the
//! validator, the document field by field against the input (only additions), the posed
//! geometry, and Blender importing the result.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use paintbake::accuracy::{Accuracy, measure, measure_where, seen_clearly};
use paintbake::atlas::AtlasSource;
use paintbake::demo::surface_colour;
use paintbake::document::Document;
use paintbake::export::encode_png_srgb;
use paintbake::mesh::gltf_load;
use paintbake::pipeline::{JobOptions, Outcome, Quiet, bake_scene, views_of};
use paintbake::render::render_view;
use paintbake::scene::Scene;
use paintbake::visibility::SceneBvh;
use paintbake::workflow::views::ViewOptions;
use paintbake::workflow::{InitOptions, init};
use serde_json::Value;

use paintbake_tests::paths::{scratch_dir, workspace_root};
use paintbake_tests::validator::validate_gltf;

/// What the painted views use: the demo's atlas resolution and painting size.
const PAINTING_SIZE: u32 = 768;
/// The demo's painting pixel on the surface, metres: 768² at 3.2 m with a 24° field of
/// view. Its procedural detail (period 4 cm) is about 23 pixels a period.
const DEMO_PIXEL: f32 = 2.0 * 3.2 * 0.212_556_56 / 768.0;
const RESOLUTION: u32 = 1024;
/// The demo's lit level reaches 57.8 dB (the demo_bake module); the issue asks for within 3
/// dB of it on the texels the views see.
const LIT_PSNR_FLOOR: f64 = 54.8;

/// "The texels the views see clearly": some view within this angle of the face normal.
const CLEARLY_DEG: f32 = 30.0;

struct Baked {
    /// The truth is the demo's procedural colour scaled by this, so that its detail has as
    /// many painting pixels a period as on the demo (`init` frames a larger asset, so its
    /// pixels are larger): the accuracy is then that of the method, comparable with the
    /// demo's.
    truth_scale: f32,
    input: PathBuf,
    output: PathBuf,
    outcome: Outcome,
    /// Per painted material: over every covered texel, and over those seen clearly.
    accuracy: Vec<(String, Accuracy, Accuracy)>,
}

fn fixture(name: &str) -> PathBuf {
    workspace_root().join("testdata").join(name)
}

/// `init` on the fixture, every painting image replaced by a rendering of the procedural
/// truth at its shade value in the posed geometry, and the bake.
fn bake_fixture(case: &str, file: &str) -> Baked {
    let dir = scratch_dir(&format!("real_assets_{case}"));
    let input = fixture(file);
    let options = InitOptions {
        views: ViewOptions {
            count: 8,
            ..Default::default()
        },
        shades: vec![0.0, 0.5, 1.0],
        painting_size: PAINTING_SIZE,
        resolution: RESOLUTION,
        ..Default::default()
    };
    init(&input, &dir, &options, &Quiet).expect("init works on the artist's file");
    let scene_path = dir.join("scene.toml");
    let scene = Scene::load(&scene_path).unwrap();
    let (mesh, _) = gltf_load::load(&input).unwrap();
    let geometry = mesh.world();
    let bvh = SceneBvh::build(&geometry, Default::default());
    let views = views_of(&scene).unwrap();
    let camera = &scene.spec.paintings[0].camera;
    let distance = (glam::Vec3::from(camera.eye) - glam::Vec3::from(camera.at)).length();
    let visible = 2.0 * distance * (camera.fov_y_deg.unwrap().to_radians() * 0.5).tan();
    let truth_scale = visible / PAINTING_SIZE as f32 / DEMO_PIXEL;
    let truth = move |p: glam::Vec3, shade: f32| surface_colour(p / truth_scale, shade);
    for (spec, view) in scene.spec.paintings.iter().zip(&views) {
        for shade in &spec.shades {
            let image = render_view(
                &bvh,
                &geometry,
                view,
                &|p, _| truth(p, shade.value),
                glam::Vec3::splat(0.2),
            );
            let png = encode_png_srgb(&image.pixels, image.width, image.height).unwrap();
            std::fs::write(scene.resolve(&shade.image), png).unwrap();
        }
    }
    let output = dir.join("baked.glb");
    let job = JobOptions {
        report: Some(dir.join("report.json")),
        ..Default::default()
    };
    let outcome = bake_scene(&scene_path, &output, &job, &Quiet).expect("the artist's file bakes");
    let accuracy = outcome
        .materials
        .iter()
        .map(|m| {
            let texels = m.texels(&outcome.geometry);
            let all = measure(
                &m.baked,
                texels,
                &truth,
                Some((&outcome.bvh, &outcome.geometry, &views)),
            );
            let clear = seen_clearly(&outcome.bvh, &outcome.geometry, texels, &views, CLEARLY_DEG);
            let clearly = measure_where(&m.baked, texels, &truth, &clear);
            (m.atlas.name.clone(), all, clearly)
        })
        .collect();
    Baked {
        truth_scale,
        input,
        output,
        outcome,
        accuracy,
    }
}

fn character() -> &'static Baked {
    static B: OnceLock<Baked> = OnceLock::new();
    B.get_or_init(|| bake_fixture("character", "character.glb"))
}

fn mirrored() -> &'static Baked {
    static B: OnceLock<Baked> = OnceLock::new();
    B.get_or_init(|| bake_fixture("character_mirrored", "character_mirrored.glb"))
}

fn fox() -> &'static Baked {
    static B: OnceLock<Baked> = OnceLock::new();
    B.get_or_init(|| bake_fixture("fox_stand", "fox_stand.glb"))
}

fn print_accuracy(case: &str, b: &Baked) {
    println!(
        "{case}: the truth's detail is scaled by {:.2}",
        b.truth_scale
    );
    let levels = |a: &Accuracy| -> String {
        a.levels
            .iter()
            .map(|l| format!("{}: {:.1} dB (p99 {:.4})", l.shade, l.psnr, l.p99))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (name, all, clearly) in &b.accuracy {
        println!(
            "{case} / {name}: {:.4} of the seen texels covered; all {} covered texels {}; the {} seen within {CLEARLY_DEG}° {}",
            all.coverage_of_seen,
            all.levels[0].texels,
            levels(all),
            clearly.levels[0].texels,
            levels(clearly)
        );
    }
}

/// Measured lit PSNR per (case, material): over the texels seen clearly, over every
/// covered texel, and the covered share of the seen texels. The assertions sit 1 dB
/// below (and the clear figure never below the bound of the demo's 57.8 dB less
/// 3 dB), so a regression fails. The eyes are small spheres half sunk into the head: most
/// of them lies near a silhouette or is seen only at a grazing angle.
const MEASURED: [(&str, &str, f64, f64, f64); 8] = [
    ("character", "skin", 58.3, 56.2, 0.999),
    ("character", "cloth", 58.4, 57.3, 0.995),
    ("character", "eyes", 56.4, 51.4, 0.971),
    ("character_mirrored", "skin", 58.2, 57.3, 0.998),
    ("character_mirrored", "cloth", 59.3, 57.7, 0.999),
    ("character_mirrored", "eyes", 57.9, 50.1, 0.93),
    ("fox_stand", "fur", 58.3, 57.4, 0.997),
    ("fox_stand", "wood", 60.0, 59.7, 1.0),
];

fn assert_accuracy(case: &str, b: &Baked) {
    print_accuracy(case, b);
    for (name, all, clearly) in &b.accuracy {
        let &(_, _, clear_db, all_db, coverage) = MEASURED
            .iter()
            .find(|m| m.0 == case && m.1 == name)
            .unwrap_or_else(|| panic!("no measured figures for {case} / {name}"));
        let lit = clearly.levels.last().unwrap().psnr;
        let floor = (clear_db - 1.0).max(LIT_PSNR_FLOOR);
        assert!(
            lit >= floor,
            "{case} / {name}: lit {lit:.2} dB where the views see clearly, below {floor} dB"
        );
        let lit_all = all.levels.last().unwrap().psnr;
        assert!(
            lit_all >= all_db - 1.0,
            "{case} / {name}: lit {lit_all:.2} dB over every covered texel, below {} dB",
            all_db - 1.0
        );
        assert!(
            all.coverage_of_seen >= coverage - 0.01,
            "{case} / {name}: {:.4} of the seen texels covered, below {}",
            all.coverage_of_seen,
            coverage - 0.01
        );
    }
}

#[test]
fn the_character_bakes_one_texture_set_per_material_in_its_own_uvs() {
    let b = character();
    assert_accuracy("character", b);
    let atlases = &b.outcome.report.atlas.materials;
    let names: Vec<&str> = atlases.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["skin", "cloth", "eyes"]);
    for m in atlases {
        assert_eq!(
            (m.source, m.texcoord),
            (AtlasSource::Existing, 0),
            "{}: {}",
            m.name,
            m.reason
        );
        assert!(m.reason.contains("without overlap"), "{}", m.reason);
    }
    assert_eq!(b.outcome.report.bake.overlapping_texels, 0);
    assert_eq!(b.outcome.report.mesh.skinned_parts, 3);
    assert_eq!(
        b.outcome.report.mesh.morphed_parts, 2,
        "the bulge shape key poses the body"
    );
}

#[test]
fn the_mirrored_character_gets_a_new_uv_set_and_keeps_the_artists() {
    let b = mirrored();
    assert_accuracy("character_mirrored", b);
    let atlases = &b.outcome.report.atlas.materials;
    for m in atlases {
        println!(
            "{}: TEXCOORD_{} ({:?}): {}",
            m.name, m.texcoord, m.source, m.reason
        );
    }
    let by_name = |n: &str| atlases.iter().find(|m| m.name == n).unwrap();
    for body in ["skin", "cloth"] {
        let m = by_name(body);
        assert_eq!(m.source, AtlasSource::Xatlas, "{body}: {}", m.reason);
        // The body has TEXCOORD_0 and TEXCOORD_1; the first free set is 2.
        assert_eq!(m.texcoord, 2, "{body}");
        assert!(m.reason.contains("mirrored"), "{body}: {}", m.reason);
    }
    assert_eq!(by_name("eyes").source, AtlasSource::Existing);
    // The artist's TEXCOORD_0 (and every other attribute) is carried through the split
    // value for value: checked for every attribute in `the_document_changes_only_by_additions`.
    let out = Document::load(&b.output).unwrap();
    let ext = paintbake::asset::painted_extensions(&out).unwrap();
    for (_, name, e) in &ext {
        let expected = by_name(name).texcoord;
        assert!(
            e.shade_levels
                .iter()
                .all(|l| l.texture.tex_coord == expected),
            "{name}"
        );
    }
}

#[test]
fn the_fox_is_posed_by_its_skin_not_its_node() {
    let b = fox();
    assert_accuracy("fox_stand", b);
    let (min, max) = b.outcome.geometry.bounds();
    let size = max - min;
    println!("fox_stand: posed bounds {min} .. {max}");
    // The fox is about 2.1 m long and stands on the 0.3 m stand (testdata/README.md); its
    // node's inherited scale of 100 would make it 200 m.
    assert!(
        (size.z - 2.7).abs() < 0.05 && size.y < 1.5,
        "posed size {size}"
    );
    let names: Vec<&str> = b
        .outcome
        .report
        .atlas
        .materials
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(names, ["fur", "wood"]);
    let fur = b.outcome.material("fur").unwrap();
    assert!(
        fur.baked.stats.coverage > 0.95,
        "the fox is painted: coverage {}",
        fur.baked.stats.coverage
    );
}

/// The validator finds no error, and no warning the input did not already have.
fn assert_valid_as_input(b: &Baked) {
    let input = validate_gltf(&b.input);
    let output = validate_gltf(&b.output);
    assert_eq!(output.errors, 0, "errors:\n{}", output.listing(0));
    let known: Vec<(&str, &str)> = input
        .messages
        .iter()
        .filter(|m| m.2 == 1)
        .map(|m| (m.0.as_str(), m.3.as_str()))
        .collect();
    let new: Vec<String> = output
        .messages
        .iter()
        .filter(|m| m.2 == 1 && !known.contains(&(m.0.as_str(), m.3.as_str())))
        .map(|m| format!("{} at {}: {}", m.0, m.3, m.1))
        .collect();
    assert!(new.is_empty(), "new warnings:\n{}", new.join("\n"));
}

#[test]
fn the_output_validates_with_no_new_warnings() {
    for b in [character(), mirrored(), fox()] {
        assert_valid_as_input(b);
    }
}

/// One difference between two JSON documents.
#[derive(Debug)]
enum Change {
    Changed(String),
    Removed(String),
}

/// Every value of `a` that `b` lacks or holds differently (numbers compared as f64), by
/// JSON pointer; what `b` adds is not listed.
fn changes(a: &Value, b: &Value, path: &str, out: &mut Vec<Change>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                let p = format!("{path}/{k}");
                match y.get(k) {
                    Some(w) => changes(v, w, &p, out),
                    None => out.push(Change::Removed(p)),
                }
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, v) in x.iter().enumerate() {
                let p = format!("{path}/{i}");
                match y.get(i) {
                    Some(w) => changes(v, w, &p, out),
                    None => out.push(Change::Removed(p)),
                }
            }
        }
        (Value::Number(x), Value::Number(y)) => {
            if x.as_f64() != y.as_f64() {
                out.push(Change::Changed(path.into()));
            }
        }
        (x, y) => {
            if x != y {
                out.push(Change::Changed(path.into()));
            }
        }
    }
}

/// The paths the bake may set: the painted materials' base colour texture and factor
/// (the painting is the colour), the buffer's length, and the attributes and indices of
/// primitives whose vertices the atlas split.
fn allowed(path: &str, painted: &[usize], split: &[(usize, usize)]) -> bool {
    if path.starts_with("/buffers/0/byteLength") {
        return true;
    }
    for m in painted {
        let base = format!("/materials/{m}/pbrMetallicRoughness/");
        if path.starts_with(&format!("{base}baseColorTexture"))
            || path == format!("{base}baseColorFactor/0")
            || path == format!("{base}baseColorFactor/1")
            || path == format!("{base}baseColorFactor/2")
        {
            return true;
        }
    }
    for (mesh, primitive) in split {
        let base = format!("/meshes/{mesh}/primitives/{primitive}/");
        if path.starts_with(&format!("{base}attributes/"))
            || path == format!("{base}indices")
            || path.starts_with(&format!("{base}targets/"))
        {
            return true;
        }
    }
    false
}

#[test]
fn the_document_changes_only_by_additions() {
    for (case, b) in [
        ("character", character()),
        ("mirrored", mirrored()),
        ("fox", fox()),
    ] {
        let input = Document::load(&b.input).unwrap();
        let output = Document::load(&b.output).unwrap();
        let painted: Vec<usize> = b
            .outcome
            .materials
            .iter()
            .filter_map(|m| m.atlas.material)
            .collect();
        let split: Vec<(usize, usize, usize)> = b
            .outcome
            .mesh
            .parts
            .iter()
            .enumerate()
            .filter_map(|(p, part)| {
                let s = part.source.as_ref()?;
                s.remap.as_ref()?;
                Some((p, s.mesh, s.primitive))
            })
            .collect();
        let split_keys: Vec<(usize, usize)> = split.iter().map(|&(_, m, p)| (m, p)).collect();
        let mut found = Vec::new();
        changes(&input.json, &output.json, "", &mut found);
        let unexpected: Vec<&Change> = found
            .iter()
            .filter(|c| match c {
                Change::Changed(p) => !allowed(p, &painted, &split_keys),
                Change::Removed(p) => !allowed(p, &painted, &split_keys),
            })
            .collect();
        assert!(
            unexpected.is_empty(),
            "{case}: the bake changed {unexpected:#?}"
        );
        // What was added: the extension on every painted material, in extensionsUsed only.
        for m in &painted {
            assert!(
                output.json["materials"][m]["extensions"]["PAINTBAKE_painted_shading"].is_object(),
                "{case}: material {m}"
            );
        }
        let required = &output.json["extensionsRequired"];
        assert_eq!(required, &input.json["extensionsRequired"], "{case}");
        // Counts a rig depends on are the input's.
        for key in ["skins", "animations", "cameras"] {
            assert_eq!(output.json[key], input.json[key], "{case}: {key}");
        }
        // Split primitives carry every attribute and morph target through the split:
        // each output element is the input element of the vertex it copies.
        for &(p, mesh, primitive) in &split {
            let remap = b.outcome.mesh.parts[p]
                .source
                .as_ref()
                .unwrap()
                .remap
                .clone()
                .unwrap();
            let old = &input.json["meshes"][mesh]["primitives"][primitive];
            let new = &output.json["meshes"][mesh]["primitives"][primitive];
            let mut pairs: Vec<(String, u64, u64)> = Vec::new();
            for (name, index) in old["attributes"].as_object().unwrap() {
                pairs.push((
                    name.clone(),
                    index.as_u64().unwrap(),
                    new["attributes"][name].as_u64().unwrap(),
                ));
            }
            for (k, target) in old["targets"].as_array().into_iter().flatten().enumerate() {
                for (name, index) in target.as_object().unwrap() {
                    pairs.push((
                        format!("targets[{k}].{name}"),
                        index.as_u64().unwrap(),
                        new["targets"][k][name].as_u64().unwrap(),
                    ));
                }
            }
            assert!(pairs.iter().any(|(n, _, _)| n == "TEXCOORD_0"));
            for (name, old_index, new_index) in pairs {
                let a = input.elements(old_index as usize, &name).unwrap();
                let b = output.elements(new_index as usize, &name).unwrap();
                assert_eq!(
                    b,
                    a.gather(&remap),
                    "{case}: mesh {mesh} primitive {primitive} {name}"
                );
            }
        }
        println!(
            "{case}: {} values changed as allowed, {} primitives split",
            found.len(),
            split.len()
        );
    }
}

#[test]
fn the_posed_geometry_of_input_and_output_agree() {
    for (case, b) in [
        ("character", character()),
        ("mirrored", mirrored()),
        ("fox", fox()),
    ] {
        let (input, _) = gltf_load::load(&b.input).unwrap();
        let (output, _) = gltf_load::load(&b.output).unwrap();
        let (gi, go) = (input.world(), output.world());
        assert_eq!(gi.triangles.len(), go.triangles.len(), "{case}");
        let (min, max) = gi.bounds();
        let tolerance = 1e-5 * (max - min).length();
        let mut worst = 0f32;
        for (ti, to) in gi.triangles.iter().zip(&go.triangles) {
            for (a, b) in ti.iter().zip(to) {
                worst = worst.max((gi.positions[*a as usize] - go.positions[*b as usize]).length());
            }
        }
        println!("{case}: posed corners differ by at most {worst:e} m (tolerance {tolerance:e})");
        assert!(worst <= tolerance, "{case}: {worst} > {tolerance}");
    }
}

/// What Blender's importer finds in a file (tools/bpy/inspect_import.py).
fn blender_import(path: &Path) -> Value {
    let script = workspace_root().join("tools/bpy/inspect_import.py");
    let output = Command::new("python3")
        .arg(&script)
        .arg(path)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run python3 ({e}); install bpy with `bash scripts/install_bpy.sh`")
        });
    assert!(
        output.status.success(),
        "Blender could not import {} (install bpy with `bash scripts/install_bpy.sh`):\n{}",
        path.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("inspect_import prints JSON")
}

#[test]
fn blender_imports_the_rig_the_animation_the_shape_key_and_every_material() {
    for (case, b, armature, action, shape_key, materials) in [
        (
            "character",
            character(),
            "rig",
            "wave",
            Some("bulge"),
            &["skin", "cloth", "eyes"][..],
        ),
        (
            "mirrored",
            mirrored(),
            "rig",
            "wave",
            Some("bulge"),
            &["skin", "cloth", "eyes"][..],
        ),
        ("fox", fox(), "fox_rig", "trot", None, &["fur", "wood"][..]),
    ] {
        let found = blender_import(&b.output);
        let names = |key: &str| -> Vec<String> {
            found[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v["name"].as_str().unwrap().to_string())
                .collect()
        };
        assert!(
            names("armatures").contains(&armature.to_string()),
            "{case}: {found}"
        );
        assert!(
            names("actions").iter().any(|a| a.starts_with(action)),
            "{case}: {found}"
        );
        if let Some(key) = shape_key {
            let has = found["meshes"].as_array().unwrap().iter().any(|m| {
                m["shape_keys"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|k| k["name"] == key)
            });
            assert!(has, "{case}: shape key {key} missing: {found}");
        }
        for material in materials {
            let m = found["materials"]
                .as_array()
                .unwrap()
                .iter()
                .find(|m| m["name"] == *material)
                .unwrap_or_else(|| panic!("{case}: material {material} missing: {found}"));
            assert!(
                m["base_color_image"].is_object() || m["base_color_image"].is_string(),
                "{case}: {material} has no base colour texture: {m}"
            );
        }
        println!(
            "{case}: Blender imports {} armature(s), actions {:?}",
            names("armatures").len(),
            names("actions")
        );
    }
}
