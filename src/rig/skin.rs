//! Skinning: each vertex follows a weighted set of joints.
//!
//! Linear blend skinning (LBS): v' = (Σ_i w_i M_i) v with M_i = world(joint_i) × inverseBind_i;
//! normals by the inverse transpose of the blended 3×3 (its cofactor matrix, which differs only
//! by the factor det, removed by re-normalising). Dual-quaternion skinning (Kavan et al. 2007)
//! blends the joints' rigid motions as dual quaternions, so a twisted joint keeps its volume
//! instead of collapsing (LBS's candy wrapper). Vertices keep their order.

use glam::{DMat4, DQuat, Mat4, Quat, Vec3, Vec4};
use rayon::prelude::*;

pub use crate::model::rig::{Influences, Skin, SkinningMethod};

/// Vertices per parallel task: large enough that scheduling is noise, small enough to balance.
const CHUNK: usize = 8192;

impl Skin {
    /// M_i = world(joint_i) × inverseBind_i, composed in f64 and rounded once.
    pub fn joint_matrices(&self, world: &[DMat4]) -> Vec<Mat4> {
        self.joints.iter().zip(&self.inverse_bind).map(|(&j, ib)| (world[j] * *ib).as_mat4()).collect()
    }

    /// Skins `pos` (and `nrm`) into `out_pos` (`out_nrm`), in parallel over vertex chunks.
    pub fn apply(
        &self,
        mats: &[Mat4],
        pos: &[Vec3],
        nrm: Option<&[Vec3]>,
        out_pos: &mut [Vec3],
        out_nrm: Option<&mut [Vec3]>,
    ) {
        let staged;
        let (pos, nrm) = match self.bind_shape {
            Some(b) => {
                let nm = glam::Mat3::from_mat4(b).inverse().transpose();
                staged = (
                    pos.iter().map(|&p| b.transform_point3(p)).collect::<Vec<_>>(),
                    nrm.map(|ns| ns.iter().map(|&n| nm * n).collect::<Vec<_>>()),
                );
                (&staged.0[..], staged.1.as_deref())
            }
            None => (pos, nrm),
        };
        match self.method {
            SkinningMethod::Linear => lbs(mats, &self.influences, pos, nrm, out_pos, out_nrm),
            SkinningMethod::DualQuaternion => {
                let dqs: Vec<DualQuat> = mats.iter().map(|m| DualQuat::from_mat4(*m)).collect();
                dual_quaternion(&dqs, &self.influences, pos, nrm, out_pos, out_nrm)
            }
        }
    }
}

/// Linear blend skinning of positions and (optionally) normals.
pub fn lbs(
    mats: &[Mat4],
    infl: &Influences,
    pos: &[Vec3],
    nrm: Option<&[Vec3]>,
    out_pos: &mut [Vec3],
    out_nrm: Option<&mut [Vec3]>,
) {
    // Fixed influence counts compile to unrolled loops (`bake bench skin` compares).
    match infl.per_vertex {
        4 => lbs_k::<4>(mats, infl, pos, nrm, out_pos, out_nrm),
        8 => lbs_k::<8>(mats, infl, pos, nrm, out_pos, out_nrm),
        _ => lbs_k::<0>(mats, infl, pos, nrm, out_pos, out_nrm),
    }
}

/// LBS with K influences per vertex (K = 0: read it from `infl`).
fn lbs_k<const K: usize>(
    mats: &[Mat4],
    infl: &Influences,
    pos: &[Vec3],
    nrm: Option<&[Vec3]>,
    out_pos: &mut [Vec3],
    out_nrm: Option<&mut [Vec3]>,
) {
    let k = if K == 0 { infl.per_vertex } else { K };
    let run = |start: usize, op: &mut [Vec3], on: Option<&mut [Vec3]>| {
        let end = start + op.len();
        let (js, ws) = (&infl.joints[start * k..end * k], &infl.weights[start * k..end * k]);
        let ps = &pos[start..end];
        // Iterators over exact chunks: no bounds checks in the loop. Zero weights are blended
        // too (their joint slot is valid): cheaper than a branch per influence.
        let blend = |j: &[u16], w: &[f32]| {
            let (mut c0, mut c1, mut c2, mut c3) = (Vec4::ZERO, Vec4::ZERO, Vec4::ZERO, Vec4::ZERO);
            for (&j, &w) in j.iter().zip(w) {
                let m = &mats[j as usize];
                c0 += m.x_axis * w;
                c1 += m.y_axis * w;
                c2 += m.z_axis * w;
                c3 += m.w_axis * w;
            }
            (c0, c1, c2, c3)
        };
        match (on, nrm) {
            (Some(on), Some(nrm)) => {
                let it = op.iter_mut().zip(on.iter_mut()).zip(ps).zip(&nrm[start..end]);
                for ((((o, onv), p), n), (j, w)) in it.zip(js.chunks_exact(k).zip(ws.chunks_exact(k))) {
                    let (c0, c1, c2, c3) = blend(j, w);
                    *o = (c0 * p.x + c1 * p.y + c2 * p.z + c3).truncate();
                    let (a, b, c) = (c0.truncate(), c1.truncate(), c2.truncate());
                    let (bc, ca, ab) = (b.cross(c), c.cross(a), a.cross(b));
                    // Cofactor = det × inverse transpose: flip when det < 0 to keep the orientation.
                    let s = if a.dot(bc) < 0.0 { -1.0 } else { 1.0 };
                    *onv = ((bc * n.x + ca * n.y + ab * n.z) * s).normalize_or_zero();
                }
            }
            _ => {
                for ((o, p), (j, w)) in op.iter_mut().zip(ps).zip(js.chunks_exact(k).zip(ws.chunks_exact(k))) {
                    let (c0, c1, c2, c3) = blend(j, w);
                    *o = (c0 * p.x + c1 * p.y + c2 * p.z + c3).truncate();
                }
            }
        }
    };
    chunked(pos.len(), out_pos, out_nrm, run);
}

/// Splits the output into chunks and runs `f(start, positions, normals)` on each in parallel.
fn chunked<F>(n: usize, out_pos: &mut [Vec3], out_nrm: Option<&mut [Vec3]>, f: F)
where
    F: Fn(usize, &mut [Vec3], Option<&mut [Vec3]>) + Sync,
{
    debug_assert_eq!(out_pos.len(), n);
    match out_nrm {
        Some(on) => out_pos
            .par_chunks_mut(CHUNK)
            .zip(on.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (p, nn))| f(c * CHUNK, p, Some(nn))),
        None => out_pos.par_chunks_mut(CHUNK).enumerate().for_each(|(c, p)| f(c * CHUNK, p, None)),
    }
}

/// A unit dual quaternion: rotation `real`, translation t encoded as dual = ½ t · real.
#[derive(Debug, Clone, Copy)]
pub struct DualQuat {
    pub real: Quat,
    pub dual: Quat,
}

impl DualQuat {
    /// The rigid part of a joint matrix (scale and shear are dropped: DQS blends rigid motions).
    pub fn from_mat4(m: Mat4) -> DualQuat {
        let (_, r, t) = m.as_dmat4().to_scale_rotation_translation();
        let r = r.normalize();
        let d = DQuat::from_xyzw(t.x, t.y, t.z, 0.0) * r * 0.5;
        DualQuat { real: r.as_quat(), dual: d.as_quat() }
    }
}

/// Dual-quaternion skinning of positions and (optionally) normals.
pub fn dual_quaternion(
    dqs: &[DualQuat],
    infl: &Influences,
    pos: &[Vec3],
    nrm: Option<&[Vec3]>,
    out_pos: &mut [Vec3],
    out_nrm: Option<&mut [Vec3]>,
) {
    let run = |start: usize, op: &mut [Vec3], on: Option<&mut [Vec3]>| {
        let mut on = on;
        for (i, o) in op.iter_mut().enumerate() {
            let v = start + i;
            let (js, ws) = infl.of(v);
            let (mut real, mut dual) = (Vec4::ZERO, Vec4::ZERO);
            let mut pivot: Option<Vec4> = None;
            for (&j, &w) in js.iter().zip(ws) {
                if w == 0.0 {
                    continue;
                }
                let q = dqs[j as usize];
                let (r, d) = (Vec4::from(q.real), Vec4::from(q.dual));
                // Antipodality: blend every quaternion on the pivot's hemisphere.
                let piv = *pivot.get_or_insert(r);
                let w = if piv.dot(r) < 0.0 { -w } else { w };
                real += r * w;
                dual += d * w;
            }
            let len = real.length();
            if len < 1e-12 {
                *o = pos[v];
                if let (Some(on), Some(nrm)) = (on.as_deref_mut(), nrm) {
                    on[i] = nrm[v];
                }
                continue;
            }
            let (r, d) = (Quat::from_vec4(real / len), Quat::from_vec4(dual / len));
            let t = (d * r.conjugate()) * 2.0;
            *o = r * pos[v] + Vec3::new(t.x, t.y, t.z);
            if let (Some(on), Some(nrm)) = (on.as_deref_mut(), nrm) {
                on[i] = (r * nrm[v]).normalize_or_zero();
            }
        }
    };
    chunked(pos.len(), out_pos, out_nrm, run);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_joint(method: SkinningMethod, m: Mat4) -> (Vec<Vec3>, Vec<Vec3>) {
        let skin = Skin {
            joints: vec![0],
            inverse_bind: vec![DMat4::IDENTITY],
            bind_shape: None,
            influences: Influences {
                per_vertex: 4,
                joints: vec![0; 8],
                weights: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            },
            method,
        };
        let pos = [Vec3::new(1.0, 2.0, 3.0), Vec3::new(-1.0, 0.5, 0.0)];
        let nrm = [Vec3::X, Vec3::Y];
        let (mut op, mut on) = (vec![Vec3::ZERO; 2], vec![Vec3::ZERO; 2]);
        skin.apply(&[m], &pos, Some(&nrm), &mut op, Some(&mut on));
        (op, on)
    }

    #[test]
    fn a_single_rigid_joint_moves_vertices_rigidly_in_both_methods() {
        let m = Mat4::from_rotation_translation(Quat::from_rotation_y(0.7), Vec3::new(1.0, -2.0, 0.5));
        for method in [SkinningMethod::Linear, SkinningMethod::DualQuaternion] {
            let (p, n) = one_joint(method, m);
            assert!((p[0] - m.transform_point3(Vec3::new(1.0, 2.0, 3.0))).length() < 1e-5, "{method:?}");
            assert!((n[0] - m.transform_vector3(Vec3::X)).length() < 1e-5, "{method:?}");
        }
    }

    #[test]
    fn lbs_normals_use_the_inverse_transpose() {
        // Non-uniform scale: a normal of the plane x + y = 0 stays perpendicular to it.
        let m = Mat4::from_scale(Vec3::new(2.0, 1.0, 1.0));
        let skin_normal = {
            let skin = Skin {
                joints: vec![0],
                inverse_bind: vec![DMat4::IDENTITY],
                bind_shape: None,
                influences: Influences { per_vertex: 4, joints: vec![0; 4], weights: vec![1.0, 0.0, 0.0, 0.0] },
                method: SkinningMethod::Linear,
            };
            let (mut op, mut on) = (vec![Vec3::ZERO], vec![Vec3::ZERO]);
            skin.apply(&[m], &[Vec3::ZERO], Some(&[Vec3::new(1.0, 1.0, 0.0).normalize()]), &mut op, Some(&mut on));
            on[0]
        };
        let tangent = m.transform_vector3(Vec3::new(1.0, -1.0, 0.0));
        assert!(skin_normal.dot(tangent).abs() < 1e-6);
        assert!((skin_normal.length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn dqs_keeps_volume_where_lbs_collapses() {
        // Half-way between identity and a 180° twist about X: LBS averages the matrices to a
        // degenerate one (the point collapses onto the axis); DQS rotates it by 90°.
        let twist = Mat4::from_rotation_x(std::f32::consts::PI * 0.999);
        let p = Vec3::new(0.0, 1.0, 0.0);
        let infl = Influences { per_vertex: 4, joints: vec![0, 1, 0, 0], weights: vec![0.5, 0.5, 0.0, 0.0] };
        let mut out = [Vec3::ZERO];
        lbs(&[Mat4::IDENTITY, twist], &infl, &[p], None, &mut out, None);
        assert!(out[0].length() < 0.01, "LBS {:?}", out[0]);
        let dq = [DualQuat::from_mat4(Mat4::IDENTITY), DualQuat::from_mat4(twist)];
        dual_quaternion(&dq, &infl, &[p], None, &mut out, None);
        assert!((out[0].length() - 1.0).abs() < 1e-4, "DQS {:?}", out[0]);
    }
}
