//! The MToon fallback (`bake --mtoon`, issue 16): each painted material also carries
//! `VRMC_materials_mtoon` 1.0, so VRM viewers (UniVRM, three-vrm) show a two-tone version of
//! the painting.
//!
//! MToon shades with one lerp: colour = mix(shade, base, linearstep(-1 + t, 1 - t, n·l + k))
//! × light, with t = `shadingToonyFactor` and k = `shadingShiftFactor`. paintbake's runtime
//! lerps the two levels that bracket s = I_a + I_d max(n·l, 0). The fallback uses the lit
//! level as `baseColorTexture` (the core slot already holds it), the darkest as
//! `shadeMultiplyTexture` with `shadeColorFactor` [1, 1, 1], and fits t and k for the
//! reference light of MToon's model: one white directional light of unit intensity and no
//! ambient, so s = max(n·l, 0).
//!
//! With two levels d0 < d1 the fit is exact: paintbake gives
//! mix(A0, A1, clamp((s - d0) / (d1 - d0))), which is MToon's linearstep when
//! 2 - 2t = d1 - d0 and k - (-1 + t) = -d0, i.e. t = 1 - (d1 - d0) / 2, k = -(d0 + d1) / 2
//! (n·l < 0 gives s = 0 <= d0 in paintbake and a weight of 0 in MToon alike). With three or
//! more levels the middle ones cannot be shown, so t and k are fitted by least squares in
//! linear colour over the material's covered texels and the sphere of normals: n·l is
//! uniform on [-1, 1] over the sphere, sampled at equal steps. For each step the best
//! single weight over all texels is w*(x) = Σ (P - A0)·(A1 - A0) / Σ |A1 - A0|², and since
//! every step has the same denominator the colour error is, up to a constant, that weight
//! times Σ (g(x) - w*(x))², so fitting g to w* fits the colours. The report gives the
//! remaining difference in 8-bit sRGB steps (mean over RGB per texel and normal): its mean
//! and 99th percentile; `paintbake coverage --mtoon` draws it per texel.

use glam::{Vec3, Vec4};
use serde::Serialize;
use serde_json::{Value, json};

use crate::bake::Baked;
use crate::imaging::linear_to_srgb;

/// The extension's name.
pub const VRMC_MATERIALS_MTOON: &str = "VRMC_materials_mtoon";

/// Steps of n·l over [-1, 1] for the fit and the report.
const NORMAL_STEPS: usize = 256;
/// Texels the fit and the report sample per material (evenly over the covered ones).
const SAMPLE_TEXELS: usize = 8192;

/// MToon's two shading parameters for one material, and how far they are from the
/// painting.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MtoonFit {
    pub material: String,
    /// The shade values of the material's levels (darkest first).
    pub levels: Vec<f32>,
    pub shading_toony_factor: f32,
    pub shading_shift_factor: f32,
    /// Whether two levels made the fit exact (up to 8-bit quantisation of the textures).
    pub exact: bool,
    /// |paintbake - MToon| in 8-bit sRGB steps, mean over RGB, per (texel, n·l) sample:
    /// the mean over the sphere of normals and the covered texels sampled.
    pub error_mean_255: f64,
    pub error_p99_255: f64,
    /// How many (texel, normal) samples the figures are over.
    pub samples: usize,
}

/// The fit as the CLI prints it, one line: `bake --mtoon` and `coverage --mtoon` both show
/// it, and tests look for it in their output.
impl std::fmt::Display for MtoonFit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "mtoon {}: {} levels, shadingToonyFactor {}, shadingShiftFactor {}, {} (mean {:.2}/255, p99 {:.2}/255 over the sphere of normals)",
            self.material,
            self.levels.len(),
            self.shading_toony_factor,
            self.shading_shift_factor,
            if self.exact { "exact" } else { "fitted" },
            self.error_mean_255,
            self.error_p99_255
        )
    }
}

/// One texel's levels, linear RGB, darkest first.
struct TexelLevels<'a> {
    shades: &'a [f32],
    colours: Vec<Vec3>,
}

impl TexelLevels<'_> {
    /// paintbake's colour at shade value `s`: the piecewise-linear interpolation of the
    /// levels, clamped to the outermost (SPEC "Lighting"; per channel and luminance blending
    /// agree under a white light).
    fn paintbake(&self, s: f32) -> Vec3 {
        let d = self.shades;
        if s <= d[0] {
            return self.colours[0];
        }
        for i in 1..d.len() {
            if s <= d[i] {
                let f = (s - d[i - 1]) / (d[i] - d[i - 1]);
                return self.colours[i - 1].lerp(self.colours[i], f);
            }
        }
        *self.colours.last().expect("a level")
    }

    fn mtoon(&self, weight: f32) -> Vec3 {
        self.colours[0].lerp(*self.colours.last().expect("a level"), weight)
    }
}

/// MToon's shading weight: linearstep(-1 + t, 1 - t, x + k) (MToon 1.0, "Shading").
pub fn mtoon_weight(x: f32, toony: f32, shift: f32) -> f32 {
    let (a, b) = (-1.0 + toony, 1.0 - toony);
    ((x + shift - a) / (b - a).max(1e-6)).clamp(0.0, 1.0)
}

/// The exact parameters for levels spanning `d0..d1` (see the module comment).
pub fn exact_parameters(d0: f32, d1: f32) -> (f32, f32) {
    (1.0 - (d1 - d0) / 2.0, -(d0 + d1) / 2.0)
}

/// The n·l steps: midpoints of equal steps over [-1, 1] (uniform over the sphere).
fn normal_steps() -> Vec<f32> {
    (0..NORMAL_STEPS)
        .map(|i| -1.0 + 2.0 * (i as f32 + 0.5) / NORMAL_STEPS as f32)
        .collect()
}

/// The covered texels a fit samples: every one up to [`SAMPLE_TEXELS`], else evenly spaced.
fn sampled_texels(baked: &Baked, limit: usize) -> Vec<usize> {
    let covered: Vec<usize> = (0..baked.covered.len())
        .filter(|&i| baked.covered[i])
        .collect();
    if covered.len() <= limit {
        return covered;
    }
    (0..limit)
        .map(|k| covered[k * covered.len() / limit])
        .collect()
}

fn texel<'a>(baked: &'a Baked, shades: &'a [f32], i: usize) -> TexelLevels<'a> {
    TexelLevels {
        shades,
        colours: baked.levels.iter().map(|l| l.texels.get(i)).collect(),
    }
}

/// |a - b| in 8-bit sRGB steps, mean over RGB.
fn srgb_difference(a: Vec3, b: Vec3) -> f64 {
    let d: f32 = (0..3)
        .map(|c| (linear_to_srgb(a[c]) - linear_to_srgb(b[c])).abs())
        .sum();
    f64::from(d) / 3.0 * 255.0
}

/// Fits MToon's toony and shift factors to one material's levels and measures the result.
pub fn fit(material: &str, baked: &Baked) -> MtoonFit {
    let shades: Vec<f32> = baked.levels.iter().map(|l| l.shade).collect();
    let (d0, d1) = (shades[0], *shades.last().expect("a bake has a level"));
    let texels = sampled_texels(baked, SAMPLE_TEXELS);
    let steps = normal_steps();
    let exact = shades.len() <= 2;
    let (toony, shift) = if shades.len() == 1 {
        // One level: base and shade are the same texture, any weight shows it.
        exact_parameters(0.0, 1.0)
    } else if exact {
        exact_parameters(d0, d1)
    } else {
        fit_weights(baked, &shades, &texels, &steps)
    };
    let mut errors: Vec<f64> = Vec::with_capacity(texels.len() * steps.len());
    for &i in &texels {
        let t = texel(baked, &shades, i);
        for &x in &steps {
            let painted = t.paintbake(x.max(0.0));
            let toon = t.mtoon(mtoon_weight(x, toony, shift));
            errors.push(srgb_difference(painted, toon));
        }
    }
    let (mean, p99) = mean_and_p99(&mut errors);
    MtoonFit {
        material: material.to_string(),
        levels: shades,
        shading_toony_factor: toony,
        shading_shift_factor: shift,
        exact,
        error_mean_255: mean,
        error_p99_255: p99,
        samples: errors.len(),
    }
}

/// Least squares of MToon's weight curve against the best weight per n·l step (module
/// comment), by pattern search from the parameters exact for the outermost levels.
fn fit_weights(baked: &Baked, shades: &[f32], texels: &[usize], steps: &[f32]) -> (f32, f32) {
    let (d0, d1) = (shades[0], *shades.last().expect("a level"));
    let mut numerators = vec![0.0f64; steps.len()];
    let mut denominator = 0.0f64;
    for &i in texels {
        let t = texel(baked, shades, i);
        let axis = *t.colours.last().expect("a level") - t.colours[0];
        denominator += f64::from(axis.length_squared());
        for (n, &x) in numerators.iter_mut().zip(steps) {
            *n += f64::from((t.paintbake(x.max(0.0)) - t.colours[0]).dot(axis));
        }
    }
    let start = exact_parameters(d0, d1);
    if denominator <= 1e-12 {
        // Darkest and lit are the same colour everywhere: no weight changes the picture.
        return start;
    }
    let target: Vec<f32> = numerators
        .iter()
        .map(|n| (n / denominator) as f32)
        .collect();
    let loss = |(toony, shift): (f32, f32)| -> f32 {
        steps
            .iter()
            .zip(&target)
            .map(|(&x, &w)| (mtoon_weight(x, toony, shift) - w).powi(2))
            .sum()
    };
    let clamp = |(t, k): (f32, f32)| (t.clamp(0.0, 0.999), k.clamp(-1.0, 1.0));
    let mut best = start;
    let mut best_loss = loss(best);
    let mut step = 0.25f32;
    while step > 1e-5 {
        let mut moved = false;
        for (dt, dk) in [(step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step)] {
            let candidate = clamp((best.0 + dt, best.1 + dk));
            let l = loss(candidate);
            if l < best_loss {
                best = candidate;
                best_loss = l;
                moved = true;
            }
        }
        if !moved {
            step *= 0.5;
        }
    }
    best
}

fn mean_and_p99(values: &mut [f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    values.sort_by(f64::total_cmp);
    let at = ((values.len() as f64 * 0.99).ceil() as usize).clamp(1, values.len()) - 1;
    (mean, values[at])
}

/// Per atlas texel, the mean over the sphere of normals of |paintbake - MToon| (8-bit
/// sRGB steps), for `paintbake coverage --mtoon`; 0 where nothing is painted.
pub fn error_image(baked: &Baked, fit: &MtoonFit) -> Vec<f32> {
    use rayon::prelude::*;
    let shades: Vec<f32> = baked.levels.iter().map(|l| l.shade).collect();
    // Fewer steps than the fit: an image of every texel, not a figure to the hundredth.
    let steps: Vec<f32> = (0..64)
        .map(|i| -1.0 + 2.0 * (i as f32 + 0.5) / 64.0)
        .collect();
    (0..baked.covered.len())
        .into_par_iter()
        .map(|i| {
            if !baked.covered[i] {
                return 0.0;
            }
            let t = texel(baked, &shades, i);
            let sum: f64 = steps
                .iter()
                .map(|&x| {
                    srgb_difference(
                        t.paintbake(x.max(0.0)),
                        t.mtoon(mtoon_weight(
                            x,
                            fit.shading_toony_factor,
                            fit.shading_shift_factor,
                        )),
                    )
                })
                .sum();
            (sum / steps.len() as f64) as f32
        })
        .collect()
}

/// The error image as a heat map: black for no difference, through red and yellow to white
/// at `full` steps and beyond; unpainted texels dark blue.
pub fn error_heat_map(values: &[f32], covered: &[bool], full: f32) -> Vec<Vec4> {
    values
        .iter()
        .zip(covered)
        .map(|(&v, &c)| {
            if !c {
                return Vec4::new(0.0, 0.0, 0.05, 1.0);
            }
            let t = (v / full).clamp(0.0, 1.0) * 3.0;
            Vec4::new(
                t.min(1.0),
                (t - 1.0).clamp(0.0, 1.0),
                (t - 2.0).clamp(0.0, 1.0),
                1.0,
            )
        })
        .collect()
}

/// The part of `VRMC_materials_mtoon` 1.0 the fallback sets; the rest keeps the
/// specification's defaults (no rim, matcap or outline; giEqualizationFactor 0.9).
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct MtoonExtension {
    spec_version: &'static str,
    shade_color_factor: [f32; 3],
    /// A glTF textureInfo: `index` and `texCoord` (never mipLevels here).
    shade_multiply_texture: crate::extension::TextureRef,
    shading_toony_factor: f32,
    shading_shift_factor: f32,
}

/// Adds `VRMC_materials_mtoon` to material `index` of `json`: the lit level (already the
/// core `baseColorTexture`) as base, the darkest level's texture as `shadeMultiplyTexture`,
/// and the fitted factors. In `extensionsUsed` only: viewers without MToon show the core
/// material.
pub fn attach(json: &mut Value, index: usize, fit: &MtoonFit) -> crate::error::Result<()> {
    let material = &json["materials"][index];
    let extension: crate::extension::PaintedShading =
        serde_json::from_value(material["extensions"][crate::extension::EXTENSION].clone())
            .map_err(|e| {
                crate::error::Error::invalid("export", format!("material {index}: {e}"))
            })?;
    let darkest = &extension.shade_levels[0].texture;
    let value = MtoonExtension {
        spec_version: "1.0",
        shade_color_factor: [1.0, 1.0, 1.0],
        shade_multiply_texture: crate::extension::TextureRef {
            index: darkest.index,
            tex_coord: darkest.tex_coord,
            mip_levels: Vec::new(),
        },
        shading_toony_factor: fit.shading_toony_factor,
        shading_shift_factor: fit.shading_shift_factor,
    };
    let extensions = json["materials"][index]
        .as_object_mut()
        .expect("materials are objects")
        .entry("extensions")
        .or_insert_with(|| json!({}));
    extensions[VRMC_MATERIALS_MTOON] = crate::extension::to_clean_json(&value);
    super::edit::add_extension_used(json, VRMC_MATERIALS_MTOON);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exact_parameters_reproduce_two_levels() {
        for (d0, d1) in [(0.0, 1.0), (0.2, 0.9), (0.0, 0.5), (0.5, 1.0)] {
            let (t, k) = exact_parameters(d0, d1);
            for i in 0..=200 {
                let x = -1.0 + i as f32 / 100.0;
                let s = x.max(0.0);
                let paintbake = ((s - d0) / (d1 - d0)).clamp(0.0, 1.0);
                let w = mtoon_weight(x, t, k);
                assert!(
                    (w - paintbake).abs() < 1e-5,
                    "d {d0}..{d1}, n.l {x}: {w} vs {paintbake}"
                );
            }
        }
    }

    #[test]
    fn the_99th_percentile_is_a_sample() {
        let mut v: Vec<f64> = (1..=200).map(f64::from).collect();
        assert_eq!(mean_and_p99(&mut v), (100.5, 198.0));
    }
}
