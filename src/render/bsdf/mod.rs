//! BSDFs: how a surface scatters light, as a closed set of variants matched with `match`
//! (pbrt-v4's style: no `dyn` in the hot loop, and a new variant is a compile error wherever
//! it must be handled). Directions are in world space, all pointing away from the surface:
//! `wo` towards where the light goes (the previous path vertex), `wi` towards where it comes
//! from. A BSDF carries its shading frame (shading normal `ns`, geometric normal `ng`, both
//! on the side `wo` is on).
//!
//! Adding a BSDF: a file beside `diffuse.rs` with `f`, `sample_f` and `pdf`, a variant here,
//! and the compiler lists every `match` to extend (see docs/architecture.md).

mod diffuse;

use glam::Vec3;

pub use diffuse::Diffuse;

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
}

/// The shading frame a BSDF is evaluated in.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// Unit shading normal, on the side of `wo`.
    pub ns: Vec3,
    /// Unit geometric normal, on the side of `wo`.
    pub ng: Vec3,
}

#[derive(Debug, Clone, Copy)]
pub enum Bsdf {
    Diffuse(Diffuse),
}

impl Bsdf {
    pub fn flags(&self) -> BsdfFlags {
        match self {
            Bsdf::Diffuse(_) => BsdfFlags::DIFFUSE_REFLECTION,
        }
    }

    /// f(wo, wi), without the cosine.
    #[inline]
    pub fn f(&self, frame: &Frame, wo: Vec3, wi: Vec3) -> Vec3 {
        match self {
            Bsdf::Diffuse(d) => d.f(frame, wo, wi),
        }
    }

    /// Samples wi for `wo` with the 2D number `u`; `None` when the sample carries no light.
    #[inline]
    pub fn sample_f(&self, frame: &Frame, wo: Vec3, u: (f32, f32)) -> Option<BsdfSample> {
        match self {
            Bsdf::Diffuse(d) => d.sample_f(frame, wo, u),
        }
    }

    /// The solid-angle density with which `sample_f` returns wi.
    #[inline]
    pub fn pdf(&self, frame: &Frame, wo: Vec3, wi: Vec3) -> f32 {
        match self {
            Bsdf::Diffuse(d) => d.pdf(frame, wo, wi),
        }
    }

    /// The reflectance a denoiser's albedo guide shows.
    pub fn albedo(&self) -> Vec3 {
        match self {
            Bsdf::Diffuse(d) => d.albedo,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal() {
        for n in [Vec3::Z, -Vec3::Z, Vec3::new(0.3, -0.5, 0.81).normalize(), Vec3::X] {
            let (t, b) = basis(n);
            assert!(t.dot(n).abs() < 1e-5 && b.dot(n).abs() < 1e-5 && t.dot(b).abs() < 1e-5);
            assert!((t.length() - 1.0).abs() < 1e-5 && (b.length() - 1.0).abs() < 1e-5);
        }
    }
}
