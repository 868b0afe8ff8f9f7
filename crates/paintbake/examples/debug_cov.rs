use paintbake::demo::{DemoOptions, write_demo};
use paintbake::pipeline::{JobOptions, Quiet, bake_scene};
use paintbake::visibility::{seen_texels, sights};
fn main() {
    let dir = std::env::temp_dir().join("paintbake-debug");
    let scene = write_demo(
        &dir,
        &if std::env::args().any(|a| a == "full") {
            DemoOptions::default()
        } else {
            DemoOptions::small()
        },
    )
    .unwrap();
    let out = bake_scene(
        &scene,
        &dir.join("vase.glb"),
        &JobOptions::default(),
        &Quiet,
    )
    .unwrap();
    let scene = paintbake::scene::Scene::load(&scene).unwrap();
    let views = paintbake::pipeline::views_of(&scene).unwrap();
    let g = out.mesh.world();
    let res = out.baked.resolution;
    let seen: Vec<Vec<bool>> = views
        .iter()
        .map(|v| seen_texels(&out.bvh, &g, &out.texels, v))
        .collect();
    let sig: Vec<_> = views
        .iter()
        .map(|v| sights(&out.bvh, &g, &out.texels, v))
        .collect();
    let mut hist = std::collections::BTreeMap::new();
    for (i, t) in out.texels.texels.iter().enumerate() {
        if !t.interior || out.baked.covered[(t.y * res + t.x) as usize] {
            continue;
        }
        let mut key = String::new();
        for v in 0..views.len() {
            if seen[v][i] {
                let s = sig[v][i];
                key += &format!(
                    "{}:{} ",
                    scene.spec.paintings[v].name,
                    match s {
                        None => "halo".to_string(),
                        Some(s) => format!("{:.0}deg", s.angle.to_degrees()),
                    }
                );
            }
        }
        if key.is_empty() {
            continue;
        }
        let short: String = key
            .split(' ')
            .map(|k| {
                k.split(':').next().unwrap_or("").to_string()
                    + if k.contains("halo") { "H " } else { " " }
            })
            .collect();
        *hist.entry(short).or_insert(0) += 1;
    }
    let mut img = out
        .baked
        .highest()
        .texels
        .iter()
        .map(|t| t.truncate() * 0.3)
        .collect::<Vec<_>>();
    for (i, t) in out.texels.texels.iter().enumerate() {
        if !t.interior || out.baked.covered[(t.y * res + t.x) as usize] {
            continue;
        }
        let any = (0..views.len()).any(|v| seen[v][i]);
        let at = (t.y * res + t.x) as usize;
        img[at] = if any {
            glam::Vec3::new(1.0, 0.0, 0.0)
        } else {
            glam::Vec3::new(0.0, 0.0, 1.0)
        };
    }
    let v4: Vec<glam::Vec4> = img.iter().map(|c| c.extend(1.0)).collect();
    std::fs::write(
        "/tmp/uncovered.png",
        paintbake::export::encode_png_srgb(&v4, res, res).unwrap(),
    )
    .unwrap();
    let mut v: Vec<_> = hist.into_iter().collect();
    v.sort_by_key(|x| -(x.1 as i64));
    for (k, n) in v.iter().take(25) {
        println!("{n:6} {k}");
    }
}
#[allow(dead_code)]
fn unused() {}
