//! Eight rays traced together (a pixel's camera rays): where every axis's direction has one
//! sign across the rays, a node is tested once for the packet against the bounds of its rays
//! (`Span`) and each child is entered when any ray may enter it, the nearest first; a leaf's
//! triangles are tested one at a time against all eight rays, in AVX2 lanes. Rays that start
//! together and point nearly the same way meet nearly the same nodes, so a packet pays the
//! traversal's node tests, sorting and branches once for eight rays, and its triangle tests
//! fill eight lanes where a single ray's fill four. A packet whose directions differ in sign on
//! some axis is traced ray by ray (its span would bound nothing, and per-ray node tests in a
//! packet cost more than single rays on incoherent rays).
//!
//! Each ray's hit is, but for two rare cases, the one its single-ray traversal finds: every
//! triangle test is its own Möller-Trumbore arithmetic, operation for operation, so a triangle
//! gives a ray the same t and barycentrics either way, and the span test enters every box the
//! ray's own test enters. A packet only tests more triangles (those another ray needed), and
//! any of them that a ray hits is a real hit. The two cases: an exact tie in t between two
//! triangles (a ray through a shared edge) may go to the other triangle, at the same t; and a
//! ray that grazes a box its own test just rejects may be given a hit the triangle test's edge
//! tolerance (`EDGE_EPSILON`, a millionth of the triangle) finds just outside that box. Both
//! results are within the tests' tolerances; which one a ray gets depends only on the packet,
//! so renders stay deterministic.

use std::mem::MaybeUninit;

use glam::Vec3;

use super::kernels::Kernels;
use super::layout::*;
use super::traverse::{WideNode, descend, pop_before, prefetch_child, read};
use super::{Bvh8, Isa, RawHit};

/// The packet: the origins and directions across the rays, and their bounds.
pub(super) struct Packet8 {
    pub(super) o: [[f32; 8]; 3],
    pub(super) d: [[f32; 8]; 3],
    /// Each ray's `Ray8::rdir` (the reciprocals its single-ray test uses).
    pub(super) rdir: [[f32; 8]; 3],
    pub(super) span: Span,
}

/// Bounds of the packet's rays where every axis's direction has one sign across them. A ray's
/// slab distance to a plane at b is (b − o)/d, which for the packet's o in [ol, oh] and 1/d in
/// [rl, rh] lies between the products at the ends of those ranges. The single-ray test
/// computes it as fmsub(b, 1/d, o/d), whose roundings differ from the products' by at most a
/// few units of 2^-24 (|b| + |o|) |1/d|; `margin` (2^-20 (E + max |o|) max |1/d|, E the
/// tree's largest coordinate) widens the bounds past both, so that every child box a ray's own
/// test enters, the span test enters too. (Bounding b/d and o/d apart would need no margin
/// but is useless for a ray nearly parallel to an axis plane, where both are large and
/// their difference small.)
pub(super) struct Span {
    /// Per axis, the least and greatest 1/d.
    pub(super) rdir: [[f32; 2]; 3],
    /// The origin that gives the least distance to a near plane: the largest where 1/d > 0.
    pub(super) o_near: [f32; 3],
    /// The origin that gives the greatest distance to a far plane.
    pub(super) o_far: [f32; 3],
    pub(super) margin: [f32; 3],
    /// The near plane's row in Node::bounds, shared by the rays.
    pub(super) near: [usize; 3],
}

impl Packet8 {
    /// `extent`: the largest absolute coordinate of the tree's boxes. `None` where some axis's
    /// directions differ in sign.
    pub(super) fn new(o: &[Vec3; 8], d: &[Vec3; 8], extent: f32) -> Option<Packet8> {
        let o3: [[f32; 8]; 3] = [0, 1, 2].map(|k| std::array::from_fn(|r| o[r][k]));
        let d3: [[f32; 8]; 3] = [0, 1, 2].map(|k| std::array::from_fn(|r| d[r][k]));
        let rdir: [[f32; 8]; 3] = d3.map(|row| row.map(Ray8::inverse));
        let negative = |k: usize| rdir[k][0] < 0.0;
        if !(0..3).all(|k| rdir[k].iter().all(|&x| (x < 0.0) == negative(k))) {
            return None;
        }
        let lo = |v: &[f32; 8]| v.iter().fold(f32::INFINITY, |a, &b| a.min(b));
        let hi = |v: &[f32; 8]| v.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
        let bounds = [0, 1, 2].map(|k| [lo(&rdir[k]), hi(&rdir[k]), lo(&o3[k]), hi(&o3[k])]);
        Some(Packet8 { o: o3, d: d3, rdir, span: Span::new(bounds, [0, 1, 2].map(negative), extent) })
    }

    /// `new` in AVX2 registers, the same bits: the rays' components transposed by permutes
    /// and blends, the 24 reciprocals in three divisions, the bounds by horizontal min and
    /// max, where the scalar set-up moves the components through the stack; a packet with a
    /// NaN component takes `new` (whose `min` and `max` skip NaNs where the instructions
    /// would not).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn new_avx2(o: &[Vec3; 8], d: &[Vec3; 8], extent: f32) -> Option<Packet8> {
        use std::arch::x86_64::*;
        // Component k of the eight rays: lane l is float 3l + k of the 24, in register
        // (3l + k) / 8 at place (3l + k) % 8.
        #[target_feature(enable = "avx2")]
        #[inline]
        fn component<const B1: i32, const B2: i32>(m: &[__m256; 3], k: i32) -> __m256 {
            let idx = _mm256_setr_epi32(k, 3 + k, 6 + k, 9 + k, 12 + k, 15 + k, 18 + k, 21 + k);
            let idx = _mm256_and_si256(idx, _mm256_set1_epi32(7));
            let p = m.map(|r| _mm256_permutevar8x32_ps(r, idx));
            _mm256_blend_ps::<B2>(_mm256_blend_ps::<B1>(p[0], p[1]), p[2])
        }
        #[target_feature(enable = "avx2")]
        #[inline]
        fn transpose(v: &[Vec3; 8]) -> [__m256; 3] {
            let f = v.as_ptr() as *const f32;
            // SAFETY: [Vec3; 8] is 24 contiguous f32s (glam's Vec3 is three f32s, repr(C)):
            // three unaligned 8-float loads cover it.
            let m = unsafe { [_mm256_loadu_ps(f), _mm256_loadu_ps(f.add(8)), _mm256_loadu_ps(f.add(16))] };
            // Which lanes come from the second and the third register, per component.
            [component::<0x38, 0xC0>(&m, 0), component::<0x18, 0xE0>(&m, 1), component::<0x1C, 0xE0>(&m, 2)]
        }
        let (ov, dv) = (transpose(o), transpose(d));
        const BIG: f32 = (1u128 << 100) as f32;
        let sign = _mm256_set1_ps(-0.0);
        let rv = dv.map(|x| {
            let tiny = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_andnot_ps(sign, x), _mm256_set1_ps(1.0 / BIG));
            let big = _mm256_or_ps(_mm256_and_ps(x, sign), _mm256_set1_ps(BIG));
            _mm256_blendv_ps(_mm256_div_ps(_mm256_set1_ps(1.0), x), big, tiny)
        });
        let nan = |v: &[__m256; 3]| v.iter().any(|&x| _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_UNORD_Q>(x, x)) != 0);
        if nan(&ov) || nan(&rv) {
            return Packet8::new(o, d, extent);
        }
        let mut negative = [false; 3];
        for k in 0..3 {
            match _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(rv[k], _mm256_setzero_ps())) {
                0 => {}
                0xFF => negative[k] = true,
                _ => return None,
            }
        }
        // The least and greatest lane, in every lane.
        let fold = |v: __m256, f: unsafe fn(__m256, __m256) -> __m256| {
            // SAFETY: `f` is `_mm256_min_ps` or `_mm256_max_ps`, which this function's AVX2
            // allows.
            unsafe {
                let v = f(v, _mm256_permute2f128_ps::<1>(v, v));
                let v = f(v, _mm256_permute_ps::<0b0100_1110>(v));
                _mm256_cvtss_f32(f(v, _mm256_permute_ps::<0b1011_0001>(v)))
            }
        };
        let mut o3 = [[0f32; 8]; 3];
        let mut d3 = [[0f32; 8]; 3];
        let mut r3 = [[0f32; 8]; 3];
        for k in 0..3 {
            // SAFETY: each row is 8 f32s, the 32 bytes an unaligned store writes.
            unsafe {
                _mm256_storeu_ps(o3[k].as_mut_ptr(), ov[k]);
                _mm256_storeu_ps(d3[k].as_mut_ptr(), dv[k]);
                _mm256_storeu_ps(r3[k].as_mut_ptr(), rv[k]);
            }
        }
        let bounds = [0, 1, 2].map(|k| {
            let (min, max) = (_mm256_min_ps, _mm256_max_ps);
            [fold(rv[k], min), fold(rv[k], max), fold(ov[k], min), fold(ov[k], max)]
        });
        Some(Packet8 { o: o3, d: d3, rdir: r3, span: Span::new(bounds, negative, extent) })
    }
}

impl Span {
    /// The span from each axis's least and greatest 1/d and origin (`[rl, rh, ol, oh]`) and
    /// the sign its directions share.
    #[inline(always)]
    fn new(bounds: [[f32; 4]; 3], negative: [bool; 3], extent: f32) -> Span {
        let axis = |k: usize| {
            let [rl, rh, ol, oh] = bounds[k];
            let (o_near, o_far) = if negative[k] { (ol, oh) } else { (oh, ol) };
            let margin = (extent + ol.abs().max(oh.abs())) * rl.abs().max(rh.abs()) * (1.0 / (1 << 20) as f32);
            ([rl, rh], o_near, o_far, margin)
        };
        let a = [axis(0), axis(1), axis(2)];
        Span {
            rdir: a.map(|x| x.0),
            o_near: a.map(|x| x.1),
            o_far: a.map(|x| x.2),
            margin: a.map(|x| x.3),
            near: [0, 1, 2].map(|k| 2 * k + usize::from(negative[k])),
        }
    }
}

/// The least distance over the packet to a near plane at b, and the greatest to a far one.
#[inline(always)]
pub(super) fn span_near(b: f32, s: &Span, k: usize) -> f32 {
    let x = b - s.o_near[k];
    (x * s.rdir[k][0]).min(x * s.rdir[k][1]) - s.margin[k]
}

#[inline(always)]
pub(super) fn span_far(b: f32, s: &Span, k: usize) -> f32 {
    let x = b - s.o_far[k];
    (x * s.rdir[k][0]).max(x * s.rdir[k][1]) + s.margin[k]
}

/// The portable span test: lanes that some ray of the packet may enter (every lane a ray
/// enters, perhaps more), and a lower bound of their entry distances. `plane(row, lane)` is a
/// child's bound.
#[inline(always)]
pub(super) fn span_scalar(plane: impl Fn(usize, usize) -> f32, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
    let mut mask = 0;
    for (c, t) in dist.iter_mut().enumerate() {
        let (mut near, mut far) = (0.0f32, tmax);
        for k in 0..3 {
            near = near.max(span_near(plane(s.near[k], c), s, k));
            far = far.min(span_far(plane(s.near[k] ^ 1, c), s, k));
        }
        *t = near;
        if near <= far {
            mask |= 1 << c;
        }
    }
    mask
}

#[inline(always)]
pub(super) fn node_span_scalar(node: &Node, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
    span_scalar(|row, c| node.bounds[row][c], s, tmax, dist)
}

/// A quantised node's planes dequantised (lo + q step; the margin covers the rounding).
#[inline(always)]
pub(super) fn qnode_span_scalar(node: &QNode, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
    span_scalar(|row, c| (node.q[row][c] as f32).mul_add(node.scale[row / 2], node.lo[row / 2]), s, tmax, dist)
}

/// Each ray's nearest hit so far: `t` starts at the ray's tmax.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
pub(super) struct Best8 {
    pub(super) t: [f32; 8],
    pub(super) u: [f32; 8],
    pub(super) v: [f32; 8],
    /// `u32::MAX`: no hit yet.
    pub(super) id: [u32; 8],
}

impl Best8 {
    fn new(tmax: [f32; 8]) -> Best8 {
        Best8 { t: tmax, u: [0.0; 8], v: [0.0; 8], id: [u32::MAX; 8] }
    }

    fn hit(&self, r: usize) -> Option<RawHit> {
        (self.id[r] != u32::MAX).then(|| (self.t[r], self.id[r], self.u[r], self.v[r]))
    }
}

/// The portable packet kernel: each ray through the single-ray kernel.
#[inline(always)]
pub(super) fn tri4_closest8_by_ray<K: Kernels>(k: K, pack: &Tri4, p: &Packet8, best: &mut Best8) {
    for r in 0..8 {
        let ray = Ray8::new(Vec3::new(p.o[0][r], p.o[1][r], p.o[2][r]), Vec3::new(p.d[0][r], p.d[1][r], p.d[2][r]));
        if let Some((t, id, u, v)) = k.tri4_closest(pack, &ray, best.t[r]) {
            (best.t[r], best.id[r], best.u[r], best.v[r]) = (t, id, u, v);
        }
    }
}

impl Bvh8 {
    /// Each ray's closest hit with t in [0, tmax), as `intersect` finds it (see the module
    /// comment for the two rare exceptions).
    pub fn intersect8(&self, o: &[Vec3; 8], d: &[Vec3; 8], tmax: f32) -> [Option<RawHit>; 8] {
        // (The set-up is its own AVX2 function: compiled into the traversal, the scalar
        // set-up's reciprocals were vectorised worse.)
        let p = match self.isa {
            // SAFETY: the token proves the CPU has AVX2.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(_) | Isa::Avx512(_) => unsafe { Packet8::new_avx2(o, d, self.extent) },
            Isa::Portable => Packet8::new(o, d, self.extent),
        };
        let Some(p) = p else {
            return std::array::from_fn(|r| self.intersect(o[r], d[r], tmax));
        };
        let mut best = Best8::new([tmax; 8]);
        self.run(&p, &mut best);
        std::array::from_fn(|r| best.hit(r))
    }

    /// The traversal for the kernels this tree chose.
    #[inline]
    fn run(&self, p: &Packet8, best: &mut Best8) {
        match self.isa {
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(k) => unsafe { self.run_avx2(k, p, best) },
            // SAFETY: `Isa::Avx512` is made only where the CPU has AVX-512 (F, VL, BW, DQ).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512(k) => unsafe { self.run_avx512(k, p, best) },
            Isa::Portable => self.run_with(super::kernels::Portable, p, best),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_avx2(&self, k: super::kernels::Avx2, p: &Packet8, best: &mut Best8) {
        self.run_with(k, p, best)
    }

    /// `run_avx2` compiled for AVX-512 (`Isa::Avx512`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
    fn run_avx512(&self, k: super::kernels::Avx2, p: &Packet8, best: &mut Best8) {
        self.run_with(k, p, best)
    }

    #[inline(always)]
    fn run_with<K: Kernels>(&self, k: K, p: &Packet8, best: &mut Best8) {
        let n = self.depth * 7 + 1;
        let (nodes, qnodes, packs) = (&*self.nodes, &*self.qnodes, &*self.packs);
        match (qnodes.is_empty(), n <= STACK) {
            (true, true) => closest8(k, nodes, packs, p, best, &mut [const { MaybeUninit::uninit() }; STACK]),
            (false, true) => closest8(k, qnodes, packs, p, best, &mut [const { MaybeUninit::uninit() }; STACK]),
            (true, false) => closest8(k, nodes, packs, p, best, &mut vec![MaybeUninit::uninit(); n]),
            (false, false) => closest8(k, qnodes, packs, p, best, &mut vec![MaybeUninit::uninit(); n]),
        }
    }
}

impl Bvh8 {
    /// Which rays `active` of eight are blocked at t in [0, tmax[r]]: bit r exactly as
    /// `occluded(o[r], d[r], tmax[r])` answers (unlike `intersect8`, with no exception).
    /// Rays that share their directions' signs go as a packet: the span test picks the
    /// children some ray may enter, and of those each ray enters what its own box test enters
    /// (`Kernels::node_rays`, the single-ray arithmetic lane by lane), so a ray tests a
    /// triangle only where its own traversal would. An any-hit answer does not depend on
    /// the order leaves are met in, so the result is the single ray's, bit for bit.
    pub fn occluded8(&self, o: &[Vec3; 8], d: &[Vec3; 8], tmax: &[f32; 8], active: u32) -> u32 {
        let each = || {
            let mut m = 0;
            for r in (0..8).filter(|r| active >> r & 1 != 0) {
                m |= u32::from(self.occluded(o[r], d[r], tmax[r])) << r;
            }
            m
        };
        // (A ray with a NaN or infinite component goes alone: its own slab test ignores a NaN
        // axis, which the packet's span would not.)
        let finite = (0..8).all(|r| active >> r & 1 == 0 || (o[r].is_finite() && d[r].is_finite()));
        if active.count_ones() < 2 || !finite {
            return each();
        }
        // Idle lanes repeat the first active ray (their answers are dropped), so that they do
        // not widen the packet's span.
        let f = active.trailing_zeros() as usize;
        let (o2, d2) = (
            std::array::from_fn(|r| if active >> r & 1 != 0 { o[r] } else { o[f] }),
            std::array::from_fn(|r| if active >> r & 1 != 0 { d[r] } else { d[f] }),
        );
        let p = match self.isa {
            // SAFETY: the token proves the CPU has AVX2.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(_) | Isa::Avx512(_) => unsafe { Packet8::new_avx2(&o2, &d2, self.extent) },
            Isa::Portable => Packet8::new(&o2, &d2, self.extent),
        };
        let Some(p) = p else { return each() };
        // As `occluded`: t == tmax blocks.
        let tmax = tmax.map(f32::next_up);
        match self.isa {
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(k) => unsafe { self.any8_avx2(k, &p, &tmax, active) },
            // SAFETY: `Isa::Avx512` is made only where the CPU has AVX-512 (F, VL, BW, DQ).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512(k) => unsafe { self.any8_avx512(k, &p, &tmax, active) },
            Isa::Portable => self.any8_with(super::kernels::Portable, &p, &tmax, active),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn any8_avx2(&self, k: super::kernels::Avx2, p: &Packet8, tmax: &[f32; 8], active: u32) -> u32 {
        self.any8_with(k, p, tmax, active)
    }

    /// `any8_avx2` compiled for AVX-512 (`Isa::Avx512`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
    fn any8_avx512(&self, k: super::kernels::Avx2, p: &Packet8, tmax: &[f32; 8], active: u32) -> u32 {
        self.any8_with(k, p, tmax, active)
    }

    #[inline(always)]
    fn any8_with<K: Kernels>(&self, k: K, p: &Packet8, tmax: &[f32; 8], active: u32) -> u32 {
        let n = self.depth * 7 + 1;
        let (nodes, qnodes, packs) = (&*self.nodes, &*self.qnodes, &*self.packs);
        let stack = &mut [const { MaybeUninit::uninit() }; STACK];
        match (qnodes.is_empty(), n <= STACK) {
            (true, true) => any8(k, nodes, packs, p, tmax, active, stack),
            (false, true) => any8(k, qnodes, packs, p, tmax, active, stack),
            (true, false) => any8(k, nodes, packs, p, tmax, active, &mut vec![MaybeUninit::uninit(); n]),
            (false, false) => any8(k, qnodes, packs, p, tmax, active, &mut vec![MaybeUninit::uninit(); n]),
        }
    }
}

/// The blocked rays among `active`: each stack entry carries the rays that entered its node.
#[inline(always)]
fn any8<K: Kernels, N: WideNode>(
    k: K,
    nodes: &[N],
    packs: &[Tri4],
    p: &Packet8,
    tmax: &[f32; 8],
    active: u32,
    stack: &mut [MaybeUninit<(u32, u32)>],
) -> u32 {
    // Each ray's o × rdir, as `Ray8::new` computes it.
    let org: [[f32; 8]; 3] = std::array::from_fn(|k| std::array::from_fn(|r| p.o[k][r] * p.rdir[k][r]));
    let far = (0..8).filter(|r| active >> r & 1 != 0).fold(f32::NEG_INFINITY, |a, r| a.max(tmax[r]));
    let (mut live, mut blocked) = (active, 0u32);
    let (mut sp, mut cur, mut rays) = (0usize, 0u32, active);
    loop {
        if cur & LEAF == 0 {
            let node = &nodes[cur as usize];
            let mut tn = [0f32; 8];
            let mut m = node.hits_span(k, &p.span, far, &mut tn);
            while m != 0 {
                let c = m.trailing_zeros() as usize;
                m &= m - 1;
                let entered = node.rays(k, c, p, &org, tmax) & rays;
                if entered != 0 {
                    prefetch_child(nodes, packs, node.child(c));
                    stack[sp].write((node.child(c), entered));
                    sp += 1;
                }
            }
        } else {
            // Rays that did not enter the leaf get a tmax no hit is below.
            let mut best = Best8::new(std::array::from_fn(|r| if rays >> r & 1 != 0 { tmax[r] } else { -1.0 }));
            let (first, count) = leaf_range(cur);
            for pack in &packs[first..first + count] {
                k.tri4_closest8(pack, p, &mut best);
            }
            let hit = (0..8).fold(0u32, |m, r| m | u32::from(best.id[r] != u32::MAX) << r) & rays;
            blocked |= hit;
            live &= !hit;
            if live == 0 {
                return blocked;
            }
        }
        loop {
            if sp == 0 {
                return blocked;
            }
            sp -= 1;
            // SAFETY: sp < the count of pushed (written) slots.
            let (c, r) = unsafe { read(stack, sp) };
            if r & live != 0 {
                (cur, rays) = (c, r & live);
                break;
            }
        }
    }
}

/// The largest of the rays' current tmax: an entry at or beyond it is no ray's to visit.
#[inline(always)]
fn widest(best: &Best8) -> f32 {
    best.t.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b))
}

/// Each ray's closest hit, lowering its `best`.
#[inline(always)]
fn closest8<K: Kernels, N: WideNode>(
    k: K,
    nodes: &[N],
    packs: &[Tri4],
    p: &Packet8,
    best: &mut Best8,
    stack: &mut [MaybeUninit<(u32, f32)>],
) {
    let mut sp = 0usize;
    let mut cur = 0u32;
    let mut far = widest(best);
    loop {
        if cur & LEAF == 0 {
            let node = &nodes[cur as usize];
            let mut tn = [0f32; 8];
            let m = node.hits_span(k, &p.span, far, &mut tn);
            if let Some(c) = descend(stack, &mut sp, m, &tn, |s| node.child(s), |c| prefetch_child(nodes, packs, c)) {
                cur = c;
                continue;
            }
        } else {
            let (first, count) = leaf_range(cur);
            for pack in &packs[first..first + count] {
                k.tri4_closest8(pack, p, best);
            }
            far = widest(best);
        }
        match pop_before(stack, &mut sp, far) {
            Some(c) => cur = c,
            None => return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::kernels::*;
    use super::super::tests::{build, soup};
    use super::*;
    use crate::render::sampler::mix64;

    /// Uniform numbers in [0, 1) from a hash chain.
    fn rng(seed: u64) -> impl FnMut() -> f32 {
        let mut h = seed;
        move || {
            h = mix64(h);
            (h >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// Packets of three kinds: a pinhole's rays through one small patch (one origin, the
    /// directions a pixel apart), rays from nearby origins towards one point (shadow rays to a
    /// point light), and unrelated rays (mixed signs: the per-ray test).
    fn packets(n: usize, seed: u64) -> Vec<([Vec3; 8], [Vec3; 8])> {
        let mut r = rng(seed);
        (0..n)
            .map(|i| {
                let base = Vec3::new(r(), r(), r()) * 14.0 - Vec3::splat(2.0);
                let aim = Vec3::new(r(), r(), r()) * 10.0;
                let spread = [1e-3, 2e-2, 1.0][i % 3];
                let o: [Vec3; 8] = std::array::from_fn(|_| match i % 3 {
                    0 => base,
                    1 => base + Vec3::new(r(), r(), r()) * 0.05,
                    _ => Vec3::new(r(), r(), r()) * 14.0 - Vec3::splat(2.0),
                });
                let d: [Vec3; 8] = std::array::from_fn(|k| {
                    let jitter = Vec3::new(r() - 0.5, r() - 0.5, r() - 0.5) * spread;
                    ((aim - o[k]).normalize() + jitter).normalize()
                });
                (o, d)
            })
            .collect()
    }

    /// Every field of a packet's set-up as bits (None: traced ray by ray).
    fn set_up_bits(p: Option<Packet8>) -> Option<Vec<u32>> {
        p.map(|p| {
            let s = &p.span;
            let f = p.o.iter().chain(&p.d).chain(&p.rdir).flatten().chain(s.rdir.iter().flatten());
            let f = f.chain(&s.o_near).chain(&s.o_far).chain(&s.margin);
            f.map(|x| x.to_bits()).chain(s.near.iter().map(|&n| n as u32)).collect()
        })
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_set_up_is_the_scalar_ones_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("SKIPPED the_avx2_set_up_is_the_scalar_ones_bits: this CPU has no AVX2");
            return;
        }
        let mut cases = packets(900, 71);
        // Axis-parallel rays (zero, negative zero, tiny and huge reciprocals), and NaNs.
        let mut r = rng(73);
        for special in [0.0, -0.0, 1e-31, -1e-31, 1e-20, f32::NAN] {
            for k in 0..3 {
                let (o, mut d) = packets(1, (k * 10) as u64 + 5)[0];
                for ray in d.iter_mut() {
                    ray[k] = if r() < 0.5 { special } else { ray[k] };
                }
                cases.push((o, d));
                let mut o2 = o;
                o2[3][k] = special;
                cases.push((o2, d));
            }
        }
        let (mut spans, mut some) = (0, 0);
        for (o, d) in &cases {
            let scalar = set_up_bits(Packet8::new(o, d, 14.0));
            // SAFETY: the CPU has AVX2 (checked above).
            let simd = set_up_bits(unsafe { Packet8::new_avx2(o, d, 14.0) });
            assert_eq!(scalar, simd, "o {o:?} d {d:?}");
            spans += 1;
            some += usize::from(scalar.is_some());
        }
        assert!(some > spans / 4 && some < spans, "{some} of {spans} packets have a span");
    }

    fn check(bvh: &Bvh8, seed: u64) -> (usize, usize) {
        let (mut hits, mut spans) = (0, 0);
        for (o, d) in packets(600, seed) {
            spans += usize::from(Packet8::new(&o, &d, bvh.extent).is_some());
            for tmax in [f32::INFINITY, 6.0] {
                let got = bvh.intersect8(&o, &d, tmax);
                for r in 0..8 {
                    let want = bvh.intersect(o[r], d[r], tmax);
                    match (want, got[r]) {
                        (Some(w), Some(g)) => {
                            hits += 1;
                            // The same t, bit for bit; another triangle only at an exact tie.
                            assert_eq!(w.0.to_bits(), g.0.to_bits(), "ray {r} of {o:?} {d:?}");
                            if w.1 == g.1 {
                                assert_eq!((w.2.to_bits(), w.3.to_bits()), (g.2.to_bits(), g.3.to_bits()));
                            }
                        }
                        (None, None) => {}
                        (w, g) => panic!("ray {r} of {o:?} {d:?} (tmax {tmax}): single {w:?}, packet {g:?}"),
                    }
                }
            }
        }
        (hits, spans)
    }

    #[test]
    fn a_packet_finds_each_rays_own_hit() {
        let tris = soup(3000, 41);
        for (quantised, portable) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut bvh = build(&tris, quantised);
            if portable {
                bvh.isa = Isa::Portable;
            }
            let (hits, spans) = check(&bvh, 43);
            assert!(hits > 2000, "{hits}");
            // The coherent two kinds of packet (and some of the others) take the span test.
            assert!(spans >= 350, "{spans}");
        }
    }

    #[test]
    fn a_packets_blocked_rays_are_each_rays_own_answer() {
        let tris = soup(3000, 83);
        let mut r = rng(89);
        for (quantised, portable) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut bvh = build(&tris, quantised);
            if portable {
                bvh.isa = Isa::Portable;
            }
            let (mut blocked, mut free, mut packets_formed) = (0, 0, 0);
            for (i, (o, d)) in packets(600, 97).into_iter().enumerate() {
                // Segments of every length (some ending on or just past a surface), some
                // rays idle.
                let tmax: [f32; 8] = std::array::from_fn(|j| match (i + j) % 4 {
                    0 => f32::INFINITY,
                    1 => bvh.intersect(o[j], d[j], f32::INFINITY).map_or(3.0, |h| h.0),
                    _ => r() * 8.0,
                });
                let active = if i % 5 == 0 { (mix64(i as u64) & 0xFF) as u32 } else { 0xFF };
                packets_formed += usize::from(active.count_ones() > 1 && Packet8::new(&o, &d, bvh.extent).is_some());
                let got = bvh.occluded8(&o, &d, &tmax, active);
                assert_eq!(got & !active, 0, "an idle ray was answered");
                for j in (0..8).filter(|j| active >> j & 1 != 0) {
                    let want = bvh.occluded(o[j], d[j], tmax[j]);
                    assert_eq!(got >> j & 1 != 0, want, "ray {j} of {o:?} {d:?} tmax {tmax:?}");
                    (blocked, free) = if want { (blocked + 1, free) } else { (blocked, free + 1) };
                }
            }
            assert!(blocked > 500 && free > 500, "{blocked} blocked, {free} free");
            assert!(packets_formed > 300, "{packets_formed}");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_per_ray_box_test_is_the_scalar_ones() {
        let Some(k) = Avx2::detect_cpu() else {
            eprintln!("the_avx2_per_ray_box_test_is_the_scalar_ones: skipped, this CPU has no AVX2 + FMA");
            return;
        };
        let tris = soup(1500, 101);
        let mut r = rng(103);
        for quantised in [false, true] {
            let bvh = build(&tris, quantised);
            for (o, d) in packets(120, 107) {
                let Some(p) = Packet8::new(&o, &d, bvh.extent) else { continue };
                let org: [[f32; 8]; 3] = std::array::from_fn(|k| std::array::from_fn(|j| p.o[k][j] * p.rdir[k][j]));
                let tmax: [f32; 8] = std::array::from_fn(|_| r() * 12.0);
                for n in bvh.nodes.iter() {
                    each_rays_own_test(k, n, &p, &org, &o, &d, &tmax);
                }
                for n in bvh.qnodes.iter() {
                    each_rays_own_test(k, n, &p, &org, &o, &d, &tmax);
                }
            }
        }
    }

    /// Every child's per-ray test of `n` with AVX2 is the portable one, and bit j of it is
    /// ray j's own test of the child.
    #[cfg(target_arch = "x86_64")]
    fn each_rays_own_test<N: WideNode>(
        k: Avx2,
        n: &N,
        p: &Packet8,
        org: &[[f32; 8]; 3],
        o: &[Vec3; 8],
        d: &[Vec3; 8],
        tmax: &[f32; 8],
    ) {
        for c in 0..8 {
            let want = n.rays(Portable, c, p, org, tmax);
            assert_eq!(n.rays(k, c, p, org, tmax), want);
            for j in 0..8 {
                let mut tn = [0f32; 8];
                let m = n.hits(Portable, &Ray8::new(o[j], d[j]), tmax[j], &mut tn);
                assert_eq!(want >> j & 1, m >> c & 1, "ray {j}, child {c}");
            }
        }
    }

    #[test]
    fn the_span_test_enters_every_box_a_ray_of_the_packet_enters() {
        let tris = soup(2000, 47);
        for quantised in [false, true] {
            let bvh = build(&tris, quantised);
            for (o, d) in packets(300, 53) {
                let Some(p) = Packet8::new(&o, &d, bvh.extent) else { continue };
                let s = &p.span;
                let tmax = 9.0;
                let check = |span_mask: u32, span_dist: &[f32; 8], ray_hits: &dyn Fn(&Ray8, &mut [f32; 8]) -> u32| {
                    for r in 0..8 {
                        let mut tn = [0f32; 8];
                        let m = ray_hits(&Ray8::new(o[r], d[r]), &mut tn);
                        assert_eq!(m & !span_mask, 0, "ray {r} enters a box the span test left out");
                        for c in (0..8).filter(|c| m & (1 << c) != 0) {
                            assert!(span_dist[c] <= tn[c], "the span's entry is past the ray's");
                        }
                    }
                };
                for n in bvh.nodes.iter() {
                    let mut dist = [0f32; 8];
                    let mask = node_span_scalar(n, s, tmax, &mut dist);
                    check(mask, &dist, &|ray, tn| node_hits_scalar(n, ray, tmax, tn));
                    #[cfg(target_arch = "x86_64")]
                    if let Some(k) = Avx2::detect_cpu() {
                        let mut dist2 = [0f32; 8];
                        assert_eq!(k.node_span(n, s, tmax, &mut dist2), mask);
                        assert_eq!(dist, dist2);
                    }
                }
                for n in bvh.qnodes.iter() {
                    let mut dist = [0f32; 8];
                    let mask = qnode_span_scalar(n, s, tmax, &mut dist);
                    check(mask, &dist, &|ray, tn| qnode_hits_scalar(n, ray, tmax, tn));
                    #[cfg(target_arch = "x86_64")]
                    if let Some(k) = Avx2::detect_cpu() {
                        let mut dist2 = [0f32; 8];
                        assert_eq!(k.qnode_span(n, s, tmax, &mut dist2), mask);
                        assert_eq!(dist, dist2);
                    }
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn simd_packet_kernels_equal_the_portable_ones() {
        let Some(k) = Avx2::detect_cpu() else {
            eprintln!("simd_packet_kernels_equal_the_portable_ones: skipped, this CPU has no AVX2 + FMA");
            return;
        };
        let tris = soup(400, 59);
        let bvh = build(&tris, true);
        for (o, d) in packets(90, 61) {
            let Some(p) = Packet8::new(&o, &d, bvh.extent) else { continue };
            for pk in bvh.packs.iter() {
                let (mut a, mut b) = (Best8::new([20.0; 8]), Best8::new([20.0; 8]));
                k.tri4_closest8(pk, &p, &mut a);
                tri4_closest8_by_ray(Portable, pk, &p, &mut b);
                let bits = |x: &Best8| (x.t.map(f32::to_bits), x.u.map(f32::to_bits), x.v.map(f32::to_bits), x.id);
                assert_eq!(bits(&a), bits(&b));
            }
        }
    }
}
