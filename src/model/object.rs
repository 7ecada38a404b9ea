//! Meshes and the objects that place them in the scene.

use std::sync::Arc;

use glam::{Mat4, Vec2, Vec3, Vec4};

use super::points::{IcpSettings, PointSet};
use super::rig::Deformer;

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
    /// Per-vertex texture coordinates (glTF TEXCOORD_0, OBJ vt with v flipped so 0 is the
    /// top row), for textured materials.
    pub uvs: Option<Arc<Vec<Vec2>>>,
    /// A second set (glTF TEXCOORD_1).
    pub uvs1: Option<Arc<Vec<Vec2>>>,
    /// Per-vertex tangents in object space, w = ±1 the handedness of the bitangent
    /// (glTF TANGENT, or MikkTSpace's), for normal maps.
    pub tangents: Option<Arc<Vec<Vec4>>>,
    /// Skin and blend shapes, if the mesh deforms.
    pub deform: Option<Arc<Deformer>>,
    /// Register onto a scan before baking (`align_to`): `object_to_world` is the initial
    /// guess and is replaced by the registered transform.
    pub align: Option<AlignRequest>,
    /// Vertices past the source's own (USD points a face-varying normal or texture
    /// coordinate split): vertex `n + k` copies source vertex `split_from[k]`, with `n` =
    /// vertices − `split_from.len()`. Exported geometry writes the first `n` only.
    pub split_from: Option<Arc<Vec<u32>>>,
}

/// A registration of an object onto a scan, to run before the first frame.
#[derive(Debug, Clone)]
pub struct AlignRequest {
    /// The scan's points, already read.
    pub target: Arc<PointSet>,
    pub settings: IcpSettings,
    /// The initial guess: the object's transform as the scene gives it (in f64).
    pub init: glam::DMat4,
    /// Where the request came from, for messages (`scene.toml:12:12: mesh[0].align_to`).
    pub origin: String,
    /// The scan's file name as the scene wrote it.
    pub scan: String,
}
