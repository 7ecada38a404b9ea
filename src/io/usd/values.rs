//! Attribute values as bake needs them: every authored sample of an attribute (or its
//! default), converted by the attribute's declared type rather than by how the text wrote
//! the number (`.usda` writes a whole float sample as `45`, which openusd 0.6 reads as an
//! integer), with USD's value resolution: samples win over the default at numeric times;
//! between samples numbers, vectors and matrices are linear and quaternions slerp.

use glam::{DMat4, DQuat, DVec3, Vec2, Vec3};
use openusd::sdf::Value;
use openusd::usd::{Attribute, Prim};

use crate::anim::track::{Extrapolation, Interp, Key, Lerp, RotationMode, RotationTrack, Track};

/// A located problem: the prim (and attribute) and what was wrong. `unreadable` marks a value
/// the reader could not decode (a corrupt file), which no caller may skip over as it may skip
/// a mesh whose data is merely inconsistent.
#[derive(Debug, Clone)]
pub struct Problem(pub String, pub Unreadable);

/// Whether a [`Problem`] is a value that could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unreadable(pub bool);

impl Problem {
    pub fn at(attr: &Attribute, what: impl std::fmt::Display) -> Problem {
        Problem(format!("<{}>: {what}", attr.path()), Unreadable(false))
    }
    pub fn prim(prim: &Prim, what: impl std::fmt::Display) -> Problem {
        Problem(format!("<{}>: {what}", prim.path()), Unreadable(false))
    }
    /// A value at `path` that the reader failed to decode.
    pub fn unreadable(path: impl std::fmt::Display, e: &dyn std::fmt::Display) -> Problem {
        Problem(format!("<{path}>: {e:#}"), Unreadable(true))
    }
}

/// The authored values of one attribute: its time samples in seconds (when it has any), else
/// its default as a single sample at time 0. Never empty.
pub struct Sampled<T> {
    pub samples: Vec<(f64, T)>,
}

impl<T: Clone> Sampled<T> {
    pub fn first(&self) -> &T {
        &self.samples[0].1
    }
    pub fn is_animated(&self) -> bool {
        self.samples.len() > 1
    }
}

/// Keys of a linear track through `(time, value)` samples.
fn linear_keys<T: Copy>(samples: impl IntoIterator<Item = (f64, T)>) -> Vec<Key<T>> {
    samples
        .into_iter()
        .map(|(time, value)| Key { time, value, interp: Interp::Linear, in_tangent: value, out_tangent: value })
        .collect()
}

/// A track through `(time, value)` samples, linear between them and held at the ends, as USD
/// interpolates; `Err((key, why))` when the times do not increase.
pub fn linear_track<T: Lerp + Copy>(samples: impl IntoIterator<Item = (f64, T)>) -> Result<Track<T>, (usize, String)> {
    Track::new(linear_keys(samples), Extrapolation::Hold)
}

/// Rotation samples slerped along the shorter arc (USD's quaternion interpolation).
pub fn slerp_track(samples: impl IntoIterator<Item = (f64, DQuat)>) -> Result<RotationTrack, (usize, String)> {
    RotationTrack::new(linear_keys(samples), RotationMode::Slerp, Extrapolation::Hold)
}

impl<T: Lerp + Copy> Sampled<T> {
    /// A linear track through the samples (ends held).
    pub fn track(&self) -> Track<T> {
        linear_track(self.samples.iter().copied()).expect("sample times increase strictly")
    }
}

impl Sampled<DQuat> {
    /// A slerp track through the samples along the shorter arc, as USD interpolates.
    pub fn rotation_track(&self, attr: &Attribute) -> Result<RotationTrack, Problem> {
        slerp_track(self.samples.iter().copied()).map_err(|(i, m)| Problem::at(attr, format!("sample {i}: {m}")))
    }
}

/// The targets of relationship `name` on `prim` (empty when none are authored); a value the
/// reader cannot decode is a located problem, not an absent binding.
pub fn targets(prim: &Prim, name: &str) -> Result<Vec<String>, Problem> {
    let rel = prim.relationship(name);
    rel.targets()
        .map(|t| t.iter().map(|p| p.to_string()).collect())
        .map_err(|e| Problem::unreadable(rel.path(), &format_args!("{e:#}")))
}

/// The first target of relationship `name` on `prim`, if any.
pub fn first_target(prim: &Prim, name: &str) -> Result<Option<String>, Problem> {
    Ok(targets(prim, name)?.into_iter().next())
}

/// `read`'s result with a value of the wrong type taken as unauthored; a value that cannot
/// be decoded stays an error.
pub fn lenient<T>(read: Result<Option<T>, Problem>) -> Result<Option<T>, Problem> {
    match read {
        Err(p) if p.1 == Unreadable(true) => Err(p),
        Err(_) => Ok(None),
        ok => ok,
    }
}

/// Reads `attr` at every authored time (`tcps` time codes per second), converting each value
/// with `conv`; `None` when nothing is authored (or the value is blocked).
pub fn read<T>(
    attr: &Attribute,
    tcps: f64,
    expected: &str,
    conv: impl Fn(&Value) -> Option<T>,
) -> Result<Option<Sampled<T>>, Problem> {
    let convert =
        |v: &Value| conv(v).ok_or_else(|| Problem::at(attr, format!("expected {expected}, found {}", kind(v))));
    let err = |e: &dyn std::fmt::Display| Problem::unreadable(attr.path(), &format_args!("{e:#}"));
    let samples = attr.time_samples().map_err(|e| err(&e))?;
    let default = attr.get::<Value>().map_err(|e| err(&e))?;
    // A default in a stronger layer beats samples in a weaker one (an instance's own
    // default over its reference's animation). openusd's composed samples do not say which
    // layer they came from; its resolved value does: if the value at the first
    // sample time whose sample differs from the default is the default, the default wins
    // (a cyclic animation's first and last samples may both equal the default).
    let samples = match (samples, &default) {
        (Some(ts), Some(d)) if !ts.is_empty() => {
            let at = |t: f64| attr.get_at::<Value>(openusd::usd::TimeCode::new(t)).ok().flatten();
            let differing = ts.iter().find(|(_, v)| conv(v).is_some() && v != d);
            let default_wins = differing.is_some_and(|(t, _)| at(*t).as_ref() == Some(d));
            if default_wins { None } else { Some(ts) }
        }
        (s, _) => s,
    };
    if let Some(ts) = samples.filter(|s| !s.is_empty()) {
        let mut out: Vec<(f64, T)> = Vec::with_capacity(ts.len());
        for (t, v) in ts.iter() {
            if matches!(v, Value::ValueBlock | Value::None) {
                continue;
            }
            if !t.is_finite() {
                return Err(Problem::at(attr, format!("time sample at {t}")));
            }
            out.push((t / tcps, convert(v)?));
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out.dedup_by(|b, a| a.0 == b.0);
        if !out.is_empty() {
            return Ok(Some(Sampled { samples: out }));
        }
    }
    match default {
        None | Some(Value::ValueBlock) | Some(Value::None) => Ok(None),
        Some(v) => Ok(Some(Sampled { samples: vec![(0.0, convert(&v)?)] })),
    }
}

/// The value at the earliest authored time (`startTimeCode`-like: Blender writes some
/// values only as a time sample), or the default.
pub fn first<T: Clone>(
    attr: &Attribute,
    tcps: f64,
    expected: &str,
    conv: impl Fn(&Value) -> Option<T>,
) -> Result<Option<T>, Problem> {
    Ok(read(attr, tcps, expected, conv)?.map(|s| s.first().clone()))
}

/// The default of a `uniform` attribute (the schema says it has no time samples: `info:id`,
/// `purpose`, `xformOpOrder`), read with one composed lookup instead of `first`'s two or three.
pub fn uniform<T>(attr: &Attribute, expected: &str, conv: impl Fn(&Value) -> Option<T>) -> Result<Option<T>, Problem> {
    match attr.get::<Value>().map_err(|e| Problem::unreadable(attr.path(), &format_args!("{e:#}")))? {
        None | Some(Value::ValueBlock) | Some(Value::None) => Ok(None),
        Some(v) => {
            conv(&v).map(Some).ok_or_else(|| Problem::at(attr, format!("expected {expected}, found {}", kind(&v))))
        }
    }
}

/// A short name of a value's type, for messages.
pub fn kind(v: &Value) -> String {
    let s = format!("{v:?}");
    s.split(['(', ' ', '{']).next().unwrap_or("?").to_string()
}

pub fn f64_of(v: &Value) -> Option<f64> {
    Some(match v {
        Value::Float(x) => *x as f64,
        Value::Double(x) => *x,
        Value::Half(x) => x.to_f64(),
        Value::Int(x) => *x as f64,
        Value::Int64(x) => *x as f64,
        Value::Uint(x) => *x as f64,
        Value::Uint64(x) => *x as f64,
        Value::Uchar(x) => *x as f64,
        Value::Bool(b) => *b as u8 as f64,
        _ => return None,
    })
}

pub fn dvec3_of(v: &Value) -> Option<DVec3> {
    Some(match v {
        Value::Vec3f(a) => DVec3::new(a.x as f64, a.y as f64, a.z as f64),
        Value::Vec3d(a) => DVec3::new(a.x, a.y, a.z),
        Value::Vec3h(a) => DVec3::new(a.x.to_f64(), a.y.to_f64(), a.z.to_f64()),
        Value::Vec3i(a) => DVec3::new(a.x as f64, a.y as f64, a.z as f64),
        Value::FloatVec(a) if a.len() == 3 => DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64),
        Value::DoubleVec(a) if a.len() == 3 => DVec3::new(a[0], a[1], a[2]),
        Value::IntVec(a) if a.len() == 3 => DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64),
        _ => return None,
    })
}

/// A quaternion; USD stores the real part first.
pub fn quat_of(v: &Value) -> Option<DQuat> {
    Some(match v {
        Value::Quatf(q) => DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64),
        Value::Quatd(q) => DQuat::from_xyzw(q.x, q.y, q.z, q.w),
        Value::Quath(q) => DQuat::from_xyzw(q.x.to_f64(), q.y.to_f64(), q.z.to_f64(), q.w.to_f64()),
        _ => return None,
    })
}

/// A `matrix4d` as bake's column-vector matrix (USD's row-major row-vector layout read as
/// column-major is the same transform).
pub fn matrix_of(v: &Value) -> Option<DMat4> {
    match v {
        Value::Matrix4d(m) => Some(DMat4::from_cols_array(&m.0)),
        _ => None,
    }
}

pub fn vec3s_of(v: &Value) -> Option<Vec<Vec3>> {
    Some(match v {
        Value::Vec3fVec(a) => a.iter().map(|p| Vec3::new(p.x, p.y, p.z)).collect(),
        Value::Vec3hVec(a) => a.iter().map(|p| Vec3::new(p.x.to_f32(), p.y.to_f32(), p.z.to_f32())).collect(),
        _ => return None,
    })
}

pub fn dvec3s_of(v: &Value) -> Option<Vec<DVec3>> {
    Some(match v {
        Value::Vec3fVec(a) => a.iter().map(|p| DVec3::new(p.x as f64, p.y as f64, p.z as f64)).collect(),
        Value::Vec3dVec(a) => a.iter().map(|p| DVec3::new(p.x, p.y, p.z)).collect(),
        Value::Vec3hVec(a) => a.iter().map(|p| DVec3::new(p.x.to_f64(), p.y.to_f64(), p.z.to_f64())).collect(),
        _ => return None,
    })
}

pub fn quats_of(v: &Value) -> Option<Vec<DQuat>> {
    Some(match v {
        Value::QuatfVec(a) => {
            a.iter().map(|q| DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64)).collect()
        }
        Value::QuathVec(a) => {
            a.iter().map(|q| DQuat::from_xyzw(q.x.to_f64(), q.y.to_f64(), q.z.to_f64(), q.w.to_f64())).collect()
        }
        Value::QuatdVec(a) => a.iter().map(|q| DQuat::from_xyzw(q.x, q.y, q.z, q.w)).collect(),
        _ => return None,
    })
}

pub fn vec2s_of(v: &Value) -> Option<Vec<Vec2>> {
    Some(match v {
        Value::Vec2fVec(a) => a.iter().map(|p| Vec2::new(p.x, p.y)).collect(),
        Value::Vec2dVec(a) => a.iter().map(|p| Vec2::new(p.x as f32, p.y as f32)).collect(),
        Value::Vec2hVec(a) => a.iter().map(|p| Vec2::new(p.x.to_f32(), p.y.to_f32())).collect(),
        _ => return None,
    })
}

pub fn ints_of(v: &Value) -> Option<Vec<i64>> {
    Some(match v {
        Value::IntVec(a) => a.iter().map(|&x| x as i64).collect(),
        Value::Int64Vec(a) => a.clone(),
        Value::UintVec(a) => a.iter().map(|&x| x as i64).collect(),
        Value::UcharVec(a) => a.iter().map(|&x| x as i64).collect(),
        _ => return None,
    })
}

pub fn token_of(v: &Value) -> Option<String> {
    match v {
        Value::Token(t) => Some(t.as_str().to_string()),
        Value::String(s) => Some(s.clone()),
        _ => None,
    }
}

pub fn tokens_of(v: &Value) -> Option<Vec<String>> {
    match v {
        Value::TokenVec(t) => Some(t.iter().map(|t| t.as_str().to_string()).collect()),
        Value::StringVec(s) => Some(s.clone()),
        _ => None,
    }
}

pub fn asset_of(v: &Value) -> Option<String> {
    match v {
        Value::AssetPath(a) => Some(a.resolved_path().unwrap_or(&a.authored_path).to_string()),
        Value::String(s) => Some(s.clone()),
        _ => None,
    }
}

pub fn bool_of(v: &Value) -> Option<bool> {
    match v {
        Value::Bool(b) => Some(*b),
        _ => f64_of(v).map(|x| x != 0.0),
    }
}
