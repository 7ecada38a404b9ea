//! Cameras: film positions to world rays, as a closed enum (one variant so far).

use glam::{Mat4, Vec3};

use crate::model;

#[derive(Debug, Clone, Copy)]
pub enum Camera {
    Perspective(Perspective),
}

/// A pinhole camera looking down its local -Z, +Y up.
#[derive(Debug, Clone, Copy)]
pub struct Perspective {
    origin: Vec3,
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    /// Film position to screen-plane offsets: sx = fx * kx - tan_half * aspect and
    /// sy = tan_half - fy * ky (multiplications, not a division per ray).
    kx: f32,
    ky: f32,
    tan_half: f32,
    aspect: f32,
}

impl Camera {
    /// The camera of a frame, for a film of `width` x `height` pixels.
    pub fn new(camera: &model::Camera, width: u32, height: u32) -> Camera {
        let m: Mat4 = camera.camera_to_world;
        let tan_half = (camera.vfov_deg.to_radians() * 0.5).tan();
        let aspect = width as f32 / height as f32;
        Camera::Perspective(Perspective {
            origin: m.transform_point3(Vec3::ZERO),
            right: m.transform_vector3(Vec3::X).normalize(),
            up: m.transform_vector3(Vec3::Y).normalize(),
            forward: m.transform_vector3(-Vec3::Z).normalize(),
            kx: 2.0 * tan_half * aspect / width as f32,
            ky: 2.0 * tan_half / height as f32,
            tan_half,
            aspect,
        })
    }

    /// The ray (origin, unit direction) through film position (fx, fy) in pixels, (0, 0) the
    /// top-left corner.
    #[inline]
    pub fn generate_ray(&self, fx: f32, fy: f32) -> (Vec3, Vec3) {
        match self {
            Camera::Perspective(c) => {
                let sx = fx * c.kx - c.tan_half * c.aspect;
                let sy = c.tan_half - fy * c.ky;
                (c.origin, (c.forward + sx * c.right + sy * c.up).normalize())
            }
        }
    }
}
