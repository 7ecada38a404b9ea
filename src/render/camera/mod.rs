//! Cameras: film positions (and, for a thin lens, a point on the lens) to world rays, as a
//! closed enum: a pinhole, a thin lens, and an orthographic camera (parallel rays from the
//! film's own plane, as pbrt's `orthographic` and Blender's orthographic type).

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
    /// Parallel rays along the view direction, leaving the plane through the camera's
    /// position perpendicular to it: a film `height` scene units tall (its width from the
    /// aspect ratio) whatever the distance.
    Orthographic(Orthographic),
}

/// Where a camera is and which way it looks: origin and unit basis.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    pub origin: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    pub forward: Vec3,
}

/// A pinhole camera looking down its local -Z, +Y up.
#[derive(Debug, Clone, Copy)]
pub struct Perspective {
    pose: Pose,
    /// Film position to screen-plane offsets: sx = fx * kx - x0 and sy = y0 - fy * ky
    /// (multiplications, not a division per ray); x0 = tan(vfov / 2) * aspect and
    /// y0 = tan(vfov / 2) for a centred film, less and more the lens shift.
    kx: f32,
    ky: f32,
    x0: f32,
    y0: f32,
}

/// An orthographic camera: film position to an offset in its plane.
#[derive(Debug, Clone, Copy)]
pub struct Orthographic {
    pose: Pose,
    /// Film position to plane offsets: sx = fx * kx - x0 and sy = y0 - fy * ky; x0 and y0
    /// are half the view's width and height, less and more the lens shift.
    kx: f32,
    ky: f32,
    x0: f32,
    y0: f32,
}

impl Camera {
    /// The camera of a frame, for a film of `width` x `height` pixels. (The loaders give an
    /// orthographic camera no lens.)
    pub fn new(camera: &model::Camera, width: u32, height: u32) -> Camera {
        if let Some(h) = camera.ortho_height {
            let half_height = 0.5 * h;
            let half_width = half_height * width as f32 / height as f32;
            let (ox, oy) = shift(camera, half_width, half_height);
            return Camera::Orthographic(Orthographic {
                pose: Pose::of(&camera.camera_to_world),
                kx: 2.0 * half_width / width as f32,
                ky: 2.0 * half_height / height as f32,
                x0: half_width - ox,
                y0: half_height + oy,
            });
        }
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

    /// The same camera placed at `pose` (its intrinsics unchanged).
    pub fn with_pose(&self, pose: Pose) -> Camera {
        let mut c = *self;
        match &mut c {
            Camera::Perspective(b) | Camera::ThinLens { base: b, .. } => b.pose = pose,
            Camera::Orthographic(o) => o.pose = pose,
        }
        c
    }

    fn pose(&self) -> &Pose {
        match self {
            Camera::Perspective(c) | Camera::ThinLens { base: c, .. } => &c.pose,
            Camera::Orthographic(o) => &o.pose,
        }
    }

    /// The centre of projection (of the lens; of the film, for an orthographic camera).
    pub fn origin(&self) -> Vec3 {
        self.pose().origin
    }

    /// The unit view direction (the camera's -Z).
    pub fn forward(&self) -> Vec3 {
        self.pose().forward
    }

    /// Whether rays need a point on the lens (a 2D sample of their own).
    #[inline]
    pub fn has_lens(&self) -> bool {
        match self {
            Camera::Perspective(_) | Camera::Orthographic(_) => false,
            Camera::ThinLens { .. } => true,
        }
    }

    /// Whether every ray leaves one point (`origin`): what `pinhole_directions8` computes.
    #[inline]
    pub fn is_pinhole(&self) -> bool {
        match self {
            Camera::Perspective(_) => true,
            Camera::ThinLens { .. } | Camera::Orthographic(_) => false,
        }
    }

    /// The film position (pixels, (0, 0) the top-left corner) where the camera ray that
    /// reaches `p` starts (through the centre of projection; along the view direction for an
    /// orthographic camera); `None` for points not in front of the camera.
    #[inline]
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        let pose = self.pose();
        let d = p - pose.origin;
        let z = d.dot(pose.forward);
        if z <= 0.0 {
            return None;
        }
        match self {
            Camera::Perspective(c) | Camera::ThinLens { base: c, .. } => {
                let (sx, sy) = (d.dot(pose.right) / z, d.dot(pose.up) / z);
                Some(((sx + c.x0) / c.kx, (c.y0 - sy) / c.ky))
            }
            Camera::Orthographic(o) => {
                let (sx, sy) = (d.dot(pose.right), d.dot(pose.up));
                Some(((sx + o.x0) / o.kx, (o.y0 - sy) / o.ky))
            }
        }
    }

    /// The ray (origin, unit direction) through film position (fx, fy) in pixels, (0, 0) the
    /// top-left corner; `u_lens` places it on the lens (unused by a pinhole).
    #[inline]
    pub fn generate_ray(&self, fx: f32, fy: f32, u_lens: (f32, f32)) -> (Vec3, Vec3) {
        self.generate_ray_posed(self.pose(), fx, fy, u_lens)
    }

    /// The unit directions of the eight rays through film positions (fx[j], fy[j]) and the
    /// centre of projection (a pinhole's rays, a thin lens's central ones): for the pixel
    /// loop's batches of camera rays. Where the CPU has AVX2 the eight are computed in one
    /// register per component, each operation the one `generate_ray` does (no fused
    /// multiply-adds), so the bits are `generate_ray`'s (a test checks). An orthographic
    /// camera's rays share no centre: it takes `generate_ray` (`is_pinhole` says which).
    #[inline]
    pub fn pinhole_directions8(&self, fx: &[f32; 8], fy: &[f32; 8]) -> [Vec3; 8] {
        let c = match self {
            Camera::Perspective(c) | Camera::ThinLens { base: c, .. } => c,
            Camera::Orthographic(_) => return std::array::from_fn(|j| self.generate_ray(fx[j], fy[j], (0.5, 0.5)).1),
        };
        #[cfg(target_arch = "x86_64")]
        if crate::simd::level() >= crate::simd::Level::Avx2 {
            // SAFETY: the CPU has AVX2 (`simd::level()` checked it).
            return unsafe { c.directions8_avx2(fx, fy) };
        }
        std::array::from_fn(|j| c.direction(&c.pose, fx[j], fy[j]))
    }

    /// The same ray from the camera placed at `pose` instead of its own (a moving camera at
    /// a ray's time; the intrinsics stay).
    #[inline(always)]
    pub fn generate_ray_posed(&self, pose: &Pose, fx: f32, fy: f32, u_lens: (f32, f32)) -> (Vec3, Vec3) {
        match self {
            Camera::Perspective(c) => (pose.origin, c.direction(pose, fx, fy)),
            Camera::ThinLens { base: c, aperture_radius, focus_distance, blades, blade_rotation } => {
                let d = c.direction(pose, fx, fy);
                let focus = pose.origin + d * (*focus_distance / d.dot(pose.forward));
                let (lx, ly) = if *blades >= 3 {
                    super::warp::regular_polygon(u_lens, *blades, *blade_rotation)
                } else {
                    super::warp::concentric_disk(u_lens)
                };
                let o = pose.origin + (pose.right * lx + pose.up * ly) * *aperture_radius;
                (o, (focus - o).normalize())
            }
            Camera::Orthographic(c) => {
                let sx = fx * c.kx - c.x0;
                let sy = c.y0 - fy * c.ky;
                (pose.origin + sx * pose.right + sy * pose.up, pose.forward)
            }
        }
    }
}

/// The lens shift of `camera` on a screen `half_w` x `half_h` (either side of its centre):
/// Blender's units, fractions of the larger side, so (0.5, 0) moves the view right by half
/// the frame's width on a landscape frame.
fn shift(camera: &model::Camera, half_w: f32, half_h: f32) -> (f32, f32) {
    let larger = 2.0 * half_w.max(half_h);
    (camera.shift[0] * larger, camera.shift[1] * larger)
}

impl Pose {
    /// The pose of a rigid camera-to-world matrix (the camera looks down its local -Z).
    fn of(m: &Mat4) -> Pose {
        Pose {
            origin: m.transform_point3(Vec3::ZERO),
            right: m.transform_vector3(Vec3::X).normalize(),
            up: m.transform_vector3(Vec3::Y).normalize(),
            forward: m.transform_vector3(-Vec3::Z).normalize(),
        }
    }
}

impl Perspective {
    fn new(camera: &model::Camera, width: u32, height: u32) -> Perspective {
        let m: Mat4 = camera.camera_to_world;
        let tan_half = (camera.vfov_deg.to_radians() * 0.5).tan();
        let aspect = width as f32 / height as f32;
        let (ox, oy) = shift(camera, tan_half * aspect, tan_half);
        Perspective {
            pose: Pose::of(&m),
            kx: 2.0 * tan_half * aspect / width as f32,
            ky: 2.0 * tan_half / height as f32,
            x0: tan_half * aspect - ox,
            y0: tan_half + oy,
        }
    }

    /// The unit direction of the pinhole ray through film position (fx, fy) at `pose`.
    #[inline(always)]
    fn direction(&self, pose: &Pose, fx: f32, fy: f32) -> Vec3 {
        let sx = fx * self.kx - self.x0;
        let sy = self.y0 - fy * self.ky;
        (pose.forward + sx * pose.right + sy * pose.up).normalize()
    }

    /// `direction` at its own pose for eight film positions, in AVX2 lanes, operation for
    /// operation (glam's `normalize` is `v * (1.0 / sqrt(dot(v, v)))`, its dot
    /// `(x * x + y * y) + z * z`).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn directions8_avx2(&self, fx: &[f32; 8], fy: &[f32; 8]) -> [Vec3; 8] {
        use std::arch::x86_64::*;
        let s = _mm256_set1_ps;
        // SAFETY: `fx` and `fy` are 8 f32s each, the 32 bytes an unaligned load reads.
        let (fx, fy) = unsafe { (_mm256_loadu_ps(fx.as_ptr()), _mm256_loadu_ps(fy.as_ptr())) };
        let sx = _mm256_sub_ps(_mm256_mul_ps(fx, s(self.kx)), s(self.x0));
        let sy = _mm256_sub_ps(s(self.y0), _mm256_mul_ps(fy, s(self.ky)));
        let p = &self.pose;
        let axis = |f: f32, r: f32, u: f32| {
            _mm256_add_ps(_mm256_add_ps(s(f), _mm256_mul_ps(sx, s(r))), _mm256_mul_ps(sy, s(u)))
        };
        let (x, y, z) = (
            axis(p.forward.x, p.right.x, p.up.x),
            axis(p.forward.y, p.right.y, p.up.y),
            axis(p.forward.z, p.right.z, p.up.z),
        );
        let dot = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(x, x), _mm256_mul_ps(y, y)), _mm256_mul_ps(z, z));
        let recip = _mm256_div_ps(s(1.0), _mm256_sqrt_ps(dot));
        let (mut ox, mut oy, mut oz) = ([0f32; 8], [0f32; 8], [0f32; 8]);
        // SAFETY: each array is 8 f32s, the 32 bytes an unaligned store writes.
        unsafe {
            _mm256_storeu_ps(ox.as_mut_ptr(), _mm256_mul_ps(x, recip));
            _mm256_storeu_ps(oy.as_mut_ptr(), _mm256_mul_ps(y, recip));
            _mm256_storeu_ps(oz.as_mut_ptr(), _mm256_mul_ps(z, recip));
        }
        std::array::from_fn(|j| Vec3::new(ox[j], oy[j], oz[j]))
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
    fn eight_pinhole_directions_are_generate_rays_bits() {
        let pinhole = camera(0.0, 0);
        let mut state = 7u64;
        let mut next = || {
            state = crate::render::sampler::mix64(state);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        for _ in 0..200 {
            let fx: [f32; 8] = std::array::from_fn(|_| next() * 64.0);
            let fy: [f32; 8] = std::array::from_fn(|_| next() * 48.0);
            let d8 = pinhole.pinhole_directions8(&fx, &fy);
            for j in 0..8 {
                let (o, d) = pinhole.generate_ray(fx[j], fy[j], (0.5, 0.5));
                assert_eq!(o, pinhole.origin());
                assert_eq!(d.to_array().map(f32::to_bits), d8[j].to_array().map(f32::to_bits), "lane {j}");
            }
        }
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
                let target = o0 + d0 * (4.0 / d0.dot(base.pose.forward));
                let mut spread = 0.0f32;
                for u in [(0.1f32, 0.9f32), (0.7, 0.2), (0.99, 0.5), (0.5, 0.5)] {
                    let (o, d) = lens.generate_ray(fx, fy, u);
                    assert!((d.length() - 1.0).abs() < 1e-5);
                    // The origin lies on the lens (within the aperture, in its plane).
                    let off = o - o0;
                    assert!(off.dot(base.pose.forward).abs() < 1e-5 && off.length() <= 0.3 + 1e-5);
                    spread = spread.max(off.length());
                    let hit = o + d * ((target - o).dot(base.pose.forward) / d.dot(base.pose.forward));
                    assert!((hit - target).length() < 1e-4, "ray from {o} misses the focus point {target}: {hit}");
                }
                assert!(spread > 0.1, "the lens samples spread over the aperture");
            }
        }
    }

    #[test]
    fn orthographic_rays_are_parallel_from_the_film_plane_and_project_back() {
        let m = glam::Mat4::from_rotation_translation(
            crate::anim::camera::look_at(glam::DVec3::new(0.0, 1.0, 5.0), glam::DVec3::ZERO, glam::DVec3::Y).as_quat(),
            Vec3::new(0.0, 1.0, 5.0),
        );
        let c = Camera::new(&model::Camera { ortho_height: Some(3.0), ..model::Camera::pinhole(m, 35.0) }, 64, 48);
        assert!(!c.has_lens() && !c.is_pinhole());
        let fwd = c.forward();
        for (fx, fy) in [(0.0f32, 0.0f32), (31.2, 20.7), (64.0, 48.0)] {
            let (o, d) = c.generate_ray(fx, fy, (0.5, 0.5));
            assert_eq!(d, fwd);
            assert!((o - c.origin()).dot(fwd).abs() < 1e-6, "the origin lies in the film plane");
            let (x, y) = c.project(o + d * 2.5).expect("in front");
            assert!((x - fx).abs() < 1e-3 && (y - fy).abs() < 1e-3, "({fx}, {fy}) -> ({x}, {y})");
        }
        // The film is 3 units tall and 4 wide (64 x 48 pixels): its corners.
        let (a, _) = c.generate_ray(0.0, 0.0, (0.5, 0.5));
        let (b, _) = c.generate_ray(64.0, 48.0, (0.5, 0.5));
        let diag = b - a;
        assert!((diag.length() - 5.0).abs() < 1e-5, "{diag}");
        let d8 = c.pinhole_directions8(&[1.0; 8], &[2.0; 8]);
        assert!(d8.iter().all(|&d| d == fwd));
        assert!(c.project(c.origin() - fwd).is_none());
    }

    #[test]
    fn projection_inverts_the_pinhole_ray() {
        let c = camera(0.0, 0);
        for (fx, fy) in [(0.5f32, 0.5f32), (31.2, 20.7), (63.9, 47.1)] {
            let (o, d) = c.generate_ray(fx, fy, (0.5, 0.5));
            let (x, y) = c.project(o + d * 3.7).expect("in front");
            assert!((x - fx).abs() < 1e-3 && (y - fy).abs() < 1e-3, "({fx}, {fy}) -> ({x}, {y})");
        }
        assert!(c.project(c.origin() - c.forward()).is_none());
    }
}
