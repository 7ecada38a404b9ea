//! The Lambertian BSDF: f = albedo / π on the side of the shading normal, sampled by the
//! cosine. Two-sided: the frame is always on the side the path arrives from. Directions
//! below the geometric surface are not reflected (no light leaks through a facet whose
//! interpolated normal leans over it).

use std::f32::consts::PI;

use glam::Vec3;

use super::{BsdfFlags, BsdfSample, Frame, basis};

#[derive(Debug, Clone, Copy)]
pub struct Diffuse {
    pub albedo: Vec3,
}

impl Diffuse {
    #[inline]
    pub fn f(&self, frame: &Frame, _wo: Vec3, wi: Vec3) -> Vec3 {
        if wi.dot(frame.ns) > 0.0 && wi.dot(frame.ng) > 0.0 { self.albedo * (1.0 / PI) } else { Vec3::ZERO }
    }

    #[inline]
    pub fn sample_f(&self, frame: &Frame, _wo: Vec3, u: (f32, f32)) -> Option<BsdfSample> {
        let wi = cosine_hemisphere(frame.ns, u);
        if wi.dot(frame.ng) <= 0.0 {
            return None;
        }
        // f cos / pdf = albedo exactly, so it is not computed as a quotient.
        Some(BsdfSample { wi, weight: self.albedo, pdf: wi.dot(frame.ns) / PI, flags: BsdfFlags::DIFFUSE_REFLECTION })
    }

    #[inline]
    pub fn pdf(&self, frame: &Frame, _wo: Vec3, wi: Vec3) -> f32 {
        let c = wi.dot(frame.ns);
        if c > 0.0 { c / PI } else { 0.0 }
    }
}

/// Cosine-weighted direction about `n` (Malley's method on a concentric disk).
#[inline]
pub(crate) fn cosine_hemisphere(n: Vec3, (u1, u2): (f32, f32)) -> Vec3 {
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

#[cfg(test)]
mod tests {
    use super::*;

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
