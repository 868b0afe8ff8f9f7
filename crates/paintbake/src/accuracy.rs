//! Accuracy against ground truth: baked atlases compared with a known surface colour.
//!
//! The demo's paintings are renderings of a procedural colour, so the correct value of
//! every texel is that colour at the texel's surface point. This module measures PSNR per
//! shade level over covered surface texels and the coverage of what the views see; the
//! accuracy tests and `paintbake bench` both use it.

use glam::Vec3;
use rayon::prelude::*;

use crate::atlas::TexelGeometry;
use crate::bake::Baked;
use crate::mesh::WorldGeometry;
use crate::visibility::{SceneBvh, View, seen_texels};

/// Accuracy of one shade level.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LevelAccuracy {
    pub shade: f32,
    /// Root mean square error in linear light over covered interior texels.
    pub rmse: f64,
    /// Peak signal-to-noise ratio, dB, peak 1.0.
    pub psnr: f64,
    /// The 99th percentile of the per-texel largest channel error.
    pub p99: f64,
    pub texels: usize,
}

/// Accuracy of a whole bake.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Accuracy {
    pub levels: Vec<LevelAccuracy>,
    /// Interior texels some view sees (frustum, facing, unoccluded at its layer).
    pub seen_texels: usize,
    /// Fraction of those the bake covers.
    pub coverage_of_seen: f64,
}

/// PSNR in dB of a root mean square error against peak 1.0.
pub fn psnr(rmse: f64) -> f64 {
    if rmse == 0.0 {
        f64::INFINITY
    } else {
        -20.0 * rmse.log10()
    }
}

/// Which texels at least one of `views` sees geometrically ([`seen_texels`]): the set
/// coverage is measured against. Depends only on the mesh, atlas and views, so callers
/// comparing several bakes of one atlas compute it once.
pub fn seen_by_any(
    bvh: &SceneBvh,
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    views: &[View],
) -> Vec<bool> {
    let mut seen = vec![false; texels.texels.len()];
    for view in views {
        for (s, v) in seen
            .iter_mut()
            .zip(seen_texels(bvh, geometry, texels, view))
        {
            *s |= v;
        }
    }
    seen
}

/// Which texels some view sees *clearly*: unoccluded at its layer and within
/// `max_angle_deg` of the face's normal ([`crate::visibility::view_angle`]), so that one
/// painting alone samples the surface at nearly its full pixel density. Accuracy over
/// these texels measures the method; over the rest it is bound by how obliquely the views
/// see the surface.
pub fn seen_clearly(
    bvh: &SceneBvh,
    geometry: &WorldGeometry,
    texels: &TexelGeometry,
    views: &[View],
    max_angle_deg: f32,
) -> Vec<bool> {
    let max_angle = max_angle_deg.to_radians();
    let mut clear = vec![false; texels.texels.len()];
    for view in views {
        let seen = seen_texels(bvh, geometry, texels, view);
        for ((c, t), s) in clear.iter_mut().zip(&texels.texels).zip(seen) {
            if s {
                let to_eye = view.camera.to_camera(t.position);
                *c |= crate::visibility::view_angle(geometry, t.triangle, to_eye) <= max_angle;
            }
        }
    }
    clear
}

/// Compares `baked` with `truth` at the covered interior texels that `include` marks (one
/// entry per texel of `texels`); `coverage_of_seen` is the covered share of them.
pub fn measure_where(
    baked: &Baked,
    texels: &TexelGeometry,
    truth: &(dyn Fn(Vec3, f32) -> Vec3 + Sync),
    include: &[bool],
) -> Accuracy {
    let res = baked.resolution;
    let chosen: Vec<&crate::atlas::Texel> = texels
        .texels
        .iter()
        .zip(include)
        .filter(|(t, i)| t.interior && **i)
        .map(|(t, _)| t)
        .collect();
    let covered: Vec<&crate::atlas::Texel> = chosen
        .iter()
        .copied()
        .filter(|t| baked.covered[t.atlas_index(res)])
        .collect();
    Accuracy {
        levels: level_accuracy(baked, &covered, truth),
        seen_texels: chosen.len(),
        coverage_of_seen: covered.len() as f64 / chosen.len().max(1) as f64,
    }
}

/// The accuracy of every shade level of `baked` at `texels`.
fn level_accuracy(
    baked: &Baked,
    texels: &[&crate::atlas::Texel],
    truth: &(dyn Fn(Vec3, f32) -> Vec3 + Sync),
) -> Vec<LevelAccuracy> {
    let res = baked.resolution;
    baked
        .levels
        .iter()
        .map(|level| {
            let mut errors: Vec<(f64, f64)> = texels
                .par_iter()
                .map(|t| {
                    let got = level.texels.get(t.atlas_index(res));
                    let d = got - truth(t.position, level.shade);
                    (
                        d.length_squared() as f64 / 3.0,
                        d.abs().max_element() as f64,
                    )
                })
                .collect();
            let n = errors.len().max(1);
            let mse = errors.iter().map(|e| e.0).sum::<f64>() / n as f64;
            errors.sort_by(|a, b| a.1.total_cmp(&b.1));
            let p99 = errors.get(errors.len() * 99 / 100).map_or(0.0, |e| e.1);
            LevelAccuracy {
                shade: level.shade,
                rmse: mse.sqrt(),
                psnr: psnr(mse.sqrt()),
                p99,
                texels: errors.len(),
            }
        })
        .collect()
}

/// Compares `baked` with `truth(position, shade)` at every covered interior texel.
pub fn measure(
    baked: &Baked,
    texels: &TexelGeometry,
    truth: &(dyn Fn(Vec3, f32) -> Vec3 + Sync),
    seen_by_views: Option<(&SceneBvh, &WorldGeometry, &[View])>,
) -> Accuracy {
    let seen =
        seen_by_views.map(|(bvh, geometry, views)| seen_by_any(bvh, geometry, texels, views));
    measure_with_seen(baked, texels, truth, seen.as_deref())
}

/// [`measure`] with the views' seen set ([`seen_by_any`]) already computed.
pub fn measure_with_seen(
    baked: &Baked,
    texels: &TexelGeometry,
    truth: &(dyn Fn(Vec3, f32) -> Vec3 + Sync),
    seen: Option<&[bool]>,
) -> Accuracy {
    let res = baked.resolution;
    let covered: Vec<&crate::atlas::Texel> = texels
        .texels
        .iter()
        .filter(|t| t.interior && baked.covered[t.atlas_index(res)])
        .collect();
    let levels = level_accuracy(baked, &covered, truth);

    let (seen, covered_seen) = match seen {
        Some(seen) => {
            let mut count = 0;
            let mut covered = 0;
            for (t, s) in texels.texels.iter().zip(seen) {
                if t.interior && *s {
                    count += 1;
                    covered += baked.covered[t.atlas_index(res)] as usize;
                }
            }
            (count, covered)
        }
        None => (baked.stats.surface_texels, baked.stats.covered_texels),
    };
    Accuracy {
        levels,
        seen_texels: seen,
        coverage_of_seen: if seen > 0 {
            covered_seen as f64 / seen as f64
        } else {
            0.0
        },
    }
}
