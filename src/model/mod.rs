//! The plain data every stage shares: a validated scene and its parts. The loader (`io`)
//! produces it; evaluation (`eval`), rigging (`rig`), rendering (`render`), post passes
//! (`post`) and output read it. Nothing here parses, renders or knows a file format: no
//! serde, clap or toml.
//!
//! - `settings.rs`: output and render settings and their enums;
//! - `object.rs`: meshes and the objects that place them;
//! - `material.rs`: materials and textures;
//! - `light.rs`: lights beyond emissive surfaces, and the environment;
//! - `camera.rs`: the camera at one instant (what the renderer is given);
//! - `rig.rs`: skins, blend shapes and IK chains (the data; `rig` has the algorithms);
//! - `post.rs`: post passes as described (the data; `post` runs them);
//! - `points.rs`: point sets for registration (`align`).

pub mod camera;
pub mod light;
pub mod material;
pub mod object;
pub mod points;
pub mod post;
pub mod rig;
pub mod settings;

use std::path::PathBuf;

pub use camera::Camera;
pub use light::{EnvMap, Environment, Light, LightKind};
pub use material::{
    Alpha, ColorSpace, Material, MaterialKind, NormalMap, Texels, Texture, TextureFilter, TextureRef, TextureWrap,
    UvTransform,
};
pub use object::{AlignRequest, Object, TriMesh};
pub use settings::{
    AdaptiveMetric, Aov, ExrPrecision, ImageFormat, InstanceMode, Lanes, LightSampling, LightStrategy, OutputSettings,
    RenderSettings, SamplerKind, ShutterPosition, SimdChoice, ToneMap,
};

/// A validated scene, ready to be evaluated frame by frame.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene file this came from (for messages).
    pub source: PathBuf,
    pub output: OutputSettings,
    pub render: RenderSettings,
    pub materials: Vec<Material>,
    pub objects: Vec<Object>,
    /// Light arriving from infinitely far away in every direction.
    pub environment: Environment,
    /// Lights other than emissive surfaces and the environment.
    pub lights: Vec<Light>,
    /// Post passes, in order.
    pub post: Vec<post::PostPass>,
    /// Nodes, camera rig and material tracks: everything evaluated per frame.
    pub animation: crate::anim::Animation,
    /// Repairs made while importing (e.g. renormalised skin weights), for the user to see.
    pub warnings: Vec<String>,
    /// IK chains, solved per frame after forward kinematics.
    pub ik: Vec<rig::IkChain>,
}

impl Scene {
    /// Switches the LINEAR rotation keys of imported clips (glTF) to `mode` (slerp / nlerp).
    pub fn set_imported_rotation_mode(&mut self, mode: crate::anim::RotationMode) {
        for n in &mut self.animation.nodes {
            if let (Some(_), Some(tr)) = (n.clock, n.rotation_track.as_mut()) {
                tr.mode = mode;
            }
        }
    }

    /// Time of a frame: frame / fps.
    pub fn frame_time(&self, frame: i64) -> f64 {
        frame as f64 / self.output.fps
    }

    /// Triangles over all objects.
    pub fn triangle_count(&self) -> usize {
        self.objects.iter().map(|o| o.mesh.indices.len()).sum()
    }

    /// Triangles with each mesh counted once, however many objects place it (what memory
    /// holds when the placements are instances).
    pub fn stored_triangle_count(&self) -> usize {
        let mut seen = std::collections::HashSet::new();
        self.objects.iter().filter(|o| seen.insert(std::sync::Arc::as_ptr(&o.mesh))).map(|o| o.mesh.indices.len()).sum()
    }
}
