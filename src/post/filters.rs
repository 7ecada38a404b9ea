//! Gaussian and bilateral filters, OpenCV-compatible.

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

/// Copies rows (w x c interleaved) into a buffer padded by `r` pixels left and right with
/// REFLECT_101, so convolution loops run without border branches.
fn pad_row<T: Copy>(src: &[T], w: usize, c: usize, r: usize, out: &mut Vec<T>) {
    out.clear();
    for x in 0..w + 2 * r {
        let xx = reflect101(x as isize - r as isize, w);
        out.extend_from_slice(&src[xx * c..xx * c + c]);
    }
}

/// Separable convolution with the taps outermost and a contiguous inner loop over the row,
/// which the compiler vectorises. `A` is the accumulator type.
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
    let r = k.len() / 2;
    let rc = w * c;
    let mut rows = vec![A::default(); rc * h];
    rows.par_chunks_mut(rc).enumerate().for_each_init(Vec::new, |pad, (y, row)| {
        pad_row(&src[y * rc..(y + 1) * rc], w, c, r, pad);
        let padded: Vec<A> = pad.iter().map(|&v| to_acc(v)).collect();
        for (t, &kv) in k.iter().enumerate() {
            let s = &padded[t * c..t * c + rc];
            for (o, &v) in row.iter_mut().zip(s) {
                *o = *o + kv * v;
            }
        }
    });
    let mut out = vec![T::default(); rc * h];
    out.par_chunks_mut(rc).enumerate().for_each_init(
        || vec![A::default(); rc],
        |acc, (y, row)| {
            acc.iter_mut().for_each(|a| *a = A::default());
            for (t, &kv) in k.iter().enumerate() {
                let yy = reflect101(y as isize + t as isize - r as isize, h);
                for (a, &v) in acc.iter_mut().zip(&rows[yy * rc..(yy + 1) * rc]) {
                    *a = *a + kv * v;
                }
            }
            for (o, &a) in row.iter_mut().zip(acc.iter()) {
                *o = finish(a);
            }
        },
    );
    out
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

/// The image padded by `r` on every side with REFLECT_101 (row-major, interleaved).
fn pad_image<T: Copy>(src: &[T], w: usize, h: usize, c: usize, r: usize) -> Vec<T> {
    let pw = w + 2 * r;
    let mut out = Vec::with_capacity(pw * (h + 2 * r) * c);
    let mut row = Vec::new();
    for y in 0..h + 2 * r {
        let yy = reflect101(y as isize - r as isize, h);
        pad_row(&src[yy * w * c..(yy + 1) * w * c], w, c, r, &mut row);
        out.extend_from_slice(&row);
    }
    out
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
    let (r, win) = disc(d, sigma_space);
    let (w, h, c) = (src.width, src.height, src.channels);
    let cc = -0.5 / (sigma_color * sigma_color);
    let color: Vec<f32> = (0..256 * c).map(|i| ((i * i) as f64 * cc).exp() as f32).collect();
    let pad = pad_image(&src.data, w, h, c, r);
    let pw = w + 2 * r;
    // Offsets into the padded image, relative to the centre pixel, in OpenCV's order.
    let offs: Vec<(isize, f32)> = win.iter().map(|&(dy, dx, ws)| ((dy * pw as isize + dx) * c as isize, ws)).collect();
    let mut out = vec![0u8; w * h * c];
    out.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            let centre = (((y + r) * pw + x + r) * c) as isize;
            let p = &pad[centre as usize..centre as usize + c];
            let mut sum = [0f32; 3];
            let mut wsum = 0f32;
            for &(o, ws) in &offs {
                let q = (centre + o) as usize;
                let q = &pad[q..q + c];
                let dist: usize = (0..c).map(|k| q[k].abs_diff(p[k]) as usize).sum();
                let wt = ws * color[dist];
                for k in 0..c {
                    sum[k] += q[k] as f32 * wt;
                }
                wsum += wt;
            }
            for k in 0..c {
                row[x * c + k] = cv_round((sum[k] / wsum) as f64).clamp(0, 255) as u8;
            }
        }
    });
    ImageU8 { width: w, height: h, channels: c, data: out }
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
    let (ps, pg) = (pad_image(&src.data, w, h, c, r), pad_image(&guide.data, w, h, gc, r));
    let pw = w + 2 * r;
    let offs: Vec<(isize, f32)> = win.iter().map(|&(dy, dx, ws)| (dy * pw as isize + dx, ws)).collect();
    let cc = (0.5 / (sigma_color * sigma_color)) as f32;
    let cv = sigma_value.map(|s| (0.5 / (s * s)) as f32);
    let lut = ExpLut::new();
    let mut out = ImageF32::new(w, h, c);
    out.data.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            let centre = ((y + r) * pw + x + r) as isize;
            let gp = &pg[centre as usize * gc..centre as usize * gc + gc];
            let sp = &ps[centre as usize * c..centre as usize * c + c];
            let mut sum = [0f32; 3];
            let mut wsum = 0f32;
            for &(o, ws) in &offs {
                let i = (centre + o) as usize;
                let gq = &pg[i * gc..i * gc + gc];
                let dist: f32 = (0..gc).map(|k| (gq[k] - gp[k]).abs()).sum();
                let mut arg = dist * dist * cc;
                if let Some(cv) = cv {
                    let dv: f32 = (0..c).map(|k| (ps[i * c + k] - sp[k]).abs()).sum();
                    arg += dv * dv * cv;
                }
                let wt = ws * lut.exp_neg(arg);
                for k in 0..c {
                    sum[k] += ps[i * c + k] * wt;
                }
                wsum += wt;
            }
            for k in 0..c {
                row[x * c + k] = sum[k] / wsum;
            }
        }
    });
    out
}

/// exp(-x) by a table with linear interpolation (OpenCV's float bilateral also tabulates
/// its range weight): 1/256 steps over [0, 32), 0 beyond; error below 2e-6.
struct ExpLut {
    table: Vec<f32>,
}

impl ExpLut {
    const STEPS: f32 = 256.0;
    const MAX: f32 = 32.0;

    fn new() -> Self {
        let n = (Self::MAX * Self::STEPS) as usize + 2;
        ExpLut { table: (0..n).map(|i| (-(i as f64) / Self::STEPS as f64).exp() as f32).collect() }
    }

    #[inline]
    fn exp_neg(&self, x: f32) -> f32 {
        if x.is_nan() || x >= Self::MAX {
            return 0.0;
        }
        let f = x * Self::STEPS;
        let i = f as usize;
        let t = f - i as f32;
        self.table[i] + (self.table[i + 1] - self.table[i]) * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_kernel_for_sigma_2_matches_opencv() {
        assert_eq!(gaussian_ksize(2.0, true), 13);
        assert_eq!(gaussian_ksize(2.0, false), 17);
        assert_eq!(gaussian_kernel_fixed(13, 2.0), vec![1, 2, 7, 16, 31, 45, 52, 45, 31, 16, 7, 2, 1]);
    }
}
