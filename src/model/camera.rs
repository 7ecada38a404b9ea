//! The camera at one instant: what the renderer is given for a frame (the animated rig that
//! produces it is `anim::CameraRig`).

use glam::Mat4;

/// A perspective camera: camera-to-world transform (rigid; looks down local -Z, +Y up), and
/// a thin lens when `aperture_radius` > 0; or an orthographic one (`ortho_height`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub camera_to_world: Mat4,
    pub vfov_deg: f32,
    /// Radius of the lens disk (0: a pinhole, everything sharp).
    pub aperture_radius: f32,
    /// Distance of the plane in focus, along the view direction.
    pub focus_distance: f32,
    /// 0: a round aperture; n >= 3: a regular n-gon inscribed in the aperture circle.
    pub blades: u32,
    pub blade_rotation_deg: f32,
    /// An orthographic camera's film height in scene units (its width follows the aspect
    /// ratio); `None`: a perspective camera of `vfov_deg`.
    pub ortho_height: Option<f32>,
    /// Lens shift (Blender's Shift X / Y): the view moves right and up by these fractions of
    /// the frame's larger side, the camera staying where it is (no perspective change).
    pub shift: [f32; 2],
}

impl Camera {
    /// A pinhole camera.
    pub fn pinhole(camera_to_world: Mat4, vfov_deg: f32) -> Camera {
        Camera {
            camera_to_world,
            vfov_deg,
            aperture_radius: 0.0,
            focus_distance: 1.0,
            blades: 0,
            blade_rotation_deg: 0.0,
            ortho_height: None,
            shift: [0.0, 0.0],
        }
    }
}
