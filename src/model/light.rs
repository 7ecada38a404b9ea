//! Lights other than emissive surfaces (which are materials), and the environment.

use std::sync::Arc;

use glam::Vec3;

/// A light. Positions and directions are in the space of `node` (world space without one),
/// so a light can ride on an animated node (KHR_lights_punctual lights do: their direction
/// is the node's -Z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    pub node: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    /// Isotropic: `intensity` in W/sr per channel.
    Point { position: Vec3, intensity: Vec3 },
    /// A point emitting into a cone about `direction` (the way it shines), with
    /// KHR_lights_punctual's smooth falloff between the inner and outer cone angles.
    Spot { position: Vec3, direction: Vec3, intensity: Vec3, inner_angle: f32, outer_angle: f32 },
    /// A sun: light from one direction, `irradiance` (W/m² per channel) on a surface facing
    /// it; a disc of `angle` (angular diameter, radians) or, at 0, a delta light.
    Distant { direction: Vec3, irradiance: Vec3, angle: f32 },
}

impl LightKind {
    /// The unit direction towards a distant light (`direction` stores where it comes from).
    pub fn is_distant(&self) -> bool {
        matches!(self, LightKind::Distant { .. })
    }
}

/// Light arriving from infinitely far away.
#[derive(Debug, Clone)]
pub struct Environment {
    /// Constant radiance from every direction (ignored where `map` is given).
    pub radiance: Vec3,
    pub map: Option<Arc<EnvMap>>,
    /// Multiplies the map's radiance.
    pub scale: f32,
    /// Rotation about +y, radians: a positive angle turns the map's +z towards world +x.
    pub rotation_y: f32,
}

impl Environment {
    /// The same radiance from every direction.
    pub fn constant(radiance: Vec3) -> Environment {
        Environment { radiance, map: None, scale: 1.0, rotation_y: 0.0 }
    }
}

impl Default for Environment {
    fn default() -> Self {
        Environment::constant(Vec3::ZERO)
    }
}

/// A lat-long (equirectangular) environment map of linear RGB radiance: column i at
/// φ = 2π (i + ½) / W with φ = atan2(x, -z) (the centre column looks along +z), row j at
/// θ = π j / (H - 1) (row 0 straight up): Mitsuba 3's `envmap` mapping.
#[derive(Debug, Clone)]
pub struct EnvMap {
    pub width: u32,
    pub height: u32,
    /// RGB triples, rows top to bottom.
    pub texels: Vec<f32>,
}
