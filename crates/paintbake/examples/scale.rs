//! The scale grid from the command line (`paintbake bench --scale` runs the same grid), plus
//! single scale scenes and the timing of the stages around the bake core.
//!
//! `cargo run --release -p paintbake --example scale -- scene DIR TRIANGLES [PAINTING]`
//! writes one scale scene (bake it with `paintbake bake DIR/scene.toml -o out.glb
//! --resolution N`); `... --example scale -- grid DIR [CSV]` runs the default grid and
//! prints its table, with peak memory from Linux's VmHWM; `... -- stages TRIANGLES
//! RESOLUTION` times the stages around the bake core (mesh, glb round trip,
//! rasterisation, tangents, dilation, PNG encoding) on their own, without paintings;
//! with `SCALE_PNG_FAST=1` it also times the PNG compression levels on that atlas.

use std::path::PathBuf;

use paintbake::bench::peak_memory;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: scale scene DIR TRIANGLES [PAINTING] | scale grid DIR [CSV] | scale stages TRIANGLES RESOLUTION";
    match args.first().map(String::as_str) {
        Some("scene") if args.len() >= 3 => {
            let painting = args.get(3).map_or(Ok(512), |p| p.parse())?;
            let path = paintbake::scale::write_scale_scene(
                &PathBuf::from(&args[1]),
                args[2].parse()?,
                2048,
                painting,
            )?;
            println!("{}", path.display());
        }
        Some("grid") if args.len() >= 2 => {
            let options = paintbake::scale::ScaleOptions::default();
            let runs =
                paintbake::scale::run(&options, &PathBuf::from(&args[1]), &peak_memory, &|run| {
                    eprint!("{}", paintbake::scale::table(std::slice::from_ref(run)))
                })?;
            print!("{}", paintbake::scale::table(&runs));
            if let Some(csv) = args.get(2) {
                std::fs::write(csv, paintbake::scale::csv(&runs))?;
            }
        }
        Some("stages") if args.len() >= 3 => stages(args[1].parse()?, args[2].parse()?)?,
        _ => return Err(usage.into()),
    }
    Ok(())
}

/// Times the stages outside the bake core on a scale mesh, each with the peak resident
/// memory reached by then.
fn stages(triangles: u32, resolution: u32) -> Result<(), Box<dyn std::error::Error>> {
    use std::time::Instant;
    let step = |name: &str, start: Instant| {
        let peak = peak_memory(false).map_or(0, |b| b >> 20);
        println!(
            "{name:<24} {:>8.3} s  peak {peak:>6} MiB",
            start.elapsed().as_secs_f64()
        );
    };
    let t = Instant::now();
    let mesh = paintbake::demo::scale_mesh(triangles);
    step("scale_mesh", t);
    let t = Instant::now();
    let glb = paintbake::export::mesh_glb(&mesh)?;
    step("mesh_glb", t);
    let t = Instant::now();
    let (mut mesh, _) = paintbake::mesh::gltf_load::from_bytes(
        &glb,
        std::path::Path::new("mesh.glb"),
        &mut |_| Err(paintbake::Error::invalid("uri", "none")),
    )?;
    drop(glb);
    step("gltf_load", t);
    let t = Instant::now();
    let mut part = mesh.parts[0].clone();
    paintbake::mesh::tangents::generate(&mut part);
    drop(part);
    step("tangents", t);
    let t = Instant::now();
    let geometry = mesh.world();
    step("world", t);
    let t = Instant::now();
    let texels = paintbake::atlas::TexelGeometry::rasterize(&geometry, resolution);
    step("rasterize", t);
    println!(
        "  {} texels, {} overlapping",
        texels.texels.len(),
        texels.overlapping_texels
    );
    let t = Instant::now();
    let n = resolution as usize * resolution as usize;
    let mut values = vec![glam::Vec4::ZERO; n];
    let mut filled = vec![false; n];
    for texel in &texels.texels {
        let i = texel.y as usize * resolution as usize + texel.x as usize;
        values[i] = (texel.position * 2.0).extend(1.0).fract().abs();
        filled[i] = true;
    }
    paintbake::atlas::dilate::dilate(
        &mut values,
        &mut filled,
        resolution as usize,
        resolution as usize,
        None,
    );
    step("dilate", t);
    let t = Instant::now();
    let png = paintbake::export::encode_png_srgb(&values, resolution, resolution)?;
    step("encode_png_srgb", t);
    println!("  {} bytes", png.len());
    if std::env::var_os("SCALE_PNG_FAST").is_some() {
        use image::ImageEncoder;
        let rgb: Vec<u8> = values
            .iter()
            .flat_map(|t| [t.x, t.y, t.z].map(|v| (v.clamp(0.0, 1.0) * 255.0) as u8))
            .collect();
        for (name, compression) in [
            ("fast", image::codecs::png::CompressionType::Fast),
            ("level1", image::codecs::png::CompressionType::Level(1)),
            ("balanced", image::codecs::png::CompressionType::Default),
        ] {
            let t = Instant::now();
            let mut out = Vec::new();
            image::codecs::png::PngEncoder::new_with_quality(
                &mut out,
                compression,
                image::codecs::png::FilterType::Adaptive,
            )
            .write_image(
                &rgb,
                resolution,
                resolution,
                image::ExtendedColorType::Rgb8,
            )?;
            step(name, t);
            println!("  {} bytes", out.len());
        }
    }
    mesh.parts[0].tangents = None;
    Ok(())
}
