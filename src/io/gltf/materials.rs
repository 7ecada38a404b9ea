//! glTF materials as scene materials: the base colour factor and texture (sRGB-decoded) and
//! the emissive factor. Each file material becomes one scene material, however many
//! primitives use it.

use std::collections::HashMap;
use std::sync::Arc;

use glam::Vec3;

use super::{GltfError, Imported, InstanceOptions, bad};
use crate::math::srgb;
use crate::model::{Material, Texture, TextureWrap};

/// The scene material of each file material, made on first use.
pub(super) struct Table<'o> {
    opts: &'o InstanceOptions,
    base: u32,
    index: HashMap<Option<usize>, u32>,
}

impl<'o> Table<'o> {
    pub fn new(opts: &'o InstanceOptions, material_base: u32) -> Self {
        Table { opts, base: material_base, index: HashMap::new() }
    }

    /// The scene index of `m` (the instance's override, if it has one).
    pub fn get(
        &mut self,
        m: gltf::Material,
        images: &[gltf::image::Data],
        out: &mut Imported,
    ) -> Result<u32, GltfError> {
        if let Some(o) = self.opts.material_override {
            return Ok(o);
        }
        if let Some(&i) = self.index.get(&m.index()) {
            return Ok(i);
        }
        let pbr = m.pbr_metallic_roughness();
        let bc = pbr.base_color_factor();
        let label = m
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| m.index().map_or("default".into(), |i| format!("material{i}")));
        let albedo = Vec3::new(bc[0], bc[1], bc[2]);
        if !albedo.is_finite() || albedo.min_element() < 0.0 || albedo.max_element() > 1.0 {
            return Err(bad(format!("material \"{label}\": baseColorFactor {bc:?} is outside 0..1")));
        }
        let emission = Vec3::from_array(m.emissive_factor());
        let texture = match pbr.base_color_texture() {
            Some(info) => {
                if info.tex_coord() != 0 {
                    out.warnings.push(format!(
                        "material \"{label}\": texture uses TEXCOORD_{}; only TEXCOORD_0 is read",
                        info.tex_coord()
                    ));
                }
                let tex = info.texture();
                match images.get(tex.source().index()) {
                    Some(img) => texture(img, tex.sampler()).map(Arc::new).or_else(|| {
                        out.warnings.push(format!(
                            "material \"{label}\": unsupported texture format {:?}; using the factor only",
                            img.format
                        ));
                        None
                    }),
                    None => None,
                }
            }
            None => None,
        };
        let id = self.base + out.materials.len() as u32;
        out.materials.push(Material {
            name: format!("{}/{label}", self.opts.name),
            albedo,
            emission,
            emission_color: emission,
            emission_strength: 1.0,
            texture,
        });
        self.index.insert(m.index(), id);
        Ok(id)
    }
}

/// An sRGB image as a linear RGB texture; `None` for pixel formats it does not read.
fn texture(img: &gltf::image::Data, sampler: gltf::texture::Sampler) -> Option<Texture> {
    use gltf::image::Format;
    let (ch, bytes) = match img.format {
        Format::R8 => (1, 1),
        Format::R8G8 => (2, 1),
        Format::R8G8B8 => (3, 1),
        Format::R8G8B8A8 => (4, 1),
        Format::R16 => (1, 2),
        Format::R16G16 => (2, 2),
        Format::R16G16B16 => (3, 2),
        Format::R16G16B16A16 => (4, 2),
        _ => return None,
    };
    let n = img.width as usize * img.height as usize;
    if img.pixels.len() < n * ch * bytes {
        return None;
    }
    // 256-entry table for 8-bit data: the sRGB decode is the slow part of a large texture.
    let lut: Vec<f32> = (0..256).map(|i| srgb::decode(i as f32 / 255.0)).collect();
    let value = |i: usize, c: usize| -> f32 {
        let k = i * ch + c.min(ch.saturating_sub(1).min(2));
        if bytes == 1 {
            lut[img.pixels[k] as usize]
        } else {
            srgb::decode(u16::from_le_bytes([img.pixels[2 * k], img.pixels[2 * k + 1]]) as f32 / 65535.0)
        }
    };
    let texels = (0..n)
        .map(|i| if ch < 3 { Vec3::splat(value(i, 0)) } else { Vec3::new(value(i, 0), value(i, 1), value(i, 2)) })
        .collect();
    let wrap = |w: gltf::texture::WrappingMode| match w {
        gltf::texture::WrappingMode::ClampToEdge => TextureWrap::Clamp,
        gltf::texture::WrappingMode::MirroredRepeat => TextureWrap::Mirror,
        gltf::texture::WrappingMode::Repeat => TextureWrap::Repeat,
    };
    Some(Texture {
        width: img.width,
        height: img.height,
        texels,
        wrap: [wrap(sampler.wrap_s()), wrap(sampler.wrap_t())],
    })
}
