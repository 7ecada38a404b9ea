//! Unidirectional path tracing with next-event estimation and multiple importance sampling
//! (power heuristic), following Mitsuba 3's `path` integrator so results are comparable:
//! `max_depth` counts path segments including the camera ray; Russian roulette starts at
//! `rr_depth` with continuation probability min(max throughput × η², 0.95), η the product of
//! the refractions' relative indices (so a path inside glass is not killed for the 1/η² its
//! radiance carries).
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
use super::super::bsdf::{Bsdf, Frame};
use super::super::interaction::SurfaceInteraction;
use super::super::light::LightCtx;
use super::super::sampler::Sampler;
use super::{FirstHit, PathResult};

#[inline]
pub(super) fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 { a2 / (a2 + b2) } else { 0.0 }
}

/// Surfaces a ray may pass through before it is given up (a stack of leaves).
const MAX_ALPHA_CROSSINGS: u32 = 64;

impl Renderer {
    /// A non-opaque surface a ray along `dir` hits: its coverage there, and the origin of the
    /// ray that goes on through it.
    #[inline]
    fn crossing(&self, hit: &Hit, dir: Vec3, time: f32) -> (f32, Vec3) {
        let tri = &self.world.triangles[hit.triangle as usize];
        let w = [1.0 - hit.u - hit.v, hit.u, hit.v];
        let (uv0, uv1) = super::super::interaction::interpolate_uvs(&self.world, tri, w);
        let c = self.materials[tri.material as usize].coverage(uv0, uv1);
        let (p3, ng) = match self.moving() {
            None => (tri.p, self.normals[hit.triangle as usize]),
            Some(m) => {
                let p = m.triangle(tri, time);
                (p, (p[1] - p[0]).cross(p[2] - p[0]).normalize())
            }
        };
        let p = w[0] * p3[0] + w[1] * p3[1] + w[2] * p3[2];
        (c, offset_ray_origin(p, if ng.dot(dir) > 0.0 { ng } else { -ng }))
    }

    /// The first surface the ray stops at (alpha taken into account), with the distance from
    /// `origin` to it, on a ray at `time` in the shutter.
    // Inlined into the path loop: called, it returned its result through the stack, and the
    // caller's wide load of it stalled on the callee's narrow stores (store forwarding).
    #[inline(always)]
    pub(super) fn trace(&self, mut origin: Vec3, dir: Vec3, sampler: &Sampler, time: f32) -> Option<(Hit, f32)> {
        let mut travelled = 0.0f32;
        for crossing in 0..MAX_ALPHA_CROSSINGS {
            let hit = self.accel.intersect_at(origin, dir, f32::INFINITY, time)?;
            if !self.has_alpha {
                return Some((hit, hit.t));
            }
            let tri = &self.world.triangles[hit.triangle as usize];
            let mat = &self.materials[tri.material as usize];
            if mat.is_opaque() {
                return Some((hit, travelled + hit.t));
            }
            let (c, next) = self.crossing(&hit, dir, time);
            if c >= 1.0 || (c > 0.0 && sampler.hash_1d(crossing as u64) < c) {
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
            let tri = &self.world.triangles[hit.triangle as usize];
            let mat = &self.materials[tri.material as usize];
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

    /// Next-event estimation of light `k`, sampled with probability `pmf` at the point `p`
    /// with number `u`: the radiance it scatters towards `lo` (in `frame`), times the path's
    /// `throughput`.
    // Inlined at both of its calls: called, it ran 5-8% slower on the Cornell box.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn direct(
        &self,
        ctx: &LightCtx,
        k: usize,
        pmf: f32,
        u: (f32, f32),
        bsdf: &Bsdf,
        frame: &Frame,
        lo: Vec3,
        p: Vec3,
        throughput: Vec3,
    ) -> Vec3 {
        let light = self.lights.at(k, ctx.time);
        let Some(ls) = light.sample_li(ctx, p, u) else { return Vec3::ZERO };
        let (f, bsdf_pdf) = bsdf.eval(frame, lo, ls.wi);
        if f == Vec3::ZERO || pmf <= 0.0 {
            return Vec3::ZERO;
        }
        let tmax = if ls.dist.is_finite() { ls.dist * (1.0 - 1e-4) } else { f32::INFINITY };
        // Shadow rays leave from the side they go to (transmission: the other side).
        let origin = offset_ray_origin(p, if ls.wi.dot(frame.ng) >= 0.0 { frame.ng } else { -frame.ng });
        let tr = self.transmittance(origin, ls.wi, tmax, ctx.time);
        if tr <= 0.0 {
            return Vec3::ZERO;
        }
        let pdf_l = pmf * ls.pdf;
        let w = if ls.delta { 1.0 } else { power_heuristic(pdf_l, bsdf_pdf) };
        throughput * f * ls.li * (tr * ls.wi.dot(frame.ns).abs() * w / pdf_l)
    }

    /// Adds to `l` what a ray escaping along `dir` with `throughput` gathers from the lights at
    /// infinity, the last BSDF sample's density `prev_bsdf_pdf` weighing it against light
    /// sampling (`prev_delta`: the sample was a delta lobe's, or the camera's).
    #[inline(always)]
    pub(super) fn escaped(
        &self,
        l: &mut Vec3,
        ctx: &LightCtx,
        throughput: Vec3,
        dir: Vec3,
        prev_delta: bool,
        prev_bsdf_pdf: f32,
    ) {
        for &k in &self.lights.infinite {
            let light = self.lights.at(k as usize, ctx.time);
            // After a delta lobe the weight is 1 and the light's density is not needed: an
            // environment map's is a lookup that misses the cache.
            let (le, w) = if prev_delta {
                (light.le(dir), 1.0)
            } else {
                let (le, pdf) = light.le_pdf(ctx, dir);
                (le, power_heuristic(prev_bsdf_pdf, self.light_sampler.pmf(k as usize) * pdf))
            };
            if le == Vec3::ZERO {
                continue;
            }
            *l += throughput * le * w;
        }
    }

    /// Radiance arriving at the camera along the ray (origin, dir), and the first hit's
    /// albedo and shading normal (none on a miss) for denoising guides. Every ray of the
    /// path is at `time` in the shutter.
    #[inline]
    pub(crate) fn li(&self, origin: Vec3, dir: Vec3, sampler: &mut Sampler, time: f32) -> PathResult {
        // Compiled twice, so that a still frame's path has no motion code in it.
        if self.geometry_moves {
            self.li_with::<true>(origin, dir, None, sampler, time)
        } else {
            self.li_with::<false>(origin, dir, None, sampler, time)
        }
    }

    /// `li` for a camera ray already traced (`Bvh::intersect8`, in a still frame without alpha):
    /// `hit` is what `trace` would have found.
    #[inline]
    pub(crate) fn li_traced(
        &self,
        origin: Vec3,
        dir: Vec3,
        hit: Option<Hit>,
        sampler: &mut Sampler,
        time: f32,
    ) -> PathResult {
        debug_assert!(!self.geometry_moves && !self.has_alpha);
        self.li_with::<false>(origin, dir, Some(hit), sampler, time)
    }

    // Inlined into `li` and `li_traced`: called from both, it was 1.06x the time of a
    // flythrough bake (four pairs), its first hit passed through the stack.
    #[inline(always)]
    fn li_with<const MOVING: bool>(
        &self,
        mut origin: Vec3,
        mut dir: Vec3,
        mut traced: Option<Option<Hit>>,
        sampler: &mut Sampler,
        time: f32,
    ) -> PathResult {
        let max_depth = self.settings.max_depth.unwrap_or(u32::MAX);
        let rr_depth = self.settings.rr_depth;
        let moving = if MOVING { self.moving() } else { None };
        let ctx = LightCtx { world: &self.world, materials: &self.materials, motion: moving, time };
        let mut l = Vec3::ZERO;
        let mut first = None;
        let mut throughput = Vec3::ONE;
        let mut eta = 1.0f32;
        let mut prev_bsdf_pdf = 0.0f32;
        // After a delta lobe (or at the camera), an emitter the ray finds gets the whole
        // weight: light sampling could not have found it.
        let mut prev_delta = true;
        let mut depth: u32 = 0; // index of the current path vertex; segments so far = depth + 1
        let mut hit_any = false;
        loop {
            // This vertex's numbers are drawn before the ray is traced: they do not depend on
            // the hit, so the processor computes them while the traversal runs.
            let [u_light, (mut uc, rr_u), u_bsdf] = sampler.next_vertex();
            let found = match traced.take() {
                Some(h) => h.map(|h| (h, h.t)),
                None => self.trace(origin, dir, sampler, time),
            };
            let Some((hit, dist)) = found else {
                self.escaped(&mut l, &ctx, throughput, dir, prev_delta, prev_bsdf_pdf);
                break;
            };
            hit_any = true;
            let si = match moving {
                None => SurfaceInteraction::new(&self.world, &hit, dir, self.normals[hit.triangle as usize]),
                Some(m) => SurfaceInteraction::moving(&self.world, m, &hit, dir, time),
            };
            let mat = &self.materials[si.material as usize];

            let le = mat.emitted(&si);
            if le != Vec3::ZERO {
                let w = if prev_delta {
                    1.0
                } else {
                    let pdf_light = self.lights.area_light_of(si.triangle).map_or(0.0, |k| {
                        self.light_sampler.pmf(k as usize)
                            * self.lights.all[k as usize].pdf_li(&ctx, dir, dist, si.cos_out)
                    });
                    power_heuristic(prev_bsdf_pdf, pdf_light)
                };
                l += throughput * le * w;
            }
            if depth + 1 >= max_depth {
                break;
            }
            let wo = -dir;
            let Some((bsdf, frame)) = mat.bsdf(&si, wo, &mut uc) else { break };
            if depth == 0 {
                first = Some(FirstHit { albedo: bsdf.albedo(), normal: frame.ns });
            }

            // Next-event estimation: the lights sampled at every vertex, and one picked by
            // power (`light/sampler.rs`).
            let lo = frame.to_local(wo);
            // Rays leave from the side of `wo` (every reflection) or the other (transmission).
            let above = offset_ray_origin(si.p, frame.ng);
            let spawn = |d: Vec3| if d.dot(frame.ng) >= 0.0 { above } else { offset_ray_origin(si.p, -frame.ng) };
            let delta_bsdf = bsdf.flags().delta;
            if !delta_bsdf {
                // The lights every vertex samples (each with the same number: the lights'
                // estimates need not be independent), then the pick.
                for &k in self.light_sampler.every() {
                    l += self.direct(&ctx, k as usize, 1.0, u_light, &bsdf, &frame, lo, si.p, throughput);
                }
                if !self.light_sampler.is_empty() {
                    let (k, pmf, u0) = self.light_sampler.pick(u_light.0);
                    l += self.direct(&ctx, k, pmf, (u0, u_light.1), &bsdf, &frame, lo, si.p, throughput);
                }
            }

            let Some(bs) = bsdf.sample_local(&frame, lo, uc, u_bsdf) else { break };
            prev_bsdf_pdf = bs.pdf;
            prev_delta = bs.flags.delta;
            throughput *= bs.weight;
            eta *= bs.eta;
            depth += 1;

            if depth >= rr_depth {
                let q = (throughput.max_element() * eta * eta).min(0.95);
                if rr_u >= q {
                    break;
                }
                throughput /= q;
            }
            if throughput.max_element() <= 0.0 || throughput.is_nan() {
                break;
            }
            origin = spawn(bs.wi);
            dir = bs.wi;
        }
        PathResult { radiance: l, first, hit: hit_any }
    }
}
