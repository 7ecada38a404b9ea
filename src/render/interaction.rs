//! The surface interaction a ray hit makes: the point, its normals (geometric, front and on
//! the arrival side; shading), texture coordinates and material.

use glam::{Vec2, Vec3};

use super::accel::Hit;
use super::bsdf::Frame;
use crate::eval::World;

#[derive(Debug, Clone, Copy)]
pub struct SurfaceInteraction {
    /// The hit point, from the barycentrics (see `new`).
    pub p: Vec3,
    /// Cosine between the front normal and the direction back along the ray: > 0 when the
    /// ray arrives on the front side.
    pub cos_out: f32,
    /// Shading frame, on the side the ray arrives from (surfaces are two-sided).
    pub frame: Frame,
    pub uv: Option<Vec2>,
    pub material: u32,
    pub triangle: u32,
    /// Ray distance to the hit.
    pub t: f32,
}

impl SurfaceInteraction {
    /// The interaction of `hit` on a ray with direction `dir`.
    #[inline]
    pub fn new(world: &World, hit: &Hit, dir: Vec3) -> SurfaceInteraction {
        let tri = &world.triangles[hit.triangle as usize];
        // The hit point from the barycentrics, not origin + t dir: its error is then relative
        // to the vertices (a point on the plane y = 0 has y = 0 exactly), which is what the
        // origin offset assumes. o + t dir can land a few ULPs of |o| + t below the surface,
        // past the offset, and the next ray then hits the surface it leaves.
        let (w0, w1, w2) = (1.0 - hit.u - hit.v, hit.u, hit.v);
        let p = w0 * tri.p[0] + w1 * tri.p[1] + w2 * tri.p[2];
        let ng_front = (tri.p[1] - tri.p[0]).cross(tri.p[2] - tri.p[0]).normalize();
        let cos_out = -dir.dot(ng_front);
        let ng = if cos_out > 0.0 { ng_front } else { -ng_front };
        let ns = match tri.n {
            Some(n) => {
                let n = (w0 * n[0] + w1 * n[1] + w2 * n[2]).normalize_or_zero();
                let n = if n.dot(ng) < 0.0 { -n } else { n };
                if n == Vec3::ZERO { ng } else { n }
            }
            None => ng,
        };
        let uv = tri.uv.map(|uv| uv[0] * w0 + uv[1] * w1 + uv[2] * w2);
        SurfaceInteraction {
            p,
            cos_out,
            frame: Frame { ns, ng },
            uv,
            material: tri.material,
            triangle: hit.triangle,
            t: hit.t,
        }
    }

    /// The origin of a ray leaving the surface on the arrival side.
    #[inline]
    pub fn spawn_point(&self) -> Vec3 {
        super::accel::offset_ray_origin(self.p, self.frame.ng)
    }
}
