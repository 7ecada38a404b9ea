//! The filters against their definitions, at every size and on every path.

use super::bilateral_u8::bilateral_u8_planar_on;
use super::fastexp::*;
use super::kernel::disc;
use super::*;
use crate::post::{ImageU8, reflect101};
use crate::simd::Level;

/// Pseudo-random test images (a fixed LCG), of any size.
fn noise(w: usize, h: usize, c: usize, seed: u32) -> Vec<u8> {
    let mut x = seed;
    (0..w * h * c)
        .map(|_| {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (x >> 24) as u8
        })
        .collect()
}

/// The bilateral filter straight from its definition, in f64.
fn bilateral_direct(img: &[f32], w: usize, h: usize, c: usize, d: i32, sc: f64, ss: f64) -> Vec<f64> {
    let (_, win) = disc(d, ss);
    let mut out = vec![0f64; w * h * c];
    for y in 0..h {
        for x in 0..w {
            let (mut num, mut den) = ([0f64; 3], 0f64);
            for &(dy, dx, _) in &win {
                let (qy, qx) = (reflect101(y as isize + dy, h), reflect101(x as isize + dx, w));
                let dist: f64 =
                    (0..c).map(|k| (img[(qy * w + qx) * c + k] - img[(y * w + x) * c + k]).abs() as f64).sum();
                let wt =
                    (-((dy * dy + dx * dx) as f64) / (2.0 * ss * ss)).exp() * (-dist * dist / (2.0 * sc * sc)).exp();
                for k in 0..c {
                    num[k] += wt * img[(qy * w + qx) * c + k] as f64;
                }
                den += wt;
            }
            for k in 0..c {
                out[(y * w + x) * c + k] = num[k] / den;
            }
        }
    }
    out
}

#[test]
fn fast_filter_paths_match_their_definitions_at_every_size() {
    // Sizes around the bands (64 and 128 rows), the window (radius 4, 6) and single pixels.
    // (300, 5): more than one 256-pixel segment of the fused RGB float path. Grey float
    // bilateral: widths < 16 take its per-pixel path, 16..32 its portable 16-pixel blocks,
    // 70 and 300 its AVX-512 blocks where the CPU has them (with an overlapping last block);
    // the 8-bit RGB bilateral's AVX-512 blocks from width 16 (20: overlapping).
    for &(w, h) in &[(1, 1), (1, 7), (7, 1), (2, 3), (5, 9), (13, 66), (16, 1), (20, 9), (70, 130), (3, 129), (300, 5)]
    {
        for c in [1, 3] {
            let img = ImageU8 { width: w, height: h, channels: c, data: noise(w, h, c, (w * 31 + h) as u32) };
            let f = img.to_f32();
            let b = bilateral_f32(&f, 9, 25.0, 3.0);
            let want = bilateral_direct(&f.data, w, h, c, 9, 25.0, 3.0);
            let err = b.data.iter().zip(&want).fold(0f64, |m, (a, b)| m.max((*a as f64 - b).abs()));
            assert!(err < 2e-3, "bilateral f32 {w}x{h}x{c}: {err}");
            // The special paths give the general joint loop's bits (a copy as the guide);
            // for grey, the joint path is the same blocked loop reading values and guide apart.
            let general = joint_bilateral(&f, &f.clone(), 9, 25.0, 3.0, None);
            assert!(b.data.iter().zip(&general.data).all(|(a, b)| a.to_bits() == b.to_bits()), "{w}x{h}x{c}");
            // The dispatched path (AVX-512's where the CPU has it) and the portable one each
            // round the exact filter's value; the AVX2 compilation gives the portable bytes.
            let (r8, win) = disc(9, 3.0);
            let cc8 = -0.5 / (25.0 * 25.0);
            let portable = bilateral_u8_planar_on(&img, r8, &win, cc8, Level::Portable);
            if crate::simd::level() >= Level::Avx2 {
                assert_eq!(bilateral_u8_planar_on(&img, r8, &win, cc8, Level::Avx2), portable, "{w}x{h}x{c}");
            }
            for b8 in [bilateral_u8(&img, 9, 25.0, 3.0), portable] {
                assert!(
                    b8.data.iter().zip(&want).all(|(a, b)| (*a as f64 - b).abs() <= 0.5 + 1e-3),
                    "bilateral u8 {w}x{h}x{c}"
                );
            }
            // Gaussian against the direct 2-D sum of the separable kernel.
            let g = gaussian_f32(&f, 2.0);
            let k = gaussian_kernel(gaussian_ksize(2.0, false), 2.0);
            let r = k.len() as isize / 2;
            for y in 0..h {
                for x in 0..w {
                    for ch in 0..c {
                        let mut sum = 0f64;
                        for (i, ky) in k.iter().enumerate() {
                            for (j, kx) in k.iter().enumerate() {
                                let (yy, xx) = (
                                    reflect101(y as isize + i as isize - r, h),
                                    reflect101(x as isize + j as isize - r, w),
                                );
                                sum += ky * kx * f.data[(yy * w + xx) * c + ch] as f64;
                            }
                        }
                        let got = g.data[(y * w + x) * c + ch] as f64;
                        assert!((got - sum).abs() < 1e-3, "gaussian f32 {w}x{h}x{c} at {x},{y}: {got} vs {sum}");
                    }
                }
            }
            assert_eq!(gaussian_u8(&img, 2.0).data.len(), w * h * c);
        }
    }
}

#[test]
fn fixed_kernel_for_sigma_2_matches_opencv() {
    assert_eq!(gaussian_ksize(2.0, true), 13);
    assert_eq!(gaussian_ksize(2.0, false), 17);
    assert_eq!(gaussian_kernel_fixed(13, 2.0), vec![1, 2, 7, 16, 31, 45, 52, 45, 31, 16, 7, 2, 1]);
}

#[test]
fn polynomial_exp_is_accurate_and_safe() {
    let mut worst: f64 = 0.0;
    for k in 0..96_000 {
        let x = k as f32 * 0.0009; // up to 86.4 (0 is returned from 86.6 on)
        let e = (-(x as f64)).exp();
        let rel = ((exp_neg(x) as f64) - e).abs() / e;
        // The f32 product x log2 e limits large arguments (weights there are < 1e-9).
        worst = worst.max(if x < 20.0 { rel } else { rel / 20.0 });
    }
    assert!(worst < 2e-5, "relative error {worst}");
    let mut worst_fine: f64 = 0.0;
    for k in 0..60_000 {
        let t = -(k as f32) * 0.001; // 2^0 .. 2^-60
        let e = 2f64.powf(t as f64);
        worst_fine = worst_fine.max(((exp2_fine(t) as f64) - e).abs() / e);
    }
    assert!(worst_fine < 1e-6, "relative error {worst_fine}");
    // The AVX-512 grey bilateral's 2^f on [0, 1), Horner in f32 as it runs there.
    let mut worst_unit: f64 = 0.0;
    for k in 0..100_000 {
        let f = k as f32 / 100_000.0;
        let p = EXP2_UNIT_POLY[1..].iter().fold(EXP2_UNIT_POLY[0], |acc, &c| acc.mul_add(f, c));
        worst_unit = worst_unit.max((p as f64 / 2f64.powf(f as f64) - 1.0).abs());
    }
    assert!(worst_unit < 3e-6, "relative error {worst_unit}");
    assert!(exp2_fine(-130.0) == 0.0 && exp2_fine(f32::NAN) == 0.0 && exp2_fine(0.0) == 1.0);
    assert!(exp2_neg(-130.0) == 0.0 && (exp2_neg(-1.0) - 0.5).abs() < 1e-6);
    assert_eq!(exp_neg(f32::NAN), 0.0);
    assert_eq!(exp_neg(f32::INFINITY), 0.0);
    assert_eq!(exp_neg(1e30), 0.0);
    assert_eq!(exp_neg(0.0), 1.0);
}
