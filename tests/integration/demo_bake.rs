//! The demo scene end to end: accuracy against the procedural truth, validity of the
//! exported glTF, and read-back of what was written.

use std::path::PathBuf;
use std::sync::OnceLock;

use paintbake::accuracy::{Accuracy, measure};
use paintbake::demo::{DemoOptions, surface_colour, write_demo};
use paintbake::export::encode_png_srgb;
use paintbake::pipeline::{JobOptions, Outcome, Quiet, bake_scene, views_of};
use paintbake::scene::Scene;

use paintbake_tests::paths::scratch_dir;
use paintbake_tests::scenes::bake_default;
use paintbake_tests::validator::validate_gltf;

struct Baked {
    dir: PathBuf,
    glb: PathBuf,
    outcome: Outcome,
    accuracy: Accuracy,
}

/// The default demo, baked once for every test in this file.
fn baked() -> &'static Baked {
    static BAKED: OnceLock<Baked> = OnceLock::new();
    BAKED.get_or_init(|| {
        let dir = scratch_dir("demo_bake");
        let scene_path =
            write_demo(&dir, &DemoOptions::default()).expect("the demo scene is written");
        let glb = dir.join("vase.glb");
        let options = JobOptions {
            exr_dir: Some(dir.join("atlases")),
            report: Some(dir.join("report.json")),
            ktx2_dir: Some(dir.join("ktx2")),
            ..Default::default()
        };
        let outcome = bake_scene(&scene_path, &glb, &options, &Quiet).expect("the demo bakes");
        let scene = Scene::load(&scene_path).unwrap();
        let views = views_of(&scene).unwrap();
        let geometry = outcome.mesh.world();
        let accuracy = measure(
            outcome.baked(),
            outcome.texels(),
            &surface_colour,
            Some((&outcome.bvh, &geometry, &views)),
        );
        Baked {
            dir,
            glb,
            outcome,
            accuracy,
        }
    })
}

#[test]
fn demo_atlases_match_the_procedural_truth() {
    let b = baked();
    let res = b.outcome.baked().resolution;
    println!(
        "demo at {res}² atlas, paintings {}²:",
        DemoOptions::default().painting_size
    );
    for level in &b.accuracy.levels {
        println!(
            "  shade {:.1}: PSNR {:.2} dB, RMSE {:.5}, p99 error {:.5} over {} covered texels",
            level.shade, level.psnr, level.rmse, level.p99, level.texels
        );
    }
    println!(
        "  coverage of what the views see: {:.4}% of {} texels; of all surface texels: {:.4}%",
        100.0 * b.accuracy.coverage_of_seen,
        b.accuracy.seen_texels,
        100.0 * b.outcome.report.bake.coverage
    );
    // Measured: 68.16, 61.90 and 56.78 dB at shades 0, 0.5 and 1 (the vase's own lathe
    // atlas, 1024²); each level may lose at most 0.5 dB before this fails.
    let measured = [(0.0, 68.16), (0.5, 61.90), (1.0, 56.78)];
    assert_eq!(b.accuracy.levels.len(), measured.len());
    for (level, (shade, db)) in b.accuracy.levels.iter().zip(measured) {
        assert_eq!(level.shade, shade);
        assert!(
            level.psnr >= db - 0.5,
            "shade {} PSNR {:.2} dB is below the measured {db} dB less 0.5",
            level.shade,
            level.psnr
        );
    }
    // Measured 99.982%.
    assert!(
        b.accuracy.coverage_of_seen >= 0.9995,
        "coverage of seen texels {:.4} is below 99.95%",
        b.accuracy.coverage_of_seen
    );
}

#[test]
fn the_layer_one_paintings_reach_behind_the_handles() {
    let b = baked();
    let stats = &b.outcome.report.bake.paintings;
    for name in ["right_behind_handle", "left_behind_handle"] {
        let p = stats
            .iter()
            .find(|p| p.name == name)
            .expect("layer-1 painting baked");
        // The body behind a handle is a few thousand texels at 1024²; zero would mean the
        // layer peeled nothing or everything.
        assert!(p.texels > 1000, "{name} covers only {} texels", p.texels);
        let front = stats.iter().find(|p| p.name == "right").unwrap();
        assert!(
            p.texels < front.texels / 2,
            "{name} must cover only what layer 0 hid"
        );
    }
}

#[test]
fn the_exported_glb_is_valid_and_reads_back_as_baked() {
    let b = baked();
    validate_gltf(&b.glb).assert_clean();

    let (document, buffers, images) =
        gltf::import(&b.glb).expect("the glb reads back with the gltf crate");
    let material = document.materials().next().expect("one material");
    let base = material
        .pbr_metallic_roughness()
        .base_color_texture()
        .expect("baseColorTexture");
    let ext = material
        .extension_value("PAINTBAKE_painted_shading")
        .expect("the extension is on the material");
    let levels = ext["shadeLevels"].as_array().unwrap();
    assert_eq!(levels.len(), 3);
    let shades: Vec<f64> = levels
        .iter()
        .map(|l| l["shade"].as_f64().unwrap())
        .collect();
    assert_eq!(shades, vec![0.0, 0.5, 1.0], "levels are sorted by shade");
    assert_eq!(
        levels[2]["texture"]["index"].as_u64(),
        Some(base.texture().index() as u64)
    );
    assert!(
        document
            .extensions_used()
            .any(|e| e == "PAINTBAKE_painted_shading")
    );
    assert_eq!(document.extensions_required().count(), 0);

    // Every shade level's image decodes to exactly the 8-bit encoding of the baked atlas.
    let res = b.outcome.baked().resolution;
    for (level, baked_level) in levels.iter().zip(&b.outcome.baked().levels) {
        let texture = document
            .textures()
            .nth(level["texture"]["index"].as_u64().unwrap() as usize)
            .unwrap();
        let image = &images[texture.source().index()];
        assert_eq!((image.width, image.height), (res, res));
        let expected = image::load_from_memory(
            &encode_png_srgb(&baked_level.texels.linear(), res, res).unwrap(),
        )
        .unwrap()
        .to_rgb8();
        assert_eq!(
            image.pixels,
            expected.into_raw(),
            "shade {} differs from the bake",
            baked_level.shade
        );
    }
    // The geometry reads back with atlas UVs in [0,1].
    let mesh = document.meshes().next().unwrap();
    for primitive in mesh.primitives() {
        let reader = primitive.reader(|buf| Some(&buffers[buf.index()]));
        let uvs: Vec<[f32; 2]> = reader
            .read_tex_coords(0)
            .expect("TEXCOORD_0")
            .into_f32()
            .collect();
        assert!(
            uvs.iter()
                .all(|uv| uv.iter().all(|c| (0.0..=1.0).contains(c)))
        );
        assert!(reader.read_normals().is_some());
    }
}

#[test]
fn the_gltf_form_is_valid_too() {
    let b = baked();
    let out = b.dir.join("gltf_form/vase.gltf");
    let scene = b.dir.join("scene.toml");
    bake_default(&scene, &out).expect("the .gltf form bakes");
    validate_gltf(&out).assert_clean();
    let (document, _, images) = gltf::import(&out).expect("the .gltf reads back");
    assert_eq!(images.len(), document.textures().count());
}

#[test]
fn the_report_and_exr_atlases_are_written() {
    let b = baked();
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.dir.join("report.json")).unwrap()).unwrap();
    assert!(report["bake"]["coverage"].as_f64().unwrap() > 0.9);
    // Twelve base paintings and the view-dependent side pattern.
    assert_eq!(report["bake"]["paintings"].as_array().unwrap().len(), 13);
    assert!(report["timings"]["total"].as_f64().unwrap() > 0.0);
    assert!(report["mesh"]["triangles"].as_u64().unwrap() > 10_000);
    let exr = image::open(b.dir.join("atlases/painted_shade_1.000.exr"))
        .expect("the lit EXR reads back")
        .into_rgba32f();
    let res = b.outcome.baked().resolution;
    let lit = &b.outcome.baked().highest().texels;
    for (i, p) in exr.pixels().enumerate().step_by(997) {
        let expected = lit.get(i);
        assert!(
            (p[0] - expected.x).abs() < 1e-6 && (p[2] - expected.z).abs() < 1e-6,
            "EXR texel {i} differs"
        );
    }
    assert_eq!(exr.width(), res);
    assert!(b.dir.join("atlases/painted_coverage.png").is_file());
    assert!(
        b.dir
            .join("atlases/painted_view_side_pattern_mask.png")
            .is_file()
    );
    assert!(
        b.dir
            .join("atlases/painted_view_side_pattern_shade_1.000.exr")
            .is_file()
    );
}

/// Renders the demo asset at shade 1 everywhere (ambient 1, no lights, so the lit level
/// shows unlit by the lerp) from the framing camera, `size` pixels square; returns, over
/// pixels fully on the object, the mean |render - far colour| and |render - near colour|
/// at each pixel's surface point, and the mean level of detail.
fn far_and_near_error(size: u32) -> (f32, f32, usize) {
    use glam::{Vec2, Vec3};
    use paintbake::asset::BakedAsset;
    use paintbake::demo::far_colour;
    use paintbake::render::{RenderSettings, framing_camera, render_asset};
    use paintbake::shading::Lighting;
    use paintbake::visibility::SceneBvh;
    let asset = BakedAsset::load(&baked().glb).unwrap();
    let bvh = SceneBvh::build(&asset.geometry, Default::default());
    let camera = framing_camera(&asset.geometry, 1.0, 30.0, 30.0).expect("the vase can be framed");
    let settings = RenderSettings {
        width: size,
        height: size,
        camera,
        lighting: Lighting {
            ambient: Vec3::ONE,
            lights: Vec::new(),
        },
        spp: 4,
        background: Vec3::ZERO,
    };
    let frame = render_asset(&asset, &bvh, &settings);
    let (mut far, mut near, mut count) = (0.0, 0.0, 0);
    for y in 0..size {
        for x in 0..size {
            let pixel = frame.colour.get(x, y);
            if pixel.w < 1.0 {
                continue;
            }
            let uv = Vec2::new(
                (x as f32 + 0.5) / size as f32,
                (y as f32 + 0.5) / size as f32,
            );
            let (origin, direction) = camera.ray(uv);
            let Some((_, t)) = bvh.closest_front_hit(origin, direction, f32::INFINITY) else {
                continue;
            };
            let p = origin + direction * t;
            far += (pixel.truncate() - far_colour(p, 1.0)).abs().max_element();
            near += (pixel.truncate() - surface_colour(p, 1.0))
                .abs()
                .max_element();
            count += 1;
        }
    }
    (far / count as f32, near / count as f32, count)
}

#[test]
fn the_hand_painted_far_level_shows_from_afar_and_the_base_level_near() {
    // 64 pixels across the frame: about 10 atlas texels per pixel, mip level 3 to 4, the
    // hand-painted level and the ones derived from it. 640 pixels: about one texel per
    // pixel, level 0. The far error is not zero because coarse levels blur the far
    // colour's bands, which the point comparison does not; the near colour is what a
    // missing far level would show, 5× further off.
    let (far_to_far, far_to_near, far_pixels) = far_and_near_error(64);
    let (near_to_far, near_to_near, near_pixels) = far_and_near_error(640);
    println!(
        "far (64²): mean |render - hand-painted far colour| {far_to_far:.4}, |render - near colour| {far_to_near:.4} over {far_pixels} pixels"
    );
    println!(
        "near (640²): mean |render - hand-painted far colour| {near_to_far:.4}, |render - near colour| {near_to_near:.4} over {near_pixels} pixels"
    );
    assert!(
        far_to_far < 0.06 && far_to_far * 3.0 < far_to_near,
        "from afar the far level shows"
    );
    assert!(
        near_to_near < 0.05 && near_to_near * 3.0 < near_to_far,
        "near, the base level shows"
    );
}

/// PSNR of mip level `level` of a shade atlas against the hand-painted far truth
/// ([`paintbake::demo::far_colour`]) in atlas space: each of the level's texels against the
/// mean truth of the level-0 texels it covers, over the texels whose every level-0 texel
/// lies on the surface (a level's texels on a chart's rim average surface and gutter).
fn far_level_psnr(atlas: &paintbake::bake::ShadeAtlas, level: u32) -> (f64, usize) {
    let b = baked();
    let texels = b.outcome.texels();
    let res = b.outcome.baked().resolution as usize;
    let scale = 1usize << level;
    let side = res / scale;
    let mip = atlas.mips[level as usize - 1].linear();
    let (mut squared, mut count) = (0f64, 0usize);
    for y in 0..side {
        'texel: for x in 0..side {
            let mut truth = glam::Vec3::ZERO;
            for dy in 0..scale {
                for dx in 0..scale {
                    let i = texels.index[(y * scale + dy) * res + x * scale + dx];
                    if i == paintbake::atlas::texels::NO_TEXEL {
                        continue 'texel;
                    }
                    let p = texels.texels[i as usize].position;
                    truth += paintbake::demo::far_colour(p, atlas.shade);
                }
            }
            let error = mip[y * side + x] - truth / (scale * scale) as f32;
            squared += error.length_squared() as f64 / 3.0;
            count += 1;
        }
    }
    (
        paintbake::accuracy::psnr((squared / count as f64).sqrt()),
        count,
    )
}

/// The far paintings (level 3, 96² beside the near paintings' 768²) resampled into their
/// level of the atlas, and level 4 baked from their halves, against the far truth: what the
/// render test above sees only as a mean over a small image.
#[test]
fn the_hand_painted_far_level_matches_the_far_truth() {
    let b = baked();
    // Measured (dB, levels 3 and 4): shade 0 60.85 and 49.08, shade 0.5 49.56 and 40.42,
    // lit 44.82 and 34.23; the darker levels' smaller values give smaller errors. The
    // bounds sit 0.25 dB below.
    let measured = [
        (0.0, [60.85, 49.08]),
        (0.5, [49.56, 40.42]),
        (1.0, [44.82, 34.23]),
    ];
    for atlas in &b.outcome.baked().levels {
        let (_, psnrs) = measured
            .iter()
            .find(|(shade, _)| *shade == atlas.shade)
            .expect("the demo's shade values");
        for (level, reached) in [3, 4].into_iter().zip(psnrs) {
            let (psnr, texels) = far_level_psnr(atlas, level);
            println!(
                "shade {} level {level}: {psnr:.3} dB over {texels} texels",
                atlas.shade
            );
            assert!(texels > 2000, "level {level} has {texels} whole texels");
            assert!(
                psnr >= reached - 0.25,
                "shade {} level {level}: {psnr:.3} dB, measured {reached} dB",
                atlas.shade
            );
        }
    }
}

#[test]
fn ktx2_files_hold_every_level_of_every_atlas() {
    use paintbake::export::basisu::{decode_uastc, psnr_rgb};
    use paintbake::ktx2::level_bytes;
    let b = baked();
    let baked = &b.outcome.baked();
    let res = baked.resolution;
    for level in &baked.levels {
        let path = b
            .dir
            .join(format!("ktx2/painted_shade_{:.3}.ktx2", level.shade));
        let bytes = std::fs::read(&path).unwrap();
        let reader = ktx2::Reader::new(&bytes[..]).expect("the KTX2 file parses");
        let header = reader.header();
        assert_eq!((header.pixel_width, header.pixel_height), (res, res));
        // Basis Universal UASTC: no Vulkan format, the UASTC colour model, sRGB.
        assert_eq!(header.format, None);
        assert_eq!(reader.color_model(), Some(ktx2::ColorModel::UASTC));
        assert_eq!(
            reader.transfer_function(),
            Some(ktx2::TransferFunction::SRGB)
        );
        let levels: Vec<_> = reader.levels().collect();
        assert_eq!(
            levels.len() as u32,
            paintbake::mips::level_count(res),
            "a full chain"
        );
        // The demo's far level makes every chain custom: levels 1.. are the baked ones.
        assert_eq!(level.mips.len() + 1, levels.len());
        let sources = std::iter::once(&level.texels).chain(&level.mips);
        for (i, (file, source)) in levels.iter().zip(sources).enumerate() {
            let size = paintbake::mips::level_size(res, i as u32);
            let blocks = zstd::bulk::decompress(file.data, file.uncompressed_byte_length as usize)
                .expect("each level is one zstd frame");
            let decoded = decode_uastc(&blocks, size, false).expect("the blocks are UASTC");
            let psnr = psnr_rgb(
                &level_bytes(&source.linear(), paintbake::ktx2::Encoding::Srgb),
                &decoded,
            );
            // `paintbake bake --ktx2` on this demo measures 58.5-62.3 dB at level 0 and
            // 40.6 dB at the worst level (a small one, all edges).
            let min = if i == 0 { 55.0 } else { 38.0 };
            assert!(psnr >= min, "shade {} level {i}: {psnr:.2} dB", level.shade);
        }
    }
    let views = std::fs::read_dir(b.dir.join("ktx2"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("painted_view_")
        })
        .count();
    assert_eq!(views, 3, "the side pattern's mask and two shade levels");
}
