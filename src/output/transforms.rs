//! Baked transforms for other tools: per frame, the camera and every node's world matrix.
//!
//! JSON layout: `{"fps": F, "frames": [{"frame": i, "time": t, "camera": {"position": [x,y,z],
//! "forward": [..], "up": [..], "vfov_deg": v, "ortho_height": h or null (an orthographic
//! camera's view height; vfov_deg then means nothing)}, "nodes": {"NAME": {"world": [16
//! numbers, column-major]}}}]}`.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::anim::{Node, Pose};

#[derive(Serialize)]
pub struct CameraRecord {
    pub position: [f64; 3],
    pub forward: [f64; 3],
    pub up: [f64; 3],
    pub vfov_deg: f64,
    pub ortho_height: Option<f64>,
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

impl FrameRecord {
    /// The record of one frame from its pose; `nodes` are the animation's nodes (for names).
    pub fn new(frame: i64, pose: &Pose, nodes: &[Node]) -> FrameRecord {
        let c = pose.camera;
        FrameRecord {
            frame,
            time: pose.time,
            camera: CameraRecord {
                position: c.position().to_array(),
                forward: c.forward().to_array(),
                up: c.up().to_array(),
                vfov_deg: c.vfov_deg,
                ortho_height: c.ortho_height,
            },
            nodes: nodes
                .iter()
                .zip(&pose.node_world)
                .map(|(n, w)| (n.name.clone(), NodeRecord { world: w.to_cols_array() }))
                .collect(),
        }
    }
}
