//! Unidirectional path tracing with next-event estimation and multiple importance sampling
//! (power heuristic), following Mitsuba 3's `path` integrator so results are comparable:
//! `max_depth` counts path segments including the camera ray, Russian roulette starts at
//! `rr_depth` with continuation probability min(max throughput, 0.95).
//!
//! Surfaces are two-sided Lambertian; emitters are one-sided (front = winding normal).

use std::f32::consts::PI;

use glam::Vec3;

use super::Renderer;
use super::bvh::offset_ray_origin;
use super::sampler::Sampler;

/// Builds an orthonormal basis around unit `n` (Duff et al. 2017, "Building an Orthonormal
/// Basis, Revisited").
#[inline]
fn basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x), Vec3::new(b, sign + n.y * n.y * a, -n.y))
}

/// Cosine-weighted direction about `n` (Malley's method on a concentric disk).
#[inline]
fn cosine_hemisphere(n: Vec3, (u1, u2): (f32, f32)) -> Vec3 {
    let (a, b) = (2.0 * u1 - 1.0, 2.0 * u2 - 1.0);
    let (r, phi) = if a == 0.0 && b == 0.0 {
        (0.0, 0.0)
    } else if a.abs() > b.abs() {
        (a, PI / 4.0 * (b / a))
    } else {
        (b, PI / 2.0 - PI / 4.0 * (a / b))
    };
    let (x, y) = (r * phi.cos(), r * phi.sin());
    let z = (1.0 - x * x - y * y).max(0.0).sqrt();
    let (t, bt) = basis(n);
    (x * t + y * bt + z * n).normalize()
}

#[inline]
fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 { a2 / (a2 + b2) } else { 0.0 }
}

impl Renderer {
    /// Radiance arriving at the camera along the ray (origin, dir).
    pub fn radiance(&self, origin: Vec3, dir: Vec3, sampler: &mut Sampler) -> Vec3 {
        self.radiance_aov(origin, dir, sampler, &mut None)
    }

    /// As `radiance`, also reporting the first hit's (albedo, shading normal) in `aov`
    /// (zero on a miss), for denoising guides.
    pub fn radiance_aov(
        &self,
        mut origin: Vec3,
        mut dir: Vec3,
        sampler: &mut Sampler,
        aov: &mut Option<(Vec3, Vec3)>,
    ) -> Vec3 {
        let world = &self.world;
        let max_depth = self.settings.max_depth.unwrap_or(u32::MAX);
        let rr_depth = self.settings.rr_depth;
        let mut l = Vec3::ZERO;
        let mut throughput = Vec3::ONE;
        let mut prev_bsdf_pdf = 0.0f32;
        let mut depth: u32 = 0; // index of the current path vertex; segments so far = depth + 1
        loop {
            let Some(hit) = self.bvh.intersect(origin, dir, f32::INFINITY) else {
                // Constant environment: not light-sampled, so BSDF sampling carries full weight.
                l += throughput * world.environment;
                break;
            };
            let tri = &world.triangles[hit.triangle as usize];
            let mat = &world.materials[tri.material as usize];
            // The hit point from the barycentrics, not origin + t dir: its error is then relative
            // to the vertices (a point on the plane y = 0 has y = 0 exactly), which is what the
            // origin offset below assumes. o + t dir can land a few ULPs of |o| + t below the
            // surface, past the offset, and the next ray then hits the surface it leaves.
            let (w0, w1, w2) = (1.0 - hit.u - hit.v, hit.u, hit.v);
            let p = w0 * tri.p[0] + w1 * tri.p[1] + w2 * tri.p[2];
            let ng_front = (tri.p[1] - tri.p[0]).cross(tri.p[2] - tri.p[0]).normalize();
            let cos_out = -dir.dot(ng_front);

            // Emission (front side only), MIS-weighted against the light sample taken at the
            // previous vertex.
            if cos_out > 0.0 && mat.emission.max_element() > 0.0 {
                let w = if depth == 0 {
                    1.0
                } else {
                    let pdf_light = self.lights.pdf_area(hit.triangle) * hit.t * hit.t / cos_out;
                    power_heuristic(prev_bsdf_pdf, pdf_light)
                };
                l += throughput * mat.emission * w;
            }
            let albedo = match (&mat.texture, tri.uv) {
                (Some(tex), Some(uv)) => {
                    let (w0, w1, w2) = (1.0 - hit.u - hit.v, hit.u, hit.v);
                    mat.albedo * super::texture::sample(tex, uv[0] * w0 + uv[1] * w1 + uv[2] * w2)
                }
                _ => mat.albedo,
            };
            if depth + 1 >= max_depth || albedo.max_element() <= 0.0 {
                break;
            }

            // Orient the frame to the side the ray came from (two-sided surface).
            let ng = if cos_out > 0.0 { ng_front } else { -ng_front };
            let ns = match tri.n {
                Some(n) => {
                    let (w0, w1, w2) = (1.0 - hit.u - hit.v, hit.u, hit.v);
                    let n = (w0 * n[0] + w1 * n[1] + w2 * n[2]).normalize_or_zero();
                    let n = if n.dot(ng) < 0.0 { -n } else { n };
                    if n == Vec3::ZERO { ng } else { n }
                }
                None => ng,
            };
            if depth == 0 {
                *aov = Some((albedo, ns));
            }
            let f = albedo * (1.0 / PI);
            let p_off = offset_ray_origin(p, ng);

            // Next-event estimation: one point on one emitter.
            if !self.lights.is_empty() {
                let u_pick = sampler.next_1d();
                let ls = self.lights.sample(world, u_pick, sampler.next_2d());
                let to_light = ls.point - p_off;
                let dist2 = to_light.length_squared();
                let dist = dist2.sqrt();
                let wi = to_light / dist;
                let cos_light = -wi.dot(ls.normal);
                let cos_surf = wi.dot(ns);
                if cos_light > 0.0 && cos_surf > 0.0 && wi.dot(ng) > 0.0 && dist > 0.0 {
                    let pdf_light = ls.pdf_area * dist2 / cos_light;
                    if pdf_light.is_finite() && !self.bvh.occluded(p_off, wi, dist * (1.0 - 1e-4)) {
                        let pdf_bsdf = cos_surf / PI;
                        let w = power_heuristic(pdf_light, pdf_bsdf);
                        l += throughput * f * ls.radiance * (cos_surf * w / pdf_light);
                    }
                }
            } else {
                // Keep the sample dimensions aligned whether or not the scene has emitters.
                sampler.next_1d();
                sampler.next_2d();
            }

            // The sun is a delta light: only a shadow ray can find it (no random numbers used).
            if let Some((to_sun, e)) = world.sun {
                let cos_surf = to_sun.dot(ns);
                if cos_surf > 0.0 && to_sun.dot(ng) > 0.0 && !self.bvh.occluded(p_off, to_sun, f32::INFINITY) {
                    l += throughput * f * e * cos_surf;
                }
            }

            // BSDF sampling: cosine-weighted, so f cos / pdf = albedo.
            let wi = cosine_hemisphere(ns, sampler.next_2d());
            if wi.dot(ng) <= 0.0 {
                break; // below the geometric surface: a two-sided diffuse surface does not transmit
            }
            prev_bsdf_pdf = wi.dot(ns) / PI;
            throughput *= albedo;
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
            dir = wi;
        }
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal() {
        for n in [Vec3::Z, -Vec3::Z, Vec3::new(0.3, -0.5, 0.81).normalize(), Vec3::X] {
            let (t, b) = basis(n);
            assert!(t.dot(n).abs() < 1e-5 && b.dot(n).abs() < 1e-5 && t.dot(b).abs() < 1e-5);
            assert!((t.length() - 1.0).abs() < 1e-5 && (b.length() - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn cosine_sampling_has_mean_cosine_two_thirds() {
        // E[cos] under p = cos/pi is 2/3.
        let n = Vec3::new(0.2, 0.9, -0.1).normalize();
        let mut sum = 0.0;
        let k = 256;
        for i in 0..k {
            for j in 0..k {
                let d = cosine_hemisphere(n, ((i as f32 + 0.5) / k as f32, (j as f32 + 0.5) / k as f32));
                assert!(d.dot(n) >= -1e-6);
                sum += d.dot(n);
            }
        }
        let mean = sum / (k * k) as f32;
        assert!((mean - 2.0 / 3.0).abs() < 1e-3, "{mean}");
    }
}
