//! The top level of a two-level tree: one object-space tree per prototype (a mesh stored
//! once), and a binary tree over its placements' world boxes. A ray that reaches a placement
//! is carried into the prototype's space by the placement's inverse matrix (not normalised, so
//! its t is the world ray's t) and traced through the prototype's tree; the hit names the
//! placement (`Hit::instance`) and the prototype's triangle.

use std::time::Duration;

use std::sync::Arc;

use glam::{Mat4, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::bvh2::builder::build_bvh2;
use obvhs::ray::{Ray, RayHit};

use super::{BuildQuality, Bvh, Hit};
use crate::eval::world::{Instancing, Motion, PlacementMotion};

pub struct Instances {
    /// Per prototype, its tree over its triangles in object space.
    prototypes: Vec<Arc<Bvh>>,
    /// Per prototype, what its tree was built from: (mesh, triangle count, flipped).
    keys: Vec<(usize, usize, bool)>,
    /// Per placement, its prototype and matrix (a world whose placements are the same keeps
    /// the whole structure).
    placed: Vec<(u32, Mat4)>,
    /// No placement moves during the shutter.
    still: bool,
    /// A binary tree over the placements' world boxes (obvhs's BVH2 and its traversal); leaf
    /// slots index `slots`. obvhs's compressed 8-wide tree (CWBVH) in its place traced the
    /// bunny field slower and built slower in paired runs (`benches/instances.sh`'s scene).
    top: Bvh2,
    /// Per leaf slot of `top`: the placement's world-to-object matrix, its prototype and index.
    slots: Vec<Slot>,
}

struct Slot {
    to_object: Mat4,
    prototype: u32,
    placement: u32,
    /// How the placement moves during the shutter, if it does: a ray at time t enters it
    /// through the inverse of its matrix then.
    motion: Option<Box<PlacementMotion>>,
}

impl Slot {
    /// A ray at `time` in the placement's object space.
    #[inline]
    fn enter(&self, origin: Vec3, dir: Vec3, time: f32) -> (Vec3, Vec3) {
        match &self.motion {
            None => (self.to_object.transform_point3(origin), self.to_object.transform_vector3(dir)),
            Some(m) => {
                let to_object = m.at(time).inverse();
                (to_object.transform_point3(origin), to_object.transform_vector3(dir))
            }
        }
    }
}

impl Instances {
    /// The trees of `instancing`'s prototypes and the top level over its placements; `None`
    /// when nothing is instanced. What `previous` (the last frame's) already holds is kept:
    /// all of it when the placements are the same, else its prototypes' trees (object space:
    /// the same for every frame) where the prototypes are.
    /// `motion`: the frame's motion over the shutter (which placements move).
    pub fn build(
        instancing: &Instancing,
        motion: Option<&Motion>,
        previous: Option<Arc<Instances>>,
    ) -> Option<Arc<Instances>> {
        if instancing.placements.is_empty() {
            return None;
        }
        let keys: Vec<(usize, usize, bool)> =
            instancing.prototypes.iter().map(|p| (Arc::as_ptr(&p.mesh) as usize, p.triangles.len(), p.flip)).collect();
        let placed: Vec<(u32, Mat4)> = instancing.placements.iter().map(|p| (p.prototype, p.to_world)).collect();
        let moving = |object: u32| motion.and_then(|m| m.placements.get(object as usize)).and_then(Option::as_ref);
        let still = instancing.placements.iter().all(|p| moving(p.object).is_none());
        let previous = previous.filter(|p| p.keys == keys);
        if let Some(p) = previous.as_ref().filter(|p| still && p.still && p.placed == placed) {
            return Some(p.clone());
        }
        let params = BuildQuality::default().params();
        let prototypes = match previous {
            Some(p) => p.prototypes.clone(),
            None => {
                instancing.prototypes.iter().map(|p| Arc::new(Bvh::build(&p.triangle_positions(), params))).collect()
            }
        };
        let boxes: Vec<Aabb> = instancing
            .placements
            .iter()
            .map(|pl| {
                let proto = &instancing.prototypes[pl.prototype as usize];
                let (lo, hi) = match moving(pl.object) {
                    Some(m) => m.bounds(proto.bounds.0, proto.bounds.1),
                    None => pl.world_bounds(proto),
                };
                Aabb::new(lo.into(), hi.into())
            })
            .collect();
        // One placement per leaf: a leaf's entries are whole trees, and the top level's SAH
        // cannot see their cost.
        let mut top_params = params;
        top_params.max_prims_per_leaf = 1;
        let top = build_bvh2(&boxes, top_params, &mut Duration::default());
        let slots = top
            .primitive_indices
            .iter()
            .map(|&i| {
                let pl = &instancing.placements[i as usize];
                Slot {
                    to_object: pl.to_object,
                    prototype: pl.prototype,
                    placement: i,
                    motion: moving(pl.object).map(|m| Box::new(m.clone())),
                }
            })
            .collect();
        Some(Arc::new(Instances { prototypes, keys, placed, still, top, slots }))
    }

    /// Closest hit with t in [0, tmax) on a ray at `time` in the shutter.
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, tmax);
        let mut rh = RayHit::none();
        self.top.ray_traverse(ray, &mut rh, |r, slot| {
            let s = &self.slots[slot];
            let (o, d) = s.enter(origin, dir, time);
            match self.prototypes[s.prototype as usize].intersect(o, d, r.tmax) {
                Some(mut h) => {
                    h.instance = s.placement;
                    best = Some(h);
                    h.t
                }
                None => f32::INFINITY,
            }
        });
        best
    }

    /// Whether anything lies on the segment origin + t dir, t in [0, tmax], at `time`.
    #[inline]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32) -> bool {
        // A placement that occludes reports t = 0, below any tmax: the traversal stops.
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, tmax);
        !self.top.ray_traverse_miss(ray, |_, slot| {
            let s = &self.slots[slot];
            let (o, d) = s.enter(origin, dir, time);
            if self.prototypes[s.prototype as usize].occluded(o, d, tmax) { 0.0 } else { f32::INFINITY }
        })
    }

    /// Bytes held: the prototypes' trees, the top level and its slots.
    pub fn bytes(&self) -> usize {
        self.prototypes.iter().map(|p| p.bytes()).sum::<usize>()
            + self.top.nodes.len() * std::mem::size_of::<obvhs::bvh2::node::Bvh2Node>()
            + self.top.primitive_indices.len() * 4
            + self.slots.len() * std::mem::size_of::<Slot>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::world::{Placement, Prototype};
    use crate::model::TriMesh;
    use glam::Quat;

    fn prototype(mesh: TriMesh) -> Prototype {
        let bounds = mesh
            .positions
            .iter()
            .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(a, b), &p| (a.min(p), b.max(p)));
        Prototype {
            triangles: mesh.indices.clone(),
            mesh: Arc::new(mesh),
            uv0: None,
            uv1: None,
            tangents: None,
            attrs: 0,
            flip: false,
            bounds,
        }
    }

    /// A soup of `n` small triangles in the unit cube.
    fn soup(n: usize, seed: u64) -> TriMesh {
        let mut s = seed;
        let mut r = move || {
            s = crate::render::sampler::mix64(s);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut positions = Vec::new();
        for _ in 0..n {
            let c = Vec3::new(r(), r(), r());
            for _ in 0..3 {
                positions.push(c + (Vec3::new(r(), r(), r()) - 0.5) * 0.3);
            }
        }
        let indices = (0..n as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        TriMesh { positions, normals: None, indices }
    }

    #[test]
    fn the_two_level_tree_finds_the_hits_of_the_flattened_triangles() {
        // Two prototypes placed 60 times with rotations, non-uniform scales and shear-free
        // translations; every ray's closest hit through the two levels must be the one a tree
        // over all the placed triangles in world space finds, and occlusion must agree.
        let protos = vec![prototype(soup(300, 1)), prototype(soup(200, 2))];
        let mut placements = Vec::new();
        let mut flat = Vec::new();
        let mut owner = Vec::new();
        for k in 0..60u32 {
            let f = k as f32;
            let m = Mat4::from_scale_rotation_translation(
                Vec3::new(1.0 + 0.3 * (f * 0.7).sin(), 0.8 + 0.2 * (f * 1.3).cos(), 1.1),
                Quat::from_axis_angle(Vec3::new(0.3, 1.0, 0.2).normalize(), f * 0.9),
                Vec3::new((k % 8) as f32 * 1.7, (k / 8) as f32 * 1.5, (f * 0.37).sin()),
            );
            let proto = k % 2;
            let p = &protos[proto as usize];
            for (ti, t) in p.triangles.iter().enumerate() {
                flat.push(t.map(|i| m.transform_point3(p.mesh.positions[i as usize])));
                owner.push((k, ti as u32));
            }
            placements.push(Placement {
                prototype: proto,
                to_world: m,
                to_object: m.inverse(),
                normal_matrix: glam::Mat3::from_mat4(m).inverse().transpose(),
                material: 0,
                object: k,
            });
        }
        let inst = Instances::build(&Instancing { prototypes: protos, placements }, None, None).expect("placements");
        let reference = Bvh::build(&flat, BuildQuality::default().params());
        let mut s = 3u64;
        let mut r = move || {
            s = crate::render::sampler::mix64(s);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        let (mut hits, mut agree) = (0, 0);
        for _ in 0..4000 {
            let o = Vec3::new(r() * 16.0 - 2.0, r() * 14.0 - 2.0, -4.0);
            let target = Vec3::new(r() * 14.0, r() * 12.0, r() * 2.0 - 0.5);
            let d = (target - o).normalize();
            let want = reference.intersect(o, d, f32::INFINITY);
            let got = inst.intersect(o, d, f32::INFINITY, 0.0);
            assert_eq!(want.is_some(), got.is_some(), "ray {o} {d}");
            let (Some(w), Some(g)) = (want, got) else {
                assert!(!inst.occluded(o, d, 1e30, 0.0));
                continue;
            };
            hits += 1;
            assert!((w.t - g.t).abs() <= 1e-4 * w.t, "t {} vs {}", w.t, g.t);
            // The same triangle, but for near-ties between triangles of different placements.
            if owner[w.triangle as usize] == (g.instance, g.triangle) {
                agree += 1;
            }
            assert!(inst.occluded(o, d, w.t * 1.001, 0.0));
            assert!(!inst.occluded(o, d, w.t * 0.999, 0.0));
            let p = o + d * g.t;
            let (pl, tri) = (g.instance, g.triangle);
            let mesh_tri = flat[owner.iter().position(|&x| x == (pl, tri)).expect("a placed triangle")];
            let q = (1.0 - g.u - g.v) * mesh_tri[0] + g.u * mesh_tri[1] + g.v * mesh_tri[2];
            assert!((p - q).length() <= 1e-4 * g.t.max(1.0), "barycentrics place the hit at {q}, the ray at {p}");
        }
        assert!(hits > 1000, "{hits}");
        assert!(agree >= hits - 2, "{agree} of {hits}");
    }
}
