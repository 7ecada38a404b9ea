//! Unidirectional path tracing with next-event estimation and multiple importance sampling
//! (power heuristic), following Mitsuba 3's `path` integrator so results are comparable:
//! `max_depth` counts path segments including the camera ray, Russian roulette starts at
//! `rr_depth` with continuation probability min(max throughput, 0.95).
//!
//! Sample dimensions per path vertex, in order: light pick (1D), point on the light (2D),
//! BSDF direction (2D), Russian roulette (1D). They are drawn whether or not the scene has
//! area lights, so the dimensions stay aligned.

use glam::Vec3;

use super::super::Renderer;
use super::super::interaction::SurfaceInteraction;
use super::super::sampler::Sampler;
use super::{FirstHit, PathResult};

#[inline]
fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 { a2 / (a2 + b2) } else { 0.0 }
}

impl Renderer {
    /// Radiance arriving at the camera along the ray (origin, dir), and the first hit's
    /// albedo and shading normal (zero on a miss) for denoising guides.
    pub(crate) fn li(&self, mut origin: Vec3, mut dir: Vec3, sampler: &mut Sampler) -> PathResult {
        let max_depth = self.settings.max_depth.unwrap_or(u32::MAX);
        let rr_depth = self.settings.rr_depth;
        let mut l = Vec3::ZERO;
        let mut first = None;
        let mut throughput = Vec3::ONE;
        let mut prev_bsdf_pdf = 0.0f32;
        // After a delta lobe, an emitter the ray hits gets the whole weight (light sampling
        // could not have found it).
        let mut prev_delta = false;
        let mut depth: u32 = 0; // index of the current path vertex; segments so far = depth + 1
        loop {
            let Some(hit) = self.accel.intersect(origin, dir, f32::INFINITY) else {
                // The environment is not light-sampled, so BSDF sampling carries full weight.
                l += throughput * self.lights.environment.le(dir);
                break;
            };
            let si = SurfaceInteraction::new(&self.world, &hit, dir);
            let mat = &self.materials[si.material as usize];

            // Emission (front side only), MIS-weighted against the light sample taken at the
            // previous vertex.
            let emission = mat.emission();
            if si.cos_out > 0.0 && emission.max_element() > 0.0 {
                let w = if depth == 0 || prev_delta {
                    1.0
                } else {
                    let pdf_area =
                        self.lights.area_light_of(si.triangle).map_or(0.0, |k| self.light_sampler.pdf_area(k as usize));
                    let pdf_light = pdf_area * si.t * si.t / si.cos_out;
                    power_heuristic(prev_bsdf_pdf, pdf_light)
                };
                l += throughput * emission * w;
            }
            if depth + 1 >= max_depth {
                break;
            }
            let Some(bsdf) = mat.bsdf(si.uv) else { break };
            let frame = si.frame;
            if depth == 0 {
                first = Some(FirstHit { albedo: bsdf.albedo(), normal: frame.ns });
            }
            let wo = -dir;
            let p_off = si.spawn_point();

            // Next-event estimation: one point on one area light (a delta BSDF has nothing
            // to evaluate it with).
            let u_pick = sampler.next_1d();
            let u_light = sampler.next_2d();
            let delta_bsdf = bsdf.flags().delta;
            if !self.light_sampler.is_empty() && !delta_bsdf {
                let k = self.light_sampler.pick(u_pick);
                let ls = self.lights.area[k].sample_point(u_light).expect("the sampler picks area lights");
                let to_light = ls.point - p_off;
                let dist2 = to_light.length_squared();
                let dist = dist2.sqrt();
                let wi = to_light / dist;
                let cos_light = -wi.dot(ls.normal);
                if cos_light > 0.0 && dist > 0.0 {
                    let f = bsdf.f(&frame, wo, wi);
                    let pdf_light = self.light_sampler.pdf_area(k) * dist2 / cos_light;
                    if f != Vec3::ZERO && pdf_light.is_finite() && !self.accel.occluded(p_off, wi, dist * (1.0 - 1e-4))
                    {
                        let cos_surf = wi.dot(frame.ns).abs();
                        let w = power_heuristic(pdf_light, bsdf.pdf(&frame, wo, wi));
                        l += throughput * f * ls.radiance * (cos_surf * w / pdf_light);
                    }
                }
            }

            // Delta lights (the sun): only a shadow ray can find them.
            for light in self.lights.delta.iter().filter(|_| !delta_bsdf) {
                let Some(ds) = light.sample_delta() else { continue };
                let f = bsdf.f(&frame, wo, ds.wi);
                if f != Vec3::ZERO && !self.accel.occluded(p_off, ds.wi, ds.dist) {
                    l += throughput * f * ds.li * ds.wi.dot(frame.ns).abs();
                }
            }

            let Some(bs) = bsdf.sample_f(&frame, wo, sampler.next_2d()) else { break };
            prev_bsdf_pdf = bs.pdf;
            prev_delta = bs.flags.delta;
            throughput *= bs.weight;
            depth += 1;

            let rr_u = sampler.next_1d();
            if depth >= rr_depth {
                let q = throughput.max_element().min(0.95);
                if rr_u >= q {
                    break;
                }
                throughput /= q;
            }
            if throughput.max_element() <= 0.0 {
                break;
            }
            origin = p_off;
            dir = bs.wi;
        }
        PathResult { radiance: l, first }
    }
}
