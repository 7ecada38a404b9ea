//! Per-frame cameras for vision tools (`--export-cameras OUT.json`): intrinsics in pixels and
//! extrinsics in both conventions in use, with the conventions written into the file.
//!
//! Layout: `{"conventions": {...}, "width": W, "height": H, "frames": [{"frame", "time",
//! "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], "fx", "fy", "cx", "cy", "vfov_deg",
//! "world_to_camera_opencv": 4x4 row-major, "world_to_camera_opengl": 4x4 row-major,
//! "camera_to_world_opengl": 4x4 row-major, "aperture_radius", "focus_distance",
//! "projection": "perspective" | "orthographic", "ortho_height"}]}`. An orthographic camera's
//! K is affine: fx = fy = pixels per scene unit (height / ortho_height), and a camera-space
//! point (x, y, z) lands at u = cx + fx x, v = cy - fy y (OpenCV's pixel centres).

use glam::{DMat4, DVec4};
use serde::Serialize;

use crate::anim::CameraState;

#[derive(Serialize)]
pub struct CameraFrame {
    pub frame: i64,
    pub time: f64,
    #[serde(rename = "K")]
    pub k: [[f64; 3]; 3],
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub vfov_deg: f64,
    pub world_to_camera_opencv: [[f64; 4]; 4],
    pub world_to_camera_opengl: [[f64; 4]; 4],
    pub camera_to_world_opengl: [[f64; 4]; 4],
    pub aperture_radius: f64,
    pub focus_distance: f64,
    pub projection: &'static str,
    /// An orthographic camera's view height in scene units (null: perspective).
    pub ortho_height: Option<f64>,
}

#[derive(Serialize)]
pub struct CamerasExport {
    pub conventions: serde_json::Value,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    pub frames: Vec<CameraFrame>,
}

fn rows(m: DMat4) -> [[f64; 4]; 4] {
    let t = m.transpose();
    [t.x_axis.to_array(), t.y_axis.to_array(), t.z_axis.to_array(), t.w_axis.to_array()]
}

impl CameraFrame {
    /// The camera of one frame for a `width` x `height` film.
    pub fn new(frame: i64, time: f64, c: &CameraState, width: u32, height: u32) -> CameraFrame {
        let fy = match c.ortho_height {
            Some(h) => height as f64 / h,
            None => height as f64 / 2.0 / (c.vfov_deg.to_radians() / 2.0).tan(),
        };
        let fx = fy; // square pixels: the horizontal field follows from the aspect ratio
        // OpenCV: pixel (i, j)'s centre is at (i, j); bake's pixel i covers [i, i + 1). A lens
        // shift moves the view right and up by fractions of the larger side, so the
        // principal point moves left and down.
        let larger = width.max(height) as f64;
        let (cx, cy) =
            (width as f64 / 2.0 - 0.5 - c.shift[0] * larger, height as f64 / 2.0 - 0.5 + c.shift[1] * larger);
        let gl_to_world = c.camera_to_world;
        let world_to_gl = gl_to_world.inverse();
        // OpenCV's camera axes: x right, y down, z forward = OpenGL's with y and z negated.
        let flip = DMat4::from_cols(DVec4::X, -DVec4::Y, -DVec4::Z, DVec4::W);
        CameraFrame {
            frame,
            time,
            k: [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]],
            fx,
            fy,
            cx,
            cy,
            vfov_deg: c.vfov_deg,
            world_to_camera_opencv: rows(flip * world_to_gl),
            world_to_camera_opengl: rows(world_to_gl),
            camera_to_world_opengl: rows(gl_to_world),
            aperture_radius: c.aperture_radius,
            focus_distance: c.focus_distance,
            projection: if c.ortho_height.is_some() { "orthographic" } else { "perspective" },
            ortho_height: c.ortho_height,
        }
    }
}

/// What the file says about its own conventions.
pub fn conventions() -> serde_json::Value {
    serde_json::json!({
        "matrices": "4x4, row-major (m[row][column]), acting on column vectors [x, y, z, 1]",
        "world": "right-handed, +y up (the scene's)",
        "opengl_camera": "x right, y up, looking down -z (bake's, Blender's, glTF's)",
        "opencv_camera": "x right, y down, looking down +z",
        "K": "OpenCV intrinsics: [u, v, 1] ~ K [x, y, z] for a point in OpenCV camera space; pixel (i, j) has its centre at (i, j), (0, 0) the top-left pixel's centre",
        "pixels": "bake's film: pixel i covers [i, i + 1), so a film position s maps to u = s - 0.5",
        "depth_aov": "the Z layer equals the OpenCV camera-space z of the surface point",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k_and_the_opencv_extrinsics_project_a_point_to_its_pixel() {
        // Camera at (1, 2, 5) looking at the origin; a point straight ahead at depth 4 lands
        // on the principal point, one to the right on a larger u, one above on a smaller v.
        let q = crate::anim::camera::look_at(glam::DVec3::new(1.0, 2.0, 5.0), glam::DVec3::ZERO, glam::DVec3::Y);
        let c = CameraState {
            camera_to_world: DMat4::from_rotation_translation(q, glam::DVec3::new(1.0, 2.0, 5.0)),
            vfov_deg: 40.0,
            aperture_radius: 0.0,
            focus_distance: 1.0,
            blades: 0,
            blade_rotation_deg: 0.0,
            ortho_height: None,
            shift: [0.0, 0.0],
        };
        let cam = CameraFrame::new(0, 0.0, &c, 64, 48);
        let w2c = DMat4::from_cols_array_2d(&cam.world_to_camera_opencv).transpose();
        let project = |p: glam::DVec3| {
            let x = w2c.transform_point3(p);
            (cam.fx * x.x / x.z + cam.cx, cam.fy * x.y / x.z + cam.cy, x.z)
        };
        let ahead = c.position() + c.forward() * 4.0;
        let (u, v, z) = project(ahead);
        assert!((u - 31.5).abs() < 1e-9 && (v - 23.5).abs() < 1e-9 && (z - 4.0).abs() < 1e-9, "{u} {v} {z}");
        // The top edge of the field of view: v = -0.5, the top of the film.
        let up = c.up();
        let top = ahead + up * 4.0 * (20f64).to_radians().tan();
        let (_, v, _) = project(top);
        assert!((v + 0.5).abs() < 1e-9, "{v}");
        let right = c.forward().cross(up);
        let (u, _, _) = project(ahead + right);
        assert!(u > 31.5);
    }
}
