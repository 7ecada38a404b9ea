//! The regression denoiser: nonlinearly weighted first-order regression (NFOR; Bitterli,
//! Rousselle, Moon, Iglesias-Guitián, Adler, Mitchell, Jarosz and Novák 2016), written from
//! the paper's description.
//!
//! The film keeps each pixel's samples in two halves (`film::DENOISE_CHANNELS`): radiance,
//! albedo, normal and first-hit distance of each half, and the variance of the radiance.
//! 1. **Features** are the halves' mean, prefiltered by non-local means with the halves'
//!    difference as their variance (a noisy feature, as under depth of field or motion blur,
//!    would otherwise carry its noise into the regression).
//! 2. **Regression**: each half's radiance is fitted, around every pixel p, by a linear
//!    function of the features over a (2r+1)² window, each neighbour q weighted by the
//!    non-local-means similarity of p and q computed on the *other* half (so that a half's
//!    own noise does not choose its weights). Every window's fit is evaluated at all the
//!    pixels of the window, and a pixel's result is the weighted mean of the fits that cover
//!    it (the paper's collaborative filtering).
//! 3. **Selection**: that runs for several NL-means bandwidths (k) and patch radii (f). The
//!    error of each candidate is estimated per pixel without a reference: the filtered half A
//!    against the noisy half B, which is independent of it, less B's variance (and the other
//!    way round). The error maps are smoothed, each pixel takes the candidate of least error,
//!    and the selection maps are smoothed too, so candidates blend at their seams.
//!
//! Everything is a pure function of its input computed tile by tile in a fixed order, so the
//! result does not depend on the thread count. Edges: a window stops at the image border; a
//! patch that crosses it repeats the border pixel.

// Loops over pixels index several planes at once; iterators would obscure them.
#![allow(clippy::needless_range_loop)]

use rayon::prelude::*;

use super::filters::exp_neg;

/// Features of the regression: albedo (3), normal (3), first-hit distance (1).
const NF: usize = 7;
/// Columns of the regression: the constant and the features.
const M: usize = NF + 1;
/// Entries of the upper triangle of the M x M normal matrix.
const MM: usize = M * (M + 1) / 2;
/// The side of the tiles the image is processed in.
const TILE: usize = 16;

/// The denoiser's input, planar: `[channel][pixel]`, row-major, row 0 at the top.
#[derive(Debug, Clone)]
pub struct Input {
    pub width: usize,
    pub height: usize,
    /// Radiance of the two halves of each pixel's samples.
    pub color: [[Vec<f32>; 3]; 2],
    /// Variance of each pixel's radiance over all its samples (of the mean).
    pub variance: [Vec<f32>; 3],
    /// Features of the two halves: albedo RGB, normal XYZ, distance.
    pub features: [[Vec<f32>; NF]; 2],
}

/// A channel the input needs is missing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no channel `{0}`: the denoiser reads the `denoise` AOV (render with [output] aovs = [\"denoise\"])")]
pub struct MissingChannel(pub String);

impl Input {
    /// From channels named as `film::DENOISE_CHANNELS` (an EXR's, or a frame's layer).
    /// Distances are divided by the largest finite one, and pixels no sample hit get 1.
    pub fn from_channels<'a>(
        width: usize,
        height: usize,
        get: impl Fn(&str) -> Option<&'a [f32]>,
    ) -> Result<Input, MissingChannel> {
        let n = width * height;
        let mut ch = |name: &str| -> Result<Vec<f32>, MissingChannel> {
            let v = get(name).filter(|v| v.len() == n).ok_or_else(|| MissingChannel(name.to_string()))?;
            Ok(v.to_vec())
        };
        let rgb = |ch: &mut dyn FnMut(&str) -> Result<Vec<f32>, MissingChannel>, p: &str, s: [&str; 3]| {
            Ok::<_, MissingChannel>([
                ch(&format!("{p}.{}", s[0]))?,
                ch(&format!("{p}.{}", s[1]))?,
                ch(&format!("{p}.{}", s[2]))?,
            ])
        };
        const C: [&str; 3] = ["R", "G", "B"];
        const X: [&str; 3] = ["X", "Y", "Z"];
        let color = [rgb(&mut ch, "denoise.A", C)?, rgb(&mut ch, "denoise.B", C)?];
        let variance = rgb(&mut ch, "denoise.variance", C)?;
        let mut features: [[Vec<f32>; NF]; 2] = Default::default();
        for (h, half) in ["A", "B"].iter().enumerate() {
            let [a0, a1, a2] = rgb(&mut ch, &format!("denoise.albedo.{half}"), C)?;
            let [n0, n1, n2] = rgb(&mut ch, &format!("denoise.normal.{half}"), X)?;
            let d = ch(&format!("denoise.depth.{half}"))?;
            features[h] = [a0, a1, a2, n0, n1, n2, d];
        }
        let far = features.iter().flat_map(|f| f[6].iter()).filter(|d| d.is_finite()).fold(0f32, |m, &d| m.max(d));
        for f in features.iter_mut() {
            for d in f[6].iter_mut() {
                *d = if d.is_finite() && far > 0.0 { *d / far } else { 1.0 };
            }
        }
        let mut input = Input { width, height, color, variance, features };
        input.sanitise();
        Ok(input)
    }

    /// Non-finite values (a sample the film dropped would not leave one; a file might) as 0.
    fn sanitise(&mut self) {
        let planes =
            self.color.iter_mut().flatten().chain(self.variance.iter_mut()).chain(self.features.iter_mut().flatten());
        for p in planes {
            for v in p.iter_mut() {
                if !v.is_finite() {
                    *v = 0.0;
                }
            }
        }
    }
}

/// One NL-means candidate: bandwidth `k` (larger: more smoothing) and patch radius `f`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub k: f32,
    pub f: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The regression window's radius: (2r+1)² neighbours.
    pub radius: usize,
    pub candidates: Vec<Candidate>,
    /// Outlier clamping before the regression (`post::outliers`), with this threshold;
    /// `None` keeps every sample's energy.
    pub outliers: Option<f32>,
}

impl Default for Settings {
    /// The paper's candidates (k in {0.5, 1}, patches of 3 x 3 and 7 x 7) over a 7 x 7 window
    /// rather than its 19 x 19: on the Cornell box and the material kits at 16 spp the
    /// smaller window's relMSE against the references is lower or level on four of five
    /// (a first-order fit of the lighting over a wide window is biased where it curves), at
    /// a fraction of the cost (`bake bench denoise`, benches/results).
    fn default() -> Self {
        let c = |k, f| Candidate { k, f };
        Settings { radius: 3, candidates: vec![c(0.5, 1), c(0.5, 3), c(1.0, 1), c(1.0, 3)], outliers: None }
    }
}

/// A rectangle of pixels, half-open, possibly reaching outside the image.
#[derive(Debug, Clone, Copy)]
struct Rect {
    x0: isize,
    y0: isize,
    x1: isize,
    y1: isize,
}

impl Rect {
    fn w(&self) -> usize {
        (self.x1 - self.x0) as usize
    }
    fn h(&self) -> usize {
        (self.y1 - self.y0) as usize
    }
    fn shifted(&self, dx: isize, dy: isize) -> Rect {
        Rect { x0: self.x0 + dx, y0: self.y0 + dy, x1: self.x1 + dx, y1: self.y1 + dy }
    }
    fn grown(&self, by: usize) -> Rect {
        let b = by as isize;
        Rect { x0: self.x0 - b, y0: self.y0 - b, x1: self.x1 + b, y1: self.y1 + b }
    }
}

/// What NL-means weights are computed on: channels and the variance of each.
struct Guide<'a> {
    value: Vec<&'a [f32]>,
    variance: Vec<&'a [f32]>,
}

/// NL-means weights (Rousselle, Knaus and Zwicker 2012, the form NFOR uses) of the pairs
/// (p, p + o) for every p of `rect` into `out` (row-major over `rect`): the patch distance
/// d² = mean over the patch and the channels of
/// ((u_p - u_q)² - (v_p + min(v_p, v_q))) / (ε + k² (v_p + v_q)), and w = exp(-max(d², 0)).
/// A pair with p or p + o outside the image weighs 0.
#[allow(clippy::too_many_arguments)]
fn weights(
    g: &Guide,
    (w, h): (usize, usize),
    c: Candidate,
    rect: Rect,
    (ox, oy): (isize, isize),
    scratch: &mut Vec<f32>,
    rows: &mut Vec<f32>,
    out: &mut [f32],
) {
    let ext = rect.grown(c.f);
    let (ew, eh) = (ext.w(), ext.h());
    scratch.clear();
    scratch.resize(ew * eh, 0.0);
    let clampx = |x: isize| x.clamp(0, w as isize - 1) as usize;
    let clampy = |y: isize| y.clamp(0, h as isize - 1) as usize;
    let k2 = c.k * c.k;
    let inv_ch = 1.0 / g.value.len() as f32;
    // The per-pixel distance term, on the rectangle grown by the patch radius.
    let xs: Vec<(usize, usize)> = (ext.x0..ext.x1).map(|x| (clampx(x), clampx(x + ox))).collect();
    for (yy, y) in (ext.y0..ext.y1).enumerate() {
        let (rp, rq) = (clampy(y) * w, clampy(y + oy) * w);
        let row = &mut scratch[yy * ew..(yy + 1) * ew];
        for (u, v) in g.value.iter().zip(&g.variance) {
            for (xx, &(xp, xq)) in xs.iter().enumerate() {
                let (up, uq, vp, vq) = (u[rp + xp], u[rq + xq], v[rp + xp], v[rq + xq]);
                let d = up - uq;
                row[xx] += inv_ch * (d * d - (vp + vp.min(vq))) / (1e-10 + k2 * (vp + vq));
            }
        }
    }
    // The patch sums: a box of (2f+1)² by a running sum across, then down.
    let side = 2 * c.f + 1;
    let (rw, rh) = (rect.w(), rect.h());
    rows.clear();
    rows.resize(rw * eh, 0.0);
    for yy in 0..eh {
        let src = &scratch[yy * ew..(yy + 1) * ew];
        let dst = &mut rows[yy * rw..(yy + 1) * rw];
        let mut s: f32 = src[..side].iter().sum();
        dst[0] = s;
        for x in 1..rw {
            s += src[x + side - 1] - src[x - 1];
            dst[x] = s;
        }
    }
    let norm = 1.0 / (side * side) as f32;
    for x in 0..rw {
        let mut s: f32 = (0..side).map(|yy| rows[yy * rw + x]).sum();
        out[x] = s;
        for y in 1..rh {
            s += rows[(y + side - 1) * rw + x] - rows[(y - 1) * rw + x];
            out[y * rw + x] = s;
        }
    }
    for (y, py) in (rect.y0..rect.y1).enumerate() {
        let inside_y = py >= 0 && py < h as isize && py + oy >= 0 && py + oy < h as isize;
        for (x, px) in (rect.x0..rect.x1).enumerate() {
            let inside = inside_y && px >= 0 && px < w as isize && px + ox >= 0 && px + ox < w as isize;
            let o = &mut out[y * rw + x];
            *o = if inside { exp_neg((*o * norm).max(0.0)) } else { 0.0 };
        }
    }
}

/// The tiles of a w x h image, in row-major order.
fn tiles(w: usize, h: usize) -> Vec<Rect> {
    let mut t = Vec::new();
    for y in (0..h).step_by(TILE) {
        for x in (0..w).step_by(TILE) {
            t.push(Rect {
                x0: x as isize,
                y0: y as isize,
                x1: (x + TILE).min(w) as isize,
                y1: (y + TILE).min(h) as isize,
            });
        }
    }
    t
}

/// Writes each tile's result (row-major over the tile) into a w x h plane set.
fn scatter(w: usize, h: usize, channels: usize, tiles: &[Rect], results: Vec<Vec<Vec<f32>>>) -> Vec<Vec<f32>> {
    let mut out = vec![vec![0f32; w * h]; channels];
    for (r, res) in tiles.iter().zip(results) {
        for (c, plane) in res.iter().enumerate() {
            for y in 0..r.h() {
                let row = (r.y0 as usize + y) * w + r.x0 as usize;
                out[c][row..row + r.w()].copy_from_slice(&plane[y * r.w()..(y + 1) * r.w()]);
            }
        }
    }
    out
}

/// The window's offsets, in a fixed order.
fn offsets(r: usize) -> Vec<(isize, isize)> {
    let r = r as isize;
    (-r..=r).flat_map(|y| (-r..=r).map(move |x| (x, y))).collect()
}

/// NL-means: every channel of `values` averaged over the window of radius `r` with the
/// weights `g` gives (the pixel itself included, with weight 1).
fn nl_means(g: &Guide, (w, h): (usize, usize), c: Candidate, r: usize, values: &[&[f32]]) -> Vec<Vec<f32>> {
    let tl = tiles(w, h);
    let offs = offsets(r);
    let results: Vec<Vec<Vec<f32>>> = tl
        .par_iter()
        .map(|&rect| {
            let (rw, rh) = (rect.w(), rect.h());
            let mut acc = vec![vec![0f32; rw * rh]; values.len()];
            let mut wsum = vec![0f32; rw * rh];
            let (mut s1, mut s2, mut wt) = (Vec::new(), Vec::new(), vec![0f32; rw * rh]);
            for &(ox, oy) in &offs {
                weights(g, (w, h), c, rect, (ox, oy), &mut s1, &mut s2, &mut wt);
                for y in 0..rh {
                    let q = (rect.y0 + y as isize + oy) as usize;
                    for x in 0..rw {
                        let i = y * rw + x;
                        let wi = wt[i];
                        if wi == 0.0 {
                            continue;
                        }
                        let qi = q * w + (rect.x0 + x as isize + ox) as usize;
                        wsum[i] += wi;
                        for (a, v) in acc.iter_mut().zip(values) {
                            a[i] += wi * v[qi];
                        }
                    }
                }
            }
            for a in acc.iter_mut() {
                for (v, s) in a.iter_mut().zip(&wsum) {
                    *v /= s.max(1e-20);
                }
            }
            acc
        })
        .collect();
    scatter(w, h, values.len(), &tl, results)
}

/// Solves (A + λ diag(0, 1, ..)) β = b for a symmetric A given as its upper triangle (row by
/// row), by Cholesky in f64; `None` where the matrix is not positive definite.
fn solve(a: &[f64; MM], b: &[[f64; 3]; M], lambda: f64) -> Option<[[f64; 3]; M]> {
    let mut l = [[0f64; M]; M];
    let at = |i: usize, j: usize| {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        a[i * M - i * (i + 1) / 2 + j]
    };
    for j in 0..M {
        let mut d = at(j, j) + if j > 0 { lambda } else { 0.0 };
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        // (A NaN fails too.)
        if d.partial_cmp(&1e-12) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let d = d.sqrt();
        l[j][j] = d;
        for i in j + 1..M {
            let mut s = at(i, j);
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / d;
        }
    }
    let mut x = *b;
    for c in 0..3 {
        for i in 0..M {
            let mut s = x[i][c];
            for k in 0..i {
                s -= l[i][k] * x[k][c];
            }
            x[i][c] = s / l[i][i];
        }
        for i in (0..M).rev() {
            let mut s = x[i][c];
            for k in i + 1..M {
                s -= l[k][i] * x[k][c];
            }
            x[i][c] = s / l[i][i];
        }
    }
    Some(x)
}

/// Collaborative first-order regression of `y` (3 channels) on `features`, weighted by NL-means
/// on `g` with candidate `c` over the window of radius `r`.
fn regress(
    g: &Guide,
    (w, h): (usize, usize),
    c: Candidate,
    r: usize,
    features: &[Vec<f32>],
    y: &[&[f32]; 3],
) -> Vec<Vec<f32>> {
    let tl = tiles(w, h);
    let offs = offsets(r);
    // Pass 1: each pixel's fit, β as M x 3 coefficients (the constant first).
    let betas: Vec<Vec<[[f32; 3]; M]>> = tl
        .par_iter()
        .map(|&rect| {
            let (rw, rh) = (rect.w(), rect.h());
            let n = rw * rh;
            let mut xtx = vec![[0f32; MM]; n];
            let mut xty = vec![[[0f32; 3]; M]; n];
            let (mut s1, mut s2, mut wt) = (Vec::new(), Vec::new(), vec![0f32; n]);
            for &(ox, oy) in &offs {
                weights(g, (w, h), c, rect, (ox, oy), &mut s1, &mut s2, &mut wt);
                for yy in 0..rh {
                    let py = (rect.y0 as usize + yy) * w;
                    let qy = (rect.y0 + yy as isize + oy) * w as isize;
                    for xx in 0..rw {
                        let i = yy * rw + xx;
                        let wi = wt[i];
                        if wi == 0.0 {
                            continue;
                        }
                        let p = py + rect.x0 as usize + xx;
                        let q = (qy + rect.x0 + xx as isize + ox) as usize;
                        let mut x = [1f32; M];
                        for f in 0..NF {
                            x[f + 1] = features[f][q] - features[f][p];
                        }
                        let a = &mut xtx[i];
                        let mut k = 0;
                        for s in 0..M {
                            let ws = wi * x[s];
                            for t in s..M {
                                a[k] += ws * x[t];
                                k += 1;
                            }
                            for ch in 0..3 {
                                xty[i][s][ch] += ws * y[ch][q];
                            }
                        }
                    }
                }
            }
            (0..n)
                .map(|i| {
                    let a: [f64; MM] = std::array::from_fn(|k| xtx[i][k] as f64);
                    let b: [[f64; 3]; M] = std::array::from_fn(|s| std::array::from_fn(|ch| xty[i][s][ch] as f64));
                    // A ridge of a thousandth of the total weight keeps flat windows (a
                    // feature constant over them) solvable without moving real fits.
                    let fit = solve(&a, &b, 1e-3 * a[0]).unwrap_or_else(|| {
                        let mut m = [[0f64; 3]; M];
                        m[0] = std::array::from_fn(|ch| b[0][ch] / a[0].max(1e-20));
                        m
                    });
                    std::array::from_fn(|s| std::array::from_fn(|ch| fit[s][ch] as f32))
                })
                .collect()
        })
        .collect();
    let mut beta = vec![[[0f32; 3]; M]; w * h];
    for (r, b) in tl.iter().zip(betas) {
        for yy in 0..r.h() {
            let row = (r.y0 as usize + yy) * w + r.x0 as usize;
            beta[row..row + r.w()].copy_from_slice(&b[yy * r.w()..(yy + 1) * r.w()]);
        }
    }
    // Pass 2: every pixel q, the weighted mean of the fits of the windows that hold it: the
    // fit of p = q - o, evaluated at q, with the weight of the pair (p, q).
    let results: Vec<Vec<Vec<f32>>> = tl
        .par_iter()
        .map(|&rect| {
            let (rw, rh) = (rect.w(), rect.h());
            let n = rw * rh;
            let mut acc = vec![[0f32; 3]; n];
            let mut wsum = vec![0f32; n];
            let (mut s1, mut s2, mut wt) = (Vec::new(), Vec::new(), vec![0f32; n]);
            for &(ox, oy) in &offs {
                weights(g, (w, h), c, rect.shifted(-ox, -oy), (ox, oy), &mut s1, &mut s2, &mut wt);
                for yy in 0..rh {
                    for xx in 0..rw {
                        let i = yy * rw + xx;
                        let wi = wt[i];
                        if wi == 0.0 {
                            continue;
                        }
                        let q = (rect.y0 as usize + yy) * w + rect.x0 as usize + xx;
                        let p = ((rect.y0 + yy as isize - oy) as usize) * w + (rect.x0 + xx as isize - ox) as usize;
                        let b = &beta[p];
                        let mut v = b[0];
                        for f in 0..NF {
                            let d = features[f][q] - features[f][p];
                            for ch in 0..3 {
                                v[ch] += b[f + 1][ch] * d;
                            }
                        }
                        wsum[i] += wi;
                        for ch in 0..3 {
                            acc[i][ch] += wi * v[ch];
                        }
                    }
                }
            }
            (0..3).map(|ch| (0..n).map(|i| acc[i][ch] / wsum[i].max(1e-20)).collect()).collect()
        })
        .collect();
    scatter(w, h, 3, &tl, results)
}

/// The denoised radiance, planar RGB.
pub fn denoise(input: &Input, s: &Settings) -> [Vec<f32>; 3] {
    let (w, h) = (input.width, input.height);
    let n = w * h;
    if n == 0 || s.candidates.is_empty() {
        return std::array::from_fn(|c| (0..n).map(|i| 0.5 * (input.color[0][c][i] + input.color[1][c][i])).collect());
    }
    // 1. The features: the halves' mean, by NL-means on itself with the variance the halves'
    // difference shows, a 3 x 3 box of (a - b)² / 4, per group (albedo, normal, distance).
    let mean: Vec<Vec<f32>> =
        (0..NF).map(|f| (0..n).map(|i| 0.5 * (input.features[0][f][i] + input.features[1][f][i])).collect()).collect();
    let var: Vec<Vec<f32>> = (0..NF)
        .map(|f| {
            let d: Vec<f32> = (0..n)
                .map(|i| {
                    let d = input.features[0][f][i] - input.features[1][f][i];
                    0.25 * d * d
                })
                .collect();
            box3(&d, w, h)
        })
        .collect();
    let mut features: Vec<Vec<f32>> = Vec::with_capacity(NF);
    for group in [0..3, 3..6, 6..7] {
        let g = Guide {
            value: group.clone().map(|f| mean[f].as_slice()).collect(),
            variance: group.clone().map(|f| var[f].as_slice()).collect(),
        };
        let vals: Vec<&[f32]> = group.map(|f| mean[f].as_slice()).collect();
        features.extend(nl_means(&g, (w, h), Candidate { k: 0.5, f: 3 }, 5, &vals));
    }
    // 2. Each candidate filters each half, with weights from the other half (whose mean has
    // twice the variance of the whole pixel's).
    let half_var: Vec<Vec<f32>> = input.variance.iter().map(|v| v.iter().map(|x| 2.0 * x).collect()).collect();
    let hv: Vec<&[f32]> = half_var.iter().map(|v| v.as_slice()).collect();
    let clamped = s.outliers.map(|t| input.color.each_ref().map(|half| super::outliers::clamp(half, &hv, (w, h), t)));
    let halves = clamped.as_ref().unwrap_or(&input.color);
    let color = |h: usize| -> [&[f32]; 3] { std::array::from_fn(|c| halves[h][c].as_slice()) };
    let guide = |h: usize| Guide { value: color(h).to_vec(), variance: hv.clone() };
    let mut filtered: Vec<[Vec<Vec<f32>>; 2]> = Vec::new();
    for &c in &s.candidates {
        let a = regress(&guide(1), (w, h), c, s.radius, &features, &color(0));
        let b = regress(&guide(0), (w, h), c, s.radius, &features, &color(1));
        filtered.push([a, b]);
    }
    let out: Vec<Vec<Vec<f32>>> = filtered
        .iter()
        .map(|[a, b]| (0..3).map(|c| (0..n).map(|i| 0.5 * (a[c][i] + b[c][i])).collect()).collect())
        .collect();
    if filtered.len() == 1 {
        let [r, g, b] = <[Vec<f32>; 3]>::try_from(out.into_iter().next().expect("one candidate")).expect("3 channels");
        return [r, g, b];
    }
    // 3. Each candidate's error per pixel: the filtered half against the other, noisy, half
    // less that half's variance, both ways, over the channels.
    let errors: Vec<Vec<f32>> = filtered
        .iter()
        .map(|[a, b]| {
            (0..n)
                .map(|i| {
                    let mut e = 0.0;
                    for c in 0..3 {
                        let (da, db) = (a[c][i] - input.color[1][c][i], b[c][i] - input.color[0][c][i]);
                        e += 0.5 * (da * da + db * db) - half_var[c][i];
                    }
                    e / 3.0
                })
                .collect()
        })
        .collect();
    // The maps are smoothed by NL-means on the first candidate's result, its own residual
    // noise (the filtered halves' difference) as the variance.
    let resid: Vec<Vec<f32>> = (0..3)
        .map(|c| {
            let [a, b] = &filtered[0];
            let d: Vec<f32> = (0..n)
                .map(|i| {
                    let d = a[c][i] - b[c][i];
                    0.25 * d * d
                })
                .collect();
            box3(&d, w, h)
        })
        .collect();
    let g = Guide {
        value: out[0].iter().map(|v| v.as_slice()).collect(),
        variance: resid.iter().map(|v| v.as_slice()).collect(),
    };
    let smooth = Candidate { k: 1.0, f: 3 };
    let errs: Vec<&[f32]> = errors.iter().map(|e| e.as_slice()).collect();
    let errors = nl_means(&g, (w, h), smooth, 1, &errs);
    let mut select: Vec<Vec<f32>> = vec![vec![0f32; n]; filtered.len()];
    for i in 0..n {
        let best = (0..filtered.len()).fold(0, |b, k| if errors[k][i] < errors[b][i] { k } else { b });
        select[best][i] = 1.0;
    }
    let sel: Vec<&[f32]> = select.iter().map(|s| s.as_slice()).collect();
    let select = nl_means(&g, (w, h), smooth, 1, &sel);
    std::array::from_fn(|c| {
        (0..n)
            .map(|i| {
                let (mut v, mut s) = (0f32, 0f32);
                for k in 0..out.len() {
                    v += select[k][i] * out[k][c][i];
                    s += select[k][i];
                }
                v / s.max(1e-20)
            })
            .collect()
    })
}

/// A 3 x 3 box mean (border pixels repeated).
fn box3(v: &[f32], w: usize, h: usize) -> Vec<f32> {
    let mut out = vec![0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for dy in -1..=1isize {
                for dx in -1..=1isize {
                    let yy = (y as isize + dy).clamp(0, h as isize - 1) as usize;
                    let xx = (x as isize + dx).clamp(0, w as isize - 1) as usize;
                    s += v[yy * w + xx];
                }
            }
            out[y * w + x] = s / 9.0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An input whose halves are `col(half, x, y)`, with the features `feat(x, y)` in both
    /// halves and the variance of a pixel's mean `var`.
    fn input(
        w: usize,
        h: usize,
        var: f32,
        col: impl Fn(usize, usize, usize) -> [f32; 3],
        feat: impl Fn(usize, usize) -> [f32; NF],
    ) -> Input {
        let n = w * h;
        let mut inp = Input {
            width: w,
            height: h,
            color: Default::default(),
            variance: std::array::from_fn(|_| vec![var; n]),
            features: Default::default(),
        };
        for half in 0..2 {
            for c in 0..3 {
                inp.color[half][c] = (0..n).map(|i| col(half, i % w, i / w)[c]).collect();
            }
            for f in 0..NF {
                inp.features[half][f] = (0..n).map(|i| feat(i % w, i / w)[f]).collect();
            }
        }
        inp
    }

    /// A small hash to noise, deterministic.
    fn noise(i: usize) -> f32 {
        let mut x = (i as u32).wrapping_mul(0x9e37_79b9) ^ 0x85eb_ca6b;
        x ^= x >> 15;
        x = x.wrapping_mul(0x2c1b_3c6d);
        x ^= x >> 12;
        (x >> 8) as f32 / (1u32 << 24) as f32 - 0.5
    }

    #[test]
    fn the_solver_recovers_a_linear_fit() {
        // y = 2 + 3 x1 - x2 over points where every feature varies: exact.
        let mut a = [0f64; MM];
        let mut b = [[0f64; 3]; M];
        for p in 0..40 {
            let x: [f64; M] =
                std::array::from_fn(|s| if s == 0 { 1.0 } else { ((p * (s + 3) * 7919) % 97) as f64 / 97.0 - 0.5 });
            let y = 2.0 + 3.0 * x[1] - x[2];
            let mut k = 0;
            for s in 0..M {
                for t in s..M {
                    a[k] += x[s] * x[t];
                    k += 1;
                }
                for c in 0..3 {
                    b[s][c] += x[s] * y;
                }
            }
        }
        let beta = solve(&a, &b, 0.0).unwrap();
        for c in 0..3 {
            assert!(
                (beta[0][c] - 2.0).abs() < 1e-9 && (beta[1][c] - 3.0).abs() < 1e-9 && (beta[2][c] + 1.0).abs() < 1e-9
            );
            assert!(beta[3..].iter().all(|v| v[c].abs() < 1e-9));
        }
    }

    #[test]
    fn noise_free_linear_images_come_through_unchanged() {
        // Radiance a linear function of the albedo feature, the same in both halves: each
        // window's fit is exact, so the result is the input.
        let (w, h) = (24, 20);
        let feat = |x: usize, y: usize| {
            let a = ((x * 7 + y * 3) % 11) as f32 / 11.0;
            [a, 0.5, 0.2, 0.0, 0.0, 1.0, 0.3]
        };
        let inp = input(
            w,
            h,
            0.0,
            |_, x, y| {
                let a = feat(x, y)[0];
                [0.1 + 0.8 * a, 0.2 + 0.5 * a, 0.3]
            },
            feat,
        );
        let out = denoise(&inp, &Settings::default());
        for c in 0..3 {
            for i in 0..w * h {
                assert!(
                    (out[c][i] - inp.color[0][c][i]).abs() < 2e-3,
                    "channel {c} pixel {i}: {} vs {}",
                    out[c][i],
                    inp.color[0][c][i]
                );
            }
        }
    }

    #[test]
    fn noise_goes_edges_stay_and_the_mean_holds() {
        // Two flat regions (albedo 0.2 and 0.8, an edge down the middle) under independent
        // noise in each half: the result is near the truth, the edge kept, the mean unmoved.
        let (w, h) = (40, 32);
        let albedo = |x: usize| if x < w / 2 { 0.2 } else { 0.8 };
        let feat = |x: usize, _y: usize| [albedo(x), albedo(x), albedo(x), 0.0, 0.0, 1.0, 0.5];
        // Each half's noise has variance 0.09 / 12, so a pixel's mean half that.
        let inp = input(
            w,
            h,
            0.09 / 24.0,
            |half, x, y| {
                let i = (y * w + x) * 2 + half;
                let v = albedo(x) + 0.3 * noise(i);
                [v, v, v]
            },
            feat,
        );
        let out = denoise(&inp, &Settings::default());
        let (mut err_in, mut err_out, mut mean_in, mut mean_out) = (0f64, 0f64, 0f64, 0f64);
        for i in 0..w * h {
            let truth = albedo(i % w) as f64;
            let noisy = 0.5 * (inp.color[0][0][i] + inp.color[1][0][i]) as f64;
            err_in += (noisy - truth).powi(2);
            err_out += (out[0][i] as f64 - truth).powi(2);
            mean_in += noisy;
            mean_out += out[0][i] as f64;
        }
        assert!(err_out < err_in / 20.0, "MSE {err_out} against the input's {err_in}");
        assert!((mean_out / mean_in - 1.0).abs() < 0.005, "mean {mean_out} against {mean_in}");
        // Either side of the edge stays on its side.
        for y in 0..h {
            assert!((out[0][y * w + w / 2 - 1] - 0.2).abs() < 0.05 && (out[0][y * w + w / 2] - 0.8).abs() < 0.05);
        }
    }

    #[test]
    fn the_result_does_not_depend_on_the_threads() {
        let (w, h) = (37, 29);
        let feat = |x: usize, y: usize| [(x % 5) as f32 / 5.0, 0.3, 0.3, 0.0, (y % 3) as f32 / 3.0, 1.0, 0.5];
        let inp = input(
            w,
            h,
            1.0 / 24.0,
            |half, x, y| {
                let v = 0.5 + noise((y * w + x) * 2 + half);
                [v, v * 0.5, 1.0 - v]
            },
            feat,
        );
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| denoise(&inp, &Settings::default()));
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap()
            .install(|| denoise(&inp, &Settings::default()));
        assert!(one.iter().zip(&three).all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())));
    }
}
