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

use crate::simd::lanes::{MAX, Mask, Real, Select, Soa3, V3};

/// What kind of scattering a BSDF does.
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
    pub const DELTA_BOTH: BsdfFlags = BsdfFlags { reflection: true, transmission: true, delta: true };
    pub const GLOSSY_BOTH: BsdfFlags = BsdfFlags { reflection: true, transmission: true, delta: false };
}

/// Sampled incident directions, a lane each.
#[derive(Debug, Clone, Copy)]
pub struct Sample<F: Real> {
    /// In the local frame from a BSDF's `sample`; in the world from `Bsdfs::sample`.
    pub wi: V3<F>,
    /// f(wo, wi) |cos θi| / pdf: what the path throughput is multiplied by.
    pub weight: V3<F>,
    /// Solid-angle density of `wi` (for a delta lobe, the discrete probability of the lobe).
    pub pdf: F,
    /// The sample is a delta lobe's.
    pub delta: F::M,
    /// n_t / n_i of a refraction (1 otherwise): Russian roulette undoes its radiance scaling.
    pub eta: F,
    /// The lane's sample carries light (else the path ends there).
    pub valid: F::M,
}

impl<F: Real> Select<F::M> for Sample<F> {
    #[inline(always)]
    fn select(m: F::M, a: Self, b: Self) -> Self {
        Sample {
            wi: V3::select(m, a.wi, b.wi),
            weight: V3::select(m, a.weight, b.weight),
            pdf: F::select(m, a.pdf, b.pdf),
            delta: (m & a.delta) | (!m & b.delta),
            eta: F::select(m, a.eta, b.eta),
            valid: (m & a.valid) | (!m & b.valid),
        }
    }
}

/// The shading frame a BSDF is evaluated in: an orthonormal basis around the shading normal,
/// and the geometric normal, both on the side of `wo`.
#[derive(Debug, Clone, Copy)]
pub struct Frame<F> {
    pub t: V3<F>,
    pub b: V3<F>,
    /// Unit shading normal, on the side of `wo`.
    pub ns: V3<F>,
    /// Unit geometric normal, on the side of `wo`.
    pub ng: V3<F>,
}

impl<F: Real> Frame<F> {
    #[inline(always)]
    pub fn new(ns: V3<F>, ng: V3<F>) -> Frame<F> {
        let (t, b) = basis(ns);
        Frame { t, b, ns, ng }
    }

    #[inline(always)]
    pub fn local(&self, v: V3<F>) -> V3<F> {
        V3::new(v.dot(self.t), v.dot(self.b), v.dot(self.ns))
    }

    #[inline(always)]
    pub fn world(&self, v: V3<F>) -> V3<F> {
        self.t * v.x + self.b * v.y + self.ns * v.z
    }

    /// Whether world direction `wi` lies on the geometric side that a reflection (`true`) or
    /// a transmission (`false`) must reach: interpolated normals must not let light through a
    /// facet, nor reflect it from below.
    #[inline(always)]
    pub fn geometric_side_ok(&self, wi: V3<F>, reflection: F::M) -> F::M {
        wi.dot(self.ng).gt(F::zero()).same(reflection)
    }
}

/// One lane's BSDF: what a material makes at a hit.
#[derive(Debug, Clone, Copy)]
pub enum Bsdf {
    Diffuse(Diffuse<f32>),
    /// glTF 2.0 metallic-roughness (the specification's Appendix B).
    Pbr(Pbr<f32>),
    Conductor(Conductor<f32>),
    Dielectric(Dielectric<f32>),
    ThinDielectric(ThinDielectric<f32>),
}

/// The variants of `Bsdf`, for the lanes' dispatch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Diffuse,
    Pbr,
    Conductor,
    Dielectric,
    ThinDielectric,
}

impl Kind {
    /// Every kind, in the order of their discriminants (`Bsdfs::kinds` indexes them).
    const ALL: [Kind; 5] = [Kind::Diffuse, Kind::Pbr, Kind::Conductor, Kind::Dielectric, Kind::ThinDielectric];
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

    #[inline(always)]
    fn kind(&self) -> Kind {
        match self {
            Bsdf::Diffuse(_) => Kind::Diffuse,
            Bsdf::Pbr(_) => Kind::Pbr,
            Bsdf::Conductor(_) => Kind::Conductor,
            Bsdf::Dielectric(_) => Kind::Dielectric,
            Bsdf::ThinDielectric(_) => Kind::ThinDielectric,
        }
    }

    /// The reflectance a denoiser's albedo guide (and the albedo AOV) shows.
    pub fn albedo(&self) -> Vec3 {
        match self {
            Bsdf::Diffuse(d) => d.albedo.into(),
            Bsdf::Pbr(p) => p.base_color.into(),
            Bsdf::Conductor(c) => fresnel::conductor(1.0, c.eta, c.k).into(),
            Bsdf::Dielectric(_) | Bsdf::ThinDielectric(_) => Vec3::ONE,
        }
    }
}

/// The BSDFs of a set of lanes, one per lane, evaluated and sampled together: each kind
/// present among the lanes once, its parameters in the lanes that have it, its result
/// selected into theirs (Mitsuba 3's masked dispatch over a BSDF array). At width 1 that is
/// the lane's own BSDF, computed as written. A lane's BSDF is scattered into its kind's lane
/// arrays when it is set, a field at a time, and loaded into lanes once (`load`).
pub struct Bsdfs {
    /// The lanes whose BSDF is a delta one (no light sampling there).
    pub delta: u32,
    /// Per kind (`Kind::ALL`'s order), the lanes that have it.
    of_kind: [u32; Kind::ALL.len()],
    /// Diffuse albedo; glTF base colour, metallic, roughness, f0, multiple scattering;
    /// conductor η and k, alpha; dielectric η and alpha; thin dielectric η and tint.
    albedo: Soa3,
    base: Soa3,
    pbr: [[f32; MAX]; 3],
    multiscatter: u32,
    cond: [Soa3; 2],
    cond_alpha: [f32; MAX],
    diel: [[f32; MAX]; 2],
    thin_eta: [f32; MAX],
    tint: Soa3,
}

impl Bsdfs {
    /// No lane has a BSDF yet.
    #[inline(always)]
    pub fn empty() -> Bsdfs {
        Bsdfs {
            delta: 0,
            of_kind: [0; Kind::ALL.len()],
            albedo: Soa3::ZERO,
            base: Soa3::ZERO,
            pbr: [[0.0; MAX]; 3],
            multiscatter: 0,
            cond: [Soa3::ZERO; 2],
            cond_alpha: [0.0; MAX],
            diel: [[1.0; MAX], [0.0; MAX]],
            thin_eta: [1.0; MAX],
            tint: Soa3::ZERO,
        }
    }

    /// Lane j's BSDF is `b`.
    #[inline(always)]
    pub fn set(&mut self, j: usize, b: &Bsdf) {
        self.delta |= (b.flags().delta as u32) << j;
        self.of_kind[b.kind() as usize] |= 1 << j;
        match b {
            Bsdf::Diffuse(d) => self.albedo.set(j, d.albedo.into()),
            Bsdf::Pbr(p) => {
                self.base.set(j, p.base_color.into());
                (self.pbr[0][j], self.pbr[1][j], self.pbr[2][j]) = (p.metallic, p.roughness, p.f0);
                self.multiscatter |= (p.multiscatter as u32) << j;
            }
            Bsdf::Conductor(c) => {
                self.cond[0].set(j, c.eta.into());
                self.cond[1].set(j, c.k.into());
                self.cond_alpha[j] = c.alpha;
            }
            Bsdf::Dielectric(d) => (self.diel[0][j], self.diel[1][j]) = (d.eta, d.alpha),
            Bsdf::ThinDielectric(t) => {
                self.thin_eta[j] = t.eta;
                self.tint.set(j, t.tint.into());
            }
        }
    }

    /// The lanes' BSDFs in lanes of `F`: each kind present, for the vertex's evaluations and
    /// its sample.
    #[inline(always)]
    pub fn load<F: Real>(&self) -> BsdfLanes<F> {
        // (`if`, not `bool::then`: a closure is compiled without the caller's AVX2.)
        let has = |kind: Kind| self.of_kind[kind as usize] != 0;
        BsdfLanes {
            diffuse: if has(Kind::Diffuse) { Some(Diffuse { albedo: self.albedo.load() }) } else { None },
            pbr: if has(Kind::Pbr) {
                Some(Pbr {
                    base_color: self.base.load(),
                    metallic: F::from_array(&self.pbr[0]),
                    roughness: F::from_array(&self.pbr[1]),
                    f0: F::from_array(&self.pbr[2]),
                    multiscatter: F::M::from_bits(self.multiscatter),
                })
            } else {
                None
            },
            conductor: if has(Kind::Conductor) {
                Some(Conductor {
                    eta: self.cond[0].load(),
                    k: self.cond[1].load(),
                    alpha: F::from_array(&self.cond_alpha),
                })
            } else {
                None
            },
            dielectric: if has(Kind::Dielectric) {
                Some(Dielectric { eta: F::from_array(&self.diel[0]), alpha: F::from_array(&self.diel[1]) })
            } else {
                None
            },
            thin: if has(Kind::ThinDielectric) {
                Some(ThinDielectric { eta: F::from_array(&self.thin_eta), tint: self.tint.load() })
            } else {
                None
            },
            of_kind: self.of_kind,
        }
    }
}

/// The BSDFs of a set of lanes in lanes of `F` (`Bsdfs::load`): each kind present, its
/// parameters in the lanes that have it.
pub struct BsdfLanes<F: Real> {
    diffuse: Option<Diffuse<F>>,
    pbr: Option<Pbr<F>>,
    conductor: Option<Conductor<F>>,
    dielectric: Option<Dielectric<F>>,
    thin: Option<ThinDielectric<F>>,
    of_kind: [u32; Kind::ALL.len()],
}

impl<F: Real> BsdfLanes<F> {
    /// f(wo, wi) without the cosine, and the density of sampling wi, at once (what next-event
    /// estimation with MIS needs), for `lo` = wo in the frame and world `wi`; zero in the
    /// lanes outside `live`.
    #[inline(always)]
    pub fn eval(&self, frame: &Frame<F>, lo: V3<F>, wi: V3<F>, live: F::M) -> (V3<F>, F) {
        let li = frame.local(wi);
        let reflection = (li.z * lo.z).gt(F::zero());
        let live = live & frame.geometric_side_ok(wi, reflection);
        let (mut f, mut pdf) = (V3::zero(), F::zero());
        let live = live.bits();
        // (A loop over the kinds, not a callback or an iterator of pairs: a closure would be
        // compiled without the caller's AVX2, and the iterator stayed in memory.)
        for (i, &kind) in Kind::ALL.iter().enumerate() {
            let bits = self.of_kind[i] & live;
            if bits == 0 {
                continue;
            }
            // (`match`, not `Option::map`: a closure is compiled without the caller's AVX2.)
            let (kf, kp) = match (kind, &self.diffuse, &self.pbr, &self.conductor, &self.dielectric) {
                (Kind::Diffuse, Some(b), ..) => b.eval(lo, li),
                (Kind::Pbr, _, Some(b), ..) => b.eval(lo, li),
                (Kind::Conductor, _, _, Some(b), _) => b.eval(lo, li),
                (Kind::Dielectric, .., Some(b)) => b.eval(lo, li),
                (Kind::Diffuse | Kind::Pbr | Kind::Conductor | Kind::Dielectric | Kind::ThinDielectric, ..) => {
                    (V3::zero(), F::zero())
                }
            };
            let m = F::M::from_bits(bits);
            (f, pdf) = (V3::select(m, kf, f), F::select(m, kp, pdf));
        }
        (f, pdf)
    }

    /// Samples wi (world) for `lo` = wo in the frame with the 1D number `uc` (choosing a lobe)
    /// and the 2D number `u`; `valid` is false where the sample carries no light, and in the
    /// lanes outside `live`.
    #[inline(always)]
    pub fn sample(&self, frame: &Frame<F>, lo: V3<F>, uc: F, u: (F, F), live: F::M) -> Sample<F> {
        let mut s = Sample {
            wi: V3::zero(),
            weight: V3::zero(),
            pdf: F::zero(),
            delta: F::M::splat(false),
            eta: F::one(),
            valid: F::M::splat(false),
        };
        let bits_live = live.bits();
        for (i, &kind) in Kind::ALL.iter().enumerate() {
            let bits = self.of_kind[i] & bits_live;
            if bits == 0 {
                continue;
            }
            let k = match (kind, &self.diffuse, &self.pbr, &self.conductor, &self.dielectric, &self.thin) {
                (Kind::Diffuse, Some(b), ..) => b.sample(lo, u),
                (Kind::Pbr, _, Some(b), ..) => b.sample(lo, uc, u),
                (Kind::Conductor, _, _, Some(b), ..) => b.sample(lo, u),
                (Kind::Dielectric, _, _, _, Some(b), _) => b.sample(lo, uc, u),
                (Kind::ThinDielectric, .., Some(b)) => b.sample(lo, uc),
                (Kind::Diffuse | Kind::Pbr | Kind::Conductor | Kind::Dielectric | Kind::ThinDielectric, ..) => continue,
            };
            s = Sample::select(F::M::from_bits(bits), k, s);
        }
        // Unit already: the frame is orthonormal (no renormalisation, as Mitsuba).
        let wi = frame.world(s.wi);
        let reflection = (s.wi.z * lo.z).gt(F::zero());
        Sample { wi, valid: s.valid & live & frame.geometric_side_ok(wi, reflection), ..s }
    }
}

/// One sample of a single BSDF, in world directions (for tests and one-off uses).
#[cfg(test)]
#[derive(Debug, Clone, Copy)]
pub struct BsdfSample {
    pub wi: Vec3,
    pub weight: Vec3,
    pub pdf: f32,
    pub flags: BsdfFlags,
}

#[cfg(test)]
impl Bsdf {
    fn one(self) -> Bsdfs {
        let mut b = Bsdfs::empty();
        b.set(0, &self);
        b
    }

    /// f(wo, wi), without the cosine (world directions).
    pub fn f(&self, frame: &Frame<f32>, wo: Vec3, wi: Vec3) -> Vec3 {
        self.one().load().eval(frame, frame.local(wo.into()), wi.into(), true).0.into()
    }

    /// The solid-angle density with which `sample_f` returns wi.
    pub fn pdf(&self, frame: &Frame<f32>, wo: Vec3, wi: Vec3) -> f32 {
        self.one().load().eval(frame, frame.local(wo.into()), wi.into(), true).1
    }

    /// Samples wi for `wo` with the 1D number `uc` (choosing a lobe) and the 2D number `u`;
    /// `None` when the sample carries no light.
    pub fn sample_f(&self, frame: &Frame<f32>, wo: Vec3, uc: f32, u: (f32, f32)) -> Option<BsdfSample> {
        let lo = frame.local(wo.into());
        let s = self.one().load().sample(frame, lo, uc, u, true);
        let reflection = frame.local(s.wi).z * lo.z > 0.0;
        s.valid.then(|| BsdfSample {
            wi: s.wi.into(),
            weight: s.weight.into(),
            pdf: s.pdf,
            flags: BsdfFlags { reflection, transmission: !reflection, delta: s.delta },
        })
    }
}

/// Builds an orthonormal basis around unit `n` (Duff et al. 2017, "Building an Orthonormal
/// Basis, Revisited").
#[inline(always)]
pub fn basis<F: Real>(n: V3<F>) -> (V3<F>, V3<F>) {
    let one = F::one();
    let sign = one.copysign(n.z);
    let a = F::splat(-1.0) / (sign + n.z);
    let b = n.x * n.y * a;
    (V3::new(one + sign * n.x * n.x * a, sign * b, -sign * n.x), V3::new(b, sign + n.y * n.y * a, -n.y))
}

/// Luminance (Rec. 709 weights) of linear RGB.
#[inline(always)]
pub fn luminance<F: Real>(c: V3<F>) -> F {
    F::splat(0.2126) * c.x + F::splat(0.7152) * c.y + F::splat(0.0722) * c.z
}
