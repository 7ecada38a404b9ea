//! Harris-Stephens corners and Canny edges, OpenCV-compatible.

use rayon::prelude::*;

use super::{ImageF32, ImageU8, reflect101, replicate};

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
    // Pad by one pixel (REFLECT_101) for the Sobel, then by block/2 for the box sum.
    let pw = w + 2;
    let pad: Vec<f32> = (0..(h + 2) * pw)
        .map(|i| src.data[reflect101((i / pw) as isize - 1, h) * w + reflect101((i % pw) as isize - 1, w)])
        .collect();
    let mut cov = vec![[0f32; 3]; w * h];
    cov.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let (up, mid, dn) =
            (&pad[y * pw..(y + 1) * pw], &pad[(y + 1) * pw..(y + 2) * pw], &pad[(y + 2) * pw..(y + 3) * pw]);
        for (x, out) in row.iter_mut().enumerate() {
            let dx = (up[x + 2] - up[x]) + 2.0 * (mid[x + 2] - mid[x]) + (dn[x + 2] - dn[x]);
            let dy = (dn[x] - up[x]) + 2.0 * (dn[x + 1] - up[x + 1]) + (dn[x + 2] - up[x + 2]);
            let (dx, dy) = (dx * scale, dy * scale);
            *out = [dx * dx, dx * dy, dy * dy];
        }
    });
    // Box sum: rows then columns (same sums as the direct window, summed in another order;
    // float differences stay at rounding level).
    let r = (block / 2) as isize;
    let mut rows = vec![[0f32; 3]; w * h];
    rows.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            let mut m = [0f32; 3];
            for dx in -r..=r {
                let c = cov[y * w + reflect101(x as isize + dx, w)];
                for i in 0..3 {
                    m[i] += c[i];
                }
            }
            *out = m;
        }
    });
    let mut resp = vec![0f32; w * h];
    resp.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            let mut m = [0f32; 3];
            for dy in -r..=r {
                let c = rows[reflect101(y as isize + dy, h) * w + x];
                for i in 0..3 {
                    m[i] += c[i];
                }
            }
            let (a, b, c) = (m[0], m[1], m[2]);
            *out = a * c - b * b - k * (a + c) * (a + c);
        }
    });
    resp
}

/// Corners: R > threshold · max(R) and R >= each of its 8 neighbours (outside = -inf), as
/// [x, y] in row-major order.
pub fn harris_corners(resp: &[f32], w: usize, h: usize, threshold: f32) -> Vec<[usize; 2]> {
    let max = resp.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let t = threshold * max;
    let mut out = Vec::new();
    for y in 0..h {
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
    }
    out
}

/// Canny edges of an 8-bit grey image, as `cv2.Canny(src, low, high)` (aperture 3, L1
/// gradient): integer Sobel with replicated borders, |dx| + |dy| magnitude, non-maximum
/// suppression in 2^15 fixed point along the gradient direction, then 8-connected
/// hysteresis: pixels above `low` that connect to one above `high`. Returns 0/255.
pub fn canny(src: &ImageU8, low: f64, high: f64) -> ImageU8 {
    assert_eq!(src.channels, 1, "Canny runs on one channel");
    let (w, h) = (src.width, src.height);
    let at = |x: isize, y: isize| src.data[replicate(y, h) * w + replicate(x, w)] as i32;
    let mut dxs = vec![0i32; w * h];
    let mut dys = vec![0i32; w * h];
    let mut mag = vec![0i32; w * h];
    for y in 0..h as isize {
        for x in 0..w as isize {
            let dx = (at(x + 1, y - 1) - at(x - 1, y - 1))
                + 2 * (at(x + 1, y) - at(x - 1, y))
                + (at(x + 1, y + 1) - at(x - 1, y + 1));
            let dy = (at(x - 1, y + 1) - at(x - 1, y - 1))
                + 2 * (at(x, y + 1) - at(x, y - 1))
                + (at(x + 1, y + 1) - at(x + 1, y - 1));
            let i = y as usize * w + x as usize;
            dxs[i] = dx;
            dys[i] = dy;
            mag[i] = dx.abs() + dy.abs();
        }
    }
    let m = |x: isize, y: isize| {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize { 0 } else { mag[y as usize * w + x as usize] }
    };
    const TG22: i64 = 13573; // round(tan(22.5°) · 2^15)
    // 0 = not an edge, 1 = candidate, 2 = strong.
    let mut state = vec![0u8; w * h];
    for y in 0..h as isize {
        for x in 0..w as isize {
            let i = y as usize * w + x as usize;
            let a = mag[i];
            if (a as f64) <= low {
                continue;
            }
            let (dx, dy) = (dxs[i] as i64, dys[i] as i64);
            let (ax, ay) = (dx.abs(), dy.abs());
            let tg22x = ax * TG22;
            let y15 = ay << 15;
            let is_max = if y15 < tg22x {
                a > m(x - 1, y) && a >= m(x + 1, y)
            } else if y15 > tg22x + (ax << 16) {
                a > m(x, y - 1) && a >= m(x, y + 1)
            } else if (dx ^ dy) < 0 {
                a > m(x + 1, y - 1) && a > m(x - 1, y + 1)
            } else {
                a > m(x - 1, y - 1) && a > m(x + 1, y + 1)
            };
            if is_max {
                state[i] = if (a as f64) > high { 2 } else { 1 };
            }
        }
    }
    // Hysteresis: flood from strong pixels through 8-connected candidates.
    let mut out = vec![0u8; w * h];
    let mut stack: Vec<usize> = (0..w * h).filter(|&i| state[i] == 2).collect();
    for &i in &stack {
        out[i] = 255;
    }
    while let Some(i) = stack.pop() {
        let (x, y) = ((i % w) as isize, (i / w) as isize);
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (xx, yy) = (x + dx, y + dy);
                if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                    continue;
                }
                let j = yy as usize * w + xx as usize;
                if state[j] >= 1 && out[j] == 0 {
                    out[j] = 255;
                    stack.push(j);
                }
            }
        }
    }
    ImageU8 { width: w, height: h, channels: 1, data: out }
}
