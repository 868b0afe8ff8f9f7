//! `paintbake diff` as a regression suite uses it (issue 17), on real bakes of the Blender
//! character (testdata/character.glb: three painted materials, a rig, an animation and a
//! shape key). `init` chooses the views; every painting is rendered from a procedural
//! colour in the posed geometry, so two bakes of the same paintings must compare equal,
//! and a bake whose paintings were changed in a known way must fail exactly where the
//! change went. The reports are checked against the committed JSON schema and parsed as
//! JUnit XML. ꟻLIP is checked against the reference implementation's figures.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use image::ImageEncoder;
use paintbake::demo::surface_colour;
use paintbake::diff::{
    AtlasDiff, Criteria, DiffOptions, DiffReport, MaskKind, Metrics, Outcome, Role, diff_files,
};
use paintbake::document::Document;
use paintbake::imaging::linear_to_srgb8;
use paintbake::mesh::gltf_load;
use paintbake::pipeline::{Outcome as BakeOutcome, Quiet, views_of};
use paintbake::render::{PixelHit, view_hits};
use paintbake::scene::Scene;
use paintbake::visibility::SceneBvh;
use paintbake::workflow::views::ViewOptions;
use paintbake::workflow::{InitOptions, init};
use serde_json::Value;

use paintbake_tests::paths::{scratch_dir, workspace_root};
use paintbake_tests::scenes::bake_default;

const SIZE: u32 = 128;
/// The shade level whose painting is shifted, and the shift in 8-bit sRGB steps.
const SHIFTED_SHADE: f32 = 0.5;
const SHIFT: u8 = 2;
/// Pixels of margin between the shifted pixels and any other material's (see [`bake`]).
const SHIFT_MARGIN: i64 = 2;

/// A painting change: `steps` added to the sRGB codes of the pixels of the first
/// painting at `shade` that show material `material` (away from its borders).
#[derive(Clone, Copy)]
struct Shift {
    material: &'static str,
    shade: f32,
    steps: u8,
}

struct Bake {
    output: PathBuf,
    outcome: BakeOutcome,
}

/// `init` on the character, the paintings rendered from the procedural colour (shifted
/// where asked), and the bake.
fn bake(case: &str, shift: Option<Shift>) -> Bake {
    let dir = scratch_dir(&format!("diff_regression_{case}"));
    let input = workspace_root().join("testdata/character.glb");
    let options = InitOptions {
        views: ViewOptions {
            count: 4,
            ..Default::default()
        },
        shades: vec![0.0, SHIFTED_SHADE, 1.0],
        painting_size: SIZE,
        resolution: SIZE,
        ..Default::default()
    };
    init(&input, &dir, &options, &Quiet).expect("init works on the character");
    let scene_path = dir.join("scene.toml");
    let scene = Scene::load(&scene_path).unwrap();
    let document = Document::load(&input).unwrap();
    let (mesh, _) = gltf_load::from_document(&document).unwrap();
    let geometry = mesh.world();
    let bvh = SceneBvh::build(&geometry, Default::default());
    let material_name = |triangle: u32| {
        let part = geometry.triangle_part[triangle as usize] as usize;
        mesh.parts[part]
            .material
            .and_then(|m| document.json["materials"][m]["name"].as_str())
            .unwrap_or_default()
            .to_string()
    };
    let views = views_of(&scene).unwrap();
    for (p, (spec, view)) in scene.spec.paintings.iter().zip(&views).enumerate() {
        let hits = view_hits(&bvh, &geometry, view);
        let (w, h) = (view.width as i64, view.height as i64);
        let shows = |x: i64, y: i64, material: &str| {
            (0..w).contains(&x)
                && (0..h).contains(&y)
                && matches!(hits[(y * w + x) as usize],
                    PixelHit::Surface { triangle, .. } if material_name(triangle) == material)
        };
        // The shift covers the pixels that show the material with every pixel within
        // SHIFT_MARGIN showing it too, so that no other material's texels filter a
        // shifted pixel: the change then belongs to that material alone.
        let shifted = |i: usize, s: &Shift| {
            let (x, y) = (i as i64 % w, i as i64 / w);
            (-SHIFT_MARGIN..=SHIFT_MARGIN).all(|dy| {
                (-SHIFT_MARGIN..=SHIFT_MARGIN).all(|dx| shows(x + dx, y + dy, s.material))
            })
        };
        for shade in &spec.shades {
            let mut rgb = Vec::with_capacity(hits.len() * 3);
            for (i, hit) in hits.iter().enumerate() {
                let colour = match *hit {
                    // A colour that varies over about half a metre, so that the
                    // character's 128² atlases resolve it.
                    PixelHit::Surface { position, .. } => {
                        surface_colour(position * 0.1, shade.value)
                    }
                    PixelHit::Background => glam::Vec3::splat(0.2),
                };
                let steps = match &shift {
                    Some(s) if p == 0 && shade.value == s.shade && shifted(i, s) => s.steps,
                    _ => 0,
                };
                for c in colour.to_array() {
                    rgb.push(linear_to_srgb8(c).saturating_add(steps));
                }
            }
            let mut png = Vec::new();
            image::codecs::png::PngEncoder::new(&mut png)
                .write_image(
                    &rgb,
                    view.width,
                    view.height,
                    image::ExtendedColorType::Rgb8,
                )
                .unwrap();
            std::fs::write(scene.resolve(&shade.image), png).unwrap();
        }
    }
    let output = dir.join("baked.glb");
    let outcome = bake_default(&scene_path, &output).expect("the character bakes");
    Bake { output, outcome }
}

fn golden() -> &'static Bake {
    static BAKE: OnceLock<Bake> = OnceLock::new();
    BAKE.get_or_init(|| bake("golden", None))
}

fn again() -> &'static Bake {
    static BAKE: OnceLock<Bake> = OnceLock::new();
    BAKE.get_or_init(|| bake("again", None))
}

/// The material of the character whose lit painting is shifted: the first one painted.
fn shifted_material() -> &'static str {
    "skin"
}

fn shifted() -> &'static Bake {
    static BAKE: OnceLock<Bake> = OnceLock::new();
    BAKE.get_or_init(|| {
        bake(
            "shifted",
            Some(Shift {
                material: shifted_material(),
                shade: SHIFTED_SHADE,
                steps: SHIFT,
            }),
        )
    })
}

fn schema() -> &'static jsonschema::Validator {
    static SCHEMA: OnceLock<jsonschema::Validator> = OnceLock::new();
    SCHEMA.get_or_init(|| {
        let path = workspace_root().join("docs/schema/diff-report.schema.json");
        let schema: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        jsonschema::validator_for(&schema).expect("the committed schema is a valid JSON Schema")
    })
}

/// The report as JSON, checked against the committed schema.
fn checked_json(report: &DiffReport) -> Value {
    let json = paintbake::diff::json::to_json(report);
    let errors: Vec<String> = schema()
        .iter_errors(&json)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(
        errors.is_empty(),
        "the report does not follow the schema:\n{}",
        errors.join("\n")
    );
    json
}

fn diff(a: &Path, b: &Path, criteria: Criteria, mask: Option<MaskKind>) -> DiffReport {
    let options = DiffOptions {
        criteria,
        mask,
        structure: true,
        ..Default::default()
    };
    diff_files(a, b, &options).unwrap()
}

fn verdict(d: &AtlasDiff) -> &Metrics {
    match &d.outcome {
        Outcome::Compared(c) => c.verdict(),
        other => panic!("{} was not compared: {other:?}", d.label),
    }
}

#[test]
fn material_names_in_the_fixture_are_as_expected() {
    // The shift below is aimed at a material by name; if the fixture's names change, this
    // says so instead of letting the shift miss.
    let report = diff(
        &golden().output,
        &golden().output,
        Criteria::default(),
        None,
    );
    let mut materials: Vec<&str> = report.atlases.iter().map(|d| d.material.as_str()).collect();
    materials.dedup();
    assert_eq!(materials.len(), 3, "{materials:?}");
    assert!(materials.contains(&shifted_material()), "{materials:?}");
}

#[test]
fn two_bakes_of_the_same_scene_pass_with_byte_identical_metrics() {
    let (a, b) = (&golden().output, &again().output);
    let report = diff(a, b, Criteria::default(), None);
    println!("{}", report.summary());
    assert!(report.passed(), "{}", report.summary());
    assert!(report.structure_changes().is_empty());
    // Three materials, each with three levels and coverage.
    assert_eq!(report.atlases.len(), 12, "{}", report.summary());
    for d in &report.atlases {
        let m = verdict(d);
        assert_eq!((m.max, m.over_tolerance), (0.0, 0), "{}", d.label);
        assert!(
            m.kept > 0 && m.kept < m.total,
            "{}: the coverage mask keeps {} of {}",
            d.label,
            m.kept,
            m.total
        );
    }
    // The metrics of A against B are byte for byte those of A against itself, and the
    // same on a second run: nothing in them depends on the run.
    let atlases = |r: &DiffReport| serde_json::to_string(&checked_json(r)["atlases"]).unwrap();
    let self_report = diff(a, a, Criteria::default(), None);
    assert_eq!(atlases(&report), atlases(&self_report));
    assert_eq!(
        atlases(&report),
        atlases(&diff(a, b, Criteria::default(), None))
    );
}

#[test]
fn a_shifted_painting_fails_naming_its_material_and_level() {
    let (a, b) = (&golden().output, &shifted().output);
    let report = diff(a, b, Criteria::default(), None);
    println!("{}", report.summary());
    assert!(!report.passed());
    let failed: Vec<&AtlasDiff> = report.atlases.iter().filter(|d| !d.passed()).collect();
    let names: Vec<&str> = failed.iter().map(|d| d.label.as_str()).collect();
    assert_eq!(
        names,
        [format!("{}: shade {SHIFTED_SHADE}", shifted_material())],
        "{}",
        report.summary()
    );
    let last = report.summary().lines().last().unwrap().to_string();
    assert!(
        last.starts_with("FAIL") && last.contains(names[0]),
        "{last}"
    );
    let json = checked_json(&report);
    assert_eq!(json["passed"], false);
    assert_eq!(json["counts"]["failed"], 1);

    // The figures of the shifted level: a change of at most the shift plus one step of
    // re-encoding after blending, on most covered texels.
    let m = verdict(failed[0]).clone();
    println!(
        "shifted level: max {:.2}/255, over 1/255 on {} of {} texels ({:.2}%), psnr {:.2} dB",
        m.max * 255.0,
        m.over_tolerance,
        m.kept,
        100.0 * m.over_fraction,
        m.psnr
    );
    assert!(
        m.max * 255.0 <= SHIFT as f64 + 1.0 + 1e-3,
        "max {}",
        m.max * 255.0
    );
    assert!(m.over_fraction > 0.0);

    // A tolerance at the largest change passes, for every level or for that level only;
    // one step below it fails.
    let steps = (m.max * 255.0).round();
    let at = |steps: f64| steps / 255.0;
    assert!(
        diff(
            a,
            b,
            Criteria {
                tolerance: at(steps),
                ..Default::default()
            },
            None
        )
        .passed()
    );
    assert!(
        diff(
            a,
            b,
            Criteria {
                level_tolerances: vec![(SHIFTED_SHADE, at(steps))],
                ..Default::default()
            },
            None
        )
        .passed()
    );
    assert!(
        !diff(
            a,
            b,
            Criteria {
                tolerance: at(steps - 1.0),
                ..Default::default()
            },
            None
        )
        .passed()
    );
    // Allowing a fraction just above the texels over the tolerance passes; just below
    // fails.
    let allow = |f: f64| Criteria {
        allow: f,
        ..Default::default()
    };
    assert!(diff(a, b, allow(m.over_fraction * 1.01), None).passed());
    assert!(!diff(a, b, allow(m.over_fraction * 0.99), None).passed());
}

#[test]
fn a_shift_of_the_lit_level_shows_in_flip_and_psnr() {
    let report = diff(
        &golden().output,
        &shifted().output,
        Criteria::default(),
        None,
    );
    let level = report
        .atlases
        .iter()
        .find(|d| d.material == shifted_material() && d.role == Some(Role::Shade(SHIFTED_SHADE)))
        .unwrap();
    let m = verdict(level);
    let flip = m.flip.expect("colour levels get ꟻLIP");
    println!(
        "ꟻLIP of a {SHIFT}-step shift: mean {:.5}, p99 {:.5}, max {:.5}; PSNR {:.2} dB",
        flip.mean, flip.p99, flip.max, m.psnr
    );
    // Two 8-bit steps on a few percent of the texels are far below what ꟻLIP calls
    // visible (its errors run to 1), but not zero: measured 0.0036.
    assert!(flip.mean > 0.002 && flip.mean < 0.01, "{flip:?}");
    // At most two steps on every texel would give 20 log10(255 / 2) = 42.1 dB; the shift
    // reaches a few percent of them (measured 57.8 dB).
    assert!(m.psnr > 42.1 && m.psnr < 60.0, "{}", m.psnr);
    // A PSNR floor above what the shift reaches fails it.
    let floor = Criteria {
        tolerance: 1.0,
        min_psnr: Some(m.psnr + 0.1),
        ..Default::default()
    };
    assert!(!diff(&golden().output, &shifted().output, floor, None).passed());
}

/// The golden bake with the gutter texels of one atlas changed: those outside every
/// texel the bake wrote from the surface (its own rasterisation, not diff's).
fn gutter_changed() -> &'static PathBuf {
    static FILE: OnceLock<PathBuf> = OnceLock::new();
    FILE.get_or_init(|| {
        let golden = golden();
        let material = golden
            .outcome
            .material(shifted_material())
            .expect("the shifted material was baked");
        let surface = &material.baked.surface;
        let mut doc = Document::load(&golden.output).unwrap();
        let image = doc.json["images"]
            .as_array()
            .unwrap()
            .iter()
            .position(|i| i["name"] == format!("{}_lit", shifted_material()))
            .expect("the lit atlas is named <material>_lit");
        let (png, _) = doc
            .image_bytes(image, &mut paintbake::document::file_reader(&golden.output))
            .unwrap();
        let mut rgba = image::load_from_memory(&png).unwrap().into_rgba8();
        let mut changed = 0;
        for (i, p) in rgba.pixels_mut().enumerate() {
            if !surface[i] {
                p.0 = [255, 0, 255, 255];
                changed += 1;
            }
        }
        assert!(changed > 1000, "only {changed} gutter texels");
        let mut encoded = Vec::new();
        image::codecs::png::PngEncoder::new(&mut encoded)
            .write_image(rgba.as_raw(), rgba.width(), rgba.height(), image::ExtendedColorType::Rgba8)
            .unwrap();
        // The new PNG goes at the end of the BIN chunk, in a buffer view of its own.
        let mut bin = doc.buffers[0].clone();
        bin.resize(bin.len().next_multiple_of(4), 0);
        let views = doc.json["bufferViews"].as_array_mut().unwrap();
        views.push(serde_json::json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": encoded.len() }));
        let view = views.len() - 1;
        bin.extend_from_slice(&encoded);
        bin.resize(bin.len().next_multiple_of(4), 0);
        doc.json["images"][image]["bufferView"] = view.into();
        doc.json["buffers"][0]["byteLength"] = bin.len().into();
        let path = golden.output.with_file_name("gutter_changed.glb");
        std::fs::write(&path, paintbake::export::package::glb_bytes(&doc.json, &bin).unwrap()).unwrap();
        path
    })
}

#[test]
fn gutter_only_changes_pass_under_coverage_and_charts_and_fail_under_none() {
    let (a, b) = (&golden().output, gutter_changed());
    let coverage = diff(a, b, Criteria::default(), Some(MaskKind::Coverage));
    assert!(coverage.passed(), "{}", coverage.summary());
    let charts = diff(a, b, Criteria::default(), Some(MaskKind::Charts));
    assert!(charts.passed(), "{}", charts.summary());
    let none = diff(a, b, Criteria::default(), Some(MaskKind::None));
    println!("{}", none.summary());
    assert!(!none.passed());
    let failed: Vec<&str> = none
        .atlases
        .iter()
        .filter(|d| !d.passed())
        .map(|d| d.label.as_str())
        .collect();
    assert_eq!(failed, [format!("{}: shade 1", shifted_material())]);
    checked_json(&none);
}

#[test]
fn charts_agree_with_the_texels_the_bake_wrote() {
    // diff's own rasterisation of the UV charts against the bake's: the texels the bake
    // wrote from the surface are exactly those inside the charts, and every covered texel
    // is among them.
    let golden = golden();
    let report = diff(&golden.output, &golden.output, Criteria::default(), None);
    for bake in &golden.outcome.materials {
        let written = bake.baked.surface.iter().filter(|&&s| s).count();
        let atlas = report
            .atlases
            .iter()
            .find(|d| d.material == bake.atlas.name && d.role == Some(Role::Coverage))
            .unwrap();
        let Outcome::Compared(c) = &atlas.outcome else {
            panic!()
        };
        let kept = |mask| c.by_mask.iter().find(|(k, _)| *k == mask).unwrap().1.kept;
        let (charts, covered) = (kept(MaskKind::Charts), kept(MaskKind::Coverage));
        println!(
            "{}: bake wrote {written} texels, charts keep {charts}, coverage {covered}",
            bake.atlas.name
        );
        // Measured: equal for all three materials.
        assert_eq!(charts, written, "{}", bake.atlas.name);
        assert!(covered <= charts, "{}", bake.atlas.name);
    }
}

#[test]
fn structure_notices_a_lost_animation() {
    let golden = golden();
    let mut doc = Document::load(&golden.output).unwrap();
    let before = doc.json["animations"].as_array().map_or(0, |a| a.len());
    assert!(before > 0, "the character is animated");
    doc.json.as_object_mut().unwrap().remove("animations");
    let path = golden.output.with_file_name("no_animation.glb");
    std::fs::write(
        &path,
        paintbake::export::package::glb_bytes(&doc.json, &doc.buffers[0]).unwrap(),
    )
    .unwrap();
    let report = diff(&golden.output, &path, Criteria::default(), None);
    assert!(report.atlases.iter().all(AtlasDiff::passed));
    assert!(!report.passed());
    let changed: Vec<&str> = report
        .structure_changes()
        .iter()
        .map(|c| c.what.as_str())
        .collect();
    assert_eq!(
        changed,
        ["animations", "animation channels", "animation samplers"]
    );
    let json = checked_json(&report);
    assert_eq!(json["structure"][6]["what"], "animations");
    assert_eq!(json["structure"][6]["changed"], true);
}

#[test]
fn the_schema_rejects_what_the_report_must_not_be() {
    // The schema must be able to fail: a report without its verdict, with an unknown
    // mask or with a negative count does not validate.
    let report = diff(&golden().output, &again().output, Criteria::default(), None);
    let good = checked_json(&report);
    let mut no_verdict = good.clone();
    no_verdict.as_object_mut().unwrap().remove("passed");
    let mut bad_mask = good.clone();
    bad_mask["atlases"][0]["mask"] = "gutter".into();
    let mut negative = good.clone();
    negative["atlases"][0]["metrics"]["none"]["kept"] = (-1).into();
    for (what, json) in [
        ("no verdict", no_verdict),
        ("bad mask", bad_mask),
        ("negative", negative),
    ] {
        assert!(!schema().is_valid(&json), "{what} validated");
    }
}

#[test]
fn the_junit_report_has_one_case_per_atlas_with_figures_on_failures() {
    use quick_xml::events::Event;
    let report = diff(
        &golden().output,
        &shifted().output,
        Criteria::default(),
        None,
    );
    let xml = paintbake::diff::junit::to_junit(&report);
    let mut reader = quick_xml::Reader::from_str(&xml);
    let (mut suites, mut cases, mut failures) = (0, Vec::new(), Vec::new());
    let mut in_failure = false;
    let mut failure_text = String::new();
    let mut suite_counts = (String::new(), String::new());
    loop {
        match reader
            .read_event()
            .expect("the JUnit report is well-formed XML")
        {
            Event::Start(e) | Event::Empty(e) => {
                let attr = |name: &str| {
                    e.attributes()
                        .map(|a| a.unwrap())
                        .find(|a| a.key.as_ref() == name)
                        .map(|a| {
                            a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                                .unwrap()
                                .into_owned()
                        })
                };
                match e.name().as_ref() {
                    "testsuite" => {
                        suites += 1;
                        suite_counts = (attr("tests").unwrap(), attr("failures").unwrap());
                    }
                    "testcase" => cases.push((attr("classname").unwrap(), attr("name").unwrap())),
                    "failure" => {
                        failures.push(attr("message").unwrap());
                        in_failure = true;
                    }
                    _ => {}
                }
            }
            // The failure's text, in pieces between entity references.
            Event::Text(t) if in_failure => failure_text.push_str(&t.xml10_content()),
            Event::GeneralRef(_) if in_failure => failure_text.push('?'),
            Event::End(e) if e.name().as_ref() == "failure" => {
                assert!(
                    failure_text.contains("rmse") && failure_text.contains("kept"),
                    "{failure_text}"
                );
                in_failure = false;
            }
            Event::Eof => break,
            _ => {}
        }
    }
    assert_eq!(suites, 1);
    // One case per atlas, and one for the structure.
    assert_eq!(cases.len(), report.atlases.len() + 1);
    assert_eq!(suite_counts, (cases.len().to_string(), "1".to_string()));
    let class = format!("paintbake.{}", shifted_material());
    assert!(
        cases.contains(&(class, format!("shade {SHIFTED_SHADE}"))),
        "{cases:?}"
    );
    assert_eq!(failures.len(), 1);
    assert!(
        failures[0].contains("differ by more than the tolerance"),
        "{}",
        failures[0]
    );
}

/// The pair of 64² sRGB images whose ꟻLIP the reference implementation computed: a
/// gradient and XOR pattern, and the same with red raised by 40 in the middle and noise of
/// ±4 codes from a linear congruential generator everywhere.
fn reference_pair() -> (Vec<u8>, Vec<u8>) {
    let (mut reference, mut test) = (Vec::new(), Vec::new());
    let mut seed: u64 = 12345;
    for y in 0..64u32 {
        for x in 0..64u32 {
            let r = [(x * 4) & 255, (y * 4) & 255, ((x ^ y) * 8) & 255];
            let mut t = r;
            if (16..48).contains(&x) && (16..48).contains(&y) {
                t[0] = (t[0] + 40).min(255);
            }
            seed = (seed * 1_103_515_245 + 12345) % (1 << 31);
            let noise = ((seed >> 16) % 9) as i64 - 4;
            reference.extend(r.map(|v| v as u8));
            test.extend(t.map(|v| (v as i64 + noise).clamp(0, 255) as u8));
        }
    }
    (reference, test)
}

#[test]
fn flip_matches_the_reference_implementation() {
    // Figures from NVIDIA's own package, flip-evaluator 1.7 (PyPI), on the pair above:
    //   flip_evaluator.evaluate(reference / 255, test / 255, "LDR", applyMagma=False)
    // at its default viewing conditions (67.02 pixels per degree), with the 99th
    // percentile taken by nearest rank from the returned map. The nv-flip binding's own
    // end-to-end test holds its results to the reference tool's within 1e-4, and so does
    // this one.
    const MEAN: f64 = 0.121857;
    const P99: f64 = 0.445794;
    const MAX: f64 = 0.466696;
    let (reference, test) = reference_pair();
    let map = paintbake::diff::flip::error_map(&reference, &test, 64, 64);
    let stats = paintbake::diff::flip::stats(&map, None);
    println!("ꟻLIP of the reference pair: {stats:?}");
    assert!(
        (stats.mean - MEAN).abs() <= 1e-4,
        "mean {} vs {MEAN}",
        stats.mean
    );
    assert!(
        (stats.p99 - P99).abs() <= 1e-4,
        "p99 {} vs {P99}",
        stats.p99
    );
    assert!(
        (stats.max - MAX).abs() <= 1e-4,
        "max {} vs {MAX}",
        stats.max
    );
    // And identical images have no error at all.
    let same = paintbake::diff::flip::error_map(&reference, &reference, 64, 64);
    assert!(same.iter().all(|&v| v == 0.0));
}
