//! The surface interaction a ray hit makes: the point, its geometric and shading normals (on
//! the triangle's front side; the material turns them to the side light leaves from),
//! texture coordinates, tangent and material. `Interactions` makes those of a set of lanes'
//! hits: the triangles' vertices and normals gathered a lane at a time, the point and the
//! normals interpolated in lanes (what every BSDF needs), texture coordinates and tangents a
//! lane at a time (what textured materials read, a lane at a time).

use glam::{Vec2, Vec3, Vec4};

use super::accel::Hit;
use crate::eval::world::FLAT;
use crate::eval::world::Motion;
use crate::eval::{ATTR_NORMALS, ATTR_TANGENTS, ATTR_UV0, World, WorldTriangle};
use crate::simd::lanes::{MAX, Mask, Real, Soa3, V3, lanes_of};

/// The unit geometric normal of a triangle's front side ((v1 − v0) × (v2 − v0)).
#[inline]
pub fn geometric_normal(tri: &WorldTriangle) -> Vec3 {
    (tri.p[1] - tri.p[0]).cross(tri.p[2] - tri.p[0]).normalize()
}

#[derive(Debug, Clone, Copy)]
pub struct SurfaceInteraction {
    /// The hit point, from the barycentrics (see `new`).
    pub p: Vec3,
    /// Unit shading normal (interpolated vertex normals, or the geometric normal).
    pub ns: Vec3,
    pub uv0: Vec2,
    pub uv1: Vec2,
    /// The object has texture coordinates.
    pub has_uv: bool,
    /// Interpolated tangent (xyz) and bitangent sign (w), if the object has tangents.
    pub tangent: Option<Vec4>,
}

impl SurfaceInteraction {
    /// The interaction of `hit` on a ray with direction `dir` at `time` (`motion`: the
    /// geometry moves); `normals` are the triangles' unit geometric normals (kept per
    /// triangle: a normalisation per hit, its square root and division, was the costliest
    /// line of a Cornell-box vertex).
    pub fn new(world: &World, normals: &[Vec3], motion: Option<&Motion>, hit: &Hit, dir: Vec3, time: f32) -> Self {
        let mut hits = Hits::default();
        hits.set(0, hit);
        let mut times = [0.0; MAX];
        times[0] = time;
        Interactions::<f32>::new(world, normals, motion, &hits, dir.into(), 1, &times, None).lane(0)
    }
}

/// The hits of a set of lanes, a field per array (copied a field at a time from a
/// traversal's result: a wide copy of a `Hit` the traversal just wrote stalls on its narrow
/// stores).
#[derive(Debug, Clone, Copy, Default)]
pub struct Hits {
    pub t: [f32; MAX],
    pub triangle: [u32; MAX],
    pub u: [f32; MAX],
    pub v: [f32; MAX],
    /// `Hit::instance`.
    pub instance: [u32; MAX],
}

impl Hits {
    #[inline(always)]
    pub fn set(&mut self, j: usize, h: &Hit) {
        (self.t[j], self.triangle[j], self.u[j], self.v[j], self.instance[j]) = (h.t, h.triangle, h.u, h.v, h.instance);
    }
}

/// The interactions of a set of lanes' hits (see the module's note).
#[derive(Debug, Clone, Copy)]
pub struct Interactions<F: Real> {
    /// The hit points, from the barycentrics (see `new`).
    pub p: V3<F>,
    /// Unit geometric normals of the front sides.
    pub ng: V3<F>,
    /// Unit shading normals (interpolated vertex normals, or `ng`).
    pub ns: V3<F>,
    /// Cosines between `ng` and the directions back along the rays.
    pub cos_out: F,
    pub uv0: [Vec2; MAX],
    pub uv1: [Vec2; MAX],
    pub has_uv: [bool; MAX],
    pub tangent: [Option<Vec4>; MAX],
    pub material: [u32; MAX],
    pub triangle: [u32; MAX],
    /// `Hit::instance`.
    pub instance: [u32; MAX],
    /// The lanes whose material emits, has a normal map, reads textures at this hit.
    pub emits: u32,
    pub mapped: u32,
    pub textured: u32,
}

/// Per material, what the lanes need to know of it at a hit (`Interactions::new`'s flags).
pub const READS_UVS: u8 = 1;
pub const EMITS: u8 = 2;
pub const NORMAL_MAP: u8 = 4;

impl<F: Real> Interactions<F> {
    /// The interactions of the hits of the lanes `live` (the others' values are filler) on
    /// rays with directions `dir` at times `time`; texture coordinates and tangents only
    /// where the hit's material's `flags` say it reads them (`None`: everywhere).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn new(
        world: &World,
        normals: &[Vec3],
        motion: Option<&Motion>,
        hits: &Hits,
        dir: V3<F>,
        live: u32,
        time: &[f32; MAX],
        flags: Option<&[u8]>,
    ) -> Self {
        let mut p3 = [Soa3::ZERO; 3];
        let mut n3 = [Soa3::ZERO; 3];
        let (mut ng, mut has_vn) = (Soa3::ZERO, 0u32);
        let mut si = Interactions {
            p: V3::zero(),
            ng: V3::zero(),
            ns: V3::zero(),
            cos_out: F::zero(),
            uv0: [Vec2::ZERO; MAX],
            uv1: [Vec2::ZERO; MAX],
            has_uv: [false; MAX],
            tangent: [None; MAX],
            material: [0; MAX],
            triangle: [0; MAX],
            instance: [FLAT; MAX],
            emits: 0,
            mapped: 0,
            textured: 0,
        };
        for j in lanes_of(live) {
            let (triangle, hu, hv, instance) = (hits.triangle[j], hits.u[j], hits.v[j], hits.instance[j]);
            let tri = &world.triangle(instance, triangle, time[j]);
            // The triangle (and its vertex normals) where it is at the ray's time (a placed
            // instance's triangle already is).
            let (p, n) = match motion {
                _ if instance != FLAT => (tri.p, geometric_normal(tri)),
                None => (tri.p, normals[triangle as usize]),
                Some(m) => {
                    let p = m.triangle(tri, time[j]);
                    (p, (p[1] - p[0]).cross(p[2] - p[0]).normalize())
                }
            };
            if tri.attrs & ATTR_NORMALS != 0 {
                let vn = match motion {
                    Some(m) if !m.normals.is_empty() && instance == FLAT => {
                        m.vertex_normals(tri.object, tri.v, time[j])
                    }
                    _ => world.vertex_normals(instance, tri, time[j]),
                };
                has_vn |= 1 << j;
                for k in 0..3 {
                    n3[k].set(j, vn[k]);
                }
            }
            for k in 0..3 {
                p3[k].set(j, p[k]);
            }
            ng.set(j, n);
            (si.material[j], si.triangle[j], si.instance[j]) = (tri.material, triangle, instance);
            si.has_uv[j] = tri.attrs & ATTR_UV0 != 0;
            let f = flags.map_or(READS_UVS, |f| f[tri.material as usize]);
            si.emits |= ((f & EMITS != 0) as u32) << j;
            si.mapped |= ((f & NORMAL_MAP != 0) as u32) << j;
            if f & READS_UVS != 0 {
                si.textured |= (si.has_uv[j] as u32) << j;
                let w = [1.0 - hu - hv, hu, hv];
                (si.uv0[j], si.uv1[j]) = world.uvs(instance, tri, w);
                si.tangent[j] = (tri.attrs & ATTR_TANGENTS != 0).then(|| world.tangent(instance, tri, w, time[j]));
            }
        }
        // The hit point from the barycentrics, not origin + t dir: its error is then relative
        // to the vertices (a point on the plane y = 0 has y = 0 exactly), which is what the
        // origin offset assumes. o + t dir can land a few ULPs of |o| + t below the surface,
        // past the offset, and the next ray then hits the surface it leaves.
        let (u, v) = (F::from_array(&hits.u), F::from_array(&hits.v));
        let w0 = F::one() - u - v;
        let g = ng.load();
        si.p = p3[0].load() * w0 + p3[1].load() * u + p3[2].load() * v;
        si.ng = g;
        si.cos_out = -dir.dot(g);
        // Vertex normals as the file gives them (outwards on closed meshes), not turned
        // towards the ray: a material decides the side from them, as Mitsuba does.
        si.ns = if has_vn == 0 {
            g
        } else {
            let n = (n3[0].load() * w0 + n3[1].load() * u + n3[2].load() * v).normalize_or_zero();
            V3::select(F::M::from_bits(has_vn) & !n.is_zero(), n, g)
        };
        si
    }

    /// Lane j's interaction.
    #[inline(always)]
    pub fn lane(&self, j: usize) -> SurfaceInteraction {
        SurfaceInteraction {
            p: self.p.lane(j),
            ns: self.ns.lane(j),
            uv0: self.uv0[j],
            uv1: self.uv1[j],
            has_uv: self.has_uv[j],
            tangent: self.tangent[j],
        }
    }
}
