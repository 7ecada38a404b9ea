//! Cubic Bézier curves: de Casteljau evaluation, composite curves with a global parameter,
//! arc length by adaptive Gauss-Legendre quadrature with a cumulative table, inversion of
//! arc length (constant-speed re-parameterisation), CSS `cubic-bezier` easing and the
//! glTF cubic Hermite spline.

use glam::DVec3;

/// One cubic segment P0..P3.
pub type Segment = [DVec3; 4];

/// de Casteljau's algorithm.
pub fn point(s: &Segment, t: f64) -> DVec3 {
    let l = |a: DVec3, b: DVec3| a + (b - a) * t;
    let (a, b, c) = (l(s[0], s[1]), l(s[1], s[2]), l(s[2], s[3]));
    let (d, e) = (l(a, b), l(b, c));
    l(d, e)
}

/// dB/dt: the derivative is the quadratic Bézier of 3 (P_{i+1} - P_i).
pub fn derivative(s: &Segment, t: f64) -> DVec3 {
    let (d0, d1, d2) = (3.0 * (s[1] - s[0]), 3.0 * (s[2] - s[1]), 3.0 * (s[3] - s[2]));
    let (a, b) = (d0 + (d1 - d0) * t, d1 + (d2 - d1) * t);
    a + (b - a) * t
}

// 7-point Gauss-Legendre nodes and weights on [-1, 1].
const GL_X: [f64; 7] = [
    0.0,
    0.405_845_151_377_397_2,
    -0.405_845_151_377_397_2,
    0.741_531_185_599_394_4,
    -0.741_531_185_599_394_4,
    0.949_107_912_342_758_5,
    -0.949_107_912_342_758_5,
];
const GL_W: [f64; 7] = [
    0.417_959_183_673_469_4,
    0.381_830_050_505_118_9,
    0.381_830_050_505_118_9,
    0.279_705_391_489_276_7,
    0.279_705_391_489_276_7,
    0.129_484_966_168_869_7,
    0.129_484_966_168_869_7,
];

fn gl(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let (m, h) = ((a + b) * 0.5, (b - a) * 0.5);
    GL_X.iter().zip(GL_W).map(|(x, w)| w * f(m + h * x)).sum::<f64>() * h
}

/// Adaptive Gauss-Legendre: split until the two halves agree with the whole to `tol`.
fn integrate(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64, depth: u32) -> f64 {
    let whole = gl(f, a, b);
    let m = (a + b) * 0.5;
    let halves = gl(f, a, m) + gl(f, m, b);
    if depth == 0 || (whole - halves).abs() <= tol {
        halves
    } else {
        integrate(f, a, m, tol * 0.5, depth - 1) + integrate(f, m, b, tol * 0.5, depth - 1)
    }
}

/// Arc length of a segment between local parameters t0 and t1 (relative accuracy ~1e-12).
pub fn length(s: &Segment, t0: f64, t1: f64) -> f64 {
    let speed = |t: f64| derivative(s, t).length();
    let scale = (s[1] - s[0]).length() + (s[2] - s[1]).length() + (s[3] - s[2]).length();
    integrate(&speed, t0, t1, 1e-13 * scale.max(1e-300), 30)
}

/// A composite cubic Bézier: segment k covers global parameter u in [k, k+1].
#[derive(Debug, Clone)]
pub struct Composite {
    pub segments: Vec<Segment>,
    /// Cumulative arc length at u = k / TABLE_STEPS for k = 0 ..= n_seg * TABLE_STEPS.
    table: Vec<f64>,
}

const TABLE_STEPS: usize = 32;

impl Composite {
    pub fn new(segments: Vec<Segment>) -> Composite {
        let mut table = vec![0.0];
        for s in &segments {
            for k in 0..TABLE_STEPS {
                let (t0, t1) = (k as f64 / TABLE_STEPS as f64, (k + 1) as f64 / TABLE_STEPS as f64);
                let last = *table.last().unwrap();
                table.push(last + length(s, t0, t1));
            }
        }
        Composite { segments, table }
    }

    /// From 3n+1 control points (joints shared).
    pub fn from_points(p: &[DVec3]) -> Option<Composite> {
        if p.len() < 4 || !(p.len() - 1).is_multiple_of(3) {
            return None;
        }
        Some(Composite::new(p.windows(4).step_by(3).map(|w| [w[0], w[1], w[2], w[3]]).collect()))
    }

    /// A C1 curve through `knots` with Catmull-Rom tangents (Blender's "auto" handles):
    /// inner handles at ±(K_{i+1} - K_{i-1}) / 6; ends use the one-sided difference.
    pub fn through(knots: &[DVec3]) -> Option<Composite> {
        let n = knots.len();
        if n < 2 {
            return None;
        }
        let tangent = |i: usize| -> DVec3 {
            if i == 0 {
                knots[1] - knots[0]
            } else if i == n - 1 {
                knots[n - 1] - knots[n - 2]
            } else {
                (knots[i + 1] - knots[i - 1]) * 0.5
            }
        };
        let segs = (0..n - 1)
            .map(|i| [knots[i], knots[i] + tangent(i) / 3.0, knots[i + 1] - tangent(i + 1) / 3.0, knots[i + 1]])
            .collect();
        Some(Composite::new(segs))
    }

    pub fn len_segments(&self) -> usize {
        self.segments.len()
    }

    fn locate(&self, u: f64) -> (usize, f64) {
        let n = self.segments.len();
        let u = u.clamp(0.0, n as f64);
        let k = (u.floor() as usize).min(n - 1);
        (k, u - k as f64)
    }

    pub fn point(&self, u: f64) -> DVec3 {
        let (k, t) = self.locate(u);
        point(&self.segments[k], t)
    }

    pub fn derivative(&self, u: f64) -> DVec3 {
        let (k, t) = self.locate(u);
        derivative(&self.segments[k], t)
    }

    pub fn total_length(&self) -> f64 {
        *self.table.last().unwrap()
    }

    /// Arc length from u = 0 to u.
    pub fn length_to(&self, u: f64) -> f64 {
        let n = self.segments.len();
        let u = u.clamp(0.0, n as f64);
        let idx = ((u * TABLE_STEPS as f64).floor() as usize).min(n * TABLE_STEPS - 1);
        let u0 = idx as f64 / TABLE_STEPS as f64;
        let k = idx / TABLE_STEPS;
        let t0 = u0 - k as f64;
        let t1 = u - k as f64;
        self.table[idx] + length(&self.segments[k], t0, t1)
    }

    /// The parameter u at arc length s (clamped to the curve): table search, then a
    /// safeguarded Newton iteration (bisection where the speed vanishes, e.g. at cusps).
    pub fn u_at_length(&self, s: f64) -> f64 {
        let total = self.total_length();
        if s <= 0.0 {
            return 0.0;
        }
        if s >= total {
            return self.segments.len() as f64;
        }
        let idx = self.table.partition_point(|&x| x <= s).saturating_sub(1).min(self.table.len() - 2);
        let (mut lo, mut hi) = (idx as f64 / TABLE_STEPS as f64, (idx + 1) as f64 / TABLE_STEPS as f64);
        let (s_lo, s_hi) = (self.table[idx], self.table[idx + 1]);
        let mut u = if s_hi > s_lo { lo + (hi - lo) * (s - s_lo) / (s_hi - s_lo) } else { lo };
        for _ in 0..100 {
            let f = self.length_to(u) - s;
            if f.abs() <= 1e-15 * total.max(1.0) {
                break;
            }
            if f > 0.0 {
                hi = u;
            } else {
                lo = u;
            }
            let speed = self.derivative(u).length();
            let newton = u - f / speed;
            u = if speed > 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
            if hi - lo < 1e-15 {
                break;
            }
        }
        u
    }
}

/// CSS `cubic-bezier(x1, y1, x2, y2)` easing: the y of the curve (0,0)-(x1,y1)-(x2,y2)-(1,1)
/// at abscissa x. x1 and x2 must lie in [0, 1] so that x(t) is monotone. Returns 0 for
/// x <= 0 and 1 for x >= 1 (as browsers and npm bezier-easing do).
pub fn css_ease(p: [f64; 4], x: f64) -> f64 {
    let [x1, y1, x2, y2] = p;
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    if x1 == y1 && x2 == y2 {
        return x;
    }
    let bez = |a: f64, b: f64, t: f64| {
        let mt = 1.0 - t;
        3.0 * mt * mt * t * a + 3.0 * mt * t * t * b + t * t * t
    };
    let dbez = |a: f64, b: f64, t: f64| {
        let mt = 1.0 - t;
        3.0 * mt * mt * a + 6.0 * mt * t * (b - a) + 3.0 * t * t * (1.0 - b)
    };
    // x(t) is monotone on [0, 1]: bisection bracket with Newton steps.
    let (mut lo, mut hi, mut t) = (0.0f64, 1.0f64, x);
    for _ in 0..100 {
        let f = bez(x1, x2, t) - x;
        if f.abs() < 1e-15 {
            break;
        }
        if f > 0.0 {
            hi = t;
        } else {
            lo = t;
        }
        let d = dbez(x1, x2, t);
        let n = t - f / d;
        t = if d > 1e-12 && n > lo && n < hi { n } else { 0.5 * (lo + hi) };
        if hi - lo < 1e-16 {
            break;
        }
    }
    bez(y1, y2, t)
}

/// glTF 2.0 CUBICSPLINE segment (Specification, Appendix C): values v_k, v_k1, out-tangent
/// b_k of the first key and in-tangent a_k1 of the second, interval length `dt`, s in [0, 1].
pub fn hermite<T>(v_k: T, b_k: T, v_k1: T, a_k1: T, dt: f64, s: f64) -> T
where
    T: std::ops::Mul<f64, Output = T> + std::ops::Add<Output = T>,
{
    let (s2, s3) = (s * s, s * s * s);
    v_k * (2.0 * s3 - 3.0 * s2 + 1.0)
        + b_k * ((s3 - 2.0 * s2 + s) * dt)
        + v_k1 * (-2.0 * s3 + 3.0 * s2)
        + a_k1 * ((s3 - s2) * dt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cusp_length_is_exact() {
        let s = [DVec3::ZERO, DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 0.0, 0.0)];
        let c = Composite::new(vec![s]);
        assert!((c.total_length() - (2.0 * 2f64.sqrt() - 1.0)).abs() < 1e-10);
    }

    #[test]
    fn easing_endpoints() {
        assert_eq!(css_ease([0.42, 0.0, 0.58, 1.0], 0.0), 0.0);
        assert_eq!(css_ease([0.42, 0.0, 0.58, 1.0], 1.0), 1.0);
        assert!((css_ease([0.42, 0.0, 0.58, 1.0], 0.5) - 0.5).abs() < 1e-12);
    }
}
