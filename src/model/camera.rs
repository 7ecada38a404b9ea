//! The camera at one instant: what the renderer is given for a frame (the animated rig that
//! produces it is `anim::CameraRig`).

use glam::Mat4;

/// A pinhole camera: camera-to-world transform (rigid; looks down local -Z, +Y up).
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    pub camera_to_world: Mat4,
    pub vfov_deg: f32,
}
