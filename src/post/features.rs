//! Harris-Stephens corners and Canny edges, OpenCV-compatible.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use super::{ImageF32, ImageU8, reflect101, replicate};
use crate::simd::Level;

/// Harris response R = det M - k (trace M)² of a single-channel float image, as
/// `cv2.cornerHarris(src, blockSize, ksize=3, k)`: 3x3 Sobel gradients scaled by
/// 1 / (2^(ksize-1) · blockSize) (and 1/255 more for 8-bit data, `scale_255`), M the
/// unnormalised block x block box sum of Ix², IxIy, Iy², REFLECT_101 borders, in f32.
pub fn harris(src: &ImageF32, block: usize, k: f32, from_u8: bool) -> Vec<f32> {
    assert_eq!(src.channels, 1, "Harris runs on one channel");
    let (w, h) = (src.width, src.height);
    let mut scale = 1.0f64 / ((1u32 << 2) as f64 * block as f64);
    if from_u8 {
        scale /= 255.0;
    }
    let scale = scale as f32;
    // Bands of output rows in parallel, each with its own rows (nothing image-sized but
    // the response): for every cov row the band needs, the Sobel of three source rows padded
    // by one pixel (REFLECT_101), Ix², IxIy, Iy² padded by r for the box sum, the box sum
    // along the row; then per output row the box sum down the column and R. Same sums in
    // the same order as the direct window loops, so the same floats (and no image-sized
    // planes, whose page faults and memset cost more than the filter).
    const BAND: usize = HARRIS_BAND;
    let r = block / 2;
    let (pw, cw) = (w + 2, w + 2 * r);
    let job = HarrisBands { src: &src.data, w, h, r, scale, k };
    let level = crate::simd::level();
    let mut resp = vec![0f32; w * h];
    resp.par_chunks_mut(w * BAND).enumerate().for_each_init(
        || (vec![0f32; 3 * pw], vec![0f32; 3 * cw], Vec::new()),
        |scratch, (b, band)| match level {
            // SAFETY: the level says the CPU has AVX2 and FMA (AVX-512 implies both).
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 | Level::Avx512 => unsafe { job.band_avx2(scratch, b, band) },
            _ => job.band(scratch, b, band),
        },
    );
    resp
}

/// Output rows per parallel task of `harris`.
const HARRIS_BAND: usize = 32;

/// Scratch rows of one Harris band task: three padded source rows, three product rows, and
/// the row-summed products of the band.
type HarrisScratch = (Vec<f32>, Vec<f32>, Vec<f32>);

/// A Harris response computed band by band.
struct HarrisBands<'a> {
    src: &'a [f32],
    w: usize,
    h: usize,
    r: usize,
    scale: f32,
    k: f32,
}

impl HarrisBands<'_> {
    /// Source row reflect101(y) padded by one pixel on each side.
    #[inline(always)]
    fn padded_row(&self, y: isize, out: &mut [f32]) {
        let (w, h) = (self.w, self.h);
        let srow = &self.src[reflect101(y, h) * w..][..w];
        out[1..=w].copy_from_slice(srow);
        out[0] = srow[reflect101(-1, w)];
        out[w + 1] = srow[reflect101(w as isize, w)];
    }

    /// `band` compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn band_avx2(&self, scratch: &mut HarrisScratch, b: usize, band: &mut [f32]) {
        self.band(scratch, b, band)
    }

    /// The response of output rows b HARRIS_BAND.. (the rows of `band`).
    #[inline(always)]
    fn band(&self, (src3, cov, sums): &mut HarrisScratch, b: usize, band: &mut [f32]) {
        const BAND: usize = HARRIS_BAND;
        let &HarrisBands { w, h, r, scale, k, .. } = self;
        let (pw, cw) = (w + 2, w + 2 * r);
        let padded_row = |y: isize, out: &mut [f32]| self.padded_row(y, out);
        let (y0, bh) = (b * BAND, band.len() / w);
        let rows = bh + 2 * r;
        sums.clear();
        sums.resize(3 * rows * w, 0f32);
        let (sa, rest) = sums.split_at_mut(rows * w);
        let (sb, sc) = rest.split_at_mut(rows * w);
        for i in 0..rows {
            // cov row i of the band = image row reflect101(y0 + i - r).
            let y = reflect101(y0 as isize + i as isize - r as isize, h) as isize;
            let (up, rest) = src3.split_at_mut(pw);
            let (mid, dn) = rest.split_at_mut(pw);
            padded_row(y - 1, up);
            padded_row(y, mid);
            padded_row(y + 1, dn);
            let (a, rest) = cov.split_at_mut(cw);
            let (bb, c) = rest.split_at_mut(cw);
            for x in 0..w {
                let dx = (up[x + 2] - up[x]) + 2.0 * (mid[x + 2] - mid[x]) + (dn[x + 2] - dn[x]);
                let dy = (dn[x] - up[x]) + 2.0 * (dn[x + 1] - up[x + 1]) + (dn[x + 2] - up[x + 2]);
                let (dx, dy) = (dx * scale, dy * scale);
                (a[x + r], bb[x + r], c[x + r]) = (dx * dx, dx * dy, dy * dy);
            }
            for (plane, out) in [(a, &mut *sa), (bb, &mut *sb), (c, &mut *sc)] {
                for x in 0..r {
                    plane[x] = plane[r + reflect101(x as isize - r as isize, w)];
                    plane[r + w + x] = plane[r + reflect101((w + x) as isize, w)];
                }
                // Box sum along the row (dx = -r..=r).
                let orow = &mut out[i * w..][..w];
                for t in 0..=2 * r {
                    for (o, &v) in orow.iter_mut().zip(&plane[t..t + w]) {
                        *o += v;
                    }
                }
            }
        }
        let (mut a, mut bb, mut c) = (vec![0f32; w], vec![0f32; w], vec![0f32; w]);
        for (j, row) in band.chunks_mut(w).enumerate() {
            a.fill(0.0);
            bb.fill(0.0);
            c.fill(0.0);
            // Box sum down the column (dy = -r..=r): band rows j .. j + 2r.
            for t in 0..=2 * r {
                let i = (j + t) * w;
                for (acc, plane) in [(&mut a, &*sa), (&mut bb, &*sb), (&mut c, &*sc)] {
                    for (o, &v) in acc.iter_mut().zip(&plane[i..i + w]) {
                        *o += v;
                    }
                }
            }
            for (((o, &a), &b), &c) in row.iter_mut().zip(&a).zip(&bb).zip(&c) {
                *o = a * c - b * b - k * (a + c) * (a + c);
            }
        }
    }
}

/// Corners: R > threshold · max(R) and R >= each of its 8 neighbours (outside = -inf), as
/// [x, y] in row-major order.
pub fn harris_corners(resp: &[f32], w: usize, h: usize, threshold: f32) -> Vec<[usize; 2]> {
    let max = resp
        .par_chunks(w.max(1))
        .map(|r| r.iter().copied().fold(f32::NEG_INFINITY, f32::max))
        .reduce(|| f32::NEG_INFINITY, f32::max);
    let t = threshold * max;
    // Rows in parallel, each giving its corners in x order; concatenated in row order.
    let rows: Vec<Vec<[usize; 2]>> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut out = Vec::new();
            for x in 0..w {
                let v = resp[y * w + x];
                if v.is_nan() || v <= t {
                    continue;
                }
                let mut keep = true;
                'n: for dy in -1isize..=1 {
                    for dx in -1isize..=1 {
                        let (xx, yy) = (x as isize + dx, y as isize + dy);
                        if (dx, dy) != (0, 0)
                            && xx >= 0
                            && yy >= 0
                            && (xx as usize) < w
                            && (yy as usize) < h
                            && resp[yy as usize * w + xx as usize] > v
                        {
                            keep = false;
                            break 'n;
                        }
                    }
                }
                if keep {
                    out.push([x, y]);
                }
            }
            out
        })
        .collect();
    rows.concat()
}

/// Padded-map rows per parallel task of `canny`.
const CANNY_BAND: usize = 64;
/// round(tan(22.5°) · 2^15)
const TG22: i64 = 13573;

/// Scratch rows of one Canny band task: Sobel dx, dy and the magnitude.
type CannyScratch = (Vec<i16>, Vec<i16>, Vec<i32>);

/// Canny's gradient and non-maximum suppression, band by band.
struct CannyMarks<'a> {
    /// The source padded by one replicated pixel.
    pad: &'a [i16],
    w: usize,
    h: usize,
    low_i: i32,
    high_i: i32,
}

impl CannyMarks<'_> {
    /// `band` compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn band_avx2(&self, scratch: &mut CannyScratch, b: usize, band: &mut [MaybeUninit<u8>]) {
        self.band(scratch, b, band)
    }

    /// Padded-map rows b CANNY_BAND.. (padded row p is image row p - 1): zeroed, then the
    /// image rows among them marked 1 (candidate) or 2 (strong).
    #[inline(always)]
    fn band(&self, (dxs, dys, mag): &mut CannyScratch, b: usize, band: &mut [MaybeUninit<u8>]) {
        const BAND: usize = CANNY_BAND;
        let &CannyMarks { pad, w, h, low_i, high_i } = self;
        let pw = w + 2;
        for v in band.iter_mut() {
            v.write(0);
        }
        // SAFETY: every element was just written.
        let band = unsafe { std::slice::from_raw_parts_mut(band.as_mut_ptr() as *mut u8, band.len()) };
        let (y0, bh) = ((b * BAND) as isize - 1, band.len() / pw);
        // Gradients for image rows y0 - 1 .. y0 + bh + 1 (magnitude only is needed
        // outside the band; rows outside the image stay zero).
        let rows = bh + 2;
        dxs.clear();
        dxs.resize(rows * w, 0i16);
        dys.clear();
        dys.resize(rows * w, 0i16);
        mag.clear();
        mag.resize(rows * pw, 0i32);
        for i in 0..rows {
            let y = y0 + i as isize - 1;
            if y < 0 || y >= h as isize {
                continue;
            }
            let y = y as usize;
            let (r0, r1, r2) = (&pad[y * pw..][..pw], &pad[(y + 1) * pw..][..pw], &pad[(y + 2) * pw..][..pw]);
            let (dxr, dyr, mr) = (&mut dxs[i * w..][..w], &mut dys[i * w..][..w], &mut mag[i * pw + 1..][..w]);
            for x in 0..w {
                let dx = (r0[x + 2] - r0[x]) + 2 * (r1[x + 2] - r1[x]) + (r2[x + 2] - r2[x]);
                let dy = (r2[x] - r0[x]) + 2 * (r2[x + 1] - r0[x + 1]) + (r2[x + 2] - r0[x + 2]);
                dxr[x] = dx;
                dyr[x] = dy;
                mr[x] = dx.abs() as i32 + dy.abs() as i32;
            }
        }
        for (i, srow) in band.chunks_mut(pw).enumerate() {
            if !(0..h as isize).contains(&(y0 + i as isize)) {
                continue; // a border row: stays zero
            }
            let (mu, mc, md) = (&mag[i * pw..][..pw], &mag[(i + 1) * pw..][..pw], &mag[(i + 2) * pw..][..pw]);
            let (dxr, dyr) = (&dxs[(i + 1) * w..][..w], &dys[(i + 1) * w..][..w]);
            for x in 0..w {
                let a = mc[x + 1];
                if a <= low_i {
                    continue;
                }
                let (dx, dy) = (dxr[x] as i64, dyr[x] as i64);
                let (ax, ay) = (dx.abs(), dy.abs());
                let tg22x = ax * TG22;
                let y15 = ay << 15;
                let is_max = if y15 < tg22x {
                    a > mc[x] && a >= mc[x + 2]
                } else if y15 > tg22x + (ax << 16) {
                    a > mu[x + 1] && a >= md[x + 1]
                } else if (dx ^ dy) < 0 {
                    a > mu[x + 2] && a > md[x]
                } else {
                    a > mu[x] && a > md[x + 2]
                };
                if is_max {
                    srow[x + 1] = if a > high_i { 2 } else { 1 };
                }
            }
        }
    }
}

/// Canny edges of an 8-bit grey image, as `cv2.Canny(src, low, high)` (aperture 3, L1
/// gradient): integer Sobel with replicated borders, |dx| + |dy| magnitude, non-maximum
/// suppression in 2^15 fixed point along the gradient direction, then 8-connected
/// hysteresis: pixels above `low` that connect to one above `high`. Returns 0/255.
pub fn canny(src: &ImageU8, low: f64, high: f64) -> ImageU8 {
    assert_eq!(src.channels, 1, "Canny runs on one channel");
    const BAND: usize = CANNY_BAND;
    let (w, h) = (src.width, src.height);
    // The source padded by one pixel, replicated (Sobel's border here).
    let pw = w + 2;
    // The image-sized buffers here are written in parallel without zeroing them first: with
    // freed memory reused (main.rs), `vec![0; n]` is a serial memset, and three of them were
    // about a tenth of this filter's time on 2 threads.
    let np = pw * (h + 2);
    // SAFETY: every row writes its pw elements: the two borders and the w inside.
    let pad: Vec<i16> = unsafe {
        crate::par::fill(
            np,
            pw,
            || (),
            |_, yy, prow| {
                let srow = &src.data[replicate(yy as isize - 1, h) * w..][..w];
                prow[0].write(srow[0] as i16);
                prow[pw - 1].write(srow[w - 1] as i16);
                for (d, &v) in prow[1..pw - 1].iter_mut().zip(srow) {
                    d.write(v as i16);
                }
            },
        )
    };
    // 0 = not an edge, 1 = candidate, 2 = strong (3 = reached by the hysteresis below), on a
    // map padded by a zero border so the flood needs no bounds tests. Bands of rows run in
    // parallel, each with its own Sobel and magnitude rows (magnitude zero outside the
    // image, as in OpenCV). Same integer arithmetic as OpenCV: bit-exact.
    // For an integer magnitude, m > t is m > floor(t) (OpenCV floors the thresholds too).
    let (low_i, high_i) =
        (low.floor().clamp(-1.0, i32::MAX as f64) as i32, high.floor().clamp(-1.0, i32::MAX as f64) as i32);
    // Bands of the padded map's rows (padded row p is image row p - 1); each band zeroes its
    // rows first, the two border rows among them, then marks its image rows.
    let job = CannyMarks { pad: &pad, w, h, low_i, high_i };
    let level = crate::simd::level();
    let mark_band = |scratch: &mut CannyScratch, b: usize, band: &mut [MaybeUninit<u8>]| match level {
        // SAFETY: the level says the CPU has AVX2 and FMA (AVX-512 implies both).
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 | Level::Avx512 => unsafe { job.band_avx2(scratch, b, band) },
        _ => job.band(scratch, b, band),
    };
    // SAFETY: every band writes all its elements (the zeroing loop) before marking.
    let mut state: Vec<u8> =
        unsafe { crate::par::fill(np, pw * BAND, || (Vec::new(), Vec::new(), Vec::new()), mark_band) };

    // Hysteresis: flood from strong pixels through 8-connected candidates.
    let mut stack: Vec<usize> = Vec::new();
    let nb = [1, pw - 1, pw, pw + 1];
    let mut i = pw;
    // memchr finds the next strong pixel with SIMD: strong pixels are rare, and a byte-by-byte
    // scan of the map was a serial few ms.
    while let Some(at) = memchr::memchr(2, &state[i..pw * (h + 1)]) {
        i += at;
        state[i] = 3;
        stack.push(i);
        while let Some(j) = stack.pop() {
            for o in nb {
                for k in [j - o, j + o] {
                    if state[k] == 1 || state[k] == 2 {
                        state[k] = 3;
                        stack.push(k);
                    }
                }
            }
        }
    }
    // SAFETY: every row writes its w elements.
    let out: Vec<u8> = unsafe {
        crate::par::fill(
            w * h,
            w,
            || (),
            |_, y, row| {
                for (o, &s) in row.iter_mut().zip(&state[(y + 1) * pw + 1..][..w]) {
                    o.write(if s == 3 { 255 } else { 0 });
                }
            },
        )
    };
    ImageU8 { width: w, height: h, channels: 1, data: out }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harris straight from its definition (f64): Sobel with REFLECT_101, box sums of the
    /// products with REFLECT_101, R = det - k trace².
    fn harris_direct(img: &[f32], w: usize, h: usize, block: usize, k: f64) -> Vec<f64> {
        let at = |x: isize, y: isize| img[reflect101(y, h) * w + reflect101(x, w)] as f64;
        let scale = 1.0 / (4.0 * block as f64);
        let grad = |x: isize, y: isize| {
            let dx = (at(x + 1, y - 1) - at(x - 1, y - 1))
                + 2.0 * (at(x + 1, y) - at(x - 1, y))
                + (at(x + 1, y + 1) - at(x - 1, y + 1));
            let dy = (at(x - 1, y + 1) - at(x - 1, y - 1))
                + 2.0 * (at(x, y + 1) - at(x, y - 1))
                + (at(x + 1, y + 1) - at(x + 1, y - 1));
            (dx * scale, dy * scale)
        };
        let r = (block / 2) as isize;
        let mut out = vec![0f64; w * h];
        for y in 0..h as isize {
            for x in 0..w as isize {
                let (mut a, mut b, mut c) = (0f64, 0f64, 0f64);
                for j in -r..=r {
                    for i in -r..=r {
                        let (gx, gy) = grad(reflect101(x + i, w) as isize, reflect101(y + j, h) as isize);
                        (a, b, c) = (a + gx * gx, b + gx * gy, c + gy * gy);
                    }
                }
                out[y as usize * w + x as usize] = a * c - b * b - k * (a + c) * (a + c);
            }
        }
        out
    }

    #[test]
    fn banded_harris_and_canny_hold_at_every_size() {
        for &(w, h) in &[(1, 1), (2, 1), (1, 3), (3, 3), (9, 33), (40, 65), (5, 70)] {
            let mut x = (w * 7 + h) as u32;
            let data: Vec<u8> = (0..w * h)
                .map(|_| {
                    x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (x >> 24) as u8
                })
                .collect();
            let img = ImageU8 { width: w, height: h, channels: 1, data };
            let f = img.to_f32();
            for block in [3, 5] {
                let got = harris(&f, block, 0.04, false);
                let want = harris_direct(&f.data, w, h, block, 0.04);
                let max = want.iter().fold(1f64, |m, v| m.max(v.abs()));
                let err = got.iter().zip(&want).fold(0f64, |m, (a, b)| m.max((*a as f64 - b).abs()));
                assert!(err <= 1e-5 * max, "harris {w}x{h} block {block}: {err} of {max}");
            }
            let e = canny(&img, 50.0, 150.0);
            assert_eq!(e.data.len(), w * h);
            assert!(e.data.iter().all(|&v| v == 0 || v == 255));
        }
    }
}
