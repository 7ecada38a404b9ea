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
    let mut pad = vec![0f32; (h + 2) * pw];
    pad.par_chunks_mut(pw).enumerate().for_each(|(yy, prow)| {
        let srow = &src.data[reflect101(yy as isize - 1, h) * w..][..w];
        for (x, d) in prow.iter_mut().enumerate() {
            *d = srow[reflect101(x as isize - 1, w)];
        }
    });
    // Ix², IxIy, Iy² as three planes, each row padded by r (REFLECT_101) for the box sum:
    // every loop below then runs over contiguous rows and vectorises. Same sums in the same
    // order as the direct window loops, so the same floats.
    let r = block / 2;
    let cw = w + 2 * r;
    let (mut xx, mut xy, mut yy) = (vec![0f32; cw * h], vec![0f32; cw * h], vec![0f32; cw * h]);
    xx.par_chunks_mut(cw).zip(xy.par_chunks_mut(cw)).zip(yy.par_chunks_mut(cw)).enumerate().for_each(
        |(y, ((a, b), c))| {
            let (up, mid, dn) = (&pad[y * pw..][..pw], &pad[(y + 1) * pw..][..pw], &pad[(y + 2) * pw..][..pw]);
            for x in 0..w {
                let dx = (up[x + 2] - up[x]) + 2.0 * (mid[x + 2] - mid[x]) + (dn[x + 2] - dn[x]);
                let dy = (dn[x] - up[x]) + 2.0 * (dn[x + 1] - up[x + 1]) + (dn[x + 2] - up[x + 2]);
                let (dx, dy) = (dx * scale, dy * scale);
                (a[x + r], b[x + r], c[x + r]) = (dx * dx, dx * dy, dy * dy);
            }
            for plane in [a, b, c] {
                for x in 0..r {
                    plane[x] = plane[r + reflect101(x as isize - r as isize, w)];
                    plane[r + w + x] = plane[r + reflect101((w + x) as isize, w)];
                }
            }
        },
    );
    // Box sum along rows (dx = -r..=r), then along columns (dy = -r..=r).
    let box_rows = |plane: &[f32]| -> Vec<f32> {
        let mut out = vec![0f32; w * h];
        out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            let src = &plane[y * cw..][..cw];
            for t in 0..=2 * r {
                for (o, &v) in row.iter_mut().zip(&src[t..t + w]) {
                    *o += v;
                }
            }
        });
        out
    };
    let (sa, sb, sc) = (box_rows(&xx), box_rows(&xy), box_rows(&yy));
    let mut resp = vec![0f32; w * h];
    resp.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let (mut a, mut b, mut c) = (vec![0f32; w], vec![0f32; w], vec![0f32; w]);
        for dy in -(r as isize)..=r as isize {
            let yy = reflect101(y as isize + dy, h) * w;
            for (acc, plane) in [(&mut a, &sa), (&mut b, &sb), (&mut c, &sc)] {
                for (o, &v) in acc.iter_mut().zip(&plane[yy..yy + w]) {
                    *o += v;
                }
            }
        }
        for (((o, &a), &b), &c) in row.iter_mut().zip(&a).zip(&b).zip(&c) {
            *o = a * c - b * b - k * (a + c) * (a + c);
        }
    });
    resp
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

/// Canny edges of an 8-bit grey image, as `cv2.Canny(src, low, high)` (aperture 3, L1
/// gradient): integer Sobel with replicated borders, |dx| + |dy| magnitude, non-maximum
/// suppression in 2^15 fixed point along the gradient direction, then 8-connected
/// hysteresis: pixels above `low` that connect to one above `high`. Returns 0/255.
pub fn canny(src: &ImageU8, low: f64, high: f64) -> ImageU8 {
    assert_eq!(src.channels, 1, "Canny runs on one channel");
    let (w, h) = (src.width, src.height);
    // Rows are processed in parallel on padded copies (replicated border for Sobel, zero
    // border for the magnitude), so the inner loops have no border tests. Same integer
    // arithmetic as before: bit-exact with OpenCV. 2048² on 2 threads: 84 ms → see bench post.
    let pw = w + 2;
    let mut pad = vec![0i32; pw * (h + 2)];
    for (yy, prow) in pad.chunks_mut(pw).enumerate() {
        let srow = &src.data[replicate(yy as isize - 1, h) * w..][..w];
        prow[0] = srow[0] as i32;
        prow[pw - 1] = srow[w - 1] as i32;
        for (d, &v) in prow[1..pw - 1].iter_mut().zip(srow) {
            *d = v as i32;
        }
    }
    let mut dxs = vec![0i32; w * h];
    let mut dys = vec![0i32; w * h];
    // Magnitude with a zero border one pixel wide.
    let mut mag = vec![0i32; pw * (h + 2)];
    dxs.par_chunks_mut(w).zip(dys.par_chunks_mut(w)).zip(mag.par_chunks_mut(pw).skip(1).take(h)).enumerate().for_each(
        |(y, ((dxr, dyr), mr))| {
            let (r0, r1, r2) = (&pad[y * pw..][..pw], &pad[(y + 1) * pw..][..pw], &pad[(y + 2) * pw..][..pw]);
            for x in 0..w {
                let dx = (r0[x + 2] - r0[x]) + 2 * (r1[x + 2] - r1[x]) + (r2[x + 2] - r2[x]);
                let dy = (r2[x] - r0[x]) + 2 * (r2[x + 1] - r0[x + 1]) + (r2[x + 2] - r0[x + 2]);
                dxr[x] = dx;
                dyr[x] = dy;
                mr[x + 1] = dx.abs() + dy.abs();
            }
        },
    );
    const TG22: i64 = 13573; // round(tan(22.5°) · 2^15)
    // 0 = not an edge, 1 = candidate, 2 = strong.
    let mut state = vec![0u8; w * h];
    state.par_chunks_mut(w).enumerate().for_each(|(y, srow)| {
        let (mu, mc, md) = (&mag[y * pw..][..pw], &mag[(y + 1) * pw..][..pw], &mag[(y + 2) * pw..][..pw]);
        for x in 0..w {
            let a = mc[x + 1];
            if (a as f64) <= low {
                continue;
            }
            let i = y * w + x;
            let (dx, dy) = (dxs[i] as i64, dys[i] as i64);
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
                srow[x] = if (a as f64) > high { 2 } else { 1 };
            }
        }
    });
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
