//! `[[material]]` and `[[mesh]]`: materials by name, meshes from OBJ files or built-in
//! shapes (each file read once), their placement, and `align_to` scans (read here; the
//! registration itself runs after loading, in `align`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::Vec3;

use super::doc::{Ctx, Seg};
use super::schema::*;
use super::transform::transform_matrix;
use crate::io::error::SceneError;
use crate::io::{images, obj, points, shapes};
use crate::model::material::Pbr;
use crate::model::points::{IcpMethod, IcpSettings};
use crate::model::{AlignRequest, Alpha, Material, MaterialKind, NormalMap, Object, Texture, TextureRef, TriMesh};
use Seg::{I, K};

pub(super) fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

/// The scene's materials and a name → index map.
pub(super) fn materials(
    ctx: &Ctx,
    dir: &Path,
    specs: &[MaterialSpec],
) -> Result<(Vec<Material>, HashMap<String, u32>), SceneError> {
    let mut materials = Vec::new();
    let mut by_name: HashMap<String, u32> = HashMap::new();
    let mut textures: HashMap<(PathBuf, bool), Arc<Texture>> = HashMap::new();
    for (i, m) in specs.iter().enumerate() {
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
                    "expected values in 0..1 (a surface cannot reflect more than it receives), found {:?}",
                    m.albedo
                ),
            ));
        }
        ctx.non_negative(&p("emission"), &m.emission)?;
        ctx.non_negative(&p("emission_strength"), &[m.emission_strength])?;
        let unit = |key: &'static str, v: Option<f64>| -> Result<Option<f32>, SceneError> {
            match v {
                Some(x) if !(0.0..=1.0).contains(&x) => {
                    Err(ctx.err(&p(key), format!("expected a value in [0, 1], found {x}")))
                }
                v => Ok(v.map(|x| x as f32)),
            }
        };
        let ior = |key: &'static str, v: Option<f64>, default: f64| -> Result<f32, SceneError> {
            let x = v.unwrap_or(default);
            if !(x.is_finite() && x > 0.0) {
                return Err(ctx.err(&p(key), format!("expected an index of refraction > 0, found {x}")));
            }
            Ok(x as f32)
        };
        let mut image =
            |key: &'static str, file: &Option<String>, srgb: bool| -> Result<Option<TextureRef>, SceneError> {
                let Some(f) = file else { return Ok(None) };
                let full = dir.join(f);
                if !full.is_file() {
                    return Err(ctx.err(
                        &p(key),
                        format!("texture not found: {} (paths are relative to the scene file)", full.display()),
                    ));
                }
                let t = match textures.get(&(full.clone(), srgb)) {
                    Some(t) => t.clone(),
                    None => {
                        let t =
                            Arc::new(images::load_texture(&full, srgb).map_err(|e| ctx.err(&p(key), e.to_string()))?);
                        textures.insert((full, srgb), t.clone());
                        t
                    }
                };
                Ok(Some(TextureRef::new(t)))
            };
        // roughness (glTF's, squared) and alpha are two ways of saying one thing.
        let alpha_of = |m: &MaterialSpec| -> Result<f32, SceneError> {
            match (m.alpha, unit("roughness", m.roughness)?) {
                (Some(_), Some(_)) => {
                    Err(ctx.err(&p("alpha"), "give `alpha` or `roughness` (alpha = roughness²), not both"))
                }
                (Some(a), None) if !(0.0..=1.0).contains(&a) => {
                    Err(ctx.err(&p("alpha"), format!("expected a GGX alpha in [0, 1], found {a}")))
                }
                (Some(a), None) => Ok(a as f32),
                (None, Some(r)) => Ok(r * r),
                (None, None) => Ok(0.0),
            }
        };
        let base = v3(m.albedo);
        let texture = image("texture", &m.texture, true)?;
        let kind = match m.kind {
            MaterialType::Diffuse => MaterialKind::Diffuse { albedo: base, texture },
            MaterialType::Pbr => {
                if m.alpha.is_some() {
                    return Err(ctx.err(&p("alpha"), "a pbr material takes `roughness` (glTF's), not `alpha`"));
                }
                MaterialKind::Pbr(Pbr {
                    base_color: base,
                    base_alpha: 1.0,
                    base_texture: texture,
                    metallic: unit("metallic", Some(m.metallic))?.unwrap_or(0.0),
                    roughness: unit("roughness", m.roughness)?.unwrap_or(1.0),
                    metallic_roughness_texture: image(
                        "metallic_roughness_texture",
                        &m.metallic_roughness_texture,
                        false,
                    )?,
                    ior: ior("ior", m.ior, 1.5)?,
                    multiscatter: m.multiscatter,
                    transmission: 0.0,
                })
            }
            MaterialType::Conductor => {
                let (eta, k) = match (m.eta, m.k) {
                    (Some(e), Some(k)) => {
                        ctx.finite(&p("eta"), &e)?;
                        ctx.non_negative(&p("k"), &k)?;
                        if e.iter().any(|&x| x <= 0.0) {
                            return Err(ctx.err(&p("eta"), format!("expected an index of refraction > 0, found {e:?}")));
                        }
                        (v3(e), v3(k))
                    }
                    _ => {
                        return Err(
                            ctx.err(&p("eta"), "a conductor needs `eta` and `k` (its complex index per channel)")
                        );
                    }
                };
                MaterialKind::Conductor { eta, k, alpha: alpha_of(m)? }
            }
            MaterialType::Dielectric => MaterialKind::Dielectric {
                int_ior: ior("int_ior", m.int_ior.or(m.ior), 1.5)?,
                ext_ior: ior("ext_ior", m.ext_ior, 1.0)?,
                alpha: alpha_of(m)?,
            },
            MaterialType::ThinDielectric => MaterialKind::ThinDielectric { ior: ior("ior", m.ior, 1.5)? },
        };
        let normal_map = image("normal_map", &m.normal_map, false)?
            .map(|texture| NormalMap { texture, scale: m.normal_scale as f32 });
        let alpha = match m.alpha_mode {
            None | Some(AlphaModeSpec::Opaque) => Alpha::Opaque,
            Some(AlphaModeSpec::Mask) => Alpha::Mask { cutoff: m.alpha_cutoff as f32 },
            Some(AlphaModeSpec::Blend) => Alpha::Blend,
        };
        materials.push(Material {
            name: m.name.clone(),
            kind,
            emission: v3(m.emission) * m.emission_strength as f32,
            emission_color: v3(m.emission),
            emission_strength: m.emission_strength as f32,
            emission_texture: image("emission_texture", &m.emission_texture, true)?,
            normal_map,
            alpha,
            two_sided: m.two_sided,
            emission_two_sided: m.emission_two_sided,
        });
    }
    Ok((materials, by_name))
}

/// Resolves a node name at a key path.
pub(super) type NodeRef<'a> = &'a dyn Fn(&[Seg], &str) -> Result<usize, SceneError>;

/// The `[[mesh]]` objects, with their materials resolved by name and nodes by `node_ref`.
pub(super) fn meshes(
    ctx: &Ctx,
    dir: &Path,
    specs: &[MeshSpec],
    material_specs: &[MaterialSpec],
    material_by_name: &HashMap<String, u32>,
    node_ref: NodeRef,
) -> Result<Vec<Object>, SceneError> {
    let mut objects = Vec::new();
    type Uvs = Option<Arc<Vec<glam::Vec2>>>;
    let mut cache: HashMap<(PathBuf, bool), (Arc<TriMesh>, Uvs)> = HashMap::new();
    for (i, m) in specs.iter().enumerate() {
        let p = |k| [K("mesh"), I(i), K(k)];
        let material = match material_by_name.get(&m.material) {
            Some(&id) => id,
            None => {
                let names: Vec<&str> = material_specs.iter().map(|m| m.name.as_str()).collect();
                let hint = crate::suggest::closest(&m.material, &names)
                    .map(|s| format!("; did you mean \"{s}\"?"))
                    .unwrap_or_default();
                let known = if names.is_empty() {
                    "no [[material]] is defined".to_string()
                } else {
                    format!("defined: {}", names.join(", "))
                };
                return Err(ctx.err(&p("material"), format!("unknown material \"{}\"{hint} ({known})", m.material)));
            }
        };
        let mut uvs: Uvs = None;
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
                if crate::io::is_gltf(Path::new(file)) {
                    return Err(ctx.err(
                        &p("file"),
                        format!(
                            "\"{file}\" is a glTF file: place it with a [[gltf]] table (file = \"{file}\"), which also imports its skins, morph targets and animations"
                        ),
                    ));
                }
                if crate::io::usd::is_usd(Path::new(file)) {
                    return Err(ctx.err(
                        &p("file"),
                        format!(
                            "\"{file}\" is a USD stage: place it with a [[usd]] table (file = \"{file}\"), which also imports its skeletons, instancers and lights"
                        ),
                    ));
                }
                let key = (full.clone(), m.smooth);
                match cache.get(&key) {
                    Some((mesh, u)) => {
                        uvs = u.clone();
                        mesh.clone()
                    }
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
                        let (mesh, u) =
                            obj::load_obj_uv(&full, m.smooth).map_err(|e| ctx.err(&p("file"), e.to_string()))?;
                        let mesh = Arc::new(smoothed(mesh, m.smooth));
                        uvs = u.map(Arc::new);
                        cache.insert(key, (mesh.clone(), uvs.clone()));
                        mesh
                    }
                }
            }
            (None, Some(shape)) => {
                if shape == Shape::Sphere && m.subdivisions > 7 {
                    return Err(ctx.err(&p("subdivisions"), format!("expected 0..=7, found {}", m.subdivisions)));
                }
                // One mesh per shape, so that meshes of the same shape are instances of it.
                let key = (PathBuf::from(format!("<{shape:?} {}>", m.subdivisions)), m.smooth);
                match cache.get(&key) {
                    Some((mesh, _)) => mesh.clone(),
                    None => {
                        let mesh = Arc::new(smoothed(
                            match shape {
                                Shape::Sphere => shapes::icosphere(m.subdivisions),
                                Shape::Plane => shapes::plane(),
                                Shape::Cube => shapes::cube(),
                            },
                            m.smooth,
                        ));
                        cache.insert(key, (mesh.clone(), None));
                        mesh
                    }
                }
            }
        };
        let object_to_world = transform_matrix(ctx, &[K("mesh"), I(i), K("transform")], &m.transform)?;
        let align = match (&m.align_to, &m.align) {
            (Some(scan), a) => Some(align_request(ctx, dir, i, scan, a.as_ref(), object_to_world)?),
            (None, Some(_)) => return Err(ctx.err(&p("align"), "`align` options need `align_to = \"scan.ply\"`")),
            (None, None) => None,
        };
        // A registered transform is rigid; only the one the file gives can be singular.
        if align.is_none() && object_to_world.determinant().abs() < 1e-12 {
            return Err(ctx.err(&p("transform"), "the transform is singular (a scale of zero?)"));
        }
        let name = m.name.clone().unwrap_or_else(|| match &m.file {
            Some(f) => {
                Path::new(f).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| format!("mesh{i}"))
            }
            None => format!("mesh{i}"),
        });
        let node = match &m.node {
            Some(n) => Some(node_ref(&p("node"), n)?),
            None => None,
        };
        // A normal map needs texture coordinates, and tangents (MikkTSpace's) from them.
        let mut tangents = None;
        if material_specs[material as usize].normal_map.is_some() {
            let Some(uv) = &uvs else {
                return Err(ctx.err(
                    &p("material"),
                    format!(
                        "material \"{}\" has a normal map, but this mesh has no texture coordinates (vt in the OBJ)",
                        m.material
                    ),
                ));
            };
            tangents = crate::io::tangents::generate(&mesh, uv).map(Arc::new);
        }
        objects.push(Object {
            name,
            mesh,
            material,
            node,
            object_to_world: object_to_world.as_mat4(),
            flip_normals: m.flip_normals,
            uvs,
            uvs1: None,
            tangents,
            deform: None,
            align,
            split_from: None,
        });
    }
    Ok(objects)
}

/// The mesh without its vertex normals unless `smooth` (then it shades flat).
fn smoothed(mesh: TriMesh, smooth: bool) -> TriMesh {
    if smooth { mesh } else { TriMesh { normals: None, ..mesh } }
}

/// Reads the scan of an `align_to` and its ICP options.
fn align_request(
    ctx: &Ctx,
    dir: &Path,
    i: usize,
    scan: &str,
    a: Option<&AlignSpec>,
    init: glam::DMat4,
) -> Result<AlignRequest, SceneError> {
    let p = |k| [K("mesh"), I(i), K(k)];
    let full = dir.join(scan);
    if !full.is_file() {
        return Err(ctx.err(
            &p("align_to"),
            format!("scan not found: {} (paths are relative to the scene file)", full.display()),
        ));
    }
    let target = points::load(&full).map_err(|e| ctx.err(&p("align_to"), e.to_string()))?;
    let settings = IcpSettings {
        method: a.and_then(|a| a.method).map(|m| match m {
            AlignMethodSpec::PointToPoint => IcpMethod::PointToPoint,
            AlignMethodSpec::PointToPlane => IcpMethod::PointToPlane,
        }),
        max_distance: a.and_then(|a| a.max_distance),
        max_iterations: a.and_then(|a| a.max_iterations),
        trim: a.and_then(|a| a.trim),
    };
    Ok(AlignRequest {
        target: Arc::new(target),
        settings,
        init,
        origin: ctx.origin(&p("align_to")),
        scan: scan.to_string(),
    })
}

/// The most placements one `[[instance]]` table may make (each is an object of ~200 bytes).
const MAX_PLACEMENTS: i64 = 50_000_000;

/// The `[[instance]]` placements, appended to `objects` (whose first `meshes.len()` are the
/// `[[mesh]]`es, in order): each a copy of its mesh's object sharing the mesh's arrays, at
/// node world × placement × the mesh's transform. Then the `visible = false` meshes leave.
pub(super) fn instances(
    ctx: &Ctx,
    specs: &[InstanceSpec],
    meshes: &[MeshSpec],
    material_specs: &[MaterialSpec],
    objects: &mut Vec<Object>,
    material_by_name: &HashMap<String, u32>,
    node_ref: NodeRef,
) -> Result<(), SceneError> {
    let names: Vec<&str> = objects[..meshes.len()].iter().map(|o| o.name.as_str()).collect();
    let mut placed = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let p = |k| [K("instance"), I(i), K(k)];
        let Some(m) = names.iter().position(|n| *n == s.of) else {
            let hint =
                crate::suggest::closest(&s.of, &names).map(|s| format!("; did you mean \"{s}\"?")).unwrap_or_default();
            return Err(ctx.err(
                &p("of"),
                format!("no [[mesh]] is named \"{}\"{hint} (an instance places a [[mesh]] by its name)", s.of),
            ));
        };
        let template = &objects[m];
        if template.align.is_some() {
            return Err(ctx.err(&p("of"), format!("mesh \"{}\" is registered by align_to: place it once", s.of)));
        }
        let material = match &s.material {
            None => template.material,
            Some(name) => match material_by_name.get(name) {
                Some(&id) => id,
                None => {
                    let known: Vec<&str> = material_by_name.keys().map(String::as_str).collect();
                    let hint = crate::suggest::closest(name, &known)
                        .map(|s| format!("; did you mean \"{s}\"?"))
                        .unwrap_or_default();
                    return Err(ctx.err(&p("material"), format!("unknown material \"{name}\"{hint}")));
                }
            },
        };
        // A normal-mapped material needs tangents, from the mesh's texture coordinates: made
        // once for all of this table's placements.
        let mut tangents = template.tangents.clone();
        if tangents.is_none() && material_specs[material as usize].normal_map.is_some() {
            let Some(uv) = &template.uvs else {
                return Err(ctx.err(
                    &p("material"),
                    format!(
                        "material \"{}\" has a normal map, but mesh \"{}\" has no texture coordinates (vt in the OBJ)",
                        material_specs[material as usize].name, s.of
                    ),
                ));
            };
            tangents = crate::io::tangents::generate(&template.mesh, uv).map(Arc::new);
        }
        let node = match &s.node {
            Some(n) => Some(node_ref(&p("node"), n)?),
            None => template.node,
        };
        let mut transforms = Vec::new();
        if let Some(t) = &s.transform {
            transforms.push(transform_matrix(ctx, &p("transform"), t)?);
        }
        for (k, t) in s.transforms.iter().flatten().enumerate() {
            transforms.push(transform_matrix(ctx, &[K("instance"), I(i), K("transforms"), I(k)], t)?);
        }
        if let Some(sc) = &s.scatter {
            transforms.extend(scatter(ctx, &p("scatter"), sc)?);
        }
        if transforms.is_empty() {
            return Err(ctx.err(&[K("instance"), I(i)], "expected `transform`, `transforms` or `scatter`"));
        }
        for (k, t) in transforms.iter().enumerate() {
            if t.determinant().abs() < 1e-12 {
                return Err(ctx.err(&p("transform"), format!("placement {k} is singular (a scale of zero?)")));
            }
            let world = *t * template.object_to_world.as_dmat4();
            placed.push(Object {
                name: format!("{}#{k}", s.of),
                material,
                node,
                object_to_world: world.as_mat4(),
                tangents: tangents.clone(),
                ..template.clone()
            });
        }
    }
    objects.extend(placed);
    let mut k = 0;
    objects.retain(|_| {
        k += 1;
        k > meshes.len() || meshes[k - 1].visible
    });
    Ok(())
}

/// `count` placements: origins uniform in [min, max], a turn (about +Y, or uniform over all
/// rotations) and a uniform scale, each from SplitMix64 streams of the seed, so a scene
/// scatters alike everywhere.
fn scatter(ctx: &Ctx, at: &[Seg], s: &ScatterSpec) -> Result<Vec<glam::DMat4>, SceneError> {
    use glam::{DMat4, DQuat, DVec3};
    if !(1..=MAX_PLACEMENTS).contains(&s.count) {
        return Err(ctx.err(at, format!("expected a count in 1..={MAX_PLACEMENTS}, found {}", s.count)));
    }
    ctx.finite(at, &s.min)?;
    ctx.finite(at, &s.max)?;
    let [lo, hi] = s.scale.unwrap_or([1.0, 1.0]);
    if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
        return Err(ctx.err(at, format!("expected scale = [a, b] with 0 < a <= b, found [{lo}, {hi}]")));
    }
    let (min, max) = (DVec3::from(s.min), DVec3::from(s.max));
    let unit = |k: u64, d: u64| {
        let x = crate::math::mix64(s.seed ^ crate::math::mix64(k.wrapping_mul(8).wrapping_add(d)));
        (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    };
    Ok((0..s.count as u64)
        .map(|k| {
            let t = min + (max - min) * DVec3::new(unit(k, 0), unit(k, 1), unit(k, 2));
            let r = match s.rotate {
                ScatterRotation::None => DQuat::IDENTITY,
                ScatterRotation::Y => DQuat::from_rotation_y(unit(k, 3) * std::f64::consts::TAU),
                // Shoemake's uniform random rotation from three uniforms.
                ScatterRotation::Any => {
                    let (u1, u2, u3) =
                        (unit(k, 3), unit(k, 4) * std::f64::consts::TAU, unit(k, 5) * std::f64::consts::TAU);
                    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
                    DQuat::from_xyzw(a * u2.sin(), a * u2.cos(), b * u3.sin(), b * u3.cos())
                }
            };
            let sc = lo + (hi - lo) * unit(k, 6);
            DMat4::from_scale_rotation_translation(DVec3::splat(sc), r, t)
        })
        .collect())
}
