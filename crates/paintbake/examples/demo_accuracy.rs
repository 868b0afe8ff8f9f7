//! Bakes the demo scene and prints its accuracy against the procedural truth.
//! `cargo run --release --example demo_accuracy -p paintbake [-- small]`

use paintbake::demo::{DemoOptions, surface_colour, write_demo};
use paintbake::pipeline::{JobOptions, Quiet, bake_scene};

fn main() {
    let small = std::env::args().any(|a| a == "small");
    let options = if small {
        DemoOptions::small()
    } else {
        DemoOptions::default()
    };
    let dir = std::env::temp_dir().join("paintbake-demo-accuracy");
    let t = std::time::Instant::now();
    let scene = write_demo(&dir, &options).expect("demo writes");
    println!("demo written in {:.2} s", t.elapsed().as_secs_f64());
    let outcome = bake_scene(
        &scene,
        &dir.join("vase.glb"),
        &JobOptions {
            exr_dir: Some(dir.join("atlases")),
            ..Default::default()
        },
        &Quiet,
    )
    .expect("bake");
    println!(
        "{}",
        serde_json::to_string_pretty(&outcome.report.timings).unwrap()
    );
    println!(
        "coverage {:.4}, rays {}",
        outcome.report.bake.coverage, outcome.report.bake.rays_cast
    );
    let scene = paintbake::scene::Scene::load(&scene).unwrap();
    let views = paintbake::pipeline::views_of(&scene).unwrap();
    let geometry = outcome.mesh.world();
    let acc = paintbake::accuracy::measure(
        &outcome.baked,
        &outcome.texels,
        &surface_colour,
        Some((&outcome.bvh, &geometry, &views)),
    );
    println!("{}", serde_json::to_string_pretty(&acc).unwrap());
}
