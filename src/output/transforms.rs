//! Baked transforms for other tools: per frame, the camera and every node's world matrix.
//!
//! JSON layout: `{"fps": F, "frames": [{"frame": i, "time": t, "camera": {"position": [x,y,z],
//! "forward": [..], "up": [..], "vfov_deg": v}, "nodes": {"NAME": {"world": [16 numbers,
//! column-major]}}}]}`.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::scene::Scene;
use crate::world::frame_time;

#[derive(Serialize)]
pub struct CameraRecord {
    pub position: [f64; 3],
    pub forward: [f64; 3],
    pub up: [f64; 3],
    pub vfov_deg: f64,
}

#[derive(Serialize)]
pub struct NodeRecord {
    /// Column-major 4x4 (glTF's and glam's order).
    pub world: [f64; 16],
}

#[derive(Serialize)]
pub struct FrameRecord {
    pub frame: i64,
    pub time: f64,
    pub camera: CameraRecord,
    pub nodes: BTreeMap<String, NodeRecord>,
}

#[derive(Serialize)]
pub struct TransformsExport {
    pub fps: f64,
    pub frames: Vec<FrameRecord>,
}

/// Evaluates the animation at each frame (no rendering).
pub fn bake_transforms(scene: &Scene, frames: &[i64]) -> TransformsExport {
    let records = frames
        .iter()
        .map(|&f| {
            let t = frame_time(scene, f);
            let pose = crate::world::World::pose(scene, t);
            let c = pose.camera;
            let nodes = scene
                .animation
                .nodes
                .iter()
                .zip(&pose.node_world)
                .map(|(n, w)| (n.name.clone(), NodeRecord { world: w.to_cols_array() }))
                .collect();
            FrameRecord {
                frame: f,
                time: t,
                camera: CameraRecord {
                    position: c.position().to_array(),
                    forward: c.forward().to_array(),
                    up: c.up().to_array(),
                    vfov_deg: c.vfov_deg,
                },
                nodes,
            }
        })
        .collect();
    TransformsExport { fps: scene.output.fps, frames: records }
}
