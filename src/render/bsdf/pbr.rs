//! The glTF 2.0 metallic-roughness material exactly as the specification's Appendix B
//! ("BRDF Implementation", its sample implementation) writes it:
//!
//! ```text
//! alpha = roughness²;  D = GGX;  Vis = height-correlated Smith / (4 |N·L| |N·V|)
//! Fw = (1 - |V·H|)^5;  F = f0 + (1 - f0) Fw,  f0 = ((1 - ior) / (1 + ior))² (0.04 at ior 1.5)
//! dielectric = (1 - F) baseColor / π + F D Vis
//! metal      = D Vis (baseColor + (1 - baseColor) Fw)
//! f          = (1 - metallic) dielectric + metallic metal
//! ```
//!
//! Reflection only. Sampled by the GGX visible normals seen from V (the specular lobe) or by
//! the cosine (the diffuse lobe), the lobe chosen in proportion to an estimate of their
//! weights at N·V, both densities combined (one-sample MIS).
//!
//! Optionally (`multiscatter`, off by default so the specification holds), the metal gets
//! Kulla and Conty's (2017) multiple-scattering lobe, which puts back the energy single
//! scattering loses at high roughness (Blender's Multiscatter GGX does the same job):
//! f_ms = F_ms (1 - E(μo)) (1 - E(μi)) / (π (1 - E_avg)), with E the specular albedo of this
//! lobe (tabulated once, `tables`), F_ms = F_avg² E_avg / (1 - F_avg (1 - E_avg)),
//! F_avg = f0 + (1 - f0) / 21 for Schlick's Fresnel.

use std::f32::consts::PI;
use std::sync::OnceLock;

use glam::Vec3;

use super::diffuse::cosine_hemisphere;
use super::fresnel::schlick_weight;
use super::microfacet::{Ggx, reflect};
use super::{Sample, luminance};
use crate::simd::lanes::{MAX, Mask, Real, V3, choose};

#[derive(Debug, Clone, Copy)]
pub struct Pbr<F: Real> {
    pub base_color: V3<F>,
    pub metallic: F,
    /// The glTF (perceptual) roughness; alpha = roughness².
    pub roughness: F,
    /// Reflectance at normal incidence of the dielectric part.
    pub f0: F,
    pub multiscatter: F::M,
}

/// f0 of a dielectric of index `ior` against air.
pub fn f0_of_ior(ior: f32) -> f32 {
    ((ior - 1.0) / (ior + 1.0)).powi(2)
}

impl<F: Real> Pbr<F> {
    #[inline(always)]
    fn ggx(&self) -> Ggx<F> {
        Ggx::new(self.roughness * self.roughness)
    }

    /// D Vis of Appendix B.
    #[inline(always)]
    fn specular(&self, v: V3<F>, l: V3<F>, h: V3<F>) -> F {
        let one = F::one();
        let a = self.roughness * self.roughness;
        let a2 = a * a;
        let (nl, nv) = (l.z, v.z);
        let vis =
            one / (F::splat(2.0) * (nv * (a2 + (one - a2) * nl * nl).sqrt() + nl * (a2 + (one - a2) * nv * nv).sqrt()));
        let back = h.dot(l).le(F::zero()) | h.dot(v).le(F::zero());
        F::select(back, F::zero(), self.ggx().d(h) * vis)
    }

    /// f for the local directions (v, l).
    #[inline(always)]
    fn f(&self, v: V3<F>, l: V3<F>) -> V3<F> {
        let one = F::one();
        let h = (v + l).normalize();
        let spec = self.specular(v, l, h);
        let fw = schlick_weight(v.dot(h));
        let f = self.f0 + (one - self.f0) * fw;
        let c = self.base_color;
        let spec3 = V3::new(f * spec, f * spec, f * spec);
        let dielectric = c * ((one - f) / F::splat(PI)) + spec3;
        let mut metal = (c + (V3::splat(Vec3::ONE) - c) * fw) * spec;
        if self.multiscatter.any() {
            let ms = metal + self.multiscatter_lobe(v.z, l.z);
            metal = V3::select(self.multiscatter, ms, metal);
        }
        let f = dielectric * (one - self.metallic) + metal * self.metallic;
        V3::select(v.z.le(F::zero()) | l.z.le(F::zero()), V3::zero(), f)
    }

    /// Kulla-Conty's lobe for the metal (per channel: F_avg depends on the base colour).
    #[inline(always)]
    fn multiscatter_lobe(&self, mu_o: F, mu_i: F) -> V3<F> {
        let one = F::one();
        let t = tables();
        let (eo, ei, eavg) = (t.e(self.roughness, mu_o), t.e(self.roughness, mu_i), t.e_avg(self.roughness));
        let c = self.base_color;
        let white = V3::splat(Vec3::ONE);
        let favg = c + (white - c) / F::splat(21.0);
        let fms = favg * favg * eavg / (white - favg * (one - eavg));
        let lobe = fms * ((one - eo) * (one - ei) / (F::splat(PI) * (one - eavg)));
        V3::select(eavg.ge(one), V3::zero(), lobe)
    }

    /// The probability of sampling the specular lobe.
    #[inline(always)]
    fn specular_probability(&self, nv: F) -> F {
        let one = F::one();
        let fw = schlick_weight(nv);
        let m = self.metallic;
        let c = self.base_color;
        let f = self.f0 + (one - self.f0) * fw;
        let spec = (one - m) * f + m * luminance(c + (V3::splat(Vec3::ONE) - c) * fw);
        let lc = luminance(c);
        let diffuse = (one - m) * (one - f) * lc;
        let diffuse = F::select(self.multiscatter, diffuse + m * F::splat(0.25) * lc, diffuse);
        let p = (spec / (spec + diffuse)).clamp(F::zero(), one);
        F::select((spec + diffuse).le(F::zero()), one, p)
    }

    #[inline(always)]
    pub fn sample(&self, v: V3<F>, uc: F, u: (F, F)) -> Sample<F> {
        let ps = self.specular_probability(v.z);
        let l = choose!(uc.lt(ps), reflect(v, self.ggx().sample_visible(v, u)), cosine_hemisphere(u));
        let pdf = self.pdf_with(v, l, ps);
        let weight = self.f(v, l) * (l.z / pdf);
        let valid = !v.z.le(F::zero()) & !l.z.le(F::zero()) & !pdf.le(F::zero());
        Sample { wi: l, weight, pdf, delta: F::M::splat(false), eta: F::one(), valid }
    }

    #[inline(always)]
    fn pdf_with(&self, v: V3<F>, l: V3<F>, ps: F) -> F {
        let h = (v + l).normalize();
        let vh = v.dot(h);
        let spec = self.ggx().pdf_visible(v, h) / (F::splat(4.0) * vh);
        let spec = F::select(ps.gt(F::zero()) & vh.gt(F::zero()), spec, F::zero());
        ps * spec + (F::one() - ps) * l.z / F::splat(PI)
    }

    /// (f, pdf) for the local directions (v, l).
    #[inline(always)]
    pub fn eval(&self, v: V3<F>, l: V3<F>) -> (V3<F>, F) {
        let off = v.z.le(F::zero()) | l.z.le(F::zero());
        let pdf = self.pdf_with(v, l, self.specular_probability(v.z));
        (self.f(v, l), F::select(off, F::zero(), pdf))
    }
}

/// E(μ, roughness), the directional albedo of Appendix B's specular lobe without Fresnel,
/// and its cosine-weighted average, on a grid (roughness × μ, each 32 points), computed once
/// by deterministic visible-normal quadrature (E = mean of G2 / G1(V) over the visible
/// normals; 64 × 64 stratified points a cell).
pub(crate) struct MsTables {
    e: Vec<f32>,
    e_avg: Vec<f32>,
}

const MS_N: usize = 32;

pub(crate) fn tables() -> &'static MsTables {
    static T: OnceLock<MsTables> = OnceLock::new();
    T.get_or_init(|| {
        let mut e = vec![0f32; MS_N * MS_N];
        let mut e_avg = vec![0f32; MS_N];
        const Q: usize = 64;
        for ri in 0..MS_N {
            let roughness = ri as f32 / (MS_N - 1) as f32;
            let p = Pbr { base_color: V3::splat(Vec3::ONE), metallic: 1.0, roughness, f0: 1.0, multiscatter: false };
            let g = p.ggx();
            let mut avg = 0.0f64;
            for mi in 0..MS_N {
                let mu = ((mi as f32 + 0.5) / MS_N as f32).max(1e-3);
                let v = V3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
                let mut sum = 0.0f64;
                for a in 0..Q {
                    for b in 0..Q {
                        let h = g.sample_visible(v, ((a as f32 + 0.5) / Q as f32, (b as f32 + 0.5) / Q as f32));
                        let l = reflect(v, h);
                        if l.z > 0.0 {
                            sum += (g.g_correlated(v, l) / g.g1(v, h).max(1e-12)) as f64;
                        }
                    }
                }
                let em = (sum / (Q * Q) as f64) as f32;
                e[ri * MS_N + mi] = em.min(1.0);
                avg += 2.0 * em as f64 * mu as f64 / MS_N as f64;
            }
            e_avg[ri] = (avg as f32).min(1.0);
        }
        MsTables { e, e_avg }
    })
}

impl MsTables {
    /// E at (roughness, μ), bilinear on the grid, a lane at a time for the loads.
    #[inline(always)]
    fn e<F: Real>(&self, roughness: F, mu: F) -> F {
        let n = MS_N as f32;
        let x = roughness.clamp(F::zero(), F::one()) * F::splat(n - 1.0);
        let y = (mu.clamp(F::zero(), F::one()) * F::splat(n) - F::splat(0.5)).clamp(F::zero(), F::splat(n - 1.0));
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (xi, yi) = (x0.to_array(), y0.to_array());
        let mut c = [[0f32; MAX]; 4];
        for j in 0..F::W {
            let (x0, y0) = (xi[j] as usize, yi[j] as usize);
            let (x1, y1) = ((x0 + 1).min(MS_N - 1), (y0 + 1).min(MS_N - 1));
            let at = |r: usize, m: usize| self.e[r * MS_N + m];
            (c[0][j], c[1][j], c[2][j], c[3][j]) = (at(x0, y0), at(x0, y1), at(x1, y0), at(x1, y1));
        }
        let c = c.map(|a| F::from_array(&a));
        let one = F::one();
        let top = c[0] * (one - fy) + c[1] * fy;
        let bot = c[2] * (one - fy) + c[3] * fy;
        top * (one - fx) + bot * fx
    }

    #[inline(always)]
    fn e_avg<F: Real>(&self, roughness: F) -> F {
        let x = roughness.clamp(F::zero(), F::one()) * F::splat((MS_N - 1) as f32);
        let x0 = x.floor();
        let fx = x - x0;
        let xi = x0.to_array();
        let (mut a, mut b) = ([0f32; MAX], [0f32; MAX]);
        for j in 0..F::W {
            let x0 = xi[j] as usize;
            (a[j], b[j]) = (self.e_avg[x0], self.e_avg[(x0 + 1).min(MS_N - 1)]);
        }
        F::from_array(&a) * (F::one() - fx) + F::from_array(&b) * fx
    }
}
