//! `UsdGeomCamera` to bake's camera rig, UsdLux lights to bake's lights, and implicit gprims
//! (`Sphere`, `Cube`) to meshes.
//!
//! Radiance of a light = `color × intensity × 2^exposure` (÷ area with `normalize`), in the
//! UsdLux sense. Distant lights are suns (irradiance = that value, disc of `angle`); sphere
//! lights points (intensity = radiance × π r², the power of the sphere over 4π; a
//! `ShapingAPI` cone makes a spot); rect, disk and cylinder lights emissive meshes (one-sided
//! along local −Z for rect and disk); a dome light the environment (its texture a lat-long
//! map, turned about the vertical by the light's transform).

use std::sync::Arc;

use glam::{DMat4, DVec3, Vec3};
use openusd::usd::Prim;

use super::values::{self, Problem};
use super::{MeshPart, Reader};
use crate::anim::camera::{Aim, CameraRig, LensRig, Position};
use crate::anim::track::Track;
use crate::model::{Environment, Light, LightKind, Material, TriMesh};

pub fn is_light(ty: &str) -> bool {
    matches!(
        ty,
        "DistantLight" | "SphereLight" | "RectLight" | "DiskLight" | "CylinderLight" | "DomeLight" | "DomeLight_1"
    )
}

fn f(r: &Reader, prim: &Prim, name: &str, default: f64) -> Result<f64, Problem> {
    Ok(values::first(&prim.attribute(name), r.tcps, "a number", values::f64_of)?.unwrap_or(default))
}

fn track(times: Vec<(f64, f64)>) -> Option<Track<f64>> {
    if times.len() < 2 {
        return None;
    }
    values::linear_track(times).ok()
}

fn constant(v: f64) -> Track<f64> {
    values::linear_track([(0.0, v)]).expect("one key")
}

/// The camera at `prim` (on scene node `node`) and its film aspect (width / height).
pub fn camera(r: &mut Reader, prim: &Prim, node: usize) -> Result<(CameraRig, f64), Problem> {
    let t = r.tcps;
    let num = |name: &str| values::read(&prim.attribute(name), t, "a number", values::f64_of);
    let focal = num("focalLength")?;
    let v_ap = num("verticalAperture")?;
    let h_ap = f(r, prim, "horizontalAperture", 20.955)?;
    let projection = values::first(&prim.attribute("projection"), t, "token", values::token_of)?;
    if projection.as_deref() == Some("orthographic") {
        r.warnings.push(format!("<{}>: an orthographic camera is rendered as a perspective one", prim.path()));
    }
    let off = (f(r, prim, "horizontalApertureOffset", 0.0)?, f(r, prim, "verticalApertureOffset", 0.0)?);
    if off != (0.0, 0.0) {
        r.warnings.push(format!("<{}>: aperture offsets are left out (the image stays centred)", prim.path()));
    }
    let (focal, v_ap) = (focal.map(|s| (s.track(), s)), v_ap.map(|s| (s.track(), s)));
    let focal_at = |time: f64| focal.as_ref().map_or(50.0, |(k, _)| k.sample(time));
    let vap_at = |time: f64| v_ap.as_ref().map_or(15.2908, |(k, _)| k.sample(time));
    let vfov = |time: f64| 2.0 * (vap_at(time) / (2.0 * focal_at(time))).atan().to_degrees();
    let mut times: Vec<f64> =
        focal.iter().chain(v_ap.iter()).flat_map(|(_, s)| s.samples.iter().map(|(t, _)| *t)).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let v_aperture0 = vap_at(times.first().copied().unwrap_or(0.0));
    let f_stop = f(r, prim, "fStop", 0.0)?;
    let mpu = r.meters_per_unit;
    // Lens values are in tenths of a scene unit; the lens radius is half the focal length
    // over the f-number.
    let radius = |time: f64| if f_stop > 0.0 { focal_at(time) * 0.1 / f_stop / 2.0 * mpu } else { 0.0 };
    let focus = values::read(&prim.attribute("focusDistance"), t, "a number", values::f64_of)?;
    let t0 = times.first().copied().unwrap_or(0.0);
    let lens = LensRig {
        aperture_radius: radius(t0),
        aperture_track: if f_stop > 0.0 { track(times.iter().map(|&s| (s, radius(s))).collect()) } else { None },
        focus_distance: focus.as_ref().map_or(1.0, |s| *s.first()) * mpu,
        focus_track: focus.as_ref().and_then(|s| track(s.samples.iter().map(|(t, v)| (*t, v * mpu)).collect())),
        blades: 0,
        blade_rotation_deg: 0.0,
    };
    let rig = CameraRig {
        parent: Some(node),
        position: Position::Static(DVec3::ZERO),
        aim: Aim::Fixed(glam::DQuat::IDENTITY),
        vfov_deg: vfov(t0),
        vfov_track: None,
        film: match (&focal, &v_ap) {
            (None, None) => None,
            _ => Some((
                focal.as_ref().map_or_else(|| constant(50.0), |(k, _)| k.clone()),
                v_ap.as_ref().map_or_else(|| constant(15.2908), |(k, _)| k.clone()),
            )),
        },
        lens,
        ..CameraRig::default()
    };
    Ok((rig, h_ap / v_aperture0))
}

/// A UsdLux light on scene node `node`.
pub fn light(r: &mut Reader, prim: &Prim, node: usize, ty: &str) -> Result<(), Problem> {
    let t = r.tcps;
    let color = values::first(&prim.attribute("inputs:color"), t, "color3f", values::dvec3_of)?.unwrap_or(DVec3::ONE);
    let intensity = f(r, prim, "inputs:intensity", 1.0)?;
    let exposure = f(r, prim, "inputs:exposure", 0.0)?;
    if values::first(&prim.attribute("inputs:enableColorTemperature"), t, "bool", values::bool_of)?.unwrap_or(false) {
        r.warnings.push(format!("<{}>: colour temperature is left out", prim.path()));
    }
    if values::read(&prim.attribute("inputs:intensity"), t, "a number", values::f64_of)?
        .is_some_and(|s| s.is_animated())
    {
        r.warnings.push(format!("<{}>: animated intensity is held at its first value", prim.path()));
    }
    let radiance = (color * intensity * exposure.exp2()).as_vec3();
    let normalize = values::first(&prim.attribute("inputs:normalize"), t, "bool", values::bool_of)?.unwrap_or(false);
    let radius = f(r, prim, "inputs:radius", 0.5)? as f32;
    let path = prim.path().to_string();
    match ty {
        "DistantLight" => {
            let angle = f(r, prim, "inputs:angle", 0.53)?.to_radians() as f32;
            r.lights.push(Light {
                kind: LightKind::Distant { direction: Vec3::Z, irradiance: radiance, angle },
                node: Some(node),
            });
        }
        "SphereLight" => {
            let point = values::first(&prim.attribute("treatAsPoint"), t, "bool", values::bool_of)?.unwrap_or(false);
            let area = 4.0 * std::f32::consts::PI * radius * radius;
            let l = if normalize && area > 0.0 && !point { radiance / area } else { radiance };
            let scale = (r.meters_per_unit as f32).powi(2);
            let intensity = if point || radius <= 0.0 { l } else { l * std::f32::consts::PI * radius * radius * scale };
            let cone = values::first(&prim.attribute("inputs:shaping:cone:angle"), t, "a number", values::f64_of)?;
            let kind = match cone.filter(|c| *c < 180.0) {
                Some(c) => {
                    let soft = f(r, prim, "inputs:shaping:cone:softness", 0.0)?.clamp(0.0, 1.0);
                    let outer = c.to_radians() as f32;
                    LightKind::Spot {
                        position: Vec3::ZERO,
                        direction: Vec3::NEG_Z,
                        intensity,
                        inner_angle: outer * (1.0 - soft as f32),
                        outer_angle: outer,
                    }
                }
                None => LightKind::Point { position: Vec3::ZERO, intensity },
            };
            r.lights.push(Light { kind, node: Some(node) });
        }
        "RectLight" | "DiskLight" | "CylinderLight" => {
            let (mesh, area) = match ty {
                "RectLight" => {
                    let (w, h) = (f(r, prim, "inputs:width", 1.0)? as f32, f(r, prim, "inputs:height", 1.0)? as f32);
                    (rect(w, h), w * h)
                }
                "DiskLight" => (disk(radius, 48), std::f32::consts::PI * radius * radius),
                _ => {
                    let len = f(r, prim, "inputs:length", 1.0)? as f32;
                    (cylinder(radius, len, 32), 2.0 * std::f32::consts::PI * radius * len)
                }
            };
            let l = if normalize && area > 0.0 { radiance / area } else { radiance };
            let mut m = Material::diffuse(path.clone(), Vec3::ZERO, l);
            m.emission_two_sided = false;
            let material = r.materials.push(m);
            let part = MeshPart::rigid(&path, mesh, material);
            r.objects.push(part.object(node, DMat4::IDENTITY));
        }
        _ => dome(r, prim, node, radiance)?,
    }
    Ok(())
}

fn dome(r: &mut Reader, prim: &Prim, node: usize, radiance: Vec3) -> Result<(), Problem> {
    let t = r.tcps;
    let file = values::first(&prim.attribute("inputs:texture:file"), t, "asset", values::asset_of)?;
    let mut env = Environment::constant(radiance);
    if let Some(file) = file.filter(|f| !f.is_empty()) {
        let path = r.file.parent().unwrap_or(std::path::Path::new(".")).join(&file);
        match crate::io::images::load_envmap(&path) {
            Ok(map) => {
                env.map = Some(Arc::new(map));
                env.scale = radiance.max_element().max(0.0);
                if (radiance - Vec3::splat(env.scale)).abs().max_element() > 1e-6 {
                    r.warnings.push(format!("<{}>: a coloured dome tint is read as its largest channel", prim.path()));
                }
            }
            Err(e) => r.warnings.push(format!("<{}>: {e}; a constant dome is used", prim.path())),
        }
    }
    // The dome's pole (+Y of the light, or the stage's up axis with poleAxis "scene") in
    // bake's world, and where the light's +Z (the map's centre column) points.
    let pole_scene =
        values::first(&prim.attribute("poleAxis"), t, "token", values::token_of)?.is_some_and(|p| p == "scene");
    let world = crate::anim::evaluate_nodes(&r.nodes, 0.0);
    let m: DMat4 = world[node - r.node_base];
    let pole_local = if pole_scene && r.z_up { DVec3::Z } else { DVec3::Y };
    // With poleAxis "scene" on a Z-up stage the map is turned so its pole is +Z and its
    // centre column along −Y (the Y-up layout rotated by −90° about X... then +90° back).
    let fix = if pole_scene && r.z_up { DMat4::from_rotation_x(std::f64::consts::FRAC_PI_2) } else { DMat4::IDENTITY };
    let rot = m * fix;
    let pole = m.transform_vector3(pole_local).normalize_or_zero();
    if pole.dot(DVec3::Y) < 1.0 - 1e-6 {
        r.warnings.push(format!("<{}>: the dome is tilted; only its turn about the vertical is kept", prim.path()));
    }
    let z = rot.transform_vector3(DVec3::Z);
    env.rotation_y = z.x.atan2(z.z) as f32;
    if r.environment.is_some() {
        r.warnings.push(format!("<{}>: a second dome light is left out", prim.path()));
    } else {
        r.environment = Some(env);
    }
    Ok(())
}

/// A `w` × `h` rectangle in the XY plane, facing −Z (counter-clockwise seen from −Z).
fn rect(w: f32, h: f32) -> TriMesh {
    let (x, y) = (w / 2.0, h / 2.0);
    let positions = vec![Vec3::new(-x, -y, 0.0), Vec3::new(-x, y, 0.0), Vec3::new(x, y, 0.0), Vec3::new(x, -y, 0.0)];
    TriMesh { positions, normals: None, indices: vec![[0, 1, 2], [0, 2, 3]] }
}

/// A disk of radius `r` in the XY plane, facing −Z.
fn disk(r: f32, n: u32) -> TriMesh {
    let mut positions = vec![Vec3::ZERO];
    let mut indices = Vec::new();
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        positions.push(Vec3::new(r * a.cos(), r * a.sin(), 0.0));
        indices.push([0, 1 + (i + 1) % n, 1 + i]);
    }
    TriMesh { positions, normals: None, indices }
}

/// A tube of radius `r` and length `len` along X, facing out.
fn cylinder(r: f32, len: f32, n: u32) -> TriMesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        let d = Vec3::new(0.0, a.cos(), a.sin());
        for x in [-len / 2.0, len / 2.0] {
            positions.push(Vec3::new(x, 0.0, 0.0) + d * r);
            normals.push(d);
        }
        let (a0, a1, b0, b1) = (2 * i, 2 * i + 1, 2 * ((i + 1) % n), 2 * ((i + 1) % n) + 1);
        indices.push([a0, b0, b1]);
        indices.push([a0, b1, a1]);
    }
    TriMesh { positions, normals: Some(normals), indices }
}

/// An implicit `Sphere` (radius) or `Cube` (size) as a mesh in the prim's space.
pub fn implicit(r: &Reader, prim: &Prim, ty: &str) -> Result<Option<TriMesh>, Problem> {
    let mut mesh = match ty {
        "Sphere" => {
            let rad = f(r, prim, "radius", 1.0)? as f32;
            let mut m = crate::io::shapes::icosphere(4);
            m.positions.iter_mut().for_each(|p| *p *= rad);
            m
        }
        "Cube" => {
            let s = f(r, prim, "size", 2.0)? as f32;
            let mut m = crate::io::shapes::cube();
            m.positions.iter_mut().for_each(|p| *p *= s / 2.0);
            m
        }
        _ => return Ok(None),
    };
    mesh.normals = None;
    Ok(Some(mesh))
}
