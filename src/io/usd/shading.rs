//! `UsdPreviewSurface` networks to bake's metallic-roughness material: factors, and
//! `UsdUVTexture`s (through `UsdTransform2d` and `UsdPrimvarReader_float2`) on base colour,
//! metallic/roughness (when they read a glTF-style ORM texture: roughness from G, metallic
//! from B of one file), emission and the normal; opacity as coverage (a positive
//! `opacityThreshold` cuts out, else it blends). What has no counterpart (clearcoat, the specular workflow,
//! displacement, occlusion) is reported and left out.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{Vec2, Vec3};
use openusd::usd::{Prim, Stage};

use super::values;
use crate::model::material::Pbr;
use crate::model::{Alpha, Material, MaterialKind, NormalMap, Texture, TextureRef, TextureWrap, UvTransform};

/// The materials of a stage, read as meshes bind them.
pub struct Materials {
    file: PathBuf,
    base: u32,
    list: Vec<Material>,
    by_key: HashMap<(String, bool), u32>,
    textures: HashMap<(String, bool, [TextureWrap; 2]), Option<Arc<Texture>>>,
    /// `uv_names` by material path (every mesh bound to a material asks).
    uv_names: HashMap<String, Vec<String>>,
}

/// A texture input: which file and how it is read.
struct TexInput {
    file: String,
    channel: String,
    scale: glam::Vec4,
    bias: glam::Vec4,
    wrap: [TextureWrap; 2],
    transform: UvTransform,
    color_space: String,
}

/// An input of the surface: a value, or a texture read.
enum Input {
    Value(openusd::sdf::Value),
    Texture(Box<TexInput>),
    /// Connected to something else (a primvar reader of colours, ...).
    Other(String),
}

fn id_of(prim: &Prim) -> Option<String> {
    values::uniform(&prim.attribute("info:id"), "token", values::token_of).ok().flatten()
}

/// The prim and output an attribute connects to (`/Mat/Tex.outputs:rgb` → (prim, "rgb")).
fn source(stage: &Stage, prim: &Prim, name: &str) -> Option<(Prim, String)> {
    let c = prim.attribute(name).connections().ok()?;
    let target = c.first()?.to_string();
    let (p, out) = target.rsplit_once('.')?;
    Some((stage.prim(p), out.trim_start_matches("outputs:").to_string()))
}

impl Materials {
    pub fn new(file: &Path, base: u32) -> Materials {
        Materials {
            file: file.to_path_buf(),
            base,
            list: Vec::new(),
            by_key: HashMap::new(),
            textures: HashMap::new(),
            uv_names: HashMap::new(),
        }
    }

    pub fn finish(self) -> Vec<Material> {
        self.list
    }

    /// A material of a mesh's `displayColor` (what viewers show when nothing is bound).
    pub fn display(&mut self, color: Vec3, double_sided: bool) -> u32 {
        let key = (format!("displayColor {color}"), double_sided);
        if let Some(&i) = self.by_key.get(&key) {
            return i;
        }
        let mut m = default_material(double_sided);
        m.name = key.0.clone();
        if let MaterialKind::Pbr(p) = &mut m.kind {
            p.base_color = color;
        }
        let i = self.push(m);
        self.by_key.insert(key, i);
        i
    }

    /// Adds a material made by the reader (an area light's emitter); its scene index.
    pub fn push(&mut self, m: Material) -> u32 {
        self.list.push(m);
        self.base + self.list.len() as u32 - 1
    }

    pub fn has_normal_map(&self, index: u32) -> bool {
        self.list.get((index - self.base) as usize).is_some_and(|m| m.normal_map.is_some())
    }

    /// The surface shader of a material prim.
    fn surface(stage: &Stage, material: &str) -> Option<Prim> {
        let m = stage.prim(material);
        if let Some((p, _)) = source(stage, &m, "outputs:surface") {
            return Some(p);
        }
        m.children().ok()?.into_iter().find(|c| id_of(c).as_deref() == Some("UsdPreviewSurface"))
    }

    /// The primvar names the material's texture readers ask for.
    pub fn uv_names(&mut self, stage: &Stage, material: &str, tcps: f64) -> Vec<String> {
        if let Some(names) = self.uv_names.get(material) {
            return names.clone();
        }
        let m = stage.prim(material);
        let mut names = Vec::new();
        for c in m.children().unwrap_or_default() {
            if id_of(&c).as_deref() == Some("UsdPrimvarReader_float2")
                && let Ok(Some(v)) = values::first(&c.attribute("inputs:varname"), tcps, "token", values::token_of)
                && !names.contains(&v)
            {
                names.push(v);
            }
        }
        self.uv_names.insert(material.to_string(), names.clone());
        names
    }

    fn input(&self, stage: &Stage, shader: &Prim, name: &str, tcps: f64) -> Option<Input> {
        let full = format!("inputs:{name}");
        if let Some((src, out)) = source(stage, shader, &full) {
            return Some(match id_of(&src).as_deref() {
                Some("UsdUVTexture") => Input::Texture(Box::new(self.tex_input(stage, &src, &out, tcps))),
                other => Input::Other(other.unwrap_or("?").to_string()),
            });
        }
        shader.attribute(full.as_str()).get::<openusd::sdf::Value>().ok().flatten().map(Input::Value)
    }

    fn tex_input(&self, stage: &Stage, tex: &Prim, channel: &str, tcps: f64) -> TexInput {
        let get4 = |n: &str, d: glam::Vec4| {
            tex.attribute(n)
                .get::<openusd::sdf::Value>()
                .ok()
                .flatten()
                .and_then(|v| match v {
                    openusd::sdf::Value::Vec4f(a) => Some(glam::Vec4::new(a.x, a.y, a.z, a.w)),
                    _ => None,
                })
                .unwrap_or(d)
        };
        let tok = |n: &str| values::first(&tex.attribute(n), tcps, "token", values::token_of).ok().flatten();
        let wrap = |n: &str| match tok(n).as_deref() {
            Some("mirror") => TextureWrap::Mirror,
            Some("clamp") | Some("black") => TextureWrap::Clamp,
            _ => TextureWrap::Repeat,
        };
        let file = values::first(&tex.attribute("inputs:file"), tcps, "asset", values::asset_of)
            .ok()
            .flatten()
            .unwrap_or_default();
        // inputs:st ← UsdTransform2d ← primvar reader, or ← the reader directly.
        let mut transform = UvTransform::IDENTITY;
        if let Some((t2d, _)) = source(stage, tex, "inputs:st")
            && id_of(&t2d).as_deref() == Some("UsdTransform2d")
        {
            let v2 = |n: &str, d: Vec2| {
                t2d.attribute(n)
                    .get::<openusd::sdf::Value>()
                    .ok()
                    .flatten()
                    .and_then(|v| {
                        values::vec2s_of(&v).map(|x| x[0]).or_else(|| match v {
                            openusd::sdf::Value::Vec2f(a) => Some(Vec2::new(a.x, a.y)),
                            _ => None,
                        })
                    })
                    .unwrap_or(d)
            };
            let s = v2("inputs:scale", Vec2::ONE);
            let tr = v2("inputs:translation", Vec2::ZERO);
            let th = values::first(&t2d.attribute("inputs:rotation"), tcps, "float", values::f64_of)
                .ok()
                .flatten()
                .unwrap_or(0.0)
                .to_radians() as f32;
            // USD: st' = R(θ)·S·st + T with v up; bake's uv = (s, 1 − t). Conjugating by the
            // flip gives the same rotation and scale with this offset.
            let (sn, cs) = th.sin_cos();
            transform =
                UvTransform { offset: Vec2::new(-sn * s.y + tr.x, 1.0 - cs * s.y - tr.y), rotation: th, scale: s };
        }
        TexInput {
            file,
            channel: channel.to_string(),
            scale: get4("inputs:scale", glam::Vec4::ONE),
            bias: get4("inputs:bias", glam::Vec4::ZERO),
            wrap: [wrap("inputs:wrapS"), wrap("inputs:wrapT")],
            transform,
            color_space: tok("inputs:sourceColorSpace").unwrap_or_else(|| "auto".into()),
        }
    }

    fn texture(&mut self, t: &TexInput, srgb_default: bool, warnings: &mut Vec<String>) -> Option<TextureRef> {
        let srgb = match t.color_space.as_str() {
            "raw" => false,
            "sRGB" => true,
            _ => srgb_default,
        };
        // Keyed by wrap mode too: a texture is shared (one decode, one copy of its texels)
        // by every use with the same sampling.
        let key = (t.file.clone(), srgb, t.wrap);
        if !self.textures.contains_key(&key) {
            let plain = self.textures.iter().find(|((f, s, _), _)| *f == t.file && *s == srgb).map(|(_, v)| v.clone());
            let loaded = match plain {
                Some(Some(tex)) => Some(Arc::new(Texture { wrap: t.wrap, ..(*tex).clone() })),
                Some(None) => None,
                None => match super::super::images::load_texture_asset(&self.file, &t.file, srgb) {
                    Ok(tex) => Some(Arc::new(Texture { wrap: t.wrap, ..tex })),
                    Err(e) => {
                        warnings.push(format!("texture {}: {e}", t.file));
                        None
                    }
                },
            };
            self.textures.insert(key.clone(), loaded);
        }
        let tex = self.textures[&key].clone()?;
        Some(TextureRef { texture: tex, tex_coord: 0, transform: t.transform })
    }

    /// The scene index of the material at `path` (a default grey without one).
    pub fn index(
        &mut self,
        stage: &Stage,
        path: Option<&str>,
        double_sided: bool,
        tcps: f64,
        warnings: &mut Vec<String>,
    ) -> u32 {
        let key = (path.unwrap_or("").to_string(), double_sided);
        if let Some(&i) = self.by_key.get(&key) {
            return i;
        }
        let m = match path {
            None => default_material(double_sided),
            Some(p) => self.read(stage, p, double_sided, tcps, warnings),
        };
        let i = self.base + self.list.len() as u32;
        self.list.push(m);
        self.by_key.insert(key, i);
        i
    }

    fn read(
        &mut self,
        stage: &Stage,
        path: &str,
        double_sided: bool,
        tcps: f64,
        warnings: &mut Vec<String>,
    ) -> Material {
        let mut m = default_material(double_sided);
        m.name = path.to_string();
        let prim = stage.prim(path);
        if !prim.is_valid().unwrap_or(false) {
            warnings.push(format!("material binding to <{path}>, which does not exist; a grey material is used"));
            return m;
        }
        let Some(shader) = Self::surface(stage, path) else {
            warnings.push(format!("<{path}>: no UsdPreviewSurface; a grey material is used"));
            return m;
        };
        let mut pbr = fallback_pbr();
        let scalar = |i: &Option<Input>| match i {
            Some(Input::Value(v)) => values::f64_of(v).map(|x| x as f32),
            _ => None,
        };
        let color = |i: &Option<Input>| match i {
            Some(Input::Value(v)) => values::dvec3_of(v).map(|c| c.as_vec3()),
            _ => None,
        };
        let note = |w: &mut Vec<String>, what: &str| w.push(format!("<{path}>: {what}"));
        let diffuse = self.input(stage, &shader, "diffuseColor", tcps);
        match &diffuse {
            Some(Input::Texture(t)) => {
                pbr.base_color = t.scale.truncate();
                if t.bias.truncate() != Vec3::ZERO {
                    note(warnings, "a diffuseColor texture bias is left out");
                }
                pbr.base_texture = self.texture(t, true, warnings);
            }
            Some(Input::Other(id)) => note(warnings, &format!("diffuseColor from {id} is not read; 0.18 grey is used")),
            d => pbr.base_color = color(d).unwrap_or(pbr.base_color),
        }
        let metallic = self.input(stage, &shader, "metallic", tcps);
        let roughness = self.input(stage, &shader, "roughness", tcps);
        pbr.metallic = scalar(&metallic).unwrap_or(0.0);
        pbr.roughness = scalar(&roughness).unwrap_or(0.5);
        match (&metallic, &roughness) {
            (Some(Input::Texture(mt)), Some(Input::Texture(rt)))
                if mt.file == rt.file && mt.channel == "b" && rt.channel == "g" =>
            {
                (pbr.metallic, pbr.roughness) = (mt.scale.z, rt.scale.y);
                pbr.metallic_roughness_texture = self.texture(mt, false, warnings);
            }
            (Some(Input::Texture(_)), _) | (_, Some(Input::Texture(_))) => note(
                warnings,
                "metallic/roughness textures are read only as one ORM texture (roughness from g, metallic from b); left out",
            ),
            _ => {}
        }
        match self.input(stage, &shader, "emissiveColor", tcps) {
            Some(Input::Texture(t)) => {
                m.emission_color = t.scale.truncate();
                m.emission_texture = self.texture(&t, true, warnings);
            }
            e => m.emission_color = color(&e).unwrap_or(Vec3::ZERO),
        }
        m.emission = m.emission_color;
        if let Some(Input::Texture(t)) = self.input(stage, &shader, "normal", tcps) {
            let standard = (t.scale.truncate() - Vec3::splat(2.0)).abs().max_element() < 1e-6
                && (t.bias.truncate() + Vec3::ONE).abs().max_element() < 1e-6;
            if !standard {
                note(warnings, "a normal map without scale 2 / bias -1 is read as if it had them");
            }
            if let Some(tex) = self.texture(&t, false, warnings) {
                m.normal_map = Some(NormalMap { texture: tex, scale: 1.0 });
            }
        }
        let opacity = scalar(&self.input(stage, &shader, "opacity", tcps)).unwrap_or(1.0);
        let threshold = scalar(&self.input(stage, &shader, "opacityThreshold", tcps)).unwrap_or(0.0);
        pbr.base_alpha = opacity;
        m.alpha = if threshold > 0.0 {
            Alpha::Mask { cutoff: threshold }
        } else if opacity < 1.0 {
            Alpha::Blend
        } else {
            Alpha::Opaque
        };
        pbr.ior = scalar(&self.input(stage, &shader, "ior", tcps)).unwrap_or(1.5);
        if scalar(&self.input(stage, &shader, "useSpecularWorkflow", tcps)).unwrap_or(0.0) != 0.0 {
            note(warnings, "the specular workflow is read as metallic-roughness (metallic 0)");
            pbr.metallic = 0.0;
        }
        if scalar(&self.input(stage, &shader, "clearcoat", tcps)).unwrap_or(0.0) > 0.0 {
            note(warnings, "clearcoat is left out");
        }
        m.kind = MaterialKind::Pbr(pbr);
        m
    }
}

/// UsdPreviewSurface's fallbacks: 0.18 grey, roughness 0.5, dielectric.
fn default_material(double_sided: bool) -> Material {
    let mut m = Material::diffuse("usd:default", Vec3::splat(0.18), Vec3::ZERO);
    m.kind = MaterialKind::Pbr(fallback_pbr());
    m.two_sided = double_sided;
    m.emission_two_sided = double_sided;
    m
}

fn fallback_pbr() -> Pbr {
    Pbr {
        base_color: Vec3::splat(0.18),
        base_alpha: 1.0,
        base_texture: None,
        metallic: 0.0,
        roughness: 0.5,
        metallic_roughness_texture: None,
        ior: 1.5,
        multiscatter: false,
        transmission: 0.0,
    }
}
