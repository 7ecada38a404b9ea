//! Integrators: radiance along camera rays. `pixels.rs` takes a frame's pixels, a pixel's
//! samples and their camera rays to `path.rs`, the path tracer (NEE + MIS), written once over
//! the lane width; `aov.rs` the surface at a pixel's centre, for the geometric AOV layers.

pub(crate) mod aov;
mod path;
pub(crate) mod pixels;
#[cfg(test)]
mod tests;

use glam::Vec3;

/// What one camera sample returns.
#[derive(Debug, Clone, Copy)]
pub struct PathResult {
    pub radiance: Vec3,
    /// The first surface hit's albedo, shading normal and distance, if the path hit one that
    /// reflects.
    pub first: Option<FirstHit>,
    /// The camera ray hit a surface (for the alpha AOV).
    pub hit: bool,
}

impl PathResult {
    /// Nothing (a lane past a batch's samples).
    pub const NONE: PathResult = PathResult { radiance: Vec3::ZERO, first: None, hit: false };
}

#[derive(Debug, Clone, Copy)]
pub struct FirstHit {
    pub albedo: Vec3,
    pub normal: Vec3,
    /// Distance along the camera ray.
    pub depth: f32,
}
