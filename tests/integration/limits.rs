//! The limits of docs/limits.md at the library's edge, and the replay of every regression
//! input in testdata/regressions/ through the fuzz checks (fuzz/checks.rs), so that what
//! the fuzz targets `asset_reader`, `image_decoder` and `cli_values` found stays fixed in
//! the normal test suite.

use std::path::{Path, PathBuf};
use std::time::Instant;

use paintbake::document::Document;
use paintbake::imaging::{Encoding, LinearImage};
use paintbake::io::{OUTPUT_MANIFEST, OwnedFolder};
use paintbake::limits;

use paintbake_tests::paths::{scratch_dir, workspace_root};

use crate::fuzz_checks;

fn regressions(kind: &str) -> Vec<PathBuf> {
    let dir = workspace_root().join("testdata/regressions").join(kind);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

#[test]
fn regression_inputs_pass_the_fuzz_checks() {
    let mut counts = Vec::new();
    for (kind, check) in [
        ("asset", fuzz_checks::asset as fn(&[u8])),
        ("image", fuzz_checks::image),
        ("cli", fuzz_checks::cli_values),
    ] {
        let files = regressions(kind);
        // An empty folder would make this test pass without checking anything.
        assert!(
            files.len() >= 5,
            "testdata/regressions/{kind} has only {} files",
            files.len()
        );
        for file in &files {
            println!("{kind}: {}", file.file_name().unwrap().to_string_lossy());
            let started = Instant::now();
            check(&std::fs::read(file).unwrap());
            // Every regression is refused (or read) at once; none may run for long.
            assert!(
                started.elapsed().as_secs_f64() < 20.0,
                "{} took {:?}",
                file.display(),
                started.elapsed()
            );
        }
        counts.push(format!("{} {kind}", files.len()));
    }
    println!("replayed {}", counts.join(", "));
}

/// The regression assets that must be refused are, with the reason named; the honest one
/// loads. (The fuzz check accepts either outcome; this pins down which.)
#[test]
fn regression_assets_are_refused_for_their_reason() {
    use paintbake::asset::BakedAsset;
    let expected = [
        ("baked-plane.glb", None),
        ("image-without-mime-type.glb", None),
        (
            "texture-without-source.glb",
            Some("texture 0 has no source image"),
        ),
        (
            "image-without-data.glb",
            Some("image 0 has neither a bufferView nor a uri"),
        ),
        ("no-texcoord-0.glb", Some("TEXCOORD_0")),
        ("shade-level-5.glb", Some("shade 5 is outside [0, 1]")),
        ("duplicate-shade-levels.glb", Some("is repeated")),
        ("coverage-texture-99.glb", Some("texture 99 does not exist")),
        (
            "instanced-1000-nodes-of-20000-triangles.glb",
            Some("20000000 triangles"),
        ),
    ];
    let dir = workspace_root().join("testdata/regressions/asset");
    assert_eq!(
        regressions("asset").len(),
        expected.len(),
        "every asset regression has its expectation here"
    );
    for (file, reason) in expected {
        let result = BakedAsset::load(&dir.join(file));
        match (reason, result) {
            (None, Ok(asset)) => assert!(!asset.materials.is_empty()),
            (None, Err(e)) => panic!("{file} should load: {e}"),
            (Some(reason), Ok(_)) => panic!("{file} should be refused ({reason})"),
            (Some(reason), Err(e)) => {
                let message = e.to_string();
                assert!(
                    message.contains(file) && message.contains(reason),
                    "{file}: {message}"
                );
            }
        }
    }
}

#[test]
fn a_decompression_bomb_is_refused_from_its_header() {
    let bomb = workspace_root().join("testdata/regressions/image/grey-bomb-20000x20000.png");
    let bytes = std::fs::read(&bomb).unwrap();
    assert!(bytes.len() < 400_000, "the bomb is a small file");
    let started = Instant::now();
    let err = LinearImage::decode(&bytes, &bomb, Encoding::Srgb)
        .unwrap_err()
        .to_string();
    // Decoding 400 million pixels takes seconds; refusing from the header takes none.
    assert!(
        started.elapsed().as_secs_f64() < 0.5,
        "{:?}",
        started.elapsed()
    );
    assert!(
        err.contains("grey-bomb-20000x20000.png")
            && err.contains("20000x20000")
            && err.contains("16384"),
        "{err}"
    );
}

#[test]
fn the_largest_accepted_image_is_within_every_limit() {
    // 8192² is accepted by the size check, one pixel more is not.
    assert!(limits::check_image_size(8192, 8192).is_ok());
    assert!(limits::check_image_size(8192, 8193).is_err());
    assert!(limits::check_image_size(16384, 16).is_ok());
    assert!(limits::check_image_size(16385, 16).is_err());
}

// The image file limit leaves room for the largest accepted image as an uncompressed
// 32-bit float RGBA EXR; checked when the tests compile.
const _: () = assert!(paintbake::painting::MAX_IMAGE_FILE_BYTES > limits::MAX_IMAGE_PIXELS * 16);

fn gltf_with(json: serde_json::Value) -> Document {
    let bytes = serde_json::to_vec(&json).unwrap();
    Document::from_bytes(&bytes, Path::new("count.gltf"), &mut |_| {
        unreachable!("no external files")
    })
    .unwrap()
}

#[test]
fn triangles_are_counted_with_every_instance_before_expanding() {
    let doc = gltf_with(serde_json::json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0, 1] }],
        "nodes": [
            { "mesh": 0, "children": [2] },
            { "mesh": 1 },
            { "mesh": 0, "extensions": { "EXT_mesh_gpu_instancing": { "attributes": { "TRANSLATION": 2 } } } },
            { "mesh": 0 }
        ],
        "meshes": [
            { "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] },
            { "primitives": [{ "attributes": { "POSITION": 0 }, "mode": 5 }, { "attributes": { "POSITION": 0 }, "mode": 1 }] }
        ],
        "accessors": [
            { "componentType": 5126, "count": 30, "type": "VEC3" },
            { "componentType": 5125, "count": 300, "type": "SCALAR" },
            { "componentType": 5126, "count": 7, "type": "VEC3" }
        ]
    }));
    // Node 0: 100; its child node 2: 100 × 7 instances; node 1: a strip of 30 vertices (28)
    // and lines (none); node 3 is in no scene.
    assert_eq!(limits::document_triangles(&doc), 100 + 700 + 28);
    assert!(limits::check_triangles(&doc).is_ok());
}

fn folder(name: &str) -> PathBuf {
    scratch_dir(&format!("limits/{name}"))
}

#[test]
fn owned_folders_are_new_empty_or_paintbakes_own() {
    // A folder that does not exist yet, or is empty, is paintbake's to write.
    let base = folder("owned");
    let new = base.join("new");
    let mut owned = OwnedFolder::open(&new, "--exr", false).unwrap();
    owned
        .write(vec![(new.join("a.png"), b"first".to_vec())])
        .unwrap();
    assert!(new.join(OUTPUT_MANIFEST).is_file());
    // Written again: what it wrote may be replaced.
    let mut again = OwnedFolder::open(&new, "--exr", false).unwrap();
    again
        .write(vec![(new.join("a.png"), b"second".to_vec())])
        .unwrap();
    assert_eq!(std::fs::read(new.join("a.png")).unwrap(), b"second");
    // Changed by someone since: refused, naming the file and the way out.
    std::fs::write(new.join("a.png"), b"edited").unwrap();
    let mut third = OwnedFolder::open(&new, "--exr", false).unwrap();
    let err = third
        .write(vec![(new.join("a.png"), b"third".to_vec())])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("a.png") && err.contains("changed since") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(new.join("a.png")).unwrap(), b"edited");
    // A file paintbake never wrote there: refused too.
    std::fs::write(new.join("notes.txt"), b"mine").unwrap();
    let err = third
        .write(vec![(new.join("notes.txt"), b"x".to_vec())])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("notes.txt") && err.contains("was not written by paintbake"),
        "{err}"
    );
    // --force writes anyway.
    let mut forced = OwnedFolder::open(&new, "--exr", true).unwrap();
    forced
        .write(vec![(new.join("a.png"), b"forced".to_vec())])
        .unwrap();
    assert_eq!(std::fs::read(new.join("a.png")).unwrap(), b"forced");

    // A folder with someone's files and no manifest is not opened at all.
    let foreign = base.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("thesis.txt"), b"years").unwrap();
    let err = OwnedFolder::open(&foreign, "demo", false)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("demo") && err.contains("did not write") && err.contains("--force"),
        "{err}"
    );
    assert!(OwnedFolder::open(&foreign, "demo", true).is_ok());
    // Nor is a file.
    let err = OwnedFolder::open(&foreign.join("thesis.txt"), "--ktx2", false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("not a folder"), "{err}");
}

#[test]
fn available_memory_is_found_on_linux() {
    let (bytes, what) = limits::available_memory().expect("/proc/meminfo is readable");
    assert!(bytes > 0, "{what}");
    println!("available: {} ({what})", limits::human_bytes(bytes));
}

/// The command line's bake (`BakeOptions::compact_colour`) keeps finished colour atlases
/// as their PNGs' bytes, so an 8192² bake stays under 6 GB (docs/limits.md), but only
/// where PNGs are all it writes: with `--exr` or `--mtoon` the atlases stay floats. Either
/// way the asset is the same to the byte.
#[test]
fn compact_colour_atlases_serve_pngs_alone_and_change_no_byte() {
    use paintbake::bake::{BakeOptions, ColourTexels};
    use paintbake::pipeline::{JobOptions, Quiet, bake_scene};

    let dir = scratch_dir("limits_compact_colour");
    let scene = paintbake::demo::write_demo(&dir, &paintbake::demo::DemoOptions::small())
        .expect("the demo scene is written");
    let compact = BakeOptions {
        compact_colour: true,
        ..Default::default()
    };
    let bake = |name: &str, options: JobOptions| {
        let output = dir.join(name);
        let outcome = bake_scene(&scene, &output, &options, &Quiet).expect("the demo bakes");
        (outcome, std::fs::read(&output).unwrap())
    };
    let colour = |outcome: &paintbake::pipeline::Outcome| -> Vec<bool> {
        let baked = outcome.baked();
        let atlases = baked
            .levels
            .iter()
            .chain(baked.views.iter().flat_map(|v| &v.levels));
        atlases
            .flat_map(|a| std::iter::once(&a.texels).chain(&a.mips))
            .map(|t| matches!(t, ColourTexels::Srgb8(_)))
            .collect()
    };
    let (floats, floats_glb) = bake("floats.glb", JobOptions::default());
    let (bytes, bytes_glb) = bake(
        "bytes.glb",
        JobOptions {
            bake: compact.clone(),
            ..Default::default()
        },
    );
    // The demo has a view painting and a hand-painted far level: every kind of level.
    let held = colour(&bytes);
    assert!(
        held.len() > 2 * (bytes.baked().levels.len() + 1),
        "{held:?}"
    );
    assert!(
        held.iter().all(|&c| c),
        "every colour atlas compact: {held:?}"
    );
    assert!(colour(&floats).iter().all(|&c| !c));
    assert!(
        bytes_glb == floats_glb,
        "the compact bake wrote a different asset"
    );
    for (name, options) in [
        (
            "exr.glb",
            JobOptions {
                exr_dir: Some(dir.join("atlases")),
                bake: compact.clone(),
                ..Default::default()
            },
        ),
        (
            "mtoon.glb",
            JobOptions {
                mtoon: true,
                bake: compact.clone(),
                ..Default::default()
            },
        ),
    ] {
        let (outcome, _) = bake(name, options);
        assert!(
            colour(&outcome).iter().all(|&c| !c),
            "{name}: floats are needed"
        );
    }
}
