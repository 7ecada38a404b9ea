//! Pinhole camera: pixel coordinates to world rays.

use glam::{Mat4, Vec3};

use crate::scene::Camera;

#[derive(Debug, Clone, Copy)]
pub struct PinholeCamera {
    origin: Vec3,
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    tan_half: f32,
    aspect: f32,
    width: f32,
    height: f32,
}

impl PinholeCamera {
    pub fn new(camera: &Camera, width: u32, height: u32) -> Self {
        let m: Mat4 = camera.camera_to_world;
        PinholeCamera {
            origin: m.transform_point3(Vec3::ZERO),
            right: m.transform_vector3(Vec3::X).normalize(),
            up: m.transform_vector3(Vec3::Y).normalize(),
            forward: m.transform_vector3(-Vec3::Z).normalize(),
            tan_half: (camera.vfov_deg.to_radians() * 0.5).tan(),
            aspect: width as f32 / height as f32,
            width: width as f32,
            height: height as f32,
        }
    }

    /// The ray through film position (fx, fy) in pixels, (0, 0) the top-left corner.
    #[inline]
    pub fn ray(&self, fx: f32, fy: f32) -> (Vec3, Vec3) {
        let sx = (2.0 * fx / self.width - 1.0) * self.tan_half * self.aspect;
        let sy = (1.0 - 2.0 * fy / self.height) * self.tan_half;
        (self.origin, (self.forward + sx * self.right + sy * self.up).normalize())
    }
}
