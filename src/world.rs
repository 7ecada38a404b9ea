//! World geometry: the scene evaluated at one time and flattened into world-space triangles.
//!
//! This is the hand-off between the scene/animation stages and the renderer: plain
//! triangles with a material index, the camera and the materials of that moment, nothing
//! that refers back to the scene file.

use glam::{DMat4, Vec3};

use crate::anim::Pose;
use crate::scene::{Camera, Material, Scene};

#[derive(Debug, Clone, Copy)]
pub struct WorldTriangle {
    /// Vertices; the winding (v1 - v0) x (v2 - v0) is the front (emitting) side.
    pub p: [Vec3; 3],
    /// Per-vertex shading normals, oriented to the front side, if the mesh is smooth.
    pub n: Option<[Vec3; 3]>,
    /// Texture coordinates, for textured materials.
    pub uv: Option<[glam::Vec2; 3]>,
    pub material: u32,
}

/// Everything the renderer needs for one frame.
#[derive(Debug, Clone)]
pub struct World {
    pub triangles: Vec<WorldTriangle>,
    pub materials: Vec<Material>,
    pub camera: Camera,
    pub environment: Vec3,
    /// (unit direction towards the sun, irradiance).
    pub sun: Option<(Vec3, Vec3)>,
}

/// Time of a frame: frame / fps.
pub fn frame_time(scene: &Scene, frame: i64) -> f64 {
    frame as f64 / scene.output.fps
}

impl World {
    /// The vertices of every triangle, in order (what a BVH is built over).
    pub fn triangle_positions(&self) -> Vec<[Vec3; 3]> {
        self.triangles.iter().map(|t| t.p).collect()
    }

    /// The world at frame 0 (for static scenes, at every frame).
    pub fn from_scene(scene: &Scene) -> World {
        World::at_frame(scene, 0)
    }

    pub fn at_frame(scene: &Scene, frame: i64) -> World {
        World::from_pose(scene, &World::pose(scene, frame_time(scene, frame)))
    }

    /// The animation evaluated at time t, then the rig stage (IK) applied to it.
    pub fn pose(scene: &Scene, t: f64) -> Pose {
        let mut pose = scene.animation.evaluate(t);
        if !scene.ik.is_empty() {
            crate::rig::solve_ik(&scene.animation.nodes, &scene.ik, &mut pose);
        }
        pose
    }

    /// Flattens the scene in a pose. Degenerate (zero-area) triangles are dropped: they can
    /// be neither hit nor sampled.
    pub fn from_pose(scene: &Scene, pose: &Pose) -> World {
        let mut triangles = Vec::new();
        for obj in &scene.objects {
            let d = crate::rig::deform(obj, pose);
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
        World { triangles, materials, camera, environment: scene.environment, sun: scene.sun }
    }
}
