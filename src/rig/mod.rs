//! The `rig` stage: between animation (a [`Pose`]) and world geometry. It owns the algorithms
//! over the rig data of `model::rig`:
//! inverse kinematics (edits the pose's joint transforms after forward kinematics),
//! blend shapes and skinning (deform a mesh's vertices for the pose).
//!
//! - `ik.rs`: analytic two-bone IK with a pole vector; Jacobian IK (transpose, damped
//!   least squares) with per-joint limits for longer chains.
//! - `skin.rs`: linear blend skinning and dual-quaternion skinning.
//! - `weights.rs`: automatic skin weights from the distance to bone segments (TOML rigs).
//!
//! Everything here keeps the mesh's vertex order, so the geometry cache export can write
//! deformed vertices row for row against the source.

pub(crate) mod ik;
pub(crate) mod skin;
pub(crate) mod weights;

use glam::{Mat3, Vec3, Vec4};

use crate::anim::Pose;
use crate::model::Object;
use crate::model::rig::MorphTargets;

pub use ik::{IkReport, solve_ik};

/// An object's vertices and normals in world space for a pose, in the mesh's vertex order.
#[derive(Debug, Clone, Default)]
pub struct Deformed {
    pub positions: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
    /// Tangents (w = handedness), when the mesh has them (normal-mapped materials).
    pub tangents: Option<Vec<Vec4>>,
}

/// P = P_neutral + Σ_k w_k ΔP_k (and the same for normals, re-normalised later).
pub fn apply_morph(m: &MorphTargets, weights: &[f64], positions: &mut [Vec3], normals: Option<&mut [Vec3]>) {
    for (k, &w) in weights.iter().enumerate().take(m.positions.len()) {
        if w == 0.0 {
            continue;
        }
        let w = w as f32;
        for (p, d) in positions.iter_mut().zip(&m.positions[k]) {
            *p += *d * w;
        }
    }
    if let Some(ns) = normals {
        for (k, &w) in weights.iter().enumerate().take(m.normals.len()) {
            let (Some(dn), true) = (&m.normals[k], w != 0.0) else { continue };
            for (n, d) in ns.iter_mut().zip(dn) {
                *n += *d * w as f32;
            }
        }
    }
}

/// The object's world-space vertices in `pose`: morph (object space), then skinning (which
/// replaces the node transform, as glTF specifies) or the rigid node × object transform.
pub fn deform(obj: &Object, pose: &Pose) -> Deformed {
    let mesh = &obj.mesh;
    let d = obj.deform.as_deref();
    let morph = d.and_then(|d| d.morph.as_ref());
    let weights: &[f64] = obj.node.map_or(&[], |n| &pose.weights[n]);
    let (mut positions, mut normals) = (mesh.positions.clone(), mesh.normals.clone());
    if let Some(m) = morph {
        apply_morph(m, weights, &mut positions, normals.as_deref_mut());
    }
    if let Some(skin) = d.and_then(|d| d.skin.as_ref()) {
        let mats = skin.joint_matrices(&pose.node_world);
        let mut out = Deformed {
            positions: vec![Vec3::ZERO; positions.len()],
            normals: None,
            tangents: obj.tangents.as_ref().map(|t| skin_tangents(skin, &mats, t)),
        };
        match &normals {
            Some(ns) => {
                let mut on = vec![Vec3::ZERO; ns.len()];
                skin.apply(&mats, &positions, Some(ns), &mut out.positions, Some(&mut on));
                out.normals = Some(on);
            }
            None => skin.apply(&mats, &positions, None, &mut out.positions, None),
        }
        return out;
    }
    let m = match obj.node {
        Some(n) => (pose.node_world[n] * obj.object_to_world.as_dmat4()).as_mat4(),
        None => obj.object_to_world,
    };
    let nm = Mat3::from_mat4(m).inverse().transpose();
    for p in &mut positions {
        *p = m.transform_point3(*p);
    }
    if let Some(ns) = &mut normals {
        for n in ns.iter_mut() {
            *n = (nm * *n).normalize_or_zero();
        }
    }
    let tangents = obj.tangents.as_ref().map(|t| crate::eval::world::transform_tangents(Mat3::from_mat4(m), t));
    Deformed { positions, normals, tangents }
}

/// Tangents moved by the skin: each by its vertex's blended joint matrix (linear blending,
/// also under dual-quaternion skinning: a tangent only orients the normal map).
fn skin_tangents(skin: &crate::model::rig::Skin, mats: &[glam::Mat4], t: &[Vec4]) -> Vec<Vec4> {
    let bind = skin.bind_shape.map(Mat3::from_mat4);
    t.iter()
        .enumerate()
        .map(|(v, t)| {
            let (js, ws) = skin.influences.of(v);
            let mut m = Mat3::ZERO;
            for (&j, &w) in js.iter().zip(ws) {
                if w != 0.0 {
                    m += Mat3::from_mat4(mats[j as usize]) * w;
                }
            }
            let d = bind.map_or(t.truncate(), |b| b * t.truncate());
            (m * d).normalize_or_zero().extend(t.w)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morph_adds_weighted_deltas() {
        let m = MorphTargets { positions: vec![vec![Vec3::X], vec![Vec3::Y]], normals: vec![None, None] };
        let mut p = [Vec3::ZERO];
        apply_morph(&m, &[0.5, -2.0], &mut p, None);
        assert_eq!(p[0], Vec3::new(0.5, -2.0, 0.0));
    }
}
