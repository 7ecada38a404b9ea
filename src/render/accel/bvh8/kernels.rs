//! The per-node and per-pack tests: 8 slab tests at once (float or quantised boxes) and 4
//! ray-triangle tests at once, with an AVX2 path and the portable path it must equal.
//!
//! The kernels are chosen at run time (`crate::simd`): a traversal is compiled once per
//! kernel set, generic over [`Kernels`], and the AVX2 one inside a function compiled for
//! AVX2 and FMA, so its kernels inline. An [`Avx2`] value exists only where the CPU has
//! those features, which is what makes its methods safe to call.

use glam::Vec3;

use super::RawHit;
use super::layout::*;
use super::packet::{Best8, Packet8, Span, node_span_scalar, qnode_span_scalar, tri4_closest8_by_ray};

/// The portable node test (and the AVX2 one's test oracle).
#[inline(always)]
pub(super) fn node_hits_scalar(node: &Node, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    slabs_scalar(|k, row, s| node.bounds[row][s].mul_add(ray.rdir[k], -ray.org_rdir[k]), ray, tmax, tn)
}

/// The slab test of 8 boxes: `plane(axis, row, child)` is the ray distance to a bounds row
/// (min or max of that axis); the row order is Node::bounds'.
#[inline(always)]
pub(super) fn slabs_scalar(
    plane: impl Fn(usize, usize, usize) -> f32,
    ray: &Ray8,
    tmax: f32,
    tn: &mut [f32; 8],
) -> u32 {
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

/// Which rays of a packet enter one child box before their own `tmax`: bit r as ray r's
/// `slabs_scalar` sets that child's bit. `plane(axis, row, r)` is ray r's distance to the
/// child's bounds row; `near` the packet's near rows (its rays share their signs).
#[inline(always)]
pub(super) fn rays_slab_scalar(plane: impl Fn(usize, usize, usize) -> f32, near: &[usize; 3], tmax: &[f32; 8]) -> u32 {
    let mut mask = 0;
    for (r, &tmax) in tmax.iter().enumerate() {
        let (mut n, mut f) = (0.0f32, tmax);
        for (k, &row) in near.iter().enumerate() {
            n = n.max(plane(k, row, r));
            f = f.min(plane(k, row ^ 1, r));
        }
        if n <= f {
            mask |= 1 << r;
        }
    }
    mask
}

/// `rays_slab_scalar` for a float node's child `c`.
#[inline(always)]
pub(super) fn node_rays_scalar(node: &Node, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
    let plane = |k: usize, row: usize, r: usize| node.bounds[row][c].mul_add(p.rdir[k][r], -org_rdir[k][r]);
    rays_slab_scalar(plane, &p.span.near, tmax)
}

/// `rays_slab_scalar` for a quantised node's child `c` (the arithmetic of `qnode_affine`).
#[inline(always)]
pub(super) fn qnode_rays_scalar(node: &QNode, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
    let plane = |k: usize, row: usize, r: usize| {
        let (m, b) = (node.scale[k] * p.rdir[k][r], node.lo[k].mul_add(p.rdir[k][r], -org_rdir[k][r]));
        (node.q[row][c] as f32).mul_add(m, b)
    };
    rays_slab_scalar(plane, &p.span.near, tmax)
}

/// `rays_slab_scalar` with the rays in AVX2 lanes, `slab_lanes_avx2`'s operations in its
/// order; `plane(axis, row)` gives the 8 rays' distances.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn rays_slab_avx2(
    plane: impl Fn(usize, usize) -> std::arch::x86_64::__m256,
    near: &[usize; 3],
    tmax: &[f32; 8],
) -> u32 {
    use std::arch::x86_64::*;
    let (nx, fx) = (plane(0, near[0]), plane(0, near[0] ^ 1));
    let (ny, fy) = (plane(1, near[1]), plane(1, near[1] ^ 1));
    let (nz, fz) = (plane(2, near[2]), plane(2, near[2] ^ 1));
    // SAFETY: tmax holds 8 f32s, the 32 bytes an unaligned load reads.
    let t = unsafe { _mm256_loadu_ps(tmax.as_ptr()) };
    let n = _mm256_max_ps(_mm256_max_ps(nx, ny), _mm256_max_ps(nz, _mm256_setzero_ps()));
    let f = _mm256_min_ps(_mm256_min_ps(fx, fy), _mm256_min_ps(fz, t));
    _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(n, f)) as u32
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn node_rays_avx2(node: &Node, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    let plane = |k: usize, row: usize| {
        // SAFETY: the rows are 8 f32s, the 32 bytes an unaligned load reads.
        let (rd, or) = unsafe { (_mm256_loadu_ps(p.rdir[k].as_ptr()), _mm256_loadu_ps(org_rdir[k].as_ptr())) };
        _mm256_fmsub_ps(_mm256_set1_ps(node.bounds[row][c]), rd, or)
    };
    rays_slab_avx2(plane, &p.span.near, tmax)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn qnode_rays_avx2(node: &QNode, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    let plane = |k: usize, row: usize| {
        // SAFETY: the rows are 8 f32s, the 32 bytes an unaligned load reads.
        let (rd, or) = unsafe { (_mm256_loadu_ps(p.rdir[k].as_ptr()), _mm256_loadu_ps(org_rdir[k].as_ptr())) };
        let m = _mm256_mul_ps(_mm256_set1_ps(node.scale[k]), rd);
        let b = _mm256_fmsub_ps(_mm256_set1_ps(node.lo[k]), rd, or);
        _mm256_fmadd_ps(_mm256_set1_ps(node.q[row][c] as f32), m, b)
    };
    rays_slab_avx2(plane, &p.span.near, tmax)
}

/// `slabs_scalar` 8 children at a time; `plane(axis, row)` gives the 8 distances.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn slabs_avx2(
    plane: impl Fn(usize, usize) -> std::arch::x86_64::__m256,
    ray: &Ray8,
    tmax: f32,
    tn: &mut [f32; 8],
) -> u32 {
    use std::arch::x86_64::*;
    let (near, hit) = slab_lanes_avx2(plane, ray, tmax);
    // SAFETY: tn holds 8 f32s, the 32 bytes an unaligned store writes.
    unsafe { _mm256_storeu_ps(tn.as_mut_ptr(), near) };
    _mm256_movemask_ps(hit) as u32
}

/// The entry distances of the 8 children and the lanes entered (all bits set), in registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn slab_lanes_avx2(
    plane: impl Fn(usize, usize) -> std::arch::x86_64::__m256,
    ray: &Ray8,
    tmax: f32,
) -> (std::arch::x86_64::__m256, std::arch::x86_64::__m256) {
    use std::arch::x86_64::*;
    let nx = plane(0, ray.near[0]);
    let fx = plane(0, ray.near[0] ^ 1);
    let ny = plane(1, ray.near[1]);
    let fy = plane(1, ray.near[1] ^ 1);
    let nz = plane(2, ray.near[2]);
    let fz = plane(2, ray.near[2] ^ 1);
    let near = _mm256_max_ps(_mm256_max_ps(nx, ny), _mm256_max_ps(nz, _mm256_setzero_ps()));
    let far = _mm256_min_ps(_mm256_min_ps(fx, fy), _mm256_min_ps(fz, _mm256_set1_ps(tmax)));
    (near, _mm256_cmp_ps::<_CMP_LE_OQ>(near, far))
}

/// `node_hits_scalar` with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn node_hits_avx2(node: &Node, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    let plane = |axis: usize, which: usize| {
        // SAFETY: Node is 32-byte aligned and bounds[which] is a 32-byte row of 8 f32s.
        let v = unsafe { _mm256_load_ps(node.bounds[which].as_ptr()) };
        _mm256_fmsub_ps(v, _mm256_set1_ps(ray.rdir[axis]), _mm256_set1_ps(ray.org_rdir[axis]))
    };
    slabs_avx2(plane, ray, tmax, tn)
}

/// Plane distance per axis for a quantised node: q * (scale rdir) + (lo rdir - o rdir).
#[inline(always)]
pub(super) fn qnode_affine(node: &QNode, ray: &Ray8, axis: usize) -> (f32, f32) {
    (node.scale[axis] * ray.rdir[axis], node.lo[axis].mul_add(ray.rdir[axis], -ray.org_rdir[axis]))
}

#[inline(always)]
pub(super) fn qnode_hits_scalar(node: &QNode, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    let plane = |k, row: usize, s: usize| {
        let (m, c) = qnode_affine(node, ray, k);
        (node.q[row][s] as f32).mul_add(m, c)
    };
    slabs_scalar(plane, ray, tmax, tn)
}

/// `qnode_hits_scalar` with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn qnode_hits_avx2(node: &QNode, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    let plane = |axis: usize, which: usize| {
        let (m, c) = qnode_affine(node, ray, axis);
        // SAFETY: q[which] is 8 bytes, what the 64-bit load reads (no alignment needed).
        let q8 = unsafe { _mm_loadl_epi64(node.q[which].as_ptr() as *const __m128i) };
        let q = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(q8));
        _mm256_fmadd_ps(q, _mm256_set1_ps(m), _mm256_set1_ps(c))
    };
    slabs_avx2(plane, ray, tmax, tn)
}

/// How far outside a triangle (in barycentric units) a hit still counts. Möller-Trumbore
/// computes the barycentrics of the two triangles that share an edge by different roundings,
/// so a ray exactly on the edge can find both slightly negative and pass between them (seen:
/// one ray in 1,024 of a pixel through a glTF sphere's front, which then saw the inside of
/// its back). A few ulps of tolerance close the crack; a hit this far past an edge moves
/// the surface by a millionth of the triangle, and the closest of the two hits is kept.
const EDGE_EPSILON: f32 = 1.0 / (1 << 20) as f32;

/// Nearest lane hit with t in [0, tmax): the obvhs `RtTriangle::intersect` arithmetic,
/// lane by lane, with the edge tolerance above.
#[inline(always)]
pub(super) fn tri4_closest_scalar(p: &Tri4, ray: &Ray8, tmax: f32) -> Option<RawHit> {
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
        if inv_det != 0.0 && u.min(v).min(w) >= -EDGE_EPSILON {
            let t = ng.dot(c) * inv_det;
            if t >= 0.0 && t < tmax {
                tmax = t;
                best = Some((t, p.id[l], u, v));
            }
        }
    }
    best
}

/// `tri4_closest_scalar` 4 lanes at a time (SSE4.1, part of every AVX2 CPU).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn tri4_closest_sse(p: &Tri4, ray: &Ray8, tmax: f32) -> Option<RawHit> {
    use std::arch::x86_64::*;
    {
        // SAFETY: Tri4 is 16-byte aligned and each of its rows is 4 f32s (16 bytes).
        let ld = |a: &[f32; 4]| unsafe { _mm_load_ps(a.as_ptr()) };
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
        // u, v, w >= -EDGE_EPSILON, det non-zero, t in [0, tmax).
        let inside = _mm_cmpge_ps(_mm_min_ps(_mm_min_ps(u, v), w), _mm_set1_ps(-EDGE_EPSILON));
        let ok = _mm_andnot_ps(
            _mm_cmpeq_ps(inv_det, _mm_setzero_ps()),
            _mm_and_ps(inside, _mm_and_ps(_mm_cmpge_ps(t, _mm_setzero_ps()), _mm_cmplt_ps(t, _mm_set1_ps(tmax)))),
        );
        let mut m = _mm_movemask_ps(ok) as u32;
        if m == 0 {
            return None;
        }
        let mut ta = [0f32; 4];
        let mut ua = [0f32; 4];
        let mut va = [0f32; 4];
        // SAFETY: each array holds the 4 f32s an unaligned 128-bit store writes.
        unsafe {
            _mm_storeu_ps(ta.as_mut_ptr(), t);
            _mm_storeu_ps(ua.as_mut_ptr(), u);
            _mm_storeu_ps(va.as_mut_ptr(), v);
        }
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

/// `node_span_scalar` with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn node_span_avx2(node: &Node, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: Node is 32-byte aligned and each bounds row is 8 f32s (32 bytes).
    let row = |which: usize| unsafe { _mm256_load_ps(node.bounds[which].as_ptr()) };
    span_lanes_avx2(|k| span_planes_avx2(row(s.near[k]), row(s.near[k] ^ 1), s, k), tmax, dist)
}

/// `qnode_span_scalar` with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn qnode_span_avx2(node: &QNode, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
    use std::arch::x86_64::*;
    let row = |which: usize| {
        // SAFETY: q[which] is 8 bytes, what the 64-bit load reads (no alignment needed).
        let q8 = unsafe { _mm_loadl_epi64(node.q[which].as_ptr() as *const __m128i) };
        let q = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(q8));
        _mm256_fmadd_ps(q, _mm256_set1_ps(node.scale[which / 2]), _mm256_set1_ps(node.lo[which / 2]))
    };
    span_lanes_avx2(|k| span_planes_avx2(row(s.near[k]), row(s.near[k] ^ 1), s, k), tmax, dist)
}

/// `span_near` and `span_far` of axis k's near and far bounds, 8 children at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn span_planes_avx2(
    n: std::arch::x86_64::__m256,
    f: std::arch::x86_64::__m256,
    s: &Span,
    k: usize,
) -> (std::arch::x86_64::__m256, std::arch::x86_64::__m256) {
    use std::arch::x86_64::*;
    let [rl, rh] = s.rdir[k].map(|x| _mm256_set1_ps(x));
    let m = _mm256_set1_ps(s.margin[k]);
    let xn = _mm256_sub_ps(n, _mm256_set1_ps(s.o_near[k]));
    let xf = _mm256_sub_ps(f, _mm256_set1_ps(s.o_far[k]));
    (
        _mm256_sub_ps(_mm256_min_ps(_mm256_mul_ps(xn, rl), _mm256_mul_ps(xn, rh)), m),
        _mm256_add_ps(_mm256_max_ps(_mm256_mul_ps(xf, rl), _mm256_mul_ps(xf, rh)), m),
    )
}

/// The slab test from each axis's (least near, greatest far) plane distances.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn span_lanes_avx2(
    plane: impl Fn(usize) -> (std::arch::x86_64::__m256, std::arch::x86_64::__m256),
    tmax: f32,
    dist: &mut [f32; 8],
) -> u32 {
    use std::arch::x86_64::*;
    let (nx, fx) = plane(0);
    let (ny, fy) = plane(1);
    let (nz, fz) = plane(2);
    let near = _mm256_max_ps(_mm256_max_ps(nx, ny), _mm256_max_ps(nz, _mm256_setzero_ps()));
    let far = _mm256_min_ps(_mm256_min_ps(fx, fy), _mm256_min_ps(fz, _mm256_set1_ps(tmax)));
    // SAFETY: dist holds 8 f32s, the 32 bytes an unaligned store writes.
    unsafe { _mm256_storeu_ps(dist.as_mut_ptr(), near) };
    _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32
}

/// `tri4_closest8_by_ray` with the rays in AVX2 lanes: each of the pack's triangles against
/// the 8 rays, with `tri4_closest_sse`'s operations in its order (so each ray gets the bits
/// its single-ray test gives it), a lane's nearest kept as a strict minimum in lane order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn tri4_closest8_avx2(pk: &Tri4, p: &Packet8, best: &mut Best8) {
    use std::arch::x86_64::*;
    // SAFETY: every row is 8 f32s (32 bytes), what an unaligned 256-bit load reads; Best8's
    // rows are 32-byte aligned.
    unsafe {
        let ld = |a: &[f32; 8]| _mm256_loadu_ps(a.as_ptr());
        let (ox, oy, oz) = (ld(&p.o[0]), ld(&p.o[1]), ld(&p.o[2]));
        let (dx, dy, dz) = (ld(&p.d[0]), ld(&p.d[1]), ld(&p.d[2]));
        let mut bt = _mm256_load_ps(best.t.as_ptr());
        let mut bu = _mm256_load_ps(best.u.as_ptr());
        let mut bv = _mm256_load_ps(best.v.as_ptr());
        let mut bid = _mm256_load_ps(best.id.as_ptr().cast());
        let one = _mm256_set1_ps(1.0);
        let zero = _mm256_setzero_ps();
        let eps = _mm256_set1_ps(-EDGE_EPSILON);
        for l in 0..4 {
            let g = |a: &[[f32; 4]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
            let (v0, ne1, e2) = (g(&pk.v0), g(&pk.ne1), g(&pk.e2));
            // ng = ne1 x e2 in f32, as the SSE lanes compute it.
            let ng = [ne1.y * e2.z - e2.y * ne1.z, ne1.z * e2.x - e2.z * ne1.x, ne1.x * e2.y - e2.x * ne1.y];
            let cx = _mm256_sub_ps(_mm256_set1_ps(v0.x), ox);
            let cy = _mm256_sub_ps(_mm256_set1_ps(v0.y), oy);
            let cz = _mm256_sub_ps(_mm256_set1_ps(v0.z), oz);
            let rx = _mm256_sub_ps(_mm256_mul_ps(dy, cz), _mm256_mul_ps(dz, cy));
            let ry = _mm256_sub_ps(_mm256_mul_ps(dz, cx), _mm256_mul_ps(dx, cz));
            let rz = _mm256_sub_ps(_mm256_mul_ps(dx, cy), _mm256_mul_ps(dy, cx));
            let dot = |ax: __m256, ay: __m256, az: __m256, b: [f32; 3]| {
                _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(ax, _mm256_set1_ps(b[0])), _mm256_mul_ps(ay, _mm256_set1_ps(b[1]))),
                    _mm256_mul_ps(az, _mm256_set1_ps(b[2])),
                )
            };
            let den = dot(dx, dy, dz, ng);
            let inv_det = _mm256_div_ps(one, den);
            let u = _mm256_mul_ps(dot(rx, ry, rz, e2.to_array()), inv_det);
            let v = _mm256_mul_ps(dot(rx, ry, rz, ne1.to_array()), inv_det);
            let w = _mm256_sub_ps(_mm256_sub_ps(one, u), v);
            let t = _mm256_mul_ps(dot(cx, cy, cz, ng), inv_det);
            let inside = _mm256_cmp_ps::<_CMP_GE_OQ>(_mm256_min_ps(_mm256_min_ps(u, v), w), eps);
            let ok = _mm256_andnot_ps(
                _mm256_cmp_ps::<_CMP_EQ_OQ>(inv_det, zero),
                _mm256_and_ps(
                    inside,
                    _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(t, zero), _mm256_cmp_ps::<_CMP_LT_OQ>(t, bt)),
                ),
            );
            bt = _mm256_blendv_ps(bt, t, ok);
            bu = _mm256_blendv_ps(bu, u, ok);
            bv = _mm256_blendv_ps(bv, v, ok);
            bid = _mm256_blendv_ps(bid, _mm256_castsi256_ps(_mm256_set1_epi32(pk.id[l] as i32)), ok);
        }
        _mm256_store_ps(best.t.as_mut_ptr(), bt);
        _mm256_store_ps(best.u.as_mut_ptr(), bu);
        _mm256_store_ps(best.v.as_mut_ptr(), bv);
        _mm256_store_ps(best.id.as_mut_ptr().cast(), bid);
    }
}

/// The three tests a traversal needs, for one instruction set.
pub(super) trait Kernels: Copy {
    /// Bit s set when the ray enters child s's box at t <= tmax; tn gets the entry distances.
    fn node_hits(self, node: &Node, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32;
    fn qnode_hits(self, node: &QNode, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32;
    /// Nearest lane hit with t in [0, tmax).
    fn tri4_closest(self, p: &Tri4, ray: &Ray8, tmax: f32) -> Option<RawHit>;
    /// `tri4_closest` for each ray of a packet, lowering the rays' `best` where it hits.
    fn tri4_closest8(self, pk: &Tri4, p: &Packet8, best: &mut Best8) {
        tri4_closest8_by_ray(self, pk, p, best)
    }
    /// The span test of a packet (`Span`): every lane one of its rays enters, perhaps more.
    fn node_span(self, node: &Node, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
        node_span_scalar(node, s, tmax, dist)
    }
    fn qnode_span(self, node: &QNode, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
        qnode_span_scalar(node, s, tmax, dist)
    }
    /// Which rays of a packet enter child `c` before their own `tmax` (`org_rdir`: each
    /// ray's o × rdir), bit r as ray r's own `node_hits` sets bit c.
    fn node_rays(self, node: &Node, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
        node_rays_scalar(node, c, p, org_rdir, tmax)
    }
    fn qnode_rays(self, node: &QNode, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
        qnode_rays_scalar(node, c, p, org_rdir, tmax)
    }
}

/// The portable kernels (any CPU).
#[derive(Clone, Copy)]
pub(super) struct Portable;

impl Kernels for Portable {
    #[inline(always)]
    fn node_hits(self, node: &Node, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        node_hits_scalar(node, ray, tmax, tn)
    }
    #[inline(always)]
    fn qnode_hits(self, node: &QNode, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        qnode_hits_scalar(node, ray, tmax, tn)
    }
    #[inline(always)]
    fn tri4_closest(self, p: &Tri4, ray: &Ray8, tmax: f32) -> Option<RawHit> {
        tri4_closest_scalar(p, ray, tmax)
    }
}

/// The AVX2 kernels; a value is proof that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(super) struct Avx2(());

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// The kernels, if the CPU has AVX2 and FMA and `BAKE_SIMD` allows them.
    pub(super) fn detect() -> Option<Avx2> {
        (crate::simd::level() >= crate::simd::Level::Avx2).then_some(Avx2(()))
    }

    /// The kernels if the CPU has them, whatever `BAKE_SIMD` says (for tests of both paths).
    #[cfg(test)]
    pub(super) fn detect_cpu() -> Option<Avx2> {
        (std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")).then_some(Avx2(()))
    }
}

#[cfg(target_arch = "x86_64")]
impl Kernels for Avx2 {
    #[inline(always)]
    fn node_hits(self, node: &Node, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        // SAFETY: an Avx2 value exists only where the CPU has AVX2 and FMA (`detect`).
        unsafe { node_hits_avx2(node, ray, tmax, tn) }
    }
    #[inline(always)]
    fn qnode_hits(self, node: &QNode, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        // SAFETY: as in node_hits.
        unsafe { qnode_hits_avx2(node, ray, tmax, tn) }
    }
    #[inline(always)]
    fn tri4_closest(self, p: &Tri4, ray: &Ray8, tmax: f32) -> Option<RawHit> {
        // SAFETY: as in node_hits.
        unsafe { tri4_closest_sse(p, ray, tmax) }
    }
    #[inline(always)]
    fn tri4_closest8(self, pk: &Tri4, p: &Packet8, best: &mut Best8) {
        // SAFETY: as in node_hits.
        unsafe { tri4_closest8_avx2(pk, p, best) }
    }
    #[inline(always)]
    fn node_span(self, node: &Node, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
        // SAFETY: as in node_hits.
        unsafe { node_span_avx2(node, s, tmax, dist) }
    }
    #[inline(always)]
    fn qnode_span(self, node: &QNode, s: &Span, tmax: f32, dist: &mut [f32; 8]) -> u32 {
        // SAFETY: as in node_hits.
        unsafe { qnode_span_avx2(node, s, tmax, dist) }
    }
    #[inline(always)]
    fn node_rays(self, node: &Node, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
        // SAFETY: as in node_hits.
        unsafe { node_rays_avx2(node, c, p, org_rdir, tmax) }
    }
    #[inline(always)]
    fn qnode_rays(self, node: &QNode, c: usize, p: &Packet8, org_rdir: &[[f32; 8]; 3], tmax: &[f32; 8]) -> u32 {
        // SAFETY: as in node_hits.
        unsafe { qnode_rays_avx2(node, c, p, org_rdir, tmax) }
    }
}
