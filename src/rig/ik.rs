//! Inverse kinematics on joint chains, applied to a pose after forward kinematics and before
//! skinning. A chain is a list of nodes from the root joint to the end effector, each the
//! parent of the next. Solvers edit the joints' local rotations only (bone lengths stay).
//!
//! - Two-bone: closed form by the law of cosines; the bend plane contains the pole target
//!   (or keeps the current elbow side without one).
//! - Jacobian transpose (Buss's step size) and damped least squares
//!   Δθ = Jᵀ (J Jᵀ + λ² I)⁻¹ e, with optional per-joint limits on the angle away from the
//!   animated (FK) rotation.
//!
//! A target beyond the chain's reach gives a straight chain pointing at it, for every solver.
//! A non-finite intermediate leaves the pose as it was: nothing produces NaN.

use glam::{DMat3, DMat4, DQuat, DVec3};

use crate::anim::{Node, Pose, world_from_local};

use crate::model::rig::{IkChain, IkSolver, IkTarget};

/// What a solve did (for tests and benchmarks).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct IkReport {
    pub iterations: u32,
    /// Distance from the end effector to the target after solving.
    pub error: f64,
}

fn resolve(t: IkTarget, world: &[DMat4]) -> DVec3 {
    match t {
        IkTarget::Point(p) => p,
        IkTarget::Node(n) => world[n].w_axis.truncate(),
    }
}

/// Solves every chain in order (a later chain sees the earlier ones' result) and updates
/// `pose.node_world`.
pub fn solve_ik(nodes: &[Node], chains: &[IkChain], pose: &mut Pose) -> Vec<IkReport> {
    let mut reports = Vec::with_capacity(chains.len());
    for c in chains {
        let target = resolve(c.target, &pose.node_world);
        let pole = c.pole.map(|p| resolve(p, &pose.node_world));
        let before = pose.node_local.clone();
        let mut chain = Chain::new(nodes, c, pose);
        let report = chain.solve(c, target, pole);
        let ok = chain.local.iter().all(|m| m.is_finite());
        if ok {
            for (&j, m) in c.joints.iter().zip(&chain.local) {
                pose.node_local[j] = *m;
            }
        } else {
            pose.node_local = before;
        }
        pose.node_world = world_from_local(nodes, &pose.node_local);
        reports.push(report);
    }
    reports
}

/// A chain's local transforms with its root's parent frame, for fast world positions.
struct Chain {
    parent_world: DMat4,
    local: Vec<DMat4>,
    /// FK rotations (limits are measured from them).
    rest: Vec<DQuat>,
}

impl Chain {
    fn new(nodes: &[Node], c: &IkChain, pose: &Pose) -> Chain {
        let root = c.joints[0];
        let parent_world = nodes[root].parent.map_or(DMat4::IDENTITY, |p| pose.node_world[p]);
        let local: Vec<DMat4> = c.joints.iter().map(|&j| pose.node_local[j]).collect();
        let rest = local.iter().map(|m| m.to_scale_rotation_translation().1).collect();
        Chain { parent_world, local, rest }
    }

    fn worlds(&self) -> Vec<DMat4> {
        let mut w = Vec::with_capacity(self.local.len());
        let mut acc = self.parent_world;
        for l in &self.local {
            acc *= *l;
            w.push(acc);
        }
        w
    }

    fn positions(&self) -> Vec<DVec3> {
        self.worlds().iter().map(|m| m.w_axis.truncate()).collect()
    }

    /// Rotates joint i by the world-space rotation q about its own position.
    fn rotate(&mut self, i: usize, q: DQuat) {
        let w = self.worlds();
        let p = w[i].w_axis.truncate();
        let new_world = DMat4::from_translation(p) * DMat4::from_quat(q) * DMat4::from_translation(-p) * w[i];
        let parent = if i == 0 { self.parent_world } else { w[i - 1] };
        self.local[i] = parent.inverse() * new_world;
    }

    /// Clamps joint i's local rotation to `max` radians from its FK rotation.
    fn limit(&mut self, i: usize, max: f64) {
        let (s, r, t) = self.local[i].to_scale_rotation_translation();
        let rel = self.rest[i].inverse() * r;
        let (axis, mut angle) = rel.to_axis_angle();
        if angle > std::f64::consts::PI {
            angle -= 2.0 * std::f64::consts::PI;
        }
        if angle.abs() > max {
            let r = self.rest[i] * DQuat::from_axis_angle(axis, max * angle.signum());
            self.local[i] = DMat4::from_scale_rotation_translation(s, r, t);
        }
    }

    /// Points every bone at the target (the answer for an unreachable target).
    fn straighten(&mut self, target: DVec3) {
        for i in 0..self.local.len() - 1 {
            let p = self.positions();
            let (bone, want) = (p[i + 1] - p[i], target - p[i]);
            if bone.length_squared() > 0.0 && want.length_squared() > 0.0 {
                self.rotate(i, DQuat::from_rotation_arc(bone.normalize(), want.normalize()));
            }
        }
    }

    fn solve(&mut self, c: &IkChain, target: DVec3, pole: Option<DVec3>) -> IkReport {
        let n = self.local.len();
        if n < 2 || !target.is_finite() {
            return IkReport::default();
        }
        let p = self.positions();
        let reach: f64 = p.windows(2).map(|w| (w[1] - w[0]).length()).sum();
        if (target - p[0]).length() >= reach {
            self.straighten(target);
            return self.report(0, target);
        }
        match c.solver {
            IkSolver::TwoBone if n == 3 => {
                self.two_bone(target, pole);
                self.report(1, target)
            }
            // Two-bone on a longer chain is refused at load; shorter chains fall through.
            _ => self.jacobian(c, target),
        }
    }

    fn report(&self, iterations: u32, target: DVec3) -> IkReport {
        IkReport { iterations, error: (self.positions()[self.local.len() - 1] - target).length() }
    }

    fn two_bone(&mut self, target: DVec3, pole: Option<DVec3>) {
        let p = self.positions();
        let (a, b, c) = (p[0], p[1], p[2]);
        let (l1, l2) = ((b - a).length(), (c - b).length());
        let to_t = target - a;
        let d = to_t.length().clamp((l1 - l2).abs() + 1e-12, l1 + l2);
        if d <= 1e-12 || l1 <= 0.0 || l2 <= 0.0 {
            return;
        }
        let dir = to_t.normalize();
        // The bend direction: towards the pole, else towards the current elbow.
        let hint = pole.map(|q| q - a).unwrap_or(b - a);
        let mut up = hint - dir * hint.dot(dir);
        if up.length_squared() < 1e-20 {
            up = dir.any_orthonormal_vector();
        }
        let up = up.normalize();
        let cos_a = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d)).clamp(-1.0, 1.0);
        let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
        let b_want = a + (dir * cos_a + up * sin_a) * l1;
        self.rotate(0, DQuat::from_rotation_arc((b - a).normalize(), (b_want - a).normalize()));
        let p = self.positions();
        let c_want = a + dir * d;
        self.rotate(1, DQuat::from_rotation_arc((p[2] - p[1]).normalize(), (c_want - p[1]).normalize()));
    }

    fn jacobian(&mut self, c: &IkChain, target: DVec3) -> IkReport {
        let n = self.local.len();
        let mut it = 0;
        while it < c.iterations {
            let p = self.positions();
            let end = p[n - 1];
            let e = target - end;
            if e.length() <= c.tolerance {
                break;
            }
            it += 1;
            // Columns: for joint i, world axes x, y, z: axis × (end − p_i).
            let cols: Vec<DVec3> =
                (0..n - 1).flat_map(|i| [DVec3::X, DVec3::Y, DVec3::Z].map(|ax| ax.cross(end - p[i]))).collect();
            let jjt = cols.iter().fold(DMat3::ZERO, |m, c| m + outer(*c, *c));
            let dtheta: Vec<f64> = match c.solver {
                IkSolver::Transpose => {
                    // Buss: α = ⟨e, J Jᵀ e⟩ / |J Jᵀ e|².
                    let jjte = jjt * e;
                    let alpha = if jjte.length_squared() > 0.0 { e.dot(jjte) / jjte.length_squared() } else { 0.0 };
                    cols.iter().map(|c| alpha * c.dot(e)).collect()
                }
                _ => {
                    let lam2 = c.damping * c.damping;
                    let f = (jjt + DMat3::from_diagonal(DVec3::splat(lam2))).inverse() * e;
                    cols.iter().map(|c| c.dot(f)).collect()
                }
            };
            // Large steps overshoot where the linearisation fails: cap each joint's step.
            for i in 0..n - 1 {
                let w = DVec3::new(dtheta[3 * i], dtheta[3 * i + 1], dtheta[3 * i + 2]);
                let angle = w.length().min(0.5);
                if angle > 0.0 && angle.is_finite() {
                    self.rotate(i, DQuat::from_axis_angle(w.normalize(), angle));
                }
                if let Some(Some(max)) = c.limits.get(i) {
                    self.limit(i, *max);
                }
            }
        }
        self.report(it, target)
    }
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight chain along +X with the given bone lengths, as nodes and a pose.
    fn chain(lengths: &[f64]) -> (Vec<Node>, Pose) {
        let mut nodes = vec![Node::new("j0")];
        for (i, &l) in lengths.iter().enumerate() {
            let mut n = Node::new(format!("j{}", i + 1));
            n.parent = Some(i);
            n.translation = DVec3::new(l, 0.0, 0.0);
            nodes.push(n);
        }
        let anim = crate::anim::Animation { nodes: nodes.clone(), ..Default::default() };
        (nodes, anim.evaluate(0.0))
    }

    fn ik(joints: usize, target: DVec3, solver: IkSolver) -> IkChain {
        IkChain {
            name: "arm".into(),
            joints: (0..joints).collect(),
            target: IkTarget::Point(target),
            pole: None,
            solver,
            iterations: 200,
            tolerance: 1e-6,
            damping: 0.05,
            limits: vec![None; joints],
        }
    }

    fn end(pose: &Pose, i: usize) -> DVec3 {
        pose.node_world[i].w_axis.truncate()
    }

    #[test]
    fn two_bone_reaches_reachable_targets_and_matches_the_law_of_cosines() {
        let (l1, l2) = (1.0, 0.7);
        let mut worst: f64 = 0.0;
        for k in 0..200 {
            // Targets on a deterministic spiral inside the reachable shell.
            let f = k as f64 / 200.0;
            let r = 0.35 + 1.3 * f;
            let dir = DVec3::new((7.0 * f).cos(), (11.0 * f).sin(), (5.0 * f).cos() + 0.3).normalize();
            let t = dir * r;
            let (nodes, mut pose) = chain(&[l1, l2]);
            // Bend the elbow a little so the bend side is defined without a pole.
            pose.node_local[1] *= DMat4::from_rotation_z(0.3);
            pose.node_world = world_from_local(&nodes, &pose.node_local);
            let rep = solve_ik(&nodes, &[ik(3, t, IkSolver::TwoBone)], &mut pose);
            worst = worst.max(rep[0].error);
            let (a, b, c) = (end(&pose, 0), end(&pose, 1), end(&pose, 2));
            assert!(((b - a).length() - l1).abs() < 1e-9 && ((c - b).length() - l2).abs() < 1e-9);
            let elbow = (a - b).normalize().dot((c - b).normalize()).acos();
            let closed = ((l1 * l1 + l2 * l2 - r * r) / (2.0 * l1 * l2)).acos();
            assert!((elbow - closed).abs() < 1e-6, "elbow {elbow} vs {closed}");
        }
        assert!(worst < 1e-5, "worst miss {worst}");
    }

    #[test]
    fn the_pole_chooses_the_elbow_side() {
        for pole in [DVec3::Y * 5.0, -DVec3::Y * 5.0, DVec3::Z * 5.0] {
            let (nodes, mut pose) = chain(&[1.0, 1.0]);
            let mut c = ik(3, DVec3::new(1.2, 0.0, 0.0), IkSolver::TwoBone);
            c.pole = Some(IkTarget::Point(pole));
            solve_ik(&nodes, &[c], &mut pose);
            let elbow = end(&pose, 1);
            assert!(elbow.dot(pole.normalize()) > 0.7, "elbow {elbow} pole {pole}");
        }
    }

    #[test]
    fn unreachable_targets_give_a_straight_chain_pointing_at_them() {
        for solver in [IkSolver::TwoBone, IkSolver::Dls, IkSolver::Transpose] {
            let joints = if solver == IkSolver::TwoBone { 3 } else { 7 };
            let (nodes, mut pose) = chain(&vec![0.5; joints - 1]);
            let t = DVec3::new(-3.0, 4.0, 2.0) * 2.0;
            solve_ik(&nodes, &[ik(joints, t, solver)], &mut pose);
            let dir = t.normalize();
            for i in 1..joints {
                let p = end(&pose, i);
                assert!((p.normalize() - dir).length() < 1e-9, "{solver:?} joint {i}: {p}");
                assert!((p.length() - 0.5 * i as f64).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn jacobian_ik_converges_on_a_six_joint_chain() {
        // 6 rotating joints + end effector, 0.5 long each (reach 3).
        let targets = [
            DVec3::new(1.0, 1.5, 0.5),
            DVec3::new(-1.0, 0.5, 1.0),
            DVec3::new(0.2, -2.0, 1.2),
            DVec3::new(2.5, 0.3, -0.4),
            DVec3::new(0.0, 0.0, 1.0),
        ];
        for solver in [IkSolver::Dls, IkSolver::Transpose] {
            let mut max_it = 0;
            for t in targets {
                let (nodes, mut pose) = chain(&[0.5; 6]);
                let mut c = ik(7, t, solver);
                c.iterations = 500;
                let rep = solve_ik(&nodes, &[c], &mut pose)[0];
                assert!(rep.error < 1e-5, "{solver:?} target {t}: error {} after {}", rep.error, rep.iterations);
                max_it = max_it.max(rep.iterations);
            }
            // Stated bounds (docs/scene-format.md): DLS ≤ 60 iterations, transpose ≤ 500.
            let bound = if solver == IkSolver::Dls { 60 } else { 500 };
            assert!(max_it <= bound, "{solver:?} took {max_it} iterations");
        }
    }

    #[test]
    fn joint_limits_hold() {
        let (nodes, mut pose) = chain(&[0.5; 6]);
        let mut c = ik(7, DVec3::new(-0.5, 1.0, 0.0), IkSolver::Dls);
        c.limits = vec![Some(0.3); 7];
        solve_ik(&nodes, &[c], &mut pose);
        for j in 0..6 {
            let (_, r, _) = pose.node_local[j].to_scale_rotation_translation();
            assert!(r.angle_between(DQuat::IDENTITY) <= 0.3 + 1e-9, "joint {j}");
        }
        assert!(pose.node_world.iter().all(|m| m.is_finite()));
    }
}
