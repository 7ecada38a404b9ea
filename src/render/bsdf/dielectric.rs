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

use super::microfacet::{Ggx, MIN_ALPHA, reflect, refract};
use super::{BsdfFlags, Sample, fresnel};
use crate::simd::lanes::{Mask, Real, V3, choose};

#[derive(Debug, Clone, Copy)]
pub struct Dielectric<F> {
    pub eta: F,
    pub alpha: F,
}

/// Flips `w` to the +z hemisphere.
#[inline(always)]
fn up<F: Real>(w: V3<F>) -> V3<F> {
    V3::select(w.z.lt(F::zero()), -w, w)
}

impl Dielectric<f32> {
    pub fn flags(&self) -> BsdfFlags {
        if self.alpha < MIN_ALPHA { BsdfFlags::DELTA_BOTH } else { BsdfFlags::GLOSSY_BOTH }
    }
}

/// The half vector of a pair of directions and what `f` and `pdf` share.
struct Half<F: Real> {
    m: V3<F>,
    /// The relative index seen from `wo`'s side.
    eta: F,
    reflect: F::M,
    /// The pair has a half vector on the +z side that both directions see the front of.
    ok: F::M,
}

impl<F: Real> Dielectric<F> {
    #[inline(always)]
    fn smooth(&self) -> F::M {
        self.alpha.lt(F::splat(MIN_ALPHA))
    }

    /// The relative index seen from `wo`'s side and the half vector of the pair (+z side).
    #[inline(always)]
    fn half(&self, wo: V3<F>, wi: V3<F>) -> Half<F> {
        let zero = F::zero();
        let reflect = (wo.z * wi.z).gt(zero);
        let eta = F::select(wo.z.gt(zero), self.eta, F::one() / self.eta);
        let m = V3::select(reflect, wo + wi, wo + wi * eta);
        let nonzero = !m.length_squared().eq(zero);
        let m = up(m.normalize());
        // Back-facing microfacets contribute nothing.
        let front = !(wo.dot(m) * wo.z).le(zero) & !(wi.dot(m) * wi.z).le(zero);
        let ok = !wo.z.eq(zero) & !wi.z.eq(zero) & nonzero & front;
        Half { m, eta, reflect, ok }
    }

    /// (f, pdf) for the local directions (wo, wi).
    #[inline(always)]
    pub fn eval(&self, wo: V3<F>, wi: V3<F>) -> (V3<F>, F) {
        let zero = F::zero();
        let Half { m, eta, reflect, ok } = self.half(wo, wi);
        let ok = ok & !self.smooth();
        let g = Ggx::new(self.alpha);
        let (fr, _, _) = fresnel::dielectric(wo.dot(m), self.eta);
        let dg = g.d(m) * g.g_separable(wo, wi, m);
        let denom = wo.dot(m) + eta * wi.dot(m);
        let f_r = fr * dg / (F::splat(4.0) * (wo.z * wi.z).abs());
        // Radiance: the eta² of importance transport is divided out.
        let f_t = (F::one() - fr) * dg * (wo.dot(m) * wi.dot(m)).abs() / ((wo.z * wi.z).abs() * denom * denom);
        let f = F::select(reflect, f_r, f_t);
        let pm = g.pdf_visible(up(wo), m);
        let p_r = pm * fr / (F::splat(4.0) * wo.dot(m).abs());
        let p_t = pm * (F::one() - fr) * eta * eta * wi.dot(m).abs() / (denom * denom);
        let pdf = F::select(reflect, p_r, p_t);
        (V3::select(ok, V3::new(f, f, f), V3::zero()), F::select(ok, pdf, zero))
    }

    /// The density of sampling `wi` (local) for `wo`.
    #[inline(always)]
    fn pdf(&self, wo: V3<F>, wi: V3<F>) -> F {
        self.eval(wo, wi).1
    }

    #[inline(always)]
    pub fn sample(&self, wo: V3<F>, uc: F, u: (F, F)) -> Sample<F> {
        let zero = F::zero();
        let smooth = self.smooth();
        let valid = !wo.z.eq(zero);
        choose!(
            smooth,
            {
                let (fr, cos_t, eta_it) = fresnel::dielectric(wo.z, self.eta);
                let refl = uc.lt(fr);
                let eta_ti = F::one() / eta_it;
                Sample {
                    wi: V3::select(
                        refl,
                        V3::new(-wo.x, -wo.y, wo.z),
                        refract(wo, V3::splat(glam::Vec3::Z), cos_t, eta_ti),
                    ),
                    weight: V3::select(refl, V3::splat(glam::Vec3::ONE), {
                        let s = eta_ti * eta_ti;
                        V3::new(s, s, s)
                    }),
                    pdf: F::select(refl, fr, F::one() - fr),
                    delta: F::M::splat(true),
                    eta: F::select(refl, F::one(), eta_it),
                    valid,
                }
            },
            {
                let g = Ggx::new(self.alpha);
                let m = g.sample_visible(up(wo), u);
                let (fr, cos_t, eta_it) = fresnel::dielectric(wo.dot(m), self.eta);
                let refl = uc.lt(fr);
                let eta_ti = F::one() / eta_it;
                let wi = V3::select(refl, reflect(wo, m), refract(wo, m, cos_t, eta_ti));
                let scale = F::select(refl, F::one(), eta_ti * eta_ti);
                let same_side = (wi.z * wo.z).gt(zero);
                let pdf = self.pdf(wo, wi);
                // With visible normals and F chosen by F, f |cos| / pdf = G1(wi) (times 1/eta²
                // through a refraction).
                let w = g.g1(wi, m) * scale;
                Sample {
                    wi,
                    weight: V3::new(w, w, w),
                    pdf,
                    delta: F::M::splat(false),
                    eta: F::select(refl, F::one(), eta_it),
                    valid: valid & same_side.same(refl) & !wi.z.eq(zero) & !pdf.le(zero),
                }
            },
        )
    }
}

/// A thin dielectric slab of index `eta` (a window pane): light is reflected or passes
/// straight through, both delta.
#[derive(Debug, Clone, Copy)]
pub struct ThinDielectric<F> {
    pub eta: F,
    /// Multiplies the transmitted light (glTF transmission tints it by the base colour).
    pub tint: V3<F>,
}

impl<F: Real> ThinDielectric<F> {
    /// Reflectance of the slab, the inter-reflections inside it summed.
    #[inline(always)]
    pub fn reflectance(&self, cos: F) -> F {
        let (r, _, _) = fresnel::dielectric(cos.abs(), self.eta);
        let t = F::one() - r;
        let sum = r + t * t * r / (F::one() - r * r);
        F::select(r.lt(F::one()), sum, r)
    }

    #[inline(always)]
    pub fn sample(&self, wo: V3<F>, uc: F) -> Sample<F> {
        let r = self.reflectance(wo.z);
        let refl = uc.lt(r);
        Sample {
            wi: V3::select(refl, V3::new(-wo.x, -wo.y, wo.z), -wo),
            weight: V3::select(refl, V3::splat(glam::Vec3::ONE), self.tint),
            pdf: F::select(refl, r, F::one() - r),
            delta: F::M::splat(true),
            eta: F::one(),
            valid: !wo.z.eq(F::zero()),
        }
    }
}
