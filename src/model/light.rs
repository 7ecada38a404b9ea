//! Lights other than emissive surfaces (which are materials), and the environment.

use glam::Vec3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Light {
    /// A sun: parallel light from one direction (a delta light).
    Distant {
        /// Unit direction towards the light.
        direction: Vec3,
        /// Irradiance on a surface facing it (W m^-2 per channel).
        irradiance: Vec3,
    },
}

/// Light arriving from infinitely far away.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Environment {
    /// Constant radiance from every direction.
    pub radiance: Vec3,
}
