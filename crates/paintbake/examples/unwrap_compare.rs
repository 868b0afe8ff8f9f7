//! Compares the two UV unwrappers of `paintbake::atlas::unwrap` on procedural meshes.
//!
//! Run it in release mode, as the figures in `docs/uv-unwrapping.md` were:
//!
//! ```sh
//! cargo run --release --example unwrap_compare -p paintbake
//! ```
//!
//! For every mesh, resolution and method it prints one row of a Markdown table: the time
//! of the unwrap call, the charts the unwrapper reports, the texel utilisation (summed UV
//! area over the atlas) and the smallest gap between charts, measured independently by
//! rasterising the result with `measure_atlas`. Cases that take under two seconds run
//! twice and the faster run is reported, so one-off costs (thread-pool start-up, page
//! faults) do not skew the small figures; both unwrappers are deterministic, so the two
//! runs produce the same atlas.

use std::f32::consts::{PI, TAU};

use glam::Vec3;
use paintbake::atlas::unwrap::{
    UnwrapInput, UnwrapOutput, UnwrapStats, measure_atlas, uvunwrap_unwrap, xatlas_unwrap,
};

/// A mesh part with its own buffers.
struct Part {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    indices: Vec<u32>,
}

impl Part {
    fn input(&self) -> UnwrapInput<'_> {
        UnwrapInput {
            positions: &self.positions,
            normals: &self.normals,
            indices: &self.indices,
        }
    }
}

/// A surface of revolution around +y through the profile points `(radius, y)`, with
/// `segments` around. Like exported meshes, the seam column is duplicated. With
/// `cap_bottom` the first profile point is closed by a fan to the axis.
fn lathe(profile: &[(f32, f32)], segments: u32, cap_bottom: bool) -> Part {
    let mut positions = Vec::new();
    for &(r, y) in profile {
        for s in 0..=segments {
            let phi = if s == segments {
                0.0
            } else {
                TAU * s as f32 / segments as f32
            };
            positions.push(Vec3::new(r * phi.cos(), y, r * phi.sin()));
        }
    }
    let at = |ring: usize, s: u32| ring as u32 * (segments + 1) + s;
    let mut indices = Vec::new();
    for ring in 0..profile.len() - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (
                at(ring, s),
                at(ring, s + 1),
                at(ring + 1, s),
                at(ring + 1, s + 1),
            );
            indices.extend([a, c, d, a, d, b]);
        }
    }
    if cap_bottom {
        let centre = positions.len() as u32;
        positions.push(Vec3::new(0.0, profile[0].1, 0.0));
        for s in 0..segments {
            indices.extend([centre, at(0, s), at(0, s + 1)]);
        }
    }
    let normals = smooth_normals(&positions, &indices);
    Part {
        positions,
        normals,
        indices,
    }
}

/// A UV sphere: a lathe of a half circle, with the pole rings collapsed to single
/// vertices as exporters do.
fn uv_sphere(radius: f32, rings: u32, segments: u32) -> Part {
    let mut positions = vec![Vec3::Y * radius];
    for r in 1..rings {
        let theta = PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = if s == segments {
                0.0
            } else {
                TAU * s as f32 / segments as f32
            };
            positions.push(
                Vec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                ) * radius,
            );
        }
    }
    positions.push(-Vec3::Y * radius);
    let row = |r: u32, s: u32| 1 + (r - 1) * (segments + 1) + s;
    let south = positions.len() as u32 - 1;
    let mut indices = Vec::new();
    for s in 0..segments {
        indices.extend([0, row(1, s + 1), row(1, s)]);
        for r in 1..rings - 1 {
            let (a, b, c, d) = (row(r, s), row(r, s + 1), row(r + 1, s), row(r + 1, s + 1));
            indices.extend([a, b, d, a, d, c]);
        }
        indices.extend([row(rings - 1, s), row(rings - 1, s + 1), south]);
    }
    let normals = positions.iter().map(|p| p.normalize()).collect();
    Part {
        positions,
        normals,
        indices,
    }
}

/// A closed torus in the plane through `centre` spanned by `x` and `y` (unit, orthogonal).
fn torus(centre: Vec3, x: Vec3, y: Vec3, major: f32, minor: f32, around: u32, tube: u32) -> Part {
    let z = x.cross(y);
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for i in 0..around {
        let u = TAU * i as f32 / around as f32;
        let radial = x * u.cos() + y * u.sin();
        for j in 0..tube {
            let v = TAU * j as f32 / tube as f32;
            let n = radial * v.cos() + z * v.sin();
            positions.push(centre + radial * major + n * minor);
            normals.push(n);
        }
    }
    let at = |i: u32, j: u32| (i % around) * tube + (j % tube);
    let mut indices = Vec::new();
    for i in 0..around {
        for j in 0..tube {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
            indices.extend([a, c, d, a, d, b]);
        }
    }
    Part {
        positions,
        normals,
        indices,
    }
}

/// Area-weighted vertex normals (the seam column gets the same normal on both copies, so
/// it is no hard edge; each copy only sees its own side's faces, which is close enough).
fn smooth_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for tri in indices.chunks_exact(3) {
        let [a, b, c] = [tri[0], tri[1], tri[2]].map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in tri {
            normals[i as usize] += n;
        }
    }
    normals.iter().map(|n| n.normalize_or(Vec3::Y)).collect()
}

/// A vase: a lathed bulging profile with a foot, a narrow neck and a flared lip, closed at
/// the bottom, and a torus handle that dips into its side.
fn vase_with_handle() -> Vec<Part> {
    let rings = 48;
    let profile: Vec<(f32, f32)> = (0..rings)
        .map(|k| {
            let t = k as f32 / (rings - 1) as f32;
            let y = t * 1.6;
            let radius = 0.28 + 0.22 * (PI * (t * 1.3).min(1.0)).sin() - 0.12 * t
                + 0.15 * ((t - 0.85).max(0.0) / 0.15).powi(2);
            (radius, y)
        })
        .collect();
    let body = lathe(&profile, 96, true);
    let handle = torus(
        Vec3::new(0.42, 1.0, 0.0),
        Vec3::X,
        Vec3::Y,
        0.25,
        0.045,
        48,
        8,
    );
    vec![body, handle]
}

/// Cases faster than this are run a second time (see `main`).
const QUICK_SECONDS: f64 = 2.0;

type Unwrapper =
    fn(&[UnwrapInput], u32, u32) -> paintbake::Result<(Vec<UnwrapOutput>, UnwrapStats)>;

fn main() {
    let padding = 4;
    let meshes: Vec<(&str, Vec<Part>)> = vec![
        ("sphere", vec![uv_sphere(1.0, 32, 32)]),
        (
            "torus",
            vec![torus(Vec3::ZERO, Vec3::X, Vec3::Z, 1.0, 0.35, 64, 24)],
        ),
        ("vase + handle (2 parts)", vase_with_handle()),
        ("dense sphere", vec![uv_sphere(1.0, 224, 224)]),
    ];
    let methods: [(&str, Unwrapper); 2] = [
        ("xatlas", |inputs, resolution, padding| {
            xatlas_unwrap(inputs, resolution, padding, None)
        }),
        ("uvunwrap", uvunwrap_unwrap),
    ];

    println!("padding {padding} texels; seconds: faster of two runs of the unwrap call\n");
    println!(
        "| mesh | triangles | resolution | method | seconds | charts | utilisation | min chart gap (texels) |"
    );
    println!("|---|---:|---:|---|---:|---:|---:|---:|");
    for (name, parts) in &meshes {
        let inputs: Vec<UnwrapInput> = parts.iter().map(Part::input).collect();
        let triangles: usize = parts.iter().map(|p| p.indices.len() / 3).sum();
        for resolution in [1024, 2048] {
            for (method, unwrap) in methods {
                // Quick cases run twice and report the faster run; slow ones run once,
                // since start-up costs no longer matter there.
                let first = unwrap(&inputs, resolution, padding);
                let second = match &first {
                    Ok((_, stats)) if stats.seconds < QUICK_SECONDS => {
                        unwrap(&inputs, resolution, padding)
                    }
                    _ => Err(paintbake::Error::atlas("not repeated")),
                };
                match (first, second) {
                    (Ok(a), Ok(b)) if b.1.seconds < a.1.seconds => {
                        report(name, triangles, resolution, method, &inputs, b)
                    }
                    (Ok(a), _) => report(name, triangles, resolution, method, &inputs, a),
                    (Err(e), _) => {
                        println!(
                            "| {name} | {triangles} | {resolution} | {method} | failed: {e} | | | |"
                        );
                    }
                }
            }
        }
    }
}

/// Prints one table row, measuring the atlas independently of the unwrapper.
fn report(
    name: &str,
    triangles: usize,
    resolution: u32,
    method: &str,
    inputs: &[UnwrapInput],
    (outputs, stats): (Vec<UnwrapOutput>, UnwrapStats),
) {
    let m = measure_atlas(inputs, &outputs, resolution);
    let gap = m.min_gap.map_or("-".to_string(), |g| g.to_string());
    println!(
        "| {name} | {triangles} | {resolution} | {method} | {:.3} | {} | {:.1}% | {gap} |",
        stats.seconds,
        stats.charts,
        stats.utilization * 100.0
    );
}
