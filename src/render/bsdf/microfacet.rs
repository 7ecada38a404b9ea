//! The GGX (Trowbridge-Reitz) microfacet distribution, isotropic, in the local shading
//! frame (z = the shading normal): D, the Smith masking terms (separable, as Mitsuba's rough
//! conductor and dielectric use; height-correlated, as the glTF specification's Appendix B
//! writes), and the sampling of visible normals (Heitz 2018, "Sampling the GGX Distribution
//! of Visible Normals").

use std::f32::consts::PI;

use glam::Vec3;

/// The smallest alpha treated as rough: below it the lobe is numerically a mirror, and BSDFs
/// switch to their delta forms.
pub const MIN_ALPHA: f32 = 1e-4;

#[derive(Debug, Clone, Copy)]
pub struct Ggx {
    pub alpha: f32,
}

impl Ggx {
    pub fn new(alpha: f32) -> Ggx {
        Ggx { alpha: alpha.max(MIN_ALPHA) }
    }

    /// D(m) for a unit normal m in the local frame (0 below the surface).
    #[inline]
    pub fn d(&self, m: Vec3) -> f32 {
        if m.z <= 0.0 {
            return 0.0;
        }
        // 1 / (π α² cos⁴θ (1 + tan²θ / α²)²), written without 1 − cos²θ: at a small α that
        // difference cancels in f32 near the peak and D came out infinite or zero (a smooth
        // glTF metal rendered dark).
        let a2 = self.alpha * self.alpha;
        let t = (m.x * m.x + m.y * m.y) / a2 + m.z * m.z;
        1.0 / (PI * a2 * t * t)
    }

    /// Smith's Λ(w).
    #[inline]
    pub fn lambda(&self, w: Vec3) -> f32 {
        let c2 = w.z * w.z;
        if c2 <= 0.0 {
            return f32::INFINITY;
        }
        let tan2 = (w.x * w.x + w.y * w.y) / c2;
        0.5 * ((1.0 + self.alpha * self.alpha * tan2).sqrt() - 1.0)
    }

    /// G1(w, m): 0 where w and m are on opposite sides, as Mitsuba's.
    #[inline]
    pub fn g1(&self, w: Vec3, m: Vec3) -> f32 {
        if w.dot(m) * w.z <= 0.0 {
            return 0.0;
        }
        1.0 / (1.0 + self.lambda(w))
    }

    /// The separable masking-shadowing G1(wi, m) G1(wo, m) (Mitsuba's form).
    #[inline]
    pub fn g_separable(&self, wo: Vec3, wi: Vec3, m: Vec3) -> f32 {
        self.g1(wo, m) * self.g1(wi, m)
    }

    /// The height-correlated form 1 / (1 + Λ(wo) + Λ(wi)).
    #[inline]
    pub fn g_correlated(&self, wo: Vec3, wi: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// Density of the visible normals seen from `wo` (wo.z > 0): G1(wo) max(0, wo·m) D(m) / wo.z.
    #[inline]
    pub fn pdf_visible(&self, wo: Vec3, m: Vec3) -> f32 {
        if wo.z <= 0.0 {
            return 0.0;
        }
        self.g1(wo, m) * wo.dot(m).max(0.0) * self.d(m) / wo.z
    }

    /// A visible normal for `wo` (wo.z > 0) from the 2D number `u`: Heitz 2018, stretching
    /// `wo`, sampling the projected hemisphere, unstretching.
    #[inline]
    pub fn sample_visible(&self, wo: Vec3, (u1, u2): (f32, f32)) -> Vec3 {
        let a = self.alpha;
        let vh = Vec3::new(a * wo.x, a * wo.y, wo.z).normalize();
        let len2 = vh.x * vh.x + vh.y * vh.y;
        let t1 = if len2 > 0.0 { Vec3::new(-vh.y, vh.x, 0.0) / len2.sqrt() } else { Vec3::X };
        let t2 = vh.cross(t1);
        let r = u1.sqrt();
        let (sp, cp) = crate::math::trig::sin_cos_turns(u2);
        let p1 = r * cp;
        let s = 0.5 * (1.0 + vh.z);
        let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * r * sp;
        let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
        Vec3::new(a * nh.x, a * nh.y, nh.z.max(1e-6)).normalize()
    }
}

/// Mirror of `w` about `m`.
#[inline]
pub fn reflect(w: Vec3, m: Vec3) -> Vec3 {
    2.0 * w.dot(m) * m - w
}

/// Refraction of `w` through the plane of `m` with `cos_t` (from `fresnel::dielectric`) and
/// eta_ti = 1 / eta_it.
#[inline]
pub fn refract(w: Vec3, m: Vec3, cos_t: f32, eta_ti: f32) -> Vec3 {
    m * (w.dot(m) * eta_ti + cos_t) - w * eta_ti
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn d_integrates_to_one_over_projected_area() {
        // ∫ D(m) cos θm dω = 1, by a fine midpoint rule in (cos θ, φ).
        for alpha in [0.05f32, 0.3, 1.0] {
            let g = Ggx::new(alpha);
            let n = 4000;
            let mut sum = 0.0f64;
            for i in 0..n {
                // cos θ = mu, with points dense near mu = 1 where narrow lobes live.
                let x = (i as f64 + 0.5) / n as f64;
                let mu = 1.0 - x * x;
                let dmu = 2.0 * x / n as f64;
                let m = Vec3::new((1.0 - mu * mu).sqrt() as f32, 0.0, mu as f32);
                sum += g.d(m) as f64 * mu * dmu * 2.0 * std::f64::consts::PI;
            }
            assert!((sum - 1.0).abs() < 2e-3, "alpha {alpha}: {sum}");
        }
    }

    #[test]
    fn visible_normals_are_visible_and_g1_is_bounded() {
        let g = Ggx::new(0.4);
        let wo = Vec3::new(0.6, -0.2, 0.5).normalize();
        for i in 0..64 {
            for j in 0..64 {
                let m = g.sample_visible(wo, ((i as f32 + 0.5) / 64.0, (j as f32 + 0.5) / 64.0));
                assert!((m.length() - 1.0).abs() < 1e-4 && m.z > 0.0 && m.dot(wo) > -1e-4, "{m}");
            }
        }
        let n = Vec3::Z;
        assert!((g.g1(Vec3::Z, n) - 1.0).abs() < 1e-6);
        assert!(g.g1(Vec3::new(0.99, 0.0, 0.14).normalize(), n) < 1.0);
    }
}
