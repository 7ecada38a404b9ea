//! `UsdGeomCamera` to bake's camera rig, UsdLux lights to bake's lights, and implicit gprims
//! (`Sphere`, `Cube`) to meshes.
//!
//! Radiance of a light = `color × intensity × 2^exposure` (÷ area with `normalize`; × the
//! blackbody colour of `colorTemperature` when `enableColorTemperature`), in the UsdLux
//! sense, animated where any term is time-sampled. Distant lights are suns (irradiance = that
//! value, disc of `angle`); sphere lights points (intensity = radiance × π r², the power of
//! the sphere over 4π; a `ShapingAPI` cone makes a spot); rect, disk and cylinder lights
//! emissive meshes (one-sided along local −Z for rect and disk); a dome light the environment
//! (its texture a lat-long map, turned about the vertical by the light's transform).

use std::sync::Arc;

use glam::{DMat4, DVec3, Vec3};
use openusd::usd::Prim;

use super::values::{self, Problem, Sampled};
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
    let orthographic = projection.as_deref() == Some("orthographic");
    let off = (f(r, prim, "horizontalApertureOffset", 0.0)?, f(r, prim, "verticalApertureOffset", 0.0)?);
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
        // The offsets move the film window (a lens shift), in the apertures' units: as
        // fractions of the larger side, Blender's.
        shift: [off.0 / h_ap.max(v_aperture0), off.1 / h_ap.max(v_aperture0)],
        ..CameraRig::default()
    };
    if !orthographic {
        return Ok((rig, h_ap / v_aperture0));
    }
    // The view is the apertures times 0.1 scene units (GfCamera's APERTURE_UNIT), with no
    // lens; its height follows the vertical aperture.
    if f_stop > 0.0 {
        r.warnings.push(format!("<{}>: an orthographic camera has no lens: fStop is left out", prim.path()));
    }
    let height = |time: f64| vap_at(time) * 0.1 * mpu;
    let rig = CameraRig {
        film: None,
        lens: LensRig { focus_distance: 1.0, ..LensRig::default() },
        ortho_height: Some(height(t0)),
        ortho_track: v_ap.as_ref().and_then(|_| track(times.iter().map(|&s| (s, height(s))).collect())),
        ..rig
    };
    Ok((rig, h_ap / v_aperture0))
}

/// A UsdLux light on scene node `node`.
pub fn light(r: &mut Reader, prim: &Prim, node: usize, ty: &str) -> Result<(), Problem> {
    let t = r.tcps;
    let terms = Terms::read(r, prim)?;
    let radiance = terms.first().as_vec3();
    // Mesh lights animate through their material's emission, the others by a light track
    // (each the static value's factor times the radiance over time).
    let animated = terms.is_animated();
    let track = |r: &Reader, factor: f64| -> Result<Option<Track<DVec3>>, Problem> {
        animated
            .then(|| terms.track(r.tcps, factor).map_err(|(i, m)| Problem::prim(prim, format!("sample {i}: {m}"))))
            .transpose()
    };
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
            r.light_tracks.push(track(r, 1.0)?);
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
            // The same factors as `intensity`'s, in f64.
            let (radius, area) = (radius as f64, area as f64);
            let per_area = if normalize && area > 0.0 && !point { 1.0 / area } else { 1.0 };
            let disc = if point || radius <= 0.0 {
                1.0
            } else {
                std::f64::consts::PI * radius * radius * r.meters_per_unit.powi(2)
            };
            r.light_tracks.push(track(r, per_area * disc)?);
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
            let per_area = if normalize && area > 0.0 { 1.0 / area as f64 } else { 1.0 };
            let mut m = Material::diffuse(path.clone(), Vec3::ZERO, l);
            m.emission_two_sided = false;
            let material = r.materials.push(m);
            if let Some(track) = track(r, per_area)? {
                r.emission_tracks.push((material, track));
            }
            let part = MeshPart::rigid(&path, mesh, material);
            r.objects.push(part.object(node, DMat4::IDENTITY));
        }
        _ => {
            if animated {
                r.warnings.push(format!(
                    "<{}>: a dome's animated intensity, exposure or colour is held at its first value",
                    prim.path()
                ));
            }
            dome(r, prim, node, radiance)?
        }
    }
    Ok(())
}

/// What a light's radiance is made of (`color × blackbody(colorTemperature) × intensity ×
/// 2^exposure`), each term as authored: a default or time samples (seconds).
struct Terms {
    color: Option<Sampled<DVec3>>,
    intensity: Option<Sampled<f64>>,
    exposure: Option<Sampled<f64>>,
    /// Only when `enableColorTemperature`.
    kelvin: Option<Sampled<f64>>,
}

impl Terms {
    fn read(r: &Reader, prim: &Prim) -> Result<Terms, Problem> {
        let t = r.tcps;
        let num = |name: &str| values::read(&prim.attribute(name), t, "a number", values::f64_of);
        let enabled = values::first(&prim.attribute("inputs:enableColorTemperature"), t, "bool", values::bool_of)?
            .unwrap_or(false);
        let kelvin = if enabled { num("inputs:colorTemperature")? } else { None };
        if let Some((_, k)) = kelvin.iter().flat_map(|s| &s.samples).find(|(_, k)| !k.is_finite()) {
            return Err(Problem::at(&prim.attribute("inputs:colorTemperature"), format!("{k} K")));
        }
        Ok(Terms {
            color: values::read(&prim.attribute("inputs:color"), t, "color3f", values::dvec3_of)?,
            intensity: num("inputs:intensity")?,
            exposure: num("inputs:exposure")?,
            kelvin: if enabled { Some(kelvin.unwrap_or(Sampled { samples: vec![(0.0, 6500.0)] })) } else { None },
        })
    }

    fn is_animated(&self) -> bool {
        self.color.as_ref().is_some_and(Sampled::is_animated)
            || [&self.intensity, &self.exposure, &self.kelvin]
                .iter()
                .any(|s| s.as_ref().is_some_and(Sampled::is_animated))
    }

    fn radiance(color: DVec3, intensity: f64, exposure: f64, kelvin: Option<f64>) -> DVec3 {
        color * kelvin.map_or(DVec3::ONE, blackbody_rgb) * intensity * exposure.exp2()
    }

    /// Each term at its first authored time: a static light's radiance (and what a dome holds).
    fn first(&self) -> DVec3 {
        Terms::radiance(
            self.color.as_ref().map_or(DVec3::ONE, |s| *s.first()),
            self.intensity.as_ref().map_or(1.0, |s| *s.first()),
            self.exposure.as_ref().map_or(0.0, |s| *s.first()),
            self.kelvin.as_ref().map(|s| *s.first()),
        )
    }

    /// The radiance (× `scale`) over time: keys at every term's sample times, each term
    /// interpolated linearly between its own samples as USD does, so the product is exact at
    /// the keys; where exposure or colour temperature (which do not enter linearly) move,
    /// also at every time code between their first and last samples.
    fn track(&self, tcps: f64, scale: f64) -> Result<Track<DVec3>, (usize, String)> {
        let times_of =
            |s: &Option<Sampled<f64>>| s.iter().flat_map(|s| s.samples.iter().map(|(t, _)| *t)).collect::<Vec<_>>();
        let mut times: Vec<f64> = self.color.iter().flat_map(|s| s.samples.iter().map(|(t, _)| *t)).collect();
        times.extend(times_of(&self.intensity));
        for nonlinear in [&self.exposure, &self.kelvin] {
            let own = times_of(nonlinear);
            if let (Some(a), Some(b)) = (own.iter().copied().reduce(f64::min), own.iter().copied().reduce(f64::max)) {
                // At most 100,000 codes: a longer range keeps the samples only.
                let codes = ((b - a) * tcps).floor();
                if codes <= 1e5 {
                    times.extend((0..=codes as u64).map(|k| a + k as f64 / tcps));
                }
            }
            times.extend(own);
        }
        times.sort_by(f64::total_cmp);
        times.dedup();
        let track = |s: &Option<Sampled<f64>>| s.as_ref().map(Sampled::track);
        let (color, intensity, exposure, kelvin) = (
            self.color.as_ref().map(Sampled::track),
            track(&self.intensity),
            track(&self.exposure),
            track(&self.kelvin),
        );
        values::linear_track(times.into_iter().map(|time| {
            let radiance = Terms::radiance(
                color.as_ref().map_or(DVec3::ONE, |c| c.sample(time)),
                intensity.as_ref().map_or(1.0, |c| c.sample(time)),
                exposure.as_ref().map_or(0.0, |c| c.sample(time)),
                kelvin.as_ref().map(|c| c.sample(time)),
            );
            (time, radiance * scale)
        }))
    }
}

/// The colour of a blackbody at `kelvin`, scaled to Rec. 709 luminance 1, as UsdLux defines
/// it (`UsdLuxBlackbodyTemperatureAsRgb`): a Catmull-Rom spline through the Rec. 709
/// chromaticities of John Walker's `specrend` at 1000-10000 K in 500 K steps, held beyond
/// the ends, negative lobes of the spline clamped to 0 after the scaling.
pub fn blackbody_rgb(kelvin: f64) -> DVec3 {
    // 1000 K, 1500 K, ... 10000 K (the first two extrapolated by specrend's author).
    const KNOTS: [[f64; 3]; 19] = [
        [1.0, 0.027490, 0.0],
        [1.0, 0.149664, 0.0],
        [1.0, 0.256644, 0.008095],
        [1.0, 0.372033, 0.067450],
        [1.0, 0.476725, 0.153601],
        [1.0, 0.570376, 0.259196],
        [1.0, 0.653480, 0.377155],
        [1.0, 0.726878, 0.501606],
        [1.0, 0.791543, 0.628050],
        [1.0, 0.848462, 0.753228],
        [1.0, 0.898581, 0.874905],
        [1.0, 0.942771, 0.991642],
        [0.906947, 0.890456, 1.0],
        [0.828247, 0.841838, 1.0],
        [0.765791, 0.801896, 1.0],
        [0.715255, 0.768579, 1.0],
        [0.673683, 0.740423, 1.0],
        [0.638992, 0.716359, 1.0],
        [0.609681, 0.695588, 1.0],
    ];
    let knot = |i: isize| DVec3::from(KNOTS[i.clamp(0, KNOTS.len() as isize - 1) as usize]);
    // Segment i runs from knot i to knot i + 1; 10000 K and above is the end knot.
    let x = ((kelvin - 1000.0) / 500.0).clamp(0.0, (KNOTS.len() - 1) as f64);
    let i = (x.floor() as isize).min(KNOTS.len() as isize - 1);
    let u = x - i as f64;
    let (p0, p1, p2, p3) = (knot(i - 1), knot(i), knot(i + 1), knot(i + 2));
    let rgb = 0.5
        * (((-p0 + 3.0 * p1 - 3.0 * p2 + p3) * u + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3)) * u * u
            + (p2 - p0) * u
            + 2.0 * p1);
    (rgb / rgb.dot(DVec3::new(0.2126, 0.7152, 0.0722))).max(DVec3::ZERO)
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// `UsdLux.BlackbodyTemperatureAsRgb` of usd-core 26.11 (Pixar's library), printed at these
    /// temperatures: below the table, on and between knots, past its end.
    #[test]
    fn blackbody_matches_usd_core() {
        let usd_core: [(f64, [f64; 3]); 8] = [
            (800.0, [4.305504322052002, 0.1183583065867424, 0.0]),
            (1000.0, [4.305504322052002, 0.1183583065867424, 0.0]),
            (1300.0, [3.5557541847229004, 0.34143778681755066, 0.0]),
            (3200.0, [1.6799052953720093, 0.865968644618988, 0.3256422281265259]),
            (6500.0, [1.0433334112167358, 0.9836244583129883, 1.0346132516860962]),
            (7777.0, [0.9585786461830139, 0.9910702705383301, 1.2104252576828003]),
            (10000.0, [0.871841311454773, 0.9946879148483276, 1.4299958944320679]),
            (12000.0, [0.871841311454773, 0.9946879148483276, 1.4299958944320679]),
        ];
        for (k, want) in usd_core {
            let got = blackbody_rgb(k);
            for c in 0..3 {
                // usd-core evaluates in f32.
                assert!((got[c] - want[c]).abs() <= 1e-6 * want[c].max(1.0), "{k} K: {got} vs {want:?}");
            }
        }
    }

    /// The point-like lights of the hand-made lights stage against usd-core's radiance for each
    /// (`emission_rgb` = color x intensity x 2^exposure, x the blackbody colour where enabled:
    /// tests/data/usd/refs/camera_lights/meta.json), including the one at 3200 K.
    #[test]
    fn light_radiance_matches_usd_core() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/usd");
        let stage = super::super::import(&root.join("assets/handmade/camera_lights.usda"), 0, 0).unwrap();
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(root.join("refs/camera_lights/meta.json")).unwrap()).unwrap();
        let mut checked = 0;
        for l in meta["lights"].as_array().unwrap() {
            let path = l["path"].as_str().unwrap();
            let s = &l["samples"][0];
            let want: Vec<f32> =
                s["emission_rgb"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect();
            let want = Vec3::new(want[0], want[1], want[2]);
            let Some(light) = stage.lights.iter().find(|x| x.node.is_some_and(|n| stage.nodes[n].name.ends_with(path)))
            else {
                continue;
            };
            let radius = s["inputs:radius"].as_f64().unwrap_or(0.5) as f32;
            let point = s["treatAsPoint"].as_bool().unwrap_or(false);
            // Sphere lights carry power: radiance x the disc the sphere shows (metres here).
            let disc = if point { 1.0 } else { std::f32::consts::PI * radius * radius };
            let got = match light.kind {
                LightKind::Distant { irradiance, .. } => irradiance,
                LightKind::Point { intensity, .. } | LightKind::Spot { intensity, .. } => intensity / disc,
            };
            assert!((got - want).abs().max_element() <= 1e-5 * want.max_element(), "{path}: {got} vs {want}");
            checked += 1;
        }
        assert_eq!(checked, 4, "the sun, the point, the 3200 K sphere and the spot");

        // The rect light's intensity goes 8 -> 16 over its time codes (normalize on: the
        // emission is the radiance over its 2 x 1 area), sampled by usd-core at 7 times.
        let tcps = meta["stage"]["timeCodesPerSecond"].as_f64().unwrap();
        let l = meta["lights"].as_array().unwrap().iter().find(|l| l["path"] == "/World/Lights/Rect").unwrap();
        let m = stage.materials.iter().position(|m| m.name.ends_with("/World/Lights/Rect")).unwrap();
        let track = stage.material_tracks[m].emission.as_ref().expect("an animated emission");
        for s in l["samples"].as_array().unwrap() {
            let time = s["time_code"].as_f64().unwrap() / tcps;
            let want = s["emission_rgb"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap());
            let area = s["inputs:width"].as_f64().unwrap() * s["inputs:height"].as_f64().unwrap();
            for (c, w) in want.enumerate() {
                let got = track.sample(time)[c] * area;
                assert!((got - w).abs() <= 1e-6 * w, "rect at {time} s: {got} vs {w}");
            }
        }
    }

    /// A `.usda` stage of `text` in a temporary folder (kept while the first value lives).
    fn stage_file(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("stage.usda");
        std::fs::write(&file, text).unwrap();
        (dir, file)
    }

    /// A point light's intensity and a sun's exposure, time-sampled, animate those lights
    /// through the scene's animation (a point light's intensity is its radiance: treatAsPoint).
    #[test]
    fn animated_point_and_distant_lights_have_tracks() {
        let (_dir, file) = stage_file(
            "#usda 1.0\n(\n    timeCodesPerSecond = 24\n)\n\ndef SphereLight \"Bulb\"\n{\n    \
             float inputs:intensity.timeSamples = {\n        0: 2,\n        24: 6,\n    }\n    bool treatAsPoint = 1\n}\n\n\
             def DistantLight \"Sun\"\n{\n    float inputs:intensity = 3\n    \
             float inputs:exposure.timeSamples = {\n        0: 0,\n        48: 1,\n    }\n}\n\n\
             def DistantLight \"Still\"\n{\n}\n",
        );
        let scene = crate::io::default_scene::for_usd(&file).unwrap().scene;
        assert_eq!(scene.lights.len(), 3);
        assert!(scene.warnings.iter().all(|w| !w.contains("held")), "{:?}", scene.warnings);
        let at = |t: f64, i: usize| scene.animation.evaluate(t).lights.get(i).copied().flatten();
        assert_eq!(at(0.5, 0), Some(DVec3::splat(4.0)), "halfway from 2 to 6");
        let sun = at(1.0, 1).expect("the sun animates");
        assert!((sun - DVec3::splat(3.0 * 0.5f64.exp2())).abs().max_element() < 1e-12, "{sun}");
        assert_eq!(at(1.0, 2), None, "a static light has no track");
        assert!(!scene.animation.is_static());
    }

    /// An exposure animated 0 -> 2 over 4 time codes is exact at each time code (2^x does not
    /// interpolate linearly between the samples), and a static light has no track.
    #[test]
    fn an_animated_exposure_is_keyed_per_time_code() {
        let (_dir, file) = stage_file(
            "#usda 1.0\n(\n    timeCodesPerSecond = 4\n)\n\ndef DiskLight \"Fade\"\n{\n    float inputs:intensity = 3\n    \
             float inputs:exposure.timeSamples = {\n        0: 0,\n        4: 2,\n    }\n}\n\ndef DiskLight \"Still\"\n{\n}\n",
        );
        let stage = super::super::import(&file, 0, 0).unwrap();
        let track = |name: &str| {
            let m = stage.materials.iter().position(|m| m.name.ends_with(name)).unwrap();
            stage.material_tracks[m].emission.clone()
        };
        assert!(track("Still").is_none());
        let fade = track("Fade").expect("the fading light animates");
        for code in 0..=4 {
            let want = 3.0 * (code as f64 * 0.5).exp2();
            let got = fade.sample(code as f64 / 4.0);
            assert!((got - DVec3::splat(want)).abs().max_element() < 1e-12, "code {code}: {got} vs {want}");
        }
    }
}
