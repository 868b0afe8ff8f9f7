//! The painting workflow end to end (issue 5): `init` on the two-handled vase, templates,
//! an "artist" who paints the procedural colour into exactly the pixels the templates mark
//! paintable, coverage, layer peeling, and templates that leave edited images alone.
//!
//! Truths are computed here independently of the code under test where that is possible:
//! which surface can be seen at all (our own escape rays), which texels a painting covers
//! (our own frustum, facing, ray and mask tests), which triangles are the handles (the
//! connectivity of the vase as built).
//!
//! Sizes are those of a 2-core CI: a 48-segment vase, a 512² atlas and 384² paintings.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use glam::{Vec2, Vec3};
use paintbake::accuracy::measure;
use paintbake::atlas::TexelGeometry;
use paintbake::demo::{SHADES, surface_colour, vase_mesh};
use paintbake::imaging::linear_to_srgb8;
use paintbake::mesh::WorldGeometry;
use paintbake::pipeline::{Quiet, views_of};
use paintbake::render::render_view;
use paintbake::scene::Scene;
use paintbake::visibility::{BvhPreset, SceneBvh, View};
use paintbake::workflow::{
    self, CoverageOptions, InitOptions, TemplateJob, paintable_file, template_file,
};

use paintbake_tests::paths::{copy_dir, scratch_dir};
use paintbake_tests::scenes::bake_default;

const SEGMENTS: u32 = 48;
const PAINTING_SIZE: u32 = 384;
const RESOLUTION: u32 = 512;

/// The vase project as `init` writes it, once; tests copy it before changing anything.
fn project() -> &'static PathBuf {
    static PROJECT: OnceLock<PathBuf> = OnceLock::new();
    PROJECT.get_or_init(|| {
        let root = scratch_dir("workflow/project");
        let mesh = root.join("input/vase.glb");
        std::fs::create_dir_all(mesh.parent().unwrap()).unwrap();
        std::fs::write(
            &mesh,
            paintbake::export::mesh_glb(&vase_mesh(SEGMENTS)).unwrap(),
        )
        .unwrap();
        let dir = root.join("vase");
        let options = InitOptions {
            shades: SHADES.to_vec(),
            painting_size: PAINTING_SIZE,
            resolution: RESOLUTION,
            ..Default::default()
        };
        let start = Instant::now();
        let outcome = workflow::init(&mesh, &dir, &options, &Quiet).expect("init succeeds");
        println!(
            "init: {:.2} s, {} views {:?}, unreachable {:.3}%",
            start.elapsed().as_secs_f64(),
            outcome.views.len(),
            outcome
                .views
                .iter()
                .map(|v| format!("{} L{} +{:.2}%", v.name, v.layer, 100.0 * v.gain))
                .collect::<Vec<_>>(),
            100.0 * outcome.unreachable
        );
        dir
    })
}

/// A fresh copy of the project for one test.
fn copy_project(name: &str) -> PathBuf {
    let dir = scratch_dir(&format!("workflow/{name}"));
    copy_dir(project(), &dir);
    dir
}

/// The scene's geometry as every later command sees it (the mesh init wrote).
struct Geometry {
    geometry: WorldGeometry,
    bvh: SceneBvh,
}

fn geometry_of(scene: &Scene) -> Geometry {
    let document = paintbake::document::Document::load(&scene.mesh_path).unwrap();
    let cache = paintbake::atlas::AtlasCache::beside(&scene.file);
    let (mesh, report) =
        paintbake::workflow::sheet_mesh(&document, &scene.spec.atlas, &cache, None).unwrap();
    assert!(
        report
            .materials
            .iter()
            .all(|m| m.source != paintbake::atlas::AtlasSource::Xatlas || m.cached),
        "init cached the generated atlas, so later commands do not unwrap again"
    );
    let geometry = mesh.world();
    let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
    Geometry { geometry, bvh }
}

/// How much of a painting the artist paints.
#[derive(Clone, Copy, PartialEq)]
enum Paint {
    /// Every pixel the template marks paintable; the rest keeps the template.
    All,
    /// Paintable pixels in the left half; the right half erased to transparency.
    LeftHalf,
}

/// The test's artist: paints the procedural colour at each shade value into exactly the
/// pixels that `templates/<name>_paintable.png` marks, over the template.
fn paint(dir: &Path, scene: &Scene, g: &Geometry, view: &View, index: usize, how: Paint) {
    let spec = &scene.spec.paintings[index];
    let paintable = image::open(dir.join(paintable_file(&spec.name)))
        .unwrap()
        .to_luma8();
    assert_eq!(paintable.dimensions(), (view.width, view.height));
    for shade in &spec.shades {
        let path = scene.resolve(&shade.image);
        let mut image = image::open(&path).unwrap().to_rgba8();
        let truth = render_view(
            &g.bvh,
            &g.geometry,
            view,
            &|p, _| surface_colour(p, shade.value),
            Vec3::ZERO,
        );
        for (i, (pixel, mark)) in image.pixels_mut().zip(paintable.pixels()).enumerate() {
            let x = i as u32 % view.width;
            let right = how == Paint::LeftHalf && x >= view.width / 2;
            if right {
                pixel.0[3] = 0;
            } else if mark.0[0] > 127 {
                let c = truth.pixels[i];
                *pixel = image::Rgba([
                    linear_to_srgb8(c.x),
                    linear_to_srgb8(c.y),
                    linear_to_srgb8(c.z),
                    255,
                ]);
            }
        }
        image.save(&path).unwrap();
    }
}

/// Our own test of which texels some ray from outside reaches: rays along the face normal
/// and 300 pseudo-random directions over its hemisphere, from just above the surface.
fn exterior_truth(g: &Geometry, texels: &TexelGeometry) -> Vec<bool> {
    let directions = random_directions();
    texels
        .texels
        .iter()
        .map(|t| {
            escapes(
                g,
                t.position,
                g.geometry.face_normals[t.triangle as usize],
                &directions,
            )
        })
        .collect()
}

/// Whether a ray from just above `p` (normal `n`) escapes along `n` or one of
/// `directions` (flipped into n's hemisphere).
fn escapes(g: &Geometry, p: Vec3, n: Vec3, directions: &[Vec3]) -> bool {
    let origin = p + n * 2e-4;
    std::iter::once(n)
        .chain(
            directions
                .iter()
                .map(|d| if d.dot(n) < 0.0 { -*d } else { *d }),
        )
        .any(|d| !g.bvh.occluded(origin, d, f32::INFINITY, None))
}

/// 300 pseudo-random unit vectors (xorshift), the same every run.
fn random_directions() -> Vec<Vec3> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f32 / (1u64 << 53) as f32
    };
    (0..300)
        .map(|_| {
            let z = 2.0 * next() - 1.0;
            let a = std::f32::consts::TAU * next();
            let r = (1.0 - z * z).sqrt();
            Vec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

/// World area per texel of each triangle, computed here from the geometry.
fn texel_area(g: &Geometry, t: u32, resolution: u32) -> f64 {
    let tri = g.geometry.triangles[t as usize];
    let [a, b, c] = tri.map(|i| g.geometry.positions[i as usize]);
    let [ua, ub, uc]: [Vec2; 3] = tri.map(|i| g.geometry.uvs[i as usize]);
    let uv = 0.5 * ((ub - ua).perp_dot(uc - ua)).abs() as f64 * (resolution as f64).powi(2);
    0.5 * (b - a).cross(c - a).length() as f64 / uv
}

/// The handle triangles of the vase: its connected pieces (through shared vertices, as
/// `vase_mesh` builds them) that reach far from the axis. Unwrapping keeps the triangle
/// order, so the indices hold for the scene's mesh too.
fn handle_triangles() -> Vec<bool> {
    let mesh = vase_mesh(SEGMENTS);
    let part = &mesh.parts[0];
    let mut parent: Vec<usize> = (0..part.positions.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for tri in part.indices.chunks(3) {
        for k in 1..3 {
            let (a, b) = (
                find(&mut parent, tri[0] as usize),
                find(&mut parent, tri[k] as usize),
            );
            parent[a] = b;
        }
    }
    let mut far = vec![false; part.positions.len()];
    for (v, p) in part.positions.iter().enumerate() {
        if p.x.abs() > 0.4 {
            let root = find(&mut parent, v);
            far[root] = true;
        }
    }
    part.indices
        .chunks(3)
        .map(|tri| far[find(&mut parent, tri[0] as usize)])
        .collect()
}

#[test]
fn an_artist_paints_the_templates_and_the_bake_covers_the_vase() {
    let dir = copy_project("artist");
    let scene_path = dir.join("scene.toml");
    let scene = Scene::load(&scene_path).expect("init writes a complete scene");
    let g = geometry_of(&scene);
    let views = views_of(&scene).unwrap();
    assert!(
        scene.spec.paintings.iter().any(|p| p.layer == 1),
        "init adds layer-1 views behind the handles"
    );
    let start = Instant::now();
    for (i, view) in views.iter().enumerate() {
        paint(&dir, &scene, &g, view, i, Paint::All);
    }
    println!("painting: {:.2} s", start.elapsed().as_secs_f64());

    let start = Instant::now();
    let out = dir.join("baked.glb");
    let outcome = bake_default(&scene_path, &out).unwrap();
    println!("bake: {:.2} s", start.elapsed().as_secs_f64());
    assert!(
        outcome.report.atlas.materials[0].cached,
        "the atlas init generated is reused from the cache: {}",
        outcome.report.atlas.materials[0].reason
    );

    // Coverage of the surface that can be seen at all, by area, from our own rays.
    let texels = &outcome.texels();
    let exterior = exterior_truth(&g, texels);
    let handles = handle_triangles();
    let res = outcome.baked().resolution;
    let (mut seen, mut covered) = (0.0, 0.0);
    let (mut behind, mut behind_covered) = (0.0, 0.0);
    let mut all = 0.0;
    for (t, &e) in texels.texels.iter().zip(&exterior) {
        if !t.interior {
            continue;
        }
        let area = texel_area(&g, t.triangle, res);
        all += area;
        if !e {
            continue;
        }
        let is_covered = outcome.baked().covered[t.atlas_index(res)];
        seen += area;
        covered += area * is_covered as u8 as f64;
        // Body surface that a handle hides from the side it is on: a ray from the point
        // outwards along ±X meets the handle.
        if !handles[t.triangle as usize] && t.position.y > 0.3 && t.position.y < 0.85 {
            let d = Vec3::X * t.position.x.signum();
            let n = g.geometry.face_normals[t.triangle as usize];
            if let Some((hit, _)) = g
                .bvh
                .closest_hit(t.position + n * 2e-4, d, f32::INFINITY, None)
                && handles[hit as usize]
            {
                behind += area;
                behind_covered += area * is_covered as u8 as f64;
            }
        }
    }
    let coverage = covered / seen;
    let behind_coverage = behind_covered / behind;
    println!(
        "coverage: {:.3}% of the visible surface ({:.3}% of all surface is visible); behind the handles {:.3}% of {:.4} m²",
        100.0 * coverage,
        100.0 * seen / all,
        100.0 * behind_coverage,
        behind
    );
    assert!(coverage >= 0.995, "coverage {coverage:.5} is below 99.5%");
    assert!(behind > 0.005, "the test found body behind the handles");
    assert!(
        behind_coverage >= 0.995,
        "behind the handles only {behind_coverage:.5} is covered"
    );

    let accuracy = measure(outcome.baked(), texels, &surface_colour, None);
    for level in &accuracy.levels {
        println!(
            "shade {:.1}: PSNR {:.2} dB, p99 {:.4} over {} texels",
            level.shade, level.psnr, level.p99, level.texels
        );
    }
    // Measured at these sizes: 66.4, 57.3 and 50.9 dB (the foundation's demo at 1024² and
    // 768² paintings: 68.5, 62.6, 57.9 dB; its test asserts 40 dB and 45 dB lit). The bounds
    // keep 3 dB of margin, far above the foundation's.
    for (level, bound) in accuracy.levels.iter().zip([63.0, 54.0, 48.0]) {
        assert!(
            level.psnr >= bound,
            "shade {}: PSNR {:.2} dB is below {bound} dB",
            level.shade,
            level.psnr
        );
    }
}

#[test]
fn a_layer_one_template_shows_the_body_behind_a_handle_and_nothing_of_it() {
    let dir = project();
    let scene = Scene::load(&dir.join("scene.toml")).unwrap();
    let g = geometry_of(&scene);
    let views = views_of(&scene).unwrap();
    let handles = handle_triangles();
    // Per layer-1 view: (index, handle pixels with body behind, of them shown, handle
    // pixels against the background, of them showing the background).
    let mut measured = Vec::new();
    for (i, spec) in scene.spec.paintings.iter().enumerate() {
        if spec.layer != 1 {
            continue;
        }
        let view = &views[i];
        let paintable = image::open(dir.join(paintable_file(&spec.name)))
            .unwrap()
            .to_luma8();
        let lit = spec.shades.last().unwrap();
        let template = image::open(dir.join(template_file(&spec.name, lit.value)))
            .unwrap()
            .to_rgb8();
        let background = template.get_pixel(0, 0).0;
        let mut counts = (i, 0, 0, 0, 0);
        for y in 0..view.height {
            for x in 0..view.width {
                let uv = Vec2::new(
                    (x as f32 + 0.5) / view.width as f32,
                    (y as f32 + 0.5) / view.height as f32,
                );
                let (origin, direction) = view.camera.ray(uv);
                let Some((first, _)) = g.bvh.closest_front_hit(origin, direction, f32::INFINITY)
                else {
                    continue;
                };
                if !handles[first as usize] {
                    continue;
                }
                // The pixel shows a handle at layer 0. Without the handles, what is there?
                let behind = g
                    .bvh
                    .closest_hit(origin, direction, f32::INFINITY, Some(&handles));
                let shown = paintable.get_pixel(x, y).0[0] > 127;
                match behind {
                    Some((tri, _))
                        if g.geometry.face_normals[tri as usize].dot(direction) < 0.0 =>
                    {
                        counts.1 += 1;
                        counts.2 += shown as usize;
                    }
                    None => {
                        counts.3 += 1;
                        let hidden = !shown && template.get_pixel(x, y).0 == background;
                        counts.4 += hidden as usize;
                    }
                    _ => {}
                }
            }
        }
        println!(
            "{}: {} of {} handle pixels with body behind show the body; {} of {} against the background show nothing",
            spec.name, counts.2, counts.1, counts.4, counts.3
        );
        measured.push(counts);
    }
    // The layer-1 view that looks through a handle at the body is the one with the most
    // body behind handle pixels. (Other layer-1 views, from high above say, legitimately
    // show the parts of a handle that the handle itself hid at layer 0.)
    let &(i, over_body, shown, over_nothing, hidden) = measured
        .iter()
        .max_by_key(|m| m.1)
        .expect("init adds layer-1 views");
    let name = &scene.spec.paintings[i].name;
    assert!(over_body > 500, "{name} looks through a handle");
    assert!(
        shown as f64 >= 0.95 * over_body as f64,
        "{name}: only {shown} of {over_body} pixels show the body behind the handle"
    );
    assert_eq!(
        hidden, over_nothing,
        "{name}: the template shows some of the handle against the background"
    );
    // Every pixel the template marks paintable shows surface, and almost none of it is
    // the visible handle. Two kinds of handle faces may show, both by the layer rule
    // (docs/layers.md, the paper's "even partially occluded faces are not used"): the ends
    // that sink into the body, which peeling the body exposes but nothing outside can see
    // (our escape rays do not leave them), and the one ring of faces where the tube enters
    // the body, partly inside it and therefore never wholly exposed at layer 0.
    let hits = paintbake::render::view_hits(&g.bvh, &g.geometry, &views[i]);
    let paintable = image::open(dir.join(paintable_file(name)))
        .unwrap()
        .to_luma8();
    let directions = random_directions();
    let body_vertices: Vec<Vec3> = g
        .geometry
        .triangles
        .iter()
        .zip(&handles)
        .filter(|(_, h)| !**h)
        .flat_map(|(t, _)| t.map(|i| g.geometry.positions[i as usize]))
        .collect();
    let (mut inside, mut ring) = (0, 0);
    for (hit, mark) in hits.iter().zip(paintable.pixels()) {
        match *hit {
            paintbake::render::PixelHit::Surface {
                triangle, position, ..
            } => {
                assert!(
                    mark.0[0] > 127,
                    "{name}: a surface pixel is not marked paintable"
                );
                if handles[triangle as usize] {
                    let n = g.geometry.face_normals[triangle as usize];
                    if escapes(&g, position, n, &directions) {
                        // The entry ring lies within a tube radius (3.5 cm) of the body.
                        let body = body_vertices
                            .iter()
                            .map(|v| v.distance(position))
                            .fold(f32::INFINITY, f32::min);
                        assert!(
                            body < 0.05,
                            "{name} shows the handle {body} m from the body at {position}"
                        );
                        ring += 1;
                    } else {
                        inside += 1;
                    }
                }
            }
            paintbake::render::PixelHit::Background => assert_eq!(mark.0[0], 0),
        }
    }
    println!(
        "{name}: {inside} pixels show the handle's ends inside the body, {ring} its entry ring"
    );
    assert!(
        (ring as f64) < 0.02 * over_body as f64,
        "{name}: {ring} pixels of the visible handle show"
    );
}

/// A grey image's bilinear value in [0, 1] at normalised coordinates `uv`.
fn bilinear(image: &image::GrayImage, uv: Vec2) -> f32 {
    let (w, h) = image.dimensions();
    let x = uv.x * w as f32 - 0.5;
    let y = uv.y * h as f32 - 0.5;
    let (fx, fy) = (x - x.floor(), y - y.floor());
    let at = |dx: f32, dy: f32| {
        let px = ((x.floor() + dx) as i64).clamp(0, w as i64 - 1) as u32;
        let py = ((y.floor() + dy) as i64).clamp(0, h as i64 - 1) as u32;
        image.get_pixel(px, py).0[0] as f32 / 255.0
    };
    at(0.0, 0.0) * (1.0 - fx) * (1.0 - fy)
        + at(1.0, 0.0) * fx * (1.0 - fy)
        + at(0.0, 1.0) * (1.0 - fx) * fy
        + at(1.0, 1.0) * fx * fy
}

/// Where `view` (layer 0) sees texel `t`, by our own tests: facing, inside the image by
/// half a pixel, and nothing in between.
fn sees(g: &Geometry, view: &View, t: &paintbake::atlas::Texel) -> Option<Vec2> {
    let eye = view.camera.eye;
    let to_eye = eye - t.position;
    let n = g.geometry.face_normals[t.triangle as usize];
    if n.dot(to_eye) <= 0.0 {
        return None;
    }
    let uv = view.camera.project(t.position)?.uv;
    let margin = Vec2::new(0.5 / view.width as f32, 0.5 / view.height as f32);
    if uv.cmplt(margin).any() || uv.cmpgt(Vec2::ONE - margin).any() {
        return None;
    }
    let distance = to_eye.length();
    if g.bvh
        .occluded(eye, -to_eye / distance, distance * (1.0 - 1e-4), None)
    {
        return None;
    }
    Some(uv)
}

#[test]
fn coverage_reports_what_is_unpainted_and_its_suggestions_raise_coverage() {
    let dir = copy_project("coverage");
    let scene_path = dir.join("scene.toml");
    let scene = Scene::load(&scene_path).unwrap();
    let g = geometry_of(&scene);
    let views = views_of(&scene).unwrap();
    // Three base views painted fully, a fourth in its left half; the rest untouched.
    let base: Vec<usize> = (0..views.len())
        .filter(|&i| scene.spec.paintings[i].layer == 0)
        .collect();
    let painted = [
        (base[0], Paint::All),
        (base[2], Paint::All),
        (base[4], Paint::All),
        (base[1], Paint::LeftHalf),
    ];
    for &(i, how) in &painted {
        paint(&dir, &scene, &g, &views[i], i, how);
    }
    let start = Instant::now();
    let options = CoverageOptions {
        json: Some(dir.join("coverage.json")),
        add_suggestions: true,
        ..Default::default()
    };
    let report = workflow::coverage(&scene_path, &options, &Quiet).unwrap();
    println!("coverage: {:.2} s", start.elapsed().as_secs_f64());

    // The truth: per texel, by area, whether a painted view sees it (in its painted half)
    // with a positive weight of the painting's mask image (init writes the automatic mask
    // as an image, and the scene uses it).
    let texels = TexelGeometry::rasterize(&g.geometry, RESOLUTION);
    let masks: Vec<image::GrayImage> = painted
        .iter()
        .map(|&(i, _)| {
            let mask = scene.spec.paintings[i].mask.as_ref().unwrap();
            image::open(scene.resolve(mask)).unwrap().to_luma8()
        })
        .collect();
    let (mut total, mut covered) = (0.0, 0.0);
    for t in texels.texels.iter().filter(|t| t.interior) {
        let area = texel_area(&g, t.triangle, RESOLUTION);
        total += area;
        let is_covered = painted.iter().zip(&masks).any(|(&(i, how), mask)| {
            sees(&g, &views[i], t)
                .is_some_and(|uv| (how == Paint::All || uv.x < 0.5) && bilinear(mask, uv) > 1e-4)
        });
        covered += area * is_covered as u8 as f64;
    }
    let truth = 1.0 - covered / total;
    println!(
        "unpainted: reported {:.4}%, truth {:.4}% (difference {:.4} points); area {:.4} vs {:.4} m²",
        100.0 * report.unpainted,
        100.0 * truth,
        100.0 * (report.unpainted - truth),
        report.surface_area,
        total
    );
    assert!(
        (report.unpainted - truth).abs() < 0.005,
        "reported unpainted {:.5}, truth {truth:.5}",
        report.unpainted
    );
    assert!((report.surface_area - total).abs() < 1e-3 * total);

    // Per layer and per painting: layer 1 is unpainted, the untouched views are listed.
    let layer1 = report.layers.iter().find(|l| l.layer == 1).unwrap();
    assert_eq!(layer1.covered.of_surface, 0.0);
    let unpainted: Vec<&str> = report
        .paintings
        .iter()
        .filter(|p| p.state == "unpainted")
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(unpainted.len(), views.len() - painted.len());
    // The files: the JSON report, the count atlas and one uncovered image per view.
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("coverage.json")).unwrap()).unwrap();
    assert!((json["unpainted"].as_f64().unwrap() - report.unpainted).abs() < 1e-12);
    let count = image::open(dir.join("coverage/count.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(count.dimensions(), (RESOLUTION, RESOLUTION));
    for spec in &scene.spec.paintings {
        let name = format!("coverage/{}_uncovered.png", workflow::file_stem(&spec.name));
        assert!(dir.join(&name).is_file(), "{name} is written");
    }
    // The count image holds per-texel counts: where two painted views overlap, grey 102.
    assert!(count.pixels().any(|p| p.0 == [102, 102, 102]));

    // The suggestions were added to the scene; their templates are written, painted, and
    // coverage rises.
    assert!(!report.suggestions.is_empty(), "views are suggested");
    let predicted: f32 = report.suggestions.iter().map(|s| s.gain).sum();
    workflow::write_templates(&scene_path, &TemplateJob::default(), &Quiet).unwrap();
    let scene = Scene::load(&scene_path).expect("the extended scene is complete");
    let views = views_of(&scene).unwrap();
    for s in &report.suggestions {
        let i = scene
            .spec
            .paintings
            .iter()
            .position(|p| p.name == s.name)
            .expect("the suggestion is in the scene");
        assert_eq!(
            (views[i].width, views[i].height),
            (PAINTING_SIZE, PAINTING_SIZE)
        );
        paint(&dir, &scene, &g, &views[i], i, Paint::All);
    }
    let options = CoverageOptions {
        images: false,
        suggest: 0,
        ..Default::default()
    };
    let after = workflow::coverage(&scene_path, &options, &Quiet).unwrap();
    println!(
        "suggestions {:?}: predicted +{:.2}% of the visible surface, coverage {:.2}% -> {:.2}%",
        report
            .suggestions
            .iter()
            .map(|s| format!("{} L{}", s.name, s.layer))
            .collect::<Vec<_>>(),
        100.0 * predicted,
        100.0 * report.covered.of_exterior,
        100.0 * after.covered.of_exterior
    );
    assert!(
        after.covered.of_exterior > report.covered.of_exterior + 0.5 * predicted as f64,
        "painting the suggestions raised coverage from {:.4} to {:.4} only",
        report.covered.of_exterior,
        after.covered.of_exterior
    );
}

fn file_bytes(path: &Path) -> Option<Vec<u8>> {
    std::fs::read(path).ok()
}

#[test]
fn templates_rerun_without_force_leave_edited_images_untouched() {
    let dir = copy_project("rerun");
    let scene_path = dir.join("scene.toml");
    let scene = Scene::load(&scene_path).unwrap();
    let g = geometry_of(&scene);
    let views = views_of(&scene).unwrap();
    let (a, b) = (0, 1);
    // Painting a is painted (its shade images) and its mask edited; one image of b is
    // deleted; everything else stays as init wrote it.
    paint(&dir, &scene, &g, &views[a], a, Paint::All);
    let mask_a = scene.resolve(scene.spec.paintings[a].mask.as_ref().unwrap());
    let mut mask = image::open(&mask_a).unwrap().to_luma8();
    for p in mask.pixels_mut().take(5000) {
        p.0[0] = 200;
    }
    mask.save(&mask_a).unwrap();
    let mut edited: Vec<PathBuf> = scene.spec.paintings[a]
        .shades
        .iter()
        .map(|s| scene.resolve(&s.image))
        .collect();
    edited.push(mask_a);
    let edited_bytes: Vec<Vec<u8>> = edited.iter().map(|p| file_bytes(p).unwrap()).collect();
    let deleted = scene.resolve(&scene.spec.paintings[b].shades[0].image);
    std::fs::remove_file(&deleted).unwrap();
    let untouched: Vec<(PathBuf, Vec<u8>)> = scene
        .spec
        .paintings
        .iter()
        .skip(2)
        .flat_map(|p| p.shades.iter().map(|s| scene.resolve(&s.image)))
        .map(|p| {
            let bytes = file_bytes(&p).unwrap();
            (p, bytes)
        })
        .collect();

    let outcome = workflow::write_templates(&scene_path, &TemplateJob::default(), &Quiet)
        .expect("templates run");
    for (path, bytes) in edited.iter().zip(&edited_bytes) {
        assert_eq!(
            file_bytes(path).as_ref(),
            Some(bytes),
            "{} was overwritten",
            path.display()
        );
    }
    assert_eq!(outcome.paintings[a].kept.len(), edited.len());
    assert!(deleted.is_file(), "a deleted image is written again");
    // Untouched images are refreshed: the views that overlap painting a now show its
    // colours where it covers their surface.
    let refreshed = untouched
        .iter()
        .filter(|(p, bytes)| file_bytes(p).as_ref() != Some(bytes))
        .count();
    assert!(refreshed > 0, "untouched templates are refreshed");
    assert!(
        outcome
            .paintings
            .iter()
            .skip(1)
            .any(|p| p.covered_pixels > 0)
    );
    // The templates/ copy of a's image is refreshed too, showing the others, not a's paint.
    let copy = dir.join(template_file(
        &scene.spec.paintings[a].name,
        scene.spec.paintings[a].shades[0].value,
    ));
    assert_ne!(file_bytes(&copy), file_bytes(&edited[0]));

    // A second run changes nothing; --force overwrites the edited images.
    let snapshot: Vec<Option<Vec<u8>>> = untouched.iter().map(|(p, _)| file_bytes(p)).collect();
    workflow::write_templates(&scene_path, &TemplateJob::default(), &Quiet).unwrap();
    let again: Vec<Option<Vec<u8>>> = untouched.iter().map(|(p, _)| file_bytes(p)).collect();
    assert_eq!(snapshot, again, "re-running templates is idempotent");
    let forced = TemplateJob {
        painting: Some(scene.spec.paintings[a].name.clone()),
        force: true,
        ..Default::default()
    };
    let outcome = workflow::write_templates(&scene_path, &forced, &Quiet).unwrap();
    assert_eq!(outcome.paintings.len(), 1);
    assert!(outcome.paintings[0].kept.is_empty());
    for (path, bytes) in edited.iter().zip(&edited_bytes) {
        assert_ne!(file_bytes(path).as_ref(), Some(bytes), "--force overwrites");
    }

    // An unknown painting is an error naming the scene and the painting.
    let unknown = TemplateJob {
        painting: Some("nope".into()),
        ..Default::default()
    };
    let message = workflow::write_templates(&scene_path, &unknown, &Quiet)
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("scene.toml") && message.contains("'nope'"),
        "{message}"
    );
}

/// init (small sizes), paint every painting, bake: for the meshes that break the rules.
fn init_paint_bake(
    name: &str,
    mesh: &paintbake::mesh::Mesh,
    resolution: u32,
) -> (
    workflow::InitOutcome,
    Geometry,
    paintbake::pipeline::Outcome,
) {
    let root = scratch_dir(&format!("workflow/{name}"));
    let mesh_path = root.join("input.glb");
    std::fs::write(&mesh_path, paintbake::export::mesh_glb(mesh).unwrap()).unwrap();
    let dir = root.join("project");
    let options = InitOptions {
        painting_size: 256,
        resolution,
        views: paintbake::workflow::views::ViewOptions {
            candidates: 64,
            ..Default::default()
        },
        ..Default::default()
    };
    let start = Instant::now();
    let init = workflow::init(&mesh_path, &dir, &options, &Quiet).expect("init succeeds");
    let scene = Scene::load(&init.scene).unwrap();
    let g = geometry_of(&scene);
    let views = views_of(&scene).unwrap();
    for (i, view) in views.iter().enumerate() {
        paint(&dir, &scene, &g, view, i, Paint::All);
    }
    let outcome = bake_default(&init.scene, &dir.join("out.glb")).expect("the painted scene bakes");
    println!(
        "{name}: {:?}, {} views, occlusion {}, bake coverage {:.3}%, init+paint+bake {:.2} s",
        init.topology,
        init.views.len(),
        init.occlusion,
        100.0 * outcome.report.bake.coverage,
        start.elapsed().as_secs_f64()
    );
    (init, g, outcome)
}

/// Area-weighted coverage of the surface our own rays can reach.
fn visible_coverage(g: &Geometry, outcome: &paintbake::pipeline::Outcome) -> f64 {
    let res = outcome.baked().resolution;
    let exterior = exterior_truth(g, outcome.texels());
    let (mut seen, mut covered) = (0.0, 0.0);
    for (t, e) in outcome.texels().texels.iter().zip(exterior) {
        if t.interior && e {
            let a = texel_area(g, t.triangle, res);
            seen += a;
            if outcome.baked().covered[t.atlas_index(res)] {
                covered += a;
            }
        }
    }
    covered / seen
}

/// A box from `min` to `max`, each face split into n × n quads, counter-clockwise from
/// outside.
fn boxed(min: Vec3, max: Vec3, n: u32, positions: &mut Vec<Vec3>, indices: &mut Vec<u32>) {
    for axis in 0..3 {
        for side in [0.0f32, 1.0] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = positions.len() as u32;
            for j in 0..=n {
                for i in 0..=n {
                    let mut p = Vec3::ZERO;
                    p[axis] = min[axis] + side * (max[axis] - min[axis]);
                    p[u] = min[u] + (max[u] - min[u]) * i as f32 / n as f32;
                    p[v] = min[v] + (max[v] - min[v]) * j as f32 / n as f32;
                    positions.push(p);
                }
            }
            for j in 0..n {
                for i in 0..n {
                    let k = |i: u32, j: u32| base + j * (n + 1) + i;
                    let (a, b, c, d) = (k(i, j), k(i + 1, j), k(i + 1, j + 1), k(i, j + 1));
                    // u × v is +axis, so (a, b, c) faces +axis; flip it for the min side.
                    if side == 1.0 {
                        indices.extend([a, b, c, a, c, d]);
                    } else {
                        indices.extend([a, c, b, a, d, c]);
                    }
                }
            }
        }
    }
}

#[test]
fn intersecting_boxes_are_painted_where_each_is_in_front() {
    // Two boxes through each other (a plus sign): every face crosses the other box, the
    // case where the paper's per-face test throws both polygons out.
    let (mut positions, mut indices) = (Vec::new(), Vec::new());
    boxed(
        Vec3::new(-0.5, -0.12, -0.12),
        Vec3::new(0.5, 0.12, 0.12),
        6,
        &mut positions,
        &mut indices,
    );
    // Thinner, so that no face of one box lies in the plane of a face of the other.
    boxed(
        Vec3::new(-0.1, -0.5, -0.1),
        Vec3::new(0.1, 0.5, 0.1),
        6,
        &mut positions,
        &mut indices,
    );
    let mesh = paintbake::mesh::Mesh::single("cross", positions, indices, None);
    let (init, g, outcome) = init_paint_bake("intersecting", &mesh, 256);
    assert!(init.occlusion);
    assert!(
        init.unreachable > 0.05,
        "the parts inside each other are unreachable"
    );
    let coverage = visible_coverage(&g, &outcome);
    let accuracy = measure(outcome.baked(), outcome.texels(), &surface_colour, None);
    let lit = accuracy.levels.last().unwrap();
    println!(
        "intersecting: visible coverage {:.3}%, lit PSNR {:.2} dB",
        100.0 * coverage,
        lit.psnr
    );
    assert!(coverage >= 0.995, "coverage {coverage:.4}");
    assert!(lit.psnr >= 40.0, "lit PSNR {:.2}", lit.psnr);
}

#[test]
fn non_manifold_fins_and_open_edges_are_painted() {
    // Three fins on one spine (an edge with three faces) over an open floor, all open.
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    let n = 8;
    let grid =
        |origin: Vec3, u: Vec3, v: Vec3, positions: &mut Vec<Vec3>, indices: &mut Vec<u32>| {
            let base = positions.len() as u32;
            for j in 0..=n {
                for i in 0..=n {
                    positions.push(origin + u * (i as f32 / n as f32) + v * (j as f32 / n as f32));
                }
            }
            for j in 0..n {
                for i in 0..n {
                    let k = |i: u32, j: u32| base + j * (n + 1) + i;
                    indices.extend([
                        k(i, j),
                        k(i + 1, j),
                        k(i + 1, j + 1),
                        k(i, j),
                        k(i + 1, j + 1),
                        k(i, j + 1),
                    ]);
                }
            }
        };
    // The spine runs along +Y from the origin; fins point out at 0, 120 and 240 degrees.
    for k in 0..3 {
        let a = k as f32 * std::f32::consts::TAU / 3.0;
        let out = Vec3::new(a.cos(), 0.0, a.sin()) * 0.5;
        grid(Vec3::ZERO, out, Vec3::Y * 0.6, &mut positions, &mut indices);
    }
    grid(
        Vec3::new(-0.6, 0.0, 0.6),
        Vec3::X * 1.2,
        -Vec3::Z * 1.2,
        &mut positions,
        &mut indices,
    );
    // The fins' spine vertices are separate but at the same positions: the edge has three
    // faces for anything that welds by position, as mesh tools (and topology) do.
    let mesh = paintbake::mesh::Mesh::single("fins", positions, indices, None);
    let (init, g, outcome) = init_paint_bake("non_manifold", &mesh, 256);
    assert!(init.topology.non_manifold_edges > 0, "{:?}", init.topology);
    assert!(init.topology.boundary_edges > 0);
    let coverage = visible_coverage(&g, &outcome);
    let accuracy = measure(outcome.baked(), outcome.texels(), &surface_colour, None);
    let lit = accuracy.levels.last().unwrap();
    println!(
        "non-manifold: visible coverage {:.3}%, lit PSNR {:.2} dB",
        100.0 * coverage,
        lit.psnr
    );
    assert!(coverage >= 0.99, "coverage {coverage:.4}");
    assert!(lit.psnr >= 40.0, "lit PSNR {:.2}", lit.psnr);
}

#[test]
fn a_plant_of_many_small_leaves_is_painted_without_occlusion_culling() {
    // 400 leaves of six triangles in a loose crown on a stem: the paper's plants.
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f32 / (1u64 << 53) as f32
    };
    boxed(
        Vec3::new(-0.02, 0.0, -0.02),
        Vec3::new(0.02, 0.6, 0.02),
        1,
        &mut positions,
        &mut indices,
    );
    for _ in 0..400 {
        let centre = Vec3::new(next() - 0.5, 0.4 + 0.6 * next(), next() - 0.5) * 0.8;
        let along = Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize_or(Vec3::X);
        let side = along.any_orthonormal_vector();
        let base = positions.len() as u32;
        for k in 0..4 {
            let t = k as f32 / 3.0;
            let width = 0.03 * (1.0 - (2.0 * t - 1.0).powi(2)).max(0.2);
            let p = centre + along * (0.1 * t);
            positions.push(p - side * width);
            positions.push(p + side * width);
        }
        for k in 0..3 {
            let (a, b, c, d) = (
                base + 2 * k,
                base + 2 * k + 1,
                base + 2 * k + 3,
                base + 2 * k + 2,
            );
            indices.extend([a, b, c, a, c, d]);
        }
    }
    let mesh = paintbake::mesh::Mesh::single("plant", positions, indices, None);
    // 400 charts with their gutters need more room than a 256² atlas has.
    let (init, _, outcome) = init_paint_bake("plant", &mesh, 512);
    assert!(init.topology.plant_like(), "{:?}", init.topology);
    assert!(
        !init.occlusion,
        "init turns occlusion culling off for plants"
    );
    let scene = Scene::load(&init.scene).unwrap();
    assert!(
        scene
            .spec
            .paintings
            .iter()
            .all(|p| !p.occlusion && p.layer == 0)
    );
    // Without occlusion culling every face that faces some view is painted, hidden or not.
    assert!(
        outcome.report.bake.coverage >= 0.99,
        "coverage {}",
        outcome.report.bake.coverage
    );
}
