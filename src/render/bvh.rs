//! Ray queries over world triangles with obvhs.
//!
//! Layout: the compressed wide BVH (CWBVH). Measured here (`bake bench rays`, see README)
//! against BVH2: CWBVH is faster on incoherent rays, which dominate path tracing; primary
//! rays are close. Triangles are reordered once after the build so the leaf slot id the
//! traversal reports indexes our arrays directly (obvhs reports slots, not input indices).

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::{Ray, RayHit};
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;

pub struct Bvh {
    bvh: CwBvh,
    /// Triangles in BVH leaf order.
    tris: Vec<RtTriangle>,
    /// Input index of each leaf-order triangle.
    pub original_index: Vec<u32>,
}

#[derive(Debug, Clone, Copy)]
pub struct Hit {
    pub t: f32,
    /// Index into the input triangle list.
    pub triangle: u32,
    /// Barycentrics: p = (1 - u - v) p0 + u p1 + v p2.
    pub u: f32,
    pub v: f32,
}

impl Bvh {
    pub fn build(triangles: &[[Vec3; 3]], params: BvhBuildParams) -> Bvh {
        let input: Vec<Triangle> = triangles
            .iter()
            .map(|t| Triangle {
                v0: t[0].into(),
                v1: t[1].into(),
                v2: t[2].into(),
            })
            .collect();
        if input.is_empty() {
            return Bvh {
                bvh: CwBvh::default(),
                tris: Vec::new(),
                original_index: Vec::new(),
            };
        }
        let bvh = build_cwbvh_from_tris(&input, params, &mut Duration::default());
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&i| RtTriangle::from(&input[i as usize]))
            .collect();
        let original_index = bvh.primitive_indices.clone();
        Bvh {
            bvh,
            tris,
            original_index,
        }
    }

    pub fn len(&self) -> usize {
        self.tris.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Closest hit with t in [0, tmax].
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        if self.tris.is_empty() {
            return None;
        }
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, tmax);
        let mut hit = RayHit::none();
        let tris = &self.tris;
        if self
            .bvh
            .ray_traverse(ray, &mut hit, |r, id| tris[id].intersect(r))
        {
            let slot = hit.primitive_id as usize;
            let bary = tris[slot].compute_barycentric(&ray);
            Some(Hit {
                t: hit.t,
                triangle: self.original_index[slot],
                u: bary.x,
                v: bary.y,
            })
        } else {
            None
        }
    }

    /// Whether anything lies on the segment origin + t dir, t in [0, tmax].
    #[inline]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, tmax);
        let tris = &self.tris;
        !self
            .bvh
            .ray_traverse_miss(ray, |r, id| tris[id].intersect(r))
    }
}

/// Moves a point off a surface along the normal by a few ULPs, so a ray leaving it does not
/// hit the surface it starts on, at any scene scale (Wächter and Binder, "A Fast and Robust
/// Method for Avoiding Self-Intersection", Ray Tracing Gems, 2019).
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let of_i = (n * INT_SCALE).to_array().map(|x| x as i32);
    let pa = p.to_array();
    let na = n.to_array();
    let mut out = [0.0f32; 3];
    for k in 0..3 {
        let bits = pa[k].to_bits() as i32;
        let moved = f32::from_bits((bits + if pa[k] < 0.0 { -of_i[k] } else { of_i[k] }) as u32);
        out[k] = if pa[k].abs() < ORIGIN {
            pa[k] + FLOAT_SCALE * na[k]
        } else {
            moved
        };
    }
    Vec3::from_array(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barycentrics_locate_the_hit() {
        let tri = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let bvh = Bvh::build(&[tri], BvhBuildParams::very_fast_build());
        let h = bvh
            .intersect(
                Vec3::new(0.2, 0.3, 1.0),
                Vec3::new(0.0, 0.0, -1.0),
                f32::INFINITY,
            )
            .unwrap();
        let p = (1.0 - h.u - h.v) * tri[0] + h.u * tri[1] + h.v * tri[2];
        assert!((p - Vec3::new(0.2, 0.3, 0.0)).length() < 1e-6, "{p}");
        assert!((h.t - 1.0).abs() < 1e-6);
        assert!(bvh.occluded(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -1.0), 2.0));
        assert!(!bvh.occluded(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -1.0), 0.5));
    }

    #[test]
    fn offset_leaves_the_surface_on_the_normal_side() {
        for p in [
            Vec3::new(500.0, 548.8, -3.0),
            Vec3::new(0.001, -0.02, 0.0),
            Vec3::new(-1e4, 2.0, 7.0),
        ] {
            let n = Vec3::new(0.0, -1.0, 0.0);
            let q = offset_ray_origin(p, n);
            assert!(q.y < p.y && (q - p).length() < 1e-2 * p.length().max(1.0));
        }
    }
}
