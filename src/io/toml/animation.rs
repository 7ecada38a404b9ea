//! Loading the animated parts of a scene: nodes and their hierarchy, keyframe tracks of
//! nodes, camera and materials, and the camera path. Errors name the node or track and key.

use std::collections::HashMap;

use glam::{DQuat, DVec3};
use serde::de::DeserializeOwned;

use super::doc::{Ctx, Seg};
use super::schema::*;
use super::transform::{rotation as parse_rotation, transform_parts};
use crate::anim::camera::{Aim, CameraPath, CameraRig, PathSpeed, Position};
use crate::anim::graph::topological_order;
use crate::anim::{Extrapolation, Interp, Key, MaterialTracks, Node, RotationMode, RotationTrack, Track};
use crate::io::error::SceneError;
use crate::math::bezier::Composite;
use crate::suggest::closest as closest_key;
use Seg::{I, K};

/// Parses one key value (or tangent) at a path in the file.
type ValueParser<'a, T> = &'a dyn Fn(&Ctx, &[Seg], &toml::Value) -> Result<T, SceneError>;

fn at(base: &[Seg<'static>], more: &[Seg<'static>]) -> Vec<Seg<'static>> {
    let mut v = base.to_vec();
    v.extend_from_slice(more);
    v
}

fn from_value<T: DeserializeOwned>(ctx: &Ctx, path: &[Seg], v: &toml::Value, what: &str) -> Result<T, SceneError> {
    v.clone().try_into::<T>().map_err(|_| ctx.err(path, format!("expected {what}, found {v}")))
}

fn vec3(ctx: &Ctx, path: &[Seg], v: &toml::Value) -> Result<DVec3, SceneError> {
    let a: [f64; 3] = from_value(ctx, path, v, "an array of 3 numbers")?;
    ctx.finite(path, &a)?;
    Ok(DVec3::from(a))
}

fn scalar(ctx: &Ctx, path: &[Seg], v: &toml::Value) -> Result<f64, SceneError> {
    let x: f64 = from_value(ctx, path, v, "a number")?;
    ctx.finite(path, &[x])?;
    Ok(x)
}

fn scale(ctx: &Ctx, path: &[Seg], v: &toml::Value) -> Result<DVec3, SceneError> {
    match v {
        toml::Value::Array(_) => vec3(ctx, path, v),
        _ => Ok(DVec3::splat(scalar(ctx, path, v)?)),
    }
}

fn quat(ctx: &Ctx, path: &[Seg], v: &toml::Value) -> Result<DQuat, SceneError> {
    if let toml::Value::Array(_) = v {
        let q: [f64; 4] = from_value(ctx, path, v, "a quaternion [w, x, y, z] or a rotation table")?;
        ctx.finite(path, &q)?;
        let q = DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
        if q.length() < 1e-12 {
            return Err(ctx.err(path, "a quaternion of zero length is not a rotation"));
        }
        return Ok(q.normalize());
    }
    let spec: RotationSpec = from_value(
        ctx,
        path,
        v,
        "a rotation table ({ euler = [..] }, { quaternion = [w, x, y, z] } or { axis = [..], angle = deg })",
    )?;
    parse_rotation(ctx, path, &spec)
}

pub(super) fn ease(ctx: &Ctx, path: &[Seg], e: &EaseSpec) -> Result<[f64; 4], SceneError> {
    let p = match e {
        EaseSpec::Points(p) => *p,
        EaseSpec::Named(n) => match n.as_str() {
            "linear" => [0.0, 0.0, 1.0, 1.0],
            "ease" => [0.25, 0.1, 0.25, 1.0],
            "ease-in" => [0.42, 0.0, 1.0, 1.0],
            "ease-out" => [0.0, 0.0, 0.58, 1.0],
            "ease-in-out" => [0.42, 0.0, 0.58, 1.0],
            other => {
                let names = ["linear", "ease", "ease-in", "ease-out", "ease-in-out"];
                let hint = closest_key(other, &names).map(|s| format!("; did you mean \"{s}\"?")).unwrap_or_default();
                return Err(ctx.err(
                    path,
                    format!(
                        "unknown easing \"{other}\"{hint}: expected one of {} or [x1, y1, x2, y2]",
                        names.join(", ")
                    ),
                ));
            }
        },
    };
    ctx.finite(path, &p)?;
    if !(0.0..=1.0).contains(&p[0]) || !(0.0..=1.0).contains(&p[2]) {
        return Err(ctx.err(path, format!("easing x1 and x2 must lie in 0..1 (so time runs forwards), found {p:?}")));
    }
    Ok(p)
}

fn extrapolation(e: Option<ExtrapolationSpec>) -> Extrapolation {
    e.map_or(Extrapolation::Hold, Into::into)
}

/// Describes a track for messages: `node "arm" track "rotation"`.
fn track_name(owner: &str, tr: &TrackSpec) -> String {
    format!("{owner} track \"{}\"", tr.property)
}

/// Keys of a track with values parsed by `parse`.
fn keys<T: Copy>(
    ctx: &Ctx,
    base: &[Seg<'static>],
    owner: &str,
    tr: &TrackSpec,
    fps: f64,
    zero: T,
    parse: ValueParser<T>,
) -> Result<Vec<Key<T>>, SceneError> {
    let name = track_name(owner, tr);
    if tr.keys.is_empty() {
        return Err(ctx.err(&at(base, &[K("keys")]), format!("{name}: a track needs at least one key")));
    }
    let default_ease = match &tr.ease {
        Some(e) => ease(ctx, &at(base, &[K("ease")]), e)?,
        None => [0.42, 0.0, 0.58, 1.0],
    };
    let mut out: Vec<Key<T>> = Vec::with_capacity(tr.keys.len());
    for (k, key) in tr.keys.iter().enumerate() {
        let kp = |s: &'static str| at(base, &[K("keys"), I(k), K(s)]);
        let time = match (key.time, key.frame) {
            (Some(t), None) => match tr.time_unit {
                Some(TimeUnit::Frames) => t / fps,
                _ => t,
            },
            (None, Some(f)) => f / fps,
            _ => {
                return Err(ctx.err(
                    &at(base, &[K("keys"), I(k)]),
                    format!("{name}, key {k}: give exactly one of `time` or `frame`"),
                ));
            }
        };
        let tkey = if key.time.is_some() { "time" } else { "frame" };
        if !time.is_finite() {
            return Err(ctx.err(&kp(tkey), format!("{name}, key {k}: the key time is not finite")));
        }
        if let Some(prev) = out.last()
            && time <= prev.time
        {
            return Err(ctx.err(&kp(tkey), format!("{name}, key {k}: key times must increase strictly (key {k} at {time} s does not come after key {} at {} s)", k - 1, prev.time)));
        }
        let value = parse(ctx, &kp("value"), &key.value).map_err(|mut e| {
            e.message = format!("{name}, key {k}: {}", e.message);
            e
        })?;
        let interp = match key.interpolation.or(tr.interpolation).unwrap_or(InterpSpec::Linear) {
            InterpSpec::Step => Interp::Step,
            InterpSpec::Linear => Interp::Linear,
            InterpSpec::Bezier => Interp::Bezier(match &key.ease {
                Some(e) => ease(ctx, &kp("ease"), e)?,
                None => default_ease,
            }),
            InterpSpec::Cubic => Interp::Cubic,
        };
        let in_tangent = match &key.in_tangent {
            Some(v) => parse(ctx, &kp("in_tangent"), v)?,
            None => zero,
        };
        let out_tangent = match &key.out_tangent {
            Some(v) => parse(ctx, &kp("out_tangent"), v)?,
            None => zero,
        };
        out.push(Key { time, value, interp, in_tangent, out_tangent });
    }
    Ok(out)
}

/// A validated track of values interpolated linearly (numbers, vectors).
fn value_track<T: crate::anim::track::Lerp>(
    ctx: &Ctx,
    base: &[Seg<'static>],
    owner: &str,
    tr: &TrackSpec,
    fps: f64,
    zero: T,
    parse: ValueParser<T>,
) -> Result<Track<T>, SceneError> {
    let k = keys(ctx, base, owner, tr, fps, zero, parse)?;
    Track::new(k, extrapolation(tr.extrapolation))
        .map_err(|(i, m)| ctx.err(&at(base, &[K("keys"), I(i)]), format!("{}: {m}", track_name(owner, tr))))
}

fn vec3_track(
    ctx: &Ctx,
    base: &[Seg<'static>],
    owner: &str,
    tr: &TrackSpec,
    fps: f64,
    parse: ValueParser<DVec3>,
) -> Result<Track<DVec3>, SceneError> {
    value_track(ctx, base, owner, tr, fps, DVec3::ZERO, parse)
}

pub(super) fn scalar_track(
    ctx: &Ctx,
    base: &[Seg<'static>],
    owner: &str,
    tr: &TrackSpec,
    fps: f64,
) -> Result<Track<f64>, SceneError> {
    value_track(ctx, base, owner, tr, fps, 0.0, &scalar)
}

fn rotation_track(
    ctx: &Ctx,
    base: &[Seg<'static>],
    owner: &str,
    tr: &TrackSpec,
    fps: f64,
    default: RotationMode,
) -> Result<RotationTrack, SceneError> {
    let zero = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    // Tangents of cubic rotation keys are raw quaternion derivatives [w, x, y, z], not rotations.
    let parse_tangent = |ctx: &Ctx, p: &[Seg], v: &toml::Value| -> Result<DQuat, SceneError> {
        let q: [f64; 4] = from_value(ctx, p, v, "a quaternion derivative [w, x, y, z]")?;
        Ok(DQuat::from_xyzw(q[1], q[2], q[3], q[0]))
    };
    let mut k = keys(ctx, base, owner, tr, fps, zero, &quat)?;
    for (i, key) in tr.keys.iter().enumerate() {
        if let Some(v) = &key.in_tangent {
            k[i].in_tangent = parse_tangent(ctx, &at(base, &[K("keys"), I(i), K("in_tangent")]), v)?;
        }
        if let Some(v) = &key.out_tangent {
            k[i].out_tangent = parse_tangent(ctx, &at(base, &[K("keys"), I(i), K("out_tangent")]), v)?;
        }
    }
    let mode = match tr.rotation_interpolation {
        None => default,
        Some(RotationInterpSpec::Slerp) => RotationMode::Slerp,
        Some(RotationInterpSpec::Nlerp) => RotationMode::Nlerp,
        Some(RotationInterpSpec::Squad) => RotationMode::Squad,
    };
    RotationTrack::new(k, mode, extrapolation(tr.extrapolation)).map_err(|(i, m)| {
        ctx.err(&at(base, &[K("keys"), I(i), K("value")]), format!("{}, key {i}: {m}", track_name(owner, tr)))
    })
}

fn unknown_property(ctx: &Ctx, base: &[Seg<'static>], owner: &str, got: &str, valid: &[&str]) -> SceneError {
    let hint = closest_key(got, valid).map(|s| format!("; did you mean \"{s}\"?")).unwrap_or_default();
    ctx.err(
        &at(base, &[K("property")]),
        format!("{owner}: unknown animatable property \"{got}\"{hint} (expected one of: {})", valid.join(", ")),
    )
}

fn check_rotation_only(
    ctx: &Ctx,
    base: &[Seg<'static>],
    tr: &TrackSpec,
    owner: &str,
    rot: bool,
) -> Result<(), SceneError> {
    if tr.rotation_interpolation.is_some() && !rot {
        return Err(ctx.err(
            &at(base, &[K("rotation_interpolation")]),
            format!("{}: `rotation_interpolation` applies to rotation tracks only", track_name(owner, tr)),
        ));
    }
    Ok(())
}

/// Nodes in topological order and their names → index.
pub(super) fn nodes(
    ctx: &Ctx,
    specs: &[NodeSpec],
    fps: f64,
) -> Result<(Vec<Node>, HashMap<String, usize>), SceneError> {
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (i, n) in specs.iter().enumerate() {
        if n.name.is_empty() {
            return Err(ctx.err(&[K("node"), I(i), K("name")], "expected a non-empty name"));
        }
        if index.insert(n.name.as_str(), i).is_some() {
            return Err(ctx.err(&[K("node"), I(i), K("name")], format!("node \"{}\" is defined twice", n.name)));
        }
    }
    let names: Vec<&str> = specs.iter().map(|n| n.name.as_str()).collect();
    let mut parents = Vec::with_capacity(specs.len());
    for (i, n) in specs.iter().enumerate() {
        parents.push(match &n.parent {
            None => None,
            Some(p) => Some(*index.get(p.as_str()).ok_or_else(|| {
                let hint = closest_key(p, &names).map(|s| format!("; did you mean \"{s}\"?")).unwrap_or_default();
                ctx.err(&[K("node"), I(i), K("parent")], format!("node \"{}\": unknown parent \"{p}\"{hint}", n.name))
            })?),
        });
    }
    let order = topological_order(&parents).map_err(|cycle| {
        let chain: Vec<&str> = cycle.iter().map(|&i| names[i]).collect();
        ctx.err(
            &[K("node"), I(cycle[0]), K("parent")],
            format!("node parents form a cycle: {} -> {}", chain.join(" -> "), chain[0]),
        )
    })?;
    let mut new_index = vec![0usize; specs.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new;
    }
    let mut out = Vec::with_capacity(specs.len());
    for &i in &order {
        let spec = &specs[i];
        let owner = format!("node \"{}\"", spec.name);
        let base = [K("node"), I(i)];
        let mut node = Node::new(spec.name.clone());
        node.parent = parents[i].map(|p| new_index[p]);
        let (t, r, s, m) = transform_parts(ctx, &at(&base, &[K("transform")]), &spec.transform)?;
        node.translation = t;
        node.rotation = r;
        node.scale = s;
        node.matrix = m;
        let mut seen = std::collections::HashSet::new();
        for (j, tr) in spec.tracks.iter().enumerate() {
            let tb = at(&base, &[K("track"), I(j)]);
            if m.is_some() {
                return Err(ctx.err(
                    &tb,
                    format!(
                        "{owner}: a node with a `matrix` transform cannot be animated; use translation/rotation/scale"
                    ),
                ));
            }
            if !seen.insert(tr.property.clone()) {
                return Err(ctx.err(
                    &at(&tb, &[K("property")]),
                    format!("{owner}: property \"{}\" is animated twice", tr.property),
                ));
            }
            check_rotation_only(ctx, &tb, tr, &owner, tr.property == "rotation")?;
            match tr.property.as_str() {
                "translation" => node.translation_track = Some(vec3_track(ctx, &tb, &owner, tr, fps, &vec3)?),
                "rotation" => {
                    node.rotation_track = Some(rotation_track(ctx, &tb, &owner, tr, fps, RotationMode::Slerp)?)
                }
                "scale" => node.scale_track = Some(vec3_track(ctx, &tb, &owner, tr, fps, &scale)?),
                other => return Err(unknown_property(ctx, &tb, &owner, other, &["translation", "rotation", "scale"])),
            }
        }
        out.push(node);
    }
    let by_name = specs.iter().enumerate().map(|(i, n)| (n.name.clone(), new_index[i])).collect();
    Ok((out, by_name))
}

/// Resolves a node name for a mesh or the camera.
pub(super) fn node_ref(
    ctx: &Ctx,
    path: &[Seg],
    name: &str,
    by_name: &HashMap<String, usize>,
) -> Result<usize, SceneError> {
    by_name.get(name).copied().ok_or_else(|| {
        let names: Vec<&str> = by_name.keys().map(String::as_str).collect();
        let hint = closest_key(name, &names).map(|s| format!("; did you mean \"{s}\"?")).unwrap_or_default();
        let known =
            if names.is_empty() { "no [[node]] is defined".to_string() } else { "see the [[node]] tables".to_string() };
        ctx.err(path, format!("unknown node \"{name}\"{hint} ({known})"))
    })
}

/// The thin lens of `[camera]`: `aperture_radius` or `fstop` with `focal_length`, the focus
/// distance (default: the distance to a static `look_at`), blades.
fn lens(ctx: &Ctx, c: &CameraSpec) -> Result<crate::anim::camera::LensRig, SceneError> {
    let p = |k: &'static str| vec![K("camera"), K(k)];
    let positive = |key: &'static str, v: Option<f64>, what: &str| -> Result<(), SceneError> {
        match v {
            Some(v) if !(v > 0.0 && v.is_finite()) => Err(ctx.err(&p(key), format!("expected {what} > 0, found {v}"))),
            _ => Ok(()),
        }
    };
    positive("fstop", c.fstop, "an f-number")?;
    positive("focal_length", c.focal_length, "a focal length (scene units)")?;
    positive("focus_distance", c.focus_distance, "a distance")?;
    let radius = match (c.aperture_radius, c.fstop, c.focal_length) {
        (Some(_), Some(_), _) => {
            return Err(ctx.err(&p("fstop"), "give either `aperture_radius` or `fstop` with `focal_length`, not both"));
        }
        (Some(r), None, _) => {
            if !(r >= 0.0 && r.is_finite()) {
                return Err(ctx.err(&p("aperture_radius"), format!("expected a radius >= 0, found {r}")));
            }
            r
        }
        (None, Some(n), Some(f)) => f / (2.0 * n),
        (None, Some(_), None) => {
            return Err(ctx.err(&p("fstop"), "`fstop` needs `focal_length` (in scene units) to give an aperture"));
        }
        (None, None, _) => 0.0,
    };
    let blades = c.blades.unwrap_or(0);
    if blades == 1 || blades == 2 {
        return Err(ctx.err(&p("blades"), format!("expected 0 (a round aperture) or 3 or more blades, found {blades}")));
    }
    let rotation = c.blade_rotation.unwrap_or(0.0);
    ctx.finite(&p("blade_rotation"), &[rotation])?;
    let focus = match (c.focus_distance, c.position, c.look_at) {
        (Some(f), _, _) => f,
        (None, Some(a), Some(b)) => (DVec3::from(a) - DVec3::from(b)).length(),
        (None, _, _) if radius > 0.0 && !c.tracks.iter().any(|t| t.property == "focus_distance") => {
            return Err(ctx.err(
                &p("aperture_radius"),
                "a thin lens needs `focus_distance` (or a `focus_distance` track) unless the camera has a static \
                 `position` and `look_at`, whose distance is the default",
            ));
        }
        _ => 1.0,
    };
    Ok(crate::anim::camera::LensRig {
        aperture_radius: radius,
        aperture_track: None,
        focus_distance: focus.max(1e-9),
        focus_track: None,
        blades,
        blade_rotation_deg: rotation,
    })
}

/// `projection` and `ortho_height` of `[camera]`: an orthographic camera's film height, or
/// `None` for a perspective one. An orthographic camera has no lens (`aperture_radius`).
fn orthographic(ctx: &Ctx, c: &CameraSpec, aperture_radius: f64) -> Result<Option<f64>, SceneError> {
    let p = |k: &'static str| vec![K("camera"), K(k)];
    match (c.projection.unwrap_or_default(), c.ortho_height) {
        (ProjectionSpec::Perspective, None) => Ok(None),
        (ProjectionSpec::Perspective, Some(_)) => Err(ctx.err(
            &p("ortho_height"),
            "`ortho_height` is the film height of an orthographic camera: set `projection = \"orthographic\"` too",
        )),
        (ProjectionSpec::Orthographic, None) => Err(ctx.err(
            &p("projection"),
            "an orthographic camera needs `ortho_height`, the height of what it sees in scene units",
        )),
        (ProjectionSpec::Orthographic, Some(h)) if !(h > 0.0 && h.is_finite()) => {
            Err(ctx.err(&p("ortho_height"), format!("expected a height > 0 (scene units), found {h}")))
        }
        (ProjectionSpec::Orthographic, Some(_))
            if aperture_radius > 0.0 || c.tracks.iter().any(|t| t.property == "aperture_radius") =>
        {
            let key = if c.fstop.is_some() { "fstop" } else { "aperture_radius" };
            Err(ctx.err(
                &p(key),
                "an orthographic camera has no lens: depth of field needs `projection = \"perspective\"`",
            ))
        }
        (ProjectionSpec::Orthographic, Some(h)) => Ok(Some(h)),
    }
}

/// The camera rig: static look-at / transform, keyed tracks, Bézier path, parent node.
pub(super) fn camera(
    ctx: &Ctx,
    c: &CameraSpec,
    by_name: &HashMap<String, usize>,
    fps: f64,
) -> Result<CameraRig, SceneError> {
    let p = |k: &'static str| vec![K("camera"), K(k)];
    if !(c.vfov.is_finite() && c.vfov > 0.0 && c.vfov < 180.0) {
        return Err(ctx.err(
            &p("vfov"),
            format!("expected a vertical field of view in degrees, 0 < vfov < 180, found {}", c.vfov),
        ));
    }
    let mut rig = CameraRig { vfov_deg: c.vfov, ..CameraRig::default() };
    rig.lens = lens(ctx, c)?;
    rig.ortho_height = orthographic(ctx, c, rig.lens.aperture_radius)?;
    if let Some(shift) = c.shift {
        ctx.finite(&p("shift"), &shift)?;
        rig.shift = shift;
    }
    if let Some(parent) = &c.parent {
        rig.parent = Some(node_ref(ctx, &p("parent"), parent, by_name)?);
    }
    let up = c.up.unwrap_or([0.0, 1.0, 0.0]);
    ctx.finite(&p("up"), &up)?;
    rig.up = DVec3::from(up);
    if rig.up.length() == 0.0 {
        return Err(ctx.err(&p("up"), "up is zero"));
    }
    let mut position_track = None;
    let mut look_track = None;
    let mut orientation_track = None;
    for (j, tr) in c.tracks.iter().enumerate() {
        let tb = vec![K("camera"), K("track"), I(j)];
        check_rotation_only(ctx, &tb, tr, "camera", tr.property == "orientation")?;
        let dup = |seen: bool| {
            if seen {
                Err(ctx
                    .err(&at(&tb, &[K("property")]), format!("camera: property \"{}\" is animated twice", tr.property)))
            } else {
                Ok(())
            }
        };
        match tr.property.as_str() {
            "position" => {
                dup(position_track.is_some())?;
                position_track = Some(vec3_track(ctx, &tb, "camera", tr, fps, &vec3)?);
            }
            "look_at" => {
                dup(look_track.is_some())?;
                look_track = Some(vec3_track(ctx, &tb, "camera", tr, fps, &vec3)?);
            }
            "aperture_radius" | "focus_distance" => {
                let focus = tr.property == "focus_distance";
                dup(if focus { rig.lens.focus_track.is_some() } else { rig.lens.aperture_track.is_some() })?;
                let t = scalar_track(ctx, &tb, "camera", tr, fps)?;
                let bad = |v: f64| if focus { !(v > 0.0 && v.is_finite()) } else { !(v >= 0.0 && v.is_finite()) };
                if let Some((k, key)) = t.keys().iter().enumerate().find(|(_, k)| bad(k.value)) {
                    return Err(ctx.err(
                        &at(&tb, &[K("keys"), I(k), K("value")]),
                        format!(
                            "camera track \"{}\", key {k}: expected {}, found {}",
                            tr.property,
                            if focus { "a distance > 0" } else { "a radius >= 0" },
                            key.value
                        ),
                    ));
                }
                if focus {
                    rig.lens.focus_track = Some(t);
                } else {
                    rig.lens.aperture_track = Some(t);
                }
            }
            "vfov" => {
                dup(rig.vfov_track.is_some())?;
                let t = scalar_track(ctx, &tb, "camera", tr, fps)?;
                if let Some((k, key)) = t.keys().iter().enumerate().find(|(_, k)| !(k.value > 0.0 && k.value < 180.0)) {
                    return Err(ctx.err(
                        &at(&tb, &[K("keys"), I(k), K("value")]),
                        format!("camera track \"vfov\", key {k}: expected 0 < vfov < 180, found {}", key.value),
                    ));
                }
                rig.vfov_track = Some(t);
            }
            "orientation" => {
                dup(orientation_track.is_some())?;
                orientation_track = Some(rotation_track(ctx, &tb, "camera", tr, fps, RotationMode::Squad)?);
            }
            "ortho_height" => {
                dup(rig.ortho_track.is_some())?;
                if rig.ortho_height.is_none() {
                    return Err(ctx.err(
                        &at(&tb, &[K("property")]),
                        "camera track \"ortho_height\": the camera is not orthographic (set `projection = \"orthographic\"`)",
                    ));
                }
                let t = scalar_track(ctx, &tb, "camera", tr, fps)?;
                if let Some((k, key)) =
                    t.keys().iter().enumerate().find(|(_, k)| !(k.value > 0.0 && k.value.is_finite()))
                {
                    return Err(ctx.err(
                        &at(&tb, &[K("keys"), I(k), K("value")]),
                        format!("camera track \"ortho_height\", key {k}: expected a height > 0, found {}", key.value),
                    ));
                }
                rig.ortho_track = Some(t);
            }
            other => {
                return Err(unknown_property(
                    ctx,
                    &tb,
                    "camera",
                    other,
                    &[
                        "position",
                        "look_at",
                        "vfov",
                        "orientation",
                        "aperture_radius",
                        "focus_distance",
                        "ortho_height",
                    ],
                ));
            }
        }
    }
    if c.transform.is_some() && (c.position.is_some() || c.look_at.is_some()) {
        return Err(ctx.err(&p("transform"), "give either `transform` or `position` + `look_at`, not both"));
    }
    // Position: transform, path, track or static position (exactly one).
    let sources = c.transform.is_some() as u8
        + c.path.is_some() as u8
        + position_track.is_some() as u8
        + c.position.is_some() as u8;
    if sources > 1 {
        return Err(ctx.err(&[K("camera")], "give one of `position`, `transform`, `path` or a \"position\" track"));
    }
    if sources == 0 {
        return Err(ctx
            .err(&[K("camera")], "expected `position` and `look_at` (and optionally `up`), `transform`, or a `path`"));
    }
    let aims = c.look_at.is_some() as u8 + look_track.is_some() as u8 + orientation_track.is_some() as u8;
    if let Some(t) = &c.transform {
        if aims > 0 {
            return Err(ctx.err(&p("transform"), "give either `transform` or `position` + `look_at`, not both"));
        }
        let (tr, rot, sc, m) = transform_parts(ctx, &p("transform"), t)?;
        let (rot, tr) = match m {
            Some(m) => {
                let (s, r, t) = m.to_scale_rotation_translation();
                if (s - DVec3::ONE).abs().max_element() > 1e-4 {
                    return Err(ctx.err(
                        &p("transform"),
                        format!("a camera transform must be rigid (no scale), found scale {s}"),
                    ));
                }
                (r, t)
            }
            None => {
                if (sc - DVec3::ONE).abs().max_element() > 1e-9 {
                    return Err(ctx.err(
                        &p("transform"),
                        format!("a camera transform must be rigid (no scale), found scale {sc}"),
                    ));
                }
                (rot, tr)
            }
        };
        rig.position = Position::Static(tr);
        rig.aim = Aim::Fixed(rot);
        return Ok(rig);
    }
    rig.position = if let Some(path) = &c.path {
        Position::Path(camera_path(ctx, path)?)
    } else if let Some(t) = position_track {
        Position::Keyed(t)
    } else {
        let pos = c.position.unwrap();
        ctx.finite(&p("position"), &pos)?;
        Position::Static(DVec3::from(pos))
    };
    if aims != 1 {
        return Err(
            ctx.err(&[K("camera")], "give exactly one of `look_at`, a \"look_at\" track, or an \"orientation\" track")
        );
    }
    rig.aim = if let Some(at) = c.look_at {
        ctx.finite(&p("look_at"), &at)?;
        let at = DVec3::from(at);
        if let Position::Static(eye) = rig.position {
            if (at - eye).length() < 1e-12 {
                return Err(ctx.err(&p("look_at"), "look_at equals position: the camera has no direction"));
            }
            if (at - eye).normalize().cross(rig.up.normalize()).length() < 1e-9 {
                return Err(ctx.err(&p("up"), "up is parallel to the viewing direction"));
            }
        }
        Aim::LookAt(Position::Static(at))
    } else if let Some(t) = look_track {
        Aim::LookAt(Position::Keyed(t))
    } else {
        Aim::Orientation(orientation_track.unwrap())
    };
    Ok(rig)
}

fn camera_path(ctx: &Ctx, s: &PathSpec) -> Result<CameraPath, SceneError> {
    let p = |k: &'static str| vec![K("camera"), K("path"), K(k)];
    let flat: Vec<f64> = s.points.iter().flatten().copied().collect();
    ctx.finite(&p("points"), &flat)?;
    let pts: Vec<DVec3> = s.points.iter().map(|a| DVec3::from(*a)).collect();
    let curve = if s.through {
        Composite::through(&pts)
            .ok_or_else(|| ctx.err(&p("points"), "a path through points needs at least 2 points"))?
    } else {
        Composite::from_points(&pts).ok_or_else(|| ctx.err(&p("points"), format!("expected 3n+1 control points (4, 7, 10, ...) for a composite cubic Bézier, found {}; or set `through = true` to pass through the points", pts.len())))?
    };
    if curve.total_length() <= 0.0 {
        return Err(ctx.err(&p("points"), "the path has zero length"));
    }
    ctx.finite(&p("start"), &[s.start, s.end])?;
    if s.end <= s.start {
        return Err(ctx.err(&p("end"), format!("the path must end after it starts (start {}, end {})", s.start, s.end)));
    }
    let speed = match &s.speed {
        None => PathSpeed::Constant,
        Some(EaseSpec::Named(n)) if n == "constant" => PathSpeed::Constant,
        Some(EaseSpec::Named(n)) if n == "parameter" => PathSpeed::Parameter,
        Some(e) => PathSpeed::Eased(ease(ctx, &p("speed"), e)?),
    };
    Ok(CameraPath { curve, start: s.start, end: s.end, speed, extrapolation: extrapolation(s.extrapolation) })
}

/// Tracks of one material.
pub(super) fn material(ctx: &Ctx, i: usize, m: &MaterialSpec, fps: f64) -> Result<MaterialTracks, SceneError> {
    let owner = format!("material \"{}\"", m.name);
    let mut out = MaterialTracks::default();
    for (j, tr) in m.tracks.iter().enumerate() {
        let tb = vec![K("material"), I(i), K("track"), I(j)];
        check_rotation_only(ctx, &tb, tr, &owner, false)?;
        let nonneg = |ctx: &Ctx, p: &[Seg], v: &toml::Value| -> Result<DVec3, SceneError> {
            let x = vec3(ctx, p, v)?;
            if x.min_element() < 0.0 { Err(ctx.err(p, format!("expected values >= 0, found {x}"))) } else { Ok(x) }
        };
        let albedo = |ctx: &Ctx, p: &[Seg], v: &toml::Value| -> Result<DVec3, SceneError> {
            let x = nonneg(ctx, p, v)?;
            if x.max_element() > 1.0 { Err(ctx.err(p, format!("expected values in 0..1, found {x}"))) } else { Ok(x) }
        };
        match tr.property.as_str() {
            "albedo" => out.albedo = Some(vec3_track(ctx, &tb, &owner, tr, fps, &albedo)?),
            "emission" => out.emission = Some(vec3_track(ctx, &tb, &owner, tr, fps, &nonneg)?),
            "emission_strength" => out.emission_strength = Some(scalar_track(ctx, &tb, &owner, tr, fps)?),
            other => {
                return Err(unknown_property(ctx, &tb, &owner, other, &["albedo", "emission", "emission_strength"]));
            }
        }
    }
    Ok(out)
}
