//! Small scenes written to disk, for tests that need a valid bake to break or to run.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use paintbake::demo::{DemoOptions, write_demo};
use paintbake::export::mesh_glb;
use paintbake::mesh::Mesh;
use paintbake::pipeline::{JobOptions, Outcome, Quiet, bake_scene};
use paintbake::scene::{
    AtlasSection, CameraSpec, PaintingSpec, SceneFile, ShadeSpec, ShadingSection, UvSource,
};

/// Bakes `scene` into `output` as `paintbake bake` does without flags, printing nothing:
/// what most tests need of the pipeline.
pub fn bake_default(scene: &Path, output: &Path) -> paintbake::error::Result<Outcome> {
    bake_scene(scene, output, &JobOptions::default(), &Quiet)
}

/// A one-quad plane facing +Z with its own UVs: the smallest mesh the bake accepts with
/// `uv = "existing"`, so that a test's run takes milliseconds.
pub fn plane_mesh() -> Mesh {
    Mesh::single(
        "plane",
        vec![
            Vec3::new(-0.5, -0.5, 0.0),
            Vec3::new(0.5, -0.5, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(-0.5, 0.5, 0.0),
        ],
        vec![0, 1, 2, 0, 2, 3],
        Some(vec![
            Vec2::new(0.1, 0.9),
            Vec2::new(0.9, 0.9),
            Vec2::new(0.9, 0.1),
            Vec2::new(0.1, 0.1),
        ]),
    )
}

/// The plane's scene: a 32² atlas of its existing UVs, painted by one base painting from
/// +Z with two shade images, `dark.png` (value 0) and `lit.png` (value 1).
pub fn plane_spec() -> SceneFile {
    SceneFile {
        mesh: "mesh.glb".into(),
        atlas: AtlasSection {
            uv: UvSource::Existing,
            resolution: 32,
            padding: 2,
            materials: None,
        },
        shading: ShadingSection::default(),
        paintings: vec![PaintingSpec::base(
            "front",
            CameraSpec::perspective([0.0, 0.0, 2.5], [0.0; 3], [0.0, 1.0, 0.0], 30.0),
            vec![
                ShadeSpec::new(0.0, "dark.png"),
                ShadeSpec::new(1.0, "lit.png"),
            ],
        )],
        lights: Vec::new(),
        ambient: None,
    }
}

/// Writes a plane scene into `dir`: `mesh` as mesh.glb, the two shade images as uniform
/// 32² PNGs (grey 40 and 200), and [`plane_spec`] with `edit` applied as scene.toml.
/// Returns the scene file. The edit lets a test break one field without writing the
/// rest of the scene again.
pub fn write_plane(dir: &Path, mesh: &Mesh, edit: impl FnOnce(&mut SceneFile)) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("mesh.glb"), mesh_glb(mesh).unwrap()).unwrap();
    for (file, value) in [("dark.png", 40u8), ("lit.png", 200)] {
        image::RgbaImage::from_pixel(32, 32, image::Rgba([value, value, value, 255]))
            .save(dir.join(file))
            .unwrap();
    }
    let mut spec = plane_spec();
    edit(&mut spec);
    let path = dir.join("scene.toml");
    std::fs::write(&path, spec.to_toml()).unwrap();
    path
}

/// The plane scene as it is, in `dir`; returns scene.toml.
pub fn plane(dir: &Path) -> PathBuf {
    write_plane(dir, &plane_mesh(), |_| {})
}

/// The small demo in `dir` without its middle level (shades 0 and 1 only), its side
/// pattern or its far level: what the VRM MToon fallback can show exactly. Returns the
/// scene file.
pub fn two_level_demo(dir: &Path) -> PathBuf {
    let options = DemoOptions {
        side_pattern: false,
        far_level: None,
        ..DemoOptions::small()
    };
    let path = write_demo(dir, &options).expect("the demo scene is written");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut scene = SceneFile::parse(&text, &path).unwrap();
    for painting in &mut scene.paintings {
        painting.shades.retain(|s| s.value != 0.5);
    }
    std::fs::write(&path, scene.to_toml()).unwrap();
    path
}
