//! Materials, the textures they read, and how they are looked up.

use std::sync::Arc;

use glam::{Vec2, Vec3};

#[derive(Debug, Clone)]
pub struct Material {
    pub name: String,
    pub kind: MaterialKind,
    /// Emitted radiance (already multiplied by the strength), times `emission_texture`.
    pub emission: Vec3,
    /// `emission` = `emission_color` × `emission_strength` (kept apart for animation).
    pub emission_color: Vec3,
    pub emission_strength: f32,
    pub emission_texture: Option<TextureRef>,
    /// Tangent-space normal map (glTF's convention: +y up in the texture, MikkTSpace tangents).
    pub normal_map: Option<NormalMap>,
    /// Coverage: opaque, cut out below a threshold, or blended (stochastically).
    pub alpha: Alpha,
    /// Reflect on both sides. A one-sided surface is black from behind. Dielectrics are
    /// interfaces and ignore it.
    pub two_sided: bool,
    /// Emit on both sides (glTF `doubleSided` emitters); else only to the side the winding
    /// faces (Mitsuba's `area`).
    pub emission_two_sided: bool,
}

#[derive(Debug, Clone)]
pub enum MaterialKind {
    /// Lambertian reflection, `albedo` times `texture`.
    Diffuse { albedo: Vec3, texture: Option<TextureRef> },
    /// The glTF 2.0 metallic-roughness material.
    Pbr(Pbr),
    /// A metal: complex index eta + i k per channel, GGX alpha (0 = a mirror).
    Conductor { eta: Vec3, k: Vec3, alpha: f32 },
    /// An interface between `ext_ior` (the side the normal points to) and `int_ior`; GGX alpha.
    Dielectric { int_ior: f32, ext_ior: f32, alpha: f32 },
    /// A thin slab of index `ior` (a window pane).
    ThinDielectric { ior: f32 },
}

#[derive(Debug, Clone)]
pub struct Pbr {
    /// Linear RGB; the alpha of `base_color_factor` is in `Material::alpha`'s coverage.
    pub base_color: Vec3,
    pub base_alpha: f32,
    /// RGB sRGB-decoded, alpha linear.
    pub base_texture: Option<TextureRef>,
    pub metallic: f32,
    pub roughness: f32,
    /// Metalness in B, roughness in G (linear), multiplying the factors.
    pub metallic_roughness_texture: Option<TextureRef>,
    /// Index of refraction of the dielectric part (KHR_materials_ior; 1.5).
    pub ior: f32,
    /// Kulla-Conty multiple-scattering compensation of the metal (off: the specification).
    pub multiscatter: bool,
    /// KHR_materials_transmission, rendered as thin glass: the fraction that passes.
    pub transmission: f32,
}

impl MaterialKind {
    /// The colour a `albedo` track animates (diffuse albedo, pbr base colour).
    pub fn set_base_color(&mut self, c: Vec3) {
        match self {
            MaterialKind::Diffuse { albedo, .. } => *albedo = c,
            MaterialKind::Pbr(p) => p.base_color = c,
            MaterialKind::Conductor { .. } | MaterialKind::Dielectric { .. } | MaterialKind::ThinDielectric { .. } => {}
        }
    }
}

impl Material {
    /// A two-sided Lambertian material with optional emission.
    pub fn diffuse(name: impl Into<String>, albedo: Vec3, emission: Vec3) -> Material {
        Material {
            name: name.into(),
            kind: MaterialKind::Diffuse { albedo, texture: None },
            emission,
            emission_color: emission,
            emission_strength: 1.0,
            emission_texture: None,
            normal_map: None,
            alpha: Alpha::Opaque,
            two_sided: true,
            emission_two_sided: false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Alpha {
    Opaque,
    /// Transparent where coverage < cutoff (glTF `MASK`).
    Mask {
        cutoff: f32,
    },
    /// Transparent with probability 1 - coverage (glTF `BLEND`, as stochastic coverage).
    Blend,
}

#[derive(Debug, Clone)]
pub struct NormalMap {
    pub texture: TextureRef,
    /// Scales the map's x and y (glTF `normalTexture.scale`).
    pub scale: f32,
}

/// A texture as a material uses it: which UV set, and the transform applied to it.
#[derive(Debug, Clone)]
pub struct TextureRef {
    pub texture: Arc<Texture>,
    /// TEXCOORD_n.
    pub tex_coord: u32,
    pub transform: UvTransform,
}

impl TextureRef {
    pub fn new(texture: Arc<Texture>) -> TextureRef {
        TextureRef { texture, tex_coord: 0, transform: UvTransform::IDENTITY }
    }
}

/// KHR_texture_transform: uv' = T R S uv (scale first, then rotation, then offset).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UvTransform {
    pub offset: Vec2,
    /// Radians, counter-clockwise in the texture as displayed (see `apply`).
    pub rotation: f32,
    pub scale: Vec2,
}

impl UvTransform {
    pub const IDENTITY: UvTransform = UvTransform { offset: Vec2::ZERO, rotation: 0.0, scale: Vec2::ONE };

    /// The transformed coordinates. With v pointing down the image (glTF), a positive
    /// rotation turns the texture counter-clockwise as displayed: u' = cos r·u + sin r·v,
    /// v' = −sin r·u + cos r·v (what Khronos' sample viewer and three.js do, and what
    /// TextureTransformTest's arrows check).
    #[inline]
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        if *self == UvTransform::IDENTITY {
            return uv;
        }
        let s = uv * self.scale;
        let (sn, cs) = self.rotation.sin_cos();
        Vec2::new(cs * s.x + sn * s.y, -sn * s.x + cs * s.y) + self.offset
    }
}

/// An image texture: 1 to 4 channels of 8-bit, 16-bit or float texels, rows top to bottom
/// (v = 0 is the top row, as glTF addresses them).
#[derive(Debug, Clone)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    pub channels: u8,
    pub texels: Texels,
    /// How the colour channels are encoded (alpha is always linear).
    pub color_space: ColorSpace,
    pub wrap: [TextureWrap; 2],
    pub filter: TextureFilter,
}

#[derive(Debug, Clone)]
pub enum Texels {
    U8(Vec<u8>),
    U16(Vec<u16>),
    F32(Vec<f32>),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorSpace {
    Srgb,
    Linear,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TextureWrap {
    Repeat,
    Mirror,
    Clamp,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextureFilter {
    Nearest,
    Bilinear,
}
