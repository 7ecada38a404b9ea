//! BSDFs: how a surface scatters light, as a closed set of variants matched with `match`
//! (pbrt-v4's style: no `dyn` in the hot loop, and a new variant is a compile error wherever
//! it must be handled).
//!
//! Directions are unit vectors pointing away from the surface: `wo` towards where the light
//! goes (the previous path vertex), `wi` towards where it comes from. A BSDF is evaluated in
//! its shading [`Frame`], whose normal is on the side of `wo` (surfaces are two-sided; a
//! dielectric knows from `entering` which medium `wo` is in). `f` excludes the cosine; a
//! sample's `weight` is f |cos θi| / pdf.
//!
//! Adding a BSDF: a file beside `diffuse.rs` with `f`, `sample_f` and `pdf` in the local
//! frame, a variant here, and the compiler lists every `match` to extend (see
//! docs/architecture.md). The tests in `tests.rs` check every variant's sampling against its
//! pdf (chi-square) and its albedo.

mod conductor;
mod dielectric;
mod diffuse;
pub(crate) mod fresnel;
pub(crate) mod microfacet;
pub(crate) mod pbr;
#[cfg(test)]
mod tests;

use glam::Vec3;

pub use conductor::Conductor;
pub use dielectric::{Dielectric, ThinDielectric};
pub use diffuse::Diffuse;
pub use pbr::Pbr;

/// What kind of scattering a BSDF (or one of its samples) does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BsdfFlags {
    pub reflection: bool,
    pub transmission: bool,
    /// A Dirac delta lobe (a mirror, smooth glass): only sampling finds it, `f` and `pdf`
    /// are zero for any given pair of directions.
    pub delta: bool,
}

impl BsdfFlags {
    pub const DIFFUSE_REFLECTION: BsdfFlags = BsdfFlags { reflection: true, transmission: false, delta: false };
    pub const GLOSSY_REFLECTION: BsdfFlags = BsdfFlags::DIFFUSE_REFLECTION;
    pub const DELTA_REFLECTION: BsdfFlags = BsdfFlags { reflection: true, transmission: false, delta: true };
    pub const DELTA_TRANSMISSION: BsdfFlags = BsdfFlags { reflection: false, transmission: true, delta: true };
    pub const GLOSSY_TRANSMISSION: BsdfFlags = BsdfFlags { reflection: false, transmission: true, delta: false };
    pub const DELTA_BOTH: BsdfFlags = BsdfFlags { reflection: true, transmission: true, delta: true };
    pub const GLOSSY_BOTH: BsdfFlags = BsdfFlags { reflection: true, transmission: true, delta: false };
}

/// A sampled incident direction.
#[derive(Debug, Clone, Copy)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// f(wo, wi) |cos θi| / pdf: what the path throughput is multiplied by.
    pub weight: Vec3,
    /// Solid-angle density of `wi` (for a delta lobe, the discrete probability of the lobe).
    pub pdf: f32,
    pub flags: BsdfFlags,
    /// n_t / n_i of a refraction (1 otherwise): Russian roulette undoes its radiance scaling.
    pub eta: f32,
}

/// The shading frame a BSDF is evaluated in: an orthonormal basis around the shading normal,
/// and the geometric normal, both on the side of `wo`.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub t: Vec3,
    pub b: Vec3,
    /// Unit shading normal, on the side of `wo`.
    pub ns: Vec3,
    /// Unit geometric normal, on the side of `wo`.
    pub ng: Vec3,
}

impl Frame {
    #[inline]
    pub fn new(ns: Vec3, ng: Vec3) -> Frame {
        let (t, b) = basis(ns);
        Frame { t, b, ns, ng }
    }

    #[inline]
    pub fn to_local(self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.ns))
    }

    #[inline]
    pub fn to_world(self, v: Vec3) -> Vec3 {
        v.x * self.t + v.y * self.b + v.z * self.ns
    }

    /// Whether world direction `wi` lies on the geometric side that a reflection (`true`) or
    /// a transmission (`false`) must reach: interpolated normals must not let light through a
    /// facet, nor reflect it from below.
    #[inline]
    pub fn geometric_side_ok(&self, wi: Vec3, reflection: bool) -> bool {
        (wi.dot(self.ng) > 0.0) == reflection
    }
}

#[derive(Debug, Clone, Copy)]
pub enum Bsdf {
    Diffuse(Diffuse),
    /// glTF 2.0 metallic-roughness (the specification's Appendix B).
    Pbr(Pbr),
    Conductor(Conductor),
    Dielectric(Dielectric),
    ThinDielectric(ThinDielectric),
}

impl Bsdf {
    pub fn flags(&self) -> BsdfFlags {
        match self {
            Bsdf::Diffuse(_) => BsdfFlags::DIFFUSE_REFLECTION,
            Bsdf::Pbr(_) => BsdfFlags::GLOSSY_REFLECTION,
            Bsdf::Conductor(c) => c.flags(),
            Bsdf::Dielectric(d) => d.flags(),
            Bsdf::ThinDielectric(_) => BsdfFlags::DELTA_BOTH,
        }
    }

    /// f(wo, wi), without the cosine (world directions).
    #[cfg(test)]
    #[inline]
    pub fn f(&self, frame: &Frame, wo: Vec3, wi: Vec3) -> Vec3 {
        self.eval(frame, frame.to_local(wo), wi).0
    }

    /// The solid-angle density with which `sample_f` returns wi.
    #[cfg(test)]
    #[inline]
    pub fn pdf(&self, frame: &Frame, wo: Vec3, wi: Vec3) -> f32 {
        self.eval(frame, frame.to_local(wo), wi).1
    }

    /// f(wo, wi) without the cosine, and the density of sampling wi, at once (what next-event
    /// estimation with MIS needs), for `lo` = wo in the frame (world `wi`).
    #[inline]
    pub fn eval(&self, frame: &Frame, lo: Vec3, wi: Vec3) -> (Vec3, f32) {
        let li = frame.to_local(wi);
        let reflection = li.z * lo.z > 0.0;
        if !frame.geometric_side_ok(wi, reflection) {
            return (Vec3::ZERO, 0.0);
        }
        match self {
            Bsdf::Diffuse(d) => (d.f(lo, li), d.pdf(lo, li)),
            Bsdf::Pbr(p) => (p.f(lo, li), p.pdf(lo, li)),
            Bsdf::Conductor(c) => (c.f(lo, li), c.pdf(lo, li)),
            Bsdf::Dielectric(d) => (d.f(lo, li), d.pdf(lo, li)),
            Bsdf::ThinDielectric(_) => (Vec3::ZERO, 0.0),
        }
    }

    /// Samples wi for `wo` with the 1D number `uc` (choosing a lobe) and the 2D number `u`;
    /// `None` when the sample carries no light.
    #[cfg(test)]
    #[inline]
    pub fn sample_f(&self, frame: &Frame, wo: Vec3, uc: f32, u: (f32, f32)) -> Option<BsdfSample> {
        self.sample_local(frame, frame.to_local(wo), uc, u)
    }

    /// `sample_f` for `lo` = wo in the frame.
    // Inlined into the path loop: called, it returned its result through the stack, and the
    // caller's wide load of it stalled on the callee's narrow stores (store forwarding).
    #[inline(always)]
    pub fn sample_local(&self, frame: &Frame, lo: Vec3, uc: f32, u: (f32, f32)) -> Option<BsdfSample> {
        let s = match self {
            Bsdf::Diffuse(d) => d.sample_f(lo, u),
            Bsdf::Pbr(p) => p.sample_f(lo, uc, u),
            Bsdf::Conductor(c) => c.sample_f(lo, u),
            Bsdf::Dielectric(d) => d.sample_f(lo, uc, u),
            Bsdf::ThinDielectric(t) => t.sample_f(lo, uc),
        }?;
        // Unit already: the frame is orthonormal (no renormalisation, as Mitsuba).
        let wi = frame.to_world(s.wi);
        let reflection = s.wi.z * lo.z > 0.0;
        if !frame.geometric_side_ok(wi, reflection) {
            return None;
        }
        Some(BsdfSample { wi, ..s })
    }

    /// The reflectance a denoiser's albedo guide (and the albedo AOV) shows.
    pub fn albedo(&self) -> Vec3 {
        match self {
            Bsdf::Diffuse(d) => d.albedo,
            Bsdf::Pbr(p) => p.base_color,
            Bsdf::Conductor(c) => fresnel::conductor(1.0, c.eta, c.k),
            Bsdf::Dielectric(_) | Bsdf::ThinDielectric(_) => Vec3::ONE,
        }
    }
}

/// Builds an orthonormal basis around unit `n` (Duff et al. 2017, "Building an Orthonormal
/// Basis, Revisited").
#[inline]
pub fn basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x), Vec3::new(b, sign + n.y * n.y * a, -n.y))
}

/// Luminance (Rec. 709 weights) of linear RGB.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}
