//! The memory layout: 8-wide nodes (float and 8-bit quantised child boxes), 4-triangle
//! packs, the child-slot encoding, and the ray with its precomputed slab terms.

use glam::Vec3;

/// Child slot flag: the child is a leaf (run of triangle packs), not a node.
pub(super) const LEAF: u32 = 1 << 31;
/// Leaf encoding: bits 0..24 the first pack, bits 24..31 the pack count.
pub(super) const PACK_BITS: u32 = 24;
/// Child slot without a child; its box is empty, so it is never entered.
pub(super) const EMPTY: u32 = LEAF;
/// Traversal stack entries kept on the machine stack; deeper trees use a heap stack.
pub(super) const STACK: usize = 128;
/// Float node bytes above which nodes are quantised: about a core's L2 here (2 MB).
pub(super) const QUANTISE_ABOVE: usize = 2 << 20;

#[derive(Clone, Copy)]
#[repr(C, align(32))]
pub(super) struct Node {
    /// bounds[2 axis] = child minima on that axis, bounds[2 axis + 1] the maxima.
    pub(super) bounds: [[f32; 8]; 6],
    pub(super) child: [u32; 8],
}

pub(super) const EMPTY_NODE: Node = Node {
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
pub(super) struct QNode {
    pub(super) lo: [f32; 3],
    /// Grid step per axis (> 0, so an empty child's inverted box stays empty).
    pub(super) scale: [f32; 3],
    /// q[2 axis] = child minima in steps from lo, q[2 axis + 1] the maxima; empty: 255 / 0.
    pub(super) q: [[u8; 8]; 6],
    pub(super) child: [u32; 8],
}

impl QNode {
    pub(super) fn from_node(n: &Node) -> QNode {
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
/// ng = -e1 x e2 is recomputed per test: storing it would make packs a third larger, and on a
/// large mesh the test waits on memory, not arithmetic.
#[derive(Clone, Copy)]
#[repr(C, align(16))]
pub(super) struct Tri4 {
    pub(super) v0: [[f32; 4]; 3],
    pub(super) ne1: [[f32; 4]; 3],
    pub(super) e2: [[f32; 4]; 3],
    /// Input triangle index per lane.
    pub(super) id: [u32; 4],
}

pub(super) struct Ray8 {
    pub(super) o: Vec3,
    pub(super) d: Vec3,
    pub(super) rdir: [f32; 3],
    pub(super) org_rdir: [f32; 3],
    /// Index of the near plane per axis into Node::bounds (the far one is near ^ 1).
    pub(super) near: [usize; 3],
}

impl Ray8 {
    #[inline(always)]
    pub(super) fn new(o: Vec3, d: Vec3) -> Ray8 {
        // A zero component gets a huge finite inverse, so (b - o) * rdir never forms 0 * inf;
        // a power of two, so o * rdir is exact and the box test's fmsub(b, rdir, o rdir) is
        // exactly 0 for a plane through the origin (axis-parallel rays starting on a box face).
        let inv = Ray8::inverse;
        let rdir = [inv(d.x), inv(d.y), inv(d.z)];
        let org_rdir = [o.x * rdir[0], o.y * rdir[1], o.z * rdir[2]];
        let near = [0, 2, 4].map(|k| k + usize::from(rdir[k / 2] < 0.0));
        Ray8 { o, d, rdir, org_rdir, near }
    }

    /// 1/x, or a huge finite value of x's sign where x is (nearly) zero.
    #[inline(always)]
    pub(super) fn inverse(x: f32) -> f32 {
        const BIG: f32 = (1u128 << 100) as f32;
        if x.abs() < 1.0 / BIG { BIG.copysign(x) } else { 1.0 / x }
    }
}

pub(super) fn pack(tris: &[[Vec3; 3]], ids: &[u32]) -> Tri4 {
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

pub(super) fn tri_bounds(tris: &[[Vec3; 3]], ids: impl Iterator<Item = u32>) -> (Vec3, Vec3) {
    ids.flat_map(|i| tris[i as usize]).fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

#[inline(always)]
pub(super) fn leaf_range(c: u32) -> (usize, usize) {
    ((c & ((1 << PACK_BITS) - 1)) as usize, ((c & !LEAF) >> PACK_BITS) as usize)
}
