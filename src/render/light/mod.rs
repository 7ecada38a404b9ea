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

use std::borrow::Cow;
use std::f32::consts::PI;

use glam::Vec3;

pub use envmap::ImageEnv;

use super::material::Material;
use crate::eval::World;
use crate::eval::world::Motion;
use crate::model::LightKind;
use crate::simd::lanes::{MAX, Mask, Real, Soa3, V3, lanes_of};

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
    /// The radiance everywhere on it, if it has no texture.
    pub radiance: Option<Vec3>,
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

/// Light arriving at points from sampled points or directions of lights, a lane each.
#[derive(Debug, Clone, Copy)]
pub struct LightSamples<F: Real> {
    /// Unit directions towards the lights.
    pub wi: V3<F>,
    /// Distances to the sampled points (infinite for lights at infinity).
    pub dist: F,
    /// Incident radiance (for a delta light: the incident irradiance or intensity / r²).
    pub li: V3<F>,
    /// Solid-angle densities of `wi` (1 for a delta light), without the lights' pick
    /// probabilities.
    pub pdf: F,
    pub delta: F::M,
    /// The lane's sample carries light.
    pub valid: F::M,
}

/// What light samples need from the frame's world: geometry and materials (for textured
/// emission).
pub struct LightCtx<'a> {
    pub world: &'a World,
    pub materials: &'a [Material],
    /// The geometry's motion over the shutter, if it moves: emissive triangles are sampled
    /// where they are at a ray's time.
    pub motion: Option<&'a Motion>,
}

impl LightCtx<'_> {
    /// Area light `a` as it is at `time`.
    #[inline]
    fn area_at(&self, a: &AreaLight, time: f32) -> AreaLight {
        match self.motion {
            None => *a,
            Some(m) => {
                let p = m.triangle(&self.world.triangles[a.triangle as usize], time);
                let e = (p[1] - p[0]).cross(p[2] - p[0]);
                AreaLight { p, normal: e.normalize(), area: 0.5 * e.length(), ..*a }
            }
        }
    }
}

/// The variants of `Light`, for the lanes' dispatch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Area,
    Point,
    Spot,
    Distant,
    Sun,
    Constant,
    Image,
}

impl Kind {
    /// Every kind, in the order of their discriminants.
    const ALL: [Kind; 7] = [Kind::Area, Kind::Point, Kind::Spot, Kind::Distant, Kind::Sun, Kind::Constant, Kind::Image];
}

impl Light {
    /// At infinity: found by rays that escape (`le`).
    pub fn is_infinite(&self) -> bool {
        match self.kind() {
            Kind::Sun | Kind::Constant | Kind::Image => true,
            Kind::Area | Kind::Point | Kind::Spot | Kind::Distant => false,
        }
    }

    #[inline(always)]
    fn kind(&self) -> Kind {
        match self {
            Light::Area(_) => Kind::Area,
            Light::Point { .. } => Kind::Point,
            Light::Spot { .. } => Kind::Spot,
            Light::Distant { .. } => Kind::Distant,
            Light::Sun { .. } => Kind::Sun,
            Light::Constant { .. } => Kind::Constant,
            Light::Image(_) => Kind::Image,
        }
    }

    /// An emissive triangle (which the light sampler weighs by area in `area` mode).
    pub fn is_area(&self) -> bool {
        match self.kind() {
            Kind::Area => true,
            Kind::Point | Kind::Spot | Kind::Distant | Kind::Sun | Kind::Constant | Kind::Image => false,
        }
    }

    /// Shadow rays from points close together towards it point nearly the same way (it is a
    /// point, an emitting triangle or a sun), so that they may be traced as a packet; an
    /// environment's samples go every way.
    pub fn focused(&self) -> bool {
        match self.kind() {
            Kind::Area | Kind::Point | Kind::Spot | Kind::Distant | Kind::Sun => true,
            Kind::Constant | Kind::Image => false,
        }
    }

    /// The constant environment, which the light sampler never picks.
    pub fn is_constant(&self) -> bool {
        match self.kind() {
            Kind::Constant => true,
            Kind::Area | Kind::Point | Kind::Spot | Kind::Distant | Kind::Sun | Kind::Image => false,
        }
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

    /// The solid-angle density with which sampling from a point gives the direction that
    /// reaches this emissive triangle at distance `dist` with cosine `cos_l` between its
    /// normal and the direction (0 for the other kinds: a BSDF-sampled ray that hits a
    /// surface found no other light), at `time`.
    #[inline]
    pub fn pdf_hit(&self, ctx: &LightCtx, dist: f32, cos_l: f32, time: f32) -> f32 {
        match self {
            Light::Area(a) => dist * dist / (cos_l.abs() * ctx.area_at(a, time).area),
            Light::Point { .. }
            | Light::Spot { .. }
            | Light::Distant { .. }
            | Light::Sun { .. }
            | Light::Constant { .. }
            | Light::Image(_) => 0.0,
        }
    }
}

impl Lights {
    /// Lane j's light, `ks[j]`, at its time: a reference to `all`, or to the lane's entry of
    /// `moved` where the light moves during the shutter; and per kind (`Kind::ALL`'s order)
    /// the lanes whose light is of it.
    #[inline(always)]
    fn lanes_of_lights<'a>(
        &'a self,
        ks: &[u32; MAX],
        live: u32,
        time: &[f32; MAX],
        moved: &'a mut [Option<Light>; MAX],
    ) -> ([Option<&'a Light>; MAX], [u32; Kind::ALL.len()]) {
        let (mut out, mut of_kind) = ([None; MAX], [0u32; Kind::ALL.len()]);
        if !self.moving.is_empty() {
            for j in lanes_of(live) {
                if let Cow::Owned(l) = self.at(ks[j] as usize, time[j]) {
                    moved[j] = Some(l);
                }
            }
        }
        for j in lanes_of(live) {
            let l = moved[j].as_ref().unwrap_or(&self.all[ks[j] as usize]);
            of_kind[l.kind() as usize] |= 1 << j;
            out[j] = Some(l);
        }
        (out, of_kind)
    }

    /// Samples, in each lane of `live`, light `ks[j]` arriving at `p` with the 2D number `u`,
    /// at the lane's `time`: each kind of light among the lanes once, its parameters gathered
    /// from the lanes that have it.
    #[inline(always)]
    pub fn sample<F: Real>(
        &self,
        ctx: &LightCtx,
        ks: &[u32; MAX],
        p: V3<F>,
        u: (F, F),
        live: u32,
        time: &[f32; MAX],
    ) -> LightSamples<F> {
        let mut moved = [const { None }; MAX];
        let (lights, of_kind) = self.lanes_of_lights(ks, live, time, &mut moved);
        let light = |j: usize| lights[j];
        let one_kind = of_kind.iter().filter(|&&b| b != 0).count() == 1;
        let mut s = LightSamples {
            wi: V3::zero(),
            dist: F::zero(),
            li: V3::zero(),
            pdf: F::zero(),
            delta: F::M::splat(false),
            valid: F::M::splat(false),
        };
        for (i, &kind) in Kind::ALL.iter().enumerate() {
            let bits = of_kind[i];
            if bits == 0 {
                continue;
            }
            let k = match kind {
                Kind::Area => sample_area(ctx, &lights, p, u, bits, time),
                Kind::Point | Kind::Spot => sample_point_spot(&lights, p, bits),
                Kind::Distant => {
                    let d = |j: usize| match light(j) {
                        Some(Light::Distant { direction, irradiance }) => (*direction, *irradiance),
                        _ => (Vec3::Z, Vec3::ZERO),
                    };
                    LightSamples {
                        wi: V3::from_fn(|j| d(j).0),
                        dist: F::splat(f32::INFINITY),
                        li: V3::from_fn(|j| d(j).1),
                        pdf: F::one(),
                        delta: F::M::splat(true),
                        valid: F::M::splat(true),
                    }
                }
                Kind::Sun => sample_sun(&lights, u),
                Kind::Constant => {
                    let radiance = V3::from_fn(|j| match light(j) {
                        Some(Light::Constant { radiance }) => *radiance,
                        _ => Vec3::ZERO,
                    });
                    LightSamples {
                        wi: uniform_sphere(u),
                        dist: F::splat(f32::INFINITY),
                        li: radiance,
                        pdf: F::splat(1.0 / (4.0 * PI)),
                        delta: F::M::splat(false),
                        valid: F::M::splat(true),
                    }
                }
                Kind::Image => sample_image(&lights, u, bits),
            };
            if one_kind {
                return k;
            }
            let m = F::M::from_bits(bits);
            s = LightSamples {
                wi: V3::select(m, k.wi, s.wi),
                dist: F::select(m, k.dist, s.dist),
                li: V3::select(m, k.li, s.li),
                pdf: F::select(m, k.pdf, s.pdf),
                delta: (m & k.delta) | (!m & s.delta),
                valid: (m & k.valid) | (!m & s.valid),
            };
        }
        s
    }

    /// What the light at infinity `k` sends along `dir` in the lanes `live`, and, in the
    /// lanes `with_pdf`, the density with which `sample` gives that direction (0 elsewhere:
    /// an environment map's density is a lookup that misses the cache).
    #[inline(always)]
    pub fn le_pdf<F: Real>(&self, k: u32, dir: V3<F>, live: u32, with_pdf: u32, time: &[f32; MAX]) -> (V3<F>, F) {
        let ks = [k; MAX];
        let mut moved = [const { None }; MAX];
        let (lights, _) = self.lanes_of_lights(&ks, live, time, &mut moved);
        let light = |j: usize| lights[j];
        let Some(first) = light(live.trailing_zeros() as usize) else { return (V3::zero(), F::zero()) };
        match first.kind() {
            Kind::Sun => {
                let d = |j: usize| match light(j) {
                    Some(Light::Sun { direction, radiance, cos_max, .. }) => (*direction, *radiance, *cos_max),
                    _ => (Vec3::Z, Vec3::ZERO, 1.0),
                };
                let direction = V3::from_fn(|j| d(j).0);
                let cos_max = F::from_fn(|j| d(j).2);
                let inside = dir.dot(direction).ge(cos_max);
                let pdf = F::one() / (F::splat(2.0 * PI) * (F::one() - cos_max));
                (V3::select(inside, V3::from_fn(|j| d(j).1), V3::zero()), F::select(inside, pdf, F::zero()))
            }
            Kind::Constant => {
                let radiance = V3::from_fn(|j| match light(j) {
                    Some(Light::Constant { radiance }) => *radiance,
                    _ => Vec3::ZERO,
                });
                (radiance, F::splat(1.0 / (4.0 * PI)))
            }
            Kind::Image => match first {
                // (A map does not move: every lane's is this one.)
                Light::Image(e) => e.le_pdf_lanes(dir, live, with_pdf),
                _ => (V3::zero(), F::zero()),
            },
            Kind::Area | Kind::Point | Kind::Spot | Kind::Distant => (V3::zero(), F::zero()),
        }
    }
}

/// Emissive triangles' samples in the lanes `bits`: uniform in area, with the radiance at the
/// point, textured or not.
#[inline(always)]
fn sample_area<F: Real>(
    ctx: &LightCtx,
    lights: &[Option<&Light>; MAX],
    p: V3<F>,
    (u1, u2): (F, F),
    bits: u32,
    time: &[f32; MAX],
) -> LightSamples<F> {
    let mut tri = [Soa3::ZERO; 4];
    let (mut area, mut two_sided, mut textured) = ([0f32; MAX], 0u32, 0u32);
    let mut li = Soa3::ZERO;
    for j in lanes_of(bits) {
        if let Some(Light::Area(a)) = lights[j] {
            let moved;
            let m = match ctx.motion {
                None => a,
                Some(_) => {
                    moved = ctx.area_at(a, time[j]);
                    &moved
                }
            };
            for (t, p) in tri.iter_mut().zip(m.p) {
                t.set(j, p);
            }
            tri[3].set(j, m.normal);
            area[j] = m.area;
            two_sided |= (a.two_sided as u32) << j;
            match a.radiance {
                Some(r) => li.set(j, r),
                None => textured |= 1 << j,
            }
        }
    }
    let c = F::splat;
    // pbrt-v4's SampleUniformTriangle (area-preserving).
    let first_lt = u1.lt(u2);
    let (h1, h2) = (u1 / c(2.0), u2 / c(2.0));
    let b0 = F::select(first_lt, h1, u1 - h2);
    let b1 = F::select(first_lt, u2 - h1, h2);
    let b2 = c(1.0) - b0 - b1;
    let q = tri[0].load() * b0 + tri[1].load() * b1 + tri[2].load() * b2;
    let to = q - p;
    let dist2 = to.length_squared();
    let dist = dist2.sqrt();
    let wi = to / dist;
    let cos_l = -wi.dot(tri[3].load());
    let pdf = dist2 / (cos_l.abs() * F::from_array(&area));
    let facing = cos_l.gt(c(0.0)) | (F::M::from_bits(two_sided) & cos_l.lt(c(0.0)));
    let valid = !dist.le(c(0.0)) & facing & pdf.is_finite();
    // A texture's radiance at the point, a lane at a time.
    if textured != 0 {
        let (b0a, b1a, b2a) = (b0.to_array(), b1.to_array(), b2.to_array());
        for j in lanes_of(textured) {
            if let Some(Light::Area(a)) = lights[j] {
                li.set(j, area_radiance(ctx, a, [b0a[j], b1a[j], b2a[j]]));
            }
        }
    }
    let li = li.load();
    LightSamples { wi, dist, li, pdf, delta: F::M::splat(false), valid }
}

/// Point and spot lights' samples in the lanes `bits` (a point light is a spot without a
/// falloff).
#[inline(always)]
fn sample_point_spot<F: Real>(lights: &[Option<&Light>; MAX], p: V3<F>, bits: u32) -> LightSamples<F> {
    let light = |j: usize| lights[j];
    let (mut pos, mut intensity, mut axis) = (Soa3::ZERO, Soa3::ZERO, Soa3::ZERO);
    let (mut cos_inner, mut cos_outer, mut spot) = ([0f32; MAX], [0f32; MAX], 0u32);
    for j in lanes_of(bits) {
        match light(j) {
            Some(Light::Point { position, intensity: i }) => {
                pos.set(j, *position);
                intensity.set(j, *i);
            }
            Some(Light::Spot { position, direction, intensity: i, cos_inner: ci, cos_outer: co }) => {
                pos.set(j, *position);
                intensity.set(j, *i);
                axis.set(j, *direction);
                (cos_inner[j], cos_outer[j]) = (*ci, *co);
                spot |= 1 << j;
            }
            _ => {}
        }
    }
    let to = pos.load() - p;
    let d2 = to.length_squared();
    let dist = d2.sqrt();
    let wi = to / dist;
    let intensity = intensity.load();
    let point_li = intensity / d2;
    let mut valid = dist.gt(F::zero());
    let mut li = point_li;
    if spot != 0 {
        let fall = spot_falloff(-wi.dot(axis.load()), F::from_array(&cos_inner), F::from_array(&cos_outer));
        let is_spot = F::M::from_bits(spot);
        li = V3::select(is_spot, intensity * (fall / d2), point_li);
        valid = valid & !(is_spot & !fall.gt(F::zero()));
    }
    LightSamples { wi, dist, li, pdf: F::one(), delta: F::M::splat(true), valid }
}

/// Sun discs' samples: uniform in the cone.
#[inline(always)]
fn sample_sun<F: Real>(lights: &[Option<&Light>; MAX], (u1, u2): (F, F)) -> LightSamples<F> {
    let light = |j: usize| lights[j];
    let d = |j: usize| match light(j) {
        Some(Light::Sun { direction, radiance, cos_max, t, b }) => (*direction, *radiance, *cos_max, *t, *b),
        _ => (Vec3::Z, Vec3::ZERO, 0.0, Vec3::X, Vec3::Y),
    };
    let (direction, cos_max) = (V3::from_fn(|j| d(j).0), F::from_fn(|j| d(j).2));
    let (t, b) = (V3::from_fn(|j| d(j).3), V3::from_fn(|j| d(j).4));
    let one = F::one();
    let cos = one - u1 * (one - cos_max);
    let sin = (one - cos * cos).max(F::zero()).sqrt();
    let (sp, cp) = crate::math::trig::sin_cos_turns(u2);
    let wi = (t * (sin * cp) + b * (sin * sp) + direction * cos).normalize();
    LightSamples {
        wi,
        dist: F::splat(f32::INFINITY),
        li: V3::from_fn(|j| d(j).1),
        pdf: one / (F::splat(2.0 * PI) * (one - cos_max)),
        delta: F::M::splat(false),
        valid: F::M::splat(true),
    }
}

/// Environment maps' samples, a lane at a time (their tables' loads decide the cost).
#[inline(always)]
fn sample_image<F: Real>(lights: &[Option<&Light>; MAX], (u1, u2): (F, F), bits: u32) -> LightSamples<F> {
    let light = |j: usize| lights[j];
    let (a, b) = (u1.to_array(), u2.to_array());
    let (mut wi, mut pdf, mut li, mut valid) = (Soa3::splat(Vec3::Z), [0f32; MAX], Soa3::ZERO, 0u32);
    // (A map does not move: every lane's is the first one's.)
    if let Some(Light::Image(e)) = light(bits.trailing_zeros() as usize) {
        let mut u = [(0.0, 0.0); MAX];
        let n = lanes_of(bits).fold(0, |n, j| {
            u[n] = (a[j], b[j]);
            n + 1
        });
        e.prefetch_samples(&u[..n]);
    }
    for j in lanes_of(bits) {
        if let Some(Light::Image(e)) = light(j)
            && let Some((w, p, l)) = e.sample((a[j], b[j]))
        {
            wi.set(j, w);
            li.set(j, l);
            pdf[j] = p;
            valid |= 1 << j;
        }
    }
    LightSamples {
        wi: wi.load(),
        dist: F::splat(f32::INFINITY),
        li: li.load(),
        pdf: F::from_array(&pdf),
        delta: F::M::splat(false),
        valid: F::M::from_bits(valid),
    }
}

/// KHR_lights_punctual's smooth spot falloff (squared), by the cosine to the spot's axis.
#[inline(always)]
pub fn spot_falloff<F: Real>(cos: F, cos_inner: F, cos_outer: F) -> F {
    let scale = F::one() / (cos_inner - cos_outer).max(F::splat(1e-3));
    let x = ((cos - cos_outer) * scale).clamp(F::zero(), F::one());
    x * x
}

/// Uniform on the unit sphere.
#[inline(always)]
pub fn uniform_sphere<F: Real>((u1, u2): (F, F)) -> V3<F> {
    let z = F::one() - F::splat(2.0) * u1;
    let r = (F::one() - z * z).max(F::zero()).sqrt();
    let (s, c) = crate::math::trig::sin_cos_turns(u2);
    V3::new(r * c, r * s, z)
}

/// The emitted radiance at barycentrics `bary` of an area light's textured triangle.
#[inline]
fn area_radiance(ctx: &LightCtx, a: &AreaLight, bary: [f32; 3]) -> Vec3 {
    let tri = &ctx.world.triangles[a.triangle as usize];
    let (uv0, uv1) = ctx.world.uvs(crate::eval::world::FLAT, tri, bary);
    ctx.materials[tri.material as usize].emission_at(uv0, uv1)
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
                let (t, b) = super::bsdf::basis(V3::<f32>::from(direction));
                Light::Sun {
                    direction,
                    radiance: irradiance / (PI * s * s),
                    cos_max: half.cos(),
                    t: t.into(),
                    b: b.into(),
                }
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
    pub fn at(&self, k: usize, time: f32) -> Cow<'_, Light> {
        if let Some(Some(steps)) = self.moving.get(k) {
            let (s, f) = crate::eval::world::Motion::segment(steps.len(), time);
            return Cow::Owned(placed(lerp_kind(steps[s], steps[s + 1], f)));
        }
        Cow::Borrowed(&self.all[k])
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
                radiance: (!m.has_emission_texture()).then_some(mean),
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
        let (lo, hi) = world.bounds();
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

    /// The light on world triangle `tri`, if it emits.
    #[inline]
    pub fn area_light_of(&self, tri: u32) -> Option<u32> {
        match self.area_of.get(tri as usize) {
            Some(&k) if k != u32::MAX => Some(k),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kinds_are_listed_in_the_order_of_their_discriminants() {
        // `Lights::sample` keeps a lane mask per kind at index `kind as usize`.
        for (i, k) in Kind::ALL.iter().enumerate() {
            assert_eq!(*k as usize, i, "{k:?}");
        }
    }
}
