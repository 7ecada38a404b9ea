//! The Lambertian BSDF: f = albedo / π on the side of `wo`, sampled by the cosine.

use std::f32::consts::PI;

use super::Sample;
use crate::simd::lanes::{Mask, Real, V3};

#[derive(Debug, Clone, Copy)]
pub struct Diffuse<F> {
    pub albedo: V3<F>,
}

impl<F: Real> Diffuse<F> {
    /// (f, pdf) for the local directions (wo, wi).
    #[inline(always)]
    pub fn eval(&self, wo: V3<F>, wi: V3<F>) -> (V3<F>, F) {
        let ok = wi.z.gt(F::zero()) & wo.z.gt(F::zero());
        let f = V3::select(ok, self.albedo * F::splat(1.0 / PI), V3::zero());
        (f, F::select(ok, wi.z / F::splat(PI), F::zero()))
    }

    #[inline(always)]
    pub fn sample(&self, wo: V3<F>, u: (F, F)) -> Sample<F> {
        let wi = cosine_hemisphere(u);
        // f cos / pdf = albedo exactly, so it is not computed as a quotient.
        Sample {
            wi,
            weight: self.albedo,
            pdf: wi.z / F::splat(PI),
            delta: F::M::splat(false),
            eta: F::one(),
            valid: !wo.z.le(F::zero()),
        }
    }
}

/// A cosine-weighted direction about +z (Malley's method on the concentric disk).
#[inline(always)]
pub fn cosine_hemisphere<F: Real>(u: (F, F)) -> V3<F> {
    let (x, y) = super::super::warp::concentric_disk(u);
    V3::new(x, y, (F::one() - x * x - y * y).max(F::zero()).sqrt())
}
