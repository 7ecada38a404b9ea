//! The pose at time t: the animation evaluated (tracks, hierarchy, camera rig, material
//! tracks), then the IK chains solved on it.

use crate::anim::Pose;
use crate::model::Scene;
use crate::rig::IkReport;

/// The animation evaluated at time t, then the rig stage (IK) applied to it.
pub fn pose(scene: &Scene, t: f64) -> Pose {
    pose_and_ik(scene, t).0
}

/// As [`pose`], with what each IK chain's solve did (iterations, remaining error).
pub fn pose_and_ik(scene: &Scene, t: f64) -> (Pose, Vec<IkReport>) {
    let mut pose = scene.animation.evaluate(t);
    let reports = if scene.ik.is_empty() {
        Vec::new()
    } else {
        crate::rig::solve_ik(&scene.animation.nodes, &scene.ik, &mut pose)
    };
    (pose, reports)
}
