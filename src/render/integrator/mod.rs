//! Integrators: radiance along a camera ray. `path.rs` is the path tracer (NEE + MIS);
//! `aov.rs` the surface at a pixel's centre, for the geometric AOV layers.

pub(crate) mod aov;
pub(crate) mod lanes;
mod path;

use glam::Vec3;

/// What one camera sample returns.
#[derive(Debug, Clone, Copy)]
pub struct PathResult {
    pub radiance: Vec3,
    /// The first surface hit's albedo and shading normal, if the path hit one that reflects.
    pub first: Option<FirstHit>,
    /// The camera ray hit a surface (for the alpha AOV).
    pub hit: bool,
}

#[derive(Debug, Clone, Copy)]
pub struct FirstHit {
    pub albedo: Vec3,
    pub normal: Vec3,
}
