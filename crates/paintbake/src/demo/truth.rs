//! The demo's procedural truth: what the paintings show and the accuracy tests compare
//! with, at any surface point and shade value.

use std::f32::consts::TAU;

use glam::Vec3;

use super::*;

/// The procedural lit colour at a surface point, linear RGB in [0,1]: smooth bands with
/// detail down to [`DETAIL_PERIOD`].
pub fn lit_colour(p: Vec3) -> Vec3 {
    let k = TAU / DETAIL_PERIOD;
    let fine = (k * p.x).sin() * (k * p.y).sin() * (k * p.z).cos();
    let bands = (TAU * p.y / 0.25 + 3.0 * (p.x + p.z)).sin();
    let swirl = (TAU * (p.x * 2.0 - p.z * 3.0 + p.y)).sin();
    let g = (0.5 + 0.25 * bands + 0.15 * fine + 0.1 * swirl).clamp(0.0, 1.0);
    let warm = Vec3::new(0.80, 0.36, 0.16);
    let cool = Vec3::new(0.16, 0.46, 0.72);
    warm.lerp(cool, g)
}

/// The procedural surface colour at shade value `shade` (the demo's paintings at 0, 0.5
/// and 1 are this at those values): dark is a cool, deep version of the lit colour.
pub fn surface_colour(p: Vec3, shade: f32) -> Vec3 {
    shaded_colour(lit_colour(p), shade)
}

/// [`surface_colour`] at every one of the demo's [`SHADES`], from one evaluation of the
/// lit colour: a view's paintings are rendered together, and evaluating the lit colour
/// once per shade value was about a third of the time spent writing the demo scene.
pub fn surface_colours(p: Vec3) -> [Vec3; SHADES.len()] {
    let lit = lit_colour(p);
    SHADES.map(|shade| shaded_colour(lit, shade))
}

/// The surface colour at shade value `shade` of a point whose lit colour is `lit`.
fn shaded_colour(lit: Vec3, shade: f32) -> Vec3 {
    let dark = lit * 0.12 + Vec3::new(0.01, 0.012, 0.04);
    let half = lit * 0.45 + Vec3::new(0.02, 0.015, 0.03);
    if shade <= 0.5 {
        dark.lerp(half, shade / 0.5)
    } else {
        half.lerp(lit, (shade - 0.5) / 0.5)
    }
}

/// The hand-painted far colour at shade value `shade`: what the artist paints for the
/// vase seen from afar (paper Figure 2): the broad bands only, in a simplified, warmer
/// palette that no down-sampling of the near paintings would produce.
pub fn far_colour(p: Vec3, shade: f32) -> Vec3 {
    let bands = 0.5 + 0.5 * (TAU * p.y / 0.25).sin();
    let lit = Vec3::new(0.92, 0.78, 0.30).lerp(Vec3::new(0.55, 0.25, 0.45), bands);
    let dark = lit * 0.15 + Vec3::new(0.02, 0.01, 0.03);
    dark.lerp(lit, shade.clamp(0.0, 1.0))
}

/// The side pattern's mask at a surface point: round dots on a grid in height and angle
/// around the vase's axis (1 inside a dot, a soft edge, 0 between dots).
pub fn pattern_mask(p: Vec3) -> f32 {
    let cell = 0.08;
    let u = p.z.atan2(p.x) * 0.25 / cell;
    let v = p.y / cell;
    let (du, dv) = (u - u.round(), v - v.round());
    let distance = (du * du + dv * dv).sqrt() * cell;
    ((0.026 - distance) / 0.006).clamp(0.0, 1.0)
}

/// The side pattern's colour at shade value `shade`: gold.
pub fn pattern_colour(shade: f32) -> Vec3 {
    Vec3::new(0.10, 0.07, 0.01).lerp(Vec3::new(0.95, 0.72, 0.12), shade.clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_colours_of_every_shade_are_each_shades_colour_bit_for_bit() {
        // The demo's paintings are rendered through `surface_colours`, the accuracy tests
        // compare with `surface_colour`: they must be the same truth, to the bit.
        for i in 0..500 {
            let t = i as f32;
            let p = Vec3::new((t * 0.37).sin(), t * 0.0031 - 0.4, (t * 0.91).cos() * 0.7);
            for (colour, &shade) in surface_colours(p).iter().zip(&SHADES) {
                assert_eq!(
                    colour.to_array().map(f32::to_bits),
                    surface_colour(p, shade).to_array().map(f32::to_bits),
                    "{p} at shade {shade}"
                );
            }
        }
    }
}
