//! `--ktx2` (issue 16): Basis Universal UASTC KTX2 textures that the .glb references through
//! `KHR_texture_basisu`. The files are read back with the `ktx2` crate (levels, sizes,
//! format, descriptor, supercompression), their levels decoded with Binomial's transcoder
//! (the `basis-universal` crate), and the demo's hand-painted far level must be the
//! artist's after transcoding, within the codec's error and far from the automatic level
//! it replaced. Both documents pass the Khronos glTF-Validator with no errors.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use paintbake::demo::{DemoOptions, write_demo};
use paintbake::export::basisu::{Ktx2Mode, decode_uastc, psnr_rgb};
use paintbake::ktx2::{Encoding, level_bytes};
use paintbake::pipeline::{JobOptions, Outcome, Quiet, bake_scene};
use serde_json::Value;

use paintbake_tests::glb::{Glb, embedded_image};
use paintbake_tests::paths::scratch_dir;
use paintbake_tests::validator::validate_gltf;

/// The demo's hand-painted level (DemoOptions::far_level's default).
const FAR_LEVEL: usize = 3;
/// UASTC at the encoder's default level on the small demo's atlases measures 46.5 dB (the
/// view painting's mask) to 57.5 dB (the darkest level) at level 0, and uniform atlases
/// decode exactly (printed by `baked_with_png_fallback_references_every_ktx2`); a level
/// taken from the wrong source or flipped measures below 20 dB.
const MIN_PSNR_DB: f64 = 44.0;

struct Bake {
    dir: PathBuf,
    glb: PathBuf,
    outcome: Outcome,
}

fn bake(name: &str, mode: Ktx2Mode) -> Bake {
    let dir = scratch_dir(name);
    let scene = write_demo(&dir, &DemoOptions::small()).expect("the demo scene is written");
    let glb = dir.join("vase.glb");
    // Every bake but the plain one also carries the MToon fallback, so that the two
    // additions are checked together.
    let options = JobOptions {
        ktx2: mode,
        ktx2_dir: (mode != Ktx2Mode::Off).then(|| dir.join("ktx2")),
        mtoon: mode != Ktx2Mode::Off,
        report: Some(dir.join("report.json")),
        ..Default::default()
    };
    let outcome = bake_scene(&scene, &glb, &options, &Quiet).expect("the small demo bakes");
    Bake { dir, glb, outcome }
}

fn with_png() -> &'static Bake {
    static BAKE: OnceLock<Bake> = OnceLock::new();
    BAKE.get_or_init(|| bake("ktx2_basis_png", Ktx2Mode::WithPng))
}

/// The small demo baked without --ktx2 or --mtoon, to compare the others with.
fn plain() -> &'static Bake {
    static BAKE: OnceLock<Bake> = OnceLock::new();
    BAKE.get_or_init(|| bake("ktx2_basis_plain", Ktx2Mode::Off))
}

fn ktx2_only() -> &'static Bake {
    static BAKE: OnceLock<Bake> = OnceLock::new();
    BAKE.get_or_init(|| bake("ktx2_basis_only", Ktx2Mode::Only))
}

/// Each level of a KTX2 file as read by the `ktx2` crate, after zstd, decoded to RGBA8 by
/// Binomial's transcoder; also checks the container's facts.
fn decoded_levels(file: &[u8], res: u32, srgb: bool) -> Vec<Vec<u8>> {
    let reader = ktx2::Reader::new(file).expect("the KTX2 file parses");
    let header = reader.header();
    assert_eq!(header.format, None, "vkFormat is VK_FORMAT_UNDEFINED");
    assert_eq!((header.pixel_width, header.pixel_height), (res, res));
    assert_eq!(
        header.supercompression_scheme,
        Some(ktx2::SupercompressionScheme::Zstandard)
    );
    assert_eq!(reader.color_model(), Some(ktx2::ColorModel::UASTC));
    assert_eq!(
        reader.transfer_function(),
        Some(if srgb {
            ktx2::TransferFunction::SRGB
        } else {
            ktx2::TransferFunction::Linear
        })
    );
    let levels: Vec<_> = reader.levels().collect();
    assert_eq!(
        levels.len() as u32,
        paintbake::mips::level_count(res),
        "a full chain down to 1×1"
    );
    levels
        .iter()
        .enumerate()
        .map(|(i, level)| {
            let size = paintbake::mips::level_size(res, i as u32);
            let blocks =
                zstd::bulk::decompress(level.data, level.uncompressed_byte_length as usize)
                    .expect("each level is one zstd frame");
            assert_eq!(
                blocks.len() as u32,
                size.div_ceil(4) * size.div_ceil(4) * 16,
                "level {i}: 16 bytes per 4×4 block"
            );
            decode_uastc(&blocks, size, false).expect("the blocks are UASTC")
        })
        .collect()
}

/// The validator must report no errors; its warnings and infos are printed (KTX2 files
/// draw infos such as unsupported-extension notes from some validator versions).
fn no_validator_errors(path: &Path) {
    let report = validate_gltf(path);
    println!(
        "{}: {} errors, {} warnings, {} infos\nwarnings:\n{}",
        path.display(),
        report.errors,
        report.warnings,
        report.infos,
        report.listing(1)
    );
    assert_eq!(report.errors, 0, "errors:\n{}", report.listing(0));
}

fn mean_abs(a: &[u8], b: &[u8]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (x, y) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for c in 0..3 {
            sum += (f64::from(x[c]) - f64::from(y[c])).abs();
            n += 1;
        }
    }
    sum / n as f64
}

#[test]
fn baked_with_png_fallback_references_every_ktx2() {
    let b = with_png();
    let Glb { json, bin } = Glb::read(&b.glb);
    let used: Vec<&str> = json["extensionsUsed"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(used.contains(&"KHR_texture_basisu"));
    assert!(
        json.get("extensionsRequired").is_none(),
        "with the PNG fallback nothing is required"
    );
    let res = b.outcome.baked().resolution;
    let mut ktx2_textures = 0;
    for (t, texture) in json["textures"].as_array().unwrap().iter().enumerate() {
        let name = texture["name"].as_str().unwrap_or_default();
        let Some(basisu) = texture["extensions"].get("KHR_texture_basisu") else {
            // The hand-painted mipLevels textures stay PNG: the KTX2 chain holds them too.
            assert!(name.contains("_mip"), "texture {t} ({name}) has no KTX2");
            continue;
        };
        ktx2_textures += 1;
        let png = texture["source"]
            .as_u64()
            .expect("the PNG stays the source");
        assert_eq!(json["images"][png as usize]["mimeType"], "image/png");
        let ktx2 = basisu["source"].as_u64().unwrap();
        assert_eq!(json["images"][ktx2 as usize]["mimeType"], "image/ktx2");
        let file = embedded_image(&json, &bin, ktx2);
        let srgb = !(name.contains("mask") || name.contains("coverage"));
        let levels = decoded_levels(&file, res, srgb);
        let reference = image::load_from_memory(&embedded_image(&json, &bin, png))
            .unwrap()
            .to_rgba8();
        let psnr = psnr_rgb(reference.as_raw(), &levels[0]);
        println!(
            "{name}: {} bytes KTX2, {} bytes PNG, level 0 {psnr:.2} dB",
            file.len(),
            embedded_image(&json, &bin, png).len()
        );
        assert!(psnr >= MIN_PSNR_DB, "{name}: {psnr:.2} dB");
    }
    // Three shade levels, the coverage, the view painting's mask and its two levels.
    assert_eq!(ktx2_textures, 7);
    // The report has a line per KTX2 with the same figures.
    let report: Value =
        serde_json::from_slice(&std::fs::read(b.dir.join("report.json")).unwrap()).unwrap();
    let lines = report["ktx2"]
        .as_array()
        .expect("the report lists the KTX2s");
    assert_eq!(lines.len(), 7);
    for line in lines {
        // JSON has no infinity: a level decoded without any error reads as null.
        let psnr = match &line["psnr_db"] {
            Value::Null => f64::INFINITY,
            v => v.as_f64().expect("a number or null"),
        };
        assert!(psnr >= MIN_PSNR_DB, "{line}");
        assert!(line["ktx2_bytes"].as_u64().unwrap() < line["rgba8_bytes"].as_u64().unwrap());
    }
    no_validator_errors(&b.glb);
}

#[test]
fn the_hand_painted_level_is_the_artists_after_transcoding() {
    let b = with_png();
    let baked = b.outcome.baked();
    let res = baked.resolution;
    let coverage: Vec<f32> = baked.covered.iter().map(|&c| c as u8 as f32).collect();
    for level in &baked.levels {
        let file = std::fs::read(
            b.dir
                .join(format!("ktx2/painted_shade_{:.3}.ktx2", level.shade)),
        )
        .unwrap();
        let decoded = decoded_levels(&file, res, true);
        assert_eq!(
            level_bytes(&level.texels.linear(), Encoding::Srgb).len(),
            decoded[0].len()
        );
        let painted = level_bytes(&level.mips[FAR_LEVEL - 1].linear(), Encoding::Srgb);
        let automatic = paintbake::mips::coverage_chain(&level.texels.linear(), &coverage, res);
        let automatic = level_bytes(&automatic[FAR_LEVEL].texels, Encoding::Srgb);
        let to_painted = mean_abs(&painted, &decoded[FAR_LEVEL]);
        let to_automatic = mean_abs(&automatic, &decoded[FAR_LEVEL]);
        println!(
            "shade {}: level {FAR_LEVEL} |decoded - hand-painted| {to_painted:.3}/255, |decoded - automatic| {to_automatic:.3}/255",
            level.shade
        );
        // The codec's error on a 32² level: measured 0.29-0.52/255 (the automatic level
        // is 15-28/255 away).
        assert!(to_painted < 1.0, "shade {}: {to_painted}", level.shade);
        assert!(
            to_automatic > 8.0 * to_painted,
            "the automatic level would be as close: {to_automatic}"
        );
        // Every level is its source within the codec's error, not only the painted one.
        for (l, decoded) in decoded.iter().enumerate().skip(1) {
            let source = level_bytes(&level.mips[l - 1].linear(), Encoding::Srgb);
            let psnr = psnr_rgb(&source, decoded);
            assert!(
                psnr >= 30.0,
                "shade {} level {l}: {psnr:.1} dB",
                level.shade
            );
        }
    }
}

#[test]
fn ktx2_only_drops_the_pngs_and_requires_the_extension() {
    let b = ktx2_only();
    let Glb { json, bin } = Glb::read(&b.glb);
    let required: Vec<&str> = json["extensionsRequired"]
        .as_array()
        .expect("KHR_texture_basisu is required")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(required, ["KHR_texture_basisu"]);
    let res = b.outcome.baked().resolution;
    for texture in json["textures"].as_array().unwrap() {
        assert!(texture.get("source").is_none(), "{texture}");
        let image = texture["extensions"]["KHR_texture_basisu"]["source"]
            .as_u64()
            .unwrap();
        assert_eq!(json["images"][image as usize]["mimeType"], "image/ktx2");
        let name = texture["name"].as_str().unwrap();
        let srgb = !(name.contains("mask") || name.contains("coverage"));
        decoded_levels(&embedded_image(&json, &bin, image), res, srgb);
    }
    // Only the KTX2s are left: no PNG, no mipLevels (the chain is in each KTX2).
    assert_eq!(json["images"].as_array().unwrap().len(), 7);
    let text = json.to_string();
    assert!(!text.contains("mipLevels"), "mipLevels were dropped");
    assert!(!text.contains("image/png"));
    // Every texture reference of the extension still points at a texture that exists.
    let ext: paintbake::extension::PaintedShading = serde_json::from_value(
        json["materials"][0]["extensions"]["PAINTBAKE_painted_shading"].clone(),
    )
    .unwrap();
    for index in ext.texture_indices() {
        assert!((index as usize) < json["textures"].as_array().unwrap().len());
    }
    assert_eq!(
        json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"],
        ext.shade_levels.last().unwrap().texture.index
    );
    // The .glb is much smaller than with the PNGs beside the KTX2s.
    let png_size = std::fs::metadata(&with_png().glb).unwrap().len();
    let only_size = std::fs::metadata(&b.glb).unwrap().len();
    println!("--ktx2: {png_size} bytes, --ktx2-only: {only_size} bytes");
    assert!(only_size < png_size);
    no_validator_errors(&b.glb);
}

#[test]
fn gltf_output_writes_the_ktx2_beside_it() {
    let dir = scratch_dir("ktx2_basis_gltf");
    let scene = write_demo(
        &dir,
        &DemoOptions {
            side_pattern: false,
            ..DemoOptions::small()
        },
    )
    .unwrap();
    let gltf = dir.join("out/vase.gltf");
    let options = JobOptions {
        ktx2: Ktx2Mode::WithPng,
        ..Default::default()
    };
    bake_scene(&scene, &gltf, &options, &Quiet).unwrap();
    let json: Value = serde_json::from_slice(&std::fs::read(&gltf).unwrap()).unwrap();
    let ktx2: Vec<&str> = json["images"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|i| i["mimeType"] == "image/ktx2")
        .map(|i| i["uri"].as_str().unwrap())
        .collect();
    assert_eq!(ktx2.len(), 4, "three levels and the coverage: {ktx2:?}");
    for uri in ktx2 {
        assert!(uri.ends_with(".ktx2"), "{uri}");
        let bytes = std::fs::read(dir.join("out").join(uri)).unwrap();
        assert!(bytes.starts_with(b"\xABKTX 20\xBB"), "{uri} is a KTX2 file");
    }
    no_validator_errors(&gltf);
}

/// The JSON pointers of every value of `a` that `b` lacks or holds differently; what `b`
/// adds is not listed.
fn missing(a: &Value, b: &Value, path: &str, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                match y.get(k) {
                    Some(w) => missing(v, w, &format!("{path}/{k}"), out),
                    None => out.push(format!("{path}/{k}")),
                }
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, v) in x.iter().enumerate() {
                match y.get(i) {
                    Some(w) => missing(v, w, &format!("{path}/{i}"), out),
                    None => out.push(format!("{path}/{i}")),
                }
            }
        }
        (x, y) if x != y => out.push(path.to_string()),
        _ => {}
    }
}

#[test]
fn ktx2_and_mtoon_only_add_to_the_plain_bake() {
    // The plain bake only adds to the artist's document (real_assets.rs checks that), so
    // what --ktx2 --mtoon write must hold all of it: the KTX2 images, their buffer views,
    // the texture and material extensions come on top, and only the buffer grows.
    let plain = Glb::read(&plain().glb).json;
    let with = Glb::read(&with_png().glb).json;
    let mut found = Vec::new();
    missing(&plain, &with, "", &mut found);
    assert_eq!(
        found,
        ["/buffers/0/byteLength"],
        "--ktx2 --mtoon changed these"
    );
    let mtoon = &with["materials"][0]["extensions"]["VRMC_materials_mtoon"];
    assert_eq!(mtoon["specVersion"], "1.0");
    assert_eq!(
        mtoon["shadeColorFactor"],
        serde_json::json!([1.0, 1.0, 1.0])
    );
    let darkest =
        &plain["materials"][0]["extensions"]["PAINTBAKE_painted_shading"]["shadeLevels"][0];
    assert_eq!(
        mtoon["shadeMultiplyTexture"]["index"],
        darkest["texture"]["index"]
    );
    let used = with["extensionsUsed"].as_array().unwrap();
    assert!(used.iter().any(|v| v == "VRMC_materials_mtoon"));
}
