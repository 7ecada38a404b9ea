//! sin and cos for sampling routines, as short polynomials on a reduced argument. libm's
//! `sincosf` was 3.7% of a Cornell-box sample (one call per diffuse bounce, `perf record`),
//! the polynomials cost a dozen multiply-adds without a call; their error (< 4e-7 absolute)
//! is below the f32 rounding of the directions they build.

use std::f32::consts::FRAC_PI_4;

/// (sin, cos) of x for |x| <= π/4: Taylor polynomials to x^7 and x^8 (truncation error
/// < 3e-7 and < 3e-8 there).
#[inline]
pub fn sin_cos_small(x: f32) -> (f32, f32) {
    let x2 = x * x;
    let s = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0))));
    let c = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0))));
    (s, c)
}

/// (sin, cos) of 2π·u, for any finite u (in turns; sampling passes u in [0, 1)).
#[inline]
pub fn sin_cos_turns(u: f32) -> (f32, f32) {
    // Nearest quarter turn q, remainder within ±1/8 turn (±π/4). Rounded by a truncating
    // conversion: `f32::round` is a libm call on baseline x86-64 (no SSE4.1), which
    // showed in profiles of the moving camera; ties may go either way, the polynomials
    // are accurate a little past π/4.
    let x = u * 4.0;
    let q = (x + 0.5f32.copysign(x)) as i64 as f32;
    let r = u - q * 0.25;
    let (s, c) = sin_cos_small(r * (8.0 * FRAC_PI_4));
    match (q as i64).rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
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
