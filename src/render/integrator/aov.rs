//! The geometric AOVs: what the surface at a pixel's centre is. One ray through the centre
//! of the pixel (through the centre of the lens), not the mean over the pixel's samples, so
//! that depth, position, normal and IDs are exact values of one surface point (a mean of
//! depths or IDs across an edge is neither surface) — Blender's Z and index passes sample the
//! same way with a filter width of 0.

use glam::Vec3;

use crate::eval::World;
use crate::eval::world::FLAT;

use super::super::Renderer;
use super::super::camera::Camera;
use super::super::interaction::SurfaceInteraction;
use super::super::sampler::Sampler;

/// The surface at a pixel centre.
#[derive(Debug, Clone, Copy)]
pub struct CentreHit {
    pub position: Vec3,
    /// Distance along the camera's view axis.
    pub depth: f32,
    /// World shading normal, turned to face the camera.
    pub normal: Vec3,
    pub object: u32,
    pub material: u32,
    /// Flow in pixels to the next and the previous frame (x right, y down), when asked for.
    pub motion: [f32; 4],
}

/// The vertex positions and the camera of the previous and the next frame, for the motion
/// AOV: a surface point's flow is where its barycentric point on the same triangle is then,
/// projected by the camera then, minus where it is now — exact for any motion, skinned or
/// rigid, not a difference of images.
#[derive(Debug, Clone)]
pub struct Flow {
    pub previous: Then,
    pub next: Then,
}

/// A neighbouring frame: its flattened vertices (indexed as `WorldTriangle::v`), its
/// instanced objects' matrices (indexed by object) and its camera.
#[derive(Debug, Clone)]
pub struct Then {
    pub positions: Vec<Vec3>,
    pub placements: Vec<glam::Mat4>,
    pub camera: Camera,
}

impl Flow {
    /// [forward x, forward y, backward x, backward y] of the point `p` (seen by `cam`) at
    /// barycentrics `w` of the triangle with vertices `v`; 0 where a frame's camera does not see
    /// the point (behind it).
    /// `instance` and `world` say where the vertices are (`FLAT`: the flattened ones).
    fn flow(&self, cam: &Camera, p: Vec3, world: &World, instance: u32, v: [u32; 3], w: [f32; 3]) -> [f32; 4] {
        let Some(now) = cam.project(p) else { return [0.0; 4] };
        let bary = |pos: &[Vec3]| w[0] * pos[v[0] as usize] + w[1] * pos[v[1] as usize] + w[2] * pos[v[2] as usize];
        let to = |then: &Then| {
            let q = if instance == FLAT {
                bary(&then.positions)
            } else {
                let pl = &world.instancing.placements[instance as usize];
                let proto = &world.instancing.prototypes[pl.prototype as usize];
                then.placements[pl.object as usize].transform_point3(bary(&proto.mesh.positions))
            };
            then.camera.project(q).map_or((0.0, 0.0), |(x, y)| (x - now.0, y - now.1))
        };
        let (f, b) = (to(&self.next), to(&self.previous));
        [f.0, f.1, b.0, b.1]
    }
}

impl Renderer {
    /// The surface the ray through the centre of pixel (x, y) stops at (alpha coverage taken
    /// into account with the sampler's hash), if any.
    /// The ray is at the frame's own time (`cam` is the camera then).
    pub(crate) fn centre_hit(&self, cam: &Camera, x: u32, y: u32, sampler: &Sampler) -> Option<CentreHit> {
        let time = self.frame_time();
        let (o, d) = cam.generate_ray(x as f32 + 0.5, y as f32 + 0.5, (0.5, 0.5));
        let (hit, _) = self.trace(o, d, &mut |salt| sampler.hash_1d(salt), time)?;
        let tri = self.world.triangle(hit.instance, hit.triangle, time);
        let si = SurfaceInteraction::new(&self.world, &self.normals, self.moving(), &hit, d, time);
        let n = if si.ns.dot(d) > 0.0 { -si.ns } else { si.ns };
        let motion = match &self.flow {
            None => [0.0; 4],
            Some(f) => {
                let w = [1.0 - hit.u - hit.v, hit.u, hit.v];
                f.flow(cam, si.p, &self.world, hit.instance, tri.v, w)
            }
        };
        Some(CentreHit {
            motion,
            position: si.p,
            depth: (si.p - cam.origin()).dot(cam.forward()),
            normal: n,
            object: tri.object,
            material: tri.material,
        })
    }
}
