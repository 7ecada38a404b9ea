//! The filters' kernels: OpenCV's Gaussian tap count and taps (float, and the 8-bit fixed
//! point ones), the bilateral filter's disc window and its flat offsets.

use super::super::cv_round;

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

/// The disc of window offsets (dy, dx) with spatial weights, in OpenCV's order.
pub(super) fn disc(d: i32, sigma_space: f64) -> (usize, Vec<(isize, isize, f32)>) {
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

/// The window as flat offsets into a padded plane of row pitch `pw`, with `weight` applied to
/// each spatial weight (e.g. `f32::log2`): computed once per filter call, not per row.
pub(super) fn flat_taps(win: &[(isize, isize, f32)], pw: usize, weight: impl Fn(f32) -> f32) -> Vec<(isize, f32)> {
    win.iter().map(|&(dy, dx, ws)| (dy * pw as isize + dx, weight(ws))).collect()
}
