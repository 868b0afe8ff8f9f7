//! Bad input through the real `paintbake` binary: a clear message naming the file and the
//! field, exit code 2, and no output file left behind.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use paintbake::demo::{DemoOptions, write_demo};
use paintbake_tests::paths::scratch_dir;

/// A small valid demo scene, written once; each case copies and breaks it.
fn valid_scene() -> &'static PathBuf {
    static SCENE: OnceLock<PathBuf> = OnceLock::new();
    SCENE.get_or_init(|| {
        let dir = scratch_dir("bad_input/valid");
        write_demo(&dir, &DemoOptions::small()).expect("demo scene")
    })
}

/// A copy of the valid scene's folder for one case; returns the copy's scene file. Cases
/// never write into the valid scene's own folder: another case copying it at the same
/// time would list a bake's temporary file and then miss it (a CI run failed so).
fn scene_copy(case: &str) -> PathBuf {
    let source_dir = valid_scene().parent().unwrap();
    let dir = scratch_dir(&format!("bad_input/{case}"));
    for entry in std::fs::read_dir(source_dir).unwrap() {
        let entry = entry.unwrap();
        // Folders (the atlas cache) are not part of the scene.
        if entry.file_type().unwrap().is_dir() {
            continue;
        }
        std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
    }
    dir.join("scene.toml")
}

/// A copy of the valid scene's folder in which `edit` changes the scene text.
fn broken_scene(case: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let scene = scene_copy(case);
    let text = std::fs::read_to_string(&scene).unwrap();
    let edited = edit(&text);
    assert_ne!(edited, text, "case {case}: the edit must change the scene");
    std::fs::write(&scene, edited).unwrap();
    scene
}

/// Runs `paintbake bake` and checks exit code 2, that stderr mentions every `needle`,
/// and that neither the output nor any temporary file was left.
fn assert_refused(scene: &Path, needles: &[&str]) {
    let out = scene.parent().unwrap().join("out.glb");
    let result = Command::new(env!("CARGO_BIN_EXE_paintbake"))
        .args(["bake", scene.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .output()
        .expect("paintbake runs");
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(
        result.status.code(),
        Some(2),
        "exit code for {}: {stderr}",
        scene.display()
    );
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "stderr lacks '{needle}':\n{stderr}"
        );
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!out.exists(), "an output file was left behind");
    let leftovers: Vec<_> = std::fs::read_dir(scene.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn unknown_field_names_the_field() {
    let scene = broken_scene("unknown_field", |t| {
        t.replace("[atlas]", "[atlas]\nresolutoin = 512")
    });
    assert_refused(&scene, &["scene.toml", "resolutoin"]);
}

#[test]
fn wrong_type_names_the_painting_and_field() {
    let scene = broken_scene("wrong_type", |t| {
        t.replacen("layer = 0", "layer = \"zero\"", 1)
    });
    assert_refused(
        &scene,
        &["scene.toml", "painting 'front'", "painting[0].layer"],
    );
}

#[test]
fn missing_image_names_the_file() {
    let scene = broken_scene("missing_image", |t| {
        t.replacen("front_lit.png", "front_lost.png", 1)
    });
    assert_refused(
        &scene,
        &["painting 'front'", "shades[2].image", "front_lost.png"],
    );
}

#[test]
fn shade_outside_unit_range() {
    let scene = broken_scene("shade_range", |t| {
        t.replacen("value = 1.0", "value = 1.5", 1)
    });
    assert_refused(
        &scene,
        &["painting 'front'", "shades[2].value", "outside [0, 1]"],
    );
}

#[test]
fn repeated_shade_value() {
    let scene = broken_scene("shade_repeated", |t| {
        t.replacen("value = 0.5", "value = 0.0", 1)
    });
    assert_refused(&scene, &["painting 'front'", "shades[1].value", "repeated"]);
}

#[test]
fn image_with_another_aspect() {
    let scene = broken_scene("aspect", |t| t.replacen("front_half.png", "wide.png", 1));
    let wide = image::RgbImage::from_pixel(300, 100, image::Rgb([128, 128, 128]));
    wide.save(scene.parent().unwrap().join("wide.png")).unwrap();
    assert_refused(&scene, &["painting 'front'", "shades[1].image", "aspect"]);
}

#[test]
fn camera_with_eye_at_at() {
    let scene = broken_scene("eye_is_at", |t| {
        let start = t.find("eye = [").unwrap();
        let end = start + t[start..].find(']').unwrap() + 1;
        let at_start = t.find("at = [").unwrap();
        let at_end = at_start + t[at_start..].find(']').unwrap() + 1;
        let at_value = t[at_start + 5..at_end].to_string();
        format!("{}eye = {}{}", &t[..start], at_value, &t[end..])
    });
    assert_refused(&scene, &["painting 'front'", "camera.at", "same point"]);
}

#[test]
fn nan_in_an_exr_painting() {
    let scene = broken_scene("nan_exr", |t| {
        t.replacen("front_lit.png", "front_lit.exr", 1)
    });
    let mut img = image::Rgba32FImage::from_pixel(256, 256, image::Rgba([0.5, 0.5, 0.5, 1.0]));
    img.put_pixel(10, 10, image::Rgba([f32::NAN, 0.0, 0.0, 1.0]));
    img.save(scene.parent().unwrap().join("front_lit.exr"))
        .unwrap();
    assert_refused(
        &scene,
        &[
            "painting 'front'",
            "shades[2].image",
            "front_lit.exr",
            "NaN",
        ],
    );
}

#[test]
fn mesh_without_triangles() {
    let scene = broken_scene("no_triangles", |t| {
        t.replace("mesh = \"mesh.glb\"", "mesh = \"empty.gltf\"")
    });
    let empty = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{}]}"#;
    std::fs::write(scene.parent().unwrap().join("empty.gltf"), empty).unwrap();
    assert_refused(&scene, &["empty.gltf", "no triangles"]);
}

#[test]
fn missing_mesh_file() {
    let scene = broken_scene("missing_mesh", |t| {
        t.replace("mesh = \"mesh.glb\"", "mesh = \"nowhere.glb\"")
    });
    assert_refused(&scene, &["scene.toml", "mesh", "nowhere.glb"]);
}

#[test]
fn garbage_mesh_file() {
    let scene = broken_scene("garbage_mesh", |t| {
        t.replace("mesh = \"mesh.glb\"", "mesh = \"garbage.glb\"")
    });
    std::fs::write(
        scene.parent().unwrap().join("garbage.glb"),
        b"glTF\x02\x00\x00\x00garbage",
    )
    .unwrap();
    assert_refused(&scene, &["garbage.glb", "not a valid glTF"]);
}

#[test]
fn view_painting_parameters_are_checked() {
    let scene = broken_scene("view_cutoff", |t| {
        t.replacen(
            "kind = \"base\"",
            "kind = \"view\"\ncutoff = 1.5\nfalloff = 4.0",
            1,
        )
    });
    assert_refused(&scene, &["painting 'front'", "cutoff", "outside (0, 1)"]);
}

#[test]
fn json_scenes_are_accepted_and_checked_alike() {
    let scene = scene_copy("json");
    let spec = paintbake::scene::Scene::load(&scene).unwrap().spec;
    let dir = scene.parent().unwrap();
    let mut json = serde_json::to_value(&spec).unwrap();
    json["atlas"]["resolution"] = serde_json::json!(64);
    let good = dir.join("scene.json");
    std::fs::write(&good, serde_json::to_vec_pretty(&json).unwrap()).unwrap();
    let out = dir.join("from_json.glb");
    let status = Command::new(env!("CARGO_BIN_EXE_paintbake"))
        .args(["bake", good.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(status.success());
    assert!(out.is_file());
    json["painting"][1]["shades"][0]["value"] = serde_json::json!(-0.5);
    let bad = dir.join("bad.json");
    std::fs::write(&bad, serde_json::to_vec_pretty(&json).unwrap()).unwrap();
    assert_refused(
        &bad,
        &["bad.json", "painting 'back'", "painting[1].shades[0].value"],
    );
}
