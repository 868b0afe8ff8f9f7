//! The `uv` rule: a mesh's own TEXCOORD_0 is baked into unchanged; a mesh without UVs
//! gets an xatlas atlas; `uv = "existing"` on a mesh without UVs is an error.

use paintbake::demo::{DemoOptions, DemoView, write_painted_scene};
use paintbake::mesh::Mesh;
use paintbake::scene::UvSource;

use paintbake_tests::paths::scratch_dir;
use paintbake_tests::scenes::bake_default;
use paintbake_tests::validator::validate_gltf;

fn uv_sphere() -> Mesh {
    paintbake::demo::uv_sphere(24, 0.5)
}

fn six_views() -> Vec<DemoView> {
    paintbake::demo::axis_views(2.5)
}

#[test]
fn existing_uvs_are_baked_into_unchanged() {
    let dir = scratch_dir("existing_uvs");
    let mesh = uv_sphere();
    let options = DemoOptions {
        painting_size: 256,
        resolution: 256,
        ..Default::default()
    };
    let scene =
        write_painted_scene(&dir, &mesh, &six_views(), &options, UvSource::Existing).unwrap();
    let out = dir.join("sphere.glb");
    let outcome = bake_default(&scene, &out).expect("bakes");
    assert_eq!(
        outcome.report.atlas.materials[0].source,
        paintbake::atlas::AtlasSource::Existing
    );
    validate_gltf(&out).assert_clean();

    let (document, buffers, _) = gltf::import(&out).unwrap();
    let primitive = document
        .meshes()
        .next()
        .unwrap()
        .primitives()
        .next()
        .unwrap();
    let reader = primitive.reader(|b| Some(&buffers[b.index()]));
    let uvs: Vec<[f32; 2]> = reader.read_tex_coords(0).unwrap().into_f32().collect();
    let expected: Vec<[f32; 2]> = mesh.parts[0]
        .uvs
        .as_ref()
        .unwrap()
        .iter()
        .map(|v| v.to_array())
        .collect();
    assert_eq!(uvs, expected, "TEXCOORD_0 must be written back bit for bit");
    let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    assert_eq!(indices, mesh.parts[0].indices);
    // The sphere is fully visible from six axis views: nearly everything is covered.
    assert!(
        outcome.report.bake.coverage > 0.99,
        "coverage {}",
        outcome.report.bake.coverage
    );

    // "auto" picks the existing UVs too.
    let auto = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("uv = \"existing\"", "uv = \"auto\"");
    std::fs::write(&scene, auto).unwrap();
    let outcome = bake_default(&scene, &dir.join("auto.glb")).unwrap();
    assert_eq!(
        outcome.report.atlas.materials[0].source,
        paintbake::atlas::AtlasSource::Existing
    );
}

#[test]
fn meshes_without_uvs_get_xatlas_and_existing_is_refused() {
    let dir = scratch_dir("no_uvs");
    let mut mesh = uv_sphere();
    mesh.parts[0].uvs = None;
    let options = DemoOptions {
        painting_size: 128,
        resolution: 128,
        ..Default::default()
    };
    let scene = write_painted_scene(&dir, &mesh, &six_views(), &options, UvSource::Auto).unwrap();
    let outcome = bake_default(&scene, &dir.join("auto.glb")).unwrap();
    assert_eq!(
        outcome.report.atlas.materials[0].source,
        paintbake::atlas::AtlasSource::Xatlas
    );
    assert!(outcome.report.atlas.materials[0].charts > 0);

    let existing = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("uv = \"auto\"", "uv = \"existing\"");
    std::fs::write(&scene, existing).unwrap();
    let error = bake_default(&scene, &dir.join("existing.glb"))
        .err()
        .expect("existing UVs are required");
    assert!(
        error.to_string().contains("TEXCOORD_0 is missing"),
        "{error}"
    );
    assert!(!dir.join("existing.glb").exists());
}
