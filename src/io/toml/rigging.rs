//! Loading the rigged parts of a scene: `[[gltf]]` instances (through `gltf.rs`), `[[rig]]`
//! skeletons with automatic weights over OBJ meshes, and `[[ik]]` chains. Errors are located
//! in the scene file like every other scene error.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use glam::{DMat4, DVec3, Vec3};

use super::doc::{Ctx, Seg};
use super::schema::*;
use crate::anim::{Extrapolation, MaterialTracks, Node, RotationMode, world_from_local};
use crate::io::error::SceneError;
use crate::io::gltf::{ClipChoice, InstanceOptions, sanitize};
use crate::model::rig::{Deformer, IkChain, IkSolver, IkTarget, Skin, SkinningMethod};
use crate::model::{Material, Object};
use Seg::{I, K};

fn skinning(s: Option<SkinningSpec>) -> SkinningMethod {
    match s {
        Some(SkinningSpec::DualQuaternion) => SkinningMethod::DualQuaternion,
        _ => SkinningMethod::Linear,
    }
}

/// The scene being assembled, as far as instances extend it.
pub(super) struct Parts<'a> {
    pub nodes: &'a mut Vec<Node>,
    pub node_by_name: &'a mut HashMap<String, usize>,
    pub materials: &'a mut Vec<Material>,
    pub material_tracks: &'a mut Vec<MaterialTracks>,
    pub material_by_name: &'a HashMap<String, u32>,
    pub objects: &'a mut Vec<Object>,
    pub lights: &'a mut Vec<crate::model::Light>,
    /// Parallel to `lights`: each one's animated intensity or irradiance.
    pub light_tracks: &'a mut Vec<Option<crate::anim::track::Track<glam::DVec3>>>,
}

/// Where a file instance (`[[gltf]]`, `[[usd]]`) goes, checked: its file, unique name,
/// timing, placement, parent node and material override.
pub(super) struct Placement {
    pub full: std::path::PathBuf,
    pub name: String,
    pub transform: DMat4,
    pub parent: Option<usize>,
    pub material_override: Option<u32>,
}

/// The keys every file instance table shares, as written.
pub(super) struct PlacementSpec<'a> {
    /// The table (`"gltf"`, `"usd"`) and the kind of file, for messages.
    pub table: &'static str,
    pub what: &'static str,
    pub file: &'a str,
    pub name: Option<&'a str>,
    pub transform: &'a TransformSpec,
    pub node: Option<&'a str>,
    pub material: Option<&'a str>,
    pub time_offset: f64,
    pub speed: f64,
}

pub(super) fn placement(
    ctx: &Ctx,
    dir: &Path,
    i: usize,
    s: &PlacementSpec,
    parts: &Parts,
    names: &mut std::collections::HashSet<String>,
) -> Result<Placement, SceneError> {
    let p = |k: &'static str| vec![K(s.table), I(i), K(k)];
    let full = dir.join(s.file);
    if !full.is_file() {
        return Err(ctx.err(
            &p("file"),
            format!("{} file not found: {} (paths are relative to the scene file)", s.what, full.display()),
        ));
    }
    let name = sanitize(&s.name.map(str::to_string).unwrap_or_else(|| {
        full.file_stem().map(|f| f.to_string_lossy().into_owned()).unwrap_or_else(|| format!("{}{i}", s.table))
    }));
    if !names.insert(name.clone()) {
        return Err(ctx.err(&p("name"), format!("two {} instances are named \"{name}\"; give each a `name`", s.what)));
    }
    ctx.finite(&p("time_offset"), &[s.time_offset])?;
    ctx.finite(&p("speed"), &[s.speed])?;
    let transform = super::transform::transform_matrix(ctx, &p("transform"), s.transform)?;
    let parent = match s.node {
        Some(n) => Some(super::animation::node_ref(ctx, &p("node"), n, parts.node_by_name)?),
        None => None,
    };
    let material_override = match s.material {
        Some(m) => Some(*parts.material_by_name.get(m).ok_or_else(|| {
            ctx.err(&p("material"), format!("unknown material \"{m}\" (see the [[material]] tables)"))
        })?),
        None => None,
    };
    Ok(Placement { full, name, transform, parent, material_override })
}

pub(super) fn gltf_instances(
    ctx: &Ctx,
    dir: &Path,
    specs: &[GltfSpec],
    fps: f64,
    parts: &mut Parts,
) -> Result<Vec<String>, SceneError> {
    let mut warnings = Vec::new();
    let mut names = std::collections::HashSet::new();
    for (i, g) in specs.iter().enumerate() {
        let p = |k: &'static str| vec![K("gltf"), I(i), K(k)];
        let spec = PlacementSpec {
            table: "gltf",
            what: "glTF",
            file: &g.file,
            name: g.name.as_deref(),
            transform: &g.transform,
            node: g.node.as_deref(),
            material: g.material.as_deref(),
            time_offset: g.time_offset,
            speed: g.speed,
        };
        let Placement { full, name, transform, parent, material_override } =
            placement(ctx, dir, i, &spec, parts, &mut names)?;
        let clip = match &g.animation {
            None | Some(toml::Value::Boolean(true)) => ClipChoice::First,
            Some(toml::Value::Boolean(false)) => ClipChoice::None,
            Some(toml::Value::String(s)) => ClipChoice::Name(s.clone()),
            Some(toml::Value::Integer(n)) if *n >= 0 => ClipChoice::Index(*n as usize),
            Some(v) => {
                return Err(
                    ctx.err(&p("animation"), format!("expected an animation name, an index ≥ 0, or false; found {v}"))
                );
            }
        };
        let opts = InstanceOptions {
            name: name.clone(),
            transform,
            parent,
            clip,
            time_offset: g.time_offset,
            speed: g.speed,
            mode: g.loop_mode.map_or(Extrapolation::Hold, Into::into),
            rotation: match g.rotation_interpolation {
                Some(RotationInterpSpec::Nlerp) => RotationMode::Nlerp,
                Some(RotationInterpSpec::Squad) => {
                    return Err(ctx.err(
                        &p("rotation_interpolation"),
                        "glTF LINEAR rotations are \"slerp\" (the spec) or \"nlerp\" (as Blender)",
                    ));
                }
                _ => RotationMode::Slerp,
            },
            skinning: skinning(g.skinning),
            material_override,
            multiscatter: g.multiscatter,
        };
        let node_base = parts.nodes.len();
        let imp = crate::io::gltf::import(&full, &opts, node_base, parts.materials.len() as u32)
            .map_err(|e| ctx.err(&p("file"), format!("{}: {e}", full.display())))?;
        warnings.extend(imp.warnings.iter().map(|w| format!("{}: {w}", full.display())));
        for (k, n) in imp.nodes.iter().enumerate() {
            if parts.node_by_name.insert(n.name.clone(), node_base + k).is_some() {
                return Err(ctx.err(&p("name"), format!("node name \"{}\" is used twice", n.name)));
            }
        }
        parts.nodes.extend(imp.nodes);
        parts.material_tracks.extend(imp.materials.iter().map(|_| MaterialTracks::default()));
        parts.materials.extend(imp.materials);
        parts.objects.extend(imp.objects);
        parts.light_tracks.extend(imp.lights.iter().map(|_| None));
        parts.lights.extend(imp.lights);
        // Scene-file weight tracks: `weight:<target>` on every mesh node with that target.
        for (j, tr) in g.tracks.iter().enumerate() {
            let base = [K("gltf"), I(i), K("track"), I(j)];
            let owner = format!("glTF instance \"{name}\"");
            let Some(target) = tr.property.strip_prefix("weight:") else {
                return Err(ctx.err(
                    &[K("gltf"), I(i), K("track"), I(j), K("property")],
                    format!("{owner}: expected `property = \"weight:<morph target name or index>\"`"),
                ));
            };
            let track = super::animation::scalar_track(ctx, &base, &owner, tr, fps)?;
            let mut hit = false;
            for (node, tnames) in &imp.target_names {
                let idx = tnames.iter().position(|t| t == target).or_else(|| target.parse::<usize>().ok());
                if let (Some(idx), Some(m)) = (idx, parts.nodes[*node].morph.as_mut())
                    && idx < m.scene_tracks.len()
                {
                    m.scene_tracks[idx] = Some(track.clone());
                    hit = true;
                }
            }
            if !hit {
                // Meshes without targetNames are addressed by index.
                for n in parts.nodes[node_base..].iter_mut() {
                    if let (Ok(idx), Some(m)) = (target.parse::<usize>(), n.morph.as_mut())
                        && idx < m.scene_tracks.len()
                    {
                        m.scene_tracks[idx] = Some(track.clone());
                        hit = true;
                    }
                }
            }
            if !hit {
                let all: Vec<String> = imp.target_names.iter().flat_map(|(_, t)| t.clone()).collect();
                return Err(ctx.err(
                    &[K("gltf"), I(i), K("track"), I(j), K("property")],
                    format!("{owner}: no morph target \"{target}\" (targets: {})", all.join(", ")),
                ));
            }
        }
    }
    Ok(warnings)
}

/// Rest-pose world transforms (untracked TRS) of all nodes.
fn rest_worlds(nodes: &[Node]) -> Vec<DMat4> {
    let local: Vec<DMat4> = nodes
        .iter()
        .map(|n| n.matrix.unwrap_or_else(|| DMat4::from_scale_rotation_translation(n.scale, n.rotation, n.translation)))
        .collect();
    world_from_local(nodes, &local)
}

fn chain_nodes(
    ctx: &Ctx,
    at: &[Seg],
    names: &[String],
    nodes: &[Node],
    by_name: &HashMap<String, usize>,
) -> Result<Vec<usize>, SceneError> {
    if names.len() < 2 {
        return Err(ctx.err(at, "expected at least 2 joints (node names, root first)"));
    }
    let mut out = Vec::with_capacity(names.len());
    for (k, n) in names.iter().enumerate() {
        let mut p = at.to_vec();
        p.push(I(k));
        let idx = super::animation::node_ref(ctx, &p, n, by_name)?;
        if let Some(&prev) = out.last()
            && nodes[idx].parent != Some(prev)
        {
            return Err(
                ctx.err(&p, format!("joint \"{n}\" must be a child of the joint before it, \"{}\"", names[k - 1]))
            );
        }
        out.push(idx);
    }
    Ok(out)
}

pub(super) fn rigs(
    ctx: &Ctx,
    specs: &[RigSpec],
    nodes: &[Node],
    by_name: &HashMap<String, usize>,
    objects: &mut [Object],
) -> Result<(), SceneError> {
    let rest = rest_worlds(nodes);
    for (i, r) in specs.iter().enumerate() {
        let p = |k: &'static str| vec![K("rig"), I(i), K(k)];
        let joints = chain_nodes(ctx, &p("joints"), &r.joints, nodes, by_name)?;
        let Some(obj) = objects.iter_mut().find(|o| o.name == r.mesh) else {
            let names: Vec<&str> = objects.iter().map(|o| o.name.as_str()).collect();
            return Err(ctx.err(&p("mesh"), format!("unknown mesh \"{}\" (meshes: {})", r.mesh, names.join(", "))));
        };
        if obj.node.is_some() || obj.deform.is_some() {
            return Err(ctx.err(&p("mesh"), format!("mesh \"{}\" is already on a node or rigged", r.mesh)));
        }
        if !(r.falloff.is_finite() && (0.0..=16.0).contains(&r.falloff)) {
            return Err(ctx.err(&p("falloff"), format!("expected 0..16, found {}", r.falloff)));
        }
        let bind = obj.object_to_world;
        let world_pos: Vec<Vec3> = obj.mesh.positions.iter().map(|&v| bind.transform_point3(v)).collect();
        let pos = |j: usize| rest[j].w_axis.truncate().as_vec3();
        let segments: Vec<(Vec3, Vec3)> = joints.windows(2).map(|w| (pos(w[0]), pos(w[1]))).collect();
        let influences = crate::rig::weights::from_segments(&world_pos, &segments, r.falloff as f32);
        let bones = &joints[..joints.len() - 1];
        obj.deform = Some(Arc::new(Deformer {
            morph: None,
            skin: Some(Skin {
                joints: bones.to_vec(),
                inverse_bind: bones.iter().map(|&j| rest[j].inverse()).collect(),
                bind_shape: Some(bind),
                influences,
                method: skinning(r.skinning),
            }),
        }));
    }
    Ok(())
}

pub(super) fn ik_chains(
    ctx: &Ctx,
    specs: &[IkSpec],
    nodes: &[Node],
    by_name: &HashMap<String, usize>,
) -> Result<Vec<IkChain>, SceneError> {
    let mut out = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let p = |k: &'static str| vec![K("ik"), I(i), K(k)];
        let joints = chain_nodes(ctx, &p("chain"), &s.chain, nodes, by_name)?;
        let point = |v: Option<[f64; 3]>, node: &Option<String>, key: &'static str, nkey: &'static str| match (v, node)
        {
            (Some(_), Some(_)) => Err(ctx.err(&p(nkey), format!("give `{key}` or `{nkey}`, not both"))),
            (Some(v), None) => {
                ctx.finite(&p(key), &v)?;
                Ok(Some(IkTarget::Point(DVec3::from(v))))
            }
            (None, Some(n)) => Ok(Some(IkTarget::Node(super::animation::node_ref(ctx, &p(nkey), n, by_name)?))),
            (None, None) => Ok(None),
        };
        let target = point(s.target, &s.target_node, "target", "target_node")?
            .ok_or_else(|| ctx.err(&[K("ik"), I(i)], "expected `target = [x, y, z]` or `target_node = \"name\"`"))?;
        let pole = point(s.pole, &s.pole_node, "pole", "pole_node")?;
        let solver = match s.solver {
            Some(IkSolverSpec::TwoBone) => {
                if joints.len() != 3 {
                    return Err(ctx.err(
                        &p("solver"),
                        format!("two-bone IK needs a chain of 3 joints (root, elbow, end), found {}", joints.len()),
                    ));
                }
                IkSolver::TwoBone
            }
            Some(IkSolverSpec::Dls) => IkSolver::Dls,
            Some(IkSolverSpec::Transpose) => IkSolver::Transpose,
            None if joints.len() == 3 => IkSolver::TwoBone,
            None => IkSolver::Dls,
        };
        if s.iterations == 0 || s.iterations > 100_000 {
            return Err(ctx.err(&p("iterations"), format!("expected 1..=100000, found {}", s.iterations)));
        }
        if !(s.tolerance.is_finite() && s.tolerance > 0.0) {
            return Err(ctx.err(&p("tolerance"), format!("expected a positive number, found {}", s.tolerance)));
        }
        ctx.non_negative(&p("damping"), &[s.damping])?;
        let limits = match &s.limits {
            None => vec![None; joints.len() - 1],
            Some(l) => {
                if l.len() != joints.len() - 1 {
                    return Err(ctx.err(
                        &p("limits"),
                        format!(
                            "expected {} angles (one per joint but the end effector), found {}",
                            joints.len() - 1,
                            l.len()
                        ),
                    ));
                }
                ctx.non_negative(&p("limits"), l)?;
                l.iter().map(|d| Some(d.to_radians())).collect()
            }
        };
        out.push(IkChain {
            name: s.name.clone().unwrap_or_else(|| format!("ik{i}")),
            joints,
            target,
            pole,
            solver,
            iterations: s.iterations,
            tolerance: s.tolerance,
            damping: s.damping,
            limits,
        });
    }
    Ok(out)
}
