//! A camera that frames the animated bounds of a scene: the default camera of a `.glb`
//! baked without a scene file.

use glam::{DVec3, Vec3};

use crate::anim::camera::{Aim, CameraRig, Position};
use crate::model::Scene;

/// A static camera looking at the centre of the bounds of every object over 9 times across
/// [start, end] (so a walk stays in frame), from `direction`, far enough that the bounding
/// sphere fits the vertical field of view `vfov_deg`.
pub fn frame_bounds(scene: &Scene, start: f64, end: f64, vfov_deg: f32, direction: Vec3) -> CameraRig {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for k in 0..9 {
        let t = start + (end - start) * k as f64 / 8.0;
        let pose = super::pose(scene, t);
        for d in super::world::deform_all(scene, &pose) {
            for p in d.positions {
                (lo, hi) = (lo.min(p), hi.max(p));
            }
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
    }
    let c = (lo + hi) * 0.5;
    let r = ((hi - lo).length() * 0.5).max(1e-3);
    let dist = r / (vfov_deg.to_radians() * 0.5).sin() * 1.05;
    let p = c + direction * dist;
    CameraRig {
        position: Position::Static(p.as_dvec3()),
        aim: Aim::LookAt(Position::Static(c.as_dvec3())),
        up: DVec3::Y,
        vfov_deg: vfov_deg as f64,
        ..CameraRig::default()
    }
}
