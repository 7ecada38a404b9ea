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

use std::path::Path;
use std::sync::Arc;

use crate::anim::{Extrapolation, Node, RotationMode};
use crate::model::rig::{Deformer, SkinningMethod};
use crate::model::{Light, LightKind, Material, Object};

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
    /// The first perspective camera of the default scene: (scene node, yfov in degrees).
    pub camera: Option<(usize, f64)>,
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
    std::panic::catch_unwind(|| {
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
    out.camera = tree.first_camera(doc).map(|(g, yfov)| (tree.scene_index(node_base, g), yfov));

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

    // Meshes on the nodes of the default scene.
    let mut materials = materials::Table::new(opts, material_base);
    let mut weight_fixes = (0usize, 0usize); // (rows renormalised, rows with zero sum)
    for n in doc.nodes().filter(|n| tree.in_scene[n.index()]) {
        let g = n.index();
        let Some(mesh) = n.mesh() else { continue };
        let skin = n.skin();
        let prims: Vec<gltf::Primitive> = mesh.primitives().collect();
        let names = primitives::target_names(&mesh);
        if !names.is_empty() {
            out.target_names.push((tree.scene_index(node_base, g), names));
        }
        for (k, prim) in prims.iter().enumerate() {
            let what = format!("mesh {} primitive {k}", mesh.index());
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
            out.objects.push(Object {
                name: sanitize(&label),
                mesh: Arc::new(data.mesh),
                material,
                node: Some(tree.scene_index(node_base, g)),
                object_to_world: glam::Mat4::IDENTITY,
                flip_normals: false,
                uvs: data.uvs.map(Arc::new),
                uvs1: data.uvs1.map(Arc::new),
                tangents: tangents.map(Arc::new),
                deform,
                align: None,
            });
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
