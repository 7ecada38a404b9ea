//! An 8-wide BVH with 4-triangle leaf packs, traversed one ray at a time with AVX2:
//! Embree's BVH8 + Triangle4 layout. obvhs builds the tree (its BVH2, with its SAH leaf
//! collapse); this module lays it out 8 wide and traverses it. Why not obvhs's traversal:
//! its CWBVH is the GPU layout (8-bit child boxes decoded with scalar code, one triangle at
//! a time), slower on a CPU than this layout (`bake bench rays --layout`; figures in the
//! README).
//!
//! Child boxes are f32 while the nodes fit in a core's L2 cache; above that they are
//! quantised to 8 bits against the node's box (128-byte nodes instead of 224), because on
//! a large mesh a ray's few node visits are cache misses and bytes, not arithmetic, set the
//! rate.
//!
//! Nodes are stored depth first, so a child's index is always greater than its parent's
//! (refit walks the array backwards). A pack holds 4 triangles intersected together with
//! obvhs's `RtTriangle::intersect` arithmetic; a short leaf is padded by repeating a
//! triangle, which can only find the same hit again.

mod build;
mod kernels;
mod layout;
mod packet;
mod traverse;

use super::huge_pages;
use crate::eval::world::ArcSegment;
use huge_pages::HugePageBuf;
use layout::{Node, QNode, Tri4};

#[derive(Clone)]
pub struct Bvh8 {
    nodes: HugePageBuf<Node>,
    qnodes: HugePageBuf<QNode>,
    packs: HugePageBuf<Tri4>,
    /// Deepest root-to-leaf node count, sizing the traversal stack.
    depth: usize,
    /// The kernels traversals run with, chosen when the tree is built.
    isa: Isa,
    /// The largest absolute coordinate of the boxes (the packet tests' rounding margin).
    extent: f32,
}

/// A tree over moving triangles: one `Bvh8` per motion step, all of one topology (built for
/// the middle step, refitted to each), f32 boxes only; a ray at time t traverses the two
/// steps around t interpolated (see `traverse.rs`). Triangles of rigidly moving objects turn
/// along arcs between the steps (their boxes grown to hold the arcs); the others move
/// linearly.
#[derive(Clone)]
pub struct MotionBvh8 {
    steps: Vec<Bvh8>,
    /// Per arc id (an object), its segments.
    arcs: Vec<Vec<ArcSegment>>,
    /// Per pack, each lane's arc id (`LINEAR`: moves linearly); empty if no lane turns.
    lanes: Vec<[u32; 4]>,
}

/// A pack lane whose triangle moves linearly between the steps.
pub const LINEAR: u32 = u32::MAX;

/// How the triangles move between steps, for `MotionBvh8::new`.
pub struct Arcing<'a> {
    /// Per triangle, its arc id into `arcs` or `LINEAR`.
    pub arc_of: &'a [u32],
    pub arcs: Vec<Vec<ArcSegment>>,
    /// `[step][triangle]`: how far the triangle's arc strays from the straight line.
    pub pads: &'a [Vec<f32>],
}

impl MotionBvh8 {
    /// Bytes of its per-step trees and arcs.
    pub fn bytes(&self) -> usize {
        self.steps.iter().map(Bvh8::bytes).sum::<usize>()
            + self.arcs.iter().map(|a| std::mem::size_of_val(&a[..])).sum::<usize>()
            + std::mem::size_of_val(&self.lanes[..])
    }

    /// `steps[s][i]`: triangle i at motion step s (two steps or more, of equal length).
    /// `None` where `Bvh8::from_bvh2` is (more packs than the child encoding holds).
    pub fn new(steps: &[Vec<[glam::Vec3; 3]>], arcing: Option<Arcing>) -> Option<MotionBvh8> {
        use obvhs::triangle::Triangle;
        let middle = &steps[steps.len() / 2];
        let input: Vec<Triangle> =
            middle.iter().map(|t| Triangle { v0: t[0].into(), v1: t[1].into(), v2: t[2].into() }).collect();
        let b2 = obvhs::bvh2::builder::build_bvh2_from_tris(
            &input,
            obvhs::BvhBuildParams::fast_build(),
            &mut std::time::Duration::default(),
        );
        let mut base = Bvh8::from_bvh2(&b2, middle)?;
        base.quantise(false);
        let steps: Vec<Bvh8> = steps
            .iter()
            .enumerate()
            .map(|(s, tris)| {
                let mut t = base.clone();
                t.refit_padded(tris, arcing.as_ref().map_or(&[][..], |a| &a.pads[s]));
                // Empty slots get a finite inverted box (the same at every step), so the
                // traversal interpolates every bound with one multiply-add and no test for
                // infinities (inf − inf would be NaN).
                for n in t.nodes.iter_mut() {
                    for b in n.bounds.iter_mut().flatten() {
                        *b = b.clamp(-f32::MAX, f32::MAX);
                    }
                }
                t
            })
            .collect();
        let (arcs, lanes) = match arcing {
            Some(a) => (a.arcs, base.packs.iter().map(|p| p.id.map(|i| a.arc_of[i as usize])).collect()),
            // No lanes at all when nothing turns: the traversal then skips the lane test.
            None => (Vec::new(), Vec::new()),
        };
        Some(MotionBvh8 { steps, arcs, lanes })
    }
}

/// Which kernels a traversal uses, and what its loops are compiled for.
#[derive(Clone, Copy)]
enum Isa {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2(kernels::Avx2),
    /// The AVX2 kernels in traversals compiled for AVX-512 (F, VL, BW, DQ): the same
    /// operations, so the same bits, with the 32 vector registers and the mask registers
    /// that spare the loops' spills. Made only where the level is AVX-512 (`detect`).
    #[cfg(target_arch = "x86_64")]
    Avx512(kernels::Avx2),
}

impl Isa {
    fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        if let Some(k) = kernels::Avx2::detect() {
            if crate::simd::level() >= crate::simd::Level::Avx512 {
                return Isa::Avx512(k);
            }
            return Isa::Avx2(k);
        }
        Isa::Portable
    }
}

/// Closest hit in a pack run: t, input triangle index, barycentrics of p1 and p2.
pub type RawHit = (f32, u32, f32, f32);

#[cfg(test)]
mod tests {
    use super::kernels::*;
    use super::layout::*;
    use super::*;
    use crate::eval::world::ArcSegment;
    use glam::Vec3;
    use obvhs::BvhBuildParams;
    use obvhs::bvh2::builder::build_bvh2_from_tris;
    use obvhs::triangle::Triangle;
    use std::time::Duration;

    pub(super) fn soup(n: usize, seed: u64) -> Vec<[Vec3; 3]> {
        let mut s = seed;
        let mut r = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 40) as f32) / (1u64 << 24) as f32
        };
        (0..n)
            .map(|_| {
                let c = Vec3::new(r(), r(), r()) * 10.0;
                [c, c + Vec3::new(r(), r(), r()), c + Vec3::new(r(), r(), r())]
            })
            .collect()
    }

    pub(super) fn build(tris: &[[Vec3; 3]], quantised: bool) -> Bvh8 {
        let input: Vec<Triangle> =
            tris.iter().map(|t| Triangle { v0: t[0].into(), v1: t[1].into(), v2: t[2].into() }).collect();
        let b2 = build_bvh2_from_tris(&input, BvhBuildParams::very_fast_build(), &mut Duration::default());
        let mut bvh = Bvh8::from_bvh2(&b2, tris).unwrap();
        bvh.quantise(quantised);
        bvh
    }

    /// Closest hit by testing every triangle with the scalar pack arithmetic.
    fn brute(tris: &[[Vec3; 3]], o: Vec3, d: Vec3, tmax: f32) -> Option<RawHit> {
        let ray = Ray8::new(o, d);
        let mut best: Option<RawHit> = None;
        for (i, _) in tris.iter().enumerate() {
            let p = pack(tris, &[i as u32]);
            if let Some(h) = tri4_closest_scalar(&p, &ray, best.map_or(tmax, |b| b.0)) {
                best = Some(h);
            }
        }
        best
    }

    fn check_against_brute_force(bvh: &Bvh8, tris: &[[Vec3; 3]], seed: u64) {
        let mut hits = 0;
        for r in soup(2000, seed) {
            let o = r[0] * 1.5 - Vec3::splat(2.0);
            let d = (r[1] - r[0] + Vec3::new(0.3, -0.2, 0.1)).normalize();
            let want = brute(tris, o, d, 1e30);
            let got = bvh.intersect(o, d, 1e30);
            assert_eq!(want.map(|h| (h.0, h.1)), got.map(|h| (h.0, h.1)), "ray {o} {d}");
            match want {
                Some(h) => {
                    hits += 1;
                    assert!(bvh.occluded(o, d, h.0));
                    assert!(!bvh.occluded(o, d, h.0 * 0.999));
                }
                None => assert!(!bvh.occluded(o, d, 1e30)),
            }
        }
        assert!(hits > 200, "{hits}");
    }

    #[test]
    fn traversal_finds_the_brute_force_hit_before_and_after_a_refit() {
        let tris = soup(3000, 7);
        // Both kernel sets: the portable one explicitly, and whatever this CPU runs.
        for (quantised, portable) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut bvh = build(&tris, quantised);
            if portable {
                bvh.isa = Isa::Portable;
            }
            check_against_brute_force(&bvh, &tris, 11);
            let moved: Vec<[Vec3; 3]> =
                tris.iter().map(|t| [t[0] * 0.9 + Vec3::new(0.4, 0.1, -0.3), t[1] * 1.1, t[2] + Vec3::Y]).collect();
            bvh.refit(&moved);
            assert_eq!(bvh.qnodes.is_empty(), !quantised);
            check_against_brute_force(&bvh, &moved, 13);
        }
    }

    /// Every instruction set the CPU has, whatever the process's level cap.
    fn every_isa() -> Vec<Isa> {
        let mut all = vec![Isa::Portable];
        #[cfg(target_arch = "x86_64")]
        if let Some(k) = Avx2::detect_cpu() {
            all.push(Isa::Avx2(k));
            if crate::simd::cpu_level() >= crate::simd::Level::Avx512 {
                all.push(Isa::Avx512(k));
            } else {
                eprintln!("the AVX-512 traversal is not compared: this CPU has no AVX-512");
            }
        }
        all
    }

    #[test]
    fn every_instruction_set_traces_the_same_bits() {
        let tris = soup(3000, 19);
        for quantised in [false, true] {
            let mut bvh = build(&tris, quantised);
            let mut runs = Vec::new();
            for isa in every_isa() {
                bvh.isa = isa;
                let mut bits = Vec::new();
                for (i, r) in soup(1500, 23).into_iter().enumerate() {
                    let o = r[0] * 1.5 - Vec3::splat(2.0);
                    let d = (r[1] - r[0] + Vec3::new(0.3, -0.2, 0.1)).normalize();
                    let h = bvh.intersect(o, d, 1e30);
                    bits.push(h.map_or([u32::MAX; 4], |h| [h.0.to_bits(), h.1, h.2.to_bits(), h.3.to_bits()]));
                    let t = [1e30, 0.5, 2.0, h.map_or(1.0, |h| h.0)][i % 4];
                    bits.push([u32::from(bvh.occluded(o, d, t)), 0, 0, 0]);
                }
                // Packets: eight rays from one small patch, nearly parallel.
                for r in soup(150, 29) {
                    let o: [Vec3; 8] =
                        std::array::from_fn(|j| r[0] * 1.5 - Vec3::splat(2.0) + r[1] * (j as f32 * 1e-3));
                    let d: [Vec3; 8] = std::array::from_fn(|j| (r[2] - r[0] + r[1] * (j as f32 * 1e-2)).normalize());
                    for h in bvh.intersect8(&o, &d, 1e30) {
                        bits.push(h.map_or([u32::MAX; 4], |h| [h.0.to_bits(), h.1, h.2.to_bits(), h.3.to_bits()]));
                    }
                    bits.push([bvh.occluded8(&o, &d, &[2.0; 8], 0xFF), 0, 0, 0]);
                }
                runs.push(bits);
            }
            assert!(runs.windows(2).all(|w| w[0] == w[1]), "the instruction sets disagree");
        }
    }

    #[test]
    fn quantised_boxes_contain_the_float_ones() {
        let bvh = build(&soup(2000, 17), false);
        for n in &bvh.nodes {
            let q = QNode::from_node(n);
            for s in (0..8).filter(|&s| n.child[s] != EMPTY) {
                for a in 0..3 {
                    let lo = q.lo[a] + q.q[2 * a][s] as f32 * q.scale[a];
                    let hi = q.lo[a] + q.q[2 * a + 1][s] as f32 * q.scale[a];
                    assert!(lo <= n.bounds[2 * a][s] && hi >= n.bounds[2 * a + 1][s]);
                    // Loose by at most two grid steps a side.
                    assert!(hi - lo <= n.bounds[2 * a + 1][s] - n.bounds[2 * a][s] + 4.0 * q.scale[a]);
                }
            }
        }
    }

    #[test]
    fn flat_geometry_and_axis_parallel_rays() {
        // A floor of 2 x 40 x 40 triangles in z = 0 (zero extent on z, as Cornell box walls).
        let mut tris = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let p = Vec3::new(i as f32, j as f32, 0.0);
                tris.push([p, p + Vec3::X, p + Vec3::Y]);
                tris.push([p + Vec3::X, p + Vec3::X + Vec3::Y, p + Vec3::Y]);
            }
        }
        for quantised in [false, true] {
            let bvh = build(&tris, quantised);
            // k = 77 starts exactly on x = 15, the face between two leaves' boxes.
            for k in 0..200 {
                let o = Vec3::new(0.37 + k as f32 * 0.19, 0.11 + k as f32 * 0.173, 2.0);
                let h = bvh.intersect(o, Vec3::NEG_Z, f32::INFINITY).expect("straight down hits the floor");
                assert_eq!(h.0, 2.0);
                // The brute-force triangle, or (rays on a shared edge hit both: the edge
                // tolerance) the other one, at the same t, with the point on its edge.
                let b = brute(&tris, o, Vec3::NEG_Z, f32::INFINITY).expect("brute force hits");
                if h.1 != b.1 {
                    assert_eq!(h.0, b.0);
                    assert!(h.2.min(h.3).min(1.0 - h.2 - h.3) > -1e-5, "hit {h:?} is off its triangle");
                }
                assert!(bvh.intersect(o, Vec3::Z, f32::INFINITY).is_none());
                // Parallel to the floor, above it: nothing.
                assert!(bvh.intersect(o, Vec3::X, f32::INFINITY).is_none());
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn simd_kernels_equal_the_scalar_ones() {
        let Some(k) = Avx2::detect_cpu() else {
            eprintln!("simd_kernels_equal_the_scalar_ones: skipped, this CPU has no AVX2 + FMA");
            return;
        };
        let tris = soup(400, 3);
        let bvh = build(&tris, true);
        for r in soup(300, 5) {
            let o = r[0] - Vec3::splat(1.0);
            let d = (r[1] - r[0] + Vec3::new(0.01, 0.0, -0.02)).normalize();
            let ray = Ray8::new(o, d);
            for n in &bvh.nodes {
                let (mut a, mut b) = ([0f32; 8], [0f32; 8]);
                assert_eq!(k.node_hits(n, &ray, 1e30, &mut a), node_hits_scalar(n, &ray, 1e30, &mut b));
                assert_eq!(a, b);
            }
            for n in &bvh.qnodes {
                let (mut a, mut b) = ([0f32; 8], [0f32; 8]);
                assert_eq!(k.qnode_hits(n, &ray, 1e30, &mut a), qnode_hits_scalar(n, &ray, 1e30, &mut b));
                assert_eq!(a, b);
            }
            for p in &bvh.packs {
                let a = k.tri4_closest(p, &ray, 1e30).map(|h| (h.0.to_bits(), h.1));
                let b = tri4_closest_scalar(p, &ray, 1e30).map(|h| (h.0.to_bits(), h.1));
                assert_eq!(a, b);
            }
        }
    }

    #[test]
    fn a_motion_tree_finds_the_brute_force_hit_at_every_time() {
        // Three steps of a soup whose triangles move and deform; at random times the tree's
        // hit must be the brute-force hit among the triangles interpolated to that time.
        let s0 = soup(1500, 21);
        let s1: Vec<[Vec3; 3]> = s0.iter().map(|t| t.map(|v| v + Vec3::new(1.5, -0.4, 0.3))).collect();
        let s2: Vec<[Vec3; 3]> = s0.iter().map(|t| [t[0] + Vec3::new(0.2, 2.0, -1.0), t[1] * 1.05, t[2]]).collect();
        let steps = vec![s0, s1, s2];
        let tree = MotionBvh8::new(&steps, None).expect("a small tree");
        let mut state = 5u64;
        let mut hits = 0;
        for r in soup(1500, 23) {
            state = crate::render::sampler::mix64(state);
            let time = (state >> 40) as f32 / (1u64 << 24) as f32;
            let (k, f) = if time < 0.5 { (0, time * 2.0) } else { (1, time * 2.0 - 1.0) };
            let at: Vec<[Vec3; 3]> =
                steps[k].iter().zip(&steps[k + 1]).map(|(a, b)| [0, 1, 2].map(|j| a[j] + f * (b[j] - a[j]))).collect();
            let o = r[0] * 1.5 - Vec3::splat(2.0);
            let d = (r[1] - r[0] + Vec3::new(0.3, -0.2, 0.1)).normalize();
            let want = brute(&at, o, d, 1e30);
            let got = tree.intersect(o, d, 1e30, time);
            assert_eq!(want.map(|h| h.1), got.map(|h| h.1), "ray {o} {d} at {time}");
            if let (Some(w), Some(g)) = (want, got) {
                hits += 1;
                assert!((w.0 - g.0).abs() <= 1e-4 * w.0.max(1.0));
                assert!(tree.occluded(o, d, w.0 * 1.001, time));
                assert!(!tree.occluded(o, d, w.0 * 0.999, time));
            } else {
                assert!(!tree.occluded(o, d, 1e30, time));
            }
        }
        assert!(hits > 150, "{hits}");
    }

    #[test]
    fn a_motion_tree_follows_rigid_arcs() {
        // A soup turning 100 degrees about a tilted axis through (5, 5, 5) while sliding, in
        // one segment: at random times the tree's hit must be the brute-force hit among the
        // triangles turned exactly to that time (their straight-line boxes would miss many).
        let s0 = soup(1200, 31);
        let (axis, centre) = (glam::DVec3::new(0.3, 1.0, 0.2).normalize(), glam::DVec3::splat(5.0));
        let slide = glam::DVec3::new(0.5, 0.0, -0.3);
        // An animated transform as pbrt interpolates one: translation lerped, rotation
        // slerped (the soup is given about its own origin, `centre` in the world).
        let m = |f: f64| {
            glam::DMat4::from_translation(centre + slide * f)
                * glam::DMat4::from_axis_angle(axis, (100.0 * f).to_radians())
        };
        let at = |f: f64| -> Vec<[Vec3; 3]> {
            s0.iter().map(|t| t.map(|v| m(f).transform_point3(v.as_dvec3() - centre).as_vec3())).collect()
        };
        let steps = vec![at(0.0), at(1.0)];
        let seg = ArcSegment::new(&m(0.0), &m(1.0)).expect("rigid");
        let r = steps[0].iter().flatten().map(|v| (*v - seg.t0).length()).fold(0.0f32, f32::max);
        let pad = r * (1.0 - (seg.turns * std::f32::consts::PI).cos()) * 1.001;
        let pads = vec![vec![pad; s0.len()]; 2];
        let arc_of = vec![0u32; s0.len()];
        let arcing = Arcing { arc_of: &arc_of, arcs: vec![vec![seg]], pads: &pads };
        let tree = MotionBvh8::new(&steps, Some(arcing)).expect("a small tree");
        let mut state = 9u64;
        let mut hits = 0;
        for r in soup(1500, 37) {
            state = crate::render::sampler::mix64(state);
            let time = (state >> 40) as f32 / (1u64 << 24) as f32;
            let exact = at(time as f64);
            let o = r[0] * 1.5 - Vec3::splat(2.0);
            let d = (r[1] - r[0] + Vec3::new(0.3, -0.2, 0.1)).normalize();
            let want = brute(&exact, o, d, 1e30);
            let got = tree.intersect(o, d, 1e30, time);
            assert_eq!(want.map(|h| h.1), got.map(|h| h.1), "ray {o} {d} at {time}");
            if let (Some(w), Some(g)) = (want, got) {
                hits += 1;
                assert!((w.0 - g.0).abs() <= 1e-3 * w.0.max(1.0), "{} vs {}", w.0, g.0);
            }
        }
        assert!(hits > 150, "{hits}");
    }

    #[test]
    fn a_single_triangle_and_axis_parallel_rays() {
        let tri = [[Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0)]];
        let bvh = build(&tri, false);
        let h = bvh.intersect(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -1.0), f32::INFINITY).unwrap();
        assert_eq!(h.1, 0);
        assert!((h.0 - 1.0).abs() < 1e-6 && (h.2 - 0.2).abs() < 1e-6 && (h.3 - 0.3).abs() < 1e-6, "{h:?}");
        assert!(bvh.intersect(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, 1.0), f32::INFINITY).is_none());
        assert!(bvh.occluded(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -1.0), 1.0));
        assert!(!bvh.occluded(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -1.0), 0.99));
    }
}
