//! The shutter as the renderer sees it. Every camera sample draws a time in [0, 1] over the
//! open shutter (its own sampler dimension, so times are stratified across a pixel's
//! samples); the time selects the camera and, through the motion tree, the triangles.
//! Between two motion steps the camera moves as pbrt's `AnimatedTransform` does (position
//! and scale linearly, orientation by slerp), so a panning camera blurs along an arc; vertices
//! move linearly (`eval::world::Motion`).

use glam::Vec3;

use super::camera::{Camera, Pose};
use crate::eval::world::Motion;
use crate::model;

/// One segment of a moving camera, prepared so that its pose at a fraction f costs one
/// polynomial sin/cos and a few multiply-adds (not a slerp with `acos` and two `sin`s and a
/// new camera per sample): the
/// slerp from q0 to q1 is q0 · R(u, f φ), a turn about the fixed axis u of q0⁻¹ q1, so each
/// basis vector e of the camera is R0 (c + a cos fφ + b sin fφ) with c = u (u·e),
/// a = e − c, b = u × e (Rodrigues) — those three vectors, times R0, kept per basis vector.
#[derive(Debug, Clone, Copy)]
struct Segment {
    o0: Vec3,
    o1: Vec3,
    /// [right, up, forward] as (c, a, b) in world space.
    basis: [[Vec3; 3]; 3],
    /// The segment's turn φ, in turns (φ / 2π).
    turns: f32,
}

impl Segment {
    fn new(a: &model::Camera, b: &model::Camera) -> Segment {
        let (_, q0, o0) = a.camera_to_world.to_scale_rotation_translation();
        let (_, mut q1, o1) = b.camera_to_world.to_scale_rotation_translation();
        if q0.dot(q1) < 0.0 {
            q1 = -q1;
        }
        let (u, phi) = (q0.inverse() * q1).normalize().to_axis_angle();
        let u = if u.is_finite() && u.length_squared() > 0.5 { u.normalize() } else { Vec3::Y };
        let basis = [Vec3::X, Vec3::Y, -Vec3::Z].map(|e| {
            let c = u * u.dot(e);
            [q0 * c, q0 * (e - c), q0 * u.cross(e)]
        });
        Segment { o0, o1, basis, turns: phi / std::f32::consts::TAU }
    }

    #[inline(always)]
    fn pose(&self, f: f32) -> Pose {
        let (s, c) = crate::math::trig::sin_cos_turns(self.turns * f);
        // Unit up to rounding (c, a, b are orthogonal, |a| = |b|, |c|² + |a|² = 1), and the
        // camera normalises the ray it makes: no normalisation here.
        let e = |[k, a, b]: [Vec3; 3]| k + a * c + b * s;
        Pose {
            origin: self.o0.lerp(self.o1, f),
            right: e(self.basis[0]),
            up: e(self.basis[1]),
            forward: e(self.basis[2]),
        }
    }
}

/// How the camera moves during the shutter.
#[derive(Debug, Clone)]
enum CameraMotion {
    Still,
    /// Only its pose moves: the segments between the steps, and the camera's intrinsics.
    Pose {
        segments: Vec<Segment>,
        camera: Camera,
    },
    /// Its field of view, aperture or focus change too (a zoom or a focus pull while the
    /// shutter is open): the model camera interpolated and rebuilt per sample.
    Full(Vec<model::Camera>),
}

/// What varies with a ray's time.
#[derive(Debug, Clone)]
pub struct Shutter {
    /// Where the frame's own time lies in the shutter (the AOVs' time).
    pub frame_time: f32,
    /// The shutter curve's knots and cumulative areas (empty: a box, times uniform).
    curve: (Vec<f32>, Vec<f32>),
    camera: CameraMotion,
    width: u32,
    height: u32,
}

impl Shutter {
    pub fn new(m: &Motion, width: u32, height: u32) -> Shutter {
        let c = &m.cameras;
        let camera = if c.len() < 2 {
            CameraMotion::Still
        } else if c.iter().all(|x| {
            (x.vfov_deg, x.aperture_radius, x.focus_distance, x.blades, x.blade_rotation_deg, x.ortho_height, x.shift)
                == (
                    c[0].vfov_deg,
                    c[0].aperture_radius,
                    c[0].focus_distance,
                    c[0].blades,
                    c[0].blade_rotation_deg,
                    c[0].ortho_height,
                    c[0].shift,
                )
        }) {
            CameraMotion::Pose {
                segments: c.windows(2).map(|w| Segment::new(&w[0], &w[1])).collect(),
                camera: Camera::new(&c[0], width, height),
            }
        } else {
            CameraMotion::Full(c.clone())
        };
        let curve = if m.curve.len() >= 2 {
            (m.curve.clone(), super::warp::piecewise_linear_cdf(&m.curve))
        } else {
            (Vec::new(), Vec::new())
        };
        Shutter { frame_time: m.frame_time, curve, camera, width, height }
    }

    /// A sample's time in the shutter from its number `u`: uniform, or distributed as the
    /// shutter curve (how far open the shutter is over the interval).
    #[inline]
    pub fn time(&self, u: f32) -> f32 {
        if self.curve.0.is_empty() { u } else { super::warp::piecewise_linear(u, &self.curve.0, &self.curve.1) }
    }

    /// The camera ray through film position (fx, fy) at `time`: `cam` (the frame's camera)
    /// where the camera does not move.
    #[inline]
    pub fn ray(&self, cam: &Camera, fx: f32, fy: f32, u_lens: (f32, f32), time: f32) -> (Vec3, Vec3) {
        match &self.camera {
            CameraMotion::Still => cam.generate_ray(fx, fy, u_lens),
            CameraMotion::Pose { segments, camera } => {
                let (k, f) = Motion::segment(segments.len() + 1, time);
                camera.generate_ray_posed(&segments[k].pose(f), fx, fy, u_lens)
            }
            CameraMotion::Full(_) => self.camera(time).unwrap_or(*cam).generate_ray(fx, fy, u_lens),
        }
    }

    /// The camera at `time`, or `None` when the camera does not move.
    pub fn camera(&self, time: f32) -> Option<Camera> {
        match &self.camera {
            CameraMotion::Still => None,
            CameraMotion::Pose { segments, camera } => {
                let (k, f) = Motion::segment(segments.len() + 1, time);
                let p = segments[k].pose(f);
                Some(camera.with_pose(p))
            }
            CameraMotion::Full(cams) => {
                let (k, f) = Motion::segment(cams.len(), time);
                let (a, b) = (&cams[k], &cams[k + 1]);
                let lerp = |x: f32, y: f32| x + (y - x) * f;
                let (sa, qa, ta) = a.camera_to_world.to_scale_rotation_translation();
                let (sb, qb, tb) = b.camera_to_world.to_scale_rotation_translation();
                let m = glam::Mat4::from_scale_rotation_translation(sa.lerp(sb, f), qa.slerp(qb, f), ta.lerp(tb, f));
                let c = model::Camera {
                    camera_to_world: m,
                    vfov_deg: lerp(a.vfov_deg, b.vfov_deg),
                    aperture_radius: lerp(a.aperture_radius, b.aperture_radius),
                    focus_distance: lerp(a.focus_distance, b.focus_distance),
                    blades: a.blades,
                    blade_rotation_deg: lerp(a.blade_rotation_deg, b.blade_rotation_deg),
                    // The loaders keep an orthographic camera orthographic for the whole shot.
                    ortho_height: a.ortho_height.zip(b.ortho_height).map(|(x, y)| lerp(x, y)),
                    shift: a.shift,
                };
                Some(Camera::new(&c, self.width, self.height))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use glam::Quat;

    #[test]
    fn a_turning_camera_follows_the_arc() {
        // A camera turning 90 degrees about +y over the shutter in one segment: halfway, it
        // looks along the diagonal (slerp), not at the chord's midpoint direction scaled.
        let at = |deg: f32| {
            let m = glam::Mat4::from_rotation_translation(
                Quat::from_rotation_y(deg.to_radians()),
                Vec3::new(1.0, 2.0, 3.0),
            );
            model::Camera::pinhole(m, 40.0)
        };
        let motion = Motion {
            frame_time: 0.5,
            positions: Vec::new(),
            normals: Vec::new(),
            cameras: vec![at(0.0), at(90.0)],
            rigid: Vec::new(),
            curve: Vec::new(),
            lights: Vec::new(),
            placements: Vec::new(),
        };
        let s = Shutter::new(&motion, 32, 32);
        for (t, deg) in [(0.0f32, 0.0f32), (0.25, 22.5), (0.5, 45.0), (1.0, 90.0)] {
            let c = s.camera(t).expect("the camera moves");
            let want = Quat::from_rotation_y(deg.to_radians()) * -Vec3::Z;
            assert!((c.forward() - want).length() < 1e-5, "t {t}: {} vs {want}", c.forward());
            assert!((c.origin() - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-5);
        }
    }
}
