//! Temporal gathering for denoising sequences: frame f's noisy radiance averaged, pixel by
//! pixel, with what its neighbours f − k .. f + k saw of the same surface point, so that the
//! denoiser sees more samples per pixel and its result does not flicker from frame to frame.
//!
//! The neighbours are warped onto frame f by the exact motion vectors (`motion` AOV: the flow
//! of the surface point at each pixel centre to the next and the previous frame), chained a
//! frame at a time for k > 1. A neighbour's texel counts only where it shows the same surface
//! (disocclusion rejection): the same object ID, a normal within `MAX_NORMAL_ANGLE` of the
//! pixel's, a depth within `DEPTH_TOLERANCE` of it per frame of distance, and a flow back that
//! returns to where the chain came from within `FLOW_TOLERANCE` pixels (the forward-backward
//! check: a point hidden in the other frame has there another surface, whose own flow goes
//! elsewhere). The colour is the bilinear mean of the accepted texels of the 2 x 2 footprint;
//! a neighbour with less than half its footprint's weight accepted, and every frame past it in
//! that direction, is left out. The background (object 0) is not gathered: its flow is 0.
//!
//! Lighting that moves over a still surface (a moving shadow) is not in the flow; the gathered
//! colour is clamped to the pixel's own 3 x 3 neighbourhood's range in frame f, widened by the
//! noise of that neighbourhood, which keeps such lag bounded (as temporal antialiasing does).
//!
//! Pure functions of their inputs, row by row in parallel: the result does not depend on the
//! thread count, nor on which frames of a sequence are processed in one run.

use rayon::prelude::*;

use super::ImageF32;

/// The largest angle between the normals of a pixel and of a texel taken for it.
const MAX_NORMAL_ANGLE_COS: f32 = 0.9;
/// The largest relative difference of depths per frame of distance.
const DEPTH_TOLERANCE: f32 = 0.1;
/// The largest distance, in pixels, between where a chain came from and where the flow back
/// from the texel it reached returns.
const FLOW_TOLERANCE: f32 = 1.0;
/// The clamp's half-width, in standard deviations of the 3 x 3 neighbourhood.
const CLAMP_SIGMAS: f32 = 2.0;

/// What reprojection reads of one frame: the film and, at each pixel centre, depth (Z),
/// world normal, object ID and the flows to the next and the previous frame. Row-major.
#[derive(Debug, Clone)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub color: Vec<[f32; 3]>,
    pub depth: Vec<f32>,
    pub normal: Vec<[f32; 3]>,
    pub object: Vec<f32>,
    pub forward: Vec<[f32; 2]>,
    pub backward: Vec<[f32; 2]>,
}

/// A channel reprojection needs is missing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "no channel `{0}`: a temporal window reads the depth, normal, object_id and motion AOVs (render with [output] aovs = [\"albedo\", \"normal\", \"depth\", \"object_id\", \"motion\"])"
)]
pub struct MissingChannel(pub String);

impl Frame {
    /// From channels named as the AOVs' (docs/aovs.md) and the colour `R`, `G`, `B`.
    pub fn from_channels<'a>(
        width: usize,
        height: usize,
        get: impl Fn(&str) -> Option<&'a [f32]>,
    ) -> Result<Frame, MissingChannel> {
        let n = width * height;
        let ch = |name: &str| get(name).filter(|v| v.len() == n).ok_or_else(|| MissingChannel(name.to_string()));
        let three = |a: &str, b: &str, c: &str| -> Result<Vec<[f32; 3]>, MissingChannel> {
            let (a, b, c) = (ch(a)?, ch(b)?, ch(c)?);
            Ok((0..n).map(|i| [a[i], b[i], c[i]]).collect())
        };
        let two = |a: &str, b: &str| -> Result<Vec<[f32; 2]>, MissingChannel> {
            let (a, b) = (ch(a)?, ch(b)?);
            Ok((0..n).map(|i| [a[i], b[i]]).collect())
        };
        Ok(Frame {
            width,
            height,
            color: three("R", "G", "B")?,
            depth: ch("Z")?.to_vec(),
            normal: three("N.X", "N.Y", "N.Z")?,
            object: ch("object_id")?.to_vec(),
            forward: two("motion.forward.X", "motion.forward.Y")?,
            backward: two("motion.backward.X", "motion.backward.Y")?,
        })
    }
}

/// The surface a chain follows: the centre pixel's.
struct Surface {
    object: f32,
    normal: [f32; 3],
    depth: f32,
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Whether texel `t` of `g`, reached from `from` (pixels) in the frame before it in the
/// chain, `steps` frames from the centre, shows the surface `s`. `back` picks the flow
/// that returns towards the centre frame.
fn same_surface(
    g: &Frame,
    t: usize,
    s: &Surface,
    from: [f32; 2],
    steps: f32,
    back: fn(&Frame, usize) -> [f32; 2],
) -> bool {
    let (x, y) = ((t % g.width) as f32, (t / g.width) as f32);
    let f = back(g, t);
    let (dx, dy) = (x + f[0] - from[0], y + f[1] - from[1]);
    g.object[t] == s.object
        && dot(g.normal[t], s.normal) >= MAX_NORMAL_ANGLE_COS
        && (g.depth[t] - s.depth).abs() <= DEPTH_TOLERANCE * steps * s.depth
        && dx * dx + dy * dy <= FLOW_TOLERANCE * FLOW_TOLERANCE
}

/// The colour of `g` at `pos` from the accepted texels of its 2 x 2 footprint and the nearest
/// accepted texel (for the next step's flow), or `None` where less than half the weight is.
fn sample(g: &Frame, pos: [f32; 2], accept: impl Fn(usize) -> bool) -> Option<([f32; 3], usize)> {
    let (x0, y0) = (pos[0].floor(), pos[1].floor());
    let (fx, fy) = (pos[0] - x0, pos[1] - y0);
    let (mut c, mut wsum, mut best) = ([0f32; 3], 0f32, (0f32, usize::MAX));
    for (dx, dy, w) in
        [(0, 0, (1.0 - fx) * (1.0 - fy)), (1, 0, fx * (1.0 - fy)), (0, 1, (1.0 - fx) * fy), (1, 1, fx * fy)]
    {
        let (x, y) = (x0 as i64 + dx, y0 as i64 + dy);
        if x < 0 || y < 0 || x >= g.width as i64 || y >= g.height as i64 || w <= 0.0 {
            continue;
        }
        let t = y as usize * g.width + x as usize;
        if !accept(t) {
            continue;
        }
        for k in 0..3 {
            c[k] += w * g.color[t][k];
        }
        wsum += w;
        if w > best.0 {
            best = (w, t);
        }
    }
    (wsum >= 0.5).then(|| (c.map(|v| v / wsum), best.1))
}

/// How many neighbours each pixel took, summed over the image (a measure of the gathering).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GatherStats {
    pub taken: u64,
    pub offered: u64,
}

/// Frame `centre`'s colour gathered with `before` (f − 1, f − 2, ...) and `after` (f + 1,
/// ...): each pixel the mean of its own colour and of each neighbour's that shows the same
/// surface, clamped to its neighbourhood (see the module's note). Every frame has the
/// centre's size.
pub fn gather(centre: &Frame, before: &[&Frame], after: &[&Frame]) -> (ImageF32, GatherStats) {
    let (w, h) = (centre.width, centre.height);
    let fwd = |g: &Frame, t: usize| g.forward[t];
    let bwd = |g: &Frame, t: usize| g.backward[t];
    let rows: Vec<(Vec<f32>, GatherStats)> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut row = vec![0f32; w * 3];
            let mut stats = GatherStats::default();
            for x in 0..w {
                let p = y * w + x;
                let own = centre.color[p];
                let (mut sum, mut n) = (own, 1f32);
                if centre.object[p] != 0.0 && centre.depth[p].is_finite() {
                    let s = Surface { object: centre.object[p], normal: centre.normal[p], depth: centre.depth[p] };
                    // Each direction: the flow that leaves a frame towards it, and the one that
                    // comes back.
                    for (frames, out, back) in [
                        (after, fwd as fn(&Frame, usize) -> [f32; 2], bwd as fn(&Frame, usize) -> [f32; 2]),
                        (before, bwd, fwd),
                    ] {
                        let (mut from_frame, mut at, mut from) = (centre, p, [x as f32, y as f32]);
                        for (i, g) in frames.iter().enumerate() {
                            stats.offered += 1;
                            let f = out(from_frame, at);
                            let pos = [from[0] + f[0], from[1] + f[1]];
                            let steps = (i + 1) as f32;
                            let Some((c, t)) = sample(g, pos, |t| same_surface(g, t, &s, from, steps, back)) else {
                                break;
                            };
                            stats.taken += 1;
                            for k in 0..3 {
                                sum[k] += c[k];
                            }
                            n += 1.0;
                            (from_frame, at, from) = (g, t, [(t % w) as f32, (t / w) as f32]);
                        }
                    }
                }
                let mut c = sum.map(|v| v / n);
                if n > 1.0 {
                    let (lo, hi) = neighbourhood_range(centre, x, y);
                    for k in 0..3 {
                        c[k] = c[k].clamp(lo[k], hi[k]);
                    }
                }
                row[x * 3..x * 3 + 3].copy_from_slice(&c);
            }
            (row, stats)
        })
        .collect();
    let mut data = Vec::with_capacity(w * h * 3);
    let mut stats = GatherStats::default();
    for (r, s) in rows {
        data.extend_from_slice(&r);
        stats.taken += s.taken;
        stats.offered += s.offered;
    }
    (ImageF32 { width: w, height: h, channels: 3, data }, stats)
}

/// The range a gathered colour is clamped to at (x, y): the 3 x 3 neighbourhood's (same
/// object) mean ± `CLAMP_SIGMAS` standard deviations, and at least its min..max.
fn neighbourhood_range(f: &Frame, x: usize, y: usize) -> ([f32; 3], [f32; 3]) {
    let object = f.object[y * f.width + x];
    let (mut s1, mut s2, mut lo, mut hi, mut n) = ([0f32; 3], [0f32; 3], [f32::MAX; 3], [f32::MIN; 3], 0f32);
    for yy in y.saturating_sub(1)..(y + 2).min(f.height) {
        for xx in x.saturating_sub(1)..(x + 2).min(f.width) {
            let q = yy * f.width + xx;
            if f.object[q] != object {
                continue;
            }
            for k in 0..3 {
                let v = f.color[q][k];
                s1[k] += v;
                s2[k] += v * v;
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
            n += 1.0;
        }
    }
    let mut a = [0f32; 3];
    let mut b = [0f32; 3];
    for k in 0..3 {
        let mean = s1[k] / n;
        let sd = (s2[k] / n - mean * mean).max(0.0).sqrt();
        a[k] = lo[k].min(mean - CLAMP_SIGMAS * sd);
        b[k] = hi[k].max(mean + CLAMP_SIGMAS * sd);
    }
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame of one object at depth 1 whose colour is `color(x, y)`, moving right by `vx`
    /// pixels per frame (its flows say so).
    fn moving(w: usize, h: usize, vx: f32, color: impl Fn(usize, usize) -> f32) -> Frame {
        let n = w * h;
        Frame {
            width: w,
            height: h,
            color: (0..n).map(|i| [color(i % w, i / w); 3]).collect(),
            depth: vec![1.0; n],
            normal: vec![[0.0, 0.0, 1.0]; n],
            object: vec![1.0; n],
            forward: vec![[vx, 0.0]; n],
            backward: vec![[-vx, 0.0]; n],
        }
    }

    #[test]
    fn a_still_scene_averages_its_frames() {
        let f = |v: f32| moving(8, 4, 0.0, move |_, _| v);
        let (a, b, c) = (f(1.0), f(2.0), f(3.0));
        let (img, stats) = gather(&b, &[&a], &[&c]);
        // Mean 2 everywhere, inside the (constant) neighbourhood's range only because
        // the clamp is to frame f's: 2.
        assert!(img.data.iter().all(|&v| (v - 2.0).abs() < 1e-6), "{:?}", &img.data[..6]);
        assert_eq!(stats, GatherStats { taken: 64, offered: 64 });
    }

    #[test]
    fn a_moving_surface_is_followed_by_its_flow() {
        // A ramp moving right 2 pixels per frame: frame g shows at x the colour of x - 2g.
        // Noise-free, the gathered colour is the centre's wherever the neighbours saw it.
        let ramp = |g: i32| moving(16, 3, 2.0, move |x, _| (x as i32 - 2 * g) as f32);
        let (m2, m1, c, p1, p2) = (ramp(-2), ramp(-1), ramp(0), ramp(1), ramp(2));
        let (img, stats) = gather(&c, &[&m1, &m2], &[&p1, &p2]);
        for y in 0..3 {
            for x in 0..16 {
                let v = img.data[(y * 16 + x) * 3];
                assert!((v - x as f32).abs() < 1e-5, "({x}, {y}): {v}");
            }
        }
        // Near the edges the chain leaves the image: fewer taken than offered.
        assert!(stats.taken < stats.offered && stats.taken > stats.offered / 2, "{stats:?}");
    }

    #[test]
    fn another_surface_in_the_neighbour_is_not_taken() {
        let c = moving(8, 4, 0.0, |_, _| 1.0);
        let mut other = moving(8, 4, 0.0, |_, _| 100.0);
        // The neighbour shows another object everywhere but one column, which is taken.
        for i in 0..32 {
            other.object[i] = if i % 8 == 3 { 1.0 } else { 2.0 };
        }
        let (img, stats) = gather(&c, &[], &[&other]);
        assert_eq!(stats.taken, 4);
        for (i, px) in img.data.chunks(3).enumerate() {
            // Taken: the mean of 1 and 100, clamped to frame f's (constant) range: 1.
            assert_eq!(px[0], 1.0, "pixel {i}");
        }
        // A normal turned away and a depth far off are each a different surface too.
        let mut turned = moving(8, 4, 0.0, |_, _| 3.0);
        turned.normal = vec![[0.0, 1.0, 0.0]; 32];
        assert_eq!(gather(&c, &[], &[&turned]).1.taken, 0);
        let mut far = moving(8, 4, 0.0, |_, _| 3.0);
        far.depth = vec![1.5; 32];
        assert_eq!(gather(&c, &[], &[&far]).1.taken, 0);
    }

    #[test]
    fn a_flow_that_does_not_come_back_is_a_disocclusion() {
        let c = moving(8, 4, 1.0, |_, _| 1.0);
        let mut next = moving(8, 4, 1.0, |_, _| 1.0);
        // Its backward flow points elsewhere: the texels there came from other points.
        next.backward = vec![[3.0, 0.0]; 32];
        assert_eq!(gather(&c, &[], &[&next]).1.taken, 0);
    }

    #[test]
    fn noise_falls_with_the_window() {
        // A still, flat surface with independent noise per frame: the gathered frame's
        // deviation from the truth falls as the square root of the frames taken.
        let noisy = |seed: u64| {
            moving(32, 32, 0.0, move |x, y| {
                let h = crate::math::mix64(seed ^ ((y * 32 + x) as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
                1.0 + ((h >> 40) as f32 / (1u64 << 24) as f32 - 0.5)
            })
        };
        let frames: Vec<Frame> = (0..5).map(noisy).collect();
        let rms = |img: &[f32]| (img.iter().step_by(3).map(|v| (v - 1.0).powi(2)).sum::<f32>() / 1024.0).sqrt();
        let own = rms(&gather(&frames[2], &[], &[]).0.data);
        let five = rms(&gather(&frames[2], &[&frames[1], &frames[0]], &[&frames[3], &frames[4]]).0.data);
        let ratio = own / five;
        assert!((ratio - 5f32.sqrt()).abs() < 0.35, "noise fell {ratio}x, expected about {}", 5f32.sqrt());
    }
}
