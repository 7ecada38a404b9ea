//! Eight samples of a pixel traced together, a path vertex of all eight at a time: the path
//! tracer of `path.rs` for the scenes most bakes are (still geometry, opaque untextured
//! Lambertian surfaces, any lights but moving ones). The eight paths' vertices are in
//! structure-of-arrays form, and the arithmetic of a vertex (the interaction, the BSDF's
//! frame, an emissive triangle's light sample, the BSDF, the bounce and Russian roulette) runs
//! in AVX2 registers (`f8.rs`), eight samples in the instructions of one; the loads from the
//! scene, the light pick, the other kinds of light and the ray traversals stay a lane at a
//! time, and past the first vertex the sampler draws the eight samples' numbers at once.
//! A lane computes what `li_with` computes for its sample, operation for operation, so the
//! bits are the same (`lanes_render_the_scalar_bits` in tests/cli.rs). A lane whose path has
//! ended idles until all eight have (the flythrough keeps 6.8 of 8 busy on average).

use std::f32::consts::PI;

use glam::Vec3;

#[cfg(target_arch = "x86_64")]
mod f8;

use super::super::Renderer;
use super::super::accel::Hit;
use super::super::light::{Light, LightCtx};
use super::super::sampler::{FrameSampler, Sampler, StreamPosition};
use super::path::power_heuristic;
use super::{FirstHit, PathResult};
use crate::eval::ATTR_NORMALS;
#[cfg(target_arch = "x86_64")]
use f8::{B8, F8, V3, basis, cosine_hemisphere, offset_ray_origin};

const N: usize = 8;

/// Eight vectors, a component per array (so a loop over the lanes loads each in one go).
#[derive(Clone, Copy, Default)]
struct V8 {
    x: [f32; N],
    y: [f32; N],
    z: [f32; N],
}

impl V8 {
    const ZERO: V8 = V8 { x: [0.0; N], y: [0.0; N], z: [0.0; N] };

    #[inline(always)]
    fn get(&self, j: usize) -> Vec3 {
        Vec3::new(self.x[j], self.y[j], self.z[j])
    }

    #[inline(always)]
    fn set(&mut self, j: usize, v: Vec3) {
        (self.x[j], self.y[j], self.z[j]) = (v.x, v.y, v.z);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn load(&self) -> V3 {
        V3 { x: F8::load(&self.x), y: F8::load(&self.y), z: F8::load(&self.z) }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn store(&mut self, v: V3) {
        v.x.store(&mut self.x);
        v.y.store(&mut self.y);
        v.z.store(&mut self.z);
    }
}

/// What the lanes need of a material (`LaneScene::new` admits only these).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LaneMaterial {
    albedo: Vec3,
    emission: Vec3,
    two_sided: bool,
    emission_two_sided: bool,
}

/// A scene the lanes can render: its materials and emissive triangles in the form they read.
#[derive(Debug, Clone)]
pub(crate) struct LaneScene {
    materials: Vec<LaneMaterial>,
    /// Per light of `Lights::all`: its triangle, unit normal, area, sides and radiance, for
    /// the area lights (none: another kind, sampled by `Light::sample_li`).
    lights: Vec<Option<LaneLight>>,
}

#[derive(Debug, Clone, Copy)]
struct LaneLight {
    p: [Vec3; 3],
    normal: Vec3,
    area: f32,
    two_sided: bool,
    radiance: Vec3,
}

/// A path vertex of each lane, in registers, for next-event estimation.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Vertex8 {
    p: V3,
    /// The BSDF's frame: tangent, bitangent, shading normal, and the geometric normal.
    t: V3,
    b: V3,
    s: V3,
    g: V3,
    /// wo in the frame.
    lo: V3,
    albedo: V3,
    throughput: V3,
    live: B8,
}

/// The light each lane samples at its vertex, with its numbers and probability.
#[derive(Default)]
struct LaneLights {
    picked: [bool; N],
    u0: [f32; N],
    u1: [f32; N],
    pmf: [f32; N],
    /// A light that is not an emissive triangle (`Light::sample_li` samples it).
    other: [Option<usize>; N],
    /// An emissive triangle's corners, normal, area, sides and radiance.
    q0: V8,
    q1: V8,
    q2: V8,
    qn: V8,
    area: [f32; N],
    two_sided: [bool; N],
    radiance: V8,
}

impl LaneLights {
    /// Lane j samples light k.
    #[inline]
    fn set(&mut self, j: usize, k: usize, lanes: &LaneScene) {
        let Some(a) = &lanes.lights[k] else {
            self.other[j] = Some(k);
            return;
        };
        (self.area[j], self.two_sided[j]) = (a.area, a.two_sided);
        self.q0.set(j, a.p[0]);
        self.q1.set(j, a.p[1]);
        self.q2.set(j, a.p[2]);
        self.qn.set(j, a.normal);
        self.radiance.set(j, a.radiance);
    }
}

/// A pixel's camera rays in lanes 0..n (`Bvh::intersect8` traced them), and their times.
#[derive(Clone, Copy)]
pub(crate) struct CameraRays<'a> {
    pub o: &'a [Vec3; N],
    pub d: &'a [Vec3; N],
    pub hits: &'a [Option<Hit>; N],
    pub time: &'a [f32; N],
    pub n: usize,
}

/// The sample streams of a pixel's lanes: lane j draws sample `first + j`'s.
pub(crate) struct LaneStreams<'a> {
    pub fs: &'a FrameSampler,
    pub smp: &'a mut Sampler,
    pub x: u32,
    pub y: u32,
    pub pixel: u64,
    pub first: u32,
    /// Each lane's place in its stream.
    pub at: [StreamPosition; N],
}

impl LaneStreams<'_> {
    /// Lane j's next vertex numbers (`Sampler::next_vertex` of its stream).
    #[inline]
    fn lane(&mut self, j: usize) -> [(f32, f32); 3] {
        self.fs.restart(self.smp, self.x, self.y, self.pixel, self.first + j as u32);
        self.smp.resume(self.at[j]);
        let v = self.smp.next_vertex();
        self.at[j] = self.smp.position();
        v
    }

    /// Every lane's numbers of vertex `depth` at once, if the sampler draws eight at once
    /// (`Sampler::vertex_x8`; the first vertex's may have come with the camera's). Every
    /// lane's stream stands at the same dimension: their cameras drew alike.
    #[inline]
    fn all(&mut self, depth: u32) -> Option<[[f32; 8]; 6]> {
        if !self.smp.draws_x8(self.first) {
            return None;
        }
        if depth == 0 && self.at[0].ahead().is_some() {
            let mut v = [[0f32; 8]; 6];
            for (j, at) in self.at.iter().enumerate() {
                let a = at.ahead().unwrap_or([(0.0, 0.0); 3]);
                for k in 0..3 {
                    (v[2 * k][j], v[2 * k + 1][j]) = a[k];
                }
            }
            return Some(v);
        }
        self.smp.vertex_x8(self.first, self.at[0].dim() + 3 * depth)
    }
}

impl LaneScene {
    /// The lanes' form of the renderer's scene, if they can render it: still geometry
    /// without alpha (camera rays in packets), AVX2, every material untextured Lambertian,
    /// still lights. `BAKE_LANES=off` turns them off (tests compare the two).
    pub(crate) fn new(r: &Renderer) -> Option<LaneScene> {
        if !r.packets
            || crate::simd::level() < crate::simd::Level::Avx2
            || std::env::var("BAKE_LANES").as_deref() == Ok("off")
            || r.lights.moves()
        {
            return None;
        }
        let materials = r
            .materials
            .iter()
            .map(|m| {
                m.lane_parts().map(|(albedo, emission, two_sided, emission_two_sided)| LaneMaterial {
                    albedo,
                    emission,
                    two_sided,
                    emission_two_sided,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        let mut lights = Vec::with_capacity(r.lights.all.len());
        for light in &r.lights.all {
            lights.push(match light {
                Light::Area(a) => Some(LaneLight {
                    p: a.p,
                    normal: a.normal,
                    area: a.area,
                    two_sided: a.two_sided,
                    // Untextured: what `area_radiance` finds anywhere on the triangle.
                    radiance: materials[r.world.triangles[a.triangle as usize].material as usize].emission,
                }),
                _ => None,
            });
        }
        Some(LaneScene { materials, lights })
    }
}

impl Renderer {
    /// `li_traced` for the samples of a pixel in lanes 0..n: their camera rays and their
    /// streams after the camera's numbers. Only where `self.lanes` is set.
    pub(crate) fn li_lanes(&self, lanes: &LaneScene, rays: &CameraRays, streams: &mut LaneStreams) -> [PathResult; N] {
        // SAFETY: a `LaneScene` exists only where `simd::level()` found AVX2 and FMA.
        #[cfg(target_arch = "x86_64")]
        return unsafe { self.li_lanes_avx2(lanes, rays, streams) };
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("a LaneScene is made only where the CPU has AVX2")
    }

    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn li_lanes_avx2(&self, lanes: &LaneScene, rays: &CameraRays, streams: &mut LaneStreams) -> [PathResult; N] {
        let CameraRays { o, d, hits, time, n } = *rays;
        let max_depth = self.settings.max_depth.unwrap_or(u32::MAX);
        let rr_depth = self.settings.rr_depth;
        let (mut org, mut dir) = (V8::ZERO, V8::ZERO);
        for j in 0..N {
            org.set(j, o[j]);
            dir.set(j, d[j]);
        }
        let mut l = V8::ZERO;
        let mut tp = V8 { x: [1.0; N], y: [1.0; N], z: [1.0; N] };
        let mut prev_pdf = [0.0f32; N];
        let mut alive = [false; N];
        alive[..n].fill(true);
        let mut first: [Option<FirstHit>; N] = [None; N];
        let mut hit_any = [false; N];
        let sampling = !self.light_sampler.is_empty();
        let c = F8::splat;
        let mut depth: u32 = 0;
        loop {
            // The vertex's numbers, then its rays (as `li_with`): all eight lanes' at once, or
            // a lane at a time.
            let (mut ulx, mut uly, mut rr, mut ubx, mut uby) = ([0f32; N], [0f32; N], [0f32; N], [0f32; N], [0f32; N]);
            if let Some(v) = streams.all(depth) {
                (ulx, uly, rr, ubx, uby) = (v[0], v[1], v[3], v[4], v[5]);
            } else {
                for j in 0..N {
                    if alive[j] {
                        let [(a, b), (_, r), (c, e)] = streams.lane(j);
                        (ulx[j], uly[j], rr[j], ubx[j], uby[j]) = (a, b, r, c, e);
                    }
                }
            }
            // Each lane's ray: an escape ends the lane, a hit's triangle and material are
            // gathered (while the next lane's ray is traced).
            let (mut p0, mut p1, mut p2, mut ng) = (V8::ZERO, V8::ZERO, V8::ZERO, V8::ZERO);
            let (mut n0, mut n1, mut n2) = (V8::ZERO, V8::ZERO, V8::ZERO);
            let (mut bu, mut bv, mut dist) = ([0f32; N], [0f32; N], [0f32; N]);
            let (mut has_vn, mut two_sided) = ([false; N], [false; N]);
            let mut albedo = V8::ZERO;
            let mut triangle = [0u32; N];
            let mut mats = [0u32; N];
            for j in 0..N {
                if !alive[j] {
                    continue;
                }
                let found = if depth == 0 {
                    hits[j]
                } else {
                    self.accel.intersect_at(org.get(j), dir.get(j), f32::INFINITY, time[j])
                };
                let Some(hit) = found else {
                    let ctx = LightCtx { world: &self.world, materials: &self.materials, motion: None, time: time[j] };
                    let mut lj = l.get(j);
                    self.escaped(&mut lj, &ctx, tp.get(j), dir.get(j), depth == 0, prev_pdf[j]);
                    l.set(j, lj);
                    alive[j] = false;
                    continue;
                };
                hit_any[j] = true;
                let tri = &self.world.triangles[hit.triangle as usize];
                p0.set(j, tri.p[0]);
                p1.set(j, tri.p[1]);
                p2.set(j, tri.p[2]);
                ng.set(j, self.normals[hit.triangle as usize]);
                if tri.attrs & ATTR_NORMALS != 0 {
                    has_vn[j] = true;
                    let v = tri.v.map(|i| self.world.normals[i as usize]);
                    n0.set(j, v[0]);
                    n1.set(j, v[1]);
                    n2.set(j, v[2]);
                }
                (bu[j], bv[j], dist[j], triangle[j], mats[j]) = (hit.u, hit.v, hit.t, hit.triangle, tri.material);
                let m = &lanes.materials[tri.material as usize];
                albedo.set(j, m.albedo);
                two_sided[j] = m.two_sided;
            }
            if !alive.contains(&true) {
                break;
            }

            // The interactions (`SurfaceInteraction::new`).
            let (u, v) = (F8::load(&bu), F8::load(&bv));
            let w0 = c(1.0) - u - v;
            let pv = p0.load().scale(w0) + p1.load().scale(u) + p2.load().scale(v);
            let g = ng.load();
            let dv = dir.load();
            let cos_out = -dv.dot(g);
            let vn = (n0.load().scale(w0) + n1.load().scale(u) + n2.load().scale(v)).normalize_or_zero();
            let nsv = (B8::from_bools(&has_vn) & !vn.is_zero()).select3(vn, g);
            let mut cos_out_a = [0f32; N];
            cos_out.store(&mut cos_out_a);

            // What the surfaces emit back along the rays (few lanes: each alone).
            for j in 0..N {
                let m = &lanes.materials[mats[j] as usize];
                if !alive[j] || m.emission == Vec3::ZERO || !(cos_out_a[j] > 0.0 || m.emission_two_sided) {
                    continue;
                }
                let w = if depth == 0 {
                    1.0
                } else {
                    let ctx = LightCtx { world: &self.world, materials: &self.materials, motion: None, time: time[j] };
                    let pdf_light = self.lights.area_light_of(triangle[j]).map_or(0.0, |k| {
                        self.light_sampler.pmf(k as usize)
                            * self.lights.all[k as usize].pdf_li(&ctx, dir.get(j), dist[j], cos_out_a[j])
                    });
                    power_heuristic(prev_pdf[j], pdf_light)
                };
                l.set(j, l.get(j) + tp.get(j) * m.emission * w);
            }
            if depth + 1 >= max_depth {
                break;
            }

            // The BSDFs' frames (`Material::bsdf`); a lane whose surface scatters nothing ends.
            let wo = -dv;
            let cos_s = wo.dot(nsv);
            let front = cos_s.ne(c(0.0)).select(cos_s, cos_out).gt(c(0.0));
            let s = front.select3(nsv, -nsv);
            let g = wo.dot(g).ge(c(0.0)).select3(g, -g);
            let (t, b) = basis(s);
            let alb = albedo.load();
            let scatters = (front | B8::from_bools(&two_sided)) & !alb.max_element().le(c(0.0));
            let live = B8::from_bools(&alive) & scatters;
            alive = live.to_bools();
            let lo = V3 { x: wo.dot(t), y: wo.dot(b), z: wo.dot(s) };
            let above = offset_ray_origin(pv, g);
            if depth == 0 {
                let (mut fa, mut fnm) = (V8::ZERO, V8::ZERO);
                fnm.store(s);
                fa.store(alb);
                for j in 0..N {
                    if alive[j] {
                        first[j] = Some(FirstHit { albedo: fa.get(j), normal: fnm.get(j) });
                    }
                }
            }

            // Next-event estimation (`direct`): the lights every vertex samples, each with the
            // same numbers, then the pick (`LightSampler::pick`), each added in that order.
            let at = Vertex8 { p: pv, t, b, s, g, lo, albedo: alb, throughput: tp.load(), live };
            let zero = c(0.0);
            let mut lv = l.load();
            for &k in self.light_sampler.every() {
                let mut ls = LaneLights::default();
                for j in 0..N {
                    if alive[j] {
                        (ls.picked[j], ls.u0[j], ls.u1[j], ls.pmf[j]) = (true, ulx[j], uly[j], 1.0);
                        ls.set(j, k as usize, lanes);
                    }
                }
                // SAFETY: this function runs only where the CPU has AVX2 and FMA.
                let add = unsafe { self.direct_lanes(&at, &mut ls, time) };
                lv = live.select3(lv + add, lv);
            }
            if sampling {
                let mut ls = LaneLights::default();
                for j in 0..N {
                    if alive[j] {
                        let (k, pm, u) = self.light_sampler.pick(ulx[j]);
                        (ls.picked[j], ls.u0[j], ls.u1[j], ls.pmf[j]) = (true, u, uly[j], pm);
                        ls.set(j, k, lanes);
                    }
                }
                // SAFETY: as above.
                let add = unsafe { self.direct_lanes(&at, &mut ls, time) };
                lv = live.select3(lv + add, lv);
            }
            l.store(lv);

            // The bounces (`Bsdf::sample_local`) and Russian roulette.
            let vl = cosine_hemisphere(F8::load(&ubx), F8::load(&uby));
            let dnew = t.scale(vl.x) + b.scale(vl.y) + s.scale(vl.z);
            let reflection = (vl.z * lo.z).gt(zero);
            let dg = dnew.dot(g);
            let mut go = live & !lo.z.le(zero) & dg.gt(zero).same(reflection);
            let mut thr = tp.load().mul(alb);
            depth += 1;
            if depth >= rr_depth {
                // η is 1 on a Lambertian path.
                let qrr = (thr.max_element() * c(1.0) * c(1.0)).min_num(c(0.95));
                go = go & !F8::load(&rr).ge(qrr);
                thr = thr.div(qrr);
            }
            go = go & !(thr.max_element().le(zero) | thr.is_nan());
            let from = dg.ge(zero).select3(above, offset_ray_origin(pv, -g));
            tp.store(go.select3(thr, tp.load()));
            go.select(vl.z / c(PI), F8::load(&prev_pdf)).store(&mut prev_pdf);
            org.store(go.select3(from, org.load()));
            dir.store(go.select3(dnew, dv));
            if go.bits() == 0 {
                break;
            }
            alive = go.to_bools();
        }
        std::array::from_fn(|j| PathResult { radiance: l.get(j), first: first[j], hit: hit_any[j] })
    }

    /// What one light sample per lane adds at the vertices `at` (`direct`): lane j samples
    /// the light `ls` gives it, with its numbers and pick probability; an emissive triangle
    /// in the lanes, another kind by `Light::sample_li`; then its BSDF, shadow ray and
    /// weight. Zero where the lane samples nothing or the light is hidden.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn direct_lanes(&self, at: &Vertex8, ls: &mut LaneLights, time: &[f32; N]) -> V3 {
        let c = F8::splat;
        let zero = c(0.0);
        let Vertex8 { p, t, b, s, g, lo, albedo, throughput, live } = *at;
        // An emissive triangle's sample (`Light::sample_li`, `AreaLight::sample_point`).
        let (u1, u2) = (F8::load(&ls.u0), F8::load(&ls.u1));
        let first_lt = u1.lt(u2);
        let half1 = u1 / c(2.0);
        let half2 = u2 / c(2.0);
        let b0 = first_lt.select(half1, u1 - half2);
        let b1 = first_lt.select(u2 - half1, half2);
        let b2 = c(1.0) - b0 - b1;
        let q = ls.q0.load().scale(b0) + ls.q1.load().scale(b1) + ls.q2.load().scale(b2);
        let to = q - p;
        let dist2 = to.dot(to);
        let mut dl = dist2.sqrt();
        let mut wi = to.div(dl);
        let cos_l = -wi.dot(ls.qn.load());
        let mut pdf = dist2 / (cos_l.abs() * F8::load(&ls.area));
        let mut sampled =
            !dl.le(zero) & (cos_l.gt(zero) | (B8::from_bools(&ls.two_sided) & cos_l.lt(zero))) & pdf.is_finite();
        let mut delta = B8::from_bools(&[false; N]);
        if ls.other.iter().any(Option::is_some) {
            // Points, spots, suns, distant lights, maps: `Light::sample_li` itself.
            let (mut wia, mut pa, mut dla, mut pdfa) = (V8::ZERO, V8::ZERO, [0f32; N], [0f32; N]);
            let (mut sampleda, mut deltaa) = (sampled.to_bools(), [false; N]);
            wia.store(wi);
            pa.store(p);
            dl.store(&mut dla);
            pdf.store(&mut pdfa);
            for j in 0..N {
                let Some(k) = ls.other[j] else { continue };
                let ctx = LightCtx { world: &self.world, materials: &self.materials, motion: None, time: time[j] };
                sampleda[j] = false;
                if let Some(s) = self.lights.at(k, time[j]).sample_li(&ctx, pa.get(j), (ls.u0[j], ls.u1[j])) {
                    wia.set(j, s.wi);
                    ls.radiance.set(j, s.li);
                    (dla[j], pdfa[j], deltaa[j], sampleda[j]) = (s.dist, s.pdf, s.delta, true);
                }
            }
            (wi, dl, pdf) = (wia.load(), F8::load(&dla), F8::load(&pdfa));
            (sampled, delta) = (B8::from_bools(&sampleda), B8::from_bools(&deltaa));
        }
        // The BSDF there (`Bsdf::eval`).
        let li = V3 { x: wi.dot(t), y: wi.dot(b), z: wi.dot(s) };
        let reflection = (li.z * lo.z).gt(zero);
        let lit = wi.dot(g).gt(zero).same(reflection) & li.z.gt(zero) & lo.z.gt(zero);
        let f = lit.select3(albedo.scale(c(1.0 / PI)), V3 { x: zero, y: zero, z: zero });
        let bpdf = lit.select(li.z / c(PI), zero);
        let pmf = F8::load(&ls.pmf);
        let shadow = live & B8::from_bools(&ls.picked) & sampled & !(f.is_zero() | pmf.le(zero));
        let tmax = dl.is_finite().select(dl * c(1.0 - 1e-4), c(f32::INFINITY));
        let sorg = offset_ray_origin(p, wi.dot(g).ge(zero).select3(g, -g));
        let pdf_l = pmf * pdf;
        let contrib = throughput.mul(f).mul(ls.radiance.load());
        let (mut wia, mut sorga, mut tmaxa) = (V8::ZERO, V8::ZERO, [0f32; N]);
        wia.store(wi);
        sorga.store(sorg);
        tmax.store(&mut tmaxa);
        let mut unoccluded = shadow.to_bools();
        for j in 0..N {
            if unoccluded[j] {
                unoccluded[j] = !self.accel.occluded_at(sorga.get(j), wia.get(j), tmaxa[j], time[j]);
            }
        }
        // Unoccluded: a transmittance of 1.
        let w = delta.select(c(1.0), f8::power_heuristic(pdf_l, bpdf));
        let k = c(1.0) * wi.dot(s).abs() * w / pdf_l;
        B8::from_bools(&unoccluded).select3(contrib.scale(k), V3 { x: zero, y: zero, z: zero })
    }
}
