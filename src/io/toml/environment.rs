//! `[environment]` (a constant sky or an HDR map, and an optional sun) and `[[light]]`
//! (point, spot and directional lights, optionally riding on a node).

use std::path::Path;
use std::sync::Arc;

use glam::DVec3;

use super::doc::{Ctx, Seg};
use super::objects::v3;
use super::schema::{EnvironmentSpec, LightSpec, LightType};
use crate::io::error::SceneError;
use crate::io::images;
use crate::model::{Environment, Light, LightKind};
use Seg::{I, K};

pub(super) fn environment(ctx: &Ctx, dir: &Path, e: &EnvironmentSpec) -> Result<(Environment, Vec<Light>), SceneError> {
    let at = |k| [K("environment"), K(k)];
    ctx.non_negative(&at("radiance"), &e.radiance)?;
    ctx.non_negative(&at("scale"), &[e.scale])?;
    ctx.finite(&at("rotation"), &[e.rotation])?;
    let mut lights = Vec::new();
    match (e.sun_direction, e.sun_irradiance) {
        (None, None) => {}
        (Some(d), Some(irr)) => {
            ctx.finite(&at("sun_direction"), &d)?;
            ctx.non_negative(&at("sun_irradiance"), &irr)?;
            if !(0.0..90.0).contains(&e.sun_angle) {
                return Err(ctx.err(&at("sun_angle"), format!("expected degrees in [0, 90), found {}", e.sun_angle)));
            }
            let d = DVec3::from(d);
            if d.length() < 1e-12 {
                return Err(ctx.err(&at("sun_direction"), "expected a non-zero direction"));
            }
            lights.push(Light {
                kind: LightKind::Distant {
                    direction: d.normalize().as_vec3(),
                    irradiance: v3(irr),
                    angle: e.sun_angle.to_radians() as f32,
                },
                node: None,
            });
        }
        (Some(_), None) => return Err(ctx.err(&at("sun_direction"), "a sun needs `sun_irradiance` too")),
        (None, Some(_)) => return Err(ctx.err(&at("sun_irradiance"), "a sun needs `sun_direction` too")),
    }
    let map = match &e.map {
        None => None,
        Some(f) => {
            let full = dir.join(f);
            if !full.is_file() {
                return Err(ctx.err(
                    &at("map"),
                    format!("environment map not found: {} (paths are relative to the scene file)", full.display()),
                ));
            }
            Some(Arc::new(images::load_envmap(&full).map_err(|err| ctx.err(&at("map"), err.to_string()))?))
        }
    };
    let env = Environment {
        radiance: v3(e.radiance),
        map,
        scale: e.scale as f32,
        rotation_y: e.rotation.to_radians() as f32,
    };
    Ok((env, lights))
}

/// The `[[light]]` tables; `node_ref` resolves a node name.
pub(super) fn lights(
    ctx: &Ctx,
    specs: &[LightSpec],
    node_ref: super::objects::NodeRef,
) -> Result<Vec<Light>, SceneError> {
    let mut out = Vec::new();
    for (i, l) in specs.iter().enumerate() {
        let p = |k| [K("light"), I(i), K(k)];
        ctx.finite(&p("position"), &l.position)?;
        ctx.non_negative(&p("color"), &l.color)?;
        ctx.non_negative(&p("intensity"), &[l.intensity])?;
        let direction = |default: Option<DVec3>| -> Result<glam::Vec3, SceneError> {
            let d = match (l.direction, default) {
                (Some(d), _) => {
                    ctx.finite(&p("direction"), &d)?;
                    DVec3::from(d)
                }
                (None, Some(d)) => d,
                (None, None) => return Err(ctx.err(&p("direction"), "this light needs a `direction`")),
            };
            if d.length() < 1e-12 {
                return Err(ctx.err(&p("direction"), "expected a non-zero direction"));
            }
            Ok(d.normalize().as_vec3())
        };
        let power = v3(l.color) * l.intensity as f32;
        let position = v3(l.position);
        let kind = match l.kind {
            LightType::Point => LightKind::Point { position, intensity: power },
            LightType::Spot => {
                if !(l.outer_angle > 0.0 && l.outer_angle <= 90.0) {
                    return Err(
                        ctx.err(&p("outer_angle"), format!("expected degrees in (0, 90], found {}", l.outer_angle))
                    );
                }
                if !(0.0..=l.outer_angle).contains(&l.inner_angle) {
                    return Err(ctx.err(
                        &p("inner_angle"),
                        format!("expected degrees in [0, outer_angle = {}], found {}", l.outer_angle, l.inner_angle),
                    ));
                }
                LightKind::Spot {
                    position,
                    // A light on a node shines along the node's -Z, as glTF's do.
                    direction: direction(l.node.as_ref().map(|_| DVec3::NEG_Z))?,
                    intensity: power,
                    inner_angle: l.inner_angle.to_radians() as f32,
                    outer_angle: l.outer_angle.to_radians() as f32,
                }
            }
            LightType::Directional => {
                if !(0.0..90.0).contains(&l.angle) {
                    return Err(ctx.err(&p("angle"), format!("expected degrees in [0, 90), found {}", l.angle)));
                }
                // `direction` is the way the light travels; the model stores the way to the sun.
                LightKind::Distant {
                    direction: -direction(l.node.as_ref().map(|_| DVec3::NEG_Z))?,
                    irradiance: power,
                    angle: l.angle.to_radians() as f32,
                }
            }
        };
        let node = match &l.node {
            Some(n) => Some(node_ref(&p("node"), n)?),
            None => None,
        };
        out.push(Light { kind, node });
    }
    Ok(out)
}
