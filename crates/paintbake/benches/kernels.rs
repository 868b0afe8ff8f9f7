//! Criterion benchmarks of the bake's hot kernels, each beside its baseline in the same
//! run, so that the ratio (not the absolute time, which a shared machine moves) is what
//! the figures say: `cargo bench -p paintbake --bench kernels`.
//!
//! The scene: the scale vase at about 10k triangles with its own lathe UVs, a 512² atlas
//! and the demo's thirteen views at 256² with flat grey paintings (the kernels' cost does
//! not depend on what is painted).
//! - `visibility`: the default depth pre-pass's sights of every texel for one view,
//!   against one occlusion ray per texel (the bench's baseline).
//! - `first_hit_buffer`: the rasterised first-hit buffer against one ray per pixel (the
//!   ray-cast reference).
//! - `dilation`: planning and applying a gutter fill (chamfer transform) against the
//!   ring-by-ring breadth-first fill it reproduces.
//! - `bake`: a whole bake of all thirteen paintings against the baseline's rays for all.
//! - `exr_encoding`: writing a 1024² float atlas as the uncompressed EXR that `--exr`
//!   writes, against the `image` crate's encoder (RLE on 64² tiles) that it replaced.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec4;
use paintbake::atlas::TexelGeometry;
use paintbake::atlas::dilate::DilationPlan;
use paintbake::bake::{BakeOptions, PaintingInput, PaintingRole, bake};
use paintbake::imaging::LinearImage;
use paintbake::mesh::WorldGeometry;
use paintbake::painting::PaintingImages;
use paintbake::visibility::{
    BvhPreset, GBuffer, SceneBvh, View, ViewProjection, ViewVisibility, VisibilityMethod,
    layer_faces,
};

struct Scene {
    geometry: WorldGeometry,
    bvh: SceneBvh,
    texels: TexelGeometry,
    views: Vec<View>,
}

fn scene() -> Scene {
    let geometry = paintbake::demo::scale_mesh(10_000).world();
    let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
    let texels = TexelGeometry::rasterize(&geometry, 512);
    let views = paintbake::demo::demo_views()
        .iter()
        .map(|v| v.view(256))
        .collect();
    Scene {
        geometry,
        bvh,
        texels,
        views,
    }
}

fn visibility(c: &mut Criterion) {
    let s = scene();
    let view = s.views[0];
    let prepared = ViewVisibility::new(&s.bvh, &s.geometry, &view, VisibilityMethod::DepthPrepass);
    let mut group = c.benchmark_group("visibility");
    group.sample_size(10);
    group.bench_function("depth_prepass_sights", |b| {
        b.iter(|| prepared.sights(&s.bvh, &s.geometry, &s.texels.texels))
    });
    group.bench_function("baseline_one_ray_per_texel", |b| {
        b.iter(|| s.bvh.rays_to_every_texel(&s.texels.texels, &[view]))
    });
    group.finish();
}

fn first_hit_buffer(c: &mut Criterion) {
    let s = scene();
    let view = s.views[0];
    let mut group = c.benchmark_group("first_hit_buffer");
    group.sample_size(10);
    group.bench_function("rasterised", |b| {
        b.iter(|| GBuffer::rasterize(&s.geometry, &view.camera, view.width, view.height, None))
    });
    group.bench_function("baseline_ray_per_pixel", |b| {
        b.iter(|| GBuffer::render(&s.bvh, &view.camera, view.width, view.height, None))
    });
    // A low-poly asset's triangles cover hundreds of pixels each, where the scan's rows
    // come from the edges' crossings rather than from testing the bounding box.
    let low_poly = paintbake::demo::vase_mesh(8).world();
    let bvh = SceneBvh::build(&low_poly, BvhPreset::MediumBuild);
    let near = paintbake::demo::demo_views()[0].view(1024);
    group.bench_function("rasterised_low_poly_1024", |b| {
        b.iter(|| GBuffer::rasterize(&low_poly, &near.camera, near.width, near.height, None))
    });
    group.bench_function("baseline_ray_per_pixel_low_poly_1024", |b| {
        b.iter(|| GBuffer::render(&bvh, &near.camera, near.width, near.height, None))
    });
    // A painting's small mip level, as the bake makes it: the mesh projected once for
    // the painting, then only placed on the level's grid, where nearly no triangle covers
    // a pixel centre.
    let level = View {
        width: 16,
        height: 16,
        ..s.views[0]
    };
    let method = VisibilityMethod::DepthPrepass;
    let faces = layer_faces(&s.bvh, &s.geometry, &level);
    let projection = ViewProjection::new(&s.geometry, &level, method, &faces);
    group.bench_function("rasterised_mip_level_16", |b| {
        b.iter(|| {
            let faces = faces.clone();
            ViewVisibility::with_projection(
                &s.bvh,
                &s.geometry,
                &level,
                method,
                faces,
                Some(&projection),
            )
        })
    });
    group.bench_function("baseline_ray_per_pixel_mip_level_16", |b| {
        b.iter(|| GBuffer::render(&s.bvh, &level.camera, 16, 16, None))
    });
    group.finish();
}

/// The fill a dilation plan stands for, ring by ring (the plan's own tests check that
/// both agree to the bit).
fn breadth_first_fill(values: &mut [Vec4], filled: &[bool], width: usize, height: usize) {
    let mut filled = filled.to_vec();
    let neighbours = |i: usize| {
        let (x, y) = ((i % width) as isize, (i / width) as isize);
        (-1..=1)
            .flat_map(move |dy| (-1..=1).map(move |dx| (dx, dy)))
            .filter(|&d| d != (0, 0))
            .map(move |(dx, dy)| (x + dx, y + dy))
            .filter(|&(nx, ny)| {
                nx >= 0 && ny >= 0 && (nx as usize) < width && (ny as usize) < height
            })
            .map(|(nx, ny)| ny as usize * width + nx as usize)
    };
    loop {
        let ring: Vec<usize> = (0..filled.len())
            .filter(|&i| !filled[i] && neighbours(i).any(|n| filled[n]))
            .collect();
        if ring.is_empty() {
            break;
        }
        let new: Vec<Vec4> = ring
            .iter()
            .map(|&i| {
                let sources: Vec<usize> = neighbours(i).filter(|&n| filled[n]).collect();
                sources.iter().map(|&n| values[n]).sum::<Vec4>() / sources.len() as f32
            })
            .collect();
        for (&i, v) in ring.iter().zip(new) {
            values[i] = v;
            filled[i] = true;
        }
    }
}

fn dilation(c: &mut Criterion) {
    let s = scene();
    let res = s.texels.resolution as usize;
    let filled = s.texels.surface();
    let values: Vec<Vec4> = (0..res * res)
        .map(|i| Vec4::splat((i % 7) as f32))
        .collect();
    let mut group = c.benchmark_group("dilation");
    group.sample_size(10);
    group.bench_function("chamfer_plan_and_apply", |b| {
        b.iter(|| {
            let mut v = values.clone();
            DilationPlan::new(&filled, res, res, None).apply(&mut v);
            v
        })
    });
    group.bench_function("baseline_breadth_first", |b| {
        b.iter(|| {
            let mut v = values.clone();
            breadth_first_fill(&mut v, &filled, res, res);
            v
        })
    });
    group.finish();
}

fn whole_bake(c: &mut Criterion) {
    let s = scene();
    let grey = |v: f32| LinearImage::filled(256, 256, Vec4::new(v, v, v, 1.0));
    let images: Vec<PaintingImages> = s
        .views
        .iter()
        .map(|_| PaintingImages::from_images(vec![(0.0, grey(0.1)), (1.0, grey(0.8))], None))
        .collect();
    let names: Vec<String> = (0..s.views.len()).map(|i| format!("view_{i}")).collect();
    let inputs: Vec<PaintingInput> = s
        .views
        .iter()
        .zip(&images)
        .zip(&names)
        .map(|((view, images), name)| PaintingInput {
            name,
            role: PaintingRole::Base,
            view: *view,
            images,
        })
        .collect();
    let options = BakeOptions::default();
    let mut group = c.benchmark_group("bake");
    group.sample_size(10);
    group.bench_function("thirteen_paintings", |b| {
        b.iter(|| bake(&s.geometry, &s.texels, &s.bvh, &inputs, &options, &|_| {}))
    });
    group.bench_function("baseline_one_ray_per_texel_per_painting", |b| {
        b.iter(|| s.bvh.rays_to_every_texel(&s.texels.texels, &s.views))
    });
    group.finish();
}

fn exr_encoding(c: &mut Criterion) {
    use image::ImageEncoder;
    // A smooth gradient with noise in the low bits, as a baked atlas has.
    let size = 1024u32;
    let atlas: Vec<Vec4> = (0..size * size)
        .map(|i| {
            let (x, y) = (
                (i % size) as f32 / size as f32,
                (i / size) as f32 / size as f32,
            );
            let noise = ((i.wrapping_mul(2_654_435_761) >> 20) as f32) * 1e-6;
            Vec4::new(x + noise, y, 0.5 * (x + y), 1.0)
        })
        .collect();
    let mut group = c.benchmark_group("exr_encoding");
    group.sample_size(10);
    group.bench_function("uncompressed", |b| {
        b.iter(|| paintbake::export::encode_exr(&atlas, size, size).unwrap())
    });
    group.bench_function("baseline_image_crate_rle", |b| {
        b.iter(|| {
            let mut out = std::io::Cursor::new(Vec::new());
            image::codecs::openexr::OpenExrEncoder::new(&mut out)
                .write_image(
                    bytemuck::cast_slice::<Vec4, u8>(&atlas),
                    size,
                    size,
                    image::ExtendedColorType::Rgba32F,
                )
                .unwrap();
            out.into_inner()
        })
    });
    group.finish();
}

criterion_group!(
    kernels,
    visibility,
    first_hit_buffer,
    dilation,
    whole_bake,
    exr_encoding
);
criterion_main!(kernels);
