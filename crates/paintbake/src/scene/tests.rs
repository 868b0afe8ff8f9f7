//! Scene files read and validated, data-driven: every `*.toml` and `*.json` under
//! `testdata/expect/scene/` is copied into a fixture folder (a mesh, images, a
//! folder, a dangling link and a link leading outside) and loaded both ways; what the
//! loaders return (the error message, or the scene with every default filled in and
//! its lights) must equal `<file>.expect` beside it. Add a case by adding a file and
//! running with `UPDATE_EXPECT=1`, then review the new `.expect`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::*;
use crate::shading::{Light, LightKind};
use crate::testkit::{expect_dir, golden_mismatch};

/// A fresh folder for one test, removed when dropped.
struct Fixture {
    root: PathBuf,
}

impl Fixture {
    fn new(name: &str) -> Self {
        let root =
            std::env::temp_dir().join(format!("paintbake-scene-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        Fixture { root }
    }

    /// The scene folder inside the fixture: a mesh and images (validation checks
    /// that they are files, not what they hold), a folder named like an image, a
    /// dangling link, and a link to a file beside the folder, outside it.
    fn scene_folder(&self) -> PathBuf {
        let dir = self.root.join("scene");
        std::fs::create_dir_all(dir.join("images")).unwrap();
        for file in ["mesh.glb", "dark.png", "lit.png", "mask.png", "mip.png"] {
            std::fs::write(dir.join(file), b"not read by validation").unwrap();
        }
        std::fs::write(self.root.join("lit.png"), b"outside").unwrap();
        std::os::unix::fs::symlink("gone.png", dir.join("dangling.png")).unwrap();
        std::os::unix::fs::symlink("../lit.png", dir.join("outside.png")).unwrap();
        dir
    }
}

impl Drop for Fixture {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

fn v3(v: Vec3) -> String {
    format!("[{:.4}, {:.4}, {:.4}]", v.x, v.y, v.z)
}

fn light_line(light: &Light) -> String {
    let kind = match light.kind {
        LightKind::Point => "point".to_string(),
        LightKind::Directional => "directional".to_string(),
        LightKind::Spot {
            cos_inner,
            cos_outer,
        } => format!("spot cos_inner {cos_inner:.4} cos_outer {cos_outer:.4}"),
    };
    format!(
        "{kind} | position {} | direction {} | diffuse {} | specular {} | attenuation {:?}",
        v3(light.position),
        v3(light.direction),
        v3(light.diffuse),
        v3(light.specular),
        light.attenuation
    )
}

/// What both loaders make of the scene file at `path`, with `dir` written `<dir>` and
/// the fixture around it `<root>`.
fn outcome(path: &Path, dir: &Path) -> String {
    let describe = |result: Result<Scene>| match result {
        Err(e) => format!("error: {e}\n"),
        Ok(scene) => {
            // The scene serialises to TOML that parses back to the same scene: what
            // `paintbake init` and `demo` write is read as meant.
            let again = SceneFile::parse(&scene.spec.to_toml(), Path::new("again.toml"))
                .expect("the TOML written parses");
            assert_eq!(again, scene.spec, "{}: TOML round trip", path.display());
            let mut out = format!("ok, mesh at {}\n", scene.mesh_path.display());
            out.push_str("--- as TOML, defaults filled in ---\n");
            out.push_str(&scene.spec.to_toml());
            if !scene.spec.lights.is_empty() {
                out.push_str("--- lights (shading::Light::from_spec) ---\n");
                for light in &scene.spec.lights {
                    writeln!(out, "{}", light_line(&Light::from_spec(light))).unwrap();
                }
            }
            out
        }
    };
    let strict = describe(Scene::load(path));
    let lenient = describe(Scene::load_allowing_missing_images(path));
    let mut out = format!("Scene::load: {strict}");
    if lenient == strict {
        out.push_str("Scene::load_allowing_missing_images: the same\n");
    } else {
        write!(out, "Scene::load_allowing_missing_images: {lenient}").unwrap();
    }
    // The fixture's folders are written as names, so that the golden files do not hold
    // the process id in the fixture's path.
    let root = dir
        .parent()
        .expect("the scene folder is inside the fixture");
    out.replace(&dir.display().to_string(), "<dir>")
        .replace(&root.display().to_string(), "<root>")
}

#[test]
fn scene_files_load_as_the_golden_files_say() {
    let cases_dir = expect_dir().join("scene");
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&cases_dir)
        .unwrap_or_else(|e| panic!("{}: {e}", cases_dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml" || e == "json"))
        .collect();
    cases.sort();
    assert!(cases.len() >= 40, "the scene cases are missing");
    let fixture = Fixture::new("cases");
    let dir = fixture.scene_folder();
    let mut failures = Vec::new();
    for case in &cases {
        let name = case.file_name().unwrap().to_string_lossy().to_string();
        let path = dir.join(&name);
        std::fs::copy(case, &path).unwrap();
        let actual = outcome(&path, &dir);
        if let Some(message) = golden_mismatch(&format!("scene/{name}.expect"), &actual) {
            failures.push(message);
        }
    }
    // A golden file whose case was removed would otherwise linger unnoticed.
    for entry in std::fs::read_dir(&cases_dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "expect") && !path.with_extension("").exists() {
            failures.push(format!("{} has no case beside it", path.display()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// The limits that need many entries, written in code rather than as files.
#[test]
fn painting_and_shade_counts_are_limited() {
    let fixture = Fixture::new("limits");
    let dir = fixture.scene_folder();
    let painting = |name: &str, shades: usize| {
        let shades: Vec<String> = (0..shades)
            .map(|i| {
                format!(
                    "{{ value = {}, image = \"lit.png\" }}",
                    i as f32 / shades as f32
                )
            })
            .collect();
        format!(
            "[[painting]]\nname = \"{name}\"\ncamera = {{ eye = [0, 0, 5], at = [0, 0, 0], fov_y_deg = 40 }}\nshades = [{}]\n",
            shades.join(", ")
        )
    };
    let load = |text: String| {
        let path = dir.join("limits.toml");
        std::fs::write(&path, text).unwrap();
        Scene::load(&path).map(|_| ()).map_err(|e| e.to_string())
    };
    let many: String = (0..=crate::limits::MAX_PAINTINGS)
        .map(|i| painting(&format!("p{i}"), 1))
        .collect();
    let err = load(format!("mesh = \"mesh.glb\"\n{many}")).unwrap_err();
    let max = crate::limits::MAX_PAINTINGS;
    assert!(
        err.contains(&format!(
            "{} paintings, more than the limit of {max}",
            max + 1
        )),
        "{err}"
    );
    let exactly: String = (0..crate::limits::MAX_PAINTINGS)
        .map(|i| painting(&format!("p{i}"), 1))
        .collect();
    assert_eq!(load(format!("mesh = \"mesh.glb\"\n{exactly}")), Ok(()));

    let shades = crate::limits::MAX_SHADE_LEVELS;
    let err = load(format!(
        "mesh = \"mesh.glb\"\n{}",
        painting("p", shades + 1)
    ))
    .unwrap_err();
    assert!(
        err.contains("17 shade images, more than the limit of 16"),
        "{err}"
    );
    assert_eq!(
        load(format!("mesh = \"mesh.glb\"\n{}", painting("p", shades))),
        Ok(())
    );
}

/// A scene path that is not a regular file, or is too large, is refused before it is
/// read (a sparse file of the limit plus one byte costs no disk).
#[test]
fn scene_paths_that_are_no_scene_file_are_refused_before_reading() {
    let fixture = Fixture::new("files");
    let dir = fixture.scene_folder();
    let err = Scene::load(&dir.join("images")).unwrap_err().to_string();
    assert!(err.ends_with("is a folder, not a scene file"), "{err}");
    let big = dir.join("big.toml");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(MAX_SCENE_BYTES + 1)
        .unwrap();
    let err = Scene::load(&big).unwrap_err().to_string();
    assert!(
        err.contains(&format!("is {} bytes, more than the", MAX_SCENE_BYTES + 1)),
        "{err}"
    );
}

/// A direction that validation accepts must give the lighting a unit direction: a
/// zero one lights nothing, silently. Components above about 1.8e19 overflow the
/// squared length to infinity, so normalising gives zero.
#[test]
fn every_validated_light_direction_normalises_to_a_unit_vector() {
    let fixture = Fixture::new("direction");
    let dir = fixture.scene_folder();
    for direction in ["[0, -1e-20, 0]", "[0, -3e19, 0]", "[0, -1e30, 0]"] {
        let path = dir.join("direction.toml");
        std::fs::write(
            &path,
            format!(
                "mesh = \"mesh.glb\"\n[[painting]]\nname = \"p\"\ncamera = {{ eye = [0, 0, 5], at = [0, 0, 0], fov_y_deg = 40 }}\nshades = [{{ value = 1, image = \"lit.png\" }}]\n[[light]]\ntype = \"directional\"\ndirection = {direction}\n"
            ),
        )
        .unwrap();
        let scene = match Scene::load(&path) {
            Ok(scene) => scene,
            // Refusing such a direction is as good as normalising it, if the message
            // names the field.
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains("direction"), "{direction}: {e}");
                continue;
            }
        };
        let light = Light::from_spec(&scene.spec.lights[0]);
        assert!(
            (light.direction.length() - 1.0).abs() < 1e-5,
            "direction {direction} passes validation but becomes {}",
            light.direction
        );
    }
}

/// `PaintingSpec::base` is what a scene file says with a painting's name, camera and
/// shades alone: its defaults are the parser's.
#[test]
fn a_base_painting_spec_has_the_scene_files_defaults() {
    let text = r#"
mesh = "mesh.glb"

[atlas]
uv = "existing"

[[painting]]
name = "front"
camera = { eye = [0.0, 0.0, 2.5], at = [0.0, 0.0, 0.0], up = [0.0, 1.0, 0.0], fov_y_deg = 30.0 }
shades = [{ value = 0.0, image = "dark.png" }, { value = 1.0, image = "lit.png" }]
"#;
    let parsed = SceneFile::parse(text, Path::new("scene.toml")).expect("the scene parses");
    let built = PaintingSpec::base(
        "front",
        CameraSpec::perspective([0.0, 0.0, 2.5], [0.0; 3], [0.0, 1.0, 0.0], 30.0),
        vec![
            ShadeSpec::new(0.0, "dark.png"),
            ShadeSpec::new(1.0, "lit.png"),
        ],
    );
    assert_eq!(parsed.paintings, vec![built]);
}
