//! The 8-bit bilateral filter: a portable loop over padded planes (fused per window offset,
//! vectorised by the compiler) and, with AVX-512, whole windows in registers.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use super::super::{ImageU8, cv_round};
use super::fastexp::*;
use super::kernel::{disc, flat_taps};
#[cfg(target_arch = "x86_64")]
use super::pad::ScaledPlanes;
use super::pad::pad_plane;
use crate::simd::Level;

/// 8-bit bilateral filter (Tomasi-Manduchi) as `cv2.bilateralFilter(src, d, sigmaColor,
/// sigmaSpace)`: disc window of radius d/2, colour distance |ΔI| (grey) or
/// |ΔB| + |ΔG| + |ΔR| (colour, one weight for all channels), weights in f32, REFLECT_101,
/// sigma_color on the 0..255 scale, rounded to nearest.
pub fn bilateral_u8(src: &ImageU8, d: i32, sigma_color: f64, sigma_space: f64) -> ImageU8 {
    assert!(src.channels == 1 || src.channels == 3, "the bilateral filter runs on 1 or 3 channels");
    let (r, win) = disc(d, sigma_space);
    bilateral_u8_planar(src, r, &win, -0.5 / (sigma_color * sigma_color))
}

/// The 8-bit bilateral on padded planes, one fused pass per window offset over 256-pixel
/// segments, vectorised: the weight ws · exp(-cc D²) as one `exp2_fine` (rel. error 2.5e-7)
/// instead of OpenCV's table, whose lookups AVX2 code can only do one lane at a time.
/// Against OpenCV's output the RGB test image has 10 of 786,432 values off by 1 (64 with the
/// table; `tests/post_opencv.rs`). With AVX-512
/// (detected at run time) and rows at least 16 pixels wide, `bilateral_u8_wide` runs
/// instead; its bytes and this loop's may differ by one level where a sum falls within
/// rounding of a half (both are tested against the exact filter, and against OpenCV).
fn bilateral_u8_planar(src: &ImageU8, r: usize, win: &[(isize, isize, f32)], cc: f64) -> ImageU8 {
    bilateral_u8_planar_on(src, r, win, cc, crate::simd::level())
}

/// `bilateral_u8_planar` at a given SIMD level (the tests compare the paths).
pub(super) fn bilateral_u8_planar_on(
    src: &ImageU8,
    r: usize,
    win: &[(isize, isize, f32)],
    cc: f64,
    level: Level,
) -> ImageU8 {
    let (w, h, c) = (src.width, src.height, src.channels);
    #[cfg(target_arch = "x86_64")]
    if level == Level::Avx512 && w >= 16 {
        return bilateral_u8_wide(src, r, win, cc);
    }
    let planes: Vec<Vec<u8>> = (0..c).map(|k| pad_plane(&src.data, w, h, c, k, r)).collect();
    let kc = (cc * std::f64::consts::LOG2_E) as f32;
    let job = U8Bilateral { planes: &planes, w, r, c, win, kc };
    let mut out = vec![0u8; w * h * c];
    out.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| match level {
        // SAFETY: the level says the CPU has AVX2 and FMA (AVX-512 implies both).
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 | Level::Avx512 => unsafe { job.row_avx2(y, row) },
        _ => job.row(y, row),
    });
    ImageU8 { width: w, height: h, channels: c, data: out }
}

/// The 8-bit bilateral with AVX-512 (rows of at least 16 pixels): each pixel's sums in
/// registers over the whole window, 16 pixels at a time, on f32 copies of the padded planes
/// (so that the distance D, an exact integer, and the values need no conversions per tap);
/// the weight 2^(kc D² + log2 ws) by reduce, a degree-5 polynomial and scalef; the sums by
/// fused multiply-adds. 22 vector operations per 16 RGB weights, where the portable loop's
/// operations (kept per lane until now, for identical bytes) took 37; against OpenCV the
/// grey test image stays identical and the RGB one has 9 of 786,432 values 1 apart.
/// OpenCV's table of colour weights, gathered, is slower than the arithmetic (a 16-lane
/// gather costs more than the exp); the source is copied a band at a time, not as one
/// image-sized f32 copy.
#[cfg(target_arch = "x86_64")]
pub(super) fn bilateral_u8_wide(src: &ImageU8, r: usize, win: &[(isize, isize, f32)], cc: f64) -> ImageU8 {
    // Output rows per task: each task pads its own band of rows (plus the 2r around it)
    // into a buffer of about 1 MB at this size (RGB, 2048 wide), which stays in the
    // caches and is reused, instead of an image-sized copy (50 MB for RGB 2048²: above
    // glibc's largest mmap threshold, so mapped and page-faulted in again on every call).
    const BAND: usize = 32;
    let (w, h, c) = (src.width, src.height, src.channels);
    let kc = (cc * std::f64::consts::LOG2_E) as f32;
    let layout = ScaledPlanes::layout(w, BAND, r);
    let taps = flat_taps(win, layout.0, f32::log2);
    let fill_band = |planes: &mut ScaledPlanes, band: usize, rows: &mut [MaybeUninit<u8>]| {
        let y0 = band * BAND;
        // SAFETY: the caller detected AVX-512.
        unsafe { planes.fill_avx512(src, y0, rows.len() / (w * c), r) };
        let job = U8BilateralWide { planes, w, r, taps: &taps, kc };
        for (j, row) in rows.chunks_mut(w * c).enumerate() {
            // SAFETY: the caller detected AVX-512F and DQ; rows are at least 16 pixels wide.
            unsafe { if c == 3 { job.row_avx512::<3>(j, row) } else { job.row_avx512::<1>(j, row) } }
        }
    };
    let init = || ScaledPlanes { data: Vec::new(), pitch: layout.0, stride: layout.1 };
    // Written without zeroing first (see `crate::par`).
    // SAFETY: the row function writes every byte of its row.
    let out = unsafe { crate::par::fill(w * h * c, w * c * BAND, init, fill_band) };
    ImageU8 { width: w, height: h, channels: c, data: out }
}

#[cfg(target_arch = "x86_64")]
struct U8BilateralWide<'a> {
    /// The band's padded planes as f32, times s (see `bilateral_u8_wide`).
    planes: &'a ScaledPlanes,
    w: usize,
    r: usize,
    /// The window as flat offsets with log2 of their spatial weights.
    taps: &'a [(isize, f32)],
    /// cc log2 e: the colour weight is 2^(kc D²).
    kc: f32,
}

#[cfg(target_arch = "x86_64")]
impl U8BilateralWide<'_> {
    /// Output row y of the band (padded row y + r) of a C-channel image (1 or 3), 16 pixels at
    /// a time (the last block overlaps the one before it).
    #[target_feature(enable = "avx512f,avx512dq")]
    fn row_avx512<const C: usize>(&self, y: usize, row: &mut [MaybeUninit<u8>]) {
        use std::arch::x86_64::*;
        let &U8BilateralWide { planes, w, r, taps, kc } = self;
        let pw = planes.pitch;
        assert!(w >= 16 && row.len() == C * w && planes.data.len() == C * planes.stride && pw >= w + 2 * r);
        // Every tap's 16-lane loads stay inside the padded planes (r rows and r pixels around
        // a block that lies inside the image row).
        assert!(planes.stride >= (y + 2 * r + 1) * pw);
        let pl: [*const f32; C] = std::array::from_fn(|k| planes.plane(k).as_ptr());
        let poly = EXP2_FINE_UNIT_POLY.map(|k| _mm512_set1_ps(k));
        let (lo, kcv) = (_mm512_set1_ps(-125.0), _mm512_set1_ps(kc));
        let mut px = [0i32; 48];
        for x0 in (0..w).step_by(16) {
            let x = x0.min(w - 16);
            let ci = (y + r) * pw + r + x;
            // SAFETY: the asserts above bound every load.
            unsafe {
                let centre: [__m512; C] = std::array::from_fn(|k| _mm512_loadu_ps(pl[k].add(ci)));
                let mut num = [_mm512_setzero_ps(); C];
                let mut den = _mm512_setzero_ps();
                for &(off, lw) in taps {
                    let o = ci.wrapping_add_signed(off);
                    let q: [__m512; C] = std::array::from_fn(|k| _mm512_loadu_ps(pl[k].add(o)));
                    let mut dist = _mm512_abs_ps(_mm512_sub_ps(q[0], centre[0]));
                    for k in 1..C {
                        dist = _mm512_add_ps(dist, _mm512_abs_ps(_mm512_sub_ps(q[k], centre[k])));
                    }
                    // 2^e, e = log2 ws - (s D)² clamped at -125 (as in the grey float filter).
                    let e = _mm512_max_ps(_mm512_fmadd_ps(_mm512_mul_ps(dist, dist), kcv, _mm512_set1_ps(lw)), lo);
                    let t = exp2_floor_avx512(e, &poly);
                    for k in 0..C {
                        num[k] = _mm512_fmadd_ps(q[k], t, num[k]);
                    }
                    den = _mm512_add_ps(den, t);
                }
                // Round half to even, as cv_round (the means stay within 0..255).
                for (k, nk) in num.into_iter().enumerate() {
                    let v = _mm512_cvtps_epi32(_mm512_div_ps(nk, den));
                    let v = _mm512_min_epi32(_mm512_max_epi32(v, _mm512_setzero_si512()), _mm512_set1_epi32(255));
                    _mm512_storeu_si512(px[16 * k..].as_mut_ptr() as *mut __m512i, v);
                }
            }
            for i in 0..16 {
                for k in 0..C {
                    row[(x + i) * C + k].write(px[16 * k + i] as u8);
                }
            }
        }
    }
}

struct U8Bilateral<'a> {
    planes: &'a [Vec<u8>],
    w: usize,
    r: usize,
    c: usize,
    win: &'a [(isize, isize, f32)],
    kc: f32,
}

impl U8Bilateral<'_> {
    /// `row` compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn row_avx2(&self, y: usize, row: &mut [u8]) {
        self.row(y, row)
    }

    /// Output row y.
    #[inline(always)]
    fn row(&self, y: usize, row: &mut [u8]) {
        const SEG: usize = 256;
        let &U8Bilateral { planes, w, r, c, win, kc, .. } = self;
        let pw = w + 2 * r;
        let mut num = [[0f32; SEG]; 3];
        let mut den = [0f32; SEG];
        for x0 in (0..w).step_by(SEG) {
            let n = SEG.min(w - x0);
            for a in num.iter_mut() {
                a.fill(0.0);
            }
            den.fill(0.0);
            let centre = (y + r) * pw + r + x0;
            for &(dy, dx, ws) in win {
                let o = (centre as isize + dy * pw as isize + dx) as usize;
                let lw = ws.log2();
                if c == 1 {
                    let (q, p) = (&planes[0][o..o + n], &planes[0][centre..centre + n]);
                    for (((nm, dn), &q), &p) in num[0][..n].iter_mut().zip(&mut den[..n]).zip(q).zip(p) {
                        let d = q.abs_diff(p) as f32;
                        let wt = exp2_fine((d * d).mul_add(kc, lw));
                        *nm += q as f32 * wt;
                        *dn += wt;
                    }
                } else {
                    let (q0, q1, q2) = (&planes[0][o..o + n], &planes[1][o..o + n], &planes[2][o..o + n]);
                    let (p0, p1, p2) = (
                        &planes[0][centre..centre + n],
                        &planes[1][centre..centre + n],
                        &planes[2][centre..centre + n],
                    );
                    let [n0, n1, n2] = &mut num;
                    for i in 0..n {
                        let dist = q0[i].abs_diff(p0[i]) as usize
                            + q1[i].abs_diff(p1[i]) as usize
                            + q2[i].abs_diff(p2[i]) as usize;
                        let d = dist as f32;
                        let wt = exp2_fine((d * d).mul_add(kc, lw));
                        n0[i] += q0[i] as f32 * wt;
                        n1[i] += q1[i] as f32 * wt;
                        n2[i] += q2[i] as f32 * wt;
                        den[i] += wt;
                    }
                }
            }
            for i in 0..n {
                for k in 0..c {
                    row[(x0 + i) * c + k] = cv_round((num[k][i] / den[i]) as f64).clamp(0, 255) as u8;
                }
            }
        }
    }
}
