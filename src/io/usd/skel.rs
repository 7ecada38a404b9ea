//! UsdSkel to bake's skins and blend shapes.
//!
//! A `Skeleton` becomes one node per joint under the skeleton prim's node (a joint's parent is
//! the joint its path extends, `root/mid` under `root`). A joint the `SkelAnimation`
//! (`skel:animationSource`) lists gets translate · rotate · scale tracks from the animation's
//! arrays (mapped by joint name, in the animation's own order); any other joint keeps its
//! `restTransform`. A bound mesh (`skel:skeleton`, its own or inherited) skins with
//! `Sᵢ = skelSpaceJointᵢ · bindTransformᵢ⁻¹` after `geomBindTransform`, its
//! `jointIndices` naming `skel:joints` when the mesh authors them; joint-to-world is the
//! skeleton-space joint times the skeleton prim's local-to-world, so the mesh prim's own
//! transform does not count (UsdSkel's rule, and what bake's skins do). Blend shapes
//! (`skel:blendShapes` / `skel:blendShapeTargets`, sparse `pointIndices`) apply before
//! skinning with the animation's `blendShapeWeights` mapped by name.

use std::sync::Arc;

use glam::{DMat4, Vec3};
use openusd::usd::Prim;

use super::Reader;
use super::values::{self, Problem, Sampled};
use crate::anim::track::{Lerp, Track};
use crate::anim::{MorphWeights, Node};
use crate::model::rig::{Deformer, Influences, MorphTargets, Skin, SkinningMethod};

/// A skeleton read into nodes.
pub struct Skeleton {
    /// Joint paths (`root/mid`), in the skeleton's order.
    pub joints: Vec<String>,
    /// Scene node per joint.
    pub nodes: Vec<usize>,
    /// Skeleton-space bind transforms per joint.
    pub bind: Vec<DMat4>,
    /// The animation's blend-shape names and their weights over time, per name.
    pub shapes: Vec<(String, Track<f64>)>,
}

/// A skinned mesh waiting for its skeleton: its objects, prim and skeleton path.
pub struct Pending {
    pub objects: std::ops::Range<usize>,
    pub mesh: String,
    pub node: usize,
    pub skeleton: String,
}

fn linear<T: Lerp + Copy>(k: Vec<(f64, T)>) -> Option<Track<T>> {
    values::linear_track(k).ok()
}

/// Element `k` of every sample of an array attribute.
fn column<T: Copy>(s: &Sampled<Vec<T>>, k: usize) -> Option<Vec<(f64, T)>> {
    s.samples.iter().map(|(t, v)| v.get(k).map(|x| (*t, *x))).collect()
}

/// Reads the skeleton at `prim` (its own node `node`) into joint nodes.
pub fn skeleton(r: &mut Reader, prim: &Prim, node: usize, anim_source: Option<&str>) -> Result<(), Problem> {
    let t = r.tcps;
    let joints = values::first(&prim.attribute("joints"), t, "token[]", values::tokens_of)?.unwrap_or_default();
    let n = joints.len();
    let mats = |name: &str| -> Result<Option<Vec<DMat4>>, Problem> {
        let attr = prim.attribute(name);
        let m = values::first(&attr, t, "matrix4d[]", |v| match v {
            openusd::sdf::Value::Matrix4dVec(a) => {
                Some(a.iter().map(|m| DMat4::from_cols_array(&m.0)).collect::<Vec<DMat4>>())
            }
            _ => None,
        })?;
        match m {
            Some(m) if m.len() != n => Err(Problem::at(&attr, format!("{} matrices for {n} joints", m.len()))),
            m => Ok(m),
        }
    };
    let bind = mats("bindTransforms")?.unwrap_or_else(|| vec![DMat4::IDENTITY; n]);
    let rest = mats("restTransforms")?;
    // The animation: own `skel:animationSource`, else the one inherited from the SkelRoot.
    let own = values::first_target(prim, "skel:animationSource")?;
    let anim_path = own.as_deref().or(anim_source).map(str::to_string);
    let anim = anim_path.as_ref().map(|p| r.stage.prim(p.as_str())).filter(|a| a.is_valid().unwrap_or(false));
    let (mut tr, mut rot, mut sc, mut anim_joints) = (None, None, None, Vec::new());
    let mut shapes = Vec::new();
    if let Some(a) = &anim {
        anim_joints = values::first(&a.attribute("joints"), t, "token[]", values::tokens_of)?.unwrap_or_default();
        tr = values::read(&a.attribute("translations"), t, "float3[]", values::dvec3s_of)?;
        rot = values::read(&a.attribute("rotations"), t, "quatf[]", values::quats_of)?;
        sc = values::read(&a.attribute("scales"), t, "half3[]", values::dvec3s_of)?;
        let names = values::first(&a.attribute("blendShapes"), t, "token[]", values::tokens_of)?.unwrap_or_default();
        let weights = values::read(&a.attribute("blendShapeWeights"), t, "float[]", |v| {
            values::ints_of(v).map(|i| i.iter().map(|&x| x as f64).collect()).or_else(|| match v {
                openusd::sdf::Value::FloatVec(f) => Some(f.iter().map(|&x| x as f64).collect::<Vec<f64>>()),
                openusd::sdf::Value::DoubleVec(f) => Some(f.clone()),
                _ => None,
            })
        })?;
        if let Some(w) = &weights {
            for (k, name) in names.iter().enumerate() {
                if let Some(track) = column(w, k).and_then(linear) {
                    shapes.push((name.clone(), track));
                }
            }
        }
    } else if let Some(p) = &anim_path {
        r.warnings.push(format!("<{}>: animation source <{p}> does not exist; the rest pose is used", prim.path()));
    }
    let mut nodes = Vec::with_capacity(n);
    for (i, j) in joints.iter().enumerate() {
        let parent = j.rsplit_once('/').and_then(|(p, _)| joints[..i].iter().position(|q| q == p));
        let mut jn = Node::new(format!("{}:{j}", prim.path()));
        jn.parent = Some(match parent {
            Some(p) => nodes[p],
            None => node,
        });
        let rest_m = rest.as_ref().map_or(bind_local(&bind, &joints, i), |r| r[i]);
        match anim_joints.iter().position(|a| a == j) {
            Some(k) => {
                let (s0, r0, t0) = rest_m.to_scale_rotation_translation();
                let keyed = |x: Option<Vec<(f64, glam::DVec3)>>| x.filter(|v| !v.is_empty());
                match keyed(tr.as_ref().and_then(|s| column(s, k))) {
                    Some(v) if v.len() > 1 => jn.translation_track = linear(v),
                    Some(v) => jn.translation = v[0].1,
                    None => jn.translation = t0,
                }
                match keyed(sc.as_ref().and_then(|s| column(s, k))) {
                    Some(v) if v.len() > 1 => jn.scale_track = linear(v),
                    Some(v) => jn.scale = v[0].1,
                    None => jn.scale = s0,
                }
                match rot.as_ref().and_then(|s| column(s, k)).filter(|v| !v.is_empty()) {
                    Some(v) if v.len() > 1 => {
                        jn.rotation_track = Some(
                            values::slerp_track(v)
                                .map_err(|(_, m)| Problem::prim(prim, format!("rotations of joint {j}: {m}")))?,
                        );
                    }
                    Some(v) => jn.rotation = v[0].1.normalize(),
                    None => jn.rotation = r0,
                }
            }
            None => jn.matrix = Some(rest_m),
        }
        r.nodes.push(jn);
        nodes.push(r.node_base + r.nodes.len() - 1);
    }
    r.skeletons.insert(prim.path().to_string(), Skeleton { joints, nodes, bind, shapes });
    Ok(())
}

/// A joint's local transform from the bind pose (when no rest transforms are authored).
fn bind_local(bind: &[DMat4], joints: &[String], i: usize) -> DMat4 {
    let parent = joints[i].rsplit_once('/').and_then(|(p, _)| joints[..i].iter().position(|q| q == p));
    match parent {
        Some(p) => bind[p].inverse() * bind[i],
        None => bind[i],
    }
}

/// Binds every pending mesh to its skeleton.
pub fn bind_all(r: &mut Reader, pending: Vec<Pending>) -> Result<(), Problem> {
    for p in pending {
        let Some(skel) = r.skeletons.get(&p.skeleton) else {
            r.warnings.push(format!("<{}>: skeleton <{}> not found; the mesh is not skinned", p.mesh, p.skeleton));
            continue;
        };
        let prim = r.stage.prim(p.mesh.as_str());
        let (deformer, weights) = bind(r, &prim, skel, &r.objects[p.objects.start])?;
        let deformer = Arc::new(deformer);
        for o in &mut r.objects[p.objects.clone()] {
            o.deform = Some(deformer.clone());
        }
        if let Some(w) = weights {
            r.nodes[p.node - r.node_base].morph = Some(w);
        }
    }
    Ok(())
}

fn bind(
    r: &Reader,
    prim: &Prim,
    skel: &Skeleton,
    object: &crate::model::Object,
) -> Result<(Deformer, Option<MorphWeights>), Problem> {
    let t = r.tcps;
    let verts = object.mesh.positions.len();
    let split = object.split_from.as_deref().map_or(&[][..], |v| &v[..]);
    let points = verts - split.len();
    let source = |v: usize| if v < points { v } else { split[v - points] as usize };
    // Mesh joint order → skeleton joint.
    let mesh_joints = values::first(&prim.attribute("skel:joints"), t, "token[]", values::tokens_of)?;
    let order: Vec<usize> = match &mesh_joints {
        Some(names) => names
            .iter()
            .map(|n| {
                skel.joints
                    .iter()
                    .position(|j| j == n)
                    .ok_or_else(|| Problem::prim(prim, format!("skel:joints names `{n}`, not a joint of the skeleton")))
            })
            .collect::<Result<_, _>>()?,
        None => (0..skel.joints.len()).collect(),
    };
    let ji_attr = prim.attribute("primvars:skel:jointIndices");
    let jw_attr = prim.attribute("primvars:skel:jointWeights");
    let ji = values::first(&ji_attr, t, "int[]", values::ints_of)?.unwrap_or_default();
    let jw = values::first(&jw_attr, t, "float[]", |v| match v {
        openusd::sdf::Value::FloatVec(f) => Some(f.clone()),
        openusd::sdf::Value::DoubleVec(f) => Some(f.iter().map(|&x| x as f32).collect()),
        _ => values::ints_of(v).map(|i| i.iter().map(|&x| x as f32).collect()),
    })?
    .unwrap_or_default();
    let meta_i = |a: &openusd::usd::Attribute, k: &str| a.get_metadata::<openusd::sdf::Value>(k).ok().flatten();
    let k = meta_i(&ji_attr, "elementSize").and_then(|v| values::f64_of(&v)).unwrap_or(1.0).max(1.0) as usize;
    let constant =
        meta_i(&ji_attr, "interpolation").and_then(|v| values::token_of(&v)).is_some_and(|s| s == "constant");
    let sets = if constant { 1 } else { points };
    if ji.len() != sets * k || jw.len() != sets * k {
        return Err(Problem::prim(
            prim,
            format!(
                "{} joint indices and {} weights, expected {} ({} x elementSize {k})",
                ji.len(),
                jw.len(),
                sets * k,
                sets
            ),
        ));
    }
    let slots = if k <= 4 { 4 } else { 8 };
    let mut joints = Vec::with_capacity(verts * slots);
    let mut weights = Vec::with_capacity(verts * slots);
    for v in 0..verts {
        let s = if constant { 0 } else { source(v) };
        let mut inf: Vec<(f32, u16)> = (0..k)
            .map(|e| {
                let j = ji[s * k + e];
                let j = usize::try_from(j).ok().filter(|&j| j < order.len()).ok_or_else(|| {
                    Problem::at(&ji_attr, format!("joint index {j} outside the {} joints", order.len()))
                })?;
                Ok((jw[s * k + e], j as u16))
            })
            .collect::<Result<_, Problem>>()?;
        inf.sort_by(|a, b| b.0.total_cmp(&a.0));
        inf.truncate(slots);
        let sum: f32 = inf.iter().map(|x| x.0).sum();
        for e in 0..slots {
            let (w, j) = inf.get(e).copied().unwrap_or((0.0, 0));
            joints.push(j);
            weights.push(if sum > 0.0 {
                w / sum
            } else if e == 0 {
                1.0
            } else {
                0.0
            });
        }
    }
    let geom_bind =
        values::first(&prim.attribute("primvars:skel:geomBindTransform"), t, "matrix4d", values::matrix_of)?;
    let skin = Skin {
        joints: order.iter().map(|&j| skel.nodes[j]).collect(),
        inverse_bind: order.iter().map(|&j| skel.bind[j].inverse()).collect(),
        bind_shape: geom_bind.map(|m| m.as_mat4()),
        influences: Influences { per_vertex: slots, joints, weights },
        method: SkinningMethod::Linear,
    };
    // Blend shapes, dense over the vertices (copies follow their points).
    let names =
        values::first(&prim.attribute("skel:blendShapes"), t, "token[]", values::tokens_of)?.unwrap_or_default();
    let targets = values::targets(prim, "skel:blendShapeTargets")?;
    let mut morph = None;
    let mut mw = None;
    if !names.is_empty() {
        let mut positions = Vec::new();
        let mut tracks = Vec::new();
        for (s, name) in names.iter().enumerate() {
            let Some(target) = targets.get(s) else {
                return Err(Problem::prim(prim, format!("blend shape `{name}` has no skel:blendShapeTargets entry")));
            };
            let shape = r.stage.prim(target.to_string().as_str());
            let offsets =
                values::first(&shape.attribute("offsets"), t, "vector3f[]", values::vec3s_of)?.unwrap_or_default();
            let idx = values::first(&shape.attribute("pointIndices"), t, "int[]", values::ints_of)?;
            let mut dense = vec![Vec3::ZERO; points];
            match idx {
                Some(ix) => {
                    for (o, &i) in offsets.iter().zip(&ix) {
                        if let Some(d) = usize::try_from(i).ok().and_then(|i| dense.get_mut(i)) {
                            *d = *o;
                        }
                    }
                }
                None => dense.iter_mut().zip(&offsets).for_each(|(d, o)| *d = *o),
            }
            positions.push((0..verts).map(|v| dense[source(v)]).collect());
            tracks.push(skel.shapes.iter().find(|(n, _)| n == name).map(|(_, k)| k.clone()));
        }
        let count = positions.len();
        morph = Some(MorphTargets { positions, normals: vec![None; count] });
        mw = Some(MorphWeights { defaults: vec![0.0; count], tracks, scene_tracks: Vec::new() });
    }
    Ok((Deformer { morph, skin: Some(skin) }, mw))
}
