//! The `anim` stage: animation data (keyframe tracks, node hierarchy, camera rig) and its
//! evaluation at a time t into a [`Pose`]: every node's world transform, the camera, and
//! animated material values. Evaluation depends only on t, so any frame can be baked alone.
//!
//! - `track.rs`: keyframe tracks (step, linear, bezier easing, cubic Hermite) and rotation
//!   tracks (slerp, nlerp, squad), with hold / loop / ping-pong outside the keys.
//! - `graph.rs`: named nodes with parents; world = parent world × local (forward kinematics).
//! - `xform.rs`: operation stacks (USD `xformOpOrder`), each operation keyed on its own.
//! - `camera.rs`: the camera rig: static, keyed, or along a Bézier path at constant speed
//!   or an eased speed profile, looking at a target or following keyed orientations.

pub mod camera;
pub(crate) mod graph;
pub(crate) mod track;
pub mod xform;

use glam::{DMat4, DVec3};

pub use camera::{CameraRig, CameraState};
pub use graph::{Clock, MorphWeights, Node, evaluate_nodes, world_from_local};
pub use track::{Extrapolation, Interp, Key, RotationMode, RotationTrack, Track};

/// Animated values of one material.
#[derive(Debug, Clone, Default)]
pub struct MaterialTracks {
    pub albedo: Option<Track<DVec3>>,
    pub emission: Option<Track<DVec3>>,
    pub emission_strength: Option<Track<f64>>,
}

impl MaterialTracks {
    pub fn is_empty(&self) -> bool {
        self.albedo.is_none() && self.emission.is_none() && self.emission_strength.is_none()
    }
}

/// Everything that moves, as validated by the scene loader.
#[derive(Debug, Clone, Default)]
pub struct Animation {
    /// In topological order: a node's parent comes before it.
    pub nodes: Vec<Node>,
    pub camera: CameraRig,
    /// Parallel to the scene's materials.
    pub materials: Vec<MaterialTracks>,
    /// Parallel to the scene's lights (shorter: the rest do not animate): a track of a point
    /// or spot light's intensity, or a distant light's irradiance, replacing the light's own.
    pub lights: Vec<Option<Track<DVec3>>>,
}

/// Animated material values at one time: (albedo, emission colour, emission strength).
pub type MaterialPose = (Option<DVec3>, Option<DVec3>, Option<f64>);

/// The animation evaluated at one time.
#[derive(Debug, Clone)]
pub struct Pose {
    pub time: f64,
    /// Local transforms (parent-relative); the rig stage edits these for IK.
    pub node_local: Vec<DMat4>,
    pub node_world: Vec<DMat4>,
    /// Per node, its morph-target weights (empty for nodes without blend shapes).
    pub weights: Vec<Vec<f64>>,
    pub camera: CameraState,
    /// Per material: (albedo, emission radiance after strength) where animated.
    pub materials: Vec<Option<MaterialPose>>,
    /// Per light (shorter: the rest hold their own): the intensity or irradiance where animated.
    pub lights: Vec<Option<DVec3>>,
}

impl Animation {
    /// Whether nothing depends on time (the world can be built once for all frames).
    pub fn is_static(&self) -> bool {
        self.nodes.iter().all(|n| n.is_static())
            && self.camera.is_static()
            && self.materials.iter().all(|m| m.is_empty())
            && self.lights.iter().all(Option::is_none)
    }

    /// Whether geometry (node transforms) depends on time; the BVH must then be rebuilt per frame.
    pub fn geometry_is_static(&self) -> bool {
        self.nodes.iter().all(|n| n.is_static())
    }

    pub fn evaluate(&self, t: f64) -> Pose {
        let node_local: Vec<DMat4> = self.nodes.iter().map(|n| n.local(t)).collect();
        let node_world = world_from_local(&self.nodes, &node_local);
        let weights = self.nodes.iter().map(|n| n.weights(t)).collect();
        let camera = self.camera.evaluate(t, &node_world);
        let materials = self
            .materials
            .iter()
            .map(|m| {
                if m.is_empty() {
                    None
                } else {
                    Some((
                        m.albedo.as_ref().map(|tr| tr.sample(t)),
                        m.emission.as_ref().map(|tr| tr.sample(t)),
                        m.emission_strength.as_ref().map(|tr| tr.sample(t)),
                    ))
                }
            })
            .collect();
        let lights = self.lights.iter().map(|l| l.as_ref().map(|tr| tr.sample(t))).collect();
        Pose { time: t, node_local, node_world, weights, camera, materials, lights }
    }
}
