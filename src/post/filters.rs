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

/// 8-bit Gaussian blur, bit-exact with `cv2.GaussianBlur(src, (0, 0), sigma)`: integer row
/// pass, integer column pass, then (x + 2^15) >> 16.
pub fn gaussian_u8(src: &ImageU8, sigma: f64) -> ImageU8 {
    let n = gaussian_ksize(sigma, true);
    let k = gaussian_kernel_fixed(n, sigma);
    let r = (n / 2) as isize;
    let (w, h, c) = (src.width, src.height, src.channels);
    let mut rows = vec![0i32; w * h * c];
    rows.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            for ch in 0..c {
                let mut s = 0i32;
                for (t, &kv) in k.iter().enumerate() {
                    let xx = reflect101(x as isize + t as isize - r, w);
                    s += kv * src.data[(y * w + xx) * c + ch] as i32;
                }
                row[x * c + ch] = s;
            }
        }
    });
    let mut out = vec![0u8; w * h * c];
    out.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            for ch in 0..c {
                let mut s = 0i32;
                for (t, &kv) in k.iter().enumerate() {
                    let yy = reflect101(y as isize + t as isize - r, h);
                    s += kv * rows[(yy * w + x) * c + ch];
                }
                row[x * c + ch] = ((s + (1 << 15)) >> 16).clamp(0, 255) as u8;
            }
        }
    });
    ImageU8 { width: w, height: h, channels: c, data: out }
}

/// Float Gaussian blur with OpenCV's float tap count (17 for sigma 2), separable, in f64.
pub fn gaussian_f32(src: &ImageF32, sigma: f64) -> ImageF32 {
    let n = gaussian_ksize(sigma, false);
    let k = gaussian_kernel(n, sigma);
    let r = (n / 2) as isize;
    let (w, h, c) = (src.width, src.height, src.channels);
    let mut rows = vec![0f64; w * h * c];
    rows.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            for ch in 0..c {
                row[x * c + ch] = k
                    .iter()
                    .enumerate()
                    .map(|(t, kv)| kv * src.data[(y * w + reflect101(x as isize + t as isize - r, w)) * c + ch] as f64)
                    .sum();
            }
        }
    });
    let mut out = ImageF32::new(w, h, c);
    out.data.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            for ch in 0..c {
                row[x * c + ch] = k
                    .iter()
                    .enumerate()
                    .map(|(t, kv)| kv * rows[(reflect101(y as isize + t as isize - r, h) * w + x) * c + ch])
                    .sum::<f64>() as f32;
            }
        }
    });
    out
}

/// The disc of window offsets (dy, dx) with spatial weights, in OpenCV's order.
fn disc(d: i32, sigma_space: f64) -> (i32, Vec<(isize, isize, f32)>) {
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
    (radius, v)
}

/// 8-bit bilateral filter (Tomasi-Manduchi) as `cv2.bilateralFilter(src, d, sigmaColor,
/// sigmaSpace)`: disc window of radius d/2, colour distance |ΔI| (grey) or
/// |ΔB| + |ΔG| + |ΔR| (colour, one weight for all channels), weights in f32, REFLECT_101,
/// sigma_color on the 0..255 scale, rounded to nearest.
pub fn bilateral_u8(src: &ImageU8, d: i32, sigma_color: f64, sigma_space: f64) -> ImageU8 {
    let (_, win) = disc(d, sigma_space);
    let (w, h, c) = (src.width, src.height, src.channels);
    let cc = -0.5 / (sigma_color * sigma_color);
    let color: Vec<f32> = (0..256 * c).map(|i| ((i * i) as f64 * cc).exp() as f32).collect();
    let mut out = vec![0u8; w * h * c];
    out.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            let p = &src.data[(y * w + x) * c..(y * w + x) * c + c];
            let mut sum = [0f32; 3];
            let mut wsum = 0f32;
            for &(dy, dx, ws) in &win {
                let yy = reflect101(y as isize + dy, h);
                let xx = reflect101(x as isize + dx, w);
                let q = &src.data[(yy * w + xx) * c..(yy * w + xx) * c + c];
                let dist: usize = (0..c).map(|k| (q[k] as i32 - p[k] as i32).unsigned_abs() as usize).sum();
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
    let (_, win) = disc(d, sigma_space);
    let (w, h, c) = (src.width, src.height, src.channels);
    let gc = guide.channels;
    let cc = (-0.5 / (sigma_color * sigma_color)) as f32;
    let cv = sigma_value.map(|s| (-0.5 / (s * s)) as f32);
    let mut out = ImageF32::new(w, h, c);
    out.data.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
        for x in 0..w {
            let gp = &guide.data[(y * w + x) * gc..(y * w + x) * gc + gc];
            let sp = &src.data[(y * w + x) * c..(y * w + x) * c + c];
            let mut sum = [0f32; 3];
            let mut wsum = 0f32;
            for &(dy, dx, ws) in &win {
                let yy = reflect101(y as isize + dy, h);
                let xx = reflect101(x as isize + dx, w);
                let i = yy * w + xx;
                let gq = &guide.data[i * gc..i * gc + gc];
                let dist: f32 = (0..gc).map(|k| (gq[k] - gp[k]).abs()).sum();
                let mut wt = ws * (dist * dist * cc).exp();
                if let Some(cv) = cv {
                    let dv: f32 = (0..c).map(|k| (src.data[i * c + k] - sp[k]).abs()).sum();
                    wt *= (dv * dv * cv).exp();
                }
                for k in 0..c {
                    sum[k] += src.data[i * c + k] * wt;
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
