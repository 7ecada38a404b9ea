//! glTF materials as scene materials: the metallic-roughness model with its factors and
//! textures (base colour sRGB-decoded, metallic in B and roughness in G, the tangent-space
//! normal map, emissive), alpha mode and cutoff, `doubleSided`, and the extensions
//! `KHR_materials_emissive_strength`, `KHR_materials_ior`, `KHR_materials_transmission` and
//! `KHR_texture_transform`. Each file material becomes one scene material, however many
//! primitives use it; each (image, colour space, sampler) one texture.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{Vec2, Vec3};

use super::{GltfError, Imported, InstanceOptions, bad};
use crate::model::material::Pbr;
use crate::model::{
    Alpha, ColorSpace, Material, MaterialKind, NormalMap, Texels, Texture, TextureFilter, TextureRef, TextureWrap,
    UvTransform,
};

/// The scene material of each file material, made on first use.
pub(super) struct Table<'o> {
    opts: &'o InstanceOptions,
    base: u32,
    index: HashMap<Option<usize>, u32>,
    textures: HashMap<(usize, bool, Option<usize>), Option<Arc<Texture>>>,
}

impl<'o> Table<'o> {
    pub fn new(opts: &'o InstanceOptions, material_base: u32) -> Self {
        Table { opts, base: material_base, index: HashMap::new(), textures: HashMap::new() }
    }

    /// The texture a material slot names, decoded once per (image, colour space, sampler).
    fn texture(
        &mut self,
        tex: gltf::Texture,
        srgb: bool,
        images: &[gltf::image::Data],
        label: &str,
        warnings: &mut Vec<String>,
    ) -> Option<Arc<Texture>> {
        let key = (tex.source().index(), srgb, tex.sampler().index());
        self.textures
            .entry(key)
            .or_insert_with(|| {
                let img = images.get(tex.source().index())?;
                let t = texture(img, tex.sampler(), srgb).map(Arc::new);
                if t.is_none() {
                    warnings.push(format!(
                        "material \"{label}\": unsupported texture format {:?}; using the factor only",
                        img.format
                    ));
                }
                t
            })
            .clone()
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
        let base_color = Vec3::new(bc[0], bc[1], bc[2]);
        if !base_color.is_finite() || base_color.min_element() < 0.0 || base_color.max_element() > 1.0 {
            return Err(bad(format!("material \"{label}\": baseColorFactor {bc:?} is outside 0..1")));
        }
        let (metallic, roughness) = (pbr.metallic_factor(), pbr.roughness_factor());
        for (what, v) in [("metallicFactor", metallic), ("roughnessFactor", roughness), ("alpha", bc[3])] {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(format!("material \"{label}\": {what} {v} is outside 0..1")));
            }
        }
        let ior = m.ior().unwrap_or(1.5);
        if !(ior.is_finite() && ior >= 1.0) {
            return Err(bad(format!("material \"{label}\": KHR_materials_ior ior {ior} is below 1")));
        }
        let transmission = m.transmission().map_or(0.0, |t| t.transmission_factor()).clamp(0.0, 1.0);
        let mut slot = |info: Option<(gltf::Texture, u32, UvTransform)>, srgb: bool, warnings: &mut Vec<String>| {
            let (tex, tex_coord, transform) = info?;
            let texture = self.texture(tex, srgb, images, &label, warnings)?;
            Some(TextureRef { texture, tex_coord, transform })
        };
        let base_texture = slot(pbr.base_color_texture().map(info_of), true, &mut out.warnings);
        let metallic_roughness_texture = slot(pbr.metallic_roughness_texture().map(info_of), false, &mut out.warnings);
        let emission_texture = slot(m.emissive_texture().map(info_of), true, &mut out.warnings);
        let normal_map = m.normal_texture().and_then(|n| {
            let (transform, tc) =
                n.extension_value("KHR_texture_transform").map_or((UvTransform::IDENTITY, None), transform_of_json);
            let scale = n.scale();
            slot(Some((n.texture(), tc.unwrap_or(n.tex_coord()), transform)), false, &mut out.warnings)
                .map(|texture| NormalMap { texture, scale })
        });
        let strength = m.emissive_strength().unwrap_or(1.0);
        let emission_color = Vec3::from_array(m.emissive_factor());
        let alpha = match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => Alpha::Opaque,
            gltf::material::AlphaMode::Mask => Alpha::Mask { cutoff: m.alpha_cutoff().unwrap_or(0.5) },
            gltf::material::AlphaMode::Blend => Alpha::Blend,
        };
        let id = self.base + out.materials.len() as u32;
        out.materials.push(Material {
            name: format!("{}/{label}", self.opts.name),
            kind: MaterialKind::Pbr(Pbr {
                base_color,
                base_alpha: bc[3],
                base_texture,
                metallic,
                roughness,
                metallic_roughness_texture,
                ior,
                multiscatter: self.opts.multiscatter,
                transmission,
            }),
            emission: emission_color * strength,
            emission_color,
            emission_strength: strength,
            emission_texture,
            normal_map,
            alpha,
            two_sided: m.double_sided(),
            emission_two_sided: m.double_sided(),
        });
        self.index.insert(m.index(), id);
        Ok(id)
    }
}

/// A texture slot: the texture, the UV set it reads and its transform.
fn info_of(i: gltf::texture::Info<'_>) -> (gltf::Texture<'_>, u32, UvTransform) {
    let (transform, tc) = transform_of(i.texture_transform());
    let tex_coord = tc.unwrap_or(i.tex_coord());
    (i.texture(), tex_coord, transform)
}

/// KHR_texture_transform's transform and its texCoord override.
fn transform_of(t: Option<gltf::texture::TextureTransform>) -> (UvTransform, Option<u32>) {
    match t {
        Some(t) => (
            UvTransform {
                offset: Vec2::from_array(t.offset()),
                rotation: t.rotation(),
                scale: Vec2::from_array(t.scale()),
            },
            t.tex_coord(),
        ),
        None => (UvTransform::IDENTITY, None),
    }
}

/// The same, from the extension's JSON (slots the crate does not type, the normal map's).
fn transform_of_json(v: &serde_json::Value) -> (UvTransform, Option<u32>) {
    let pair = |k: &str, d: [f32; 2]| {
        v.get(k)
            .and_then(|a| a.as_array())
            .and_then(|a| Some([a.first()?.as_f64()? as f32, a.get(1)?.as_f64()? as f32]))
            .unwrap_or(d)
    };
    let t = UvTransform {
        offset: Vec2::from_array(pair("offset", [0.0, 0.0])),
        rotation: v.get("rotation").and_then(|r| r.as_f64()).unwrap_or(0.0) as f32,
        scale: Vec2::from_array(pair("scale", [1.0, 1.0])),
    };
    (t, v.get("texCoord").and_then(|c| c.as_u64()).map(|c| c as u32))
}

/// A decoded image as a texture (texels kept as stored, decoded at lookup); `None` for pixel
/// formats it does not read.
fn texture(img: &gltf::image::Data, sampler: gltf::texture::Sampler, srgb: bool) -> Option<Texture> {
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
        Format::R32G32B32FLOAT => (3, 4),
        Format::R32G32B32A32FLOAT => (4, 4),
    };
    let n = img.width as usize * img.height as usize * ch;
    if img.pixels.len() < n * bytes {
        return None;
    }
    let texels = match bytes {
        1 => Texels::U8(img.pixels[..n].to_vec()),
        2 => Texels::U16(img.pixels[..2 * n].chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect()),
        _ => Texels::F32(
            img.pixels[..4 * n].chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect(),
        ),
    };
    let wrap = |w: gltf::texture::WrappingMode| match w {
        gltf::texture::WrappingMode::ClampToEdge => TextureWrap::Clamp,
        gltf::texture::WrappingMode::MirroredRepeat => TextureWrap::Mirror,
        gltf::texture::WrappingMode::Repeat => TextureWrap::Repeat,
    };
    let filter = match sampler.mag_filter() {
        Some(gltf::texture::MagFilter::Nearest) => TextureFilter::Nearest,
        _ => TextureFilter::Bilinear,
    };
    Some(Texture {
        width: img.width,
        height: img.height,
        channels: ch as u8,
        texels,
        // Float images are linear whatever the slot.
        color_space: if srgb && bytes < 4 { ColorSpace::Srgb } else { ColorSpace::Linear },
        wrap: [wrap(sampler.wrap_s()), wrap(sampler.wrap_t())],
        filter,
    })
}
