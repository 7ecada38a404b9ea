//! glTF 2.0 import (`.glb`, `.gltf` + `.bin`, data URIs) through the `gltf` crate: the node
//! hierarchy, triangle meshes (indices, normals, UVs, sparse accessors), skins (up to 8
//! influences), morph targets, animations (STEP / LINEAR / CUBICSPLINE, per the spec), base
//! colour factor and texture, and cameras.
//!
//! An instance is appended to the scene being built: its nodes become scene nodes (under an
//! instance root carrying the scene's transform), its materials scene materials, each mesh
//! primitive an object. Everything the file gets wrong is an error naming the file and the
//! element, or a stated repair with one warning; nothing panics.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use glam::{DMat4, DQuat, DVec3, Vec2, Vec3};
use gltf::animation::Interpolation;
use gltf::animation::util::ReadOutputs;

use super::{Material, Object, Texture, TextureWrap, TriMesh};
use crate::anim::track::{Extrapolation, Interp, Key, RotationMode, RotationTrack, Track};
use crate::anim::{Clock, MorphWeights, Node};
use crate::rig::{Deformer, Influences, MorphTargets, Skin, SkinningMethod};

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
    pub transform: DMat4,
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
}

/// Extensions that change nothing bake renders, so a file requiring them still imports.
const SUPPORTED_REQUIRED: &[&str] = &[];

/// Imports `path` as an instance. `node_base` / `material_base` are the scene's current
/// counts: the instance's nodes and materials are numbered after them.
pub fn import(path: &Path, opts: &InstanceOptions, node_base: usize, material_base: u32) -> Result<Imported, String> {
    let file = path.display().to_string();
    // The gltf crate reads with bounds-checked slices; this guard is for what it may still
    // miss: a malformed file must be an error, never a crash of the whole bake.
    let result = std::panic::catch_unwind(|| import_inner(path, opts, node_base, material_base));
    match result {
        Ok(r) => r.map_err(|e| format!("{file}: {e}")),
        Err(_) => Err(format!("{file}: the glTF reader failed on malformed data")),
    }
}

/// Imports a `.glb` (or self-contained `.gltf`) from memory: the fuzz target's entry.
pub fn import_slice(bytes: &[u8], opts: &InstanceOptions) -> Result<Imported, String> {
    let (doc, buffers, images) = gltf::import_slice(bytes).map_err(read_error)?;
    build(doc, buffers, images, opts, 0, 0)
}

fn read_error(e: gltf::Error) -> String {
    match e {
        gltf::Error::Io(e) => format!("cannot read: {e}"),
        e => format!("not a valid glTF 2.0 file: {e}"),
    }
}

fn import_inner(path: &Path, opts: &InstanceOptions, node_base: usize, material_base: u32) -> Result<Imported, String> {
    let (doc, buffers, images) = gltf::import(path).map_err(read_error)?;
    build(doc, buffers, images, opts, node_base, material_base)
}

fn build(
    doc: gltf::Document,
    buffers: Vec<gltf::buffer::Data>,
    images: Vec<gltf::image::Data>,
    opts: &InstanceOptions,
    node_base: usize,
    material_base: u32,
) -> Result<Imported, String> {
    // gltf-json 1.4 does not validate animation channel targets; its accessors unwrap them.
    let root = doc.as_json();
    for (ai, a) in root.animations.iter().enumerate() {
        for (ci, ch) in a.channels.iter().enumerate() {
            if ch.target.node.value() >= root.nodes.len() {
                return Err(format!(
                    "animation {ai} channel {ci} targets node {}, which does not exist",
                    ch.target.node.value()
                ));
            }
            if !matches!(ch.target.path, gltf::json::validation::Checked::Valid(_)) {
                return Err(format!("animation {ai} channel {ci} has an unknown target path"));
            }
        }
    }
    for ext in doc.extensions_required() {
        if !SUPPORTED_REQUIRED.contains(&ext) {
            return Err(format!("requires the extension {ext}, which bake does not support"));
        }
    }
    let mut out = Imported::default();
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| d.0.as_slice());

    // --- nodes: instance root first, then the file's nodes parents-first -------------------
    let gnodes: Vec<gltf::Node> = doc.nodes().collect();
    let mut parent_of: Vec<Option<usize>> = vec![None; gnodes.len()];
    for n in &gnodes {
        for c in n.children() {
            if parent_of[c.index()].is_some() {
                return Err(format!("node {} has two parents (the node hierarchy must be a forest)", c.index()));
            }
            parent_of[c.index()] = Some(n.index());
        }
    }
    let order = crate::anim::graph::topological_order(&parent_of)
        .map_err(|cycle| format!("the node hierarchy has a cycle through node {}", cycle[0]))?;
    let root = node_base;
    let mut scene_index = vec![0usize; gnodes.len()]; // glTF node -> scene node
    for (k, &g) in order.iter().enumerate() {
        scene_index[g] = node_base + 1 + k;
    }
    let mut root_node = Node::new(opts.name.clone());
    root_node.parent = opts.parent;
    root_node.matrix = Some(opts.transform);
    out.nodes.push(root_node);
    let node_label = node_labels(&doc);
    for &g in &order {
        let n = &gnodes[g];
        let mut node = Node::new(format!("{}/{}", opts.name, node_label[g]));
        node.parent = Some(parent_of[g].map_or(root, |p| scene_index[p]));
        match n.transform() {
            gltf::scene::Transform::Matrix { matrix } => {
                let m = DMat4::from_cols_array_2d(&matrix.map(|c| c.map(f64::from)));
                if !m.is_finite() {
                    return Err(format!("node {g} has a non-finite matrix"));
                }
                node.matrix = Some(m);
            }
            gltf::scene::Transform::Decomposed { translation, rotation, scale } => {
                let t = DVec3::from_array(translation.map(f64::from));
                let r = DQuat::from_array(rotation.map(f64::from));
                let s = DVec3::from_array(scale.map(f64::from));
                if !(t.is_finite() && r.is_finite() && s.is_finite()) || r.length() < 1e-12 {
                    return Err(format!("node {g} has a non-finite or zero transform"));
                }
                (node.translation, node.rotation, node.scale) = (t, r.normalize(), s);
            }
        }
        if let Some(mesh) = n.mesh() {
            let targets = mesh.primitives().map(|p| p.morph_targets().len()).max().unwrap_or(0);
            if targets > 0 {
                let defaults: Vec<f64> = match n.weights().or(mesh.weights()) {
                    Some(w) => w.iter().map(|&x| x as f64).collect(),
                    None => vec![0.0; targets],
                };
                if defaults.len() != targets || defaults.iter().any(|w| !w.is_finite()) {
                    return Err(format!(
                        "node {g}: {} default morph weights for {targets} targets (or a non-finite weight)",
                        defaults.len()
                    ));
                }
                node.morph =
                    Some(MorphWeights { defaults, tracks: vec![None; targets], scene_tracks: vec![None; targets] });
            }
        }
        out.nodes.push(node);
    }
    let local = |g: usize| scene_index[g] - node_base; // index into out.nodes

    // --- animation ----------------------------------------------------------------------
    out.clips =
        doc.animations().map(|a| a.name().map(str::to_string).unwrap_or_else(|| a.index().to_string())).collect();
    let clip = match &opts.clip {
        ClipChoice::None => None,
        ClipChoice::First => doc.animations().next(),
        ClipChoice::Index(i) => {
            Some(doc.animations().nth(*i).ok_or_else(|| {
                format!("has no animation {i} (it has {}: {})", out.clips.len(), out.clips.join(", "))
            })?)
        }
        ClipChoice::Name(name) => {
            Some(doc.animations().find(|a| a.name() == Some(name.as_str())).ok_or_else(|| {
                let hint = super::error::closest_key(name, &out.clips.iter().map(String::as_str).collect::<Vec<_>>())
                    .map(|s| format!("; did you mean \"{s}\"?"))
                    .unwrap_or_default();
                format!("has no animation named \"{name}\"{hint} (animations: {})", out.clips.join(", "))
            })?)
        }
    };
    if let Some(anim) = clip {
        let aname = anim.name().map(str::to_string).unwrap_or_else(|| anim.index().to_string());
        let (mut start, mut end) = (f64::INFINITY, f64::NEG_INFINITY);
        for (ci, ch) in anim.channels().enumerate() {
            let g = ch.target().node().index();
            let what = format!("animation \"{aname}\" channel {ci} (node {g}, {:?})", ch.target().property());
            let reader = ch.reader(get);
            let times: Vec<f64> = reader
                .read_inputs()
                .ok_or_else(|| format!("{what}: its input accessor is out of bounds"))?
                .map(f64::from)
                .collect();
            if ch.sampler().input().count() != times.len() {
                return Err(format!("{what}: its input accessor is out of bounds"));
            }
            crate::anim::track::check_times(&times).map_err(|(k, m)| format!("{what}: key {k}: {m}"))?;
            start = start.min(times[0]);
            end = end.max(times[times.len() - 1]);
            let interp = ch.sampler().interpolation();
            let per_key = if interp == Interpolation::CubicSpline { 3 } else { 1 };
            let node = &mut out.nodes[local(g)];
            if node.matrix.is_some() {
                return Err(format!("{what}: animates a node given by a matrix (the spec forbids this)"));
            }
            let outputs =
                reader.read_outputs().ok_or_else(|| format!("{what}: its output accessor is out of bounds"))?;
            let vecs = |v: Vec<[f32; 3]>| -> Result<Vec<DVec3>, String> {
                if v.len() != times.len() * per_key {
                    return Err(format!("{what}: {} output values for {} keys", v.len(), times.len()));
                }
                v.iter()
                    .enumerate()
                    .map(|(i, a)| {
                        let d = DVec3::from_array(a.map(f64::from));
                        if d.is_finite() { Ok(d) } else { Err(format!("{what}: key {} is not finite", i / per_key)) }
                    })
                    .collect()
            };
            match outputs {
                ReadOutputs::Translations(it) => {
                    node.translation_track = Some(vec3_track(&times, &vecs(it.collect())?, interp, &what)?)
                }
                ReadOutputs::Scales(it) => {
                    node.scale_track = Some(vec3_track(&times, &vecs(it.collect())?, interp, &what)?)
                }
                ReadOutputs::Rotations(it) => {
                    let q: Vec<DQuat> = it.into_f32().map(|a| DQuat::from_array(a.map(f64::from))).collect();
                    if q.len() != times.len() * per_key {
                        return Err(format!("{what}: {} output values for {} keys", q.len(), times.len()));
                    }
                    if let Some(i) = q.iter().position(|q| !q.is_finite()) {
                        return Err(format!("{what}: key {} is not finite", i / per_key));
                    }
                    let keys = (0..times.len())
                        .map(|k| {
                            let (a, v, b) =
                                if per_key == 3 { (q[3 * k], q[3 * k + 1], q[3 * k + 2]) } else { (q[k], q[k], q[k]) };
                            Key { time: times[k], value: v, interp: interp_of(interp), in_tangent: a, out_tangent: b }
                        })
                        .collect();
                    node.rotation_track = Some(
                        RotationTrack::new(keys, opts.rotation, Extrapolation::Hold)
                            .map_err(|(k, m)| format!("{what}: key {k}: {m}"))?,
                    );
                }
                ReadOutputs::MorphTargetWeights(it) => {
                    let w: Vec<f64> = it.into_f32().map(f64::from).collect();
                    let Some(m) = node.morph.as_mut() else {
                        return Err(format!("{what}: animates weights of a node without morph targets"));
                    };
                    let nt = m.defaults.len();
                    if w.len() != times.len() * per_key * nt {
                        return Err(format!("{what}: {} weights for {} keys × {nt} targets", w.len(), times.len()));
                    }
                    if let Some(i) = w.iter().position(|x| !x.is_finite()) {
                        return Err(format!("{what}: key {} has a non-finite weight", i / (per_key * nt)));
                    }
                    for j in 0..nt {
                        // Per key: all in-tangents, all values, all out-tangents (CUBICSPLINE).
                        let keys = (0..times.len())
                            .map(|k| {
                                let at = |slot: usize| w[(per_key * k + slot) * nt + j];
                                let (a, v, b) =
                                    if per_key == 3 { (at(0), at(1), at(2)) } else { (at(0), at(0), at(0)) };
                                Key {
                                    time: times[k],
                                    value: v,
                                    interp: interp_of(interp),
                                    in_tangent: a,
                                    out_tangent: b,
                                }
                            })
                            .collect();
                        m.tracks[j] = Some(
                            Track::new(keys, Extrapolation::Hold).map_err(|(k, e)| format!("{what}: key {k}: {e}"))?,
                        );
                    }
                }
            }
            node.clock =
                Some(Clock { offset: opts.time_offset, speed: opts.speed, start: 0.0, end: 0.0, mode: opts.mode });
        }
        for n in &mut out.nodes {
            if let Some(c) = &mut n.clock {
                (c.start, c.end) = (start, end);
            }
        }
    }

    // --- materials ------------------------------------------------------------------------
    let mut material_index: HashMap<Option<usize>, u32> = HashMap::new();
    let mut material_for = |m: gltf::Material, out: &mut Imported| -> Result<u32, String> {
        if let Some(o) = opts.material_override {
            return Ok(o);
        }
        if let Some(&i) = material_index.get(&m.index()) {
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
            return Err(format!("material \"{label}\": baseColorFactor {bc:?} is outside 0..1"));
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
        let id = material_base + out.materials.len() as u32;
        out.materials.push(Material {
            name: format!("{}/{label}", opts.name),
            albedo,
            emission,
            emission_color: emission,
            emission_strength: 1.0,
            texture,
        });
        material_index.insert(m.index(), id);
        Ok(id)
    };

    // --- meshes on the nodes of the scene --------------------------------------------------
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    let mut in_scene = vec![scene.is_none(); gnodes.len()];
    if let Some(s) = scene {
        let mut stack: Vec<gltf::Node> = s.nodes().collect();
        while let Some(n) = stack.pop() {
            in_scene[n.index()] = true;
            stack.extend(n.children());
        }
    }
    let mut weight_fixes = (0usize, 0usize); // (rows renormalised, rows with zero sum)
    for n in gnodes.iter().filter(|n| in_scene[n.index()]) {
        let g = n.index();
        let Some(mesh) = n.mesh() else { continue };
        let skin = n.skin();
        let prims: Vec<gltf::Primitive> = mesh.primitives().collect();
        let names = target_names(&mesh);
        if !names.is_empty() {
            out.target_names.push((scene_index[g], names.clone()));
        }
        for (k, prim) in prims.iter().enumerate() {
            let what = format!("mesh {} primitive {k}", mesh.index());
            let Some(tri) = triangles(prim, &get, &what, &mut out.warnings)? else { continue };
            let (mesh_data, uvs, influences, morph) = tri;
            let material = material_for(prim.material(), &mut out)?;
            let skin_data = match (&skin, influences) {
                (Some(s), Some(inf)) => Some(skin_binding(s, inf, &get, &scene_index, &mut weight_fixes, &what)?),
                (Some(_), None) => {
                    out.warnings.push(format!(
                        "{what}: the node has a skin but the primitive has no JOINTS_0/WEIGHTS_0; drawn rigid"
                    ));
                    None
                }
                _ => None,
            };
            let morph = morph.map(|mut m| {
                m.names = names.clone();
                m
            });
            let label = if prims.len() > 1 {
                format!("{}.{}.{k}", opts.name, node_label[g])
            } else {
                format!("{}.{}", opts.name, node_label[g])
            };
            let deform = if skin_data.is_some() || morph.is_some() {
                Some(Arc::new(Deformer {
                    morph,
                    skin: skin_data.map(|mut s| {
                        s.method = opts.skinning;
                        s
                    }),
                }))
            } else {
                None
            };
            out.objects.push(Object {
                name: sanitize(&label),
                mesh: Arc::new(mesh_data),
                material,
                node: Some(scene_index[g]),
                object_to_world: glam::Mat4::IDENTITY,
                flip_normals: false,
                uvs: uvs.map(Arc::new),
                deform,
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

/// Node names as bake shows them: the glTF name, or `node<i>` when unnamed; a repeated
/// name gets `#<i>` appended.
pub fn node_labels(doc: &gltf::Document) -> Vec<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    doc.nodes()
        .map(|n| {
            let base = n.name().map(str::to_string).unwrap_or_else(|| format!("node{}", n.index()));
            let c = seen.entry(base.clone()).or_insert(0);
            *c += 1;
            if *c > 1 { format!("{base}#{}", n.index()) } else { base }
        })
        .collect()
}

/// File-name-safe object names: letters, digits, `_`, `-` and `.` are kept.
pub fn sanitize(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || "_-.".contains(c) { c } else { '_' }).collect()
}

fn interp_of(i: Interpolation) -> Interp {
    match i {
        Interpolation::Step => Interp::Step,
        Interpolation::Linear => Interp::Linear,
        Interpolation::CubicSpline => Interp::Cubic,
    }
}

fn vec3_track(times: &[f64], v: &[DVec3], interp: Interpolation, what: &str) -> Result<Track<DVec3>, String> {
    let cubic = interp == Interpolation::CubicSpline;
    let keys = (0..times.len())
        .map(|k| {
            let (a, val, b) = if cubic { (v[3 * k], v[3 * k + 1], v[3 * k + 2]) } else { (v[k], v[k], v[k]) };
            Key { time: times[k], value: val, interp: interp_of(interp), in_tangent: a, out_tangent: b }
        })
        .collect();
    Track::new(keys, Extrapolation::Hold).map_err(|(k, m)| format!("{what}: key {k}: {m}"))
}

/// Morph target names: the mesh's `extras.targetNames` (the common convention), else the
/// names of the first primitive's target POSITION accessors, else none (address by index).
fn target_names(mesh: &gltf::Mesh) -> Vec<String> {
    if let Some(extras) = mesh.extras() {
        let v: serde_json::Value = serde_json::from_str(extras.get()).unwrap_or_default();
        if let Some(a) = v.get("targetNames").and_then(|t| t.as_array()) {
            return a.iter().map(|s| s.as_str().unwrap_or_default().to_string()).collect();
        }
    }
    let Some(prim) = mesh.primitives().next() else { return Vec::new() };
    let names: Vec<Option<String>> =
        prim.morph_targets().map(|t| t.positions().and_then(|a| a.name().map(str::to_string))).collect();
    if names.iter().all(Option::is_some) { names.into_iter().flatten().collect() } else { Vec::new() }
}

type PrimitiveData = (TriMesh, Option<Vec<Vec2>>, Option<(Vec<[u16; 8]>, Vec<[f32; 8]>, usize)>, Option<MorphTargets>);

/// Reads one primitive as triangles in its POSITION order. `None` for non-triangle modes.
fn triangles<'a, 's, F>(
    prim: &'a gltf::Primitive<'a>,
    get: &F,
    what: &str,
    warnings: &mut Vec<String>,
) -> Result<Option<PrimitiveData>, String>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    use gltf::mesh::Mode;
    let reader = prim.reader(get.clone());
    let oob = |attr: &str| format!("{what}: accessor of {attr} is out of bounds");
    let n = prim.get(&gltf::Semantic::Positions).ok_or_else(|| format!("{what}: has no POSITION"))?.count();
    let positions: Vec<Vec3> = reader.read_positions().ok_or_else(|| oob("POSITION"))?.map(Vec3::from_array).collect();
    if positions.len() != n {
        return Err(oob("POSITION"));
    }
    if positions.iter().any(|p| !p.is_finite()) {
        return Err(format!("{what}: POSITION has a non-finite value"));
    }
    let check = |len: usize, attr: &str| if len == n { Ok(()) } else { Err(oob(attr)) };
    let normals: Option<Vec<Vec3>> = match reader.read_normals() {
        Some(it) => {
            let v: Vec<Vec3> = it.map(Vec3::from_array).collect();
            check(v.len(), "NORMAL")?;
            Some(v)
        }
        None => None,
    };
    let uvs: Option<Vec<Vec2>> = match reader.read_tex_coords(0) {
        Some(it) => {
            let v: Vec<Vec2> = it.into_f32().map(Vec2::from_array).collect();
            check(v.len(), "TEXCOORD_0")?;
            Some(v)
        }
        None => None,
    };
    let flat: Vec<u32> = match reader.read_indices() {
        Some(it) => {
            let v: Vec<u32> = it.into_u32().collect();
            if prim.indices().map(|a| a.count()) != Some(v.len()) {
                return Err(oob("indices"));
            }
            if let Some(bad) = v.iter().find(|&&i| i as usize >= n) {
                return Err(format!("{what}: index {bad} is out of range ({n} vertices)"));
            }
            v
        }
        None => (0..n as u32).collect(),
    };
    let indices: Vec<[u32; 3]> = match prim.mode() {
        Mode::Triangles => flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        Mode::TriangleStrip => (0..flat.len().saturating_sub(2))
            .map(|i| if i % 2 == 0 { [flat[i], flat[i + 1], flat[i + 2]] } else { [flat[i + 1], flat[i], flat[i + 2]] })
            .collect(),
        Mode::TriangleFan => (1..flat.len().saturating_sub(1)).map(|i| [flat[0], flat[i], flat[i + 1]]).collect(),
        m => {
            warnings.push(format!("{what}: {m:?} primitives are not rendered"));
            return Ok(None);
        }
    };
    // Skin influences: JOINTS_0/WEIGHTS_0 and, for up to 8, JOINTS_1/WEIGHTS_1.
    let mut influences = None;
    if let (Some(j0), Some(w0)) = (reader.read_joints(0), reader.read_weights(0)) {
        let j0: Vec<[u16; 4]> = j0.into_u16().collect();
        let w0: Vec<[f32; 4]> = w0.into_f32().collect();
        check(j0.len(), "JOINTS_0")?;
        check(w0.len(), "WEIGHTS_0")?;
        let mut js = vec![[0u16; 8]; n];
        let mut ws = vec![[0f32; 8]; n];
        for i in 0..n {
            js[i][..4].copy_from_slice(&j0[i]);
            ws[i][..4].copy_from_slice(&w0[i]);
        }
        let mut per = 4;
        if let (Some(j1), Some(w1)) = (reader.read_joints(1), reader.read_weights(1)) {
            let j1: Vec<[u16; 4]> = j1.into_u16().collect();
            let w1: Vec<[f32; 4]> = w1.into_f32().collect();
            check(j1.len(), "JOINTS_1")?;
            check(w1.len(), "WEIGHTS_1")?;
            for i in 0..n {
                js[i][4..].copy_from_slice(&j1[i]);
                ws[i][4..].copy_from_slice(&w1[i]);
            }
            per = 8;
        }
        influences = Some((js, ws, per));
    }
    let mut morph: Option<MorphTargets> = None;
    for (t, (p, nn, _)) in reader.read_morph_targets().enumerate() {
        let m = morph.get_or_insert_with(MorphTargets::default);
        let dp: Vec<Vec3> = match p {
            Some(it) => it.map(Vec3::from_array).collect(),
            None => vec![Vec3::ZERO; n],
        };
        check(dp.len(), &format!("target {t} POSITION"))?;
        if dp.iter().any(|d| !d.is_finite()) {
            return Err(format!("{what}: morph target {t} has a non-finite position delta"));
        }
        let dn: Option<Vec<Vec3>> = nn.map(|it| it.map(Vec3::from_array).collect());
        if let Some(d) = &dn {
            check(d.len(), &format!("target {t} NORMAL"))?;
        }
        m.positions.push(dp);
        m.normals.push(dn);
    }
    Ok(Some((TriMesh { positions, normals, indices }, uvs, influences, morph)))
}

fn skin_binding<'a, 's, F>(
    skin: &'a gltf::Skin<'a>,
    (js, mut ws, per): (Vec<[u16; 8]>, Vec<[f32; 8]>, usize),
    get: &F,
    scene_index: &[usize],
    fixes: &mut (usize, usize),
    what: &str,
) -> Result<Skin, String>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    let joints: Vec<usize> = skin.joints().map(|j| scene_index[j.index()]).collect();
    let n_joints = joints.len();
    let inverse_bind: Vec<DMat4> = match skin.reader(get.clone()).read_inverse_bind_matrices() {
        Some(it) => it.map(|m| DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from)))).collect(),
        None if skin.inverse_bind_matrices().is_some() => {
            return Err(format!("skin {}: inverseBindMatrices accessor is out of bounds", skin.index()));
        }
        None => vec![DMat4::IDENTITY; n_joints],
    };
    if inverse_bind.len() != n_joints || inverse_bind.iter().any(|m| !m.is_finite()) {
        return Err(format!(
            "skin {}: {} inverse bind matrices for {n_joints} joints (or a non-finite one)",
            skin.index(),
            inverse_bind.len()
        ));
    }
    for (v, (j, w)) in js.iter().zip(ws.iter_mut()).enumerate() {
        for s in 0..per {
            if !w[s].is_finite() || w[s] < 0.0 {
                return Err(format!("{what}: vertex {v} has skin weight {} (weights must be finite and ≥ 0)", w[s]));
            }
            if w[s] > 0.0 && j[s] as usize >= n_joints {
                return Err(format!("{what}: vertex {v} uses joint {} but the skin has {n_joints} joints", j[s]));
            }
        }
        let sum: f32 = w[..per].iter().sum();
        if sum <= 0.0 {
            fixes.1 += 1;
            if j[0] as usize >= n_joints {
                return Err(format!("{what}: vertex {v} uses joint {} but the skin has {n_joints} joints", j[0]));
            }
            w[0] = 1.0;
        } else {
            if (sum - 1.0).abs() > 1e-4 {
                fixes.0 += 1;
            }
            w[..per].iter_mut().for_each(|x| *x /= sum);
        }
    }
    let mut joints_flat = Vec::with_capacity(js.len() * per);
    let mut weights_flat = Vec::with_capacity(js.len() * per);
    for (j, w) in js.iter().zip(&ws) {
        for s in 0..per {
            // Unused slots may name any joint: point them at joint 0 with weight 0.
            joints_flat.push(if w[s] > 0.0 { j[s] } else { 0 });
            weights_flat.push(w[s]);
        }
    }
    Ok(Skin {
        joints,
        inverse_bind,
        bind_shape: None,
        influences: Influences { per_vertex: per, joints: joints_flat, weights: weights_flat },
        method: SkinningMethod::Linear,
    })
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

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
    let lut: Vec<f32> = (0..256).map(|i| srgb_to_linear(i as f32 / 255.0)).collect();
    let value = |i: usize, c: usize| -> f32 {
        let k = i * ch + c.min(ch.saturating_sub(1).min(2));
        if bytes == 1 {
            lut[img.pixels[k] as usize]
        } else {
            srgb_to_linear(u16::from_le_bytes([img.pixels[2 * k], img.pixels[2 * k + 1]]) as f32 / 65535.0)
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
