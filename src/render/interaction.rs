//! The surface interaction a ray hit makes: the point, its geometric and shading normals (on
//! the triangle's front side; the material turns them to the side light leaves from),
//! texture coordinates, tangent and material.

use glam::{Vec2, Vec3, Vec4};

use super::accel::Hit;
use crate::eval::world::Motion;
use crate::eval::{ATTR_NORMALS, ATTR_TANGENTS, ATTR_UV0, ATTR_UV1, World, WorldTriangle};

/// The unit geometric normal of a triangle's front side ((v1 − v0) × (v2 − v0)).
#[inline]
pub fn geometric_normal(tri: &WorldTriangle) -> Vec3 {
    (tri.p[1] - tri.p[0]).cross(tri.p[2] - tri.p[0]).normalize()
}

#[derive(Debug, Clone, Copy)]
pub struct SurfaceInteraction {
    /// The hit point, from the barycentrics (see `new`).
    pub p: Vec3,
    /// Unit geometric normal of the front side (the winding's, (v1 − v0) × (v2 − v0)).
    pub ng: Vec3,
    /// Unit shading normal (interpolated vertex normals, or `ng`), turned to the front side.
    pub ns: Vec3,
    /// Cosine between `ng` and the direction back along the ray: > 0 when the ray arrives on
    /// the front side.
    pub cos_out: f32,
    pub uv0: Vec2,
    pub uv1: Vec2,
    /// The object has texture coordinates.
    pub has_uv: bool,
    /// Interpolated tangent (xyz) and bitangent sign (w), if the object has tangents.
    pub tangent: Option<Vec4>,
    pub material: u32,
    pub triangle: u32,
}

/// Interpolates a per-vertex attribute with barycentrics (w0, w1, w2).
#[inline]
fn lerp3<T>(a: &[T], v: [u32; 3], w: [f32; 3]) -> T
where
    T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
{
    a[v[0] as usize] * w[0] + a[v[1] as usize] * w[1] + a[v[2] as usize] * w[2]
}

/// The texture coordinates (sets 0 and 1) at barycentrics `w` of a triangle (zero where the
/// object has none).
#[inline]
pub fn interpolate_uvs(world: &World, tri: &WorldTriangle, w: [f32; 3]) -> (Vec2, Vec2) {
    let uv0 = if tri.attrs & ATTR_UV0 != 0 { lerp3(&world.uv0, tri.v, w) } else { Vec2::ZERO };
    let uv1 = if tri.attrs & ATTR_UV1 != 0 { lerp3(&world.uv1, tri.v, w) } else { Vec2::ZERO };
    (uv0, uv1)
}

impl SurfaceInteraction {
    /// The interaction of `hit` on a ray with direction `dir`; `ng` is the triangle's unit
    /// geometric normal (the renderer keeps them per triangle: a normalisation per hit, its
    /// square root and division, was the costliest line of a Cornell-box vertex).
    // Inlined into the path loop: called, it returned its result through the stack, and the
    // caller's wide load of it stalled on the callee's narrow stores (store forwarding).
    #[inline(always)]
    pub fn new(world: &World, hit: &Hit, dir: Vec3, ng: Vec3) -> SurfaceInteraction {
        let tri = &world.triangles[hit.triangle as usize];
        let vn = (tri.attrs & ATTR_NORMALS != 0).then(|| tri.v.map(|i| world.normals[i as usize]));
        Self::on(world, tri, hit, dir, &tri.p, ng, vn)
    }

    /// The interaction of `hit` on a ray at `time` when the geometry moves: the triangle and
    /// its vertex normals as they are at that time.
    #[inline]
    pub fn moving(world: &World, motion: &Motion, hit: &Hit, dir: Vec3, time: f32) -> SurfaceInteraction {
        let tri = &world.triangles[hit.triangle as usize];
        let p = motion.triangle(tri, time);
        let ng = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
        let vn = (tri.attrs & ATTR_NORMALS != 0).then(|| {
            if motion.normals.is_empty() {
                tri.v.map(|i| world.normals[i as usize])
            } else {
                motion.vertex_normals(tri.object, tri.v, time)
            }
        });
        Self::on(world, tri, hit, dir, &p, ng, vn)
    }

    /// On triangle `tri` with vertices `p3`, unit normal `ng` and vertex normals `vn`.
    #[inline(always)]
    fn on(
        world: &World,
        tri: &WorldTriangle,
        hit: &Hit,
        dir: Vec3,
        p3: &[Vec3; 3],
        ng: Vec3,
        vn: Option<[Vec3; 3]>,
    ) -> SurfaceInteraction {
        // The hit point from the barycentrics, not origin + t dir: its error is then relative
        // to the vertices (a point on the plane y = 0 has y = 0 exactly), which is what the
        // origin offset assumes. o + t dir can land a few ULPs of |o| + t below the surface,
        // past the offset, and the next ray then hits the surface it leaves.
        let w = [1.0 - hit.u - hit.v, hit.u, hit.v];
        let p = w[0] * p3[0] + w[1] * p3[1] + w[2] * p3[2];
        let cos_out = -dir.dot(ng);
        let ns = match vn {
            // Vertex normals as the file gives them (outwards on closed meshes), not turned
            // towards the ray: a material decides the side from them, as Mitsuba does.
            Some(n) => {
                let n = (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]).normalize_or_zero();
                if n == Vec3::ZERO { ng } else { n }
            }
            None => ng,
        };
        let (uv0, uv1) = interpolate_uvs(world, tri, w);
        let tangent = (tri.attrs & ATTR_TANGENTS != 0).then(|| lerp3(&world.tangents, tri.v, w));
        SurfaceInteraction {
            p,
            ng,
            ns,
            cos_out,
            uv0,
            uv1,
            has_uv: tri.attrs & ATTR_UV0 != 0,
            tangent,
            material: tri.material,
            triangle: hit.triangle,
        }
    }
}
