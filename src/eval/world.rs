//! World geometry: the scene in one pose, flattened into world-space triangles.
//!
//! This is the hand-off between evaluation and the renderer: plain triangles with a material
//! index, the camera, materials and lights of that moment, nothing that refers back to the
//! scene file.

use glam::{DMat4, Vec2, Vec3};

use crate::anim::Pose;
use crate::model::{Camera, Environment, Light, Material, Scene};
use crate::rig::Deformed;

#[derive(Debug, Clone, Copy)]
pub struct WorldTriangle {
    /// Vertices; the winding (v1 - v0) x (v2 - v0) is the front (emitting) side.
    pub p: [Vec3; 3],
    /// Per-vertex shading normals, oriented to the front side, if the mesh is smooth.
    pub n: Option<[Vec3; 3]>,
    /// Texture coordinates, for textured materials.
    pub uv: Option<[Vec2; 3]>,
    pub material: u32,
}

/// Everything the renderer needs for one frame.
#[derive(Debug, Clone)]
pub struct World {
    pub triangles: Vec<WorldTriangle>,
    pub materials: Vec<Material>,
    pub camera: Camera,
    pub environment: Environment,
    pub lights: Vec<Light>,
}

impl World {
    /// The vertices of every triangle, in order (what a BVH is built over).
    pub fn triangle_positions(&self) -> Vec<[Vec3; 3]> {
        self.triangles.iter().map(|t| t.p).collect()
    }

    /// The world at a frame.
    pub fn at_frame(scene: &Scene, frame: i64) -> World {
        let pose = super::pose(scene, scene.frame_time(frame));
        World::from_pose(scene, &pose, &deform_all(scene, &pose))
    }

    /// Flattens the scene's objects, deformed for `pose` (`deformed[i]` is object i, as
    /// [`deform_all`] gives). Degenerate (zero-area) triangles are dropped: they can be
    /// neither hit nor sampled.
    pub fn from_pose(scene: &Scene, pose: &Pose, deformed: &[Deformed]) -> World {
        let mut triangles = Vec::new();
        for (obj, d) in scene.objects.iter().zip(deformed) {
            for &[a, b, c] in &obj.mesh.indices {
                let idx = if obj.flip_normals { [a, c, b] } else { [a, b, c] };
                let p = idx.map(|i| d.positions[i as usize]);
                let ng = (p[1] - p[0]).cross(p[2] - p[0]);
                if ng.length_squared() <= 0.0 || !ng.is_finite() {
                    continue;
                }
                let n = d.normals.as_ref().map(|ns| {
                    idx.map(|i| {
                        let n = ns[i as usize];
                        if n.dot(ng) < 0.0 { -n } else { n }
                    })
                });
                let uv = obj.uvs.as_ref().map(|uv| idx.map(|i| uv[i as usize]));
                triangles.push(WorldTriangle { p, n, uv, material: obj.material });
            }
        }
        let mut materials = scene.materials.clone();
        for (mat, anim) in materials.iter_mut().zip(&pose.materials) {
            if let Some((albedo, emission, strength)) = anim {
                if let Some(a) = albedo {
                    mat.albedo = a.as_vec3();
                }
                let color = emission.map(|e| e.as_vec3()).unwrap_or(mat.emission_color);
                let strength = strength.map(|s| s as f32).unwrap_or(mat.emission_strength);
                mat.emission = color * strength;
            }
        }
        let c = pose.camera;
        let camera = Camera { camera_to_world: DMat4::as_mat4(&c.camera_to_world), vfov_deg: c.vfov_deg as f32 };
        World { triangles, materials, camera, environment: scene.environment, lights: scene.lights.clone() }
    }
}

/// Every object's world-space vertices in `pose`, in the scene's object order.
pub fn deform_all(scene: &Scene, pose: &Pose) -> Vec<Deformed> {
    scene.objects.iter().map(|o| crate::rig::deform(o, pose)).collect()
}
