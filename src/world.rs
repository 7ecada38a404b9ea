//! World geometry: the scene's objects flattened into world-space triangles for one frame.
//!
//! This is the hand-off between the scene/animation stages and the renderer: plain
//! triangles with a material index, nothing that refers back to the scene file.

use glam::{Mat3, Vec3};

use crate::scene::{Camera, Material, Scene};

#[derive(Debug, Clone, Copy)]
pub struct WorldTriangle {
    /// Vertices; the winding (v1 - v0) x (v2 - v0) is the front (emitting) side.
    pub p: [Vec3; 3],
    /// Per-vertex shading normals, oriented to the front side, if the mesh is smooth.
    pub n: Option<[Vec3; 3]>,
    pub material: u32,
}

/// Everything the renderer needs for one frame.
#[derive(Debug, Clone)]
pub struct World {
    pub triangles: Vec<WorldTriangle>,
    pub materials: Vec<Material>,
    pub camera: Camera,
    pub environment: Vec3,
}

impl World {
    /// Flattens a static scene. Degenerate (zero-area) triangles are dropped: they can be
    /// neither hit nor sampled.
    pub fn from_scene(scene: &Scene) -> World {
        let mut triangles = Vec::new();
        for obj in &scene.objects {
            let m = obj.object_to_world;
            let normal_matrix = Mat3::from_mat4(m).inverse().transpose();
            for &[a, b, c] in &obj.mesh.indices {
                let idx = if obj.flip_normals { [a, c, b] } else { [a, b, c] };
                let p = idx.map(|i| m.transform_point3(obj.mesh.positions[i as usize]));
                let ng = (p[1] - p[0]).cross(p[2] - p[0]);
                if ng.length_squared() <= 0.0 || !ng.is_finite() {
                    continue;
                }
                let n = obj.mesh.normals.as_ref().map(|ns| {
                    idx.map(|i| {
                        let n = (normal_matrix * ns[i as usize]).normalize_or_zero();
                        if n.dot(ng) < 0.0 { -n } else { n }
                    })
                });
                triangles.push(WorldTriangle { p, n, material: obj.material });
            }
        }
        World { triangles, materials: scene.materials.clone(), camera: scene.camera, environment: scene.environment }
    }
}
