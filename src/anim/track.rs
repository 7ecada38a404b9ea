//! Keyframe tracks. A key's interpolation mode governs the segment from it to the next key
//! (as in Blender and glTF). Tracks are validated when built (strictly increasing times,
//! at least one key), so sampling cannot fail.

use glam::{DQuat, DVec3};

use crate::math::{bezier, rotation};

/// How a segment is interpolated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Interp {
    /// Hold this key's value until the next key.
    Step,
    Linear,
    /// Linear in value with CSS `cubic-bezier(x1, y1, x2, y2)` timing (Blender's graph
    /// editor easing; x1, x2 in [0, 1]). `ease-in-out` = [0.42, 0, 0.58, 1].
    Bezier([f64; 4]),
    /// Cubic Hermite with this key's out-tangent and the next key's in-tangent, in value
    /// units per second (glTF CUBICSPLINE: tangents are scaled by the key interval).
    Cubic,
}

/// Behaviour outside [first key, last key].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Extrapolation {
    /// The end values hold.
    #[default]
    Hold,
    /// Repeat the key range.
    Loop,
    /// Repeat forwards then backwards.
    PingPong,
}

impl Extrapolation {
    /// Maps t into [t0, t1].
    pub fn wrap(self, t: f64, t0: f64, t1: f64) -> f64 {
        let d = t1 - t0;
        if d <= 0.0 {
            return t0;
        }
        match self {
            Extrapolation::Hold => t.clamp(t0, t1),
            Extrapolation::Loop => t0 + (t - t0).rem_euclid(d),
            Extrapolation::PingPong => {
                let p = (t - t0).rem_euclid(2.0 * d);
                t0 + if p <= d { p } else { 2.0 * d - p }
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Key<T> {
    /// Seconds.
    pub time: f64,
    pub value: T,
    pub interp: Interp,
    /// Tangents for `Cubic` (per second).
    pub in_tangent: T,
    pub out_tangent: T,
}

/// Values that tracks interpolate linearly.
pub trait Lerp:
    Copy + std::ops::Add<Output = Self> + std::ops::Mul<f64, Output = Self> + std::ops::Sub<Output = Self>
{
}
impl Lerp for f64 {}
impl Lerp for DVec3 {}
impl Lerp for glam::DMat4 {}

/// Where time t falls among the keys: `Err(k)` when the value is exactly key k's (one key,
/// or t at or past the last key), else `Ok((k, s))` with local s in [0, 1) of segment
/// [k, k+1]. Extrapolation is applied first.
fn locate<T>(keys: &[Key<T>], extrapolation: Extrapolation, t: f64) -> Result<(usize, f64), usize> {
    let n = keys.len();
    if n == 1 {
        return Err(0);
    }
    let t = extrapolation.wrap(t, keys[0].time, keys[n - 1].time);
    // Binary search on key times.
    let (mut lo, mut hi) = (0usize, n - 1);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if keys[mid].time <= t { lo = mid } else { hi = mid }
    }
    let (t0, t1) = (keys[lo].time, keys[lo + 1].time);
    let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
    if s >= 1.0 { Err(lo + 1) } else { Ok((lo, s)) }
}

/// Validates key times: at least one key, finite and strictly increasing.
pub fn check_times(times: &[f64]) -> Result<(), (usize, String)> {
    if times.is_empty() {
        return Err((0, "a track needs at least one key".into()));
    }
    for (i, t) in times.iter().enumerate() {
        if !t.is_finite() {
            return Err((i, format!("key time {t} is not finite")));
        }
        if i > 0 && *t <= times[i - 1] {
            return Err((
                i,
                format!(
                    "key times must increase strictly: key {i} at {t} does not come after key {} at {}",
                    i - 1,
                    times[i - 1]
                ),
            ));
        }
    }
    Ok(())
}

#[derive(Debug, Clone)]
pub struct Track<T> {
    keys: Vec<Key<T>>,
    pub extrapolation: Extrapolation,
}

impl<T: Lerp> Track<T> {
    /// Fails with (key index, message) when key times do not increase strictly.
    pub fn new(keys: Vec<Key<T>>, extrapolation: Extrapolation) -> Result<Self, (usize, String)> {
        check_times(&keys.iter().map(|k| k.time).collect::<Vec<_>>())?;
        Ok(Track { keys, extrapolation })
    }

    pub fn keys(&self) -> &[Key<T>] {
        &self.keys
    }

    pub fn sample(&self, t: f64) -> T {
        let k = &self.keys;
        let (i, s) = match locate(k, self.extrapolation, t) {
            Ok(seg) => seg,
            Err(at) => return k[at].value,
        };
        let (a, b) = (&k[i], &k[i + 1]);
        match a.interp {
            Interp::Step => a.value,
            Interp::Linear => a.value + (b.value - a.value) * s,
            Interp::Bezier(p) => a.value + (b.value - a.value) * bezier::css_ease(p, s),
            Interp::Cubic => bezier::hermite(a.value, a.out_tangent, b.value, b.in_tangent, b.time - a.time, s),
        }
    }
}

/// How rotation keys are blended within a `Linear` or `Bezier` segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RotationMode {
    /// Constant angular speed along the shorter arc (glTF LINEAR).
    #[default]
    Slerp,
    /// Normalised lerp (Blender's quaternion LINEAR keys).
    Nlerp,
    /// Shoemake's Squad through all keys: C1 angular velocity at keys.
    Squad,
}

#[derive(Debug, Clone)]
pub struct RotationTrack {
    keys: Vec<Key<DQuat>>,
    pub mode: RotationMode,
    pub extrapolation: Extrapolation,
    /// Squad control points (a_i, b_i) per segment.
    ctrl: (Vec<DQuat>, Vec<DQuat>),
    /// The keys as given (sign-continuous, not normalised): nlerp blends these, as Blender
    /// does with its quaternion f-curves, so files with slightly non-unit keys match it.
    raw: Vec<DQuat>,
}

impl RotationTrack {
    /// Keys are normalised and made sign-continuous; zero quaternions are refused.
    pub fn new(
        mut keys: Vec<Key<DQuat>>,
        mode: RotationMode,
        extrapolation: Extrapolation,
    ) -> Result<Self, (usize, String)> {
        check_times(&keys.iter().map(|k| k.time).collect::<Vec<_>>())?;
        let mut raw: Vec<DQuat> = keys.iter().map(|k| k.value).collect();
        for (i, k) in keys.iter_mut().enumerate() {
            let n = k.value.length();
            if !(n > 1e-12 && n.is_finite()) {
                return Err((i, format!("a quaternion of length {n} is not a rotation")));
            }
            k.value = k.value.normalize();
        }
        let mut q: Vec<DQuat> = keys.iter().map(|k| k.value).collect();
        // Cubic (glTF CUBICSPLINE) segments are Hermite curves on the stored components with
        // their own tangents: flipping a key's sign would change the curve, so keep them as given.
        if !keys.iter().any(|k| k.interp == Interp::Cubic) {
            rotation::make_sign_continuous(&mut q);
        }
        for ((k, v), r) in keys.iter_mut().zip(&q).zip(raw.iter_mut()) {
            if k.value.dot(*v) < 0.0 {
                *r = -*r;
            }
            k.value = *v;
        }
        let times: Vec<f64> = keys.iter().map(|k| k.time).collect();
        let ctrl = rotation::squad_controls(&q, &times);
        Ok(RotationTrack { keys, mode, extrapolation, ctrl, raw })
    }

    pub fn keys(&self) -> &[Key<DQuat>] {
        &self.keys
    }

    pub fn sample(&self, t: f64) -> DQuat {
        let k = &self.keys;
        let (i, s) = match locate(k, self.extrapolation, t) {
            Ok(seg) => seg,
            Err(at) => return k[at].value,
        };
        let (a, b) = (&k[i], &k[i + 1]);
        let blend = |s: f64| match self.mode {
            RotationMode::Slerp => rotation::slerp(a.value, b.value, s),
            RotationMode::Nlerp => rotation::nlerp(self.raw[i], self.raw[i + 1], s),
            RotationMode::Squad => rotation::squad(a.value, b.value, self.ctrl.0[i], self.ctrl.1[i], s),
        };
        match a.interp {
            Interp::Step => a.value,
            Interp::Linear => blend(s),
            Interp::Bezier(p) => blend(bezier::css_ease(p, s)),
            // glTF: Hermite on the components, then normalise.
            Interp::Cubic => {
                let dt = b.time - a.time;
                let v = |q: DQuat| glam::DVec4::new(q.x, q.y, q.z, q.w);
                let h = bezier::hermite(v(a.value), v(a.out_tangent), v(b.value), v(b.in_tangent), dt, s);
                let q = DQuat::from_xyzw(h.x, h.y, h.z, h.w);
                if q.length() > 1e-12 { q.normalize() } else { a.value }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key<T: Copy>(time: f64, value: T, interp: Interp, zero: T) -> Key<T> {
        Key { time, value, interp, in_tangent: zero, out_tangent: zero }
    }

    #[test]
    fn modes_and_extrapolation() {
        let tr = Track::new(
            vec![
                key(0.0, 0.0, Interp::Linear, 0.0),
                key(2.0, 4.0, Interp::Step, 0.0),
                key(3.0, 10.0, Interp::Linear, 0.0),
            ],
            Extrapolation::Hold,
        )
        .unwrap();
        assert_eq!(tr.sample(-1.0), 0.0);
        assert_eq!(tr.sample(1.0), 2.0);
        assert_eq!(tr.sample(2.5), 4.0); // step holds
        assert_eq!(tr.sample(3.0), 10.0);
        assert_eq!(tr.sample(9.0), 10.0);
        let lp = Track::new(
            vec![key(0.0, 0.0, Interp::Linear, 0.0), key(1.0, 1.0, Interp::Linear, 0.0)],
            Extrapolation::Loop,
        )
        .unwrap();
        assert!((lp.sample(2.25) - 0.25).abs() < 1e-12);
        let pp = Track::new(
            vec![key(0.0, 0.0, Interp::Linear, 0.0), key(1.0, 1.0, Interp::Linear, 0.0)],
            Extrapolation::PingPong,
        )
        .unwrap();
        assert!((pp.sample(1.25) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn eased_segment_starts_and_ends_slowly() {
        let tr = Track::new(
            vec![key(0.0, 0.0, Interp::Bezier([0.42, 0.0, 0.58, 1.0]), 0.0), key(1.0, 1.0, Interp::Linear, 0.0)],
            Extrapolation::Hold,
        )
        .unwrap();
        assert!(tr.sample(0.1) < 0.1 && tr.sample(0.9) > 0.9);
        assert!((tr.sample(0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn times_must_increase() {
        let e = Track::new(
            vec![key(0.0, 0.0, Interp::Linear, 0.0), key(0.0, 1.0, Interp::Linear, 0.0)],
            Extrapolation::Hold,
        )
        .unwrap_err();
        assert_eq!(e.0, 1);
        let z = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
        assert!(
            RotationTrack::new(vec![key(0.0, z, Interp::Linear, z)], RotationMode::Slerp, Extrapolation::Hold).is_err()
        );
    }
}
