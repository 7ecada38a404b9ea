//! The Lambertian BSDF: f = albedo / π on the side of `wo`, sampled by the cosine.

use std::f32::consts::PI;

use glam::Vec3;

use super::{BsdfFlags, BsdfSample};

#[derive(Debug, Clone, Copy)]
pub struct Diffuse {
    pub albedo: Vec3,
}

impl Diffuse {
    #[inline]
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wi.z > 0.0 && wo.z > 0.0 { self.albedo * (1.0 / PI) } else { Vec3::ZERO }
    }

    #[inline]
    pub fn sample_f(&self, wo: Vec3, u: (f32, f32)) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = cosine_hemisphere(u);
        // f cos / pdf = albedo exactly, so it is not computed as a quotient.
        Some(BsdfSample { wi, weight: self.albedo, pdf: wi.z / PI, flags: BsdfFlags::DIFFUSE_REFLECTION, eta: 1.0 })
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wi.z > 0.0 && wo.z > 0.0 { wi.z / PI } else { 0.0 }
    }
}

/// A cosine-weighted direction about +z (Malley's method on the concentric disk).
#[inline]
pub fn cosine_hemisphere(u: (f32, f32)) -> Vec3 {
    let (x, y) = super::super::warp::concentric_disk(u);
    Vec3::new(x, y, (1.0 - x * x - y * y).max(0.0).sqrt())
}
