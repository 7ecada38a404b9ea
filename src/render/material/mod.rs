//! Materials: what a surface is made of, turned into a BSDF at a hit by reading its
//! textures, and what it emits. A closed enum, as the BSDFs.

use std::sync::Arc;

use glam::{Vec2, Vec3};

use super::bsdf::{Bsdf, Diffuse};
use super::texture;
use crate::model;

#[derive(Debug, Clone)]
pub enum Material {
    /// Two-sided Lambertian reflection, with an optional base colour texture multiplying
    /// `albedo`, and emission on the front side.
    Diffuse { albedo: Vec3, texture: Option<Arc<model::Texture>>, emission: Vec3 },
}

impl Material {
    /// The render form of a world material (animated values already applied).
    pub fn from_model(m: &model::Material) -> Material {
        Material::Diffuse { albedo: m.albedo, texture: m.texture.clone(), emission: m.emission }
    }

    /// Radiance emitted on the front side.
    #[inline]
    pub fn emission(&self) -> Vec3 {
        match self {
            Material::Diffuse { emission, .. } => *emission,
        }
    }

    /// The BSDF at a point with texture coordinates `uv`, or `None` if the surface reflects
    /// nothing (a path ends there).
    #[inline]
    pub fn bsdf(&self, uv: Option<Vec2>) -> Option<Bsdf> {
        match self {
            Material::Diffuse { albedo, texture, .. } => {
                let albedo = match (texture, uv) {
                    (Some(tex), Some(uv)) => *albedo * texture::sample(tex, uv),
                    _ => *albedo,
                };
                (albedo.max_element() > 0.0).then_some(Bsdf::Diffuse(Diffuse { albedo }))
            }
        }
    }
}
