//! sin and cos for sampling routines, as short polynomials on a reduced argument, generic
//! over the lane type (`simd::lanes`) so the path tracer's lanes compute them as one lane
//! does, with no libm call; their error (< 4e-7 absolute) is below the f32 rounding of the
//! directions they build.

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};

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

/// atan2(y, x) / 2π, in turns in [-1/2, 1/2] (0 for (0, 0)): the octant reduced to
/// [0, 1], then SLEEF's `atanf` polynomial (a few ULPs).
#[inline(always)]
pub fn atan2_turns<F: Real>(y: F, x: F) -> F {
    let c = F::splat;
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay.gt(ax);
    let (num, den) = (F::select(swap, ax, ay), F::select(swap, ay, ax));
    // 0 / 0 (the origin) is taken as 0.
    let a = F::select(den.eq(c(0.0)), c(0.0), num / den);
    let s = a * a;
    let mut t = c(0.002_823_639);
    for k in [-0.015_956_903, 0.042_504_99, -0.074_890_09, 0.106_347_93, -0.142_027_36, 0.199_926_96, -0.333_331_02] {
        t = t * s + c(k);
    }
    let r = a + a * s * t;
    // Back through the octant: π/2 - r where y and x were swapped, π - r where x < 0.
    let r = F::select(swap, c(FRAC_PI_2) - r, r);
    let r = F::select(x.lt(c(0.0)), c(PI) - r, r);
    r.copysign(y) * c(0.5 / PI)
}

/// acos(x) / π for x in [-1, 1], in [0, 1]: SLEEF's `asinf` polynomial on |x| < 1/2, and
/// acos(x) = 2 asin(sqrt((1 - x) / 2)) beyond (a few ULPs).
#[inline(always)]
pub fn acos_over_pi<F: Real>(x: F) -> F {
    let c = F::splat;
    let ax = x.abs();
    let small = ax.lt(c(0.5));
    let x2 = F::select(small, ax * ax, (c(1.0) - ax) * c(0.5));
    let xx = F::select(small, ax, x2.sqrt());
    let mut u = c(0.041_974_55);
    for k in [0.024_240_46, 0.045_474_24, 0.074_950_29, 0.166_667_73] {
        u = u * x2 + c(k);
    }
    // asin(xx).
    let u = u * x2 * xx + xx;
    let near = c(FRAC_PI_2) - u.copysign(x);
    let far = F::select(x.lt(c(0.0)), c(PI) - c(2.0) * u, c(2.0) * u);
    F::select(small, near, far) * c(1.0 / PI)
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

    #[test]
    fn atan2_and_acos_match_libm_to_a_few_ulps() {
        let (mut worst_a, mut worst_c) = (0.0f64, 0.0f64);
        for i in 0..=400_000 {
            let phi = (i as f64 / 400_000.0 - 0.5) * 2.0 * std::f64::consts::PI;
            for r in [1.0f64, 3.7e-3, 250.0] {
                let (y, x) = ((r * phi.sin()) as f32, (r * phi.cos()) as f32);
                let want = (y as f64).atan2(x as f64) / (2.0 * std::f64::consts::PI);
                worst_a = worst_a.max((atan2_turns(y, x) as f64 - want).abs());
            }
            let x = (i as f64 / 200_000.0 - 1.0) as f32;
            let want = (x as f64).acos() / std::f64::consts::PI;
            worst_c = worst_c.max((acos_over_pi(x) as f64 - want).abs());
        }
        assert!(worst_a < 2e-7, "atan2: {worst_a}");
        assert!(worst_c < 2e-7, "acos: {worst_c}");
        assert_eq!(atan2_turns(0.0f32, 0.0), 0.0);
        assert_eq!(acos_over_pi(1.0f32), 0.0);
        assert!((acos_over_pi(-1.0f32) - 1.0).abs() < 1e-7);
        assert_eq!(atan2_turns(0.0f32, -1.0), 0.5);
    }
}
