//! A conductor: the exact complex-index Fresnel per RGB channel (`eta`, `k`), smooth (a
//! delta mirror) or rough GGX with the separable Smith masking and visible-normal sampling,
//! as Mitsuba 3's `conductor` / `roughconductor` and pbrt-v4's `conductor`.

use super::microfacet::{Ggx, MIN_ALPHA, reflect};
use super::{BsdfFlags, Sample, fresnel};
use crate::simd::lanes::{Real, V3, choose};

#[derive(Debug, Clone, Copy)]
pub struct Conductor<F> {
    pub eta: V3<F>,
    pub k: V3<F>,
    /// GGX alpha; below `MIN_ALPHA` the conductor is a smooth mirror.
    pub alpha: F,
}

impl Conductor<f32> {
    pub fn flags(&self) -> BsdfFlags {
        if self.alpha < MIN_ALPHA { BsdfFlags::DELTA_REFLECTION } else { BsdfFlags::GLOSSY_REFLECTION }
    }
}

impl<F: Real> Conductor<F> {
    #[inline(always)]
    fn smooth(&self) -> F::M {
        self.alpha.lt(F::splat(MIN_ALPHA))
    }

    /// (f, pdf) for the local directions (wo, wi).
    #[inline(always)]
    pub fn eval(&self, wo: V3<F>, wi: V3<F>) -> (V3<F>, F) {
        let zero = F::zero();
        let off = self.smooth() | wo.z.le(zero) | wi.z.le(zero);
        let m = (wo + wi).normalize();
        let g = Ggx::new(self.alpha);
        let f = fresnel::conductor(wi.dot(m), self.eta, self.k)
            * (g.d(m) * g.g_separable(wo, wi, m) / (F::splat(4.0) * wo.z * wi.z));
        let pdf = g.pdf_visible(wo, m) / (F::splat(4.0) * wo.dot(m));
        (V3::select(off, V3::zero(), f), F::select(off, zero, pdf))
    }

    #[inline(always)]
    pub fn sample(&self, wo: V3<F>, u: (F, F)) -> Sample<F> {
        let smooth = self.smooth();
        let valid = !wo.z.le(F::zero());
        choose!(
            smooth,
            Sample {
                wi: V3::new(-wo.x, -wo.y, wo.z),
                weight: fresnel::conductor(wo.z, self.eta, self.k),
                pdf: F::one(),
                delta: smooth,
                eta: F::one(),
                valid,
            },
            {
                let g = Ggx::new(self.alpha);
                let m = g.sample_visible(wo, u);
                let wi = reflect(wo, m);
                let pdf = g.pdf_visible(wo, m) / (F::splat(4.0) * wo.dot(m));
                // f cos / pdf = F G1(wi) with visible-normal sampling and the separable G.
                let weight = fresnel::conductor(wi.dot(m), self.eta, self.k) * g.g1(wi, m);
                Sample { wi, weight, pdf, delta: smooth, eta: F::one(), valid: valid & !wi.z.le(F::zero()) }
            },
        )
    }
}
