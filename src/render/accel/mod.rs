//! The accelerator: ray queries over world triangles; obvhs builds the trees.
//!
//! - `bvh8/`: the 8-wide layout (layout, build, traversal, kernels) and its traversal;
//! - `huge_pages.rs`: its arrays in 2 MB pages;
//! - `refit.rs`: when an animated frame refits the frame-0 tree and when it builds anew.
//!
//! Three layouts, compared with `bake bench rays --layout` (numbers in the README): our
//! 8-wide BVH over obvhs's BVH2 (`bvh8`, the default: the fastest on the benchmark's ray sets),
//! and obvhs's own compressed wide BVH (CWBVH) and binary BVH2 with obvhs's traversal. For
//! those two, triangles are reordered once after the build so the leaf slot id the
//! traversal reports indexes our arrays directly (obvhs reports slots, not input indices).

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::bvh2::Bvh2;
use obvhs::bvh2::builder::build_bvh2_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::{Ray, RayHit};
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;

mod bvh8;
mod huge_pages;
mod instances;
pub mod refit;

pub use crate::eval::world::FLAT;
pub use instances::Instances;

pub use bvh8::{Arcing, LINEAR};
use bvh8::{Bvh8, MotionBvh8};

/// Build presets (obvhs's, from fastest build to best tree).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum BuildQuality {
    VeryFast,
    /// The default for every tree bake builds: in paired runs of `bake bench rays` it builds
    /// about as fast as `very-fast` and its rays test fewer leaf packs; `medium` and `slow`
    /// build longer for no gain beyond the noise.
    #[default]
    Fast,
    Medium,
    Slow,
}

impl BuildQuality {
    pub fn name(self) -> &'static str {
        match self {
            BuildQuality::VeryFast => "very-fast",
            BuildQuality::Fast => "fast",
            BuildQuality::Medium => "medium",
            BuildQuality::Slow => "slow",
        }
    }

    pub fn params(self) -> BvhBuildParams {
        match self {
            BuildQuality::VeryFast => BvhBuildParams::very_fast_build(),
            BuildQuality::Fast => BvhBuildParams::fast_build(),
            BuildQuality::Medium => BvhBuildParams::medium_build(),
            BuildQuality::Slow => BvhBuildParams::slow_build(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// 8-wide BVH with 4-triangle packs (Embree's layout) over obvhs's BVH2; f32 child boxes,
    /// 8-bit quantised ones on large meshes (see `bvh8.rs`).
    Bvh8,
    /// Compressed 8-wide BVH (Ylitie et al. 2017), traversed 4 nodes at a time with SIMD.
    Cwbvh,
    /// Binary BVH.
    Bvh2,
}

impl Layout {
    pub fn name(self) -> &'static str {
        match self {
            Layout::Bvh8 => "bvh8",
            Layout::Cwbvh => "cwbvh",
            Layout::Bvh2 => "bvh2",
        }
    }
}

#[derive(Clone)]
enum Tree {
    Eight(Bvh8),
    Wide(CwBvh),
    Binary(Bvh2),
    /// Moving triangles: per-step trees interpolated at the ray's time.
    Motion(MotionBvh8),
}

#[derive(Clone)]
pub struct Bvh {
    tree: Tree,
    /// Triangles in BVH leaf order.
    tris: Vec<RtTriangle>,
    /// Input index of each leaf-order triangle.
    original_index: Vec<u32>,
    /// Input triangle count.
    count: usize,
    /// The instanced geometry, traced after the triangles (`set_instances`).
    instances: Option<std::sync::Arc<Instances>>,
}

#[derive(Debug, Clone, Copy)]
pub struct Hit {
    pub t: f32,
    /// Index into the input triangle list.
    pub triangle: u32,
    /// Barycentrics: p = (1 - u - v) p0 + u p1 + v p2.
    pub u: f32,
    pub v: f32,
    /// `FLAT`: `triangle` indexes the input triangles; else the placement hit, and
    /// `triangle` indexes its prototype's triangles (`World::triangle`).
    pub instance: u32,
}

impl Bvh {
    pub fn build(triangles: &[[Vec3; 3]], params: BvhBuildParams) -> Bvh {
        Self::build_with(triangles, params, Layout::Bvh8)
    }

    pub fn build_with(triangles: &[[Vec3; 3]], params: BvhBuildParams, layout: Layout) -> Bvh {
        let input: Vec<Triangle> =
            triangles.iter().map(|t| Triangle { v0: t[0].into(), v1: t[1].into(), v2: t[2].into() }).collect();
        if input.is_empty() {
            return Bvh {
                tree: Tree::Wide(CwBvh::default()),
                tris: Vec::new(),
                original_index: Vec::new(),
                count: 0,
                instances: None,
            };
        }
        let (tree, original_index) = match layout {
            Layout::Bvh8 => {
                let b = build_bvh2_from_tris(&input, params, &mut Duration::default());
                match Bvh8::from_bvh2(&b, triangles) {
                    // Packs carry input indices, so no leaf-order copy is kept.
                    Some(t) => {
                        return Bvh {
                            tree: Tree::Eight(t),
                            tris: Vec::new(),
                            original_index: Vec::new(),
                            count: input.len(),
                            instances: None,
                        };
                    }
                    None => return Self::build_with(triangles, params, Layout::Cwbvh),
                }
            }
            Layout::Cwbvh => {
                let b = build_cwbvh_from_tris(&input, params, &mut Duration::default());
                let idx = b.primitive_indices.clone();
                (Tree::Wide(b), idx)
            }
            Layout::Bvh2 => {
                let b = build_bvh2_from_tris(&input, params, &mut Duration::default());
                let idx = b.primitive_indices.clone();
                (Tree::Binary(b), idx)
            }
        };
        let tris = original_index.iter().map(|&i| RtTriangle::from(&input[i as usize])).collect();
        Bvh { tree, tris, original_index, count: input.len(), instances: None }
    }

    /// A tree over triangles that move: `steps[s][i]` is triangle i at motion step s, the
    /// steps evenly spread over the shutter, each triangle moving linearly between two steps.
    /// Rays then carry a time (`intersect_at`). One step, or a tree too large for the motion
    /// layout, gives a still tree of the middle step.
    /// `arcing`: which triangles turn along arcs between the steps (rigidly moving objects).
    pub fn build_motion(steps: &[Vec<[Vec3; 3]>], arcing: Option<Arcing>) -> Bvh {
        let middle = &steps[steps.len() / 2];
        if steps.len() < 2 || middle.is_empty() {
            return Self::build(middle, BuildQuality::default().params());
        }
        match MotionBvh8::new(steps, arcing) {
            Some(t) => Bvh {
                tree: Tree::Motion(t),
                tris: Vec::new(),
                original_index: Vec::new(),
                count: middle.len(),
                instances: None,
            },
            None => {
                eprintln!(
                    "warning: too many triangles for the motion-blur tree; this frame is rendered without motion blur"
                );
                Self::build(middle, BuildQuality::default().params())
            }
        }
    }

    /// Whether rays see the triangles move (a motion tree).
    pub fn moves(&self) -> bool {
        matches!(self.tree, Tree::Motion(_))
    }

    /// Moves the triangles (same count and order as at the build) and refits the boxes
    /// bottom-up, keeping the topology: for deforming meshes, the alternative to a rebuild.
    /// The CWBVH cannot refit (obvhs has no CWBVH refit): `false` then, or if the count changed.
    pub fn refit(&mut self, triangles: &[[Vec3; 3]]) -> bool {
        if triangles.len() != self.count {
            return false;
        }
        let b = match &mut self.tree {
            Tree::Eight(t) => {
                t.refit(triangles);
                return true;
            }
            Tree::Wide(_) | Tree::Motion(_) => return false,
            Tree::Binary(b) => b,
        };
        for (slot, &orig) in self.original_index.iter().enumerate() {
            let t = triangles[orig as usize];
            self.tris[slot] = RtTriangle::from(&Triangle { v0: t[0].into(), v1: t[1].into(), v2: t[2].into() });
        }
        let src = triangles;
        for node in b.nodes.iter_mut().filter(|n| n.is_leaf()) {
            let mut aabb = obvhs::aabb::Aabb::empty();
            for slot in node.first_index..node.first_index + node.prim_count {
                for v in src[self.original_index[slot as usize] as usize] {
                    aabb.extend(v.into());
                }
            }
            node.set_aabb(aabb);
        }
        b.refit_all();
        true
    }

    /// Sum of the node surface areas of a binary tree (the SAH's traversal term up to a
    /// constant); `None` for the CWBVH. Measures how much a refit has loosened a tree.
    pub fn node_area(&self) -> Option<f64> {
        match &self.tree {
            Tree::Eight(t) => Some(t.node_area()),
            Tree::Wide(_) | Tree::Motion(_) => None,
            Tree::Binary(b) => Some(b.nodes.iter().map(|n| n.aabb().half_area() as f64).sum()),
        }
    }

    pub fn len(&self) -> usize {
        self.count
    }

    /// Traces `instancing`'s placements after the triangles from now on, keeping what the
    /// instances traced before can give (`Instances::build`).
    /// `motion`: the frame's motion over the shutter.
    pub fn set_instances(
        &mut self,
        instancing: &crate::eval::world::Instancing,
        motion: Option<&crate::eval::world::Motion>,
    ) {
        self.instances = Instances::build(instancing, motion, self.instances.take());
    }

    /// The instances' structure, moved out (to carry it over to another frame's tree).
    pub fn take_instances(&mut self) -> Option<std::sync::Arc<Instances>> {
        self.instances.take()
    }

    /// Gives back what `take_instances` took (`set_instances` then keeps what it can).
    pub fn restore_instances(&mut self, instances: Option<std::sync::Arc<Instances>>) {
        self.instances = instances;
    }

    /// Bytes held by the trees (nodes, leaves, the instances' trees and top level).
    pub fn bytes(&self) -> usize {
        let own = match &self.tree {
            Tree::Eight(t) => t.bytes(),
            Tree::Motion(t) => t.bytes(),
            Tree::Wide(b) => {
                b.nodes.len() * std::mem::size_of::<obvhs::cwbvh::node::CwBvhNode>() + b.primitive_indices.len() * 4
            }
            Tree::Binary(b) => {
                b.nodes.len() * std::mem::size_of::<obvhs::bvh2::node::Bvh2Node>() + b.primitive_indices.len() * 4
            }
        };
        own + self.tris.len() * std::mem::size_of::<RtTriangle>()
            + self.original_index.len() * 4
            + self.instances.as_ref().map_or(0, |i| i.bytes())
    }

    /// Closest hit with t in [0, tmax) on a ray at `time` in the shutter (0 = open, 1 =
    /// closed; ignored by still trees).
    #[inline(always)]
    pub fn intersect_at(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32) -> Option<Hit> {
        // A still 8-wide tree is asked from the caller's own code, so that the ray reaches
        // the traversal in registers: through a call, a `Vec3` is passed in memory, and the
        // traversal's wide loads of it would stall on the caller's narrow stores.
        if let (Tree::Eight(t), None) = (&self.tree, &self.instances) {
            return t.intersect(origin, dir, tmax).map(|(t, triangle, u, v)| Hit { t, triangle, u, v, instance: FLAT });
        }
        self.intersect_in_any_tree(origin, dir, tmax, time)
    }

    #[inline(never)]
    fn intersect_in_any_tree(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32) -> Option<Hit> {
        let flat = self.flat_intersect_at(origin, dir, tmax, time);
        match &self.instances {
            None => flat,
            Some(i) => i.intersect(origin, dir, flat.map_or(tmax, |h| h.t), time).or(flat),
        }
    }

    /// Whether anything lies on the segment origin + t dir, t in [0, tmax], at `time`.
    #[inline(always)]
    pub fn occluded_at(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32) -> bool {
        // As in `intersect_at`.
        if let (Tree::Eight(t), None) = (&self.tree, &self.instances) {
            return t.occluded(origin, dir, tmax);
        }
        self.occluded_in_any_tree(origin, dir, tmax, time)
    }

    #[inline(never)]
    fn occluded_in_any_tree(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32) -> bool {
        self.flat_occluded_at(origin, dir, tmax, time)
            || self.instances.as_ref().is_some_and(|i| i.occluded(origin, dir, tmax, time))
    }

    /// Closest hit with t in [0, tmax) (a motion tree: at the shutter's opening).
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        self.intersect_at(origin, dir, tmax, 0.0)
    }

    /// Whether anything lies on the segment origin + t dir, t in [0, tmax].
    #[inline]
    pub fn occluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        self.occluded_at(origin, dir, tmax, 0.0)
    }

    #[inline]
    fn flat_intersect_at(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32) -> Option<Hit> {
        match &self.tree {
            Tree::Motion(t) => t.intersect(origin, dir, tmax, time).map(|(t, triangle, u, v)| Hit {
                t,
                triangle,
                u,
                v,
                instance: FLAT,
            }),
            _ => self.flat_intersect(origin, dir, tmax),
        }
    }

    #[inline]
    fn flat_occluded_at(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32) -> bool {
        match &self.tree {
            Tree::Motion(t) => t.occluded(origin, dir, tmax, time),
            _ => self.flat_occluded(origin, dir, tmax),
        }
    }

    #[inline]
    fn flat_intersect(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        let ray = || Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, tmax);
        let tris = &self.tris;
        let mut hit = RayHit::none();
        let found = match &self.tree {
            Tree::Eight(t) => {
                return t.intersect(origin, dir, tmax).map(|(t, triangle, u, v)| Hit {
                    t,
                    triangle,
                    u,
                    v,
                    instance: FLAT,
                });
            }
            Tree::Motion(t) => {
                return t.intersect(origin, dir, tmax, 0.0).map(|(t, triangle, u, v)| Hit {
                    t,
                    triangle,
                    u,
                    v,
                    instance: FLAT,
                });
            }
            _ if tris.is_empty() => return None,
            Tree::Wide(b) => b.ray_traverse(ray(), &mut hit, |r, id| tris[id].intersect(r)),
            Tree::Binary(b) => b.ray_traverse(ray(), &mut hit, |r, id| tris[id].intersect(r)),
        };
        found.then(|| {
            let slot = hit.primitive_id as usize;
            let bary = tris[slot].compute_barycentric(&ray());
            Hit { t: hit.t, triangle: self.original_index[slot], u: bary.x, v: bary.y, instance: FLAT }
        })
    }

    /// Whether `intersect8` traces its rays together (an 8-wide tree); otherwise it takes
    /// them one at a time.
    pub fn traces_packets(&self) -> bool {
        matches!(self.tree, Tree::Eight(_)) && self.instances.is_none()
    }

    /// The closest hits (t in [0, tmax)) of eight rays that start and point nearly alike, such
    /// as a pixel's camera rays, traced together: each ray gets the hit `intersect` gives it,
    /// except that an exact tie in t between two triangles may go to the other one, and a ray
    /// grazing a box may get a hit within the triangle test's edge tolerance just outside it
    /// (`bvh8/packet.rs`).
    #[inline]
    pub fn intersect8(&self, o: &[Vec3; 8], d: &[Vec3; 8], tmax: f32) -> [Option<Hit>; 8] {
        match &self.tree {
            Tree::Eight(t) if self.instances.is_none() => {
                t.intersect8(o, d, tmax).map(|h| h.map(|(t, triangle, u, v)| Hit { t, triangle, u, v, instance: FLAT }))
            }
            _ => std::array::from_fn(|r| self.intersect(o[r], d[r], tmax)),
        }
    }

    /// Which rays `active` of eight are blocked on their segments at `time`: bit r exactly as
    /// `occluded_at(o[r], d[r], tmax[r], time)` answers. A still tree without instances traces
    /// them as a packet (`Bvh8::occluded8`), the others a ray at a time.
    pub fn occluded8(&self, o: &[Vec3; 8], d: &[Vec3; 8], tmax: &[f32; 8], active: u32, time: &[f32; 8]) -> u32 {
        match &self.tree {
            Tree::Eight(t) if self.instances.is_none() => t.occluded8(o, d, tmax, active),
            _ => (0..8)
                .filter(|r| active >> r & 1 != 0)
                .fold(0, |m, r| m | u32::from(self.occluded_at(o[r], d[r], tmax[r], time[r])) << r),
        }
    }

    #[inline]
    fn flat_occluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        let ray = || Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, tmax);
        let tris = &self.tris;
        match &self.tree {
            Tree::Eight(t) => t.occluded(origin, dir, tmax),
            Tree::Motion(t) => t.occluded(origin, dir, tmax, 0.0),
            _ if tris.is_empty() => false,
            Tree::Wide(b) => !b.ray_traverse_miss(ray(), |r, id| tris[id].intersect(r)),
            Tree::Binary(b) => !b.ray_traverse_miss(ray(), |r, id| tris[id].intersect(r)),
        }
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
        out[k] = if pa[k].abs() < ORIGIN { pa[k] + FLOAT_SCALE * na[k] } else { moved };
    }
    Vec3::from_array(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barycentrics_locate_the_hit() {
        let tri = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
        let bvh = Bvh::build(&[tri], BvhBuildParams::very_fast_build());
        let h = bvh.intersect(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -1.0), f32::INFINITY).unwrap();
        let p = (1.0 - h.u - h.v) * tri[0] + h.u * tri[1] + h.v * tri[2];
        assert!((p - Vec3::new(0.2, 0.3, 0.0)).length() < 1e-6, "{p}");
        assert!((h.t - 1.0).abs() < 1e-6);
        assert!(bvh.occluded(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -1.0), 2.0));
        assert!(!bvh.occluded(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -1.0), 0.5));
    }

    #[test]
    fn rays_through_a_shared_edge_never_pass_between_the_triangles() {
        // Two triangles sharing the edge a-b, at odd coordinates; rays from scattered origins
        // aimed exactly at points of the edge. Without the edge tolerance of the triangle
        // test some of them find both barycentrics slightly negative and miss.
        let (a, b) = (Vec3::new(0.3127, -0.77, 2.219), Vec3::new(1.913, 0.4417, 1.807));
        let (c, d) = (Vec3::new(-0.41, 1.23, 2.5), Vec3::new(2.7, -1.1, 1.6));
        let bvh = Bvh::build(&[[a, b, c], [b, a, d]], BvhBuildParams::very_fast_build());
        let mut h = 7u64;
        let mut next = || {
            h = crate::render::sampler::mix64(h);
            (h >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut missed = 0;
        for _ in 0..200_000 {
            let target = a + (b - a) * next();
            let o = Vec3::new(next() * 4.0 - 2.0, next() * 4.0 - 2.0, 6.0 + next());
            if bvh.intersect(o, (target - o).normalize(), f32::INFINITY).is_none() {
                missed += 1;
            }
        }
        assert_eq!(missed, 0, "rays through the shared edge passed between the triangles");
    }

    #[test]
    fn a_refitted_tree_finds_the_moved_triangles() {
        let tri = |x: f32| [Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 0.0, 0.0), Vec3::new(x, 1.0, 0.0)];
        let tris: Vec<[Vec3; 3]> = (0..64).map(|i| tri(i as f32 * 2.0)).collect();
        let mut bvh = Bvh::build_with(&tris, BvhBuildParams::very_fast_build(), Layout::Bvh2);
        let moved: Vec<[Vec3; 3]> = tris.iter().map(|t| t.map(|v| v + Vec3::new(0.5, 3.0, -1.0))).collect();
        assert!(bvh.refit(&moved));
        for i in [0usize, 17, 63] {
            let o = Vec3::new(i as f32 * 2.0 + 0.7, 3.2, 1.0);
            let h = bvh.intersect(o, Vec3::new(0.0, 0.0, -1.0), f32::INFINITY).expect("hit after refit");
            assert_eq!(h.triangle as usize, i);
            assert!((h.t - 2.0).abs() < 1e-5);
        }
        assert!(bvh.intersect(Vec3::new(0.7, 0.2, 1.0), Vec3::new(0.0, 0.0, -1.0), f32::INFINITY).is_none());
    }

    #[test]
    fn offset_leaves_the_surface_on_the_normal_side() {
        for p in [Vec3::new(500.0, 548.8, -3.0), Vec3::new(0.001, -0.02, 0.0), Vec3::new(-1e4, 2.0, 7.0)] {
            let n = Vec3::new(0.0, -1.0, 0.0);
            let q = offset_ray_origin(p, n);
            assert!(q.y < p.y && (q - p).length() < 1e-2 * p.length().max(1.0));
        }
    }
}
