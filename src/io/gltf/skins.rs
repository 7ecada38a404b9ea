//! A glTF skin as a binding of one primitive: joints as scene nodes, inverse bind matrices,
//! and the primitive's influences validated and normalised (repairs counted for a warning).

use glam::DMat4;

use super::nodes::Hierarchy;
use super::primitives::RawInfluences;
use super::{GltfError, bad};
use crate::model::rig::{Influences, Skin, SkinningMethod};
pub(super) fn binding<'a, 's, F>(
    skin: &'a gltf::Skin<'a>,
    (js, mut ws, per): RawInfluences,
    get: &F,
    tree: &Hierarchy,
    node_base: usize,
    fixes: &mut (usize, usize),
    what: &str,
) -> Result<Skin, GltfError>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    let joints: Vec<usize> = skin.joints().map(|j| tree.scene_index(node_base, j.index())).collect();
    let n_joints = joints.len();
    let inverse_bind: Vec<DMat4> = match skin.reader(get.clone()).read_inverse_bind_matrices() {
        Some(it) => it.map(|m| DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from)))).collect(),
        None if skin.inverse_bind_matrices().is_some() => {
            return Err(bad(format!("skin {}: inverseBindMatrices accessor is out of bounds", skin.index())));
        }
        None => vec![DMat4::IDENTITY; n_joints],
    };
    if inverse_bind.len() != n_joints || inverse_bind.iter().any(|m| !m.is_finite()) {
        return Err(bad(format!(
            "skin {}: {} inverse bind matrices for {n_joints} joints (or a non-finite one)",
            skin.index(),
            inverse_bind.len()
        )));
    }
    for (v, (j, w)) in js.iter().zip(ws.iter_mut()).enumerate() {
        for s in 0..per {
            if !w[s].is_finite() || w[s] < 0.0 {
                return Err(bad(format!(
                    "{what}: vertex {v} has skin weight {} (weights must be finite and ≥ 0)",
                    w[s]
                )));
            }
            if w[s] > 0.0 && j[s] as usize >= n_joints {
                return Err(bad(format!("{what}: vertex {v} uses joint {} but the skin has {n_joints} joints", j[s])));
            }
        }
        let sum: f32 = w[..per].iter().sum();
        if sum <= 0.0 {
            fixes.1 += 1;
            if j[0] as usize >= n_joints {
                return Err(bad(format!("{what}: vertex {v} uses joint {} but the skin has {n_joints} joints", j[0])));
            }
            w[0] = 1.0;
        } else {
            if (sum - 1.0).abs() > 1e-4 {
                fixes.0 += 1;
            }
            w[..per].iter_mut().for_each(|x| *x /= sum);
        }
    }
    let mut joints_flat = Vec::with_capacity(js.len() * per);
    let mut weights_flat = Vec::with_capacity(js.len() * per);
    for (j, w) in js.iter().zip(&ws) {
        for s in 0..per {
            // Unused slots may name any joint: point them at joint 0 with weight 0.
            joints_flat.push(if w[s] > 0.0 { j[s] } else { 0 });
            weights_flat.push(w[s]);
        }
    }
    Ok(Skin {
        joints,
        inverse_bind,
        bind_shape: None,
        influences: Influences { per_vertex: per, joints: joints_flat, weights: weights_flat },
        method: SkinningMethod::Linear,
    })
}
