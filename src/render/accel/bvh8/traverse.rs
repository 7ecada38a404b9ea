//! Closest-hit and any-hit traversal: a stack of children ordered by entry distance, children
//! prefetched as they are pushed.

use std::mem::MaybeUninit;

use glam::Vec3;

#[cfg(target_arch = "x86_64")]
use super::kernels::Avx2;
use super::kernels::{Kernels, Portable};
use super::layout::*;
use super::packet::{Packet8, Span};
use super::{Bvh8, Isa, LINEAR, MotionBvh8, RawHit};
use crate::eval::world::ArcSegment;

/// A traversal's entry compiled with the target features `$features`, passing the ray on
/// to `$with` as a `Ray8`: a still tree's takes it as scalars (so that it arrives in
/// registers), a motion tree's (`at time`) as vectors with the time.
macro_rules! ray_entry {
    ($name:ident, $features:literal, $with:ident -> $out:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[allow(clippy::too_many_arguments)]
        #[target_feature(enable = $features)]
        #[inline(never)]
        fn $name(&self, k: Avx2, ox: f32, oy: f32, oz: f32, dx: f32, dy: f32, dz: f32, tmax: f32) -> $out {
            self.$with(k, &Ray8::new(Vec3::new(ox, oy, oz), Vec3::new(dx, dy, dz)), tmax)
        }
    };
    ($name:ident, $features:literal, $with:ident -> $out:ty, at time) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $name(&self, k: Avx2, o: Vec3, d: Vec3, tmax: f32, time: f32) -> $out {
            self.$with(k, &Ray8::new(o, d), tmax, time)
        }
    };
}

impl Bvh8 {
    /// Closest hit with t in [0, tmax). (Inlined into the caller, with the traversals
    /// not: the ray goes on in registers.)
    #[inline(always)]
    pub fn intersect(&self, o: Vec3, d: Vec3, tmax: f32) -> Option<RawHit> {
        match self.isa {
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(k) => unsafe { self.intersect_avx2(k, o.x, o.y, o.z, d.x, d.y, d.z, tmax) },
            // SAFETY: `Isa::Avx512` is made only where the CPU has AVX-512 (F, VL, BW, DQ).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512(k) => unsafe { self.intersect_avx512(k, o.x, o.y, o.z, d.x, d.y, d.z, tmax) },
            Isa::Portable => self.intersect_portable(o, d, tmax),
        }
    }

    /// Whether any triangle lies at t in [0, tmax].
    #[inline(always)]
    pub fn occluded(&self, o: Vec3, d: Vec3, tmax: f32) -> bool {
        // Accept t == tmax, as obvhs's miss query does.
        let tmax = tmax.next_up();
        match self.isa {
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(k) => unsafe { self.occluded_avx2(k, o.x, o.y, o.z, d.x, d.y, d.z, tmax) },
            // SAFETY: as in `intersect`.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512(k) => unsafe { self.occluded_avx512(k, o.x, o.y, o.z, d.x, d.y, d.z, tmax) },
            Isa::Portable => self.occluded_portable(o, d, tmax),
        }
    }

    #[inline(never)]
    fn intersect_portable(&self, o: Vec3, d: Vec3, tmax: f32) -> Option<RawHit> {
        self.intersect_with(Portable, &Ray8::new(o, d), tmax)
    }

    #[inline(never)]
    fn occluded_portable(&self, o: Vec3, d: Vec3, tmax: f32) -> bool {
        self.occluded_with(Portable, &Ray8::new(o, d), tmax)
    }

    // The traversals compiled for AVX2, so that their kernels inline, and again for AVX-512
    // (`Isa::Avx512`). The ray comes as scalars, in registers: a `Vec3` is passed through
    // memory, and its wide loads here stalled on a caller's narrow stores of the components
    // (store forwarding; the path loop keeps rays a component per array).
    ray_entry!(intersect_avx2, "avx2,fma", intersect_with -> Option<RawHit>);
    ray_entry!(occluded_avx2, "avx2,fma", occluded_with -> bool);
    ray_entry!(intersect_avx512, "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq", intersect_with -> Option<RawHit>);
    ray_entry!(occluded_avx512, "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq", occluded_with -> bool);

    #[inline(always)]
    fn intersect_with<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32) -> Option<RawHit> {
        let n = self.depth * 7 + 1;
        let (nodes, qnodes, packs) = (&*self.nodes, &*self.qnodes, &*self.packs);
        match (qnodes.is_empty(), n <= STACK) {
            (true, true) => {
                closest(k, &Still { nodes, packs }, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK])
            }
            (false, true) => {
                closest(k, &Still { nodes: qnodes, packs }, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK])
            }
            (true, false) => closest(k, &Still { nodes, packs }, ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
            (false, false) => {
                closest(k, &Still { nodes: qnodes, packs }, ray, tmax, &mut vec![MaybeUninit::uninit(); n])
            }
        }
    }

    #[inline(always)]
    fn occluded_with<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32) -> bool {
        let n = self.depth * 7 + 1;
        let (nodes, qnodes, packs) = (&*self.nodes, &*self.qnodes, &*self.packs);
        match (qnodes.is_empty(), n <= STACK) {
            (true, true) => any(k, &Still { nodes, packs }, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (false, true) => {
                any(k, &Still { nodes: qnodes, packs }, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK])
            }
            (true, false) => any(k, &Still { nodes, packs }, ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
            (false, false) => any(k, &Still { nodes: qnodes, packs }, ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
        }
    }
}

impl MotionBvh8 {
    /// Closest hit with t in [0, tmax) among the triangles as they are at `time` (0 = the
    /// first step, 1 = the last).
    #[inline]
    pub fn intersect(&self, o: Vec3, d: Vec3, tmax: f32, time: f32) -> Option<RawHit> {
        match self.steps[0].isa {
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(k) => unsafe { self.intersect_avx2(k, o, d, tmax, time) },
            // SAFETY: `Isa::Avx512` is made only where the CPU has AVX-512 (F, VL, BW, DQ).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512(k) => unsafe { self.intersect_avx512(k, o, d, tmax, time) },
            Isa::Portable => self.closest_with(Portable, &Ray8::new(o, d), tmax, time),
        }
    }

    /// Whether any triangle, as it is at `time`, lies at t in [0, tmax].
    #[inline]
    pub fn occluded(&self, o: Vec3, d: Vec3, tmax: f32, time: f32) -> bool {
        let tmax = tmax.next_up();
        match self.steps[0].isa {
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(k) => unsafe { self.occluded_avx2(k, o, d, tmax, time) },
            // SAFETY: as in `intersect`.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512(k) => unsafe { self.occluded_avx512(k, o, d, tmax, time) },
            Isa::Portable => self.any_with(Portable, &Ray8::new(o, d), tmax, time),
        }
    }

    ray_entry!(intersect_avx2, "avx2,fma", closest_with -> Option<RawHit>, at time);
    ray_entry!(occluded_avx2, "avx2,fma", any_with -> bool, at time);
    ray_entry!(intersect_avx512, "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq", closest_with -> Option<RawHit>, at time);
    ray_entry!(occluded_avx512, "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq", any_with -> bool, at time);

    /// The two steps around `time` and the fraction between them.
    #[inline(always)]
    fn at(&self, time: f32) -> (Moving<'_>, usize) {
        let (seg, f) = crate::eval::world::Motion::segment(self.steps.len(), time);
        let (a, b) = (&self.steps[seg], &self.steps[seg + 1]);
        let m = Moving {
            a: &a.nodes,
            b: &b.nodes,
            pa: &a.packs,
            pb: &b.packs,
            f,
            seg,
            arcs: &self.arcs,
            lanes: &self.lanes,
        };
        (m, a.depth * 7 + 1)
    }

    #[inline(always)]
    fn closest_with<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, time: f32) -> Option<RawHit> {
        let (src, n) = self.at(time);
        if n <= STACK {
            closest(k, &src, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK])
        } else {
            closest(k, &src, ray, tmax, &mut vec![MaybeUninit::uninit(); n])
        }
    }

    #[inline(always)]
    fn any_with<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, time: f32) -> bool {
        let (src, n) = self.at(time);
        if n <= STACK {
            any(k, &src, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK])
        } else {
            any(k, &src, ray, tmax, &mut vec![MaybeUninit::uninit(); n])
        }
    }
}

/// Where a traversal reads nodes and triangle packs: a still tree's arrays, or two motion
/// steps interpolated at the ray's time.
trait Source {
    type N<'s>: WideNode
    where
        Self: 's;
    fn node(&self, i: u32) -> Self::N<'_>;
    /// The nearest hit in leaf `c` closer than `tmax` (which it lowers).
    fn leaf_closest<K: Kernels>(&self, k: K, c: u32, ray: &Ray8, tmax: &mut f32, best: &mut Option<RawHit>);
    fn leaf_any<K: Kernels>(&self, k: K, c: u32, ray: &Ray8, tmax: f32) -> bool;
    /// Starts loading child c: a node, or the first pack of a leaf.
    fn prefetch(&self, c: u32);
}

struct Still<'a, N> {
    nodes: &'a [N],
    packs: &'a [Tri4],
}

impl<N: WideNode> Source for Still<'_, N> {
    type N<'s>
        = &'s N
    where
        Self: 's;
    #[inline(always)]
    fn node(&self, i: u32) -> &N {
        &self.nodes[i as usize]
    }
    #[inline(always)]
    fn leaf_closest<K: Kernels>(&self, k: K, c: u32, ray: &Ray8, tmax: &mut f32, best: &mut Option<RawHit>) {
        let (first, count) = leaf_range(c);
        for p in &self.packs[first..first + count] {
            if let Some(h) = k.tri4_closest(p, ray, *tmax) {
                *tmax = h.0;
                *best = Some(h);
            }
        }
    }
    #[inline(always)]
    fn leaf_any<K: Kernels>(&self, k: K, c: u32, ray: &Ray8, tmax: f32) -> bool {
        let (first, count) = leaf_range(c);
        self.packs[first..first + count].iter().any(|p| k.tri4_closest(p, ray, tmax).is_some())
    }
    #[inline(always)]
    fn prefetch(&self, c: u32) {
        prefetch_child(self.nodes, self.packs, c);
    }
}

/// Two motion steps of one topology and the fraction `f` between them: boxes and packs are
/// interpolated linearly. A pack holds v0, v0 - v1 and v2 - v0, all linear in the vertices,
/// so the interpolated pack is exactly the pack of the interpolated triangle; and a box
/// interpolated between two boxes holds every point interpolated between points they hold,
/// so the interpolated tree bounds the moving triangles (Embree's linear motion bounds).
///
/// A lane of a rigidly moving object turns instead: v0 on its arc, the two edges rotated by
/// the same turn (its boxes were grown by the arcs' distance from the straight line).
struct Moving<'a> {
    a: &'a [Node],
    b: &'a [Node],
    pa: &'a [Tri4],
    pb: &'a [Tri4],
    f: f32,
    seg: usize,
    arcs: &'a [Vec<ArcSegment>],
    lanes: &'a [[u32; 4]],
}

/// a + f (b − a) lane by lane: equal ends stay exactly as they are. Every value is finite
/// (a motion tree's empty slots hold ±f32::MAX, not infinities).
#[inline(always)]
fn lerp_lanes<const N: usize>(a: &[f32; N], b: &[f32; N], f: f32, out: &mut [f32; N]) {
    for i in 0..N {
        out[i] = a[i] + f * (b[i] - a[i]);
    }
}

impl Moving<'_> {
    #[inline(always)]
    fn pack(&self, i: usize) -> Tri4 {
        let (a, b) = (&self.pa[i], &self.pb[i]);
        let mut p = *a;
        for k in 0..3 {
            lerp_lanes(&a.v0[k], &b.v0[k], self.f, &mut p.v0[k]);
            lerp_lanes(&a.ne1[k], &b.ne1[k], self.f, &mut p.ne1[k]);
            lerp_lanes(&a.e2[k], &b.e2[k], self.f, &mut p.e2[k]);
        }
        if let Some(&lanes) = self.lanes.get(i)
            && lanes != [LINEAR; 4]
        {
            self.turn_lanes(a, lanes, &mut p);
        }
        p
    }

    /// Replaces the lanes of rigidly moving triangles by their triangles turned to `f`.
    #[inline(never)]
    fn turn_lanes(&self, a: &Tri4, lanes: [u32; 4], p: &mut Tri4) {
        let mut last = (LINEAR, (0.0, 1.0));
        for (l, &id) in lanes.iter().enumerate() {
            if id == LINEAR {
                continue;
            }
            let seg = &self.arcs[id as usize][self.seg];
            if last.0 != id {
                last = (id, seg.sin_cos(self.f));
            }
            let get = |v: &[[f32; 4]; 3]| Vec3::new(v[0][l], v[1][l], v[2][l]);
            let v0 = seg.point(get(&a.v0), self.f, last.1);
            let ne1 = seg.turn(get(&a.ne1), last.1);
            let e2 = seg.turn(get(&a.e2), last.1);
            for k in 0..3 {
                p.v0[k][l] = v0[k];
                p.ne1[k][l] = ne1[k];
                p.e2[k][l] = e2[k];
            }
        }
    }
}

impl Source for Moving<'_> {
    type N<'s>
        = Node
    where
        Self: 's;
    #[inline(always)]
    fn node(&self, i: u32) -> Node {
        let (a, b) = (&self.a[i as usize], &self.b[i as usize]);
        let mut n = *a;
        for k in 0..6 {
            lerp_lanes(&a.bounds[k], &b.bounds[k], self.f, &mut n.bounds[k]);
        }
        n
    }
    #[inline(always)]
    fn leaf_closest<K: Kernels>(&self, k: K, c: u32, ray: &Ray8, tmax: &mut f32, best: &mut Option<RawHit>) {
        let (first, count) = leaf_range(c);
        for i in first..first + count {
            if let Some(h) = k.tri4_closest(&self.pack(i), ray, *tmax) {
                *tmax = h.0;
                *best = Some(h);
            }
        }
    }
    #[inline(always)]
    fn leaf_any<K: Kernels>(&self, k: K, c: u32, ray: &Ray8, tmax: f32) -> bool {
        let (first, count) = leaf_range(c);
        (first..first + count).any(|i| k.tri4_closest(&self.pack(i), ray, tmax).is_some())
    }
    #[inline(always)]
    fn prefetch(&self, c: u32) {
        prefetch_child(self.a, self.pa, c);
        prefetch_child(self.b, self.pb, c);
    }
}

#[inline(always)]
fn closest<K: Kernels, S: Source>(
    k: K,
    src: &S,
    ray: &Ray8,
    tmax: f32,
    stack: &mut [MaybeUninit<(u32, f32)>],
) -> Option<RawHit> {
    let mut best: Option<RawHit> = None;
    let mut tmax = tmax;
    let mut sp = 0usize;
    let mut cur = 0u32;
    loop {
        if cur & LEAF == 0 {
            let node = src.node(cur);
            let mut tn = [0f32; 8];
            let m = node.hits(k, ray, tmax, &mut tn);
            if let Some(c) = descend(stack, &mut sp, m, &tn, |s| node.child(s), |c| src.prefetch(c)) {
                cur = c;
                continue;
            }
        } else {
            src.leaf_closest(k, cur, ray, &mut tmax, &mut best);
        }
        // Pop the nearest entry that still starts before the closest hit.
        match pop_before(stack, &mut sp, tmax) {
            Some(c) => cur = c,
            None => return best,
        }
    }
}

/// Pops the nearest stack entry that starts before `tmax` (those beyond it go unvisited);
/// `None` when the stack runs out.
#[inline(always)]
pub(super) fn pop_before(stack: &[MaybeUninit<(u32, f32)>], sp: &mut usize, tmax: f32) -> Option<u32> {
    while *sp > 0 {
        *sp -= 1;
        // SAFETY: sp < the count of pushed, written slots.
        let (c, t) = unsafe { read(stack, *sp) };
        if t < tmax {
            return Some(c);
        }
    }
    None
}

/// The child to visit next among those a node test entered (`m`, entry distances `tn`): the
/// only one, or the nearest with the others pushed (`push_sorted`); `None` if none.
#[inline(always)]
pub(super) fn descend(
    stack: &mut [MaybeUninit<(u32, f32)>],
    sp: &mut usize,
    m: u32,
    tn: &[f32; 8],
    child: impl Fn(usize) -> u32,
    prefetch: impl Fn(u32),
) -> Option<u32> {
    if m == 0 {
        return None;
    }
    let i = m.trailing_zeros() as usize;
    let rest = m & (m - 1);
    if rest == 0 {
        return Some(child(i));
    }
    Some(push_sorted(stack, sp, child, tn, i, rest, prefetch))
}

/// Two or more children entered (the nearest found, `i`, and the rest in `m`): pushes them
/// all, nearest on top (an insertion sort of at most 8), and pops the nearest. Their fetches
/// are started now, so that the misses overlap with the work on the nearest instead of each
/// stalling when it is popped.
#[inline(always)]
pub(super) fn push_sorted(
    stack: &mut [MaybeUninit<(u32, f32)>],
    sp: &mut usize,
    child: impl Fn(usize) -> u32,
    tn: &[f32; 8],
    i: usize,
    mut m: u32,
    prefetch: impl Fn(u32),
) -> u32 {
    prefetch(child(i));
    let mut rest = m;
    while rest != 0 {
        prefetch(child(rest.trailing_zeros() as usize));
        rest &= rest - 1;
    }
    let base = *sp;
    stack[*sp].write((child(i), tn[i]));
    *sp += 1;
    while m != 0 {
        let i = m.trailing_zeros() as usize;
        m &= m - 1;
        let e = (child(i), tn[i]);
        let mut j = *sp;
        // SAFETY: j - 1 < sp: slots below the stack pointer are written (pushes write
        // stack[sp] before sp grows; this sort only moves written slots).
        while j > base && unsafe { read(stack, j - 1) }.1 < e.1 {
            stack[j] = stack[j - 1];
            j -= 1;
        }
        stack[j].write(e);
        *sp += 1;
    }
    *sp -= 1;
    // SAFETY: sp was decremented from a pushed slot, so stack[sp] is written.
    unsafe { read(stack, *sp) }.0
}

/// Starts loading child c of a tree: a node, or the first pack of a leaf.
#[inline(always)]
pub(super) fn prefetch_child<N>(nodes: &[N], packs: &[Tri4], c: u32) {
    let (p, bytes) = if c & LEAF == 0 {
        (nodes.as_ptr().wrapping_add(c as usize).cast::<u8>(), size_of::<N>())
    } else {
        (packs.as_ptr().wrapping_add(leaf_range(c).0).cast::<u8>(), size_of::<Tri4>())
    };
    for off in (0..bytes).step_by(64) {
        prefetch_line(p.wrapping_add(off));
    }
}

#[inline(always)]
fn any<K: Kernels, S: Source>(k: K, src: &S, ray: &Ray8, tmax: f32, stack: &mut [MaybeUninit<u32>]) -> bool {
    let mut sp = 0usize;
    let mut cur = 0u32;
    loop {
        if cur & LEAF == 0 {
            let node = src.node(cur);
            let mut tn = [0f32; 8];
            let mut m = node.hits(k, ray, tmax, &mut tn);
            if m.count_ones() > 1 {
                // As in closest: all but the last pushed wait on the stack, so start their loads.
                let mut rest = m;
                while rest != 0 {
                    src.prefetch(node.child(rest.trailing_zeros() as usize));
                    rest &= rest - 1;
                }
            }
            while m != 0 {
                let i = m.trailing_zeros() as usize;
                m &= m - 1;
                stack[sp].write(node.child(i));
                sp += 1;
            }
        } else if src.leaf_any(k, cur, ray, tmax) {
            return true;
        }
        if sp == 0 {
            return false;
        }
        sp -= 1;
        // SAFETY: sp < the count of pushed (written) slots.
        cur = unsafe { read(stack, sp) };
    }
}

/// The two node layouts' common face for the traversal loops.
pub(super) trait WideNode {
    /// Bit s set when the ray enters child s's box at t <= tmax; tn gets the entry distances.
    fn hits<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32;
    /// The lanes some ray of a packet within `s` may enter before `tmax` (every lane one of
    /// its rays enters, perhaps more), and the least entry distance.
    fn hits_span<K: Kernels>(&self, k: K, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32;
    /// The rays of packet `p` that enter child `c` before their own `tmax`, bit r as ray r's
    /// `hits` sets bit c (`Kernels::node_rays`).
    fn rays<K: Kernels>(&self, k: K, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32;
    fn child(&self, s: usize) -> u32;
}

impl WideNode for Node {
    #[inline(always)]
    fn hits<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        k.node_hits(self, ray, tmax, tn)
    }
    #[inline(always)]
    fn hits_span<K: Kernels>(&self, k: K, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
        k.node_span(self, s, tmax, dist)
    }
    #[inline(always)]
    fn rays<K: Kernels>(&self, k: K, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
        k.node_rays(self, c, p, org_rdir, tmax)
    }
    #[inline(always)]
    fn child(&self, s: usize) -> u32 {
        self.child[s]
    }
}

impl<T: WideNode> WideNode for &T {
    #[inline(always)]
    fn hits<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        (**self).hits(k, ray, tmax, tn)
    }
    #[inline(always)]
    fn hits_span<K: Kernels>(&self, k: K, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
        (**self).hits_span(k, s, tmax, dist)
    }
    #[inline(always)]
    fn rays<K: Kernels>(&self, k: K, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
        (**self).rays(k, c, p, org_rdir, tmax)
    }
    #[inline(always)]
    fn child(&self, s: usize) -> u32 {
        (**self).child(s)
    }
}

impl WideNode for QNode {
    #[inline(always)]
    fn hits<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        k.qnode_hits(self, ray, tmax, tn)
    }
    #[inline(always)]
    fn hits_span<K: Kernels>(&self, k: K, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
        k.qnode_span(self, s, tmax, dist)
    }
    #[inline(always)]
    fn rays<K: Kernels>(&self, k: K, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
        k.qnode_rays(self, c, p, org_rdir, tmax)
    }
    #[inline(always)]
    fn child(&self, s: usize) -> u32 {
        self.child[s]
    }
}

/// A hint only: prefetching an address never faults, so any pointer will do.
#[inline(always)]
pub(super) fn prefetch_line(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is in every x86_64 target; a prefetch does not access memory architecturally.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Stack entry i. The traversal stacks are left uninitialised: zeroing 1 KB per ray would
/// be a store per entry before every ray's first node.
///
/// # Safety
///
/// `stack[i]` must have been written.
#[inline(always)]
pub(super) unsafe fn read<T: Copy>(stack: &[MaybeUninit<T>], i: usize) -> T {
    // SAFETY: the caller guarantees the slot was written.
    unsafe { stack[i].assume_init() }
}
