//! Separable convolution (the Gaussian): bands of rows in parallel, a horizontal pass into a
//! ring of rows and a vertical pass out of it, the symmetric taps summed in registers.

use std::mem::MaybeUninit;

use super::super::{ImageF32, ImageU8, reflect101};
use super::kernel::{gaussian_kernel, gaussian_kernel_fixed, gaussian_ksize};
use crate::simd::Level;

/// Separable convolution, each pass summing the taps over blocks of a row in registers
/// (`symmetric_taps`, vectorised by the compiler; with AVX-512 compiled again for it).
/// `A` is the accumulator type. Bands of `SEP_BAND` output rows
/// run in parallel; each filters its source rows horizontally into a ring of the last
/// 2r + 1 rows and sums the ring vertically, so nothing image-sized is kept between the two
/// passes (a whole-image intermediate costs page faults and memory traffic). Each output row is
/// the same arithmetic whatever the banding, so the output does not depend on the threads.
pub(super) fn separable<T, A>(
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
    // With AVX-512 (or AVX2) the same loops are compiled again for it (more lanes; the same
    // operations per element, so the same output).
    let level = crate::simd::level();
    let fill_band = |scratch: &mut SeparableScratch<A>, b: usize, band: &mut [MaybeUninit<T>]| match level {
        // SAFETY: the level says the CPU has the features.
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => unsafe { job.band_avx512(b, band, scratch) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => unsafe { job.band_avx2(b, band, scratch) },
        _ => job.band(b, band, scratch),
    };
    // The output is written without zeroing it first (see `crate::par`).
    // SAFETY: every band writes each of its rows' rc elements (symmetric_taps covers 0..rc).
    unsafe { crate::par::fill(rc * h, rc * SEP_BAND, || (Vec::new(), Vec::new()), fill_band) }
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

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn band_avx2(&self, b: usize, band: &mut [MaybeUninit<T>], scratch: &mut SeparableScratch<A>) {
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
/// read and wrote a row-long sum per tap from the L2 cache and was bound by that traffic.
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
