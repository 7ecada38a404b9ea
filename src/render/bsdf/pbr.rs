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
use super::{BsdfFlags, BsdfSample, luminance};

#[derive(Debug, Clone, Copy)]
pub struct Pbr {
    pub base_color: Vec3,
    pub metallic: f32,
    /// The glTF (perceptual) roughness; alpha = roughness².
    pub roughness: f32,
    /// Reflectance at normal incidence of the dielectric part.
    pub f0: f32,
    pub multiscatter: bool,
}

/// f0 of a dielectric of index `ior` against air.
pub fn f0_of_ior(ior: f32) -> f32 {
    ((ior - 1.0) / (ior + 1.0)).powi(2)
}

impl Pbr {
    fn ggx(&self) -> Ggx {
        Ggx::new(self.roughness * self.roughness)
    }

    /// D Vis of Appendix B.
    #[inline]
    fn specular(&self, v: Vec3, l: Vec3, h: Vec3) -> f32 {
        if h.dot(l) <= 0.0 || h.dot(v) <= 0.0 {
            return 0.0;
        }
        let a = self.roughness * self.roughness;
        let a2 = a * a;
        let (nl, nv) = (l.z, v.z);
        let vis = 1.0 / (2.0 * (nv * (a2 + (1.0 - a2) * nl * nl).sqrt() + nl * (a2 + (1.0 - a2) * nv * nv).sqrt()));
        self.ggx().d(h) * vis
    }

    #[inline]
    pub fn f(&self, v: Vec3, l: Vec3) -> Vec3 {
        if v.z <= 0.0 || l.z <= 0.0 {
            return Vec3::ZERO;
        }
        let h = (v + l).normalize();
        let spec = self.specular(v, l, h);
        let fw = schlick_weight(v.dot(h));
        let f = self.f0 + (1.0 - self.f0) * fw;
        let c = self.base_color;
        let dielectric = c * ((1.0 - f) / PI) + Vec3::splat(f * spec);
        let mut metal = (c + (Vec3::ONE - c) * fw) * spec;
        if self.multiscatter {
            metal += self.multiscatter_lobe(v.z, l.z);
        }
        dielectric * (1.0 - self.metallic) + metal * self.metallic
    }

    /// Kulla-Conty's lobe for the metal (per channel: F_avg depends on the base colour).
    #[inline]
    fn multiscatter_lobe(&self, mu_o: f32, mu_i: f32) -> Vec3 {
        let t = tables();
        let (eo, ei, eavg) = (t.e(self.roughness, mu_o), t.e(self.roughness, mu_i), t.e_avg(self.roughness));
        if eavg >= 1.0 {
            return Vec3::ZERO;
        }
        let c = self.base_color;
        let favg = c + (Vec3::ONE - c) / 21.0;
        let fms = favg * favg * eavg / (Vec3::ONE - favg * (1.0 - eavg));
        fms * ((1.0 - eo) * (1.0 - ei) / (PI * (1.0 - eavg)))
    }

    /// The probability of sampling the specular lobe.
    #[inline]
    fn specular_probability(&self, nv: f32) -> f32 {
        let fw = schlick_weight(nv);
        let m = self.metallic;
        let c = self.base_color;
        let f = self.f0 + (1.0 - self.f0) * fw;
        let spec = (1.0 - m) * f + m * luminance(c + (Vec3::ONE - c) * fw);
        let mut diffuse = (1.0 - m) * (1.0 - f) * luminance(c);
        if self.multiscatter {
            diffuse += m * 0.25 * luminance(c);
        }
        if spec + diffuse <= 0.0 { 1.0 } else { (spec / (spec + diffuse)).clamp(0.0, 1.0) }
    }

    #[inline]
    pub fn sample_f(&self, v: Vec3, uc: f32, u: (f32, f32)) -> Option<BsdfSample> {
        if v.z <= 0.0 {
            return None;
        }
        let ps = self.specular_probability(v.z);
        let l = if uc < ps {
            let h = self.ggx().sample_visible(v, u);
            reflect(v, h)
        } else {
            cosine_hemisphere(u)
        };
        if l.z <= 0.0 {
            return None;
        }
        let pdf = self.pdf_with(v, l, ps);
        if pdf <= 0.0 {
            return None;
        }
        let weight = self.f(v, l) * (l.z / pdf);
        Some(BsdfSample { wi: l, weight, pdf, flags: BsdfFlags::GLOSSY_REFLECTION, eta: 1.0 })
    }

    #[inline]
    fn pdf_with(&self, v: Vec3, l: Vec3, ps: f32) -> f32 {
        let h = (v + l).normalize();
        let spec = if ps > 0.0 && v.dot(h) > 0.0 { self.ggx().pdf_visible(v, h) / (4.0 * v.dot(h)) } else { 0.0 };
        ps * spec + (1.0 - ps) * l.z / PI
    }

    #[inline]
    pub fn pdf(&self, v: Vec3, l: Vec3) -> f32 {
        if v.z <= 0.0 || l.z <= 0.0 {
            return 0.0;
        }
        self.pdf_with(v, l, self.specular_probability(v.z))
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
            let p = Pbr { base_color: Vec3::ONE, metallic: 1.0, roughness, f0: 1.0, multiscatter: false };
            let g = p.ggx();
            let mut avg = 0.0f64;
            for mi in 0..MS_N {
                let mu = ((mi as f32 + 0.5) / MS_N as f32).max(1e-3);
                let v = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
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
    fn e(&self, roughness: f32, mu: f32) -> f32 {
        let x = roughness.clamp(0.0, 1.0) * (MS_N - 1) as f32;
        let y = (mu.clamp(0.0, 1.0) * MS_N as f32 - 0.5).clamp(0.0, (MS_N - 1) as f32);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(MS_N - 1), (y0 + 1).min(MS_N - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let at = |r: usize, m: usize| self.e[r * MS_N + m];
        let top = at(x0, y0) * (1.0 - fy) + at(x0, y1) * fy;
        let bot = at(x1, y0) * (1.0 - fy) + at(x1, y1) * fy;
        top * (1.0 - fx) + bot * fx
    }

    fn e_avg(&self, roughness: f32) -> f32 {
        let x = roughness.clamp(0.0, 1.0) * (MS_N - 1) as f32;
        let x0 = x.floor() as usize;
        let x1 = (x0 + 1).min(MS_N - 1);
        let fx = x - x0 as f32;
        self.e_avg[x0] * (1.0 - fx) + self.e_avg[x1] * fx
    }
}
