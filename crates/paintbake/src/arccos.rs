//! The arc cosine of the automatic mask's angle (paper 4.4.2), eight at a time.
//!
//! The bake takes one arc cosine per texel sample and painting ([`crate::visibility`]).
//! The platform's `acosf` is a call that cannot be vectorised, and its last bit differs
//! between C libraries (glibc 2.36 rounds 0.25% of the inputs in [-1, 1] away from the
//! nearest float). This one is computed in double precision and rounded once: of all
//! 2,130,706,434 floats in [-1, 1], 16 differ by one unit in the last place from the
//! double-precision `acos` rounded to a float, and none by more (checked exhaustively
//! with `scripts/fit_arccos.py`, which also made the coefficients). Being ordinary
//! arithmetic, it gives the same bits on every machine, lane by lane or alone.

/// `(asin(√z)/√z − 1)/z` on z ∈ [0, ¼], lowest power first: a least-squares fit on 600
/// Chebyshev nodes against 40-digit arithmetic, relative error 2e-13 in asin
/// (`scripts/fit_arccos.py`).
const ASIN_SERIES: [f64; 9] = [
    0.16666666666743427,
    0.07499999950943492,
    0.04464290858603516,
    0.030379877039151786,
    0.022413496902485223,
    0.01689341775530281,
    0.016908125282558674,
    0.0009586190219687017,
    0.02845606389146643,
];

/// The arc cosine of `x` in radians ([`arccos_lanes`] at one lane); NaN outside [-1, 1].
#[inline(always)]
pub fn arccos(x: f32) -> f32 {
    arccos_lanes(&[x])[0]
}

/// The arc cosines of `N` values, with the same operations in every lane, so that the
/// compiler may compute them with vector instructions: asin of the argument reduced to
/// [0, ½] (acos x = π/2 − asin x for |x| ≤ ½, and 2 asin √((1 − |x|)/2) or π minus it
/// beyond), with its series in double precision.
#[inline(always)]
pub fn arccos_lanes<const N: usize>(x: &[f32; N]) -> [f32; N] {
    let mut out = [0f32; N];
    for i in 0..N {
        let x = x[i] as f64;
        let a = x.abs();
        let near_zero = a <= 0.5;
        let z = if near_zero { x * x } else { (1.0 - a) * 0.5 };
        let t = if near_zero { x } else { z.sqrt() };
        let mut series = ASIN_SERIES[ASIN_SERIES.len() - 1];
        for c in ASIN_SERIES[..ASIN_SERIES.len() - 1].iter().rev() {
            series = series * z + c;
        }
        let asin = t + t * z * series;
        let half_pi = std::f64::consts::FRAC_PI_2;
        let angle = if near_zero {
            half_pi - asin
        } else if x > 0.0 {
            2.0 * asin
        } else {
            std::f64::consts::PI - 2.0 * asin
        };
        // (1 - a) of a value beyond 1 is negative, and its root NaN, as acos's is.
        out[i] = angle as f32;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Units in the last place between two floats of the same sign.
    fn ulps(a: f32, b: f32) -> u32 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32
    }

    #[test]
    fn arccos_is_the_rounded_double_arccos_within_one_unit() {
        // Every 97th float of [-1, 1] (22 million), both signs: at most a unit off the
        // double-precision acos rounded once, and that rarely (the exhaustive check
        // found 16 in all 2.1 billion).
        let one = 1f32.to_bits();
        let (mut differ, mut count) = (0, 0);
        for sign in [0, 1u32 << 31] {
            for bits in (0..=one).step_by(97) {
                let x = f32::from_bits(bits | sign);
                let exact = (x as f64).acos() as f32;
                let ours = arccos(x);
                assert!(ulps(ours, exact) <= 1, "acos({x}) = {ours}, not {exact}");
                differ += (ours != exact) as u32;
                count += 1;
            }
        }
        assert!(
            count > 20_000_000 && differ <= 2,
            "{differ} of {count} differ"
        );
    }

    #[test]
    fn arccos_keeps_the_ends_and_refuses_what_is_beyond_them() {
        assert_eq!(arccos(1.0), 0.0);
        assert_eq!(arccos(-1.0), std::f32::consts::PI);
        assert_eq!(arccos(0.0), std::f32::consts::FRAC_PI_2);
        assert_eq!(arccos(-0.0), std::f32::consts::FRAC_PI_2);
        for x in [0.5f32, -0.5, f32::from_bits(0.5f32.to_bits() + 1)] {
            assert_eq!(arccos(x), (x as f64).acos() as f32, "{x}");
        }
        for x in [1.0000001f32, -1.5, f32::NAN, f32::INFINITY] {
            assert!(arccos(x).is_nan(), "{x}");
        }
    }

    #[test]
    fn lanes_are_each_values_arccos_to_the_bit() {
        let values: [f32; 8] = [-1.0, -0.73, -0.5, -0.1, 0.0, 0.49, 0.51, 0.999];
        let lanes = arccos_lanes(&values);
        for (x, lane) in values.iter().zip(lanes) {
            assert_eq!(lane.to_bits(), arccos(*x).to_bits());
        }
    }
}
