//! `[environment]`: the constant sky and an optional sun (a distant light).

use glam::DVec3;

use super::doc::{Ctx, Seg};
use super::objects::v3;
use super::schema::EnvironmentSpec;
use crate::io::error::SceneError;
use crate::model::{Environment, Light};
use Seg::K;

pub(super) fn environment(ctx: &Ctx, e: &EnvironmentSpec) -> Result<(Environment, Vec<Light>), SceneError> {
    let at = |k| [K("environment"), K(k)];
    ctx.non_negative(&at("radiance"), &e.radiance)?;
    let mut lights = Vec::new();
    match (e.sun_direction, e.sun_irradiance) {
        (None, None) => {}
        (Some(d), Some(irr)) => {
            ctx.finite(&at("sun_direction"), &d)?;
            ctx.non_negative(&at("sun_irradiance"), &irr)?;
            let d = DVec3::from(d);
            if d.length() < 1e-12 {
                return Err(ctx.err(&at("sun_direction"), "expected a non-zero direction"));
            }
            lights.push(Light::Distant { direction: d.normalize().as_vec3(), irradiance: v3(irr) });
        }
        (Some(_), None) => return Err(ctx.err(&at("sun_direction"), "a sun needs `sun_irradiance` too")),
        (None, Some(_)) => return Err(ctx.err(&at("sun_irradiance"), "a sun needs `sun_direction` too")),
    }
    Ok((Environment { radiance: v3(e.radiance) }, lights))
}
