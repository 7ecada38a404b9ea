//! A conductor: the exact complex-index Fresnel per RGB channel (`eta`, `k`), smooth (a
//! delta mirror) or rough GGX with the separable Smith masking and visible-normal sampling,
//! as Mitsuba 3's `conductor` / `roughconductor` and pbrt-v4's `conductor`.

use glam::Vec3;

use super::fresnel;
use super::microfacet::{Ggx, MIN_ALPHA, reflect};
use super::{BsdfFlags, BsdfSample};

#[derive(Debug, Clone, Copy)]
pub struct Conductor {
    pub eta: Vec3,
    pub k: Vec3,
    /// GGX alpha; below `MIN_ALPHA` the conductor is a smooth mirror.
    pub alpha: f32,
}

impl Conductor {
    fn smooth(&self) -> bool {
        self.alpha < MIN_ALPHA
    }

    pub fn flags(&self) -> BsdfFlags {
        if self.smooth() { BsdfFlags::DELTA_REFLECTION } else { BsdfFlags::GLOSSY_REFLECTION }
    }

    #[inline]
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if self.smooth() || wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        let m = (wo + wi).normalize();
        let g = Ggx::new(self.alpha);
        fresnel::conductor(wi.dot(m), self.eta, self.k) * (g.d(m) * g.g_separable(wo, wi, m) / (4.0 * wo.z * wi.z))
    }

    #[inline]
    pub fn sample_f(&self, wo: Vec3, u: (f32, f32)) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        if self.smooth() {
            let wi = Vec3::new(-wo.x, -wo.y, wo.z);
            let weight = fresnel::conductor(wo.z, self.eta, self.k);
            return Some(BsdfSample { wi, weight, pdf: 1.0, flags: BsdfFlags::DELTA_REFLECTION, eta: 1.0 });
        }
        let g = Ggx::new(self.alpha);
        let m = g.sample_visible(wo, u);
        let wi = reflect(wo, m);
        if wi.z <= 0.0 {
            return None;
        }
        let pdf = g.pdf_visible(wo, m) / (4.0 * wo.dot(m));
        // f cos / pdf = F G1(wi) with visible-normal sampling and the separable G.
        let weight = fresnel::conductor(wi.dot(m), self.eta, self.k) * g.g1(wi, m);
        Some(BsdfSample { wi, weight, pdf, flags: BsdfFlags::GLOSSY_REFLECTION, eta: 1.0 })
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if self.smooth() || wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let m = (wo + wi).normalize();
        Ggx::new(self.alpha).pdf_visible(wo, m) / (4.0 * wo.dot(m))
    }
}
