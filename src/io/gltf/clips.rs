//! The chosen animation of a glTF file as tracks on the instance's scene nodes: TRS
//! channels and morph-target weights (STEP / LINEAR / CUBICSPLINE per the spec), all on one
//! clock (the instance's time offset, speed and loop mode over the clip's key range).

use glam::{DQuat, DVec3};
use gltf::animation::Interpolation;
use gltf::animation::util::ReadOutputs;

use super::nodes::Hierarchy;
use super::{ClipChoice, GltfError, Imported, InstanceOptions, bad};
use crate::anim::Clock;
use crate::anim::track::{Extrapolation, Interp, Key, RotationTrack, Track};

/// Sets the tracks and clocks of `out.nodes` (numbered from `node_base`) from the clip
/// `opts.clip` chooses, and `out.clips` to the file's clip names.
pub(super) fn apply<'a, 's, F>(
    doc: &'a gltf::Document,
    get: &F,
    opts: &InstanceOptions,
    tree: &Hierarchy,
    node_base: usize,
    out: &mut Imported,
) -> Result<(), GltfError>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    out.clips =
        doc.animations().map(|a| a.name().map(str::to_string).unwrap_or_else(|| a.index().to_string())).collect();
    let clip = match &opts.clip {
        ClipChoice::None => None,
        ClipChoice::First => doc.animations().next(),
        ClipChoice::Index(i) => Some(doc.animations().nth(*i).ok_or_else(|| {
            bad(format!("has no animation {i} (it has {}: {})", out.clips.len(), out.clips.join(", ")))
        })?),
        ClipChoice::Name(name) => {
            Some(doc.animations().find(|a| a.name() == Some(name.as_str())).ok_or_else(|| {
                let hint = crate::suggest::closest(name, &out.clips.iter().map(String::as_str).collect::<Vec<_>>())
                    .map(|s| format!("; did you mean \"{s}\"?"))
                    .unwrap_or_default();
                bad(format!("has no animation named \"{name}\"{hint} (animations: {})", out.clips.join(", ")))
            })?)
        }
    };
    if let Some(anim) = clip {
        let aname = anim.name().map(str::to_string).unwrap_or_else(|| anim.index().to_string());
        let (mut start, mut end) = (f64::INFINITY, f64::NEG_INFINITY);
        for (ci, ch) in anim.channels().enumerate() {
            let g = ch.target().node().index();
            let what = format!("animation \"{aname}\" channel {ci} (node {g}, {:?})", ch.target().property());
            let reader = ch.reader(get.clone());
            let times: Vec<f64> = reader
                .read_inputs()
                .ok_or_else(|| bad(format!("{what}: its input accessor is out of bounds")))?
                .map(f64::from)
                .collect();
            if ch.sampler().input().count() != times.len() {
                return Err(bad(format!("{what}: its input accessor is out of bounds")));
            }
            crate::anim::track::check_times(&times).map_err(|(k, m)| bad(format!("{what}: key {k}: {m}")))?;
            start = start.min(times[0]);
            end = end.max(times[times.len() - 1]);
            let interp = ch.sampler().interpolation();
            let per_key = if interp == Interpolation::CubicSpline { 3 } else { 1 };
            let node = &mut out.nodes[tree.scene_index(node_base, g) - node_base];
            if node.matrix.is_some() {
                return Err(bad(format!("{what}: animates a node given by a matrix (the spec forbids this)")));
            }
            let outputs =
                reader.read_outputs().ok_or_else(|| bad(format!("{what}: its output accessor is out of bounds")))?;
            let vecs = |v: Vec<[f32; 3]>| -> Result<Vec<DVec3>, GltfError> {
                if v.len() != times.len() * per_key {
                    return Err(bad(format!("{what}: {} output values for {} keys", v.len(), times.len())));
                }
                v.iter()
                    .enumerate()
                    .map(|(i, a)| {
                        let d = DVec3::from_array(a.map(f64::from));
                        if d.is_finite() {
                            Ok(d)
                        } else {
                            Err(bad(format!("{what}: key {} is not finite", i / per_key)))
                        }
                    })
                    .collect()
            };
            match outputs {
                ReadOutputs::Translations(it) => {
                    node.translation_track = Some(vec3_track(&times, &vecs(it.collect())?, interp, &what)?)
                }
                ReadOutputs::Scales(it) => {
                    node.scale_track = Some(vec3_track(&times, &vecs(it.collect())?, interp, &what)?)
                }
                ReadOutputs::Rotations(it) => {
                    let q: Vec<DQuat> = it.into_f32().map(|a| DQuat::from_array(a.map(f64::from))).collect();
                    if q.len() != times.len() * per_key {
                        return Err(bad(format!("{what}: {} output values for {} keys", q.len(), times.len())));
                    }
                    if let Some(i) = q.iter().position(|q| !q.is_finite()) {
                        return Err(bad(format!("{what}: key {} is not finite", i / per_key)));
                    }
                    let keys = (0..times.len())
                        .map(|k| {
                            let (a, v, b) =
                                if per_key == 3 { (q[3 * k], q[3 * k + 1], q[3 * k + 2]) } else { (q[k], q[k], q[k]) };
                            Key { time: times[k], value: v, interp: interp_of(interp), in_tangent: a, out_tangent: b }
                        })
                        .collect();
                    node.rotation_track = Some(
                        RotationTrack::new(keys, opts.rotation, Extrapolation::Hold)
                            .map_err(|(k, m)| bad(format!("{what}: key {k}: {m}")))?,
                    );
                }
                ReadOutputs::MorphTargetWeights(it) => {
                    let w: Vec<f64> = it.into_f32().map(f64::from).collect();
                    let Some(m) = node.morph.as_mut() else {
                        return Err(bad(format!("{what}: animates weights of a node without morph targets")));
                    };
                    let nt = m.defaults.len();
                    if w.len() != times.len() * per_key * nt {
                        return Err(bad(format!(
                            "{what}: {} weights for {} keys × {nt} targets",
                            w.len(),
                            times.len()
                        )));
                    }
                    if let Some(i) = w.iter().position(|x| !x.is_finite()) {
                        return Err(bad(format!("{what}: key {} has a non-finite weight", i / (per_key * nt))));
                    }
                    for j in 0..nt {
                        // Per key: all in-tangents, all values, all out-tangents (CUBICSPLINE).
                        let keys = (0..times.len())
                            .map(|k| {
                                let at = |slot: usize| w[(per_key * k + slot) * nt + j];
                                let (a, v, b) =
                                    if per_key == 3 { (at(0), at(1), at(2)) } else { (at(0), at(0), at(0)) };
                                Key {
                                    time: times[k],
                                    value: v,
                                    interp: interp_of(interp),
                                    in_tangent: a,
                                    out_tangent: b,
                                }
                            })
                            .collect();
                        m.tracks[j] = Some(
                            Track::new(keys, Extrapolation::Hold)
                                .map_err(|(k, e)| bad(format!("{what}: key {k}: {e}")))?,
                        );
                    }
                }
            }
            node.clock =
                Some(Clock { offset: opts.time_offset, speed: opts.speed, start: 0.0, end: 0.0, mode: opts.mode });
        }
        for n in &mut out.nodes {
            if let Some(c) = &mut n.clock {
                (c.start, c.end) = (start, end);
            }
        }
    }

    Ok(())
}

fn interp_of(i: Interpolation) -> Interp {
    match i {
        Interpolation::Step => Interp::Step,
        Interpolation::Linear => Interp::Linear,
        Interpolation::CubicSpline => Interp::Cubic,
    }
}

fn vec3_track(times: &[f64], v: &[DVec3], interp: Interpolation, what: &str) -> Result<Track<DVec3>, GltfError> {
    let cubic = interp == Interpolation::CubicSpline;
    let keys = (0..times.len())
        .map(|k| {
            let (a, val, b) = if cubic { (v[3 * k], v[3 * k + 1], v[3 * k + 2]) } else { (v[k], v[k], v[k]) };
            Key { time: times[k], value: val, interp: interp_of(interp), in_tangent: a, out_tangent: b }
        })
        .collect();
    Track::new(keys, Extrapolation::Hold).map_err(|(k, m)| bad(format!("{what}: key {k}: {m}")))
}
