//! Materials and the textures they read.

use std::sync::Arc;

use glam::Vec3;

#[derive(Debug, Clone)]
pub struct Material {
    pub name: String,
    pub albedo: Vec3,
    /// Emitted radiance on the front side (already multiplied by the strength).
    pub emission: Vec3,
    /// `emission` = `emission_color` × `emission_strength` (kept apart for animation).
    pub emission_color: Vec3,
    pub emission_strength: f32,
    /// Base colour texture (multiplies `albedo`), looked up with the mesh's UVs.
    pub texture: Option<Arc<Texture>>,
}

/// An RGB texture in linear values (sRGB-decoded on import), rows top to bottom, as glTF
/// addresses them (v = 0 is the top row).
#[derive(Debug, Clone)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec3>,
    pub wrap: [TextureWrap; 2],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextureWrap {
    Repeat,
    Mirror,
    Clamp,
}
