//! Unidirectional path tracing with next-event estimation and multiple importance sampling
//! (power heuristic), following Mitsuba 3's `path` integrator so results are comparable:
//! `max_depth` counts path segments including the camera ray; Russian roulette starts at
//! `rr_depth` with continuation probability min(max throughput × η², 0.95), η the product of
//! the refractions' relative indices (so a path inside glass is not killed for the 1/η² its
//! radiance carries).
//!
//! Written once, over the lane type `F` (`simd::lanes`): a pixel's samples go through the loop
//! together, one per lane, eight at a time on AVX2 (`F8`) and one at a time elsewhere (`f32`).
//! A lane computes what the width-1 loop computes for its sample, operation for operation,
//! so every width renders the same bits (tests/cli.rs checks). Lanes whose paths end idle
//! until all have; lanes that hit different materials or sample different lights take each
//! kind's code under a mask (`Bsdfs`, `Lights::sample`). What must load per lane (the rays'
//! traversals, the materials' textures, the lights' picks) goes a lane at a time.
//!
//! At each vertex one light is picked (by power, `light/sampler.rs`) and sampled, and with
//! `light_strategy = "all"` every light but the emissive triangles is sampled too; a delta
//! light gets weight 1, any other is weighted against BSDF sampling, and a BSDF-sampled ray
//! that finds an emitter or escapes to a light at infinity is weighted the other way. A
//! delta BSDF (mirror, smooth glass) does no next-event estimation.
//!
//! Sample dimensions per path vertex, three 2D numbers in order: the light (its first
//! coordinate picks the light and, rescaled, places the point on it with the second), the
//! BSDF lobe and Russian roulette (together), the BSDF direction. They are drawn whether or
//! not they are used, so the dimensions stay aligned from path to path.
//!
//! Alpha (mask and blend): a ray passes through a surface where its coverage says so (a
//! stochastic choice for blend, by a hash that takes no sampler dimension) without counting a
//! bounce; shadow rays multiply the transmittance of every such surface they cross.

use glam::Vec3;

use super::super::Renderer;
use super::super::accel::{Hit, offset_ray_origin};
use super::super::bsdf::{BsdfLanes, Bsdfs, Frame};
use super::super::interaction::{Hits, Interactions, geometric_normal};
use super::super::light::LightCtx;
use super::super::sampler::{FrameSampler, Sampler, StreamPosition};
use super::{FirstHit, PathResult};
use crate::eval::world::FLAT;
use crate::simd::lanes::{self, MAX, Mask, Real, Soa3, V3, lanes_of, power_heuristic};

/// Surfaces a ray may pass through before it is given up (a stack of leaves).
const MAX_ALPHA_CROSSINGS: u32 = 64;

/// A pixel's camera rays in lanes 0..n, with their hits where the pixel loop traced them
/// together (`Bvh::intersect8`), and their times in the shutter.
pub(crate) struct CameraRays {
    pub o: [Vec3; MAX],
    pub d: [Vec3; MAX],
    pub time: [f32; MAX],
    pub hits: Option<[Option<Hit>; MAX]>,
    pub n: usize,
}

/// The sample streams of a pixel's lanes: lane j draws sample `first + j`'s, from where its
/// camera's numbers left it (`at[j]`).
pub(crate) struct Streams<'a> {
    pub fs: &'a FrameSampler,
    pub smp: &'a mut Sampler,
    pub x: u32,
    pub y: u32,
    pub pixel: u64,
    pub first: u32,
    pub at: [StreamPosition; MAX],
    /// The lane whose stream `smp` stands in (`usize::MAX`: none).
    current: usize,
}

impl<'a> Streams<'a> {
    pub(crate) fn new(
        fs: &'a FrameSampler,
        smp: &'a mut Sampler,
        (x, y, pixel): (u32, u32, u64),
        first: u32,
        at: [StreamPosition; MAX],
    ) -> Self {
        Streams { fs, smp, x, y, pixel, first, at, current: usize::MAX }
    }

    /// Makes the sampler lane j's stream.
    #[inline]
    fn enter(&mut self, j: usize) {
        if self.current != j {
            if self.current != usize::MAX {
                self.at[self.current] = self.smp.position();
            }
            self.fs.restart(self.smp, self.x, self.y, self.pixel, self.first + j as u32);
            self.smp.resume(self.at[j]);
            self.current = j;
        }
    }

    /// Lane j's next vertex numbers (`Sampler::next_vertex` of its stream).
    #[inline]
    fn lane(&mut self, j: usize) -> [(f32, f32); 3] {
        self.enter(j);
        self.smp.next_vertex()
    }

    /// A number from lane j's hash at its stream's place, taking no dimension.
    #[inline]
    fn hash_1d(&mut self, j: usize, salt: u64) -> f32 {
        self.enter(j);
        self.smp.hash_1d(salt)
    }

    /// The numbers of vertex `depth` of the lanes `live` (the others' are filler): eight
    /// lanes' at once where the sampler draws them so (`Sampler::vertex_x8`; every lane's
    /// stream stands at the same dimension, their cameras drew alike), else a lane at a time.
    /// [light x, light y, lobe, roulette, direction x, direction y].
    #[inline(always)]
    fn vertex<F: Real>(&mut self, depth: u32, live: u32) -> [F; 6] {
        let mut v = [[0f32; MAX]; 6];
        if F::W == 8 && self.current == usize::MAX && self.smp.draws_x8(self.first) {
            if depth == 0 && self.at[0].ahead().is_some() {
                for (j, at) in self.at.iter().enumerate() {
                    let a = at.ahead().unwrap_or([(0.0, 0.0); 3]);
                    for k in 0..3 {
                        (v[2 * k][j], v[2 * k + 1][j]) = a[k];
                    }
                }
                for at in &mut self.at {
                    *at = at.skip_ahead();
                }
                return lanes6(&v);
            }
            let dim = self.at[0].dim();
            if let Some(x8) = self.smp.vertex_x8(self.first, dim) {
                for at in &mut self.at {
                    *at = at.advanced(3);
                }
                return lanes6(&x8);
            }
        }
        for j in lanes_of(live) {
            let [(a, b), (c, d), (e, f)] = self.lane(j);
            (v[0][j], v[1][j], v[2][j], v[3][j], v[4][j], v[5][j]) = (a, b, c, d, e, f);
        }
        lanes6(&v)
    }
}

/// Six lane arrays as lanes (no `array::map`: its closure would be compiled without the
/// caller's AVX2).
#[inline(always)]
fn lanes6<F: Real>(v: &[[f32; MAX]; 6]) -> [F; 6] {
    [
        F::from_array(&v[0]),
        F::from_array(&v[1]),
        F::from_array(&v[2]),
        F::from_array(&v[3]),
        F::from_array(&v[4]),
        F::from_array(&v[5]),
    ]
}

/// A light sample per lane to take at a vertex: lane j samples light `ks[j]`, picked with
/// probability `pmf`, with numbers `u`, where `live`.
struct Nee<F: Real> {
    ks: [u32; MAX],
    pmf: F,
    u: (F, F),
    live: u32,
    /// The lanes' vertices lie close together (a pixel's first hits), so that their shadow
    /// rays to one light are alike.
    alike: bool,
}

/// The stages of the path loop compiled as functions of their own at each width (the loop
/// inlines everything else): the whole of a vertex in one function spilled its registers
/// across the stack. At width 8 they are compiled with AVX2, which the lane type's
/// operations need to inline.
trait Stages: Real {
    /// `Renderer::direct`.
    fn direct(r: &Renderer, ctx: &LightCtx, at: &Vertex<Self>, nee: &Nee<Self>, time: &[f32; MAX]) -> V3<Self>;
}

impl Stages for f32 {
    #[inline(always)]
    fn direct(r: &Renderer, ctx: &LightCtx, at: &Vertex<f32>, nee: &Nee<f32>, time: &[f32; MAX]) -> V3<f32> {
        r.direct(ctx, at, nee, time)
    }
}

#[cfg(target_arch = "x86_64")]
impl Stages for crate::simd::x8::F8 {
    #[inline(always)]
    fn direct(r: &Renderer, ctx: &LightCtx, at: &Vertex<Self>, nee: &Nee<Self>, time: &[f32; MAX]) -> V3<Self> {
        // SAFETY: F8 values exist only below an `Avx2` proof (`li_avx2`).
        unsafe { r.direct_avx2(ctx, at, nee, time) }
    }
}

/// A path vertex's place and frame in lanes, for next-event estimation.
struct Vertex<'b, F: Real> {
    p: V3<F>,
    frame: Frame<F>,
    /// wo in the frame.
    lo: V3<F>,
    bsdfs: &'b BsdfLanes<F>,
    throughput: V3<F>,
}

impl Renderer {
    /// Radiance along each of the camera rays `rays` (lane j: sample `streams.first + j`) and
    /// their first hits, at this renderer's width.
    pub(crate) fn li(&self, rays: &CameraRays, streams: &mut Streams) -> [PathResult; MAX] {
        #[cfg(target_arch = "x86_64")]
        if let Some(avx2) = self.lanes {
            // SAFETY: an `Avx2` value exists only where the CPU has AVX2 and FMA.
            return unsafe { self.li_avx2(avx2, rays, streams) };
        }
        // One lane at a time: lane j's rays and stream as lane 0.
        let mut out = [PathResult::NONE; MAX];
        for j in 0..rays.n {
            let one = CameraRays {
                o: lane0(rays.o[j]),
                d: lane0(rays.d[j]),
                time: lane0(rays.time[j]),
                hits: rays.hits.map(|h| lane0(h[j])),
                n: 1,
            };
            let at = lane0(streams.at[j]);
            let mut s = Streams::new(
                streams.fs,
                streams.smp,
                (streams.x, streams.y, streams.pixel),
                streams.first + j as u32,
                at,
            );
            out[j] = self.li_lanes::<f32>(&one, &mut s)[0];
        }
        out
    }

    /// # Safety
    /// The CPU must have AVX2 and FMA (`_proof` says so).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn li_avx2(
        &self,
        _proof: crate::simd::x8::Avx2,
        rays: &CameraRays,
        streams: &mut Streams,
    ) -> [PathResult; MAX] {
        self.li_lanes::<crate::simd::x8::F8>(rays, streams)
    }

    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline(never)]
    unsafe fn direct_avx2(
        &self,
        ctx: &LightCtx,
        at: &Vertex<crate::simd::x8::F8>,
        nee: &Nee<crate::simd::x8::F8>,
        time: &[f32; MAX],
    ) -> V3<crate::simd::x8::F8> {
        self.direct(ctx, at, nee, time)
    }

    /// The path loop, for the lanes 0..rays.n of width `F`.
    #[inline(always)]
    fn li_lanes<F: Stages>(&self, rays: &CameraRays, streams: &mut Streams) -> [PathResult; MAX] {
        let max_depth = self.settings.max_depth.unwrap_or(u32::MAX);
        let rr_depth = self.settings.rr_depth;
        let motion = self.moving();
        let ctx = LightCtx { world: &self.world, materials: &self.materials, motion };
        let time = &rays.time;
        let (zero, one) = (F::zero(), F::one());
        let mut origin = V3::<F>::from_lanes(&rays.o);
        let mut dir = V3::<F>::from_lanes(&rays.d);
        let mut l = V3::<F>::zero();
        let mut throughput = V3::<F>::splat(Vec3::ONE);
        let mut eta = one;
        let mut prev_pdf = zero;
        // After a delta lobe (or at the camera), an emitter the ray finds gets the whole
        // weight: light sampling could not have found it.
        let mut prev_delta = F::M::splat(true);
        let mut live: u32 = (1u32 << rays.n) - 1;
        let mut first = [None; MAX];
        let mut hit_any = 0u32;
        let mut depth: u32 = 0; // index of the current path vertex; segments so far = depth + 1
        loop {
            // This vertex's numbers are drawn before the rays are traced: they do not depend
            // on the hits, so the processor computes them while the traversals run.
            let [ulx, uly, mut uc, rr, ubx, uby] = streams.vertex::<F>(depth, live);
            let mut hits = Hits::default();
            let mut dist = [0f32; MAX];
            let mut found = 0u32;
            let (o, d) = (origin.soa(), dir.soa());
            for j in lanes_of(live) {
                match &rays.hits {
                    Some(h) if depth == 0 => {
                        if let Some(h) = &h[j] {
                            hits.set(j, h);
                            dist[j] = h.t;
                            found |= 1 << j;
                        }
                    }
                    // Without alpha a ray stops at its first hit.
                    _ if !self.has_alpha => {
                        if let Some(h) = self.accel.intersect_at(o.get(j), d.get(j), f32::INFINITY, time[j]) {
                            hits.set(j, &h);
                            dist[j] = h.t;
                            found |= 1 << j;
                        }
                    }
                    _ => {
                        if let Some((h, t)) =
                            self.trace(o.get(j), d.get(j), &mut |salt| streams.hash_1d(j, salt), time[j])
                        {
                            hits.set(j, &h);
                            dist[j] = t;
                            found |= 1 << j;
                        }
                    }
                }
            }
            if live & !found != 0 {
                self.escaped(&mut l, throughput, dir, prev_delta, prev_pdf, live & !found, time);
            }
            live = found;
            if depth == 0 {
                hit_any = found;
            }
            if live == 0 {
                break;
            }
            let si = Interactions::<F>::new(
                &self.world,
                &self.normals,
                motion,
                &hits,
                dir,
                live,
                time,
                Some(&self.material_flags),
            );

            // What the surfaces emit back along the rays (few lanes: each alone).
            let (mut le, mut pdf_light, mut emits) = (Soa3::ZERO, [0f32; MAX], 0u32);
            if si.emits & live != 0 {
                let cos_out = si.cos_out.to_array();
                for j in lanes_of(live) {
                    let e = self.materials[si.material[j] as usize].emitted(cos_out[j], si.uv0[j], si.uv1[j]);
                    if e == Vec3::ZERO {
                        continue;
                    }
                    le.set(j, e);
                    emits |= 1 << j;
                    // Emitters are never instanced (`eval::world::instanced`).
                    if let Some(k) = self.lights.area_light_of(si.triangle[j]).filter(|_| si.instance[j] == FLAT) {
                        pdf_light[j] = self.light_sampler.pmf(k as usize)
                            * self.lights.all[k as usize].pdf_hit(&ctx, dist[j], cos_out[j], time[j]);
                    }
                }
            }
            if emits != 0 {
                let w = F::select(prev_delta, one, power_heuristic(prev_pdf, F::from_array(&pdf_light)));
                let add = l + throughput * le.load() * w;
                l = V3::select(F::M::from_bits(emits), add, l);
            }
            if depth + 1 >= max_depth {
                break;
            }

            // The BSDFs and their frames (`Material::bsdf`): the shading normals (a normal
            // map's a lane at a time), turned to the side of `wo` as Mitsuba decides it (by
            // the shading normal, by the geometric one where that is tangent), then each
            // lane's BSDF; a lane whose surface scatters nothing ends.
            let wo = -dir;
            // Every lane's texture loads started before any lane waits on its own.
            if (si.textured & live).count_ones() > 1 {
                for j in lanes_of(si.textured & live) {
                    self.materials[si.material[j] as usize].prefetch(si.uv0[j], si.uv1[j]);
                }
            }
            let mut ns = si.ns;
            if si.mapped & live != 0 {
                let mut mapped = Soa3::ZERO;
                for j in lanes_of(si.mapped & live) {
                    mapped.set(j, self.materials[si.material[j] as usize].shading_normal(&si.lane(j)));
                }
                ns = V3::select(F::M::from_bits(si.mapped & live), mapped.load(), ns);
            }
            let cos_s = wo.dot(ns);
            let front = (cos_s.ne(zero) & cos_s.gt(zero)) | (cos_s.eq(zero) & si.cos_out.gt(zero));
            let ns = V3::select(front, ns, -ns);
            let ng = V3::select(wo.dot(si.ng).ge(zero), si.ng, -si.ng);
            let mut uc_a = uc.to_array();
            let mut bsdfs = Bsdfs::empty();
            let mut albedo = Soa3::ZERO;
            let mut scatters = 0u32;
            let front_bits = front.bits();
            for j in lanes_of(live) {
                let mat = &self.materials[si.material[j] as usize];
                let front = front_bits >> j & 1 != 0;
                if let Some(b) = mat.bsdf(si.uv0[j], si.uv1[j], si.has_uv[j], front, &mut uc_a[j]) {
                    bsdfs.set(j, &b);
                    if depth == 0 {
                        albedo.set(j, b.albedo());
                    }
                    scatters |= 1 << j;
                }
            }
            live &= scatters;
            if live == 0 {
                break;
            }
            uc = F::from_array(&uc_a);
            let frame = Frame::new(ns, ng);
            if depth == 0 {
                let n = ns.soa();
                for j in lanes_of(live) {
                    first[j] = Some(FirstHit { albedo: albedo.get(j), normal: n.get(j), depth: dist[j] });
                }
            }
            let lo = frame.local(wo);
            let lanes = bsdfs.load::<F>();
            let at = Vertex { p: si.p, frame, lo, bsdfs: &lanes, throughput };

            // Next-event estimation, where the BSDF is not a delta: the lights every vertex
            // samples (each with the same numbers: their estimates need not be independent),
            // then the pick (`LightSampler::pick`), each added in that order.
            let nee = live & !bsdfs.delta;
            let alike = depth == 0;
            if nee != 0 {
                for &k in self.light_sampler.every() {
                    l = l + F::direct(
                        self,
                        &ctx,
                        &at,
                        &Nee { ks: [k; MAX], pmf: one, u: (ulx, uly), live: nee, alike },
                        time,
                    );
                }
                if !self.light_sampler.is_empty() {
                    let (mut ks, mut pmf, mut u0) = ([0u32; MAX], [0f32; MAX], [0f32; MAX]);
                    let ux = ulx.to_array();
                    for j in lanes_of(nee) {
                        let (k, p, u) = self.light_sampler.pick(ux[j]);
                        (ks[j], pmf[j], u0[j]) = (k as u32, p, u);
                    }
                    let nee = Nee { ks, pmf: F::from_array(&pmf), u: (F::from_array(&u0), uly), live: nee, alike };
                    l = l + F::direct(self, &ctx, &at, &nee, time);
                }
            }

            // The bounce and Russian roulette.
            let bs = lanes.sample(&frame, lo, uc, (ubx, uby), F::M::from_bits(live));
            let mut go = bs.valid;
            prev_pdf = bs.pdf;
            prev_delta = bs.delta;
            throughput = throughput * bs.weight;
            eta = eta * bs.eta;
            depth += 1;
            if depth >= rr_depth {
                let q = (throughput.max_element() * eta * eta).min(F::splat(0.95));
                go = go & !rr.ge(q);
                throughput = throughput / q;
            }
            go = go & !(throughput.max_element().le(zero) | throughput.is_nan());
            live &= go.bits();
            if live == 0 {
                break;
            }
            // Rays leave from the side of `wo` (every reflection) or the other (transmission).
            let up = bs.wi.dot(frame.ng).ge(zero);
            origin = lanes::offset_ray_origin(si.p, V3::select(up, frame.ng, -frame.ng));
            dir = bs.wi;
        }
        let radiance = l.soa();
        std::array::from_fn(|j| PathResult { radiance: radiance.get(j), first: first[j], hit: hit_any >> j & 1 != 0 })
    }

    /// Adds to `l`, in the lanes `escaped`, what their rays along `dir` with `throughput`
    /// gather from the lights at infinity, the last BSDF samples' densities `prev_pdf` weighing
    /// it against light sampling (`prev_delta`: the sample was a delta lobe's, or the camera's).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn escaped<F: Real>(
        &self,
        l: &mut V3<F>,
        throughput: V3<F>,
        dir: V3<F>,
        prev_delta: F::M,
        prev_pdf: F,
        escaped: u32,
        time: &[f32; MAX],
    ) {
        for &k in &self.lights.infinite {
            // After a delta lobe the weight is 1 and the light's density is not needed.
            let with_pdf = escaped & !prev_delta.bits();
            let (le, pdf) = self.lights.le_pdf::<F>(k, dir, escaped, with_pdf, time);
            let pmf = F::splat(self.light_sampler.pmf(k as usize));
            let w = F::select(prev_delta, F::one(), power_heuristic(prev_pdf, pmf * pdf));
            let add = F::M::from_bits(escaped) & !le.is_zero();
            *l = V3::select(add, *l + throughput * le * w, *l);
        }
    }

    /// Next-event estimation in the lanes `live` of the light `ks[j]`, sampled with
    /// probability `pmf` with numbers `u` at the vertices `at`: the radiance each scatters
    /// towards its `wo`, times the path's throughput (zero where the light is hidden or the
    /// lane is not live).
    #[inline(always)]
    fn direct<F: Real>(&self, ctx: &LightCtx, at: &Vertex<F>, nee: &Nee<F>, time: &[f32; MAX]) -> V3<F> {
        let Nee { ks, pmf, u, live, alike } = nee;
        let (ks, pmf, u, live) = (ks, *pmf, *u, *live);
        let zero = F::zero();
        let ls = self.lights.sample::<F>(ctx, ks, at.p, u, live, time);
        let (f, bsdf_pdf) = at.bsdfs.eval(&at.frame, at.lo, ls.wi, F::M::from_bits(live) & ls.valid);
        let ok = F::M::from_bits(live) & ls.valid & !(f.is_zero() | pmf.le(zero));
        if ok.none() {
            return V3::zero();
        }
        let tmax = F::select(ls.dist.is_finite(), ls.dist * F::splat(1.0 - 1e-4), F::splat(f32::INFINITY));
        // Shadow rays leave from the side they go to (transmission: the other side).
        let ng = at.frame.ng;
        let from = lanes::offset_ray_origin(at.p, V3::select(ls.wi.dot(ng).ge(zero), ng, -ng));
        let t = tmax.to_array();
        let mut tr = [0f32; MAX];
        if self.has_alpha {
            let (o, d) = (from.soa(), ls.wi.soa());
            for j in lanes_of(ok.bits()) {
                tr[j] = self.transmittance(o.get(j), d.get(j), t[j], time[j]);
            }
        } else {
            // The lanes that sample one light together (their rays are alike: from one
            // pixel's points to one light), as packets where that pays (`Bvh::occluded8`).
            let (o, d) = (from.lanes(), ls.wi.lanes());
            let (mut left, mut blocked) = (ok.bits(), 0u32);
            while left != 0 {
                let k = ks[left.trailing_zeros() as usize];
                let group = if *alike && self.lights.all[k as usize].focused() {
                    lanes_of(left).filter(|&j| ks[j] == k).fold(0u32, |m, j| m | 1 << j)
                } else {
                    1 << left.trailing_zeros()
                };
                blocked |= self.accel.occluded8(&o, &d, &t, group, time);
                left &= !group;
            }
            for j in lanes_of(ok.bits() & !blocked) {
                tr[j] = 1.0;
            }
        }
        let tr = F::from_array(&tr);
        let pdf_l = pmf * ls.pdf;
        let w = F::select(ls.delta, F::one(), power_heuristic(pdf_l, bsdf_pdf));
        let c = at.throughput * f * ls.li * (tr * ls.wi.dot(at.frame.ns).abs() * w / pdf_l);
        V3::select(ok & tr.gt(zero), c, V3::zero())
    }

    /// A non-opaque surface a ray along `dir` hits: its coverage there, and the origin of the
    /// ray that goes on through it.
    #[inline]
    fn crossing(&self, hit: &Hit, dir: Vec3, time: f32) -> (f32, Vec3) {
        let tri = &self.world.triangle(hit.instance, hit.triangle, time);
        let w = [1.0 - hit.u - hit.v, hit.u, hit.v];
        let (uv0, uv1) = self.world.uvs(hit.instance, tri, w);
        let c = self.materials[tri.material as usize].coverage(uv0, uv1);
        let (p3, ng) = match self.moving() {
            _ if hit.instance != FLAT => (tri.p, geometric_normal(tri)),
            None => (tri.p, self.normals[hit.triangle as usize]),
            Some(m) => {
                let p = m.triangle(tri, time);
                (p, (p[1] - p[0]).cross(p[2] - p[0]).normalize())
            }
        };
        let p = w[0] * p3[0] + w[1] * p3[1] + w[2] * p3[2];
        (c, offset_ray_origin(p, if ng.dot(dir) > 0.0 { ng } else { -ng }))
    }

    /// The first surface the ray stops at (alpha taken into account, with the numbers of
    /// `hash`), with the distance from `origin` to it, on a ray at `time` in the shutter.
    #[inline]
    pub(super) fn trace(
        &self,
        mut origin: Vec3,
        dir: Vec3,
        hash: &mut dyn FnMut(u64) -> f32,
        time: f32,
    ) -> Option<(Hit, f32)> {
        let mut travelled = 0.0f32;
        for crossing in 0..MAX_ALPHA_CROSSINGS {
            let hit = self.accel.intersect_at(origin, dir, f32::INFINITY, time)?;
            if !self.has_alpha {
                return Some((hit, hit.t));
            }
            let mat = &self.materials[self.world.material_of(hit.instance, hit.triangle) as usize];
            if mat.is_opaque() {
                return Some((hit, travelled + hit.t));
            }
            let (c, next) = self.crossing(&hit, dir, time);
            if c >= 1.0 || (c > 0.0 && hash(crossing as u64) < c) {
                return Some((hit, travelled + hit.t));
            }
            travelled += (next - origin).length();
            origin = next;
        }
        None
    }

    /// The fraction of light that passes from `origin` along `dir` for `tmax`: 0 or 1, or in
    /// between through blended surfaces.
    #[inline]
    fn transmittance(&self, mut origin: Vec3, dir: Vec3, mut tmax: f32, time: f32) -> f32 {
        if !self.has_alpha {
            return if self.accel.occluded_at(origin, dir, tmax, time) { 0.0 } else { 1.0 };
        }
        let mut tr = 1.0f32;
        for _ in 0..MAX_ALPHA_CROSSINGS {
            let Some(hit) = self.accel.intersect_at(origin, dir, tmax, time) else { return tr };
            let mat = &self.materials[self.world.material_of(hit.instance, hit.triangle) as usize];
            if mat.is_opaque() {
                return 0.0;
            }
            let (c, next) = self.crossing(&hit, dir, time);
            tr *= 1.0 - c;
            if tr <= 0.0 {
                return 0.0;
            }
            tmax -= (next - origin).length();
            origin = next;
            if tmax <= 0.0 {
                return tr;
            }
        }
        0.0
    }
}

/// `v` in lane 0 of an array of lanes (the others: copies, never read).
#[inline]
fn lane0<T: Copy>(v: T) -> [T; MAX] {
    [v; MAX]
}
