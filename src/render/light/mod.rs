//! Lights, as a closed enum: emissive triangles (area lights), a distant sun (a delta
//! light), the constant environment. `sampler.rs` picks the area light a path vertex
//! samples.
//!
//! The integrator's strategy (see `integrator/path.rs`): at each vertex, one area light is
//! picked by the light sampler and a point on it sampled, MIS-weighted against BSDF sampling;
//! every delta light is evaluated with one shadow ray (it uses no random numbers); the
//! environment is found by BSDF sampling only.

pub mod sampler;

use glam::Vec3;

use crate::eval::World;

/// An emissive triangle: one-sided, emitting on its front (winding) side.
#[derive(Debug, Clone, Copy)]
pub struct AreaLight {
    pub p: [Vec3; 3],
    /// Unit front normal.
    pub normal: Vec3,
    pub radiance: Vec3,
    pub area: f32,
}

#[derive(Debug, Clone, Copy)]
pub enum Light {
    Area(AreaLight),
    /// Parallel light towards `direction` (unit, pointing at the light) with `irradiance`.
    Distant {
        direction: Vec3,
        irradiance: Vec3,
    },
    /// The same radiance from every direction, infinitely far away.
    Constant {
        radiance: Vec3,
    },
}

/// A sampled point on a light, with its density over the light's area.
#[derive(Debug, Clone, Copy)]
pub struct AreaSample {
    pub point: Vec3,
    /// Unit normal on the emitting side.
    pub normal: Vec3,
    pub radiance: Vec3,
}

/// Incident light from a delta light at a point: unit direction towards it, the distance
/// (infinite for a distant light) and the radiance (irradiance for a distant light) arriving.
#[derive(Debug, Clone, Copy)]
pub struct DeltaSample {
    pub wi: Vec3,
    pub dist: f32,
    pub li: Vec3,
}

impl Light {
    /// Whether the light is a Dirac delta (found only by sampling it, never by a ray).
    pub fn is_delta(&self) -> bool {
        match self {
            Light::Area(_) | Light::Constant { .. } => false,
            Light::Distant { .. } => true,
        }
    }

    /// A point on an area light for the 2D number `u`, uniform over its area; `None` for the
    /// other kinds.
    #[inline]
    pub fn sample_point(&self, u: (f32, f32)) -> Option<AreaSample> {
        match self {
            Light::Area(a) => Some(a.sample(u)),
            Light::Distant { .. } | Light::Constant { .. } => None,
        }
    }

    /// The area of an area light (0 for the others).
    pub fn area(&self) -> f32 {
        match self {
            Light::Area(a) => a.area,
            Light::Distant { .. } | Light::Constant { .. } => 0.0,
        }
    }

    /// Area times the mean of the radiance's channels: the emitted power up to a factor π,
    /// what the light sampler weighs by (area lights; 0 for the others).
    pub fn power(&self) -> f64 {
        match self {
            Light::Area(a) => {
                let le = a.radiance;
                a.area as f64 * (le.x + le.y + le.z) as f64 / 3.0
            }
            Light::Distant { .. } | Light::Constant { .. } => 0.0,
        }
    }

    /// The delta light's contribution at a point; `None` for the other kinds.
    #[inline]
    pub fn sample_delta(&self) -> Option<DeltaSample> {
        match *self {
            Light::Distant { direction, irradiance } => {
                Some(DeltaSample { wi: direction, dist: f32::INFINITY, li: irradiance })
            }
            Light::Area(_) | Light::Constant { .. } => None,
        }
    }

    /// Radiance a ray leaving along `dir` receives from an infinite light.
    #[inline]
    pub fn le(&self, _dir: Vec3) -> Vec3 {
        match *self {
            Light::Constant { radiance } => radiance,
            Light::Area(_) | Light::Distant { .. } => Vec3::ZERO,
        }
    }
}

impl AreaLight {
    /// Uniform point on the triangle from (u1, u2) (pbrt-v4's SampleUniformTriangle,
    /// area-preserving).
    #[inline]
    pub fn sample(&self, (u1, u2): (f32, f32)) -> AreaSample {
        let (b0, b1) = if u1 < u2 {
            let b0 = u1 / 2.0;
            (b0, u2 - b0)
        } else {
            let b1 = u2 / 2.0;
            (u1 - b1, b1)
        };
        let t = &self.p;
        AreaSample {
            point: b0 * t[0] + b1 * t[1] + (1.0 - b0 - b1) * t[2],
            normal: self.normal,
            radiance: self.radiance,
        }
    }
}

/// The lights of a world: area lights from its emissive materials, its delta lights, its
/// environment.
pub struct Lights {
    /// The area lights, in world-triangle order (the light sampler's indices).
    pub area: Vec<Light>,
    pub delta: Vec<Light>,
    pub environment: Light,
    /// For each world triangle, its area light index or u32::MAX.
    area_of: Vec<u32>,
}

impl Lights {
    pub fn new(world: &World, materials: &[super::material::Material]) -> Lights {
        let mut area = Vec::new();
        let mut area_of = vec![u32::MAX; world.triangles.len()];
        for (i, t) in world.triangles.iter().enumerate() {
            let le = materials[t.material as usize].emission();
            if le.max_element() <= 0.0 {
                continue;
            }
            let e = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]);
            area_of[i] = area.len() as u32;
            area.push(Light::Area(AreaLight { p: t.p, normal: e.normalize(), radiance: le, area: 0.5 * e.length() }));
        }
        let delta: Vec<Light> = world
            .lights
            .iter()
            .map(|l| match *l {
                crate::model::Light::Distant { direction, irradiance } => Light::Distant { direction, irradiance },
            })
            .collect();
        debug_assert!(delta.iter().all(Light::is_delta));
        Lights { area, delta, environment: Light::Constant { radiance: world.environment.radiance }, area_of }
    }

    /// The area light on world triangle `tri`, if it emits.
    #[inline]
    pub fn area_light_of(&self, tri: u32) -> Option<u32> {
        match self.area_of.get(tri as usize) {
            Some(&k) if k != u32::MAX => Some(k),
            _ => None,
        }
    }
}
