//! glTF 2.0 import (`.glb`, `.gltf` + `.bin`, data URIs) through the `gltf` crate: the node
//! hierarchy, triangle meshes (indices, normals, UVs, sparse accessors), skins (up to 8
//! influences), morph targets, animations (STEP / LINEAR / CUBICSPLINE, per the spec), base
//! colour factor and texture, and cameras.
//!
//! An instance is appended to the scene being built: its nodes become scene nodes (under an
//! instance root carrying the scene's transform), its materials scene materials, each mesh
//! primitive an object. Everything the file gets wrong is an error naming the file and the
//! element, or a stated repair with one warning; nothing panics.
//!
//! - `nodes.rs`: the node hierarchy (the one walker of a file's nodes), labels, rest poses;
//! - `clips.rs`: the chosen animation as node and morph-weight tracks;
//! - `materials.rs`: materials and their textures;
//! - `primitives.rs`: a primitive's triangles, UVs, influences and morph targets;
//! - `skins.rs`: skin bindings.

mod clips;
mod materials;
pub(crate) mod nodes;
mod primitives;
mod skins;

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use crate::anim::{Extrapolation, Node, RotationMode};
use crate::model::rig::{Deformer, SkinningMethod};
use crate::model::{Light, LightKind, Material, Object, TriMesh};

pub(crate) use nodes::sanitize;

/// What went wrong reading a glTF file.
#[derive(Debug, thiserror::Error)]
pub enum GltfError {
    #[error("cannot read: {0}")]
    Read(#[source] std::io::Error),
    #[error("not a valid glTF 2.0 file: {0}")]
    Invalid(#[source] gltf::Error),
    #[error("requires the extension {0}, which bake does not support")]
    UnsupportedExtension(String),
    /// An element that breaks the specification or cannot be imported, named in the message.
    #[error("{0}")]
    Malformed(String),
    #[error("the glTF reader failed on malformed data")]
    ReaderPanicked,
}

impl From<gltf::Error> for GltfError {
    fn from(e: gltf::Error) -> Self {
        match e {
            gltf::Error::Io(e) => GltfError::Read(e),
            e => GltfError::Invalid(e),
        }
    }
}

/// Shorthand for the element-level errors.
fn bad(msg: impl Into<String>) -> GltfError {
    GltfError::Malformed(msg.into())
}

/// Which animation of the file plays.
#[derive(Debug, Clone, PartialEq)]
pub enum ClipChoice {
    /// The first animation, if the file has any.
    First,
    Index(usize),
    Name(String),
    /// No animation: the rest pose.
    None,
}

#[derive(Debug, Clone)]
pub struct InstanceOptions {
    /// Unique instance name: prefixes node, material and object names.
    pub name: String,
    /// Local transform of the instance root.
    pub transform: glam::DMat4,
    /// Scene node the instance root hangs under.
    pub parent: Option<usize>,
    pub clip: ClipChoice,
    /// Seconds of scene time at which the clip's time 0 plays.
    pub time_offset: f64,
    pub speed: f64,
    pub mode: Extrapolation,
    pub rotation: RotationMode,
    pub skinning: SkinningMethod,
    /// Use this scene material for every primitive instead of the file's materials.
    pub material_override: Option<u32>,
    /// Give the metallic-roughness materials Kulla-Conty multiple scattering (off: the
    /// specification's single-scattering BRDF).
    pub multiscatter: bool,
}

/// A glTF camera's projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lens {
    /// Vertical field of view, degrees.
    Perspective(f64),
    /// Height of the view, scene units (twice `ymag`).
    Orthographic(f64),
}

/// What one instance adds to the scene (indices already global).
#[derive(Debug, Default)]
pub struct Imported {
    pub nodes: Vec<Node>,
    pub materials: Vec<Material>,
    pub objects: Vec<Object>,
    pub warnings: Vec<String>,
    /// Names of the clips in the file (for messages).
    pub clips: Vec<String>,
    /// Morph target names per object node (scene node index → names), for TOML weight tracks.
    pub target_names: Vec<(usize, Vec<String>)>,
    /// The first camera of the default scene, on its scene node.
    pub camera: Option<(usize, Lens)>,
    /// KHR_lights_punctual lights on the default scene's nodes.
    pub lights: Vec<crate::model::Light>,
}

/// Required extensions bake renders as specified (any other required one is an error).
const SUPPORTED_REQUIRED: &[&str] = &[
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_transmission",
    "KHR_texture_transform",
    "KHR_lights_punctual",
    "EXT_mesh_gpu_instancing",
];

/// Imports `path` as an instance. `node_base` / `material_base` are the scene's current
/// counts: the instance's nodes and materials are numbered after them.
pub fn import(
    path: &Path,
    opts: &InstanceOptions,
    node_base: usize,
    material_base: u32,
) -> Result<Imported, GltfError> {
    // The gltf crate reads with bounds-checked slices; this guard is for what it may still
    // miss: a malformed file must be an error, never a crash of the whole bake.
    crate::io::guard::guarded(|| {
        let (doc, buffers, images) = gltf::import(path)?;
        build(&doc, &buffers, &images, opts, node_base, material_base)
    })
    .unwrap_or(Err(GltfError::ReaderPanicked))
}

/// Imports a `.glb` (or self-contained `.gltf`) from memory: the fuzz target's entry.
pub fn import_slice(bytes: &[u8], opts: &InstanceOptions) -> Result<Imported, GltfError> {
    let (doc, buffers, images) = gltf::import_slice(bytes)?;
    build(&doc, &buffers, &images, opts, 0, 0)
}

/// A primitive as its objects share it.
struct SharedPrimitive {
    mesh: Arc<TriMesh>,
    material: u32,
    uvs: Option<Arc<Vec<glam::Vec2>>>,
    uvs1: Option<Arc<Vec<glam::Vec2>>>,
    tangents: Option<Arc<Vec<glam::Vec4>>>,
}

impl SharedPrimitive {
    /// Placement `j` of `count` on scene node `node`, at `m` in the node's space.
    fn object(&self, label: &str, j: usize, count: usize, m: glam::Mat4, node: usize) -> Object {
        let name = if count > 1 { format!("{label}.{j}") } else { label.to_string() };
        Object {
            name: sanitize(&name),
            mesh: self.mesh.clone(),
            material: self.material,
            node: Some(node),
            object_to_world: m,
            flip_normals: false,
            uvs: self.uvs.clone(),
            uvs1: self.uvs1.clone(),
            tangents: self.tangents.clone(),
            deform: None,
            align: None,
            split_from: None,
        }
    }
}

/// The node's placements of its mesh in its own space: EXT_mesh_gpu_instancing's
/// TRANSLATION, ROTATION and SCALE (each optional; the `gltf` crate does not parse the
/// extension, so its JSON is read here), or the identity once without it.
fn gpu_instances<'a, 's, F>(n: &gltf::Node<'a>, doc: &'a gltf::Document, get: &F) -> Result<Vec<glam::Mat4>, GltfError>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    let Some(ext) = n.extension_value("EXT_mesh_gpu_instancing") else { return Ok(vec![glam::Mat4::IDENTITY]) };
    let what = format!("node {} EXT_mesh_gpu_instancing", n.index());
    let attrs =
        ext.get("attributes").and_then(|a| a.as_object()).ok_or_else(|| bad(format!("{what}: no attributes")))?;
    let read = |name: &str, dims: gltf::accessor::Dimensions| -> Result<Option<Vec<Vec<f32>>>, GltfError> {
        let Some(v) = attrs.get(name) else { return Ok(None) };
        let idx = v.as_u64().ok_or_else(|| bad(format!("{what}: {name} is not an accessor index")))? as usize;
        let acc = doc
            .accessors()
            .nth(idx)
            .ok_or_else(|| bad(format!("{what}: {name} names accessor {idx}, which does not exist")))?;
        if acc.dimensions() != dims {
            return Err(bad(format!("{what}: {name} must be a {dims:?}, found {:?}", acc.dimensions())));
        }
        if acc.count() == 0 {
            return Ok(Some(Vec::new()));
        }
        let oob = || bad(format!("{what}: accessor of {name} is out of bounds"));
        use gltf::accessor::DataType;
        let rows: Vec<Vec<f32>> = match (acc.data_type(), dims) {
            (DataType::F32, gltf::accessor::Dimensions::Vec3) => {
                gltf::accessor::Iter::<[f32; 3]>::new(acc, get.clone()).ok_or_else(oob)?.map(|a| a.to_vec()).collect()
            }
            (DataType::F32, _) => {
                gltf::accessor::Iter::<[f32; 4]>::new(acc, get.clone()).ok_or_else(oob)?.map(|a| a.to_vec()).collect()
            }
            // Normalised integer quaternions, as the extension allows for ROTATION.
            (DataType::I16, gltf::accessor::Dimensions::Vec4) if acc.normalized() => {
                gltf::accessor::Iter::<[i16; 4]>::new(acc, get.clone())
                    .ok_or_else(oob)?
                    .map(|a| a.iter().map(|&x| (x as f32 / 32767.0).max(-1.0)).collect())
                    .collect()
            }
            (DataType::I8, gltf::accessor::Dimensions::Vec4) if acc.normalized() => {
                gltf::accessor::Iter::<[i8; 4]>::new(acc, get.clone())
                    .ok_or_else(oob)?
                    .map(|a| a.iter().map(|&x| (x as f32 / 127.0).max(-1.0)).collect())
                    .collect()
            }
            (t, _) => return Err(bad(format!("{what}: {name} of component type {t:?} is not supported"))),
        };
        if rows.iter().flatten().any(|x| !x.is_finite()) {
            return Err(bad(format!("{what}: {name} has a non-finite value")));
        }
        Ok(Some(rows))
    };
    use gltf::accessor::Dimensions::{Vec3, Vec4};
    let (t, r, s) = (read("TRANSLATION", Vec3)?, read("ROTATION", Vec4)?, read("SCALE", Vec3)?);
    let counts: Vec<usize> = [&t, &r, &s].iter().filter_map(|a| a.as_ref().map(Vec::len)).collect();
    let Some(&count) = counts.first() else { return Err(bad(format!("{what}: no TRANSLATION, ROTATION or SCALE"))) };
    if counts.iter().any(|&c| c != count) {
        return Err(bad(format!("{what}: its attributes have different counts {counts:?}")));
    }
    Ok((0..count)
        .map(|i| {
            let tr = t.as_ref().map_or(glam::Vec3::ZERO, |t| glam::Vec3::from_slice(&t[i]));
            let rot = r.as_ref().map_or(glam::Quat::IDENTITY, |r| {
                let q = glam::Quat::from_slice(&r[i]);
                if q.length_squared() > 0.0 { q.normalize() } else { glam::Quat::IDENTITY }
            });
            let sc = s.as_ref().map_or(glam::Vec3::ONE, |s| glam::Vec3::from_slice(&s[i]));
            glam::Mat4::from_scale_rotation_translation(sc, rot, tr)
        })
        .collect())
}

fn build(
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    images: &[gltf::image::Data],
    opts: &InstanceOptions,
    node_base: usize,
    material_base: u32,
) -> Result<Imported, GltfError> {
    // gltf-json 1.4 does not validate animation channel targets; its accessors unwrap them.
    let root = doc.as_json();
    for (ai, a) in root.animations.iter().enumerate() {
        for (ci, ch) in a.channels.iter().enumerate() {
            if ch.target.node.value() >= root.nodes.len() {
                return Err(bad(format!(
                    "animation {ai} channel {ci} targets node {}, which does not exist",
                    ch.target.node.value()
                )));
            }
            if !matches!(ch.target.path, gltf::json::validation::Checked::Valid(_)) {
                return Err(bad(format!("animation {ai} channel {ci} has an unknown target path")));
            }
        }
    }
    for ext in doc.extensions_required() {
        if !SUPPORTED_REQUIRED.contains(&ext) {
            return Err(GltfError::UnsupportedExtension(ext.to_string()));
        }
    }
    let mut out = Imported::default();
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| d.0.as_slice());

    let tree = nodes::Hierarchy::of(doc)?;
    out.nodes = nodes::scene_nodes(doc, &tree, opts, node_base)?;
    clips::apply(doc, &get, opts, &tree, node_base, &mut out)?;
    out.camera = tree.first_camera(doc).map(|(g, lens)| (tree.scene_index(node_base, g), lens));

    // KHR_lights_punctual lights, on their nodes (they shine along the node's -Z).
    for n in doc.nodes().filter(|n| tree.in_scene[n.index()]) {
        let Some(l) = n.light() else { continue };
        let c = glam::Vec3::from_array(l.color()) * l.intensity();
        if !c.is_finite() || c.min_element() < 0.0 {
            return Err(bad(format!("light {}: color x intensity {c} is not a non-negative number", l.index())));
        }
        use gltf::khr_lights_punctual::Kind;
        let kind = match l.kind() {
            Kind::Point => LightKind::Point { position: glam::Vec3::ZERO, intensity: c },
            Kind::Spot { inner_cone_angle, outer_cone_angle } => LightKind::Spot {
                position: glam::Vec3::ZERO,
                direction: glam::Vec3::NEG_Z,
                intensity: c,
                inner_angle: inner_cone_angle,
                outer_angle: outer_cone_angle,
            },
            Kind::Directional => LightKind::Distant { direction: glam::Vec3::Z, irradiance: c, angle: 0.0 },
        };
        out.lights.push(Light { kind, node: Some(tree.scene_index(node_base, n.index())) });
    }

    // Meshes on the nodes of the default scene. A rigid primitive is read once, however many
    // nodes (or EXT_mesh_gpu_instancing placements) use its mesh: its objects share it.
    let mut materials = materials::Table::new(opts, material_base);
    let mut weight_fixes = (0usize, 0usize); // (rows renormalised, rows with zero sum)
    let mut shared: HashMap<(usize, usize), SharedPrimitive> = HashMap::new();
    for n in doc.nodes().filter(|n| tree.in_scene[n.index()]) {
        let g = n.index();
        let Some(mesh) = n.mesh() else { continue };
        let skin = n.skin();
        let placements = gpu_instances(&n, doc, &get)?;
        let prims: Vec<gltf::Primitive> = mesh.primitives().collect();
        let names = primitives::target_names(&mesh);
        if !names.is_empty() {
            out.target_names.push((tree.scene_index(node_base, g), names));
        }
        for (k, prim) in prims.iter().enumerate() {
            let what = format!("mesh {} primitive {k}", mesh.index());
            let rigid = skin.is_none() && prim.morph_targets().next().is_none();
            if let Some(sp) = shared.get(&(mesh.index(), k)).filter(|_| rigid) {
                let label = if prims.len() > 1 {
                    format!("{}.{}.{k}", opts.name, tree.labels[g])
                } else {
                    format!("{}.{}", opts.name, tree.labels[g])
                };
                for (j, m) in placements.iter().enumerate() {
                    out.objects.push(sp.object(&label, j, placements.len(), *m, tree.scene_index(node_base, g)));
                }
                continue;
            }
            let Some(data) = primitives::read(prim, &get, &what, &mut out.warnings)? else { continue };
            let material = materials.get(prim.material(), images, &mut out)?;
            let skin_data = match (&skin, data.influences) {
                (Some(s), Some(inf)) => Some(skins::binding(s, inf, &get, &tree, node_base, &mut weight_fixes, &what)?),
                (Some(_), None) => {
                    out.warnings.push(format!(
                        "{what}: the node has a skin but the primitive has no JOINTS_0/WEIGHTS_0; drawn rigid"
                    ));
                    None
                }
                _ => None,
            };
            let label = if prims.len() > 1 {
                format!("{}.{}.{k}", opts.name, tree.labels[g])
            } else {
                format!("{}.{}", opts.name, tree.labels[g])
            };
            let deform = if skin_data.is_some() || data.morph.is_some() {
                Some(Arc::new(Deformer {
                    morph: data.morph,
                    skin: skin_data.map(|mut s| {
                        s.method = opts.skinning;
                        s
                    }),
                }))
            } else {
                None
            };
            // A normal map without TANGENT: MikkTSpace's, as the specification says.
            let needs_tangents = material
                .checked_sub(material_base)
                .and_then(|i| out.materials.get(i as usize))
                .is_some_and(|m| m.normal_map.is_some());
            let tangents = match (data.tangents, &data.uvs) {
                (Some(t), _) => Some(t),
                (None, Some(uv)) if needs_tangents => super::tangents::generate(&data.mesh, uv),
                _ => None,
            };
            let sp = SharedPrimitive {
                mesh: Arc::new(data.mesh),
                material,
                uvs: data.uvs.map(Arc::new),
                uvs1: data.uvs1.map(Arc::new),
                tangents: tangents.map(Arc::new),
            };
            for (j, m) in placements.iter().enumerate() {
                let mut o = sp.object(&label, j, placements.len(), *m, tree.scene_index(node_base, g));
                o.deform = deform.clone();
                out.objects.push(o);
            }
            if rigid {
                shared.insert((mesh.index(), k), sp);
            }
        }
    }
    if weight_fixes.0 > 0 {
        out.warnings.push(format!("{} skin weight rows did not sum to 1 and were renormalised", weight_fixes.0));
    }
    if weight_fixes.1 > 0 {
        out.warnings.push(format!(
            "{} skin weight rows summed to 0; those vertices follow their first listed joint",
            weight_fixes.1
        ));
    }
    Ok(out)
}
