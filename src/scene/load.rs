//! Parse and validate a scene file. Every error names the file, line and column.
//!
//! Two passes over the text: `toml::de::DeTable` keeps the span of every key and value
//! (used to locate validation errors), and serde fills the typed `schema` structs (whose
//! own errors already carry spans). Validation then checks ranges and cross-references
//! and turns the schema into the plain [`Scene`].

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat4, DQuat, DVec3, Vec3};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::error::{SceneError, closest_key, explain_serde_message};
use super::schema::*;
use super::{Material, Object, OutputSettings, RenderSettings, Scene, TriMesh, obj, shapes};

/// A step in a key path: a table key or an array index.
#[derive(Clone, Copy, Debug)]
pub enum Seg<'a> {
    K(&'a str),
    I(usize),
}
use Seg::{I, K};

/// Finds the span of the value at `path` (falling back to the nearest existing parent).
fn locate(doc: &Spanned<DeTable<'_>>, path: &[Seg]) -> Option<Range<usize>> {
    let mut span = None;
    let mut table: Option<&DeTable> = Some(doc.get_ref());
    let mut array: Option<&[Spanned<DeValue>]> = None;
    for seg in path {
        let value: &Spanned<DeValue> = match (seg, table, array) {
            (K(k), Some(t), _) => match t.iter().find(|(key, _)| key.get_ref() == k) {
                Some((_, v)) => v,
                None => return span,
            },
            (I(i), _, Some(a)) => match a.get(*i) {
                Some(v) => v,
                None => return span,
            },
            _ => return span,
        };
        span = Some(value.span());
        table = None;
        array = None;
        match value.get_ref() {
            DeValue::Table(t) => table = Some(t),
            DeValue::Array(a) => array = Some(a.as_ref()),
            _ => {}
        }
    }
    span
}

/// Context for validation: the file, its text and its span index.
pub(super) struct Ctx<'a> {
    file: &'a Path,
    text: &'a str,
    doc: &'a Spanned<DeTable<'a>>,
}

impl Ctx<'_> {
    pub(super) fn err(&self, path: &[Seg], msg: impl Into<String>) -> SceneError {
        let key: Vec<String> = path
            .iter()
            .map(|s| match s {
                K(k) => k.to_string(),
                I(i) => format!("[{i}]"),
            })
            .collect();
        let key = key.join(".").replace(".[", "[");
        SceneError::at(self.file, self.text, locate(self.doc, path), format!("{key}: {}", msg.into()))
    }

    pub(super) fn finite(&self, path: &[Seg], v: &[f64]) -> Result<(), SceneError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(self.err(path, format!("expected finite numbers, found {v:?}")))
        }
    }

    pub(super) fn non_negative(&self, path: &[Seg], v: &[f64]) -> Result<(), SceneError> {
        self.finite(path, v)?;
        if v.iter().all(|x| *x >= 0.0) {
            Ok(())
        } else {
            Err(self.err(path, format!("expected values >= 0, found {v:?}")))
        }
    }
}

/// Reads and validates the scene at `path`.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SceneError::whole_file(path, format!("cannot read scene file: {e}")))?;
    load_scene_str(path, &text)
}

/// Validates scene text as if read from `path` (relative paths resolve against its folder).
pub fn load_scene_str(path: &Path, text: &str) -> Result<Scene, SceneError> {
    let doc = DeTable::parse(text)
        .map_err(|e| SceneError::at(path, text, e.span(), format!("invalid TOML: {}", e.message().trim())))?;
    // Unknown top-level tables, with a suggestion (serde's message lists them too, but the
    // span is better here: it points at the key).
    for (key, _) in doc.get_ref().iter() {
        let k: &str = key.get_ref();
        if !TOP_LEVEL_KEYS.contains(&k) {
            let hint = closest_key(k, TOP_LEVEL_KEYS).map(|s| format!("; did you mean `{s}`?")).unwrap_or_default();
            return Err(SceneError::at(
                path,
                text,
                Some(key.span()),
                format!("unknown table `{k}`{hint} (valid: {})", TOP_LEVEL_KEYS.join(", ")),
            ));
        }
    }
    let file: SceneFile = toml::from_str(text).map_err(|e| {
        let msg = explain_serde_message(e.message());
        let msg = if msg.contains("untagged enum ScaleSpec") {
            "expected a number or an array of 3 numbers".to_string()
        } else {
            msg
        };
        SceneError::at(path, text, e.span(), msg)
    })?;
    let ctx = Ctx { file: path, text, doc: &doc };
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    build(&ctx, &dir, file)
}

fn build(ctx: &Ctx, dir: &Path, f: SceneFile) -> Result<Scene, SceneError> {
    let output = output(ctx, dir, &f.output)?;
    let render = render(ctx, &f.render)?;
    let (mut nodes, mut node_by_name) = super::animation::nodes(ctx, &f.nodes, output.fps)?;
    let mut material_tracks = Vec::new();

    let mut materials = Vec::new();
    let mut by_name: HashMap<String, u32> = HashMap::new();
    for (i, m) in f.materials.iter().enumerate() {
        let p = |k| [K("material"), I(i), K(k)];
        if m.name.is_empty() {
            return Err(ctx.err(&p("name"), "expected a non-empty name"));
        }
        if by_name.insert(m.name.clone(), i as u32).is_some() {
            return Err(ctx.err(&p("name"), format!("material \"{}\" is defined twice", m.name)));
        }
        ctx.non_negative(&p("albedo"), &m.albedo)?;
        if m.albedo.iter().any(|&a| a > 1.0) {
            return Err(ctx.err(
                &p("albedo"),
                format!(
                    "expected values in 0..1 (a Lambertian surface cannot reflect more than it receives), found {:?}",
                    m.albedo
                ),
            ));
        }
        ctx.non_negative(&p("emission"), &m.emission)?;
        ctx.non_negative(&p("emission_strength"), &[m.emission_strength])?;
        material_tracks.push(super::animation::material(ctx, i, m, output.fps)?);
        materials.push(Material {
            name: m.name.clone(),
            albedo: v3(m.albedo),
            emission: v3(m.emission) * m.emission_strength as f32,
            emission_color: v3(m.emission),
            emission_strength: m.emission_strength as f32,
            texture: None,
        });
    }

    let mut gltf_objects = Vec::new();
    let warnings = super::rigging::gltf_instances(
        ctx,
        dir,
        &f.gltf,
        output.fps,
        super::rigging::Parts {
            nodes: &mut nodes,
            node_by_name: &mut node_by_name,
            materials: &mut materials,
            material_tracks: &mut material_tracks,
            material_by_name: &by_name,
            objects: &mut gltf_objects,
        },
    )?;
    let camera = super::animation::camera(ctx, &f.camera, &node_by_name, output.fps)?;

    let mut objects = Vec::new();
    let mut cache: HashMap<(PathBuf, bool), Arc<TriMesh>> = HashMap::new();
    for (i, m) in f.meshes.iter().enumerate() {
        let p = |k| [K("mesh"), I(i), K(k)];
        let material = match by_name.get(&m.material) {
            Some(&id) => id,
            None => {
                let names: Vec<&str> = f.materials.iter().map(|m| m.name.as_str()).collect();
                let hint =
                    closest_key(&m.material, &names).map(|s| format!("; did you mean \"{s}\"?")).unwrap_or_default();
                let known = if names.is_empty() {
                    "no [[material]] is defined".to_string()
                } else {
                    format!("defined: {}", names.join(", "))
                };
                return Err(ctx.err(&p("material"), format!("unknown material \"{}\"{hint} ({known})", m.material)));
            }
        };
        let mesh = match (&m.file, m.shape) {
            (Some(_), Some(_)) => {
                return Err(ctx.err(&p("shape"), "give either `file` or `shape`, not both"));
            }
            (None, None) => {
                return Err(ctx.err(
                    &[K("mesh"), I(i)],
                    "expected `file = \"...obj\"` or `shape = \"sphere\" | \"plane\" | \"cube\"`",
                ));
            }
            (Some(file), None) => {
                let full = dir.join(file);
                let lower = file.to_ascii_lowercase();
                if lower.ends_with(".glb") || lower.ends_with(".gltf") {
                    return Err(ctx.err(
                        &p("file"),
                        format!(
                            "\"{file}\" is a glTF file: place it with a [[gltf]] table (file = \"{file}\"), which also imports its skins, morph targets and animations"
                        ),
                    ));
                }
                let key = (full.clone(), m.smooth);
                match cache.get(&key) {
                    Some(mesh) => mesh.clone(),
                    None => {
                        if !full.is_file() {
                            return Err(ctx.err(
                                &p("file"),
                                format!(
                                    "mesh file not found: {} (paths are relative to the scene file)",
                                    full.display()
                                ),
                            ));
                        }
                        let mesh = Arc::new(obj::load_obj(&full, m.smooth).map_err(|e| ctx.err(&p("file"), e))?);
                        cache.insert(key, mesh.clone());
                        mesh
                    }
                }
            }
            (None, Some(Shape::Sphere)) => {
                if m.subdivisions > 7 {
                    return Err(ctx.err(&p("subdivisions"), format!("expected 0..=7, found {}", m.subdivisions)));
                }
                Arc::new(shapes::icosphere(m.subdivisions))
            }
            (None, Some(Shape::Plane)) => Arc::new(shapes::plane()),
            (None, Some(Shape::Cube)) => Arc::new(shapes::cube()),
        };
        let mesh = if !m.smooth && mesh.normals.is_some() {
            Arc::new(TriMesh { normals: None, ..(*mesh).clone() })
        } else {
            mesh
        };
        let mut object_to_world = transform_matrix(ctx, &[K("mesh"), I(i), K("transform")], &m.transform)?;
        if let Some(scan) = &m.align_to {
            object_to_world = align_mesh(ctx, dir, i, m, scan, &mesh, object_to_world)?;
        } else if m.align.is_some() {
            return Err(ctx.err(&p("align"), "`align` options need `align_to = \"scan.ply\"`"));
        }
        if object_to_world.determinant().abs() < 1e-12 {
            return Err(ctx.err(&p("transform"), "the transform is singular (a scale of zero?)"));
        }
        let name = m.name.clone().unwrap_or_else(|| match &m.file {
            Some(f) => {
                Path::new(f).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| format!("mesh{i}"))
            }
            None => format!("mesh{i}"),
        });
        let node = match &m.node {
            Some(n) => Some(super::animation::node_ref(ctx, &p("node"), n, &node_by_name)?),
            None => None,
        };
        objects.push(Object {
            name,
            mesh,
            material,
            node,
            object_to_world: object_to_world.as_mat4(),
            flip_normals: m.flip_normals,
            uvs: None,
            deform: None,
        });
    }

    super::rigging::rigs(ctx, &f.rig, &nodes, &node_by_name, &mut objects)?;
    objects.extend(gltf_objects);
    let ik = super::rigging::ik_chains(ctx, &f.ik, &nodes, &node_by_name)?;
    ctx.non_negative(&[K("environment"), K("radiance")], &f.environment.radiance)?;
    let sun = match (f.environment.sun_direction, f.environment.sun_irradiance) {
        (None, None) => None,
        (Some(d), Some(e)) => {
            ctx.finite(&[K("environment"), K("sun_direction")], &d)?;
            ctx.non_negative(&[K("environment"), K("sun_irradiance")], &e)?;
            let d = DVec3::from(d);
            if d.length() < 1e-12 {
                return Err(ctx.err(&[K("environment"), K("sun_direction")], "expected a non-zero direction"));
            }
            Some((d.normalize().as_vec3(), v3(e)))
        }
        (Some(_), None) => {
            return Err(ctx.err(&[K("environment"), K("sun_direction")], "a sun needs `sun_irradiance` too"));
        }
        (None, Some(_)) => {
            return Err(ctx.err(&[K("environment"), K("sun_irradiance")], "a sun needs `sun_direction` too"));
        }
    };
    Ok(Scene {
        warnings,
        sun,
        source: ctx.file.to_path_buf(),
        output,
        render,
        materials,
        objects,
        environment: v3(f.environment.radiance),
        post: post_passes(ctx, &f.post)?,
        animation: crate::anim::Animation { nodes, camera, materials: material_tracks },
        ik,
    })
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

fn output(ctx: &Ctx, dir: &Path, o: &OutputSpec) -> Result<OutputSettings, SceneError> {
    let p = |k| [K("output"), K(k)];
    let [w, h] = o.resolution;
    if w == 0 || h == 0 {
        return Err(ctx.err(&p("resolution"), format!("expected a width and height of at least 1, found [{w}, {h}]")));
    }
    if !(o.fps.is_finite() && o.fps > 0.0) {
        return Err(ctx.err(&p("fps"), format!("expected a positive number of frames per second, found {}", o.fps)));
    }
    if o.png_depth != 8 && o.png_depth != 16 {
        return Err(ctx.err(&p("png_depth"), format!("expected 8 or 16, found {}", o.png_depth)));
    }
    crate::output::pattern::check(&o.path).map_err(|e| ctx.err(&p("path"), e))?;
    let formats = match &o.formats {
        Some(list) if list.is_empty() => {
            return Err(ctx.err(&p("formats"), "expected at least one of \"png\", \"exr\""));
        }
        Some(list) => {
            let mut v = list.clone();
            v.dedup();
            v
        }
        None => match crate::output::format_from_extension(&o.path) {
            Some(f) => vec![f],
            None => {
                return Err(
                    ctx.err(&p("path"), "expected a path ending in .png or .exr, or an explicit `formats` list")
                );
            }
        },
    };
    let frames = crate::frames::parse(&o.frames, 1).map_err(|e| ctx.err(&p("frames"), e))?;
    let pattern = normalize_lexically(&dir.join(&o.path)).to_string_lossy().into_owned();
    let corners = match &o.corners {
        Some(c) => {
            crate::output::pattern::check(c).map_err(|e| ctx.err(&p("corners"), e))?;
            Some(normalize_lexically(&dir.join(c)).to_string_lossy().into_owned())
        }
        None => None,
    };
    Ok(OutputSettings {
        pattern,
        formats,
        width: w,
        height: h,
        frames,
        corners,
        fps: o.fps,
        png_depth: o.png_depth,
        exr_precision: o.exr_precision,
    })
}

/// `[[post]]` tables: `pass = "NAME"` plus the pass's parameters (numbers, strings, colours
/// as [r, g, b]).
fn post_passes(ctx: &Ctx, tables: &[toml::Table]) -> Result<Vec<crate::post::pipeline::PostPass>, SceneError> {
    let mut out = Vec::new();
    for (i, t) in tables.iter().enumerate() {
        let name = match t.get("pass") {
            Some(toml::Value::String(s)) => s.clone(),
            _ => return Err(ctx.err(&[K("post"), I(i)], "expected `pass = \"NAME\"` (gaussian, bilateral, joint-bilateral, harris, harris-overlay, canny, edges-overlay)")),
        };
        let mut params = Vec::new();
        for (k, v) in t.iter().filter(|(k, _)| k.as_str() != "pass") {
            let s = match v {
                toml::Value::String(s) => s.clone(),
                toml::Value::Integer(n) => n.to_string(),
                toml::Value::Float(x) => x.to_string(),
                toml::Value::Array(a) => a.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(";"),
                other => {
                    return Err(ctx.err(
                        &[K("post"), I(i), K("pass")],
                        format!("post pass \"{name}\": `{k}` = {other} is not a number, a name or [r, g, b]"),
                    ));
                }
            };
            params.push((k.clone(), s));
        }
        out.push(crate::post::pipeline::build(&name, &params).map_err(|e| ctx.err(&[K("post"), I(i), K("pass")], e))?);
    }
    Ok(out)
}

/// Places a mesh onto a scan by ICP, starting from its transform; prints the result once.
fn align_mesh(
    ctx: &Ctx,
    dir: &Path,
    i: usize,
    m: &MeshSpec,
    scan: &str,
    mesh: &TriMesh,
    init: DMat4,
) -> Result<DMat4, SceneError> {
    use crate::align::{IcpOptions, icp, points};
    let p = |k| [K("mesh"), I(i), K(k)];
    let full = dir.join(scan);
    if !full.is_file() {
        return Err(ctx.err(
            &p("align_to"),
            format!("scan not found: {} (paths are relative to the scene file)", full.display()),
        ));
    }
    let target = points::load(&full).map_err(|e| ctx.err(&p("align_to"), e))?;
    let source = points::PointSet {
        points: mesh.positions.iter().map(|v| v.as_dvec3().to_array()).collect(),
        ..Default::default()
    };
    let mut opts = IcpOptions { init, ..Default::default() };
    if let Some(a) = &m.align {
        if let Some(x) = a.method {
            opts.method = x;
        }
        opts.max_distance = a.max_distance;
        if let Some(n) = a.max_iterations {
            opts.max_iterations = n;
        }
        opts.trim = a.trim;
    }
    let r =
        icp(&source, &target, &opts, &|_, _| {}).map_err(|e| ctx.err(&p("align_to"), format!("ICP failed: {e}")))?;
    let (_, q, t) = r.transform.to_scale_rotation_translation();
    eprintln!(
        "{}: mesh {i} aligned to {scan}: RMSE {:.4e}, inlier fraction {:.4}, {} iterations{}; transform = {{ translation = [{:.6}, {:.6}, {:.6}], rotation = {{ quaternion = [{:.6}, {:.6}, {:.6}, {:.6}] }} }}",
        ctx.file.display(),
        r.rmse,
        r.fitness,
        r.iterations,
        if r.converged { "" } else { " (not converged)" },
        t.x,
        t.y,
        t.z,
        q.w,
        q.x,
        q.y,
        q.z
    );
    Ok(r.transform)
}

/// Removes `.` and `dir/..` pairs without touching the file system (the folder may not exist yet).
fn normalize_lexically(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.components().next_back(), Some(Component::Normal(_))) => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

fn render(ctx: &Ctx, r: &RenderSpec) -> Result<RenderSettings, SceneError> {
    let p = |k| [K("render"), K(k)];
    if r.spp < 1 || r.spp > u32::MAX as i64 {
        return Err(ctx.err(&p("spp"), format!("expected a number of samples per pixel >= 1, found {}", r.spp)));
    }
    let max_depth = match r.max_depth {
        -1 => None,
        d if (1..=1_000_000).contains(&d) => Some(d as u32),
        d => {
            return Err(ctx.err(
                &p("max_depth"),
                format!("expected -1 (no limit) or a depth >= 1 (path segments including the camera ray), found {d}"),
            ));
        }
    };
    if r.rr_depth < 1 || r.rr_depth > 1_000_000 {
        return Err(ctx.err(&p("rr_depth"), format!("expected a depth >= 1, found {}", r.rr_depth)));
    }
    ctx.finite(&p("exposure"), &[r.exposure])?;
    Ok(RenderSettings {
        spp: r.spp as u32,
        max_depth,
        rr_depth: r.rr_depth as u32,
        seed: r.seed,
        tonemap: r.tonemap,
        exposure: r.exposure as f32,
        light_sampling: r.light_sampling,
        sampler: r.sampler,
    })
}

/// Builds the object-to-world matrix of a transform table (in f64; callers narrow to f32).
pub(super) fn transform_matrix(ctx: &Ctx, at: &[Seg], t: &TransformSpec) -> Result<DMat4, SceneError> {
    let (tr, rot, sc, m) = transform_parts(ctx, at, t)?;
    Ok(m.unwrap_or_else(|| DMat4::from_scale_rotation_translation(sc, rot, tr)))
}

/// The parts of a transform table: TRS, or a matrix (then the TRS parts are identity).
pub(super) fn transform_parts(
    ctx: &Ctx,
    at: &[Seg],
    t: &TransformSpec,
) -> Result<(DVec3, DQuat, DVec3, Option<DMat4>), SceneError> {
    let sub = |k: &'static str| {
        let mut v = at.to_vec();
        v.push(K(k));
        v
    };
    if let Some(m) = t.matrix {
        if t.translation.is_some() || t.rotation.is_some() || t.scale.is_some() {
            return Err(ctx.err(&sub("matrix"), "`matrix` excludes `translation`, `rotation` and `scale`"));
        }
        let flat: Vec<f64> = m.iter().flatten().copied().collect();
        ctx.finite(&sub("matrix"), &flat)?;
        if m[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(ctx.err(
                &sub("matrix"),
                "expected an affine matrix: the last row must be [0, 0, 0, 1] (rows act on column vectors)",
            ));
        }
        // Rows in the file, glam stores columns.
        return Ok((DVec3::ZERO, DQuat::IDENTITY, DVec3::ONE, Some(DMat4::from_cols_array_2d(&m).transpose())));
    }
    let translation = DVec3::from(t.translation.unwrap_or([0.0; 3]));
    ctx.finite(&sub("translation"), &translation.to_array())?;
    let scale = match t.scale {
        None => DVec3::ONE,
        Some(ScaleSpec::Uniform(s)) => DVec3::splat(s),
        Some(ScaleSpec::PerAxis(s)) => DVec3::from(s),
    };
    ctx.finite(&sub("scale"), &scale.to_array())?;
    let rotation = match &t.rotation {
        None => DQuat::IDENTITY,
        Some(r) => rotation(ctx, &sub("rotation"), r)?,
    };
    Ok((translation, rotation, scale, None))
}

use crate::math::rotation::euler_order;

pub(super) fn rotation(ctx: &Ctx, at: &[Seg], r: &RotationSpec) -> Result<DQuat, SceneError> {
    let sub = |k: &'static str| {
        let mut v = at.to_vec();
        v.push(K(k));
        v
    };
    let forms = r.euler.is_some() as u8 + r.quaternion.is_some() as u8 + (r.axis.is_some() || r.angle.is_some()) as u8;
    if forms != 1 {
        return Err(ctx
            .err(at, "expected exactly one of `euler` (+ `order`), `quaternion` ([w, x, y, z]), or `axis` + `angle`"));
    }
    if r.order.is_some() && r.euler.is_none() {
        return Err(ctx.err(&sub("order"), "`order` goes with `euler`"));
    }
    if let Some(e) = r.euler {
        ctx.finite(&sub("euler"), &e)?;
        let order_name = r.order.as_deref().unwrap_or("XYZ");
        let order = euler_order(order_name).ok_or_else(|| {
            let all = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"];
            let upper = order_name.to_ascii_uppercase();
            let hint = if all.contains(&upper.as_str()) {
                format!("; did you mean \"{upper}\"? (orders are upper case: intrinsic)")
            } else {
                String::new()
            };
            ctx.err(
                &sub("order"),
                format!("unknown Euler order \"{order_name}\"{hint}; expected one of {}", all.join(", ")),
            )
        })?;
        let [a, b, c] = e.map(f64::to_radians);
        return Ok(DQuat::from_euler(order, a, b, c));
    }
    if let Some(q) = r.quaternion {
        ctx.finite(&sub("quaternion"), &q)?;
        let q = DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
        if q.length() < 1e-12 {
            return Err(ctx.err(&sub("quaternion"), "a zero quaternion is not a rotation"));
        }
        return Ok(q.normalize());
    }
    let (Some(axis), Some(angle)) = (r.axis, r.angle) else {
        let missing = if r.axis.is_none() { "axis" } else { "angle" };
        return Err(ctx.err(at, format!("axis-angle rotation needs both `axis` and `angle`; `{missing}` is missing")));
    };
    ctx.finite(&sub("axis"), &axis)?;
    ctx.finite(&sub("angle"), &[angle])?;
    let axis = DVec3::from(axis);
    if axis.length() < 1e-12 {
        return Err(ctx.err(&sub("axis"), "the rotation axis is zero"));
    }
    Ok(DQuat::from_axis_angle(axis.normalize(), angle.to_radians()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        load_scene_str(Path::new("t.toml"), text).unwrap_err().to_string()
    }

    const CAM: &str = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";

    #[test]
    fn unknown_key_names_line_column_and_suggestion() {
        let e = err(&format!("{CAM}[render]\nsppp = 4\n"));
        assert!(e.starts_with("t.toml:5:1:"), "{e}");
        assert!(e.contains("did you mean `spp`"), "{e}");
    }

    #[test]
    fn negative_spp_is_located() {
        let e = err(&format!("{CAM}[render]\nspp = -3\n"));
        assert!(e.starts_with("t.toml:5:7:"), "{e}");
        assert!(e.contains("render.spp"), "{e}");
    }

    #[test]
    fn nan_is_refused() {
        let e = err(&format!("{CAM}[environment]\nradiance = [nan, 0, 0]\n"));
        assert!(e.contains("environment.radiance") && e.contains("finite"), "{e}");
        assert!(e.starts_with("t.toml:5:"), "{e}");
    }

    #[test]
    fn unknown_material_is_suggested() {
        let e =
            err(&format!("{CAM}[[material]]\nname = \"white\"\n[[mesh]]\nshape = \"sphere\"\nmaterial = \"whte\"\n"));
        assert!(e.contains("did you mean \"white\""), "{e}");
        assert!(e.starts_with("t.toml:8:12:"), "{e}");
    }

    #[test]
    fn second_mesh_error_points_at_second_mesh() {
        let e = err(&format!(
            "{CAM}[[material]]\nname = \"w\"\n[[mesh]]\nshape = \"plane\"\nmaterial = \"w\"\n[[mesh]]\nshape = \"plane\"\nmaterial = \"w\"\ntransform = {{ scale = [1, nan, 1] }}\n"
        ));
        assert!(e.contains("mesh[1].transform.scale"), "{e}");
        assert!(e.starts_with("t.toml:12:"), "{e}");
    }

    #[test]
    fn euler_order_is_intrinsic() {
        // Intrinsic XYZ = Rx * Ry * Rz on column vectors.
        let q = DQuat::from_euler(euler_order("XYZ").unwrap(), 0.3, -0.7, 1.1);
        let m =
            glam::DMat3::from_rotation_x(0.3) * glam::DMat3::from_rotation_y(-0.7) * glam::DMat3::from_rotation_z(1.1);
        let d = glam::DMat3::from_quat(q) - m;
        assert!(d.to_cols_array().iter().all(|x| x.abs() < 1e-12));
    }
}
