//! Cameras: film positions (and, for a thin lens, a point on the lens) to world rays, as a
//! closed enum.

use glam::{Mat4, Vec3};

use crate::model;

#[derive(Debug, Clone, Copy)]
pub enum Camera {
    Perspective(Perspective),
    /// Depth of field: a perspective camera whose rays leave a lens disk (or polygon) and
    /// meet at the plane in focus (pbrt's and Mitsuba's `thinlens`): the pinhole ray through
    /// the film point meets the focus plane (perpendicular to the view direction at
    /// `focus_distance`) at P; the ray goes from a uniform point on the aperture to P, with
    /// weight 1.
    ThinLens {
        base: Perspective,
        aperture_radius: f32,
        focus_distance: f32,
        blades: u32,
        blade_rotation: f32,
    },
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
        let base = Perspective::new(camera, width, height);
        if camera.aperture_radius > 0.0 {
            Camera::ThinLens {
                base,
                aperture_radius: camera.aperture_radius,
                focus_distance: camera.focus_distance,
                blades: camera.blades,
                blade_rotation: camera.blade_rotation_deg.to_radians(),
            }
        } else {
            Camera::Perspective(base)
        }
    }

    fn base(&self) -> &Perspective {
        match self {
            Camera::Perspective(c) | Camera::ThinLens { base: c, .. } => c,
        }
    }

    /// The centre of projection (of the lens).
    pub fn origin(&self) -> Vec3 {
        self.base().origin
    }

    /// The unit view direction (the camera's -Z).
    pub fn forward(&self) -> Vec3 {
        self.base().forward
    }

    /// Whether rays need a point on the lens (a 2D sample of their own).
    #[inline]
    pub fn has_lens(&self) -> bool {
        match self {
            Camera::Perspective(_) => false,
            Camera::ThinLens { .. } => true,
        }
    }

    /// The ray (origin, unit direction) through film position (fx, fy) in pixels, (0, 0) the
    /// top-left corner; `u_lens` places it on the lens (unused by a pinhole).
    #[inline]
    pub fn generate_ray(&self, fx: f32, fy: f32, u_lens: (f32, f32)) -> (Vec3, Vec3) {
        match self {
            Camera::Perspective(c) => (c.origin, c.direction(fx, fy)),
            Camera::ThinLens { base: c, aperture_radius, focus_distance, blades, blade_rotation } => {
                let d = c.direction(fx, fy);
                let focus = c.origin + d * (*focus_distance / d.dot(c.forward));
                let (lx, ly) = if *blades >= 3 {
                    super::warp::regular_polygon(u_lens, *blades, *blade_rotation)
                } else {
                    super::warp::concentric_disk(u_lens)
                };
                let o = c.origin + (c.right * lx + c.up * ly) * *aperture_radius;
                (o, (focus - o).normalize())
            }
        }
    }
}

impl Perspective {
    fn new(camera: &model::Camera, width: u32, height: u32) -> Perspective {
        let m: Mat4 = camera.camera_to_world;
        let tan_half = (camera.vfov_deg.to_radians() * 0.5).tan();
        let aspect = width as f32 / height as f32;
        Perspective {
            origin: m.transform_point3(Vec3::ZERO),
            right: m.transform_vector3(Vec3::X).normalize(),
            up: m.transform_vector3(Vec3::Y).normalize(),
            forward: m.transform_vector3(-Vec3::Z).normalize(),
            kx: 2.0 * tan_half * aspect / width as f32,
            ky: 2.0 * tan_half / height as f32,
            tan_half,
            aspect,
        }
    }

    /// The unit direction of the pinhole ray through film position (fx, fy).
    #[inline]
    fn direction(&self, fx: f32, fy: f32) -> Vec3 {
        let sx = fx * self.kx - self.tan_half * self.aspect;
        let sy = self.tan_half - fy * self.ky;
        (self.forward + sx * self.right + sy * self.up).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(aperture_radius: f32, blades: u32) -> Camera {
        let q = crate::anim::camera::look_at(
            glam::DVec3::new(0.0, 1.0, 5.0),
            glam::DVec3::new(0.0, 0.5, 0.0),
            glam::DVec3::Y,
        );
        let m = glam::DMat4::from_rotation_translation(q, glam::DVec3::new(0.0, 1.0, 5.0)).as_mat4();
        let c = model::Camera { aperture_radius, focus_distance: 4.0, blades, ..model::Camera::pinhole(m, 35.0) };
        Camera::new(&c, 64, 48)
    }

    #[test]
    fn thin_lens_rays_meet_on_the_plane_in_focus() {
        let pinhole = camera(0.0, 0);
        assert!(!pinhole.has_lens());
        for blades in [0u32, 6] {
            let lens = camera(0.3, blades);
            assert!(lens.has_lens());
            let Camera::ThinLens { base, .. } = lens else { panic!("a thin lens") };
            for (fx, fy) in [(0.5f32, 0.5f32), (31.2, 20.7), (63.9, 47.1)] {
                let (o0, d0) = pinhole.generate_ray(fx, fy, (0.5, 0.5));
                // Where the pinhole ray crosses the plane 4 units along the view direction.
                let target = o0 + d0 * (4.0 / d0.dot(base.forward));
                let mut spread = 0.0f32;
                for u in [(0.1f32, 0.9f32), (0.7, 0.2), (0.99, 0.5), (0.5, 0.5)] {
                    let (o, d) = lens.generate_ray(fx, fy, u);
                    assert!((d.length() - 1.0).abs() < 1e-5);
                    // The origin lies on the lens (within the aperture, in its plane).
                    let off = o - o0;
                    assert!(off.dot(base.forward).abs() < 1e-5 && off.length() <= 0.3 + 1e-5);
                    spread = spread.max(off.length());
                    let hit = o + d * ((target - o).dot(base.forward) / d.dot(base.forward));
                    assert!((hit - target).length() < 1e-4, "ray from {o} misses the focus point {target}: {hit}");
                }
                assert!(spread > 0.1, "the lens samples spread over the aperture");
            }
        }
    }
}
