//! The `scene` stage: read a TOML scene file, validate it, import its meshes, and return
//! plain data ([`Scene`]) that later stages evaluate. Nothing here renders or animates.
//!
//! - `schema.rs`: the file format as serde structs (every key documented).
//! - `load.rs`: parse + validate with `file:line:column` errors, resolve paths.
//! - `obj.rs`: Wavefront OBJ import through tobj; `shapes.rs`: built-in shapes.
//! - `error.rs`: the located error type and key suggestions.

mod animation;
pub mod default_scene;
pub mod error;
pub mod gltf;
pub mod limits;
mod load;
pub mod obj;
mod rigging;
pub mod schema;
pub mod shapes;

use std::path::PathBuf;
use std::sync::Arc;

use glam::{Mat4, Vec3};

pub use error::SceneError;
pub use load::{load_scene, load_scene_str};
pub use schema::{ExrPrecision, ImageFormat, LightSampling, SamplerKind, ToneMap};

/// A validated scene, ready to be evaluated frame by frame.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene file this came from (for messages).
    pub source: PathBuf,
    pub output: OutputSettings,
    pub render: RenderSettings,
    pub materials: Vec<Material>,
    pub objects: Vec<Object>,
    /// Constant environment radiance.
    pub environment: Vec3,
    /// A directional light: (unit direction towards the sun, irradiance).
    pub sun: Option<(Vec3, Vec3)>,
    /// Post passes, in order.
    pub post: Vec<crate::post::pipeline::PostPass>,
    /// Nodes, camera rig and material tracks: everything evaluated per frame.
    pub animation: crate::anim::Animation,
    /// Repairs made while importing (e.g. renormalised skin weights), for the user to see.
    pub warnings: Vec<String>,
    /// IK chains, solved per frame after forward kinematics.
    pub ik: Vec<crate::rig::IkChain>,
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
}

#[derive(Debug, Clone)]
pub struct OutputSettings {
    /// Path pattern with the `{frame}` placeholder, already resolved against the scene folder.
    pub pattern: String,
    pub formats: Vec<ImageFormat>,
    pub width: u32,
    pub height: u32,
    /// Corner-list JSON pattern (resolved), if any.
    pub corners: Option<String>,
    /// Default frame list (from `output.frames`).
    pub frames: Vec<i64>,
    pub fps: f64,
    pub png_depth: u32,
    pub exr_precision: ExrPrecision,
}

#[derive(Debug, Clone)]
pub struct RenderSettings {
    pub spp: u32,
    /// Maximum path segments including the camera ray; `None` = unlimited.
    pub max_depth: Option<u32>,
    pub rr_depth: u32,
    pub seed: u64,
    pub tonemap: ToneMap,
    pub exposure: f32,
    pub light_sampling: LightSampling,
    pub sampler: SamplerKind,
}

/// A pinhole camera: camera-to-world transform (rigid; looks down local -Z, +Y up).
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    pub camera_to_world: Mat4,
    pub vfov_deg: f32,
}

#[derive(Debug, Clone)]
pub struct Material {
    pub name: String,
    pub albedo: Vec3,
    /// Emitted radiance on the front side (already multiplied by the strength).
    pub emission: Vec3,
    /// `emission` = `emission_color` × `emission_strength` (kept apart for animation).
    pub emission_color: Vec3,
    pub emission_strength: f32,
    /// Base colour texture (multiplies `albedo`), looked up with the mesh's UVs.
    pub texture: Option<Arc<Texture>>,
}

/// An RGB texture in linear values (sRGB-decoded on import), rows top to bottom, as glTF
/// addresses them (v = 0 is the top row).
#[derive(Debug, Clone)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec3>,
    pub wrap: [TextureWrap; 2],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextureWrap {
    Repeat,
    Mirror,
    Clamp,
}

/// Triangle mesh in its own object space.
#[derive(Debug, Clone, Default)]
pub struct TriMesh {
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (same length as `positions`), if the mesh has them.
    pub normals: Option<Vec<Vec3>>,
    pub indices: Vec<[u32; 3]>,
}

/// A mesh placed in the world with a material.
#[derive(Debug, Clone)]
pub struct Object {
    pub name: String,
    pub mesh: Arc<TriMesh>,
    pub material: u32,
    /// Node the object rides on; its world transform is applied after `object_to_world`.
    pub node: Option<usize>,
    pub object_to_world: Mat4,
    pub flip_normals: bool,
    /// Per-vertex texture coordinates (glTF TEXCOORD_0), for textured materials.
    pub uvs: Option<Arc<Vec<glam::Vec2>>>,
    /// Skin and blend shapes, if the mesh deforms.
    pub deform: Option<Arc<crate::rig::Deformer>>,
}
