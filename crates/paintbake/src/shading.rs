//! The lighting model (paper section 4.1.1; SPEC "Semantics", Lighting), shared by the CPU
//! reference renderer and mirrored line for line by the runtime shaders in `shaders/`.
//!
//! s = I_a + Σ att · (I_d max(n·l, 0) + I_s max(r·v, 0)^e), with att = 1/(c0 + c1 d + c2 d²)
//! for point and spot lights (directional lights have no distance: att = 1), r the
//! reflection of l about n, and e the shininess exponent. The paper writes (r·l)^e; with r
//! the reflected light vector the standard (Phong) term is (r·v)^e, which SPEC adopts.
//! Spot lights fade between their inner and outer cone like KHR_lights_punctual's
//! recommended falloff (squared linear ramp in the cosine), so engines that read the
//! exported lights show the same cones. The shade value s then picks the two shade levels
//! that bracket it (eq. 1-2), per channel or once on the mean of s ("luminance").

use glam::Vec3;

use crate::scene::{BlendMode, LightSpec, LightType};

/// The kind of a light, with its cone for spots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightKind {
    Point,
    Directional,
    /// Cosines of the inner and outer cone half-angles.
    Spot {
        cos_inner: f32,
        cos_outer: f32,
    },
}

/// A light in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    pub position: Vec3,
    /// Unit direction the light travels (directional and spot).
    pub direction: Vec3,
    /// I_d, already multiplied by the intensity.
    pub diffuse: Vec3,
    /// I_s, already multiplied by the intensity.
    pub specular: Vec3,
    /// c0, c1, c2.
    pub attenuation: [f32; 3],
}

/// Everything that lights a scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Lighting {
    /// I_a.
    pub ambient: Vec3,
    pub lights: Vec<Light>,
}

impl Light {
    /// A light from a validated scene-file entry.
    pub fn from_spec(spec: &LightSpec) -> Self {
        let diffuse = Vec3::from(spec.color) * spec.intensity;
        let specular = Vec3::from(spec.specular.unwrap_or(spec.color)) * spec.intensity;
        let direction = spec
            .direction
            .map(|d| Vec3::from(d).normalize())
            .unwrap_or(-Vec3::Y);
        let kind = match spec.kind {
            LightType::Point => LightKind::Point,
            LightType::Directional => LightKind::Directional,
            LightType::Spot => {
                let [inner, outer] = spec.cone_deg.unwrap_or([20.0, 30.0]);
                LightKind::Spot {
                    cos_inner: inner.to_radians().cos(),
                    cos_outer: outer.to_radians().cos(),
                }
            }
        };
        Light {
            kind,
            position: spec.position.map(Vec3::from).unwrap_or(Vec3::ZERO),
            direction,
            diffuse,
            specular,
            attenuation: spec.attenuation,
        }
    }

    /// The unit vector from `p` towards the light and the attenuation there (the spot
    /// cone included).
    pub fn incidence(&self, p: Vec3) -> (Vec3, f32) {
        if self.kind == LightKind::Directional {
            return (-self.direction, 1.0);
        }
        let to_light = self.position - p;
        let d = to_light.length();
        let l = if d > 0.0 {
            to_light / d
        } else {
            -self.direction
        };
        let [c0, c1, c2] = self.attenuation;
        let mut att = 1.0 / (c0 + c1 * d + c2 * d * d);
        if let LightKind::Spot {
            cos_inner,
            cos_outer,
        } = self.kind
        {
            let cd = self.direction.dot(-l);
            let ramp = ((cd - cos_outer) / (cos_inner - cos_outer).max(1e-4)).clamp(0.0, 1.0);
            att *= ramp * ramp;
        }
        (l, att)
    }
}

/// The shade value s at point `p` with unit normal `n`, seen from `eye`, with specular
/// exponent `exponent`.
pub fn shade_value(lighting: &Lighting, p: Vec3, n: Vec3, eye: Vec3, exponent: f32) -> Vec3 {
    let v = (eye - p).normalize_or_zero();
    let mut s = lighting.ambient;
    for light in &lighting.lights {
        let (l, att) = light.incidence(p);
        let n_dot_l = n.dot(l);
        let diffuse = n_dot_l.max(0.0);
        // No highlight on the side facing away from the light.
        let specular = if n_dot_l > 0.0 {
            let r = 2.0 * n_dot_l * n - l;
            r.dot(v).max(0.0).powf(exponent)
        } else {
            0.0
        };
        s += att * (light.diffuse * diffuse + light.specular * specular);
    }
    s
}

/// The bracketing pair for shade `x` among sorted `levels` and the weight of the upper
/// one (eq. 1-2), clamped to the end levels outside their range.
pub fn bracket(levels: &[f32], x: f32) -> (usize, usize, f32) {
    let last = levels.len() - 1;
    if x <= levels[0] || last == 0 {
        return (0, 0, 0.0);
    }
    if x >= levels[last] {
        return (last, last, 0.0);
    }
    let upper = levels.partition_point(|&d| d < x).clamp(1, last);
    let (d0, d1) = (levels[upper - 1], levels[upper]);
    (upper - 1, upper, (x - d0) / (d1 - d0))
}

/// The colour for shade value `s` from per-level colours `samples` (same order as
/// `levels`): per channel, or with one bracket for the mean of s.
pub fn blend_levels(levels: &[f32], samples: &[Vec3], s: Vec3, mode: BlendMode) -> Vec3 {
    let lerp_channel = |x: f32, channel: usize| {
        let (i, j, w) = bracket(levels, x);
        samples[i][channel] * (1.0 - w) + samples[j][channel] * w
    };
    match mode {
        BlendMode::PerChannel => Vec3::new(
            lerp_channel(s.x, 0),
            lerp_channel(s.y, 1),
            lerp_channel(s.z, 2),
        ),
        BlendMode::Luminance => {
            let x = (s.x + s.y + s.z) / 3.0;
            let (i, j, w) = bracket(levels, x);
            samples[i].lerp(samples[j], w)
        }
    }
}

/// The view-dependent fade w_v of a view painting with eye `painting_eye` and at point
/// `painting_at`, seen from `eye` (paper eq. 3-4, with eq. 4's "d > 0" read as d > d_m as
/// SPEC says): 0 up to the cutoff d_m, then ((d - d_m) / (1 - d_m))^f.
pub fn view_weight(
    painting_eye: Vec3,
    painting_at: Vec3,
    cutoff: f32,
    falloff: f32,
    eye: Vec3,
) -> f32 {
    let d = (painting_eye - painting_at)
        .normalize_or_zero()
        .dot((eye - painting_at).normalize_or_zero());
    if d > cutoff {
        ((d - cutoff) / (1.0 - cutoff)).powf(falloff)
    } else {
        0.0
    }
}

/// Combines the base colour with view-painting contributions (weight w_k = w_v × mask,
/// colour c_k) as paper 4.1.2 says: the contributions are normalised when they sum to one
/// or more, and the base coat fills in the rest when they sum to less.
pub fn combine_views(base: Vec3, contributions: impl IntoIterator<Item = (f32, Vec3)>) -> Vec3 {
    let (weight, sum) = contributions
        .into_iter()
        .fold((0.0, Vec3::ZERO), |(w, s), (wk, ck)| (w + wk, s + ck * wk));
    if weight >= 1.0 {
        sum / weight
    } else {
        sum + base * (1.0 - weight)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_weight_follows_equation_4() {
        let (eye, at) = (Vec3::new(0.0, 0.0, 2.0), Vec3::ZERO);
        // Seen from the painting's own eye (any distance): d = 1, weight 1.
        assert!((view_weight(eye, at, 0.9, 4.0, eye * 3.0) - 1.0).abs() < 1e-6);
        for degrees in [5.0f32, 10.0, 20.0] {
            let r = degrees.to_radians();
            let from = Vec3::new(r.sin(), 0.0, r.cos()) * 2.0;
            let d = r.cos();
            let want = if d > 0.9 {
                ((d - 0.9) / 0.1).powf(4.0)
            } else {
                0.0
            };
            assert!((view_weight(eye, at, 0.9, 4.0, from) - want).abs() < 1e-5);
        }
        // Beyond the cutoff angle (acos 0.9 ≈ 25.8°) nothing.
        let far = Vec3::new(30f32.to_radians().sin(), 0.0, 30f32.to_radians().cos());
        assert_eq!(view_weight(eye, at, 0.9, 4.0, far), 0.0);
    }

    #[test]
    fn view_contributions_normalise_or_let_the_base_fill_in() {
        let base = Vec3::splat(1.0);
        let red = Vec3::X;
        assert_eq!(combine_views(base, []), base);
        let half = combine_views(base, [(0.5, red)]);
        assert!((half - Vec3::new(1.0, 0.5, 0.5)).length() < 1e-6);
        let over = combine_views(base, [(1.0, red), (1.0, Vec3::Y)]);
        assert!((over - Vec3::new(0.5, 0.5, 0.0)).length() < 1e-6);
    }

    fn directional(direction: Vec3) -> Light {
        Light {
            kind: LightKind::Directional,
            position: Vec3::ZERO,
            direction: direction.normalize(),
            diffuse: Vec3::ONE,
            specular: Vec3::ZERO,
            attenuation: [1.0, 0.0, 0.0],
        }
    }

    #[test]
    fn lambert_and_ambient() {
        let lighting = Lighting {
            ambient: Vec3::splat(0.1),
            lights: vec![directional(Vec3::new(0.0, -1.0, -1.0))],
        };
        let s = shade_value(&lighting, Vec3::ZERO, Vec3::Y, Vec3::Z * 5.0, 32.0);
        assert!((s - Vec3::splat(0.1 + std::f32::consts::FRAC_1_SQRT_2)).length() < 1e-6);
        let behind = shade_value(&lighting, Vec3::ZERO, -Vec3::Y, Vec3::Z * 5.0, 32.0);
        assert_eq!(behind, Vec3::splat(0.1));
    }

    #[test]
    fn attenuation_follows_the_quadratic() {
        let light = Light {
            kind: LightKind::Point,
            position: Vec3::new(0.0, 2.0, 0.0),
            direction: -Vec3::Y,
            diffuse: Vec3::ONE,
            specular: Vec3::ZERO,
            attenuation: [1.0, 0.5, 0.25],
        };
        let (_, att) = light.incidence(Vec3::ZERO);
        assert!((att - 1.0 / (1.0 + 1.0 + 1.0)).abs() < 1e-6);
    }

    #[test]
    fn spot_cones_fade_between_inner_and_outer() {
        let spot = Light {
            kind: LightKind::Spot {
                cos_inner: 20f32.to_radians().cos(),
                cos_outer: 30f32.to_radians().cos(),
            },
            position: Vec3::new(0.0, 1.0, 0.0),
            direction: -Vec3::Y,
            diffuse: Vec3::ONE,
            specular: Vec3::ZERO,
            attenuation: [1.0, 0.0, 0.0],
        };
        let at_angle = |deg: f32| {
            spot.incidence(Vec3::new(deg.to_radians().tan(), 0.0, 0.0))
                .1
        };
        assert!((at_angle(10.0) - 1.0).abs() < 1e-6);
        assert_eq!(at_angle(35.0), 0.0);
        let mid = at_angle(25.0);
        let expected = ((25f32.to_radians().cos() - 30f32.to_radians().cos())
            / (20f32.to_radians().cos() - 30f32.to_radians().cos()))
        .powi(2);
        assert!((mid - expected).abs() < 1e-5);
    }

    #[test]
    fn brackets_clamp_and_lerp() {
        let levels = [0.0, 0.5, 1.0];
        assert_eq!(bracket(&levels, -1.0), (0, 0, 0.0));
        assert_eq!(bracket(&levels, 2.0), (2, 2, 0.0));
        let (i, j, w) = bracket(&levels, 0.75);
        assert_eq!((i, j), (1, 2));
        assert!((w - 0.5).abs() < 1e-6);
        assert_eq!(bracket(&[0.3], 0.9), (0, 0, 0.0));
        let samples = [Vec3::ZERO, Vec3::splat(0.5), Vec3::ONE];
        let per_channel = blend_levels(
            &levels,
            &samples,
            Vec3::new(0.25, 0.75, 2.0),
            BlendMode::PerChannel,
        );
        assert!((per_channel - Vec3::new(0.25, 0.75, 1.0)).length() < 1e-6);
        let luminance = blend_levels(
            &levels,
            &samples,
            Vec3::new(0.25, 0.75, 0.5),
            BlendMode::Luminance,
        );
        assert!((luminance - Vec3::splat(0.5)).length() < 1e-6);
    }
}
