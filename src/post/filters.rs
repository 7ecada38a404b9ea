//! Gaussian and bilateral filters, OpenCV-compatible.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use super::{ImageF32, ImageU8, cv_round, reflect101};

/// OpenCV's kernel size for a sigma: round(sigma · (3 for 8-bit, 4 for float) · 2 + 1) | 1.
pub fn gaussian_ksize(sigma: f64, eight_bit: bool) -> usize {
    (cv_round(sigma * if eight_bit { 3.0 } else { 4.0 } * 2.0 + 1.0) as usize) | 1
}

/// Normalised Gaussian taps exp(-x² / (2σ²)), x = i - (n-1)/2.
pub fn gaussian_kernel(n: usize, sigma: f64) -> Vec<f64> {
    let c = (n as f64 - 1.0) / 2.0;
    let k: Vec<f64> = (0..n).map(|i| (-((i as f64 - c).powi(2)) / (2.0 * sigma * sigma)).exp()).collect();
    let s: f64 = k.iter().sum();
    k.into_iter().map(|v| v / s).collect()
}

/// The kernel in 1/256 units, as OpenCV's bit-exact 8-bit path builds it: rounded with
/// error diffusion from the outer taps inwards, the centre tap taking what is left.
pub fn gaussian_kernel_fixed(n: usize, sigma: f64) -> Vec<i32> {
    let k = gaussian_kernel(n, sigma);
    let mut fixed = vec![0i32; n];
    let half = n / 2;
    let mut err = 0.0f64;
    for i in 0..half {
        let x = k[i] * 256.0 + err;
        let r = cv_round(x) as i32;
        err = x - r as f64;
        fixed[i] = r;
        fixed[n - 1 - i] = r;
    }
    fixed[half] = 256 - 2 * fixed[..half].iter().sum::<i32>();
    fixed
}

/// Channel `k` of an interleaved image as a plane padded by `r` on every side with
/// REFLECT_101 (rows in parallel; the border pixels copied from the row's own inside).
fn pad_plane<T: Copy + Default + Send + Sync>(src: &[T], w: usize, h: usize, c: usize, k: usize, r: usize) -> Vec<T> {
    let pw = w + 2 * r;
    let n = pw * (h + 2 * r);
    let mut out = Vec::with_capacity(n);
    // Written without zeroing first (see `separable`): each row's every element once.
    out.spare_capacity_mut()[..n].par_chunks_mut(pw).enumerate().for_each(|(yy, row)| {
        let srow = &src[reflect101(yy as isize - r as isize, h) * w * c..][..w * c];
        if c == 1 {
            for (d, &v) in row[r..r + w].iter_mut().zip(srow) {
                d.write(v);
            }
        } else {
            for (d, px) in row[r..r + w].iter_mut().zip(srow.chunks_exact(c)) {
                d.write(px[k]);
            }
        }
        for x in 0..r {
            row[x].write(srow[reflect101(x as isize - r as isize, w) * c + k]);
            row[r + w + x].write(srow[reflect101((w + x) as isize, w) * c + k]);
        }
    });
    // SAFETY: the loop above wrote all n elements (every row: r + w + r of them).
    unsafe { out.set_len(n) };
    out
}

/// Separable convolution, each pass summing the taps over blocks of a row in registers
/// (`symmetric_taps`, vectorised by the compiler; with AVX-512 compiled again for it).
/// `A` is the accumulator type. Bands of `SEP_BAND` output rows
/// run in parallel; each filters its source rows horizontally into a ring of the last
/// 2r + 1 rows and sums the ring vertically, so nothing image-sized is kept between the two
/// passes (the earlier whole-image intermediate cost 2048² grey u8 21 ms on 2 threads, mostly
/// page faults and memory traffic; 9 ms in bands, 5 with the symmetric tap pairs). Each output row is
/// the same arithmetic whatever the banding, so the output does not depend on the threads.
fn separable<T, A>(
    src: &[T],
    w: usize,
    h: usize,
    c: usize,
    k: &[A],
    to_acc: impl Fn(T) -> A + Sync,
    finish: impl Fn(A) -> T + Sync,
) -> Vec<T>
where
    T: Copy + Send + Sync + Default,
    A: Copy + Send + Sync + Default + std::ops::Add<Output = A> + std::ops::Mul<Output = A>,
{
    let job = Separable { src, w, h, c, k, to_acc, finish };
    let rc = w * c;
    // With AVX-512 the same loops are compiled again for it (twice the lanes; the same
    // operations per element, so the same output).
    let wide = avx512_available();
    // The output is written without zeroing it first: freed memory is reused (see main.rs),
    // so `vec![0; n]` was a serial memset of the whole image, about a fifth of this
    // filter's time on 2048² grey f32.
    let mut out = Vec::with_capacity(rc * h);
    out.spare_capacity_mut()[..rc * h].par_chunks_mut(rc * SEP_BAND).enumerate().for_each_init(
        || (Vec::new(), Vec::new()),
        |scratch, (b, band)| {
            #[cfg(target_arch = "x86_64")]
            if wide {
                // SAFETY: AVX-512F, BW and DQ were detected at run time.
                return unsafe { job.band_avx512(b, band, scratch) };
            }
            job.band(b, band, scratch)
        },
    );
    // SAFETY: every band wrote each of its rows' rc elements (symmetric_taps covers 0..rc).
    unsafe { out.set_len(rc * h) };
    out
}

struct Separable<'a, T, A, F, G> {
    src: &'a [T],
    w: usize,
    h: usize,
    c: usize,
    k: &'a [A],
    to_acc: F,
    finish: G,
}

/// Scratch rows of one band task: the padded source row and the ring of filtered rows.
type SeparableScratch<A> = (Vec<A>, Vec<A>);

impl<T, A, F, G> Separable<'_, T, A, F, G>
where
    T: Copy + Default,
    A: Copy + Default + std::ops::Add<Output = A> + std::ops::Mul<Output = A>,
    F: Fn(T) -> A,
    G: Fn(A) -> T,
{
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl")]
    fn band_avx512(&self, b: usize, band: &mut [MaybeUninit<T>], scratch: &mut SeparableScratch<A>) {
        self.band(b, band, scratch)
    }

    /// Horizontal pass of padded row p (source row reflect101(p - r)) into its ring slot. (A
    /// method, not a closure: a closure was not inlined into `band_avx512`, so it ran
    /// without AVX-512 and took half the time.)
    #[inline(always)]
    fn horizontal(&self, p: usize, padded: &mut Vec<A>, ring: &mut [A]) {
        let &Separable { src, w, h, c, k, ref to_acc, .. } = self;
        let (r, rc, n) = (k.len() / 2, w * c, k.len());
        let yy = reflect101(p as isize - r as isize, h);
        let srow = &src[yy * rc..(yy + 1) * rc];
        // Written in place, not by `extend` over a mapped iterator: that loop did not
        // vectorise and was a third of the Gaussian's time (2048² f32, 1 thread).
        padded.resize((w + 2 * r) * c, A::default());
        for (d, &v) in padded[r * c..r * c + rc].iter_mut().zip(srow) {
            *d = to_acc(v);
        }
        let px = |x: isize| reflect101(x, w) * c;
        for i in 0..r {
            let (left, right) = (i as isize - r as isize, (w + i) as isize);
            for ch in 0..c {
                padded[i * c + ch] = to_acc(srow[px(left) + ch]);
                padded[(r + w + i) * c + ch] = to_acc(srow[px(right) + ch]);
            }
        }
        // The kernel is symmetric: tap pairs t, 2r - t share a multiply.
        let row = &mut ring[(p % n) * rc..][..rc];
        symmetric_taps::<A, SEP_BLOCK>(padded, |t| t * c, k, rc, |x, v| row[x..x + v.len()].copy_from_slice(v));
    }

    /// Output rows b SEP_BAND.. of the band.
    #[inline(always)]
    fn band(&self, b: usize, band: &mut [MaybeUninit<T>], (padded, ring): &mut SeparableScratch<A>) {
        let &Separable { w, c, k, ref finish, .. } = self;
        let r = k.len() / 2;
        let (rc, n) = (w * c, k.len());
        let y0 = b * SEP_BAND;
        ring.resize(n * rc, A::default());
        for p in y0..y0 + 2 * r {
            self.horizontal(p, padded, ring);
        }
        for (i, orow) in band.chunks_mut(rc).enumerate() {
            let y = y0 + i;
            self.horizontal(y + 2 * r, padded, ring);
            symmetric_taps::<A, SEP_BLOCK>(
                ring,
                |t| ((y + t) % n) * rc,
                k,
                rc,
                |x, v| {
                    for (o, &a) in orow[x..x + v.len()].iter_mut().zip(v) {
                        o.write(finish(a));
                    }
                },
            );
        }
    }
}

/// Output rows per parallel task of `separable`.
const SEP_BAND: usize = 128;

/// Elements per register block of `symmetric_taps`.
const SEP_BLOCK: usize = 64;

/// For x in 0..len: k[r] v_r[x] + Σ_{t<r} k[t] (v_t[x] + v_{2r-t}[x]), where v_t is `base`
/// from `start(t)` on, handed to `emit(x, sums)` a block of B at a time with the block's
/// sums in registers across all the taps (the last block overlaps the one before it; rows
/// under B go one element at a time). The taps loop outside the lanes loop, over whole rows,
/// read and wrote a row-long sum per tap from the L2 cache: 8-bit RGB 2048² measured
/// bound by it at about 5 cycles per value.
#[inline(always)]
fn symmetric_taps<A, const B: usize>(
    base: &[A],
    start: impl Fn(usize) -> usize,
    k: &[A],
    len: usize,
    mut emit: impl FnMut(usize, &[A]),
) where
    A: Copy + Default + std::ops::Add<Output = A> + std::ops::Mul<Output = A>,
{
    let r = k.len() / 2;
    if len < B {
        for x in 0..len {
            let mut a = k[r] * base[start(r) + x];
            for t in 0..r {
                a = a + k[t] * (base[start(t) + x] + base[start(2 * r - t) + x]);
            }
            emit(x, &[a]);
        }
        return;
    }
    for x0 in (0..len).step_by(B) {
        let x = x0.min(len - B);
        let mid: &[A; B] = base[start(r) + x..][..B].try_into().unwrap();
        let kr = k[r];
        let mut acc: [A; B] = std::array::from_fn(|i| kr * mid[i]);
        for t in 0..r {
            let lo: &[A; B] = base[start(t) + x..][..B].try_into().unwrap();
            let hi: &[A; B] = base[start(2 * r - t) + x..][..B].try_into().unwrap();
            let kt = k[t];
            for i in 0..B {
                acc[i] = acc[i] + kt * (lo[i] + hi[i]);
            }
        }
        emit(x, &acc);
    }
}

/// 8-bit Gaussian blur, bit-exact with `cv2.GaussianBlur(src, (0, 0), sigma)`: integer row
/// pass, integer column pass, then (x + 2^15) >> 16.
pub fn gaussian_u8(src: &ImageU8, sigma: f64) -> ImageU8 {
    let n = gaussian_ksize(sigma, true);
    let k = gaussian_kernel_fixed(n, sigma);
    let (w, h, c) = (src.width, src.height, src.channels);
    let data = separable(&src.data, w, h, c, &k, |v| v as i32, |s| ((s + (1 << 15)) >> 16).clamp(0, 255) as u8);
    ImageU8 { width: w, height: h, channels: c, data }
}

/// Float Gaussian blur with OpenCV's float tap count (17 for sigma 2), separable.
pub fn gaussian_f32(src: &ImageF32, sigma: f64) -> ImageF32 {
    let n = gaussian_ksize(sigma, false);
    let k: Vec<f32> = gaussian_kernel(n, sigma).into_iter().map(|v| v as f32).collect();
    let (w, h, c) = (src.width, src.height, src.channels);
    let data = separable(&src.data, w, h, c, &k, |v| v, |v| v);
    ImageF32 { width: w, height: h, channels: c, data }
}

/// The disc of window offsets (dy, dx) with spatial weights, in OpenCV's order.
fn disc(d: i32, sigma_space: f64) -> (usize, Vec<(isize, isize, f32)>) {
    let radius = if d <= 0 { cv_round(sigma_space * 1.5) as i32 } else { d / 2 }.max(1);
    let coeff = -0.5 / (sigma_space * sigma_space);
    let mut v = Vec::new();
    for i in -radius..=radius {
        for j in -radius..=radius {
            let r = ((i * i + j * j) as f64).sqrt();
            if r > radius as f64 {
                continue;
            }
            v.push((i as isize, j as isize, (r * r * coeff).exp() as f32));
        }
    }
    (radius as usize, v)
}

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
/// Measured 2048², 1 thread: grey 121 -> 103 ms, RGB 340 -> 207 ms; against OpenCV's output
/// the RGB test image has 10 of 786,432 values off by 1 (64 with the table). With AVX-512
/// (detected at run time) and rows at least 16 pixels wide, `bilateral_u8_wide` runs
/// instead; its bytes and this loop's may differ by one level where a sum falls within
/// rounding of a half (both are tested against the exact filter, and against OpenCV).
fn bilateral_u8_planar(src: &ImageU8, r: usize, win: &[(isize, isize, f32)], cc: f64) -> ImageU8 {
    bilateral_u8_planar_on(src, r, win, cc, avx512_available())
}

/// The window as flat offsets into a padded plane of row pitch `pw`, with `weight` applied to
/// each spatial weight (e.g. `f32::log2`): computed once per filter call, not per row.
fn flat_taps(win: &[(isize, isize, f32)], pw: usize, weight: impl Fn(f32) -> f32) -> Vec<(isize, f32)> {
    win.iter().map(|&(dy, dx, ws)| (dy * pw as isize + dx, weight(ws))).collect()
}

/// `bilateral_u8_planar` with AVX-512 allowed or not (the tests compare the two paths).
fn bilateral_u8_planar_on(src: &ImageU8, r: usize, win: &[(isize, isize, f32)], cc: f64, wide: bool) -> ImageU8 {
    let (w, h, c) = (src.width, src.height, src.channels);
    #[cfg(target_arch = "x86_64")]
    if wide && w >= 16 {
        return bilateral_u8_wide(src, r, win, cc);
    }
    let _ = wide;
    let planes: Vec<Vec<u8>> = (0..c).map(|k| pad_plane(&src.data, w, h, c, k, r)).collect();
    let kc = (cc * std::f64::consts::LOG2_E) as f32;
    let job = U8Bilateral { planes: &planes, w, r, c, win, kc };
    let mut out = vec![0u8; w * h * c];
    out.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| job.row(y, row));
    ImageU8 { width: w, height: h, channels: c, data: out }
}

/// The 8-bit bilateral with AVX-512 (rows of at least 16 pixels): each pixel's sums in
/// registers over the whole window, 16 pixels at a time, on f32 copies of the padded planes
/// (so that the distance D, an exact integer, and the values need no conversions per tap);
/// the weight 2^(kc D² + log2 ws) by reduce, a degree-5 polynomial and scalef; the sums by
/// fused multiply-adds. 22 vector operations per 16 RGB weights, where the portable loop's
/// operations (kept per lane until now, for identical bytes) took 37; against OpenCV the
/// grey test image stays identical and the RGB one has 9 of 786,432 values 1 apart.
/// OpenCV's table of colour weights, gathered, measured 2x slower here (a 16-lane gather
/// costs about 30 cycles on this machine). 2048², 1 thread, best of 10, 3 paired runs:
/// grey 61-96 -> 34-37 ms, RGB 119-122 -> 68-72 ms (the banded copy below; one image-sized
/// f32 copy gave 97-103 with 2 MB pages and 110-120 without).
#[cfg(target_arch = "x86_64")]
fn bilateral_u8_wide(src: &ImageU8, r: usize, win: &[(isize, isize, f32)], cc: f64) -> ImageU8 {
    // Output rows per task: each task pads its own band of rows (plus the 2r around it)
    // into a buffer of about 1 MB at this size (RGB, 2048 wide), which stays in the
    // caches and is reused, instead of an image-sized copy (50 MB for RGB 2048²: above
    // glibc's largest mmap threshold, so mapped and page-faulted in again on every call).
    const BAND: usize = 32;
    let (w, h, c) = (src.width, src.height, src.channels);
    let kc = (cc * std::f64::consts::LOG2_E) as f32;
    let layout = ScaledPlanes::layout(w, BAND, r);
    let taps = flat_taps(win, layout.0, f32::log2);
    // Written without zeroing first (see `separable`).
    let mut out = Vec::with_capacity(w * h * c);
    out.spare_capacity_mut()[..w * h * c].par_chunks_mut(w * c * BAND).enumerate().for_each_init(
        || ScaledPlanes { data: Vec::new(), pitch: layout.0, stride: layout.1 },
        |planes, (band, rows)| {
            let y0 = band * BAND;
            planes.fill(src, y0, rows.len() / (w * c), r);
            let job = U8BilateralWide { planes, w, r, taps: &taps, kc };
            for (j, row) in rows.chunks_mut(w * c).enumerate() {
                // SAFETY: the caller detected AVX-512F and DQ; rows are at least 16 pixels wide.
                unsafe { if c == 3 { job.row_avx512::<3>(j, row) } else { job.row_avx512::<1>(j, row) } }
            }
        },
    );
    // SAFETY: the row function writes every byte of its row.
    unsafe { out.set_len(w * h * c) };
    ImageU8 { width: w, height: h, channels: c, data: out }
}

/// A band of an 8-bit image's rows, its channels as f32 planes, padded by r
/// with REFLECT_101, in one buffer laid out against the L1 cache's 4 KB set period: the
/// rows of a window and the planes fall in different cache sets (a plain pitch of w + 2r
/// floats put a 2048-wide window's 27 row segments in about 6 of the 64 sets).
#[cfg(target_arch = "x86_64")]
struct ScaledPlanes {
    data: Vec<f32>,
    /// Floats per padded row.
    pitch: usize,
    /// Floats from one plane's start to the next.
    stride: usize,
}

#[cfg(target_arch = "x86_64")]
impl ScaledPlanes {
    const SET_PERIOD: usize = 1024; // floats: 4 KB
    const LINE: usize = 16; // floats: 64 B

    /// (pitch, stride) for bands of up to `band` rows of width w.
    fn layout(w: usize, band: usize, r: usize) -> (usize, usize) {
        let period_lines = Self::SET_PERIOD / Self::LINE;
        // A pitch of L lines modulo the period puts the 2r + 1 rows of a window L sets
        // apart; L = 3..: a block's row segment spans 2 or 3 lines.
        let spread = (period_lines / (2 * r + 1)).max(3);
        let mut pitch = (w + 2 * r).next_multiple_of(Self::LINE);
        while !(3..=spread).contains(&(pitch / Self::LINE % period_lines)) {
            pitch += Self::LINE;
        }
        // Planes a third of the period apart.
        let mut stride = ((band + 2 * r) * pitch).next_multiple_of(Self::LINE);
        while stride / Self::LINE % period_lines != period_lines / 3 {
            stride += Self::LINE;
        }
        (pitch, stride)
    }

    /// Pads source rows y0 - r .. y0 + rows + r (reflected at the image's edges) into the
    /// buffer: padded row j of the band is source row y0 + j - r.
    fn fill(&mut self, src: &ImageU8, y0: usize, rows: usize, r: usize) {
        let (w, h, c) = (src.width, src.height, src.channels);
        let (pitch, stride) = (self.pitch, self.stride);
        assert!((rows + 2 * r) * pitch <= stride && pitch >= w + 2 * r);
        // Sized (zeros in the gaps after rows and planes, which no load reads) once per buffer.
        self.data.resize(stride * c, 0.0);
        for k in 0..c {
            let plane = &mut self.data[k * stride..][..(rows + 2 * r) * pitch];
            for (j, row) in plane.chunks_exact_mut(pitch).enumerate() {
                let sy = reflect101((y0 + j) as isize - r as isize, h);
                let srow = &src.data[sy * w * c..][..w * c];
                for x in 0..r {
                    row[x] = srow[reflect101(x as isize - r as isize, w) * c + k] as f32;
                    row[r + w + x] = srow[reflect101((w + x) as isize, w) * c + k] as f32;
                }
                // Constant strides, so that the loops vectorise.
                let inside = &mut row[r..r + w];
                if c == 1 {
                    for (d, &v) in inside.iter_mut().zip(srow) {
                        *d = v as f32;
                    }
                } else {
                    for (d, px) in inside.iter_mut().zip(srow.chunks_exact(3)) {
                        *d = px[k] as f32;
                    }
                }
            }
        }
    }

    fn plane(&self, k: usize) -> &[f32] {
        &self.data[k * self.stride..][..self.stride]
    }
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
    unsafe fn row_avx512<const C: usize>(&self, y: usize, row: &mut [MaybeUninit<u8>]) {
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

/// Whether the CPU has AVX-512F, BW, DQ and VL: the vectorised filter loops are then also
/// compiled for it and dispatched at run time.
fn avx512_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512vl");
    #[cfg(not(target_arch = "x86_64"))]
    false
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
    // offset, which the compiler vectorises (8 pixels per AVX2 instruction). Measured at
    // 2048² grey on 2 threads: 816 ms for the earlier pixel-major loop with a table exp.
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
    out.data.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        let mut num = vec![vec![0f32; w]; c];
        let mut den = vec![0f32; w];
        let (mut dg, mut dv, mut wt) = (vec![0f32; w], vec![0f32; w], vec![0f32; w]);
        let at = |dy: isize, dx: isize| -> std::ops::Range<usize> {
            let s = ((y + r) as isize + dy) as usize * pw + (r as isize + dx) as usize;
            s..s + w
        };
        for &(dy, dx, ws) in &win {
            dg.fill(0.0);
            for g in pg {
                let (q, p) = (&g[at(dy, dx)], &g[at(0, 0)]);
                for ((d, q), p) in dg.iter_mut().zip(q).zip(p) {
                    *d += (q - p).abs();
                }
            }
            if let Some(cv) = cv {
                dv.fill(0.0);
                for sp in &ps {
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
            for (n, sp) in num.iter_mut().zip(&ps) {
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
    });
    out
}

/// The plain 3-channel float bilateral (the film's case) on padded planes, fused: per
/// 256-pixel segment and window offset one pass computes the distance, the weight and all
/// four sums, where the general loop above makes ten passes over row-long buffers per offset.
/// The arithmetic per pixel is the general loop's, in its order, so the bits are the same.
/// Measured 2048² RGB, 2 threads, paired runs: 175-279 -> 136-167 ms. Its row and segment
/// scaffolding repeats `bilateral_u8_planar`'s: one shared driver taking the per-offset loop
/// as a closure measured ~10% slower on the 8-bit RGB filter. With AVX-512, rows go to
/// `rgb_f32_row_avx512` instead (the same bits, about twice as fast).
fn bilateral_rgb_f32(ps: &[Vec<f32>], w: usize, h: usize, r: usize, win: &[(isize, isize, f32)], cc: f32) -> Vec<f32> {
    const SEG: usize = 256;
    let pw = w + 2 * r;
    let wide = avx512_available() && w >= 16;
    let taps = flat_taps(win, pw, |ws| ws);
    let mut out = vec![0f32; w * h * 3];
    out.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| {
        #[cfg(target_arch = "x86_64")]
        if wide {
            // SAFETY: AVX-512F was detected above, and rows are at least 16 pixels wide.
            return unsafe { rgb_f32_row_avx512(ps, w, r, &taps, cc, y, row) };
        }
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
    });
    out
}

/// Row y of `bilateral_rgb_f32` with AVX-512: 16 pixels at a time with their four sums in
/// registers over the whole window (the last block overlaps the one before it), instead of
/// a pass over four sum arrays per offset. Each lane does the portable loop's operations in
/// its order, `exp_neg` included, so the bits are the same. Measured 2048² astronaut,
/// paired runs, min of 7: 1 thread 254-349 -> 157-234 ms, 2 threads 180-191 -> 93-105 ms.
/// Needs w >= 16.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn rgb_f32_row_avx512(
    ps: &[Vec<f32>],
    w: usize,
    r: usize,
    taps: &[(isize, f32)],
    cc: f32,
    y: usize,
    row: &mut [f32],
) {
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
/// Measured 2048² grey (camera), paired runs, minimum of 7: 1 thread 61-80 -> 43-68 ms,
/// 2 threads 31-46 -> 25-44 ms, against the earlier loop that used the weight's symmetry
/// (each pair's weight computed once and added at both ends: half the weights, but four
/// loads and four stores of row-long sums per pair, which made it memory-bound: AVX-512
/// had gained it only 11%, and this exp nothing). The fraction by reduce instead of
/// roundscale and a subtraction: 1 thread 38.9-39.9 -> 34.8-36.8 ms (3 best of 6 paired runs).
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
    let wide = avx512_available() && w >= 16 * GREY_REGS;
    // Written without zeroing first (see `separable`).
    let mut out = Vec::with_capacity(w * h);
    out.spare_capacity_mut()[..w * h].par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        #[cfg(target_arch = "x86_64")]
        if wide {
            // SAFETY: AVX-512F was detected above, and rows are at least 32 pixels wide.
            return unsafe { job.row_avx512::<SAME>(y, row) };
        }
        job.row::<SAME>(y, row)
    });
    // SAFETY: both row functions write every pixel of their row (blocks cover 0..w).
    unsafe { out.set_len(w * h) };
    out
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
    /// Output row y, portable: blocks of LANES pixels (the last one overlapping the one
    /// before it, which only recomputes the same values), or single pixels on narrow images.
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
    unsafe fn row_avx512<const SAME: bool>(&self, y: usize, row: &mut [MaybeUninit<f32>]) {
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

/// 2^e on 16 lanes for e in [-125, 0] (the callers clamp): p(e - floor e) · 2^floor(e), the
/// fraction in one instruction (reduce, floor mode) and the scaling in another (scalef floors
/// its exponent itself). `poly` is 2^f on [0, 1), highest power first (`EXP2_UNIT_POLY`,
/// `EXP2_FINE_UNIT_POLY`). Not bit-equal to the portable `exp2_neg`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
fn exp2_floor_avx512<const N: usize>(
    e: std::arch::x86_64::__m512,
    poly: &[std::arch::x86_64::__m512; N],
) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    let f = _mm512_reduce_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(e);
    let p = poly[1..].iter().fold(poly[0], |acc, &k| _mm512_fmadd_ps(acc, f, k));
    _mm512_scalef_ps(p, e)
}

/// `exp2_neg` / `exp2_fine` on 16 lanes, operation for operation (`poly` is the polynomial,
/// highest power first), so vectorised loops built on it keep the portable loops' bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn exp2_split_avx512<const N: usize>(
    t: std::arch::x86_64::__m512,
    poly: &[std::arch::x86_64::__m512; N],
) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    let (lo, magic) = (_mm512_set1_ps(-125.0), _mm512_set1_ps(12_582_912.0));
    // f32::max(t, -125) is -125 for a NaN t, as max_ps with -125 second.
    let tc = _mm512_max_ps(t, lo);
    let y = _mm512_add_ps(tc, magic);
    let f = _mm512_sub_ps(tc, _mm512_sub_ps(y, magic));
    let scale =
        _mm512_castsi512_ps(_mm512_slli_epi32::<23>(_mm512_add_epi32(_mm512_castps_si512(y), _mm512_set1_epi32(127))));
    let p = poly[1..].iter().fold(poly[0], |acc, &k| _mm512_fmadd_ps(acc, f, k));
    _mm512_maskz_mul_ps(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(t, lo), p, scale)
}

/// exp(-x) for x ≥ 0 (0 for NaN and beyond 86.6).
#[inline(always)]
fn exp_neg(x: f32) -> f32 {
    exp2_neg(-x * std::f32::consts::LOG2_E)
}

/// For 2^t with t ≤ 0 (0 below -125 and for NaN, in the callers): the fraction
/// f = t - round(t) in [-0.5, 0.5], whose 2^f a polynomial fitted at Chebyshev nodes gives,
/// and 2^round(t) from the exponent bits, with no float-to-int conversion (Rust's saturating
/// `as` would stop the loops around it from vectorising): adding 1.5·2^23 rounds t to an
/// integer held in the low mantissa bits, and (bits + 127) << 23 is then 2^round(t).
#[inline(always)]
fn exp2_split(t: f32) -> (f32, f32) {
    const MAGIC: f32 = 12_582_912.0; // 1.5 · 2^23
    let tc = t.max(-125.0);
    let y = tc + MAGIC;
    (tc - (y - MAGIC), f32::from_bits(y.to_bits().wrapping_add(127) << 23))
}

/// 2^f on [-0.5, 0.5], degree 4, highest power first: relative error 3.8e-6.
const EXP2_POLY: [f32; 5] = [0.009_676_037, 0.055_922_035, 0.240_221_07, 0.693_121, 1.0];

/// 2^f on [0, 1), degree 4, highest power first (minimax, Remez): relative error 2.7e-6.
const EXP2_UNIT_POLY: [f32; 5] = [0.013_534_168, 0.052_011_46, 0.241_442_75, 0.693_003_83, 1.000_002_6];

/// 2^f on [0, 1), degree 5, highest power first (minimax): relative error 1.8e-7 in f32.
const EXP2_FINE_UNIT_POLY: [f32; 6] =
    [0.001_893_754, 0.008_949_591, 0.055_860_337, 0.240_141_82, 0.693_154_5, 0.999_999_9];

/// 2^t by `EXP2_POLY`. (Horner written out: a loop over the coefficients left the 8-bit
/// bilateral's loop scalar, 35x slower.)
#[inline(always)]
fn exp2_neg(t: f32) -> f32 {
    let (f, scale) = exp2_split(t);
    let [c0, c1, c2, c3, c4] = EXP2_POLY;
    let p = c0.mul_add(f, c1).mul_add(f, c2).mul_add(f, c3).mul_add(f, c4);
    if t > -125.0 { p * scale } else { 0.0 }
}

/// 2^f on [-0.5, 0.5], degree 5, highest power first: relative error 2.5e-7.
const EXP2_FINE_POLY: [f32; 6] =
    [0.001_340_043_2, 0.009_676_037, 0.055_503_27, 0.240_221_07, std::f32::consts::LN_2, 1.0];

/// 2^t by `EXP2_FINE_POLY`. Degree 5: relative error 2.5e-7, about f32 rounding; fine enough for the 8-bit
/// bilateral's weights, whose sums are rounded to integers like OpenCV's table of f32
/// exponentials.
#[inline(always)]
fn exp2_fine(t: f32) -> f32 {
    let (f, scale) = exp2_split(t);
    let [c0, c1, c2, c3, c4, c5] = EXP2_FINE_POLY;
    let p = c0.mul_add(f, c1).mul_add(f, c2).mul_add(f, c3).mul_add(f, c4).mul_add(f, c5);
    if t > -125.0 { p * scale } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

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
                    let wt = (-((dy * dy + dx * dx) as f64) / (2.0 * ss * ss)).exp()
                        * (-dist * dist / (2.0 * sc * sc)).exp();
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
        for &(w, h) in
            &[(1, 1), (1, 7), (7, 1), (2, 3), (5, 9), (13, 66), (16, 1), (20, 9), (70, 130), (3, 129), (300, 5)]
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
                // The dispatched path (AVX-512's table where the CPU has it) and the portable
                // one each round the exact filter's value.
                let (r8, win) = disc(9, 3.0);
                let portable = bilateral_u8_planar_on(&img, r8, &win, -0.5 / (25.0 * 25.0), false);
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
}
