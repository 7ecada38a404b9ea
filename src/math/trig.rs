//! sin and cos for sampling routines, as short polynomials on a reduced argument, generic
//! over the lane type (`simd::lanes`) so the path tracer's lanes compute them as one lane
//! does, with no libm call; their error (< 4e-7 absolute) is below the f32 rounding of the
//! directions they build.

use std::f32::consts::FRAC_PI_4;

use crate::simd::lanes::Real;

/// (sin, cos) of x for |x| <= π/4: Taylor polynomials to x^7 and x^8 (truncation error
/// < 3e-7 and < 3e-8 there).
#[inline(always)]
pub fn sin_cos_small<F: Real>(x: F) -> (F, F) {
    let c = F::splat;
    let x2 = x * x;
    let s = x * (c(1.0) + x2 * (c(-1.0 / 6.0) + x2 * (c(1.0 / 120.0) + x2 * c(-1.0 / 5040.0))));
    let co = c(1.0) + x2 * (c(-0.5) + x2 * (c(1.0 / 24.0) + x2 * (c(-1.0 / 720.0) + x2 * c(1.0 / 40320.0))));
    (s, co)
}

/// (sin, cos) of 2π·u, for |u| below 2²⁹ (in turns; sampling passes u in [0, 1)).
#[inline(always)]
pub fn sin_cos_turns<F: Real>(u: F) -> (F, F) {
    let c = F::splat;
    // Nearest quarter turn q, remainder within ±1/8 turn (±π/4). Rounded by a truncating
    // conversion (`f32::round` is a libm call on baseline x86-64); ties may go either way,
    // the polynomials are accurate a little past π/4.
    let x = u * c(4.0);
    let q = (x + c(0.5).copysign(x)).trunc();
    let r = u - q * c(0.25);
    let (s, co) = sin_cos_small(r * c(8.0 * FRAC_PI_4));
    // The quarter q mod 4 (exact: q is an integer well inside f32's): (s, c), (c, -s),
    // (-s, -c), (-c, s).
    let k = q - (q * c(0.25)).floor() * c(4.0);
    let odd = k.eq(c(1.0)) | k.eq(c(3.0));
    let (sin, cos) = (F::select(odd, co, s), F::select(odd, s, co));
    let sin = F::select(k.ge(c(2.0)), -sin, sin);
    let cos = F::select(k.eq(c(1.0)) | k.eq(c(2.0)), -cos, cos);
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn match_libm_to_4e_7() {
        let mut worst = 0.0f32;
        for i in 0..=200_000 {
            let u = i as f32 / 200_000.0;
            let (s, c) = sin_cos_turns(u);
            let (es, ec) =
                ((2.0 * std::f64::consts::PI * u as f64).sin(), (2.0 * std::f64::consts::PI * u as f64).cos());
            worst = worst.max((s as f64 - es).abs() as f32).max((c as f64 - ec).abs() as f32);
            let x = (u - 0.5) * 2.0 * FRAC_PI_4;
            let (s, c) = sin_cos_small(x);
            worst =
                worst.max((s as f64 - (x as f64).sin()).abs() as f32).max((c as f64 - (x as f64).cos()).abs() as f32);
        }
        assert!(worst < 4e-7, "{worst}");
        assert_eq!(sin_cos_turns(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_turns(-0.75).0.signum(), 1.0);
    }
}
