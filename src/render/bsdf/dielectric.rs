//! Dielectric interfaces: smooth (delta reflection and refraction, chosen with probability F
//! and 1 - F: Mitsuba 3's `dielectric`, pbrt-v4's `dielectric`), rough (GGX, Walter et al.
//! 2007, visible-normal sampling, the separable Smith masking: Mitsuba's `roughdielectric`),
//! and thin (a window pane: reflection and straight transmission, with the inter-reflections
//! inside the slab summed: pbrt-v4's `thindielectric`).
//!
//! Exact unpolarised Fresnel with total internal reflection. Radiance is transported: a
//! refraction into a denser medium scales it by 1/eta² (eta = n_t / n_i).
//!
//! `eta` is the relative index of the side the shading normal does *not* point to over the
//! side it points to (which is the side of `wo` for the frame the interaction builds): a ray
//! entering glass from air sees 1.5, one leaving it 1/1.5.

use glam::Vec3;

use super::fresnel;
use super::microfacet::{Ggx, MIN_ALPHA, reflect, refract};
use super::{BsdfFlags, BsdfSample};

#[derive(Debug, Clone, Copy)]
pub struct Dielectric {
    pub eta: f32,
    pub alpha: f32,
}

/// Flips `w` to the +z hemisphere.
#[inline]
fn up(w: Vec3) -> Vec3 {
    if w.z < 0.0 { -w } else { w }
}

impl Dielectric {
    fn smooth(&self) -> bool {
        self.alpha < MIN_ALPHA
    }

    pub fn flags(&self) -> BsdfFlags {
        if self.smooth() { BsdfFlags::DELTA_BOTH } else { BsdfFlags::GLOSSY_BOTH }
    }

    /// The relative index seen from `wo`'s side and the half vector of the pair (+z side).
    #[inline]
    fn half(&self, wo: Vec3, wi: Vec3) -> Option<(Vec3, f32, bool)> {
        if wo.z == 0.0 || wi.z == 0.0 {
            return None;
        }
        let reflect = wo.z * wi.z > 0.0;
        let eta = if wo.z > 0.0 { self.eta } else { 1.0 / self.eta };
        let m = if reflect { wo + wi } else { wo + wi * eta };
        if m.length_squared() == 0.0 {
            return None;
        }
        let m = up(m.normalize());
        // Back-facing microfacets contribute nothing.
        if wo.dot(m) * wo.z <= 0.0 || wi.dot(m) * wi.z <= 0.0 {
            return None;
        }
        Some((m, eta, reflect))
    }

    #[inline]
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if self.smooth() {
            return Vec3::ZERO;
        }
        let Some((m, eta, reflect)) = self.half(wo, wi) else { return Vec3::ZERO };
        let g = Ggx::new(self.alpha);
        let (fr, _, _) = fresnel::dielectric(wo.dot(m), self.eta);
        let dg = g.d(m) * g.g_separable(wo, wi, m);
        let v = if reflect {
            fr * dg / (4.0 * (wo.z * wi.z).abs())
        } else {
            let denom = wo.dot(m) + eta * wi.dot(m);
            // Radiance: the eta² of importance transport is divided out.
            (1.0 - fr) * dg * (wo.dot(m) * wi.dot(m)).abs() / ((wo.z * wi.z).abs() * denom * denom)
        };
        Vec3::splat(v)
    }

    #[inline]
    pub fn sample_f(&self, wo: Vec3, uc: f32, u: (f32, f32)) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        if self.smooth() {
            let (fr, cos_t, eta_it) = fresnel::dielectric(wo.z, self.eta);
            return Some(if uc < fr {
                BsdfSample {
                    wi: Vec3::new(-wo.x, -wo.y, wo.z),
                    weight: Vec3::ONE,
                    pdf: fr,
                    flags: BsdfFlags::DELTA_REFLECTION,
                    eta: 1.0,
                }
            } else {
                let eta_ti = 1.0 / eta_it;
                BsdfSample {
                    wi: refract(wo, Vec3::Z, cos_t, eta_ti),
                    weight: Vec3::splat(eta_ti * eta_ti),
                    pdf: 1.0 - fr,
                    flags: BsdfFlags::DELTA_TRANSMISSION,
                    eta: eta_it,
                }
            });
        }
        let g = Ggx::new(self.alpha);
        let m = g.sample_visible(up(wo), u);
        let (fr, cos_t, eta_it) = fresnel::dielectric(wo.dot(m), self.eta);
        let (wi, flags, eta, scale) = if uc < fr {
            (reflect(wo, m), BsdfFlags::GLOSSY_REFLECTION, 1.0, 1.0)
        } else {
            let eta_ti = 1.0 / eta_it;
            (refract(wo, m, cos_t, eta_ti), BsdfFlags::GLOSSY_TRANSMISSION, eta_it, eta_ti * eta_ti)
        };
        let same_side = wi.z * wo.z > 0.0;
        if same_side != flags.reflection || wi.z == 0.0 {
            return None;
        }
        let pdf = self.pdf(wo, wi);
        if pdf <= 0.0 {
            return None;
        }
        // With visible normals and F chosen by F, f |cos| / pdf = G1(wi) (times 1/eta² through
        // a refraction).
        let weight = Vec3::splat(g.g1(wi, m) * scale);
        Some(BsdfSample { wi, weight, pdf, flags, eta })
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if self.smooth() {
            return 0.0;
        }
        let Some((m, eta, reflect)) = self.half(wo, wi) else { return 0.0 };
        let g = Ggx::new(self.alpha);
        let (fr, _, _) = fresnel::dielectric(wo.dot(m), self.eta);
        let pm = g.pdf_visible(up(wo), m);
        if reflect {
            pm * fr / (4.0 * wo.dot(m).abs())
        } else {
            let denom = wo.dot(m) + eta * wi.dot(m);
            pm * (1.0 - fr) * eta * eta * wi.dot(m).abs() / (denom * denom)
        }
    }
}

/// A thin dielectric slab of index `eta` (a window pane): light is reflected or passes
/// straight through, both delta.
#[derive(Debug, Clone, Copy)]
pub struct ThinDielectric {
    pub eta: f32,
    /// Multiplies the transmitted light (glTF transmission tints it by the base colour).
    pub tint: Vec3,
}

impl ThinDielectric {
    /// Reflectance of the slab, the inter-reflections inside it summed.
    #[inline]
    pub fn reflectance(&self, cos: f32) -> f32 {
        let (mut r, _, _) = fresnel::dielectric(cos.abs(), self.eta);
        if r < 1.0 {
            let t = 1.0 - r;
            r += t * t * r / (1.0 - r * r);
        }
        r
    }

    #[inline]
    pub fn sample_f(&self, wo: Vec3, uc: f32) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        let r = self.reflectance(wo.z);
        Some(if uc < r {
            BsdfSample {
                wi: Vec3::new(-wo.x, -wo.y, wo.z),
                weight: Vec3::ONE,
                pdf: r,
                flags: BsdfFlags::DELTA_REFLECTION,
                eta: 1.0,
            }
        } else {
            BsdfSample { wi: -wo, weight: self.tint, pdf: 1.0 - r, flags: BsdfFlags::DELTA_TRANSMISSION, eta: 1.0 }
        })
    }
}
