//! USD import (`.usda`, `.usdc`, `.usdz`) through the `openusd` crate, which parses and
//! composes the stage (sublayers, references with layer offsets, payloads, variants,
//! inherits, instanceable prims); this module reads the composed prims into bake's model:
//!
//! - the stage's `upAxis` and `metersPerUnit` become one root node that brings the stage
//!   into bake's +Y-up metres; time codes become seconds by `timeCodesPerSecond`;
//! - every Xformable prim is a node whose local transform is its `xformOpOrder` stack
//!   (`anim::xform`), each operation keyed on its own samples; `!resetXformStack!` parents
//!   the prim to the root node;
//! - meshes (`mesh.rs`), materials (`shading.rs`), cameras and UsdLux lights (`lux.rs`),
//!   point instancers (`instancer.rs`).
//!
//! Problems are located by prim path (`<file>: </World/Box.points>: ...`); a text file's
//! syntax errors by line and column (the vendored openusd's `usda::parse` adds them).

mod instancer;
mod lux;
mod mesh;
mod shading;
mod skel;
mod values;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat4, Vec3};
use openusd::usd::{Prim, Stage};

use super::SceneError;
use crate::anim::camera::CameraRig;
use crate::anim::track::Track;
use crate::anim::xform::{Axis, StackOp, XformOp};
use crate::anim::{MaterialTracks, MorphWeights, Node};
use crate::model::rig::{Deformer, MorphTargets};
use crate::model::{Light, Material, Object, TriMesh};
use values::{Problem, Sampled};

/// Whether a path names a USD file (`.usd`, `.usda`, `.usdc`, `.usdz`, any case).
pub fn is_usd(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| ["usd", "usda", "usdc", "usdz"].iter().any(|x| e.eq_ignore_ascii_case(x)))
}

/// What a USD stage holds, in bake's model (node and material indices start at the bases
/// given to [`import`]).
pub struct Imported {
    pub nodes: Vec<Node>,
    pub materials: Vec<Material>,
    /// Per material (same order), what animates it: the emission of a mesh light whose
    /// intensity, exposure or colour is time-sampled (on stage time, in seconds).
    pub material_tracks: Vec<MaterialTracks>,
    pub objects: Vec<Object>,
    pub lights: Vec<Light>,
    /// Parallel to `lights`: a point or spot light's intensity, or a distant light's
    /// irradiance, over stage time (seconds) where time-sampled.
    pub light_tracks: Vec<Option<Track<glam::DVec3>>>,
    /// The stage's first camera, its rig and film aspect (width / height).
    pub camera: Option<(CameraRig, f64)>,
    pub environment: Option<crate::model::Environment>,
    pub warnings: Vec<String>,
    /// `startTimeCode` and `endTimeCode` in seconds (0, 0 when not authored).
    pub start: f64,
    pub end: f64,
    /// `framesPerSecond`.
    pub fps: f64,
}

/// The reader's state over one stage.
pub(super) struct Reader<'s> {
    pub stage: &'s Stage,
    pub file: PathBuf,
    pub tcps: f64,
    /// Stage units to metres.
    pub meters_per_unit: f64,
    pub z_up: bool,
    pub node_base: usize,
    pub root: usize,
    pub nodes: Vec<Node>,
    pub objects: Vec<Object>,
    pub lights: Vec<Light>,
    pub camera: Option<(CameraRig, f64)>,
    pub environment: Option<crate::model::Environment>,
    pub warnings: Vec<String>,
    pub materials: shading::Materials,
    /// Animated emission of mesh lights: (material index, radiance track in seconds).
    pub emission_tracks: Vec<(u32, Track<glam::DVec3>)>,
    /// Parallel to `lights`: each one's animated intensity or irradiance.
    pub light_tracks: Vec<Option<Track<glam::DVec3>>>,
    /// Meshes already read, by prim path (prototypes placed many times are read once).
    meshes: HashMap<String, Arc<Vec<MeshPart>>>,
    pub skeletons: HashMap<String, skel::Skeleton>,
    /// Skinned meshes, bound once every skeleton is read.
    pending: Vec<skel::Pending>,
}

/// What a prim inherits from its ancestors: bound material, skeleton, animation source.
#[derive(Clone, Copy, Default)]
struct Inherited<'a> {
    material: Option<&'a str>,
    skeleton: Option<&'a str>,
    animation: Option<&'a str>,
    /// How many prims above this one (the walk recurses: see `MAX_DEPTH`).
    depth: usize,
}

/// The deepest prim hierarchy read; deeper is a malformed file rather than a stack overflow
/// (the text parser stops at 256 nested blocks; a crate file's paths are not bounded).
const MAX_DEPTH: usize = 1000;

/// One material group of a mesh, ready to place.
#[derive(Clone)]
pub(super) struct MeshPart {
    pub name: String,
    pub mesh: Arc<TriMesh>,
    pub uvs: Option<Arc<Vec<glam::Vec2>>>,
    pub tangents: Option<Arc<Vec<glam::Vec4>>>,
    pub material: u32,
    pub split_from: Option<Arc<Vec<u32>>>,
    pub morph: Option<(Arc<Deformer>, MorphWeights)>,
}

/// Imports the stage at `path`.
pub fn import(path: &Path, node_base: usize, material_base: u32) -> Result<Imported, SceneError> {
    let fail = |m: String| SceneError::whole_file(path, m);
    let name = path.to_str().ok_or_else(|| fail("the path is not valid UTF-8".into()))?;
    if !path.is_file() {
        return Err(fail("cannot read USD file: no such file".into()));
    }
    // The crate's parsers index into what they read, when opening and on every field read
    // after: everything that touches the stage runs guarded, so a file that trips one is an
    // error, not the end of the process.
    let read = crate::io::guard::guarded(|| -> Result<Imported, String> {
        let stage = Stage::open(name).map_err(|e| format!("cannot read USD: {e:#}"))?;
        let mut r = Reader::new(&stage, path, node_base, material_base);
        r.read_stage().map_err(|p| p.0)?;
        let tcps = r.tcps;
        let (start, end) = if stage.has_authored_time_code_range() {
            (stage.start_time_code() / tcps, stage.end_time_code() / tcps)
        } else {
            (0.0, 0.0)
        };
        for e in stage.composition_errors() {
            r.warnings.push(format!("composition: {e}"));
        }
        let materials = r.materials.finish();
        let mut material_tracks: Vec<MaterialTracks> = materials.iter().map(|_| MaterialTracks::default()).collect();
        for (m, track) in r.emission_tracks {
            material_tracks[(m - material_base) as usize].emission = Some(track);
        }
        Ok(Imported {
            nodes: r.nodes,
            materials,
            material_tracks,
            objects: r.objects,
            lights: r.lights,
            light_tracks: r.light_tracks,
            camera: r.camera,
            environment: r.environment,
            warnings: r.warnings,
            start,
            end,
            fps: stage.frames_per_second(),
        })
    });
    match read {
        Ok(imported) => imported.map_err(fail),
        Err(why) => Err(fail(format!("cannot read USD: the file is malformed (the reader gave up: {why})"))),
    }
}

fn type_of(prim: &Prim) -> String {
    prim.type_name().ok().flatten().map(|t| t.as_str().to_string()).unwrap_or_default()
}

/// Prim types that carry no transform of their own and place nothing.
const NOT_XFORMABLE: &[&str] =
    &["", "Scope", "Material", "Shader", "NodeGraph", "GeomSubset", "BlendShape", "SkelAnimation"];

impl<'s> Reader<'s> {
    fn new(stage: &'s Stage, file: &Path, node_base: usize, material_base: u32) -> Reader<'s> {
        let tcps = stage.time_codes_per_second();
        let meta = |k: &str| stage.stage_metadata(k).ok().flatten();
        let meters_per_unit =
            meta("metersPerUnit").and_then(|v| values::f64_of(&v)).filter(|m| *m > 0.0).unwrap_or(0.01);
        let z_up = meta("upAxis").and_then(|v| values::token_of(&v)).is_some_and(|a| a == "Z");
        // The stage in bake's frame: metres, and for a Z-up stage (x, y, z) → (x, z, -y).
        let axes = if z_up { DMat4::from_rotation_x(-std::f64::consts::FRAC_PI_2) } else { DMat4::IDENTITY };
        let mut root = Node::new(format!("usd:{}", file.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default()));
        root.matrix = Some(DMat4::from_scale(glam::DVec3::splat(meters_per_unit)) * axes);
        Reader {
            stage,
            file: file.to_path_buf(),
            tcps,
            meters_per_unit,
            z_up,
            node_base,
            root: node_base,
            nodes: vec![root],
            objects: Vec::new(),
            lights: Vec::new(),
            camera: None,
            environment: None,
            warnings: Vec::new(),
            materials: shading::Materials::new(file, material_base),
            emission_tracks: Vec::new(),
            light_tracks: Vec::new(),
            meshes: HashMap::new(),
            skeletons: HashMap::new(),
            pending: Vec::new(),
        }
    }

    fn read_stage(&mut self) -> Result<(), Problem> {
        let top = self.stage.prim("/");
        for child in top.children().map_err(|e| Problem::unreadable("/", &format_args!("{e:#}")))? {
            self.walk(&child, self.root, Inherited::default())?;
        }
        let pending = std::mem::take(&mut self.pending);
        skel::bind_all(self, pending)
    }

    /// Whether traversal goes into `prim`, a child of a drawn prim (or of the root): active,
    /// defined (`def`: an `over` defines nothing, a `class` is abstract), not invisible. The
    /// ancestors passed the same test on the way down, so only the prim's own fields are
    /// asked (openusd's `is_active`/`is_defined`/`is_abstract` ask every ancestor again). A
    /// visibility or purpose of the wrong type counts as unauthored, as usd-core reads it.
    fn drawn(&self, prim: &Prim) -> Result<bool, Problem> {
        let unreadable = |e: &dyn std::fmt::Display| Problem::unreadable(prim.path(), &format_args!("{e:#}"));
        let active = prim.active().map_err(|e| unreadable(&e))?.unwrap_or(true);
        let def = prim.specifier().map_err(|e| unreadable(&e))? == Some(openusd::sdf::Specifier::Def);
        if !(active && def) {
            return Ok(false);
        }
        let vis = values::lenient(values::first(&prim.attribute("visibility"), self.tcps, "token", values::token_of))?;
        let purpose = values::lenient(values::uniform(&prim.attribute("purpose"), "token", values::token_of))?;
        Ok(vis.as_deref() != Some("invisible") && !matches!(purpose.as_deref(), Some("guide") | Some("proxy")))
    }

    /// Reads `prim` and its subtree under node `parent` (a scene index); `binding` is the
    /// material bound on an ancestor.
    fn walk(&mut self, prim: &Prim, parent: usize, inherited: Inherited) -> Result<(), Problem> {
        if !self.drawn(prim)? {
            return Ok(());
        }
        let ty = type_of(prim);
        let rel = |name: &str| values::first_target(prim, name);
        let (own, own_skel, own_anim) = (rel("material:binding")?, rel("skel:skeleton")?, rel("skel:animationSource")?);
        if inherited.depth >= MAX_DEPTH {
            return Err(Problem::prim(prim, format!("prims nested deeper than {MAX_DEPTH}")));
        }
        let inherited = Inherited {
            material: own.as_deref().or(inherited.material),
            skeleton: own_skel.as_deref().or(inherited.skeleton),
            animation: own_anim.as_deref().or(inherited.animation),
            depth: inherited.depth + 1,
        };
        let binding = inherited.material;
        if matches!(ty.as_str(), "Material" | "Shader" | "NodeGraph" | "GeomSubset" | "BlendShape" | "SkelAnimation") {
            return Ok(());
        }
        let node = if NOT_XFORMABLE.contains(&ty.as_str()) { parent } else { self.node_for(prim, parent)? };
        match ty.as_str() {
            "Mesh" => {
                let first = self.objects.len();
                self.place_mesh(prim, node, binding)?;
                let joint_indices = prim.attribute("primvars:skel:jointIndices");
                let skinned = joint_indices
                    .get::<openusd::sdf::Value>()
                    .map_err(|e| Problem::unreadable(joint_indices.path(), &format_args!("{e:#}")))?
                    .is_some();
                if let (Some(skeleton), true, true) = (inherited.skeleton, skinned, self.objects.len() > first) {
                    self.pending.push(skel::Pending {
                        objects: first..self.objects.len(),
                        mesh: prim.path().to_string(),
                        node,
                        skeleton: skeleton.to_string(),
                    });
                }
            }
            "Skeleton" => skel::skeleton(self, prim, node, inherited.animation)?,
            "Camera" if self.camera.is_none() => self.camera = Some(lux::camera(self, prim, node)?),
            "PointInstancer" => {
                instancer::read(self, prim, node, binding)?;
                return Ok(()); // prototypes are placed by the instancer only
            }
            t if lux::is_light(t) => lux::light(self, prim, node, t)?,
            "Sphere" | "Cube" => self.place_implicit(prim, node, binding, &ty)?,
            "Cylinder" | "Cone" | "Capsule" | "Plane" => {
                self.warnings.push(format!("<{}>: implicit {ty} prims are not imported yet", prim.path()));
            }
            "BasisCurves" | "NurbsCurves" | "Points" | "NurbsPatch" | "Volume" => {
                self.warnings.push(format!("<{}>: {ty} prims are not rendered", prim.path()));
            }
            _ => {}
        }
        for child in prim.children().map_err(|e| Problem::prim(prim, format!("{e:#}")))? {
            self.walk(&child, node, inherited)?;
        }
        Ok(())
    }

    /// A node for `prim` under `parent`, its local transform the prim's xformOp stack.
    pub fn node_for(&mut self, prim: &Prim, parent: usize) -> Result<usize, Problem> {
        let (stack, reset) = self.xform_stack(prim)?;
        let mut node = Node::new(prim.path().to_string());
        node.parent = Some(if reset { self.root } else { parent });
        node.stack = Some(stack);
        self.nodes.push(node);
        Ok(self.node_base + self.nodes.len() - 1)
    }

    /// The prim's `xformOpOrder` as an operation stack, and whether it resets the stack.
    pub fn xform_stack(&mut self, prim: &Prim) -> Result<(Vec<StackOp>, bool), Problem> {
        let order = values::uniform(&prim.attribute("xformOpOrder"), "token[]", values::tokens_of)?.unwrap_or_default();
        let mut stack = Vec::new();
        let mut reset = false;
        for (i, entry) in order.iter().enumerate() {
            if entry == "!resetXformStack!" {
                if i == 0 {
                    reset = true;
                } else {
                    self.warnings
                        .push(format!("<{}>: !resetXformStack! not first in xformOpOrder; ignored", prim.path()));
                }
                continue;
            }
            let (inverse, name) = match entry.strip_prefix("!invert!") {
                Some(n) => (true, n),
                None => (false, entry.as_str()),
            };
            let attr = prim.attribute(name);
            let kind = name.strip_prefix("xformOp:").map(|k| k.split(':').next().unwrap_or(k)).unwrap_or("");
            let t = self.tcps;
            let missing = || Problem::at(&attr, "listed in xformOpOrder but not authored");
            let op = match kind {
                "translate" | "scale" => {
                    let s = values::read(&attr, t, "a 3-vector", values::dvec3_of)?;
                    let Some(s) = s else {
                        self.warnings.push(missing().0);
                        continue;
                    };
                    if kind == "translate" { XformOp::Translate(s.track()) } else { XformOp::Scale(s.track()) }
                }
                "rotateX" | "rotateY" | "rotateZ" => {
                    let Some(s) = values::read(&attr, t, "an angle", values::f64_of)? else {
                        self.warnings.push(missing().0);
                        continue;
                    };
                    let axis = match kind {
                        "rotateX" => Axis::X,
                        "rotateY" => Axis::Y,
                        _ => Axis::Z,
                    };
                    XformOp::Rotate(axis, s.track())
                }
                k if k.len() == 9 && k.starts_with("rotate") => {
                    let axes: Option<Vec<Axis>> = k[6..]
                        .chars()
                        .map(|c| match c {
                            'X' => Some(Axis::X),
                            'Y' => Some(Axis::Y),
                            'Z' => Some(Axis::Z),
                            _ => None,
                        })
                        .collect();
                    let Some(axes) = axes.filter(|a| a[0] != a[1] && a[1] != a[2] && a[0] != a[2]) else {
                        return Err(Problem::at(&attr, format!("unknown transform operation `{kind}`")));
                    };
                    let Some(s) = values::read(&attr, t, "three angles", values::dvec3_of)? else {
                        self.warnings.push(missing().0);
                        continue;
                    };
                    XformOp::Euler([axes[0], axes[1], axes[2]], s.track())
                }
                "orient" => {
                    let Some(s) = values::read(&attr, t, "a quaternion", values::quat_of)? else {
                        self.warnings.push(missing().0);
                        continue;
                    };
                    XformOp::Orient(s.rotation_track(&attr)?)
                }
                "transform" => {
                    let Some(s) = values::read(&attr, t, "matrix4d", values::matrix_of)? else {
                        self.warnings.push(missing().0);
                        continue;
                    };
                    XformOp::Transform(s.track())
                }
                _ => return Err(Problem::at(&attr, format!("unknown transform operation `{entry}`"))),
            };
            stack.push(StackOp { op, inverse });
        }
        Ok((stack, reset))
    }

    /// The mesh at `prim`, read once and kept by path.
    pub fn mesh_parts(&mut self, prim: &Prim, binding: Option<&str>) -> Result<Option<Arc<Vec<MeshPart>>>, Problem> {
        let key = format!("{}|{}", prim.path(), binding.unwrap_or(""));
        if let Some(p) = self.meshes.get(&key) {
            return Ok(Some(p.clone()));
        }
        let uv_names = binding.map(|b| self.materials.uv_names(self.stage, b, self.tcps)).unwrap_or_default();
        let data = match mesh::read(prim, self.tcps, &uv_names) {
            Ok(d) => d,
            // A broken mesh is skipped, the rest of the stage still loads; a corrupt file is
            // an error.
            Err(p) if p.1 == values::Unreadable(false) => {
                self.warnings.push(format!("{} (mesh skipped)", p.0));
                return Ok(None);
            }
            Err(p) => return Err(p),
        };
        self.warnings.extend(data.warnings.iter().cloned());
        let split_from = (!data.split_from.is_empty()).then(|| Arc::new(data.split_from.clone()));
        let uvs = data.uvs.map(Arc::new);
        let morph = data.point_samples.as_ref().map(|(s, ns)| point_morph(&data.positions, s, ns.as_deref()));
        let mut parts = Vec::new();
        let multi = data.groups.len() > 1;
        for (group, indices) in data.groups {
            let (suffix, bound) = match &group {
                None => (None, binding.map(str::to_string)),
                Some((path, targets)) => (
                    Some(path.rsplit('/').next().unwrap_or("").to_string()),
                    targets.first().cloned().or(binding.map(str::to_string)),
                ),
            };
            let material = match (bound.as_deref(), self.display_color(prim)) {
                (None, Some(c)) => self.materials.display(c, data.double_sided),
                (b, _) => self.materials.index(self.stage, b, data.double_sided, self.tcps, &mut self.warnings),
            };
            let tri = TriMesh { positions: data.positions.clone(), normals: data.normals.clone(), indices };
            let tangents = match (&uvs, self.materials.has_normal_map(material)) {
                (Some(uv), true) => super::tangents::generate(&tri, uv).map(Arc::new),
                _ => None,
            };
            let base = super::gltf::sanitize(prim.path().to_string().trim_start_matches('/'));
            // The first group keeps the mesh's name; other subsets add theirs.
            let name = match (suffix, multi && !parts.is_empty()) {
                (Some(s), true) => format!("{base}.{}", super::gltf::sanitize(&s)),
                (None, true) => format!("{base}.mesh"),
                _ => base,
            };
            parts.push(MeshPart {
                name,
                mesh: Arc::new(tri),
                uvs: uvs.clone(),
                tangents,
                material,
                split_from: split_from.clone(),
                morph: morph.clone(),
            });
        }
        let parts = Arc::new(parts);
        self.meshes.insert(key, parts.clone());
        Ok(Some(parts))
    }

    /// A constant `displayColor`, if the prim has one.
    fn display_color(&self, prim: &Prim) -> Option<Vec3> {
        let c = values::first(&prim.attribute("primvars:displayColor"), self.tcps, "color3f[]", values::vec3s_of)
            .ok()??;
        c.first().copied()
    }

    fn place_implicit(&mut self, prim: &Prim, node: usize, binding: Option<&str>, ty: &str) -> Result<(), Problem> {
        let Some(mesh) = lux::implicit(self, prim, ty)? else { return Ok(()) };
        let material = match (binding, self.display_color(prim)) {
            (None, Some(c)) => self.materials.display(c, false),
            (b, _) => self.materials.index(self.stage, b, false, self.tcps, &mut self.warnings),
        };
        let part = MeshPart::rigid(&prim.path().to_string(), mesh, material);
        self.objects.push(part.object(node, DMat4::IDENTITY));
        Ok(())
    }

    fn place_mesh(&mut self, prim: &Prim, node: usize, binding: Option<&str>) -> Result<(), Problem> {
        let Some(parts) = self.mesh_parts(prim, binding)? else { return Ok(()) };
        for p in parts.iter() {
            let mut o = p.object(node, DMat4::IDENTITY);
            if let Some((_, w)) = &p.morph {
                let n = node - self.node_base;
                self.nodes[n].morph = Some(w.clone());
            }
            o.name = p.name.clone();
            self.objects.push(o);
        }
        Ok(())
    }
}

impl MeshPart {
    /// A mesh with no texture coordinates or deformation (implicit prims, area lights),
    /// named after its prim path.
    pub fn rigid(path: &str, mesh: TriMesh, material: u32) -> MeshPart {
        MeshPart {
            name: super::gltf::sanitize(path.trim_start_matches('/')),
            mesh: Arc::new(mesh),
            uvs: None,
            tangents: None,
            material,
            split_from: None,
            morph: None,
        }
    }

    pub fn object(&self, node: usize, object_to_world: DMat4) -> Object {
        Object {
            name: self.name.clone(),
            mesh: self.mesh.clone(),
            material: self.material,
            node: Some(node),
            object_to_world: object_to_world.as_mat4(),
            flip_normals: false,
            uvs: self.uvs.clone(),
            uvs1: None,
            tangents: self.tangents.clone(),
            deform: self.morph.as_ref().map(|(d, _)| d.clone()),
            align: None,
            split_from: self.split_from.clone(),
        }
    }
}

/// Time-sampled points as blend shapes: target k is sample k's offset from sample 0, its
/// weight a tent that is 1 at sample k and 0 at its neighbours, so the blend is exactly the
/// linear interpolation between samples that USD does.
fn point_morph(base: &[Vec3], s: &Sampled<Vec<Vec3>>, normals: Option<&[Vec<Vec3>]>) -> (Arc<Deformer>, MorphWeights) {
    let p0 = &s.samples[0].1;
    let n = s.samples.len();
    let mut positions = Vec::new();
    let mut tracks = Vec::new();
    for k in 1..n {
        positions.push(s.samples[k].1.iter().zip(p0).map(|(a, b)| *a - *b).collect::<Vec<_>>());
        let t = |i: usize| s.samples[i].0;
        let mut keys = vec![(t(k - 1), 0.0), (t(k), 1.0)];
        if k + 1 < n {
            keys.push((t(k + 1), 0.0));
        }
        tracks.push(Some(values::linear_track(keys).expect("sample times increase")));
    }
    debug_assert_eq!(base.len(), p0.len());
    let normals = match normals {
        Some(ns) => (1..n).map(|k| Some(ns[k].iter().zip(&ns[0]).map(|(a, b)| *a - *b).collect())).collect(),
        None => vec![None; positions.len()],
    };
    let weights = MorphWeights { defaults: vec![0.0; tracks.len()], tracks, scene_tracks: Vec::new() };
    (Arc::new(Deformer { morph: Some(MorphTargets { positions, normals }), skin: None }), weights)
}
