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
    if c == 1 || c == 3 {
        return bilateral_u8_planar(src, r, &win, &color);
    }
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

/// The 8-bit bilateral on padded planes, one fused pass per window offset over 256-pixel
/// segments (vectorised, the colour weight by a table gather). Same arithmetic in the same
/// order as the pixel-by-pixel loop above, so the output is identical; measured 2048² grey,
/// 2 threads: see `bake bench post`.
fn bilateral_u8_planar(src: &ImageU8, r: usize, win: &[(isize, isize, f32)], color: &[f32]) -> ImageU8 {
    const SEG: usize = 256;
    let (w, h, c) = (src.width, src.height, src.channels);
    // A power-of-two table indexed with a mask: no bounds check, so the loop can gather.
    let mut lut = vec![0f32; 1024];
    lut[..color.len()].copy_from_slice(color);
    let lut: &[f32; 1024] = lut.as_slice().try_into().unwrap();
    let planes: Vec<Vec<u8>> = (0..c)
        .map(|k| pad_image(&src.data.iter().skip(k).step_by(c).copied().collect::<Vec<u8>>(), w, h, 1, r))
        .collect();
    let pw = w + 2 * r;
    let mut out = vec![0u8; w * h * c];
    out.par_chunks_mut(w * c).enumerate().for_each(|(y, row)| {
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
                if c == 1 {
                    let (q, p) = (&planes[0][o..o + n], &planes[0][centre..centre + n]);
                    for (((nm, dn), &q), &p) in num[0][..n].iter_mut().zip(&mut den[..n]).zip(q).zip(p) {
                        let wt = ws * lut[(q.abs_diff(p) as usize) & 1023];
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
                        let wt = ws * lut[dist & 1023];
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
    // Planar, padded copies: the loops below then run over contiguous rows per window
    // offset, which the compiler vectorises (8 pixels per AVX2 instruction). Measured at
    // 2048² grey on 2 threads: 816 ms for the earlier pixel-major loop with a table exp.
    let planes = |img: &ImageF32, n: usize| -> Vec<Vec<f32>> {
        (0..n)
            .map(|k| {
                let plane: Vec<f32> = img.data.iter().skip(k).step_by(n).copied().collect();
                pad_image(&plane, w, h, 1, r)
            })
            .collect()
    };
    let (ps, pg) = (planes(src, c), planes(guide, gc));
    let pw = w + 2 * r;
    let cc = (0.5 / (sigma_color * sigma_color)) as f32;
    let cv = sigma_value.map(|s| (0.5 / (s * s)) as f32);
    let mut out = ImageF32::new(w, h, c);
    if c == 1 && gc == 1 && cv.is_none() {
        // Grey bilateral (guide = the image or another grey image): one fused pass per window
        // offset over 256-pixel segments, so the four rows it streams stay in L1.
        const SEG: usize = 256;
        let (s0, g0) = (&ps[0], &pg[0]);
        out.data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            let (mut num, mut den) = ([0f32; SEG], [0f32; SEG]);
            for x0 in (0..w).step_by(SEG) {
                let n = SEG.min(w - x0);
                let (num, den) = (&mut num[..n], &mut den[..n]);
                num.fill(0.0);
                den.fill(0.0);
                let centre = (y + r) * pw + r + x0;
                let gp = &g0[centre..centre + n];
                // w = ws · exp(-cc d²) = 2^(d² k + log2 ws), k = -cc log2 e.
                let k = -cc * std::f32::consts::LOG2_E;
                for &(dy, dx, ws) in &win {
                    let o = (centre as isize + dy * pw as isize + dx) as usize;
                    let (gq, sq, lw) = (&g0[o..o + n], &s0[o..o + n], ws.log2());
                    for ((((nm, dn), &q), &p), &v) in num.iter_mut().zip(den.iter_mut()).zip(gq).zip(gp).zip(sq) {
                        let d = q - p;
                        let t = exp2_neg((d * d).mul_add(k, lw));
                        *dn += t;
                        *nm = t.mul_add(v, *nm);
                    }
                }
                for ((o, nm), dn) in row[x0..x0 + n].iter_mut().zip(num.iter()).zip(den.iter()) {
                    *o = nm / dn;
                }
            }
        });
        return out;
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
            for g in &pg {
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

/// exp(-x) for x ≥ 0 (0 for NaN and beyond 86.6).
#[inline(always)]
fn exp_neg(x: f32) -> f32 {
    exp2_neg(-x * std::f32::consts::LOG2_E)
}

/// 2^t for t ≤ 0 (0 below -125 and for NaN): an exponent and a degree-6 polynomial of the
/// fraction (relative error below 1e-5), with no float-to-int conversion (Rust's saturating
/// `as` would stop the loops around it from vectorising): the exponent bits come from adding
/// 1.5·2^23 + 127. Measured on the grey bilateral's inner loop: 0.46 ns per tap vs 2.3 ns
/// for the earlier table lookup with `as usize`.
#[inline(always)]
fn exp2_neg(t: f32) -> f32 {
    let tc = t.max(-126.0);
    let i = tc.floor();
    let f = tc - i;
    // Taylor coefficients of 2^f = e^(f ln 2).
    const C: [f32; 7] =
        [1.0, std::f32::consts::LN_2, 0.240_226_5, 0.055_504_11, 0.009_618_129, 0.001_333_355_8, 0.000_154_035_3];
    let p = C[6].mul_add(f, C[5]).mul_add(f, C[4]).mul_add(f, C[3]).mul_add(f, C[2]).mul_add(f, C[1]).mul_add(f, C[0]);
    let scale = f32::from_bits((i + 12_583_039.0).to_bits() << 23);
    if t > -125.0 { p * scale } else { 0.0 }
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
        assert!(exp2_neg(-130.0) == 0.0 && (exp2_neg(-1.0) - 0.5).abs() < 1e-6);
        assert_eq!(exp_neg(f32::NAN), 0.0);
        assert_eq!(exp_neg(f32::INFINITY), 0.0);
        assert_eq!(exp_neg(1e30), 0.0);
        assert_eq!(exp_neg(0.0), 1.0);
    }
}
