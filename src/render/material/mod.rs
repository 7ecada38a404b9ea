//! Materials: what a surface is made of, turned into a BSDF and its shading frame at a hit by
//! reading its textures (base colour, metallic-roughness, normal map), its coverage (alpha
//! mask and blend) and what it emits. A closed enum, as the BSDFs.
//!
//! Sides: the shading normal (vertex normals, perturbed by the normal map) decides which side
//! the outgoing direction is on, as Mitsuba decides it: a one-sided surface is black from
//! behind, a dielectric sees its interior index from behind. Emission is decided by the
//! geometric normal (an emitter emits to the side its winding faces).

use glam::{Vec2, Vec3};

use super::bsdf::{Bsdf, Conductor, Dielectric, Diffuse, Pbr, ThinDielectric, pbr::f0_of_ior};
use super::interaction::SurfaceInteraction;
use super::texture;
use crate::model::{self, Alpha, MaterialKind, NormalMap, TextureRef};

#[derive(Debug, Clone)]
pub enum Kind {
    Diffuse { albedo: Vec3, texture: Option<TextureRef> },
    Pbr(model::material::Pbr),
    Conductor(Conductor<f32>),
    Dielectric { int_ior: f32, ext_ior: f32, alpha: f32 },
    ThinDielectric { ior: f32 },
}

impl Kind {
    /// An interface between two media, seen from both sides whatever `two_sided` says.
    fn is_interface(&self) -> bool {
        match self {
            Kind::Dielectric { .. } | Kind::ThinDielectric { .. } => true,
            Kind::Diffuse { .. } | Kind::Pbr(_) | Kind::Conductor(_) => false,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Material {
    pub kind: Kind,
    emission: Vec3,
    emission_texture: Option<TextureRef>,
    emission_two_sided: bool,
    /// `emission` times the emission texture's mean (for the light sampler).
    mean_emission: Vec3,
    normal_map: Option<NormalMap>,
    alpha: Alpha,
    two_sided: bool,
    /// What `bsdf` returns, where that is the same at every hit seen on a side it scatters
    /// (no texture, no choice of layer, no side-dependent index), made once.
    fixed: Option<Option<Bsdf>>,
}

impl Material {
    /// The render form of a world material (animated values already applied).
    pub fn from_model(m: &model::Material) -> Material {
        let kind = match &m.kind {
            MaterialKind::Diffuse { albedo, texture } => Kind::Diffuse { albedo: *albedo, texture: texture.clone() },
            MaterialKind::Pbr(p) => Kind::Pbr(p.clone()),
            MaterialKind::Conductor { eta, k, alpha } => {
                Kind::Conductor(Conductor { eta: (*eta).into(), k: (*k).into(), alpha: *alpha })
            }
            MaterialKind::Dielectric { int_ior, ext_ior, alpha } => {
                Kind::Dielectric { int_ior: *int_ior, ext_ior: *ext_ior, alpha: *alpha }
            }
            MaterialKind::ThinDielectric { ior } => Kind::ThinDielectric { ior: *ior },
        };
        let mean_emission = match &m.emission_texture {
            Some(t) if m.emission != Vec3::ZERO => m.emission * texture::mean(&t.texture).truncate(),
            _ => m.emission,
        };
        let mut mat = Material {
            kind,
            mean_emission,
            emission: m.emission,
            emission_texture: m.emission_texture.clone(),
            emission_two_sided: m.emission_two_sided,
            normal_map: m.normal_map.clone(),
            alpha: m.alpha,
            two_sided: m.two_sided,
            fixed: None,
        };
        let fixed = match &mat.kind {
            Kind::Diffuse { texture: None, .. } | Kind::Conductor(_) => true,
            Kind::Pbr(p) => p.base_texture.is_none() && p.metallic_roughness_texture.is_none() && p.transmission <= 0.0,
            // A dielectric's index depends on the side; a texture on the point.
            Kind::Diffuse { texture: Some(_), .. } | Kind::Dielectric { .. } | Kind::ThinDielectric { .. } => false,
        };
        if fixed {
            mat.fixed = Some(mat.bsdf(Vec2::ZERO, Vec2::ZERO, false, true, &mut 0.5));
        }
        mat
    }

    /// Emitted radiance at texture coordinates (uv0, uv1), towards the emitting side(s).
    #[inline]
    pub fn emission_at(&self, uv0: Vec2, uv1: Vec2) -> Vec3 {
        match &self.emission_texture {
            Some(t) if self.emission != Vec3::ZERO => self.emission * texture::sample(t, uv0, uv1).truncate(),
            _ => self.emission,
        }
    }

    /// The emission varies over the surface (a texture scales it).
    #[inline]
    pub fn has_emission_texture(&self) -> bool {
        self.emission_texture.is_some() && self.emission != Vec3::ZERO
    }

    /// It emits light somewhere.
    #[inline]
    pub fn emits(&self) -> bool {
        self.emission != Vec3::ZERO
    }

    /// Radiance the surface emits back along a ray that hit it with cosine `cos_out` (> 0:
    /// on its front side) at texture coordinates (uv0, uv1).
    #[inline]
    pub fn emitted(&self, cos_out: f32, uv0: Vec2, uv1: Vec2) -> Vec3 {
        if self.emission == Vec3::ZERO || !(cos_out > 0.0 || self.emission_two_sided) {
            return Vec3::ZERO;
        }
        self.emission_at(uv0, uv1)
    }

    /// It reads texture coordinates (or tangents) at a hit: a texture, a normal map, textured
    /// emission or alpha.
    pub fn reads_uvs(&self) -> bool {
        let textured = match &self.kind {
            Kind::Diffuse { texture, .. } => texture.is_some(),
            Kind::Pbr(p) => p.base_texture.is_some() || p.metallic_roughness_texture.is_some(),
            Kind::Conductor(_) | Kind::Dielectric { .. } | Kind::ThinDielectric { .. } => false,
        };
        textured || self.normal_map.is_some() || self.emission_texture.is_some() || !self.is_opaque()
    }

    /// Starts the loads of the textures `bsdf` and `shading_normal` read at (uv0, uv1), for a
    /// set of lanes whose materials are made one after another.
    #[inline]
    pub fn prefetch(&self, uv0: Vec2, uv1: Vec2) {
        let textures = match &self.kind {
            Kind::Diffuse { texture, .. } => [texture.as_ref(), None],
            Kind::Pbr(p) => [p.base_texture.as_ref(), p.metallic_roughness_texture.as_ref()],
            Kind::Conductor(_) | Kind::Dielectric { .. } | Kind::ThinDielectric { .. } => [None, None],
        };
        for t in textures.into_iter().flatten().chain(self.normal_map.as_ref().map(|n| &n.texture)) {
            texture::prefetch(t, uv0, uv1);
        }
    }

    /// It perturbs the shading normal (`shading_normal`).
    #[inline]
    pub fn has_normal_map(&self) -> bool {
        self.normal_map.is_some()
    }

    /// It scatters light arriving from behind its shading normal: two-sided, or an interface
    /// between two media (seen from both sides whatever `two_sided` says).
    #[inline]
    pub fn scatters_behind(&self) -> bool {
        self.two_sided || self.kind.is_interface()
    }

    /// The mean emitted radiance (the texture's mean times the emission), for light powers.
    pub fn mean_emission(&self) -> Vec3 {
        self.mean_emission
    }

    pub fn emits_both_sides(&self) -> bool {
        self.emission_two_sided
    }

    /// Whether the surface is everywhere fully opaque (no alpha test needed).
    #[inline]
    pub fn is_opaque(&self) -> bool {
        self.alpha == Alpha::Opaque
    }

    /// Coverage at (uv0, uv1): 1 opaque, 0 a hole; in between for `BLEND` (the probability a
    /// ray stops there).
    #[inline]
    pub fn coverage(&self, uv0: Vec2, uv1: Vec2) -> f32 {
        let a = match &self.kind {
            Kind::Pbr(p) => p.base_alpha * p.base_texture.as_ref().map_or(1.0, |t| texture::sample(t, uv0, uv1).w),
            Kind::Diffuse { texture: Some(t), .. } => texture::sample(t, uv0, uv1).w,
            Kind::Diffuse { texture: None, .. }
            | Kind::Conductor(_)
            | Kind::Dielectric { .. }
            | Kind::ThinDielectric { .. } => 1.0,
        };
        match self.alpha {
            Alpha::Opaque => 1.0,
            Alpha::Mask { cutoff } => {
                if a >= cutoff {
                    1.0
                } else {
                    0.0
                }
            }
            Alpha::Blend => a.clamp(0.0, 1.0),
        }
    }

    /// The shading normal at `si` after the normal map (front-facing, unit).
    #[inline]
    pub fn shading_normal(&self, si: &SurfaceInteraction) -> Vec3 {
        let (Some(nm), Some(t4), true) = (&self.normal_map, si.tangent, si.has_uv) else { return si.ns };
        let n = si.ns;
        let t = (t4.truncate() - n * n.dot(t4.truncate())).normalize_or_zero();
        if t == Vec3::ZERO {
            return n;
        }
        let b = n.cross(t) * if t4.w < 0.0 { -1.0 } else { 1.0 };
        let c = texture::sample(&nm.texture, si.uv0, si.uv1);
        let x = (2.0 * c.x - 1.0) * nm.scale;
        let y = (2.0 * c.y - 1.0) * nm.scale;
        let z = 2.0 * c.z - 1.0;
        let m = (t * x + b * y + n * z).normalize_or_zero();
        if m == Vec3::ZERO { n } else { m }
    }

    /// The BSDF at a hit with texture coordinates (uv0, uv1) (if `has_uv`) for light
    /// leaving on the `front` of the shading normal (`shading_normal`, turned by the caller),
    /// or `None` where the surface scatters nothing (the back of a one-sided surface, a black
    /// material). `uc` is the sample's lobe number: a stochastic choice between layers (glTF
    /// transmission) consumes part of it and rescales the rest for the BSDF.
    // Inlined into the path loop: called, it returned its result through the stack, and the
    // caller's wide load of it stalled on the callee's narrow stores (store forwarding).
    #[inline(always)]
    pub fn bsdf(&self, uv0: Vec2, uv1: Vec2, has_uv: bool, front: bool, uc: &mut f32) -> Option<Bsdf> {
        if !front && !self.scatters_behind() {
            return None;
        }
        if let Some(b) = self.fixed {
            return b;
        }
        let bsdf = match &self.kind {
            Kind::Diffuse { albedo, texture } => {
                let albedo = match texture {
                    Some(t) if has_uv => *albedo * texture::sample(t, uv0, uv1).truncate(),
                    _ => *albedo,
                };
                if albedo.max_element() <= 0.0 {
                    return None;
                }
                Bsdf::Diffuse(Diffuse { albedo: albedo.into() })
            }
            Kind::Pbr(p) => {
                let mut base = p.base_color;
                let (mut metallic, mut roughness) = (p.metallic, p.roughness);
                if has_uv {
                    if let Some(t) = &p.base_texture {
                        base *= texture::sample(t, uv0, uv1).truncate();
                    }
                    if let Some(t) = &p.metallic_roughness_texture {
                        let mr = texture::sample(t, uv0, uv1);
                        roughness *= mr.y;
                        metallic *= mr.z;
                    }
                }
                let (metallic, roughness) = (metallic.clamp(0.0, 1.0), roughness.clamp(0.0, 1.0));
                // KHR_materials_transmission as a thin-walled pane: the dielectric part
                // transmits `transmission` of what it does not reflect, tinted by the base
                // colour. One of the two layers is chosen per vertex with that probability.
                let p_thin = p.transmission * (1.0 - metallic);
                if p_thin > 0.0 && *uc < p_thin {
                    *uc /= p_thin;
                    Bsdf::ThinDielectric(ThinDielectric { eta: p.ior, tint: base.into() })
                } else {
                    // Given the opaque layer, the metal's share grows to m / (1 - p_thin).
                    let mut metallic = metallic;
                    if p_thin > 0.0 {
                        *uc = ((*uc - p_thin) / (1.0 - p_thin)).clamp(0.0, 1.0 - f32::EPSILON);
                        metallic = (metallic / (1.0 - p_thin)).min(1.0);
                    }
                    Bsdf::Pbr(Pbr {
                        base_color: base.into(),
                        metallic,
                        roughness,
                        f0: f0_of_ior(p.ior),
                        multiscatter: p.multiscatter,
                    })
                }
            }
            Kind::Conductor(c) => Bsdf::Conductor(*c),
            Kind::Dielectric { int_ior, ext_ior, alpha } => {
                let eta = if front { int_ior / ext_ior } else { ext_ior / int_ior };
                Bsdf::Dielectric(Dielectric { eta, alpha: *alpha })
            }
            Kind::ThinDielectric { ior } => Bsdf::ThinDielectric(ThinDielectric { eta: *ior, tint: Vec3::ONE.into() }),
        };
        Some(bsdf)
    }
}
