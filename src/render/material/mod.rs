//! Materials: what a surface is made of, turned into a BSDF and its shading frame at a hit by
//! reading its textures (base colour, metallic-roughness, normal map), its coverage (alpha
//! mask and blend) and what it emits. A closed enum, as the BSDFs.
//!
//! Sides: the shading normal (vertex normals, perturbed by the normal map) decides which side
//! the outgoing direction is on, as Mitsuba decides it: a one-sided surface is black from
//! behind, a dielectric sees its interior index from behind. Emission is decided by the
//! geometric normal (an emitter emits to the side its winding faces).

use glam::{Vec2, Vec3};

use super::bsdf::{Bsdf, Conductor, Dielectric, Diffuse, Frame, Pbr, ThinDielectric, pbr::f0_of_ior};
use super::interaction::SurfaceInteraction;
use super::texture;
use crate::model::{self, Alpha, MaterialKind, NormalMap, TextureRef};

#[derive(Debug, Clone)]
pub enum Kind {
    Diffuse { albedo: Vec3, texture: Option<TextureRef> },
    Pbr(model::material::Pbr),
    Conductor(Conductor),
    Dielectric { int_ior: f32, ext_ior: f32, alpha: f32 },
    ThinDielectric { ior: f32 },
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
}

impl Material {
    /// The render form of a world material (animated values already applied).
    pub fn from_model(m: &model::Material) -> Material {
        let kind = match &m.kind {
            MaterialKind::Diffuse { albedo, texture } => Kind::Diffuse { albedo: *albedo, texture: texture.clone() },
            MaterialKind::Pbr(p) => Kind::Pbr(p.clone()),
            MaterialKind::Conductor { eta, k, alpha } => Kind::Conductor(Conductor { eta: *eta, k: *k, alpha: *alpha }),
            MaterialKind::Dielectric { int_ior, ext_ior, alpha } => {
                Kind::Dielectric { int_ior: *int_ior, ext_ior: *ext_ior, alpha: *alpha }
            }
            MaterialKind::ThinDielectric { ior } => Kind::ThinDielectric { ior: *ior },
        };
        let mean_emission = match &m.emission_texture {
            Some(t) if m.emission != Vec3::ZERO => m.emission * texture::mean(&t.texture).truncate(),
            _ => m.emission,
        };
        Material {
            kind,
            mean_emission,
            emission: m.emission,
            emission_texture: m.emission_texture.clone(),
            emission_two_sided: m.emission_two_sided,
            normal_map: m.normal_map.clone(),
            alpha: m.alpha,
            two_sided: m.two_sided,
        }
    }

    /// Emitted radiance at texture coordinates (uv0, uv1), towards the emitting side(s).
    #[inline]
    pub fn emission_at(&self, uv0: Vec2, uv1: Vec2) -> Vec3 {
        match &self.emission_texture {
            Some(t) if self.emission != Vec3::ZERO => self.emission * texture::sample(t, uv0, uv1).truncate(),
            _ => self.emission,
        }
    }

    /// Radiance the surface emits back along a ray that hit it.
    #[inline]
    pub fn emitted(&self, si: &SurfaceInteraction) -> Vec3 {
        if self.emission == Vec3::ZERO || !(si.cos_out > 0.0 || self.emission_two_sided) {
            return Vec3::ZERO;
        }
        self.emission_at(si.uv0, si.uv1)
    }

    /// The mean emitted radiance (the texture's mean times the emission), for light powers.
    pub fn mean_emission(&self) -> Vec3 {
        self.mean_emission
    }

    pub fn emits_both_sides(&self) -> bool {
        self.emission_two_sided
    }

    /// (albedo, emission, two-sided, emits on both sides) of an opaque untextured Lambertian
    /// material without a normal map: the materials `integrator/lanes` renders.
    pub fn lane_parts(&self) -> Option<(Vec3, Vec3, bool, bool)> {
        match (&self.kind, &self.emission_texture, &self.normal_map, self.alpha) {
            (Kind::Diffuse { albedo, texture: None }, None, None, Alpha::Opaque) => {
                Some((*albedo, self.emission, self.two_sided, self.emission_two_sided))
            }
            _ => None,
        }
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
            _ => 1.0,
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
    fn shading_normal(&self, si: &SurfaceInteraction) -> Vec3 {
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

    /// The BSDF and its frame at `si` for light leaving towards `wo`, or `None` where the
    /// surface scatters nothing (the back of a one-sided surface, a black material). `uc` is
    /// the sample's lobe number: a stochastic choice between layers (glTF transmission)
    /// consumes part of it and rescales the rest for the BSDF.
    // Inlined into the path loop: called, it returned its result through the stack, and the
    // caller's wide load of it stalled on the callee's narrow stores (store forwarding).
    #[inline(always)]
    pub fn bsdf(&self, si: &SurfaceInteraction, wo: Vec3, uc: &mut f32) -> Option<(Bsdf, Frame)> {
        let ns = self.shading_normal(si);
        let cos_s = wo.dot(ns);
        let front = if cos_s != 0.0 { cos_s > 0.0 } else { si.cos_out > 0.0 };
        let frame = Frame::new(if front { ns } else { -ns }, if wo.dot(si.ng) >= 0.0 { si.ng } else { -si.ng });
        let is_interface = matches!(self.kind, Kind::Dielectric { .. } | Kind::ThinDielectric { .. });
        if !front && !self.two_sided && !is_interface {
            return None;
        }
        let (uv0, uv1) = (si.uv0, si.uv1);
        let bsdf = match &self.kind {
            Kind::Diffuse { albedo, texture } => {
                let albedo = match texture {
                    Some(t) if si.has_uv => *albedo * texture::sample(t, uv0, uv1).truncate(),
                    _ => *albedo,
                };
                if albedo.max_element() <= 0.0 {
                    return None;
                }
                Bsdf::Diffuse(Diffuse { albedo })
            }
            Kind::Pbr(p) => {
                let mut base = p.base_color;
                let (mut metallic, mut roughness) = (p.metallic, p.roughness);
                if si.has_uv {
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
                    Bsdf::ThinDielectric(ThinDielectric { eta: p.ior, tint: base })
                } else {
                    // Given the opaque layer, the metal's share grows to m / (1 - p_thin).
                    let mut metallic = metallic;
                    if p_thin > 0.0 {
                        *uc = ((*uc - p_thin) / (1.0 - p_thin)).clamp(0.0, 1.0 - f32::EPSILON);
                        metallic = (metallic / (1.0 - p_thin)).min(1.0);
                    }
                    Bsdf::Pbr(Pbr {
                        base_color: base,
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
            Kind::ThinDielectric { ior } => Bsdf::ThinDielectric(ThinDielectric { eta: *ior, tint: Vec3::ONE }),
        };
        Some((bsdf, frame))
    }
}
