//! An 8-wide BVH with 4-triangle leaf packs, traversed one ray at a time with AVX2:
//! Embree's BVH8 + Triangle4 layout. obvhs builds the tree (its BVH2, with its SAH leaf
//! collapse); this module lays it out 8 wide and traverses it. Why not obvhs's traversal:
//! its CWBVH is the GPU layout (8-bit child boxes decoded with scalar code, one triangle at
//! a time) and measured 0.43-0.53x Embree single-thread on `bake bench rays`, this layout
//! 0.8-1.0x (figures in the README).
//!
//! Child boxes are f32 while the nodes fit in a core's L2 cache; above that they are
//! quantised to 8 bits against the node's box (128-byte nodes instead of 224), because on
//! a large mesh a ray's few node visits are cache misses and bytes, not arithmetic, set the
//! rate (bunny-1m incoherent rays: +15-20%).
//!
//! Nodes are stored depth first, so a child's index is always greater than its parent's
//! (refit walks the array backwards). A pack holds 4 triangles intersected together with
//! obvhs's `RtTriangle::intersect` arithmetic; a short leaf is padded by repeating a
//! triangle, which can only find the same hit again.

use std::mem::MaybeUninit;

use glam::Vec3;
use obvhs::bvh2::Bvh2;

use super::huge_pages::HugePageBuf;

/// Child slot flag: the child is a leaf (run of triangle packs), not a node.
const LEAF: u32 = 1 << 31;
/// Leaf encoding: bits 0..24 the first pack, bits 24..31 the pack count.
const PACK_BITS: u32 = 24;
/// Child slot without a child; its box is empty, so it is never entered.
const EMPTY: u32 = LEAF;
/// Traversal stack entries kept on the machine stack; deeper trees use a heap stack.
const STACK: usize = 128;
/// Float node bytes above which nodes are quantised: about a core's L2 here (2 MB).
const QUANTISE_ABOVE: usize = 2 << 20;

#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Node {
    /// bounds[2 axis] = child minima on that axis, bounds[2 axis + 1] the maxima.
    bounds: [[f32; 8]; 6],
    child: [u32; 8],
}

const EMPTY_NODE: Node = Node {
    bounds: [
        [f32::INFINITY; 8],
        [f32::NEG_INFINITY; 8],
        [f32::INFINITY; 8],
        [f32::NEG_INFINITY; 8],
        [f32::INFINITY; 8],
        [f32::NEG_INFINITY; 8],
    ],
    child: [EMPTY; 8],
};

/// A node with its children's boxes quantised to 8 bits against the node's own box
/// (Embree's compressed BVH8 node): 128 bytes instead of 224, for trees too big for the caches.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct QNode {
    lo: [f32; 3],
    /// Grid step per axis (> 0, so an empty child's inverted box stays empty).
    scale: [f32; 3],
    /// q[2 axis] = child minima in steps from lo, q[2 axis + 1] the maxima; empty: 255 / 0.
    q: [[u8; 8]; 6],
    child: [u32; 8],
}

impl QNode {
    fn from_node(n: &Node) -> QNode {
        let mut q = QNode {
            lo: [0.0; 3],
            scale: [1.0; 3],
            q: [[255; 8], [0; 8], [255; 8], [0; 8], [255; 8], [0; 8]],
            child: n.child,
        };
        for a in 0..3 {
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for s in 0..8 {
                if n.child[s] != EMPTY {
                    lo = lo.min(n.bounds[2 * a][s]);
                    hi = hi.max(n.bounds[2 * a + 1][s]);
                }
            }
            if lo > hi {
                continue;
            }
            // A step just above extent / 255, never zero even for a flat box.
            let step = ((hi - lo) / 255.0 * (1.0 + 1e-6)).max(lo.abs().max(hi.abs()).max(1e-30) * 1e-6);
            q.lo[a] = lo;
            q.scale[a] = step;
            for s in 0..8 {
                if n.child[s] == EMPTY {
                    continue;
                }
                let (bmin, bmax) = (n.bounds[2 * a][s], n.bounds[2 * a + 1][s]);
                let mut ql = ((bmin - lo) / step).floor().clamp(0.0, 255.0) as u8;
                while ql > 0 && lo + ql as f32 * step > bmin {
                    ql -= 1;
                }
                let mut qh = ((bmax - lo) / step).ceil().clamp(0.0, 255.0) as u8;
                while qh < 255 && lo + (qh as f32) * step < bmax {
                    qh += 1;
                }
                q.q[2 * a][s] = ql;
                q.q[2 * a + 1][s] = qh;
            }
        }
        q
    }
}

/// Four triangles, structure of arrays: v0, -e1 = v0 - v1, e2 = v2 - v0. The normal
/// ng = -e1 x e2 is recomputed per test: storing it made packs 30% larger, and on a large mesh
/// the test waits on memory, not arithmetic.
#[derive(Clone, Copy)]
#[repr(C, align(16))]
struct Tri4 {
    v0: [[f32; 4]; 3],
    ne1: [[f32; 4]; 3],
    e2: [[f32; 4]; 3],
    /// Input triangle index per lane.
    id: [u32; 4],
}

#[derive(Clone)]
pub struct Bvh8 {
    nodes: HugePageBuf<Node>,
    qnodes: HugePageBuf<QNode>,
    packs: HugePageBuf<Tri4>,
    /// Deepest root-to-leaf node count, sizing the traversal stack.
    depth: usize,
}

/// Closest hit in a pack run: t, input triangle index, barycentrics of p1 and p2.
pub type RawHit = (f32, u32, f32, f32);

struct Ray8 {
    o: Vec3,
    d: Vec3,
    rdir: [f32; 3],
    org_rdir: [f32; 3],
    /// Index of the near plane per axis into Node::bounds (the far one is near ^ 1).
    near: [usize; 3],
}

impl Ray8 {
    #[inline(always)]
    fn new(o: Vec3, d: Vec3) -> Ray8 {
        // A zero component gets a huge finite inverse, so (b - o) * rdir never forms 0 * inf;
        // a power of two, so o * rdir is exact and the box test's fmsub(b, rdir, o rdir) is
        // exactly 0 for a plane through the origin (axis-parallel rays starting on a box face).
        const BIG: f32 = (1u128 << 100) as f32;
        let inv = |x: f32| if x.abs() < 1.0 / BIG { BIG.copysign(x) } else { 1.0 / x };
        let rdir = [inv(d.x), inv(d.y), inv(d.z)];
        let org_rdir = [o.x * rdir[0], o.y * rdir[1], o.z * rdir[2]];
        let near = [0, 2, 4].map(|k| k + usize::from(rdir[k / 2] < 0.0));
        Ray8 { o, d, rdir, org_rdir, near }
    }
}

fn pack(tris: &[[Vec3; 3]], ids: &[u32]) -> Tri4 {
    let mut p = Tri4 { v0: [[0.0; 4]; 3], ne1: [[0.0; 4]; 3], e2: [[0.0; 4]; 3], id: [0; 4] };
    for lane in 0..4 {
        let id = ids[lane.min(ids.len() - 1)];
        let [a, b, c] = tris[id as usize];
        let (ne1, e2) = (a - b, c - a);
        for k in 0..3 {
            p.v0[k][lane] = a[k];
            p.ne1[k][lane] = ne1[k];
            p.e2[k][lane] = e2[k];
        }
        p.id[lane] = id;
    }
    p
}

fn tri_bounds(tris: &[[Vec3; 3]], ids: impl Iterator<Item = u32>) -> (Vec3, Vec3) {
    ids.flat_map(|i| tris[i as usize]).fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

impl Bvh8 {
    /// Re-lays a BVH2 out as 8-wide nodes: each node takes its BVH2 children and keeps
    /// opening the inner child of largest surface area until it has 8 (the usual greedy
    /// collapse). `None` if a leaf or the pack count exceeds the child encoding.
    pub fn from_bvh2(b: &Bvh2, tris: &[[Vec3; 3]]) -> Option<Bvh8> {
        let n2 = &b.nodes;
        if n2.is_empty() {
            return None;
        }
        // obvhs's leaves are kept as they are: merging small subtrees into full packs
        // measured no faster.
        let is_leaf = |k: usize| n2[k].is_leaf();
        let (mut nodes, mut packs, mut max_depth) = (Vec::new(), Vec::new(), 1);
        // (BVH2 node whose subtree a new node covers, parent node and slot to point at it, depth)
        let mut work: Vec<(usize, usize, usize, usize)> = vec![(0, usize::MAX, 0, 1)];
        while let Some((i2, parent, slot, depth)) = work.pop() {
            let me = nodes.len();
            nodes.push(EMPTY_NODE);
            if parent != usize::MAX {
                nodes[parent].child[slot] = me as u32;
            }
            max_depth = max_depth.max(depth);
            let mut kids: Vec<usize> = if is_leaf(i2) {
                vec![i2]
            } else {
                let f = n2[i2].first_index as usize;
                vec![f, f + 1]
            };
            while kids.len() < 8 {
                let best = kids
                    .iter()
                    .enumerate()
                    .filter(|(_, k)| !is_leaf(**k))
                    .max_by(|a, b| n2[*a.1].aabb().half_area().total_cmp(&n2[*b.1].aabb().half_area()));
                let Some((j, &k)) = best else { break };
                let f = n2[k].first_index as usize;
                kids[j] = f;
                kids.insert(j + 1, f + 1);
            }
            let mut inner = Vec::new();
            for (s, &k) in kids.iter().enumerate() {
                let n = &n2[k];
                let (lo, hi) = if is_leaf(k) {
                    let ids: Vec<u32> = (n.first_index..n.first_index + n.prim_count)
                        .map(|slot| b.primitive_indices[slot as usize])
                        .collect();
                    let first = packs.len();
                    for c in ids.chunks(4) {
                        packs.push(pack(tris, c));
                    }
                    let count = packs.len() - first;
                    if first >= 1 << PACK_BITS || count >= 1 << (31 - PACK_BITS) || count == 0 {
                        return None;
                    }
                    nodes[me].child[s] = LEAF | (count << PACK_BITS) as u32 | first as u32;
                    tri_bounds(tris, ids.into_iter())
                } else {
                    inner.push((k, s));
                    (n.aabb().min.into(), n.aabb().max.into())
                };
                for k in 0..3 {
                    nodes[me].bounds[2 * k][s] = lo[k];
                    nodes[me].bounds[2 * k + 1][s] = hi[k];
                }
            }
            // Reverse, so the first inner child is laid out right after this node.
            for &(k, s) in inner.iter().rev() {
                work.push((k, me, s, depth + 1));
            }
        }
        let mut out = Bvh8 {
            nodes: HugePageBuf::from_slice(&nodes),
            qnodes: HugePageBuf::default(),
            packs: HugePageBuf::from_slice(&packs),
            depth: max_depth,
        };
        out.quantise(nodes.len() * std::mem::size_of::<Node>() > QUANTISE_ABOVE);
        Some(out)
    }

    /// Moves the triangles (same count and indices as at the build) and recomputes every box,
    /// keeping the topology.
    pub fn refit(&mut self, tris: &[[Vec3; 3]]) {
        for p in self.packs.iter_mut() {
            *p = pack(tris, &p.id);
        }
        for i in (0..self.nodes.len()).rev() {
            for s in 0..8 {
                let c = self.nodes[i].child[s];
                if c == EMPTY {
                    continue;
                }
                let (lo, hi) = if c & LEAF != 0 {
                    let (first, count) = leaf_range(c);
                    tri_bounds(tris, self.packs[first..first + count].iter().flat_map(|p| p.id))
                } else {
                    let n = &self.nodes[c as usize];
                    let lo =
                        Vec3::from_array([0, 2, 4].map(|a| n.bounds[a].iter().copied().fold(f32::INFINITY, f32::min)));
                    let hi = Vec3::from_array(
                        [1, 3, 5].map(|a| n.bounds[a].iter().copied().fold(f32::NEG_INFINITY, f32::max)),
                    );
                    (lo, hi)
                };
                for k in 0..3 {
                    self.nodes[i].bounds[2 * k][s] = lo[k];
                    self.nodes[i].bounds[2 * k + 1][s] = hi[k];
                }
            }
        }
        self.quantise(!self.qnodes.is_empty());
    }

    /// (Re)derives the quantised nodes from the float ones, or drops them.
    fn quantise(&mut self, on: bool) {
        let q: Vec<QNode> = if on { self.nodes.iter().map(QNode::from_node).collect() } else { Vec::new() };
        self.qnodes = HugePageBuf::from_slice(&q);
    }

    /// Sum of the child boxes' half areas: the SAH traversal term up to a constant.
    pub fn node_area(&self) -> f64 {
        let mut sum = 0.0f64;
        for n in &self.nodes {
            for s in 0..8 {
                if n.child[s] != EMPTY {
                    let e = [0, 2, 4].map(|a| (n.bounds[a + 1][s] - n.bounds[a][s]).max(0.0) as f64);
                    sum += e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
                }
            }
        }
        sum
    }

    /// Closest hit with t in [0, tmax).
    #[inline]
    pub fn intersect(&self, o: Vec3, d: Vec3, tmax: f32) -> Option<RawHit> {
        let ray = Ray8::new(o, d);
        let n = self.depth * 7 + 1;
        match (self.qnodes.is_empty(), n <= STACK) {
            (true, true) => self.closest(&self.nodes, &ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (false, true) => self.closest(&self.qnodes, &ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (true, false) => self.closest(&self.nodes, &ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
            (false, false) => self.closest(&self.qnodes, &ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
        }
    }

    /// Whether any triangle lies at t in [0, tmax].
    #[inline]
    pub fn occluded(&self, o: Vec3, d: Vec3, tmax: f32) -> bool {
        let ray = Ray8::new(o, d);
        // Accept t == tmax, as obvhs's miss query does.
        let tmax = tmax.next_up();
        let n = self.depth * 7 + 1;
        match (self.qnodes.is_empty(), n <= STACK) {
            (true, true) => self.any(&self.nodes, &ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (false, true) => self.any(&self.qnodes, &ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (true, false) => self.any(&self.nodes, &ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
            (false, false) => self.any(&self.qnodes, &ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
        }
    }

    #[inline(always)]
    fn closest<N: WideNode>(
        &self,
        nodes: &[N],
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
                let node = &nodes[cur as usize];
                let mut tn = [0f32; 8];
                let mut m = node.hits(ray, tmax, &mut tn);
                if m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    if m == 0 {
                        cur = node.child(i);
                        continue;
                    }
                    // Two or more: push them all, nearest on top (insertion sort of <= 8).
                    // Their fetches are started now, so that the misses overlap with the work
                    // on the nearest instead of each stalling when it is popped.
                    self.prefetch(nodes, node.child(i));
                    let mut rest = m;
                    while rest != 0 {
                        self.prefetch(nodes, node.child(rest.trailing_zeros() as usize));
                        rest &= rest - 1;
                    }
                    let base = sp;
                    stack[sp].write((node.child(i), tn[i]));
                    sp += 1;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let e = (node.child(i), tn[i]);
                        let mut j = sp;
                        while j > base && read(stack, j - 1).1 < e.1 {
                            stack[j] = stack[j - 1];
                            j -= 1;
                        }
                        stack[j].write(e);
                        sp += 1;
                    }
                    sp -= 1;
                    cur = read(stack, sp).0;
                    continue;
                }
            } else {
                let (first, count) = leaf_range(cur);
                for p in &self.packs[first..first + count] {
                    if let Some(h) = tri4_closest(p, ray, tmax) {
                        tmax = h.0;
                        best = Some(h);
                    }
                }
            }
            // Pop the nearest entry that still starts before the closest hit.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let (c, t) = read(stack, sp);
                if t < tmax {
                    cur = c;
                    break;
                }
            }
        }
    }

    /// Starts loading child c: a node, or the first pack of a leaf.
    #[inline(always)]
    fn prefetch<N>(&self, nodes: &[N], c: u32) {
        let (p, bytes) = if c & LEAF == 0 {
            (nodes.as_ptr().wrapping_add(c as usize).cast::<u8>(), size_of::<N>())
        } else {
            (self.packs.as_ptr().wrapping_add(leaf_range(c).0).cast::<u8>(), size_of::<Tri4>())
        };
        for off in (0..bytes).step_by(64) {
            prefetch_line(p.wrapping_add(off));
        }
    }

    #[inline(always)]
    fn any<N: WideNode>(&self, nodes: &[N], ray: &Ray8, tmax: f32, stack: &mut [MaybeUninit<u32>]) -> bool {
        let mut sp = 0usize;
        let mut cur = 0u32;
        loop {
            if cur & LEAF == 0 {
                let node = &nodes[cur as usize];
                let mut tn = [0f32; 8];
                let mut m = node.hits(ray, tmax, &mut tn);
                if m.count_ones() > 1 {
                    // As in closest: all but the last pushed wait on the stack, so start their loads.
                    let mut rest = m;
                    while rest != 0 {
                        self.prefetch(nodes, node.child(rest.trailing_zeros() as usize));
                        rest &= rest - 1;
                    }
                }
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    stack[sp].write(node.child(i));
                    sp += 1;
                }
            } else {
                let (first, count) = leaf_range(cur);
                if self.packs[first..first + count].iter().any(|p| tri4_closest(p, ray, tmax).is_some()) {
                    return true;
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            cur = read(stack, sp);
        }
    }
}

/// The two node layouts' common face for the traversal loops.
trait WideNode {
    /// Bit s set when the ray enters child s's box at t <= tmax; tn gets the entry distances.
    fn hits(&self, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32;
    fn child(&self, s: usize) -> u32;
}

impl WideNode for Node {
    #[inline(always)]
    fn hits(&self, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        node_hits(self, ray, tmax, tn)
    }
    #[inline(always)]
    fn child(&self, s: usize) -> u32 {
        self.child[s]
    }
}

impl WideNode for QNode {
    #[inline(always)]
    fn hits(&self, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        qnode_hits(self, ray, tmax, tn)
    }
    #[inline(always)]
    fn child(&self, s: usize) -> u32 {
        self.child[s]
    }
}

/// A hint only: prefetching an address never faults, so any pointer will do.
#[inline(always)]
fn prefetch_line(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is in every x86_64 target; a prefetch does not access memory architecturally.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Stack entry i, which the traversal wrote before (it reads only below its stack pointer).
/// The traversal stacks are left uninitialised: zeroing 1 KB per ray was 3% of the
/// incoherent-ray time on bunny-1m in a profile.
#[inline(always)]
fn read<T: Copy>(stack: &[MaybeUninit<T>], i: usize) -> T {
    // SAFETY: every read index is below the stack pointer, and each slot below it was written
    // (pushes write stack[sp] before sp grows; the insertion sort only moves written slots).
    unsafe { stack[i].assume_init() }
}

#[inline(always)]
fn leaf_range(c: u32) -> (usize, usize) {
    ((c & ((1 << PACK_BITS) - 1)) as usize, ((c & !LEAF) >> PACK_BITS) as usize)
}

/// Bit s set when the ray enters child s's box at t < tmax; tn gets the entry distances.
#[inline(always)]
fn node_hits(node: &Node, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
    {
        // SAFETY: the features are enabled at compile time; Node is 32-byte aligned and each
        // bounds row is 32 bytes, so the aligned loads are in bounds.
        unsafe { node_hits_avx2(node, ray, tmax, tn) }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma")))]
    {
        node_hits_scalar(node, ray, tmax, tn)
    }
}

#[allow(dead_code)] // the portable path, and the AVX2 path's test oracle
fn node_hits_scalar(node: &Node, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    slabs_scalar(|k, row, s| node.bounds[row][s].mul_add(ray.rdir[k], -ray.org_rdir[k]), ray, tmax, tn)
}

/// The slab test of 8 boxes: `plane(axis, row, child)` is the ray distance to a bounds row
/// (min or max of that axis); the row order is Node::bounds'.
#[inline(always)]
fn slabs_scalar(plane: impl Fn(usize, usize, usize) -> f32, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    let mut mask = 0;
    for (s, t) in tn.iter_mut().enumerate() {
        let mut near = 0.0f32;
        let mut far = tmax;
        for k in 0..3 {
            near = near.max(plane(k, ray.near[k], s));
            far = far.min(plane(k, ray.near[k] ^ 1, s));
        }
        *t = near;
        if near <= far {
            mask |= 1 << s;
        }
    }
    mask
}

/// `slabs_scalar` 8 children at a time; `plane(axis, row)` gives the 8 distances.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
#[inline(always)]
unsafe fn slabs_avx2(
    plane: impl Fn(usize, usize) -> std::arch::x86_64::__m256,
    ray: &Ray8,
    tmax: f32,
    tn: &mut [f32; 8],
) -> u32 {
    use std::arch::x86_64::*;
    unsafe {
        let nx = plane(0, ray.near[0]);
        let fx = plane(0, ray.near[0] ^ 1);
        let ny = plane(1, ray.near[1]);
        let fy = plane(1, ray.near[1] ^ 1);
        let nz = plane(2, ray.near[2]);
        let fz = plane(2, ray.near[2] ^ 1);
        let near = _mm256_max_ps(_mm256_max_ps(nx, ny), _mm256_max_ps(nz, _mm256_setzero_ps()));
        let far = _mm256_min_ps(_mm256_min_ps(fx, fy), _mm256_min_ps(fz, _mm256_set1_ps(tmax)));
        _mm256_storeu_ps(tn.as_mut_ptr(), near);
        _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
#[inline(always)]
unsafe fn node_hits_avx2(node: &Node, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    unsafe {
        let b = node.bounds.as_ptr() as *const f32;
        let plane = |axis: usize, which: usize| {
            let v = _mm256_load_ps(b.add(which * 8));
            _mm256_fmsub_ps(v, _mm256_set1_ps(ray.rdir[axis]), _mm256_set1_ps(ray.org_rdir[axis]))
        };
        slabs_avx2(plane, ray, tmax, tn)
    }
}

#[inline(always)]
fn qnode_hits(node: &QNode, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
    {
        // SAFETY: the features are enabled at compile time; each q row is 8 bytes.
        unsafe { qnode_hits_avx2(node, ray, tmax, tn) }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma")))]
    {
        qnode_hits_scalar(node, ray, tmax, tn)
    }
}

/// Plane distance per axis for a quantised node: q * (scale rdir) + (lo rdir - o rdir).
#[inline(always)]
fn qnode_affine(node: &QNode, ray: &Ray8, axis: usize) -> (f32, f32) {
    (node.scale[axis] * ray.rdir[axis], node.lo[axis].mul_add(ray.rdir[axis], -ray.org_rdir[axis]))
}

#[allow(dead_code)]
fn qnode_hits_scalar(node: &QNode, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    let plane = |k, row: usize, s: usize| {
        let (m, c) = qnode_affine(node, ray, k);
        (node.q[row][s] as f32).mul_add(m, c)
    };
    slabs_scalar(plane, ray, tmax, tn)
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
#[inline(always)]
unsafe fn qnode_hits_avx2(node: &QNode, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    unsafe {
        let plane = |axis: usize, which: usize| {
            let (m, c) = qnode_affine(node, ray, axis);
            let q = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(node.q[which].as_ptr() as *const __m128i)));
            _mm256_fmadd_ps(q, _mm256_set1_ps(m), _mm256_set1_ps(c))
        };
        slabs_avx2(plane, ray, tmax, tn)
    }
}

/// Nearest lane hit with t in [0, tmax).
#[inline(always)]
fn tri4_closest(p: &Tri4, ray: &Ray8, tmax: f32) -> Option<RawHit> {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
    {
        // SAFETY: SSE4.1 is implied by AVX2; Tri4 is 16-byte aligned with 16-byte rows.
        unsafe { tri4_closest_sse(p, ray, tmax) }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma")))]
    {
        tri4_closest_scalar(p, ray, tmax)
    }
}

/// The obvhs `RtTriangle::intersect` arithmetic, lane by lane.
#[allow(dead_code)]
fn tri4_closest_scalar(p: &Tri4, ray: &Ray8, tmax: f32) -> Option<RawHit> {
    let mut best: Option<RawHit> = None;
    let mut tmax = tmax;
    for l in 0..4 {
        let g = |a: &[[f32; 4]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
        let (v0, ne1, e2) = (g(&p.v0), g(&p.ne1), g(&p.e2));
        let ng = ne1.cross(e2);
        let c = v0 - ray.o;
        let r = ray.d.cross(c);
        let inv_det = 1.0 / ng.dot(ray.d);
        let u = r.dot(e2) * inv_det;
        let v = r.dot(ne1) * inv_det;
        let w = 1.0 - u - v;
        let signs = u.to_bits() | v.to_bits() | w.to_bits();
        if inv_det != 0.0 && signs & 0x8000_0000 == 0 {
            let t = ng.dot(c) * inv_det;
            if t >= 0.0 && t < tmax {
                tmax = t;
                best = Some((t, p.id[l], u, v));
            }
        }
    }
    best
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
#[inline(always)]
unsafe fn tri4_closest_sse(p: &Tri4, ray: &Ray8, tmax: f32) -> Option<RawHit> {
    use std::arch::x86_64::*;
    unsafe {
        let ld = |a: &[f32; 4]| _mm_load_ps(a.as_ptr());
        let (ox, oy, oz) = (_mm_set1_ps(ray.o.x), _mm_set1_ps(ray.o.y), _mm_set1_ps(ray.o.z));
        let (dx, dy, dz) = (_mm_set1_ps(ray.d.x), _mm_set1_ps(ray.d.y), _mm_set1_ps(ray.d.z));
        let cx = _mm_sub_ps(ld(&p.v0[0]), ox);
        let cy = _mm_sub_ps(ld(&p.v0[1]), oy);
        let cz = _mm_sub_ps(ld(&p.v0[2]), oz);
        // r = d x c
        let rx = _mm_sub_ps(_mm_mul_ps(dy, cz), _mm_mul_ps(dz, cy));
        let ry = _mm_sub_ps(_mm_mul_ps(dz, cx), _mm_mul_ps(dx, cz));
        let rz = _mm_sub_ps(_mm_mul_ps(dx, cy), _mm_mul_ps(dy, cx));
        let dot = |ax: __m128, ay: __m128, az: __m128, b: [__m128; 3]| {
            _mm_add_ps(_mm_add_ps(_mm_mul_ps(ax, b[0]), _mm_mul_ps(ay, b[1])), _mm_mul_ps(az, b[2]))
        };
        let ne1 = [ld(&p.ne1[0]), ld(&p.ne1[1]), ld(&p.ne1[2])];
        let e2 = [ld(&p.e2[0]), ld(&p.e2[1]), ld(&p.e2[2])];
        // ng = ne1 x e2, as glam's cross computes it.
        let ng = [
            _mm_sub_ps(_mm_mul_ps(ne1[1], e2[2]), _mm_mul_ps(e2[1], ne1[2])),
            _mm_sub_ps(_mm_mul_ps(ne1[2], e2[0]), _mm_mul_ps(e2[2], ne1[0])),
            _mm_sub_ps(_mm_mul_ps(ne1[0], e2[1]), _mm_mul_ps(e2[0], ne1[1])),
        ];
        let den = dot(dx, dy, dz, ng);
        let inv_det = _mm_div_ps(_mm_set1_ps(1.0), den);
        let u = _mm_mul_ps(dot(rx, ry, rz, e2), inv_det);
        let v = _mm_mul_ps(dot(rx, ry, rz, ne1), inv_det);
        let w = _mm_sub_ps(_mm_sub_ps(_mm_set1_ps(1.0), u), v);
        let t = _mm_mul_ps(dot(cx, cy, cz, ng), inv_det);
        // Sign bits of u, v, w clear (so -0 fails, as in obvhs), det finite and non-zero.
        let signs = _mm_or_ps(_mm_or_ps(u, v), w);
        let ok = _mm_andnot_ps(
            _mm_or_ps(signs, _mm_cmpeq_ps(inv_det, _mm_setzero_ps())),
            _mm_and_ps(_mm_cmpge_ps(t, _mm_setzero_ps()), _mm_cmplt_ps(t, _mm_set1_ps(tmax))),
        );
        let mut m = _mm_movemask_ps(ok) as u32;
        if m == 0 {
            return None;
        }
        let mut ta = [0f32; 4];
        let mut ua = [0f32; 4];
        let mut va = [0f32; 4];
        _mm_storeu_ps(ta.as_mut_ptr(), t);
        _mm_storeu_ps(ua.as_mut_ptr(), u);
        _mm_storeu_ps(va.as_mut_ptr(), v);
        let mut best: Option<RawHit> = None;
        let mut tmax = tmax;
        while m != 0 {
            let l = m.trailing_zeros() as usize;
            m &= m - 1;
            if ta[l] < tmax {
                tmax = ta[l];
                best = Some((ta[l], p.id[l], ua[l], va[l]));
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obvhs::BvhBuildParams;
    use obvhs::bvh2::builder::build_bvh2_from_tris;
    use obvhs::triangle::Triangle;
    use std::time::Duration;

    fn soup(n: usize, seed: u64) -> Vec<[Vec3; 3]> {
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

    fn build(tris: &[[Vec3; 3]], quantised: bool) -> Bvh8 {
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
        for quantised in [false, true] {
            let mut bvh = build(&tris, quantised);
            check_against_brute_force(&bvh, &tris, 11);
            let moved: Vec<[Vec3; 3]> =
                tris.iter().map(|t| [t[0] * 0.9 + Vec3::new(0.4, 0.1, -0.3), t[1] * 1.1, t[2] + Vec3::Y]).collect();
            bvh.refit(&moved);
            assert_eq!(bvh.qnodes.is_empty(), !quantised);
            check_against_brute_force(&bvh, &moved, 13);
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
                assert_eq!(Some(h.1), brute(&tris, o, Vec3::NEG_Z, f32::INFINITY).map(|b| b.1));
                assert!(bvh.intersect(o, Vec3::Z, f32::INFINITY).is_none());
                // Parallel to the floor, above it: nothing.
                assert!(bvh.intersect(o, Vec3::X, f32::INFINITY).is_none());
            }
        }
    }

    #[test]
    fn simd_kernels_equal_the_scalar_ones() {
        let tris = soup(400, 3);
        let bvh = build(&tris, true);
        for r in soup(300, 5) {
            let o = r[0] - Vec3::splat(1.0);
            let d = (r[1] - r[0] + Vec3::new(0.01, 0.0, -0.02)).normalize();
            let ray = Ray8::new(o, d);
            for n in &bvh.nodes {
                let (mut a, mut b) = ([0f32; 8], [0f32; 8]);
                assert_eq!(node_hits(n, &ray, 1e30, &mut a), node_hits_scalar(n, &ray, 1e30, &mut b));
                assert_eq!(a, b);
            }
            for n in &bvh.qnodes {
                let (mut a, mut b) = ([0f32; 8], [0f32; 8]);
                assert_eq!(qnode_hits(n, &ray, 1e30, &mut a), qnode_hits_scalar(n, &ray, 1e30, &mut b));
                assert_eq!(a, b);
            }
            for p in &bvh.packs {
                let a = tri4_closest(p, &ray, 1e30).map(|h| (h.0.to_bits(), h.1));
                let b = tri4_closest_scalar(p, &ray, 1e30).map(|h| (h.0.to_bits(), h.1));
                assert_eq!(a, b);
            }
        }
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
