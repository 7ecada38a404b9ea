//! `UsdGeomPointInstancer` to placements: one node per instance (translate · orient · scale
//! from `positions`, `orientations` or `orientationsf`, `scales`, each keyed on its own
//! samples) under the instancer's node, each placing its prototype's meshes, which are read
//! once and shared (so the renderer can keep them as instances). Instance i's matrix is
//! `instancer · T(pᵢ) · R(qᵢ) · S(sᵢ) · prototype root's local · the path down to the mesh`
//! (prims between the instancer and a prototype do not count, as in USD). `invisibleIds`
//! leave instances out.

use glam::{DMat4, DQuat};
use openusd::usd::Prim;

use super::Reader;
use super::values::{self, Problem, Sampled};
use crate::anim::Node;
use crate::anim::track::Track;
use crate::anim::xform::{StackOp, XformOp, stack_matrix};

fn per_instance<T: Copy>(s: &Sampled<Vec<T>>, i: usize) -> Option<Vec<(f64, T)>> {
    s.samples.iter().map(|(t, v)| v.get(i).map(|x| (*t, *x))).collect()
}

fn linear<T: crate::anim::track::Lerp + Copy>(k: Vec<(f64, T)>) -> Track<T> {
    values::linear_track(k).expect("sample times increase")
}

pub fn read(r: &mut Reader, prim: &Prim, node: usize, binding: Option<&str>) -> Result<(), Problem> {
    let t = r.tcps;
    let protos = values::targets(prim, "prototypes")?;
    let indices = values::read(&prim.attribute("protoIndices"), t, "int[]", values::ints_of)?
        .ok_or_else(|| Problem::prim(prim, "a PointInstancer without protoIndices"))?;
    if indices.is_animated() && indices.samples.iter().any(|(_, v)| v != indices.first()) {
        r.warnings.push(format!("<{}>: protoIndices change over time; the first sample is used", prim.path()));
    }
    let indices = indices.first().clone();
    let n = indices.len();
    let positions = values::read(&prim.attribute("positions"), t, "point3f[]", values::dvec3s_of)?
        .ok_or_else(|| Problem::prim(prim, "a PointInstancer without positions"))?;
    let orient = match values::read(&prim.attribute("orientationsf"), t, "quatf[]", values::quats_of)? {
        Some(o) => Some(o),
        None => values::read(&prim.attribute("orientations"), t, "quath[]", values::quats_of)?,
    };
    let scales = values::read(&prim.attribute("scales"), t, "float3[]", values::dvec3s_of)?;
    let ids = values::first(&prim.attribute("ids"), t, "int64[]", values::ints_of)?;
    let invisible = values::first(&prim.attribute("invisibleIds"), t, "int64[]", values::ints_of)?.unwrap_or_default();
    for (name, lens) in [
        ("positions", positions.samples.iter().map(|(_, v)| v.len()).collect::<Vec<_>>()),
        ("orientations", orient.iter().flat_map(|s| s.samples.iter().map(|(_, v)| v.len())).collect()),
        ("scales", scales.iter().flat_map(|s| s.samples.iter().map(|(_, v)| v.len())).collect()),
    ] {
        if let Some(l) = lens.iter().find(|&&l| l != n) {
            return Err(Problem::prim(prim, format!("{name} has {l} entries for {n} protoIndices")));
        }
    }
    // Each prototype's meshes: (mesh prim, matrix from the prototype root's parent space).
    let mut proto_meshes: Vec<Vec<(Prim, DMat4)>> = Vec::new();
    for p in &protos {
        let root = r_prim(r, p);
        let mut found = Vec::new();
        collect(r, &root, DMat4::IDENTITY, &mut found)?;
        proto_meshes.push(found);
    }
    let base = super::super::gltf::sanitize(prim.path().to_string().trim_start_matches('/'));
    for (i, &pi) in indices.iter().enumerate() {
        let id = ids.as_ref().and_then(|ids| ids.get(i).copied()).unwrap_or(i as i64);
        if invisible.contains(&id) {
            continue;
        }
        let Some(meshes) = usize::try_from(pi).ok().and_then(|k| proto_meshes.get(k)) else {
            return Err(Problem::prim(
                prim,
                format!("protoIndices[{i}] = {pi} but there are {} prototypes", protos.len()),
            ));
        };
        let mut inst = Node::new(format!("{}[{i}]", prim.path()));
        inst.parent = Some(node);
        let tr = per_instance(&positions, i).expect("lengths checked");
        inst.translation = tr[0].1;
        inst.translation_track = (tr.len() > 1).then(|| linear(tr));
        if let Some(o) = &orient {
            let q: Vec<(f64, DQuat)> = per_instance(o, i).expect("lengths checked");
            let unit = q.iter().all(|(_, q)| (q.length_squared() - 1.0).abs() < 1e-9);
            inst.rotation = q[0].1.normalize();
            if q.len() > 1 || !unit {
                let track = values::slerp_track(q.iter().copied())
                    .map_err(|(_, m)| Problem::prim(prim, format!("orientations of instance {i}: {m}")))?;
                if unit {
                    inst.rotation_track = Some(track);
                } else {
                    // USD turns a quaternion into a matrix as stored, unnormalised (a quath is
                    // up to ~1e-3 off unit length): M(s·q̂) = (1 − s²)·I + s²·R(q̂). The stack
                    // T · R(q̂) · K · S with K = R(q̂)ᵀ·M keyed at the samples is exact there.
                    let k = q.iter().map(|&(t, q)| {
                        let s2 = q.length_squared();
                        let r = DMat4::from_quat(q.normalize());
                        (t, r.transpose() * (DMat4::IDENTITY * (1.0 - s2) + r * s2))
                    });
                    let k: Vec<(f64, DMat4)> = k.map(|(t, m)| (t, fix_w(m))).collect();
                    let tr = inst.translation_track.take().unwrap_or_else(|| linear(vec![(0.0, inst.translation)]));
                    let mut stack = vec![
                        StackOp { op: XformOp::Translate(tr), inverse: false },
                        StackOp { op: XformOp::Orient(track), inverse: false },
                        StackOp { op: XformOp::Transform(linear(k)), inverse: false },
                    ];
                    if let Some(sc) = &scales {
                        stack.push(StackOp {
                            op: XformOp::Scale(linear(per_instance(sc, i).expect("lengths checked"))),
                            inverse: false,
                        });
                    }
                    inst.stack = Some(stack);
                }
            }
        }
        if inst.stack.is_none()
            && let Some(s) = &scales
        {
            let sc = per_instance(s, i).expect("lengths checked");
            inst.scale = sc[0].1;
            inst.scale_track = (sc.len() > 1).then(|| linear(sc));
        }
        r.nodes.push(inst);
        let inode = r.node_base + r.nodes.len() - 1;
        for (mesh_prim, m) in meshes {
            let Some(parts) = r.mesh_parts(mesh_prim, binding)? else { continue };
            for p in parts.iter() {
                let mut o = p.object(inode, *m);
                o.name = format!("{base}.{i}.{}", p.name);
                r.objects.push(o);
            }
        }
    }
    Ok(())
}

fn r_prim(r: &Reader, path: &str) -> Prim {
    r.stage.prim(path)
}

/// The meshes under `prim` (inclusive) with their matrices: `m` times the local stacks
/// from `prim` down (evaluated at time 0: prototypes are placed rigidly).
fn collect(r: &mut Reader, prim: &Prim, m: DMat4, out: &mut Vec<(Prim, DMat4)>) -> Result<(), Problem> {
    if !prim.is_active().unwrap_or(false) || !prim.is_defined().unwrap_or(false) {
        return Ok(());
    }
    let (stack, _) = r.xform_stack(prim)?;
    if stack.iter().any(|s| !s.op.is_static()) {
        r.warnings.push(format!("<{}>: an animated prototype is placed as at time 0", prim.path()));
    }
    let m = m * stack_matrix(&stack, 0.0);
    if super::type_of(prim) == "Mesh" {
        out.push((prim.clone(), m));
    }
    for c in prim.children().map_err(|e| Problem::prim(prim, format!("{e:#}")))? {
        collect(r, &c, m, out)?;
    }
    Ok(())
}

/// `m` with its last row (0, 0, 0, 1): an affine 3x3 part only.
fn fix_w(m: DMat4) -> DMat4 {
    let mut c = m.to_cols_array_2d();
    for col in c.iter_mut().take(3) {
        col[3] = 0.0;
    }
    c[3] = [0.0, 0.0, 0.0, 1.0];
    DMat4::from_cols_array_2d(&c)
}
