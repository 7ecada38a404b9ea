//! Warps of the unit square onto shapes, shared by BSDFs, lights and cameras: each maps
//! uniform (and stratified) numbers to uniform (or cosine-weighted) points, with little
//! distortion so stratification carries over.

use std::f32::consts::PI;

use crate::math::trig::{sin_cos_small, sin_cos_turns};
use crate::simd::lanes::Real;

/// A uniform point on the unit disk (Shirley and Chiu's concentric map: its angle is within
/// ±π/4 of an axis, so the short polynomials serve).
#[inline(always)]
pub fn concentric_disk<F: Real>((u1, u2): (F, F)) -> (F, F) {
    let c = F::splat;
    let (a, b) = (c(2.0) * u1 - c(1.0), c(2.0) * u2 - c(1.0));
    let centre = a.eq(c(0.0)) & b.eq(c(0.0));
    // |a| > |b|: φ = π/4 (b/a); else φ = π/2 − π/4 (a/b), whose cos is sin(π/4 a/b).
    let wide = a.abs().gt(b.abs());
    let (s, co) = sin_cos_small(c(PI / 4.0) * (F::select(wide, b, a) / F::select(wide, a, b)));
    let x = F::select(wide, a * co, b * s);
    let y = F::select(wide, a * s, b * co);
    (F::select(centre, c(0.0), x), F::select(centre, c(0.0), y))
}

/// A uniform point in the regular `n`-gon (n >= 3) inscribed in the unit circle with a vertex
/// at angle `rotation` (radians): one of its n triangles by the first number (rescaled), then
/// a uniform point in that triangle.
#[inline]
pub fn regular_polygon((u1, u2): (f32, f32), n: u32, rotation: f32) -> (f32, f32) {
    let k = ((u1 * n as f32) as u32).min(n - 1);
    let u1 = (u1 * n as f32 - k as f32).clamp(0.0, 1.0);
    // The triangle's two outer vertices, their angles in turns.
    let turn = rotation * (0.5 / PI);
    let (s0, c0) = sin_cos_turns(turn + k as f32 / n as f32);
    let (s1, c1) = sin_cos_turns(turn + (k + 1) as f32 / n as f32);
    // Uniform in the triangle (centre, v_k, v_k+1): radial coordinate sqrt(u1).
    let r = u1.sqrt();
    let (w0, w1) = (r * (1.0 - u2), r * u2);
    (w0 * c0 + w1 * c1, w0 * s0 + w1 * s1)
}

/// A number u in [0, 1) to a point t in [0, 1] distributed as the piecewise-linear density
/// through `knots` (weights at evenly spaced points, >= 0, not all 0): the segment by its
/// share of the area (`cdf`, the running areas normalised to end at 1), then the inverse of
/// the segment's quadratic cumulative area. Monotone in u, so stratified numbers stay
/// stratified in time.
#[inline]
pub fn piecewise_linear(u: f32, knots: &[f32], cdf: &[f32]) -> f32 {
    let n = knots.len() - 1;
    let k = cdf.partition_point(|&c| c <= u).min(n - 1);
    let (c0, c1) = (if k == 0 { 0.0 } else { cdf[k - 1] }, cdf[k]);
    let r = if c1 > c0 { ((u - c0) / (c1 - c0)).clamp(0.0, 1.0) } else { 0.5 };
    // Within the segment the density goes from a to b: the fraction x with
    // (a x + (b − a) x² / 2) / ((a + b) / 2) = r.
    let (a, b) = (knots[k], knots[k + 1]);
    let x = if (b - a).abs() <= 1e-6 * (a + b) {
        r
    } else {
        let d = a * a + (b * b - a * a) * r;
        (d.max(0.0).sqrt() - a) / (b - a)
    };
    ((k as f32 + x.clamp(0.0, 1.0)) / n as f32).clamp(0.0, 1.0)
}

/// The cumulative areas of `knots`' segments, normalised to end at 1 (for `piecewise_linear`).
pub fn piecewise_linear_cdf(knots: &[f32]) -> Vec<f32> {
    let mut acc = 0.0f32;
    let mut c: Vec<f32> = knots
        .windows(2)
        .map(|w| {
            acc += 0.5 * (w[0] + w[1]);
            acc
        })
        .collect();
    for v in c.iter_mut() {
        *v /= acc;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Chi-square of `n` warped points over a grid of equal-area cells of the square [-1, 1]²
    /// restricted to the shape (`inside`), against uniform density.
    fn uniformity_p(warp: impl Fn((f32, f32)) -> (f32, f32), inside: impl Fn(f32, f32) -> bool) -> f64 {
        let g = 24usize;
        let cell = |x: f32, y: f32| {
            let (i, j) = (((x + 1.0) * 0.5 * g as f32) as usize, ((y + 1.0) * 0.5 * g as f32) as usize);
            i.min(g - 1) + g * j.min(g - 1)
        };
        // The expected share of each cell: the fraction of its area inside, by a fine grid.
        let mut area = vec![0f64; g * g];
        let f = 16;
        for i in 0..g * f {
            for j in 0..g * f {
                let (x, y) =
                    (-1.0 + (i as f32 + 0.5) * 2.0 / (g * f) as f32, -1.0 + (j as f32 + 0.5) * 2.0 / (g * f) as f32);
                if inside(x, y) {
                    area[cell(x, y)] += 1.0;
                }
            }
        }
        let total: f64 = area.iter().sum();
        let n = 400_000u64;
        let mut count = vec![0f64; g * g];
        let mut h = 3u64;
        for _ in 0..n {
            h = crate::render::sampler::mix64(h);
            let u = ((h >> 40) as f32 / 16_777_216.0, ((h >> 8) & 0xFF_FFFF) as f32 / 16_777_216.0);
            let (x, y) = warp(u);
            count[cell(x, y)] += 1.0;
        }
        let mut obs = Vec::new();
        let mut exp = Vec::new();
        for k in 0..g * g {
            // Cells mostly inside (edge cells' share is approximate at this resolution).
            if area[k] > 0.99 * (f * f) as f64 {
                obs.push(count[k]);
                exp.push(area[k] / total * n as f64);
            } else if area[k] == 0.0 {
                assert_eq!(count[k], 0.0, "a point outside the shape");
            }
        }
        // Renormalised to the kept cells.
        let (so, se): (f64, f64) = (obs.iter().sum(), exp.iter().sum());
        let exp: Vec<f64> = exp.iter().map(|e| e * so / se).collect();
        crate::render::stats::chi2_p_value(&obs, &exp)
    }

    #[test]
    fn the_shutter_curve_warp_follows_its_density() {
        // Chi-square of 200,000 times in 40 bins against the curve's exact bin areas.
        for knots in [vec![1.0f32, 1.0], vec![0.0, 1.0, 0.2, 0.7], vec![1.0, 0.0], vec![0.5, 3.0, 0.0, 0.0, 1.0]] {
            let cdf = piecewise_linear_cdf(&knots);
            let n = knots.len() - 1;
            let dens = |t: f64| {
                let x = t * n as f64;
                let k = (x as usize).min(n - 1);
                let f = x - k as f64;
                knots[k] as f64 * (1.0 - f) + knots[k + 1] as f64 * f
            };
            let bins = 40usize;
            let total: f64 = (0..4000).map(|i| dens((i as f64 + 0.5) / 4000.0)).sum::<f64>() / 4000.0;
            let exp_share: Vec<f64> = (0..bins)
                .map(|b| {
                    (0..100).map(|j| dens((b as f64 + (j as f64 + 0.5) / 100.0) / bins as f64)).sum::<f64>()
                        / 100.0
                        / bins as f64
                        / total
                })
                .collect();
            let mut count = vec![0.0f64; bins];
            let samples = 200_000;
            let mut h = 3u64;
            let mut last = -1.0f32;
            for i in 0..samples {
                h = crate::render::sampler::mix64(h);
                let t = piecewise_linear((h >> 40) as f32 / 16_777_216.0, &knots, &cdf);
                assert!((0.0..=1.0).contains(&t));
                count[((t * bins as f32) as usize).min(bins - 1)] += 1.0;
                // Monotone: an increasing u gives an increasing t.
                let tm = piecewise_linear(i as f32 / samples as f32, &knots, &cdf);
                assert!(tm >= last - 1e-6, "{knots:?}: not monotone at {i}");
                last = tm;
            }
            let exp: Vec<f64> = exp_share.iter().map(|e| e * samples as f64).collect();
            let p = crate::render::stats::chi2_p_value(&count, &exp);
            assert!(p > 0.001, "{knots:?}: p = {p}");
        }
    }

    #[test]
    fn the_disk_and_polygon_warps_are_uniform() {
        let p = uniformity_p(concentric_disk, |x, y| x * x + y * y <= 1.0);
        assert!(p > 0.001, "disk: p = {p}");
        for (n, rot) in [(5u32, 0.3f32), (6, 0.0)] {
            let verts: Vec<(f32, f32)> =
                (0..n).map(|k| (rot + 2.0 * PI * k as f32 / n as f32).sin_cos()).map(|(s, c)| (c, s)).collect();
            let inside = |x: f32, y: f32| {
                (0..n as usize).all(|k| {
                    let (a, b) = (verts[k], verts[(k + 1) % n as usize]);
                    (b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0) >= 0.0
                })
            };
            let p = uniformity_p(|u| regular_polygon(u, n, rot), inside);
            assert!(p > 0.001, "{n}-gon: p = {p}");
        }
    }
}
