//! Lights, as a closed enum: emissive triangles (area lights, their radiance the material's
//! emission, textured or not), point and spot lights, a distant sun (a delta light, or a disc
//! of an angular diameter), and the environment (constant, or an HDR map importance-sampled
//! by luminance × sin θ). `sampler.rs` picks the light a path vertex samples, by power.
//!
//! The integrator (`integrator/path.rs`): at each vertex one light is picked and sampled
//! (`sample_li`), MIS-weighted against BSDF sampling with the power heuristic unless it is a
//! delta light; a BSDF-sampled ray that finds an emitter or escapes to an infinite light is
//! weighted the other way (`pdf_li`).

mod envmap;
pub mod sampler;

use std::f32::consts::PI;

use glam::Vec3;

pub use envmap::ImageEnv;

use super::material::Material;
use crate::eval::World;
use crate::eval::world::Motion;
use crate::model::LightKind;

/// An emissive triangle.
#[derive(Debug, Clone, Copy)]
pub struct AreaLight {
    pub triangle: u32,
    pub p: [Vec3; 3],
    /// Unit front normal.
    pub normal: Vec3,
    pub area: f32,
    /// Emits on both sides (else only towards the front).
    pub two_sided: bool,
    /// Emission without a texture, or the texture's mean times it (for the power).
    pub mean_radiance: Vec3,
}

#[derive(Debug, Clone)]
pub enum Light {
    Area(AreaLight),
    Point {
        position: Vec3,
        intensity: Vec3,
    },
    Spot {
        position: Vec3,
        direction: Vec3,
        intensity: Vec3,
        cos_inner: f32,
        cos_outer: f32,
    },
    /// A delta sun: `direction` towards it.
    Distant {
        direction: Vec3,
        irradiance: Vec3,
    },
    /// A sun disc of half-angle acos(cos_max), uniform radiance.
    Sun {
        direction: Vec3,
        radiance: Vec3,
        cos_max: f32,
        t: Vec3,
        b: Vec3,
    },
    /// The same radiance from every direction.
    Constant {
        radiance: Vec3,
    },
    Image(Box<ImageEnv>),
}

/// Light arriving at a point from a sampled point or direction of a light.
#[derive(Debug, Clone, Copy)]
pub struct LightSample {
    /// Unit direction towards the light.
    pub wi: Vec3,
    /// Distance to the sampled point (infinite for lights at infinity).
    pub dist: f32,
    /// Incident radiance (for a delta light: the incident irradiance or intensity / r²).
    pub li: Vec3,
    /// Solid-angle density of `wi` (1 for a delta light), without the light's pick probability.
    pub pdf: f32,
    pub delta: bool,
}

/// What light samples need from the frame's world: geometry and materials (for textured
/// emission).
pub struct LightCtx<'a> {
    pub world: &'a World,
    pub materials: &'a [Material],
    /// The geometry's motion over the shutter, if it moves, and the ray's time in it:
    /// emissive triangles are sampled where they are at that time.
    pub motion: Option<&'a Motion>,
    pub time: f32,
}

impl LightCtx<'_> {
    /// Area light `a` as it is at the ray's time.
    #[inline]
    fn area_at(&self, a: &AreaLight) -> AreaLight {
        match self.motion {
            None => *a,
            Some(m) => {
                let p = m.triangle(&self.world.triangles[a.triangle as usize], self.time);
                let e = (p[1] - p[0]).cross(p[2] - p[0]);
                AreaLight { p, normal: e.normalize(), area: 0.5 * e.length(), ..*a }
            }
        }
    }
}

impl Light {
    /// At infinity: found by rays that escape (`le`).
    pub fn is_infinite(&self) -> bool {
        matches!(self, Light::Sun { .. } | Light::Constant { .. } | Light::Image(_))
    }

    /// Emitted power, up to the same constant for every kind (the mean of the channels), for
    /// the light sampler. `radius` bounds the scene (lights at infinity illuminate a disc of it).
    pub fn power(&self, radius: f32) -> f64 {
        let mean = |c: Vec3| ((c.x + c.y + c.z) / 3.0) as f64;
        let r2 = (radius * radius) as f64;
        let pi = std::f64::consts::PI;
        match self {
            Light::Area(a) => a.area as f64 * mean(a.mean_radiance) * if a.two_sided { 2.0 } else { 1.0 },
            Light::Point { intensity, .. } => 4.0 * pi * mean(*intensity),
            Light::Spot { intensity, cos_inner, cos_outer, .. } => {
                2.0 * pi * mean(*intensity) * (1.0 - 0.5 * (*cos_inner + *cos_outer) as f64)
            }
            Light::Distant { irradiance, .. } => pi * r2 * mean(*irradiance),
            Light::Sun { radiance, cos_max, .. } => {
                pi * r2 * mean(*radiance) * pi * (1.0 - (*cos_max * *cos_max) as f64)
            }
            Light::Constant { radiance } => 4.0 * pi * pi * r2 * mean(*radiance),
            Light::Image(e) => 4.0 * pi * pi * r2 * e.mean_radiance(),
        }
    }

    /// Samples light arriving at `p` with the 2D number `u`; `None` if it carries none.
    #[inline]
    pub fn sample_li(&self, ctx: &LightCtx, p: Vec3, u: (f32, f32)) -> Option<LightSample> {
        match self {
            Light::Area(a) => {
                let a = &ctx.area_at(a);
                let (q, bary) = a.sample_point(u);
                let to = q - p;
                let dist2 = to.length_squared();
                let dist = dist2.sqrt();
                if dist <= 0.0 {
                    return None;
                }
                let wi = to / dist;
                let cos_l = -wi.dot(a.normal);
                if !(cos_l > 0.0 || (a.two_sided && cos_l < 0.0)) {
                    return None;
                }
                let li = area_radiance(ctx, a, bary);
                let pdf = dist2 / (cos_l.abs() * a.area);
                pdf.is_finite().then_some(LightSample { wi, dist, li, pdf, delta: false })
            }
            Light::Point { position, intensity } => {
                let to = *position - p;
                let d2 = to.length_squared();
                let dist = d2.sqrt();
                (dist > 0.0).then(|| LightSample { wi: to / dist, dist, li: *intensity / d2, pdf: 1.0, delta: true })
            }
            Light::Spot { position, direction, intensity, cos_inner, cos_outer } => {
                let to = *position - p;
                let d2 = to.length_squared();
                let dist = d2.sqrt();
                if dist <= 0.0 {
                    return None;
                }
                let wi = to / dist;
                let fall = spot_falloff(-wi.dot(*direction), *cos_inner, *cos_outer);
                (fall > 0.0).then(|| LightSample { wi, dist, li: *intensity * (fall / d2), pdf: 1.0, delta: true })
            }
            Light::Distant { direction, irradiance } => {
                Some(LightSample { wi: *direction, dist: f32::INFINITY, li: *irradiance, pdf: 1.0, delta: true })
            }
            Light::Sun { direction, radiance, cos_max, t, b } => {
                // Uniform in the cone.
                let cos = 1.0 - u.0 * (1.0 - cos_max);
                let sin = (1.0 - cos * cos).max(0.0).sqrt();
                let (sp, cp) = crate::math::trig::sin_cos_turns(u.1);
                let wi = (*t * (sin * cp) + *b * (sin * sp) + *direction * cos).normalize();
                let pdf = 1.0 / (2.0 * PI * (1.0 - cos_max));
                Some(LightSample { wi, dist: f32::INFINITY, li: *radiance, pdf, delta: false })
            }
            Light::Constant { radiance } => {
                let wi = uniform_sphere(u);
                Some(LightSample { wi, dist: f32::INFINITY, li: *radiance, pdf: 1.0 / (4.0 * PI), delta: false })
            }
            Light::Image(e) => {
                let (wi, pdf, li) = e.sample(u)?;
                Some(LightSample { wi, dist: f32::INFINITY, li, pdf, delta: false })
            }
        }
    }

    /// The solid-angle density with which `sample_li` from `p` gives the direction `wi` that
    /// reaches this light (an area light at distance `dist` with cosine `cos_l` between its
    /// normal and -wi; ignored by the others).
    #[inline]
    pub fn pdf_li(&self, ctx: &LightCtx, wi: Vec3, dist: f32, cos_l: f32) -> f32 {
        match self {
            Light::Area(a) => dist * dist / (cos_l.abs() * ctx.area_at(a).area),
            Light::Point { .. } | Light::Spot { .. } | Light::Distant { .. } => 0.0,
            Light::Sun { direction, cos_max, .. } => {
                if wi.dot(*direction) >= *cos_max {
                    1.0 / (2.0 * PI * (1.0 - cos_max))
                } else {
                    0.0
                }
            }
            Light::Constant { .. } => 1.0 / (4.0 * PI),
            Light::Image(e) => e.pdf(wi),
        }
    }

    /// Radiance a ray escaping along `dir` receives from a light at infinity.
    #[inline]
    pub fn le(&self, dir: Vec3) -> Vec3 {
        match self {
            Light::Sun { direction, radiance, cos_max, .. } => {
                if dir.dot(*direction) >= *cos_max {
                    *radiance
                } else {
                    Vec3::ZERO
                }
            }
            Light::Constant { radiance } => *radiance,
            Light::Image(e) => e.le(dir),
            Light::Area(_) | Light::Point { .. } | Light::Spot { .. } | Light::Distant { .. } => Vec3::ZERO,
        }
    }

    /// `(le(dir), pdf_li(dir))` for a light at infinity, which an environment map computes
    /// from one (u, v) (an atan2 and an acos fewer).
    #[inline]
    pub fn le_pdf(&self, ctx: &LightCtx, dir: Vec3) -> (Vec3, f32) {
        match self {
            Light::Image(e) => e.le_pdf(dir),
            _ => (self.le(dir), self.pdf_li(ctx, dir, 0.0, 1.0)),
        }
    }
}

/// KHR_lights_punctual's smooth spot falloff (squared), by the cosine to the spot's axis.
#[inline]
pub fn spot_falloff(cos: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    let scale = 1.0 / (cos_inner - cos_outer).max(1e-3);
    let x = ((cos - cos_outer) * scale).clamp(0.0, 1.0);
    x * x
}

/// Uniform on the unit sphere.
#[inline]
pub fn uniform_sphere((u1, u2): (f32, f32)) -> Vec3 {
    let z = 1.0 - 2.0 * u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = crate::math::trig::sin_cos_turns(u2);
    Vec3::new(r * c, r * s, z)
}

impl AreaLight {
    /// A uniform point on the triangle (pbrt-v4's SampleUniformTriangle, area-preserving),
    /// with its barycentrics (b0, b1, b2) for the vertices.
    #[inline]
    pub fn sample_point(&self, (u1, u2): (f32, f32)) -> (Vec3, [f32; 3]) {
        let (b0, b1) = if u1 < u2 {
            let b0 = u1 / 2.0;
            (b0, u2 - b0)
        } else {
            let b1 = u2 / 2.0;
            (u1 - b1, b1)
        };
        let b2 = 1.0 - b0 - b1;
        let t = &self.p;
        (b0 * t[0] + b1 * t[1] + b2 * t[2], [b0, b1, b2])
    }
}

/// The emitted radiance at barycentrics `bary` of an area light's triangle.
#[inline]
fn area_radiance(ctx: &LightCtx, a: &AreaLight, bary: [f32; 3]) -> Vec3 {
    let tri = &ctx.world.triangles[a.triangle as usize];
    let m = &ctx.materials[tri.material as usize];
    let (uv0, uv1) = super::interaction::interpolate_uvs(ctx.world, tri, bary);
    m.emission_at(uv0, uv1)
}

/// The light a placed light kind makes.
fn placed(kind: LightKind) -> Light {
    match kind {
        LightKind::Point { position, intensity } => Light::Point { position, intensity },
        LightKind::Spot { position, direction, intensity, inner_angle, outer_angle } => Light::Spot {
            position,
            direction: direction.normalize(),
            intensity,
            cos_inner: inner_angle.cos(),
            cos_outer: outer_angle.cos(),
        },
        LightKind::Distant { direction, irradiance, angle } => {
            let half = 0.5 * angle;
            if half <= 0.0 {
                Light::Distant { direction, irradiance }
            } else {
                // E = L π sin² θmax on a surface facing the disc.
                let s = half.sin();
                let (t, b) = super::bsdf::basis(direction);
                Light::Sun { direction, radiance: irradiance / (PI * s * s), cos_max: half.cos(), t, b }
            }
        }
    }
}

/// The lights of a world, and the per-triangle index of its area lights.
pub struct Lights {
    pub all: Vec<Light>,
    /// For each world triangle, its light index or u32::MAX.
    area_of: Vec<u32>,
    /// Indices of the lights at infinity (found by escaping rays).
    pub infinite: Vec<u32>,
    /// Bounding-sphere radius of the geometry.
    pub radius: f32,
    /// Per light of `all`, its placements at the motion steps when lights move during the
    /// shutter (empty when none does).
    moving: Vec<Option<Vec<LightKind>>>,
}

/// A placed light between two placements: positions lerped, directions lerped and
/// renormalised (exact at the steps; a light's own node motion is rarely fast enough within
/// a shutter for the chord to matter), intensities and angles lerped.
fn lerp_kind(a: LightKind, b: LightKind, f: f32) -> LightKind {
    let dir = |x: Vec3, y: Vec3| x.lerp(y, f).normalize_or(x);
    match (a, b) {
        (LightKind::Point { position: p0, intensity: i0 }, LightKind::Point { position: p1, intensity: i1 }) => {
            LightKind::Point { position: p0.lerp(p1, f), intensity: i0.lerp(i1, f) }
        }
        (
            LightKind::Spot { position: p0, direction: d0, intensity: i0, inner_angle: a0, outer_angle: o0 },
            LightKind::Spot { position: p1, direction: d1, intensity: i1, inner_angle: a1, outer_angle: o1 },
        ) => LightKind::Spot {
            position: p0.lerp(p1, f),
            direction: dir(d0, d1),
            intensity: i0.lerp(i1, f),
            inner_angle: a0 + (a1 - a0) * f,
            outer_angle: o0 + (o1 - o0) * f,
        },
        (
            LightKind::Distant { direction: d0, irradiance: e0, angle: a0 },
            LightKind::Distant { direction: d1, irradiance: e1, angle: a1 },
        ) => LightKind::Distant { direction: dir(d0, d1), irradiance: e0.lerp(e1, f), angle: a0 + (a1 - a0) * f },
        // A light does not change kind between steps; keep the first if it ever did.
        (a, _) => a,
    }
}

impl Lights {
    /// Light `k` at `time` in the shutter: itself unless it moves.
    #[inline]
    pub fn at(&self, k: usize, time: f32) -> std::borrow::Cow<'_, Light> {
        match self.moving.get(k) {
            Some(Some(steps)) => {
                let (s, f) = crate::eval::world::Motion::segment(steps.len(), time);
                std::borrow::Cow::Owned(placed(lerp_kind(steps[s], steps[s + 1], f)))
            }
            _ => std::borrow::Cow::Borrowed(&self.all[k]),
        }
    }

    pub fn new(world: &World, materials: &[Material]) -> Lights {
        let mut all = Vec::new();
        let mut area_of = vec![u32::MAX; world.triangles.len()];
        for (i, t) in world.triangles.iter().enumerate() {
            let m = &materials[t.material as usize];
            let mean = m.mean_emission();
            if mean.max_element() <= 0.0 {
                continue;
            }
            let e = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]);
            area_of[i] = all.len() as u32;
            all.push(Light::Area(AreaLight {
                triangle: i as u32,
                p: t.p,
                normal: e.normalize(),
                area: 0.5 * e.length(),
                two_sided: m.emits_both_sides(),
                mean_radiance: mean,
            }));
        }
        let first_placed = all.len();
        for l in &world.lights {
            all.push(placed(l.0));
        }
        let env = &world.environment;
        match &env.map {
            Some(map) => all.push(Light::Image(Box::new(ImageEnv::new(map.clone(), env.scale, env.rotation_y)))),
            None if env.radiance.max_element() > 0.0 => all.push(Light::Constant { radiance: env.radiance }),
            None => {}
        }
        let infinite = all.iter().enumerate().filter(|(_, l)| l.is_infinite()).map(|(i, _)| i as u32).collect();
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for t in &world.triangles {
            for p in t.p {
                (lo, hi) = (lo.min(p), hi.max(p));
            }
        }
        let radius = if lo.is_finite() { 0.5 * (hi - lo).length() } else { 1.0 };
        let mut moving = Vec::new();
        if let Some(m) = world.motion.as_ref().filter(|m| !m.lights.is_empty()) {
            moving = vec![None; all.len()];
            for j in 0..world.lights.len() {
                let steps: Vec<LightKind> = m.lights.iter().map(|ls| ls[j].0).collect();
                if steps.windows(2).any(|w| w[0] != w[1]) {
                    moving[first_placed + j] = Some(steps);
                }
            }
        }
        Lights { all, area_of, infinite, radius: radius.max(1e-3), moving }
    }

    /// Some light moves during the shutter.
    pub fn moves(&self) -> bool {
        self.moving.iter().any(Option::is_some)
    }

    /// The light on world triangle `tri`, if it emits.
    #[inline]
    pub fn area_light_of(&self, tri: u32) -> Option<u32> {
        match self.area_of.get(tri as usize) {
            Some(&k) if k != u32::MAX => Some(k),
            _ => None,
        }
    }
}
