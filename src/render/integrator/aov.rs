//! The geometric AOVs: what the surface at a pixel's centre is. One ray through the centre
//! of the pixel (through the centre of the lens), not the mean over the pixel's samples, so
//! that depth, position, normal and IDs are exact values of one surface point (a mean of
//! depths or IDs across an edge is neither surface) — Blender's Z and index passes sample the
//! same way with a filter width of 0.

use glam::Vec3;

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
}

impl Renderer {
    /// The surface the ray through the centre of pixel (x, y) stops at (alpha coverage taken
    /// into account with the sampler's hash), if any.
    pub(crate) fn centre_hit(&self, cam: &Camera, x: u32, y: u32, sampler: &Sampler) -> Option<CentreHit> {
        let (o, d) = cam.generate_ray(x as f32 + 0.5, y as f32 + 0.5, (0.5, 0.5));
        let (hit, _) = self.trace(o, d, sampler)?;
        let tri = &self.world.triangles[hit.triangle as usize];
        let si = SurfaceInteraction::new(&self.world, &hit, d, self.normals[hit.triangle as usize]);
        let n = if si.ns.dot(d) > 0.0 { -si.ns } else { si.ns };
        Some(CentreHit {
            position: si.p,
            depth: (si.p - cam.origin()).dot(cam.forward()),
            normal: n,
            object: tri.object,
            material: tri.material,
        })
    }
}
