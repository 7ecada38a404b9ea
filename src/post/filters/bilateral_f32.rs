//! The float bilateral and joint (cross) bilateral filters: a general loop over padded
//! planes, and fused paths for the film's cases (grey, plain RGB), each with AVX-512 rows.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use super::super::ImageF32;
use super::fastexp::*;
use super::kernel::{disc, flat_taps};
use super::pad::pad_plane;
use crate::simd::Level;

/// Float bilateral filter: as the 8-bit one with the exact colour weight
/// exp(-D² / (2 σc²)), sigma_color in the image's own units (e.g. 0.1 for linear radiance).
pub fn bilateral_f32(src: &ImageF32, d: i32, sigma_color: f64, sigma_space: f64) -> ImageF32 {
    joint_bilateral(src, src, d, sigma_color, sigma_space, None)
}

/// Joint (cross) bilateral: the range weight comes from `guide` (any channel count, same
/// size), the values from `src`. With guide = src it is the plain bilateral filter. Used as
/// an edge-preserving denoiser with the renderer's albedo/normal buffers as the guide;
/// `sigma_value` adds a second range term on `src` itself (L1 over its channels), which
/// keeps shading gradients and shadows that the guides do not see.
pub fn joint_bilateral(
    src: &ImageF32,
    guide: &ImageF32,
    d: i32,
    sigma_color: f64,
    sigma_space: f64,
    sigma_value: Option<f64>,
) -> ImageF32 {
    let (r, win) = disc(d, sigma_space);
    let (w, h, c) = (src.width, src.height, src.channels);
    let gc = guide.channels;
    // Planar, padded copies: the loops below then run over contiguous rows per window
    // offset, which the compiler vectorises (8 pixels per AVX2 instruction), where a
    // pixel-major loop with a table exp could not be.
    let planes =
        |img: &ImageF32, n: usize| -> Vec<Vec<f32>> { (0..n).map(|k| pad_plane(&img.data, w, h, n, k, r)).collect() };
    // The plain bilateral is its own guide: pad its planes once.
    let same = std::ptr::eq(src, guide);
    let ps = planes(src, c);
    let pg_own = if same { Vec::new() } else { planes(guide, gc) };
    let pg = if same { &ps } else { &pg_own };
    let pw = w + 2 * r;
    let cc = (0.5 / (sigma_color * sigma_color)) as f32;
    let cv = sigma_value.map(|s| (0.5 / (s * s)) as f32);
    let mut out = ImageF32::new(w, h, c);
    if c == 1 && gc == 1 && cv.is_none() {
        return ImageF32 {
            width: w,
            height: h,
            channels: 1,
            data: if same {
                bilateral_grey::<true>(&pg[0], &pg[0], w, h, r, &win, cc)
            } else {
                bilateral_grey::<false>(&ps[0], &pg[0], w, h, r, &win, cc)
            },
        };
    }
    if same && c == 3 && cv.is_none() {
        return ImageF32 { width: w, height: h, channels: 3, data: bilateral_rgb_f32(&ps, w, h, r, &win, cc) };
    }
    let job = JointRows { ps: &ps, pg, w, r, c, pw, win: &win, cc, cv };
    let level = crate::simd::level();
    out.data.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| match level {
        // SAFETY: the level says the CPU has AVX2 and FMA (AVX-512 implies both).
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 | Level::Avx512 => unsafe { job.row_avx2(y, row) },
        _ => job.row(y, row),
    });
    out
}

/// The general joint bilateral, row by row.
struct JointRows<'a> {
    ps: &'a [Vec<f32>],
    pg: &'a [Vec<f32>],
    w: usize,
    r: usize,
    c: usize,
    pw: usize,
    win: &'a [(isize, isize, f32)],
    cc: f32,
    cv: Option<f32>,
}

impl JointRows<'_> {
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn row_avx2(&self, y: usize, row: &mut [f32]) {
        self.row(y, row)
    }

    /// Output row y.
    #[inline(always)]
    fn row(&self, y: usize, row: &mut [f32]) {
        let &JointRows { ps, pg, w, r, c, pw, win, cc, cv } = self;
        let mut num = vec![vec![0f32; w]; c];
        let mut den = vec![0f32; w];
        let (mut dg, mut dv, mut wt) = (vec![0f32; w], vec![0f32; w], vec![0f32; w]);
        let at = |dy: isize, dx: isize| -> std::ops::Range<usize> {
            let s = ((y + r) as isize + dy) as usize * pw + (r as isize + dx) as usize;
            s..s + w
        };
        for &(dy, dx, ws) in win {
            dg.fill(0.0);
            for g in pg {
                let (q, p) = (&g[at(dy, dx)], &g[at(0, 0)]);
                for ((d, q), p) in dg.iter_mut().zip(q).zip(p) {
                    *d += (q - p).abs();
                }
            }
            if let Some(cv) = cv {
                dv.fill(0.0);
                for sp in ps {
                    let (q, p) = (&sp[at(dy, dx)], &sp[at(0, 0)]);
                    for ((d, q), p) in dv.iter_mut().zip(q).zip(p) {
                        *d += (q - p).abs();
                    }
                }
                for ((t, g), v) in wt.iter_mut().zip(&dg).zip(&dv) {
                    *t = ws * exp_neg(g * g * cc + v * v * cv);
                }
            } else {
                for (t, g) in wt.iter_mut().zip(&dg) {
                    *t = ws * exp_neg(g * g * cc);
                }
            }
            for (dn, t) in den.iter_mut().zip(&wt) {
                *dn += t;
            }
            for (n, sp) in num.iter_mut().zip(ps) {
                for ((n, q), t) in n.iter_mut().zip(&sp[at(dy, dx)]).zip(&wt) {
                    *n += q * t;
                }
            }
        }
        for x in 0..w {
            for k in 0..c {
                row[x * c + k] = num[k][x] / den[x];
            }
        }
    }
}

/// The plain 3-channel float bilateral (the film's case) on padded planes, fused: per
/// 256-pixel segment and window offset one pass computes the distance, the weight and all
/// four sums, where the general loop above makes ten passes over row-long buffers per offset.
/// The arithmetic per pixel is the general loop's, in its order, so the bits are the same.
/// Its row and segment scaffolding repeats `bilateral_u8_planar`'s: one shared driver taking
/// the per-offset loop as a closure did not inline it (a closure is compiled on its own).
/// With AVX-512, rows go to `rgb_f32_row_avx512` instead (the same bits).
fn bilateral_rgb_f32(ps: &[Vec<f32>], w: usize, h: usize, r: usize, win: &[(isize, isize, f32)], cc: f32) -> Vec<f32> {
    let pw = w + 2 * r;
    let level = crate::simd::level();
    let taps = flat_taps(win, pw, |ws| ws);
    let mut out = vec![0f32; w * h * 3];
    out.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| match level {
        // SAFETY: AVX-512F was detected, and rows are at least 16 pixels wide.
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 if w >= 16 => unsafe { rgb_f32_row_avx512(ps, w, r, &taps, cc, y, row) },
        // SAFETY: the level says the CPU has AVX2 and FMA (AVX-512 implies both).
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 | Level::Avx512 => unsafe { rgb_f32_row_avx2(ps, w, r, win, cc, y, row) },
        _ => rgb_f32_row(ps, w, r, win, cc, y, row),
    });
    out
}

/// `rgb_f32_row` compiled for AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn rgb_f32_row_avx2(
    ps: &[Vec<f32>],
    w: usize,
    r: usize,
    win: &[(isize, isize, f32)],
    cc: f32,
    y: usize,
    row: &mut [f32],
) {
    rgb_f32_row(ps, w, r, win, cc, y, row)
}

/// Row y of `bilateral_rgb_f32`, portable.
#[inline(always)]
fn rgb_f32_row(ps: &[Vec<f32>], w: usize, r: usize, win: &[(isize, isize, f32)], cc: f32, y: usize, row: &mut [f32]) {
    const SEG: usize = 256;
    let pw = w + 2 * r;
    {
        let mut num = [[0f32; SEG]; 3];
        let mut den = [0f32; SEG];
        for x0 in (0..w).step_by(SEG) {
            let n = SEG.min(w - x0);
            for a in num.iter_mut() {
                a.fill(0.0);
            }
            den.fill(0.0);
            let centre = (y + r) * pw + r + x0;
            let p = [0, 1, 2].map(|k| &ps[k][centre..centre + n]);
            for &(dy, dx, ws) in win {
                let o = (centre as isize + dy * pw as isize + dx) as usize;
                let q = [0, 1, 2].map(|k| &ps[k][o..o + n]);
                let [n0, n1, n2] = &mut num;
                for i in 0..n {
                    let g = (q[0][i] - p[0][i]).abs() + (q[1][i] - p[1][i]).abs() + (q[2][i] - p[2][i]).abs();
                    let t = ws * exp_neg(g * g * cc);
                    den[i] += t;
                    n0[i] += q[0][i] * t;
                    n1[i] += q[1][i] * t;
                    n2[i] += q[2][i] * t;
                }
            }
            for i in 0..n {
                for k in 0..3 {
                    row[(x0 + i) * 3 + k] = num[k][i] / den[i];
                }
            }
        }
    }
}

/// Row y of `bilateral_rgb_f32` with AVX-512: 16 pixels at a time with their four sums in
/// registers over the whole window (the last block overlaps the one before it), instead of
/// a pass over four sum arrays per offset. Each lane does the portable loop's operations in
/// its order, `exp_neg` included, so the bits are the same. Needs w >= 16.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn rgb_f32_row_avx512(ps: &[Vec<f32>], w: usize, r: usize, taps: &[(isize, f32)], cc: f32, y: usize, row: &mut [f32]) {
    use std::arch::x86_64::*;
    let pw = w + 2 * r;
    assert!(w >= 16 && row.len() == 3 * w && ps.len() == 3);
    // Every tap's 16-float loads stay inside the padded planes (r rows and r pixels around a
    // block that lies inside the image row).
    assert!(ps.iter().all(|p| p.len() >= (y + 2 * r + 1) * pw));
    let (ccv, nlog2e) = (_mm512_set1_ps(cc), _mm512_set1_ps(-std::f32::consts::LOG2_E));
    let poly = EXP2_POLY.map(|k| _mm512_set1_ps(k));
    let abs = |v: __m512| _mm512_abs_ps(v);
    let (a, b, c) = (ps[0].as_ptr(), ps[1].as_ptr(), ps[2].as_ptr());
    let mut px = [0f32; 48];
    for x0 in (0..w).step_by(16) {
        let x = x0.min(w - 16);
        let ci = (y + r) * pw + r + x;
        // SAFETY: the asserts above bound every load.
        unsafe {
            let (p0, p1, p2) = (_mm512_loadu_ps(a.add(ci)), _mm512_loadu_ps(b.add(ci)), _mm512_loadu_ps(c.add(ci)));
            let (mut n0, mut n1, mut n2, mut den) =
                (_mm512_setzero_ps(), _mm512_setzero_ps(), _mm512_setzero_ps(), _mm512_setzero_ps());
            for &(off, ws) in taps {
                let o = ci.wrapping_add_signed(off);
                let (q0, q1, q2) = (_mm512_loadu_ps(a.add(o)), _mm512_loadu_ps(b.add(o)), _mm512_loadu_ps(c.add(o)));
                let g = _mm512_add_ps(
                    _mm512_add_ps(abs(_mm512_sub_ps(q0, p0)), abs(_mm512_sub_ps(q1, p1))),
                    abs(_mm512_sub_ps(q2, p2)),
                );
                // exp_neg(g² cc) = exp2_neg(-(g² cc) log2 e), operation for operation.
                let e = _mm512_mul_ps(_mm512_mul_ps(_mm512_mul_ps(g, g), ccv), nlog2e);
                let t = _mm512_mul_ps(_mm512_set1_ps(ws), exp2_split_avx512(e, &poly));
                den = _mm512_add_ps(den, t);
                n0 = _mm512_add_ps(n0, _mm512_mul_ps(q0, t));
                n1 = _mm512_add_ps(n1, _mm512_mul_ps(q1, t));
                n2 = _mm512_add_ps(n2, _mm512_mul_ps(q2, t));
            }
            for (k, nk) in [n0, n1, n2].into_iter().enumerate() {
                _mm512_storeu_ps(px[16 * k..].as_mut_ptr(), _mm512_div_ps(nk, den));
            }
        }
        for i in 0..16 {
            for k in 0..3 {
                row[(x + i) * 3 + k] = px[16 * k + i];
            }
        }
    }
}

/// Grey (joint) bilateral on padded planes `s` (values) and `g` (guide): each output pixel
/// sums its whole window with its sums in registers, 16 pixels per block (32 with AVX-512,
/// whose path builds the weight with its reduce and scalef instructions: 7 operations per
/// 16 weights where the portable `exp2_neg` takes 12). Rows are filled in parallel, each
/// pixel on its own, so the output does not depend on the thread count; the AVX-512 and
/// portable paths differ in the last bits.
///
/// Sums in registers rather than the weight's symmetry (each pair's weight computed once and
/// added at both ends: half the weights, but four loads and four stores of row-long sums per
/// pair, which made the loop memory-bound). The AVX-512 fraction is by reduce, one
/// instruction where roundscale and a subtraction are two.
fn bilateral_grey<const SAME: bool>(
    s: &[f32],
    g: &[f32],
    w: usize,
    h: usize,
    r: usize,
    win: &[(isize, isize, f32)],
    cc: f32,
) -> Vec<f32> {
    let pw = w + 2 * r;
    // weight = ws · exp(-cc d²) = 2^(log2 ws - (d √(cc log2 e))²).
    let taps = flat_taps(win, pw, f32::log2);
    let job = GreyBilateral { s, g, w, r, scale: (cc * std::f32::consts::LOG2_E).sqrt(), taps: &taps };
    let level = crate::simd::level();
    let fill_row = |_: &mut (), y: usize, row: &mut [MaybeUninit<f32>]| match level {
        // SAFETY: AVX-512F was detected, and rows are at least 32 pixels wide.
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 if w >= 16 * GREY_REGS => unsafe { job.row_avx512::<SAME>(y, row) },
        // SAFETY: the level says the CPU has AVX2 and FMA (AVX-512 implies both).
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 | Level::Avx512 => unsafe { job.row_avx2::<SAME>(y, row) },
        _ => job.row::<SAME>(y, row),
    };
    // Written without zeroing first (see `crate::par`).
    // SAFETY: every row function writes every pixel of its row (blocks cover 0..w).
    unsafe { crate::par::fill(w * h, w, || (), fill_row) }
}

struct GreyBilateral<'a> {
    s: &'a [f32],
    g: &'a [f32],
    w: usize,
    r: usize,
    /// √(cc log2 e): the guide difference times it, squared, is the range exponent (base 2).
    scale: f32,
    /// Window offsets in the padded plane, with log2 of their spatial weights.
    taps: &'a [(isize, f32)],
}

/// Pixels per block of the portable grey bilateral (an AVX2 register's worth, twice).
const LANES: usize = 16;

/// AVX-512 registers per block of the grey bilateral.
const GREY_REGS: usize = 2;

impl GreyBilateral<'_> {
    /// `row` compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn row_avx2<const SAME: bool>(&self, y: usize, row: &mut [MaybeUninit<f32>]) {
        self.row::<SAME>(y, row)
    }

    /// Output row y, portable: blocks of LANES pixels (the last one overlapping the one
    /// before it, which only recomputes the same values), or single pixels on narrow images.
    #[inline(always)]
    fn row<const SAME: bool>(&self, y: usize, row: &mut [MaybeUninit<f32>]) {
        let w = self.w;
        if w < LANES {
            for x in 0..w {
                self.block::<SAME, 1>(y, x, &mut row[x..x + 1]);
            }
            return;
        }
        for x0 in (0..w).step_by(LANES) {
            let x = x0.min(w - LANES);
            self.block::<SAME, LANES>(y, x, &mut row[x..x + LANES]);
        }
    }

    #[inline(always)]
    fn block<const SAME: bool, const N: usize>(&self, y: usize, x: usize, out: &mut [MaybeUninit<f32>]) {
        let &GreyBilateral { s, g, w, r, scale, taps } = self;
        let c = (y + r) * (w + 2 * r) + r + x;
        let gp: [f32; N] = std::array::from_fn(|i| g[c + i] * scale);
        let (mut num, mut den) = ([0f32; N], [0f32; N]);
        for &(off, lw) in taps {
            let o = c.wrapping_add_signed(off);
            let gq = &g[o..o + N];
            let sq = if SAME { gq } else { &s[o..o + N] };
            for i in 0..N {
                let e = gq[i].mul_add(scale, -gp[i]);
                let t = exp2_neg((-e).mul_add(e, lw));
                num[i] = t.mul_add(sq[i], num[i]);
                den[i] += t;
            }
        }
        for i in 0..N {
            out[i].write(num[i] / den[i]);
        }
    }

    /// Output row y with AVX-512, in blocks of 32 pixels (two registers, so two weight
    /// chains overlap); the last block overlaps the one before it. Needs w >= 32.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    fn row_avx512<const SAME: bool>(&self, y: usize, row: &mut [MaybeUninit<f32>]) {
        use std::arch::x86_64::*;
        let &GreyBilateral { s, g, w, r, scale, taps } = self;
        assert!(w >= 16 * GREY_REGS && row.len() == w);
        let pw = w + 2 * r;
        // Every tap's 32 loads stay inside the padded plane: its offsets reach r rows and r
        // pixels around a centre whose block lies inside the image row.
        assert!(g.len() >= (y + 2 * r + 1) * pw && (SAME || s.len() >= g.len()));
        let (sc, lo) = (_mm512_set1_ps(scale), _mm512_set1_ps(-125.0));
        let poly = EXP2_UNIT_POLY.map(|k| _mm512_set1_ps(k));
        // The exponents are clamped at -125 below, where the weight (< 3e-38) no longer counts
        // and no denormals arise.
        let exp2 = |e: __m512| exp2_floor_avx512(e, &poly);
        const K: usize = GREY_REGS;
        for x0 in (0..w).step_by(16 * K) {
            let x = x0.min(w - 16 * K);
            let c = (y + r) * pw + r + x;
            // SAFETY: the asserts above bound every load (see there) and x + 16 K <= w the stores.
            unsafe {
                let gp = g.as_ptr().add(c);
                let p: [__m512; K] = std::array::from_fn(|k| _mm512_mul_ps(_mm512_loadu_ps(gp.add(16 * k)), sc));
                let (mut num, mut den) = ([_mm512_setzero_ps(); K], [_mm512_setzero_ps(); K]);
                for &(off, lw) in taps {
                    let o = c.wrapping_add_signed(off);
                    let l = _mm512_set1_ps(lw);
                    for k in 0..K {
                        let q = _mm512_loadu_ps(g.as_ptr().add(o + 16 * k));
                        let e = _mm512_fmsub_ps(q, sc, p[k]);
                        let t = exp2(_mm512_max_ps(_mm512_fnmadd_ps(e, e, l), lo));
                        let v = if SAME { q } else { _mm512_loadu_ps(s.as_ptr().add(o + 16 * k)) };
                        num[k] = _mm512_fmadd_ps(t, v, num[k]);
                        den[k] = _mm512_add_ps(den[k], t);
                    }
                }
                let o = row.as_mut_ptr() as *mut f32;
                for k in 0..K {
                    _mm512_storeu_ps(o.add(x + 16 * k), _mm512_div_ps(num[k], den[k]));
                }
            }
        }
    }
}
