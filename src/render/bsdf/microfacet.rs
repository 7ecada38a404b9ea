//! The GGX (Trowbridge-Reitz) microfacet distribution, isotropic, in the local shading
//! frame (z = the shading normal): D, the Smith masking terms (separable, as Mitsuba's rough
//! conductor and dielectric use; height-correlated, as the glTF specification's Appendix B
//! writes), and the sampling of visible normals (Heitz 2018, "Sampling the GGX Distribution
//! of Visible Normals").

use std::f32::consts::PI;

use crate::simd::lanes::{Real, V3};

/// The smallest alpha treated as rough: below it the lobe is numerically a mirror, and BSDFs
/// switch to their delta forms.
pub const MIN_ALPHA: f32 = 1e-4;

#[derive(Debug, Clone, Copy)]
pub struct Ggx<F> {
    pub alpha: F,
}

impl<F: Real> Ggx<F> {
    #[inline(always)]
    pub fn new(alpha: F) -> Ggx<F> {
        Ggx { alpha: alpha.max(F::splat(MIN_ALPHA)) }
    }

    /// D(m) for a unit normal m in the local frame (0 below the surface).
    #[inline(always)]
    pub fn d(&self, m: V3<F>) -> F {
        // 1 / (π α² cos⁴θ (1 + tan²θ / α²)²), written without 1 − cos²θ: at a small α that
        // difference cancels in f32 near the peak and D came out infinite or zero (a smooth
        // glTF metal rendered dark).
        let a2 = self.alpha * self.alpha;
        let t = (m.x * m.x + m.y * m.y) / a2 + m.z * m.z;
        F::select(m.z.le(F::zero()), F::zero(), F::one() / (F::splat(PI) * a2 * t * t))
    }

    /// Smith's Λ(w).
    #[inline(always)]
    pub fn lambda(&self, w: V3<F>) -> F {
        let c2 = w.z * w.z;
        let tan2 = (w.x * w.x + w.y * w.y) / c2;
        let l = F::splat(0.5) * ((F::one() + self.alpha * self.alpha * tan2).sqrt() - F::one());
        F::select(c2.le(F::zero()), F::splat(f32::INFINITY), l)
    }

    /// G1(w, m): 0 where w and m are on opposite sides, as Mitsuba's.
    #[inline(always)]
    pub fn g1(&self, w: V3<F>, m: V3<F>) -> F {
        let g = F::one() / (F::one() + self.lambda(w));
        F::select((w.dot(m) * w.z).le(F::zero()), F::zero(), g)
    }

    /// The separable masking-shadowing G1(wi, m) G1(wo, m) (Mitsuba's form).
    #[inline(always)]
    pub fn g_separable(&self, wo: V3<F>, wi: V3<F>, m: V3<F>) -> F {
        self.g1(wo, m) * self.g1(wi, m)
    }

    /// The height-correlated form 1 / (1 + Λ(wo) + Λ(wi)).
    #[inline(always)]
    pub fn g_correlated(&self, wo: V3<F>, wi: V3<F>) -> F {
        F::one() / (F::one() + self.lambda(wo) + self.lambda(wi))
    }

    /// Density of the visible normals seen from `wo` (wo.z > 0): G1(wo) max(0, wo·m) D(m) / wo.z.
    #[inline(always)]
    pub fn pdf_visible(&self, wo: V3<F>, m: V3<F>) -> F {
        let p = self.g1(wo, m) * f32_max0(wo.dot(m)) * self.d(m) / wo.z;
        F::select(wo.z.le(F::zero()), F::zero(), p)
    }

    /// A visible normal for `wo` (wo.z > 0) from the 2D number `u`: Heitz 2018, stretching
    /// `wo`, sampling the projected hemisphere, unstretching.
    #[inline(always)]
    pub fn sample_visible(&self, wo: V3<F>, (u1, u2): (F, F)) -> V3<F> {
        let a = self.alpha;
        let vh = V3::new(a * wo.x, a * wo.y, wo.z).normalize();
        let len2 = vh.x * vh.x + vh.y * vh.y;
        let t1 =
            V3::select(len2.gt(F::zero()), V3::new(-vh.y, vh.x, F::zero()) / len2.sqrt(), V3::splat(glam::Vec3::X));
        let t2 = vh.cross(t1);
        let r = u1.sqrt();
        let (sp, cp) = crate::math::trig::sin_cos_turns(u2);
        let p1 = r * cp;
        let s = F::splat(0.5) * (F::one() + vh.z);
        let p2 = (F::one() - s) * f32_max0(F::one() - p1 * p1).sqrt() + s * r * sp;
        let nh = t1 * p1 + t2 * p2 + vh * f32_max0(F::one() - p1 * p1 - p2 * p2).sqrt();
        V3::new(a * nh.x, a * nh.y, nh.z.max(F::splat(1e-6))).normalize()
    }
}

/// `f32::max(x, 0.0)`: NaN gives 0.
#[inline(always)]
pub fn f32_max0<F: Real>(x: F) -> F {
    x.max(F::zero())
}

/// Mirror of `w` about `m`.
#[inline(always)]
pub fn reflect<F: Real>(w: V3<F>, m: V3<F>) -> V3<F> {
    m * (F::splat(2.0) * w.dot(m)) - w
}

/// Refraction of `w` through the plane of `m` with `cos_t` (from `fresnel::dielectric`) and
/// eta_ti = 1 / eta_it.
#[inline(always)]
pub fn refract<F: Real>(w: V3<F>, m: V3<F>, cos_t: F, eta_ti: F) -> V3<F> {
    m * (w.dot(m) * eta_ti + cos_t) - w * eta_ti
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn v(w: Vec3) -> V3<f32> {
        w.into()
    }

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
                sum += g.d(v(m)) as f64 * mu * dmu * 2.0 * std::f64::consts::PI;
            }
            assert!((sum - 1.0).abs() < 2e-3, "alpha {alpha}: {sum}");
        }
    }

    #[test]
    fn visible_normals_are_visible_and_g1_is_bounded() {
        let g = Ggx::new(0.4f32);
        let wo = Vec3::new(0.6, -0.2, 0.5).normalize();
        for i in 0..64 {
            for j in 0..64 {
                let m: Vec3 = g.sample_visible(v(wo), ((i as f32 + 0.5) / 64.0, (j as f32 + 0.5) / 64.0)).into();
                assert!((m.length() - 1.0).abs() < 1e-4 && m.z > 0.0 && m.dot(wo) > -1e-4, "{m}");
            }
        }
        let n = Vec3::Z;
        assert!((g.g1(v(Vec3::Z), v(n)) - 1.0).abs() < 1e-6);
        assert!(g.g1(v(Vec3::new(0.99, 0.0, 0.14).normalize()), v(n)) < 1.0);
    }
}
