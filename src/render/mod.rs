//! The `render` stage: a world (plain triangles, materials, lights, camera) in, linear film
//! out. One module per concept, each a closed enum matched with `match`:
//!
//! - `accel/`: the BVH (obvhs builds it; an 8-wide layout traverses it) and the refit policy;
//! - `interaction.rs`: the surface interaction a hit makes;
//! - `bsdf/`: how surfaces scatter; `material/`: materials, turned into BSDFs at a hit;
//! - `texture/`: image lookups; `light/`: area, delta and environment lights and the light
//!   sampler; `camera/`: film positions to rays (pinhole and thin lens); `sampler/`: the
//!   random numbers; `warp.rs`: square-to-disk/polygon/hemisphere maps they share;
//! - `film/`: pixel filter, accumulation, AOVs; `integrator/`: the path tracer.
//!
//! A frame is cut into tiles that rayon renders in parallel; every pixel's samples depend
//! only on (seed, frame, pixel, sample, dimension), so the result is the same for any thread
//! count.

pub(crate) mod accel;
pub(crate) mod bsdf;
pub(crate) mod camera;
pub mod film;
pub(crate) mod integrator;
pub(crate) mod interaction;
pub(crate) mod light;
pub(crate) mod material;
pub(crate) mod motion;
pub mod sampler;
#[cfg(test)]
pub(crate) mod stats;
pub(crate) mod texture;
pub(crate) mod warp;

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use crate::eval::World;
use crate::eval::world::Neighbour;
use crate::model::{Aov, Lanes, LightSampling, LightStrategy, SamplerKind, SimdChoice};
use accel::Bvh;
use camera::Camera;
use film::{Filter, Frame, FrameStats, Image, Layer};
use integrator::aov::{Flow, Then};
use integrator::pixels::{FramePixels, PixelResult};
use light::Lights;
use light::sampler::LightSampler;
use material::Material;
use motion::Shutter;
use sampler::{FrameSampler, Sampler};

/// What the renderer needs to know, independent of the scene file.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub max_depth: Option<u32>,
    pub rr_depth: u32,
    pub seed: u64,
    pub sampler: SamplerKind,
    pub light_sampling: LightSampling,
    pub light_strategy: LightStrategy,
    /// Adaptive sampling (`None`: every pixel takes `spp`).
    pub adaptive: Option<film::Adaptive>,
    /// The path loop's width.
    pub lanes: Lanes,
    /// Coherent camera rays traced as 8-ray packets.
    pub packets: bool,
}

impl Settings {
    pub fn new(render: &crate::model::RenderSettings, output: &crate::model::OutputSettings) -> Self {
        Settings {
            width: output.width,
            height: output.height,
            spp: render.spp,
            max_depth: render.max_depth,
            rr_depth: render.rr_depth,
            seed: render.seed,
            sampler: render.sampler,
            light_sampling: render.light_sampling,
            light_strategy: render.light_strategy,
            adaptive: (render.adaptive_threshold > 0.0).then_some(film::Adaptive {
                threshold: render.adaptive_threshold,
                min_spp: render.adaptive_min_spp,
                metric: render.adaptive_metric,
            }),
            lanes: render.lanes,
            packets: render.packets,
        }
    }
}

/// A world prepared for rendering: accelerator built, materials and lights collected.
pub struct Renderer {
    pub(crate) world: World,
    pub(crate) accel: Bvh,
    materials: Vec<Material>,
    /// Per material, `interaction::READS_UVS`, `EMITS` and `NORMAL_MAP` as they hold for it.
    material_flags: Vec<u8>,
    /// Unit geometric normal per world triangle.
    normals: Vec<glam::Vec3>,
    lights: Lights,
    light_sampler: LightSampler,
    /// Some material is not opaque: rays test coverage at every hit.
    has_alpha: bool,
    /// The AOV layers `render_frame` makes.
    layers: Vec<Aov>,
    /// Motion over the shutter: ray times are drawn (`None`: everything is still).
    shutter: Option<Box<Shutter>>,
    /// The triangles move (the tree is a motion tree; `world.motion` has their positions).
    geometry_moves: bool,
    /// A pixel's coherent camera rays may be traced 8 at a time (`Bvh::intersect8`): a still
    /// tree without alpha (`[render] packets = false` turns it off, for tests that compare
    /// the two).
    packets: bool,
    /// The path loop runs 8 lanes wide (AVX2); `None`: a lane at a time.
    #[cfg(target_arch = "x86_64")]
    lanes: Option<crate::simd::x8::Avx2>,
    #[cfg(not(target_arch = "x86_64"))]
    lanes: Option<()>,
    /// The neighbouring frames, for the motion AOV.
    flow: Option<Box<Flow>>,
    filter: Filter,
    pub(crate) settings: Settings,
}

/// Takes samples `range` of pixel (x, y) (`pixel` its row-major index) into the sums, drawing
/// through the sampler given (whose per-pixel tables it reuses across a pixel's samples).
type SamplesFn<'a> = dyn Fn(&mut Sampler, u32, u32, u64, std::ops::Range<u32>, &mut PixelResult) + Sync + 'a;

/// Tile edge in pixels: small enough to balance two cores, large enough to amortise scheduling.
const TILE: u32 = 16;

impl Renderer {
    pub fn new(world: World, settings: Settings) -> Renderer {
        let bvh = Self::build_accel(&world);
        Self::with_accel(world, settings, bvh)
    }

    /// The tree for a world: a motion tree if its triangles move during the shutter.
    pub(crate) fn build_accel(world: &World) -> Bvh {
        match &world.motion {
            Some(m) if !m.positions.is_empty() => {
                let arc_of: Vec<u32> = world
                    .triangles
                    .iter()
                    .map(|t| match m.rigid.get(t.object as usize) {
                        Some(Some(_)) => t.object,
                        _ => accel::LINEAR,
                    })
                    .collect();
                let pads = m.pads(world);
                let arcs = m.rigid.iter().map(|r| r.as_ref().map_or(Vec::new(), |a| a.segments.clone())).collect();
                let arcing = arc_of.iter().any(|&a| a != accel::LINEAR).then_some(accel::Arcing {
                    arc_of: &arc_of,
                    arcs,
                    pads: &pads,
                });
                Bvh::build_motion(&m.triangle_steps(world), arcing)
            }
            _ => Bvh::build(&world.triangle_positions(), accel::BuildQuality::default().params()),
        }
    }

    /// With a BVH the caller built (or refitted) over `world.triangles`, in their order (a
    /// motion tree, from `build_accel`, if they move).
    pub(crate) fn with_accel(world: World, settings: Settings, mut accel: Bvh) -> Renderer {
        accel.set_instances(&world.instancing, world.motion.as_ref());
        let materials: Vec<Material> = world.materials.iter().map(Material::from_model).collect();
        let lights = Lights::new(&world, &materials);
        let light_sampler =
            LightSampler::new(&lights.all, settings.light_sampling, settings.light_strategy, lights.radius);
        let has_alpha = materials.iter().any(|m| !m.is_opaque());
        let material_flags = materials
            .iter()
            .map(|m| {
                use interaction::{EMITS, NORMAL_MAP, READS_UVS};
                (m.reads_uvs() as u8 * READS_UVS) | (m.emits() as u8 * EMITS) | (m.has_normal_map() as u8 * NORMAL_MAP)
            })
            .collect();
        let normals = world.triangles.iter().map(interaction::geometric_normal).collect();
        let shutter = world.motion.as_ref().map(|m| Box::new(Shutter::new(m, settings.width, settings.height)));
        let geometry_moves = world.geometry_moves() && accel.moves();
        let packets = !has_alpha && !geometry_moves && accel.traces_packets() && settings.packets;
        Renderer {
            shutter,
            geometry_moves,
            packets,
            lanes: Self::lanes_for(settings.lanes),
            flow: None,
            world,
            accel,
            materials,
            material_flags,
            normals,
            lights,
            light_sampler,
            has_alpha,
            layers: Vec::new(),
            filter: Filter::Box,
            settings,
        }
    }

    /// The path loop's width for the setting (`Lanes::Eight` where the CPU lacks AVX2 was
    /// refused by the caller: `Settings::check`).
    #[cfg(target_arch = "x86_64")]
    fn lanes_for(lanes: Lanes) -> Option<crate::simd::x8::Avx2> {
        match lanes {
            Lanes::One => None,
            Lanes::Auto | Lanes::Eight => crate::simd::x8::Avx2::detect(),
        }
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn lanes_for(_: Lanes) -> Option<()> {
        None
    }

    /// Makes `render_frame` also write these AOV layers (`[output] aovs`).
    pub fn with_layers(mut self, layers: &[Aov]) -> Renderer {
        self.layers = layers.to_vec();
        self
    }

    /// Gives the motion AOV the previous and the next frame: where their vertices, placements
    /// and cameras are.
    pub fn with_flow(mut self, previous: Neighbour, next: Neighbour) -> Renderer {
        let (w, h) = (self.settings.width, self.settings.height);
        let then = |n: Neighbour| Then {
            positions: n.positions,
            placements: n.placements,
            camera: Camera::new(&n.camera, w, h),
        };
        self.flow = Some(Box::new(Flow { previous: then(previous), next: then(next) }));
        self
    }

    /// Bytes a frame holds per pixel while it renders (its sums and the linear image).
    pub fn pixel_bytes() -> usize {
        size_of::<PixelResult>() + 3 * size_of::<f32>()
    }

    /// The path loop's width: 8 (AVX2 lanes) or 1.
    pub fn lane_width(&self) -> usize {
        if self.lanes.is_some() { 8 } else { 1 }
    }

    /// The geometry's motion, when rays must see triangles where they are at their time.
    #[inline]
    pub(crate) fn moving(&self) -> Option<&crate::eval::world::Motion> {
        if self.geometry_moves { self.world.motion.as_ref() } else { None }
    }

    /// The frame's own time in the shutter (what the AOVs see).
    #[inline]
    pub(crate) fn frame_time(&self) -> f32 {
        self.shutter.as_ref().map_or(0.0, |s| s.frame_time)
    }

    /// Gives the BVH back (to refit it for the next frame).
    pub(crate) fn into_accel(self) -> Bvh {
        self.accel
    }

    /// Gives the world and the BVH back (to render another instant of the same geometry).
    pub(crate) fn into_parts(self) -> (World, Bvh) {
        (self.world, self.accel)
    }

    /// Renders one frame. `on_tile(samples)` is called after each tile (for progress);
    /// `cancel` stops early (the partial image is then meaningless and `None` is returned).
    /// With `aovs`, also the per-pixel mean first-hit albedo and shading normal (the guides of
    /// the joint bilateral denoiser).
    pub fn render_frame(
        &self,
        frame: i64,
        aovs: bool,
        on_tile: &(dyn Fn(u64) + Sync),
        cancel: &AtomicBool,
    ) -> Option<Frame> {
        let s = self.settings;
        let cam = Camera::new(&self.world.camera, s.width, s.height);
        let mut fs = FrameSampler::new(s.sampler, s.seed, frame, s.spp, s.width, s.height);
        let adaptive = s.adaptive.and_then(|a| a.first_check(s.spp).map(|first| (a, first)));
        if let Some((_, first)) = adaptive {
            fs = fs.with_blocks(first / 2);
        }
        let px = FramePixels::new(self, cam, self.shutter.as_deref(), fs);
        let samples =
            |smp: &mut Sampler, x, y, pixel, range, p: &mut PixelResult| px.samples(smp, x, y, pixel, range, p);
        // Every pixel's samples (with adaptive sampling, its first `first` ones).
        let upto = adaptive.map_or(s.spp, |(_, first)| first);
        let geometric = self.layers.iter().any(|a| a.is_geometric());
        let pixel = |smp: &mut Sampler, x: u32, y: u32, pixel: u64| {
            let mut p = PixelResult::default();
            samples(smp, x, y, pixel, 0..upto, &mut p);
            if let Some((a, _)) = adaptive {
                p.converged = a.converged(p.sum.radiance_sum(), p.half.radiance_sum(), upto);
            }
            if geometric {
                p.centre = self.centre_hit(&px.cam, x, y, &px.fs.start(x, y, pixel, 0));
            }
            p
        };
        let mut pixels = self.tiles(&pixel, on_tile, cancel)?;
        if let Some((a, _)) = adaptive {
            self.adapt(a, &mut pixels, &samples, on_tile, cancel)?;
        }
        Some(self.film(pixels, aovs))
    }

    /// Every pixel of the frame by `pixel`, a tile per rayon task, in image order.
    fn tiles(
        &self,
        pixel: &(dyn Fn(&mut Sampler, u32, u32, u64) -> PixelResult + Sync),
        on_tile: &(dyn Fn(u64) + Sync),
        cancel: &AtomicBool,
    ) -> Option<Vec<PixelResult>> {
        let s = self.settings;
        let tiles_x = s.width.div_ceil(TILE);
        let tiles_y = s.height.div_ceil(TILE);
        let tiles: Vec<(u32, u32)> = (0..tiles_y).flat_map(|ty| (0..tiles_x).map(move |tx| (tx, ty))).collect();
        // Every tile its own task (`with_max_len(1)`): rayon's adaptive split otherwise ends
        // a frame with one thread working through a run of tiles it took whole while the
        // other waits.
        let results: Vec<Option<Vec<PixelResult>>> = tiles
            .par_iter()
            .with_max_len(1)
            .map(|&(tx, ty)| {
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                let mut smp = Sampler::blank();
                let (x0, y0) = (tx * TILE, ty * TILE);
                let (x1, y1) = ((x0 + TILE).min(s.width), (y0 + TILE).min(s.height));
                let out: Vec<PixelResult> = (y0..y1)
                    .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                    .map(|(x, y)| pixel(&mut smp, x, y, y as u64 * s.width as u64 + x as u64))
                    .collect();
                on_tile(out.iter().map(|p| p.sum.samples as u64).sum());
                Some(out)
            })
            .collect();
        // Into image order, a row per task (serially, a core would idle).
        let results: Vec<Vec<PixelResult>> = results.into_iter().collect::<Option<_>>()?;
        let n = (s.width * s.height) as usize;
        // SAFETY: each call writes every element of its row.
        Some(unsafe {
            crate::par::fill(
                n,
                s.width as usize,
                || (),
                |_, y, row| {
                    let (ty, ry) = (y as u32 / TILE, y as u32 % TILE);
                    for (x, e) in row.iter_mut().enumerate() {
                        let (tx, rx) = (x as u32 / TILE, x as u32 % TILE);
                        let tw = (tx * TILE + TILE).min(s.width) - tx * TILE;
                        e.write(results[(ty * tiles_x + tx) as usize][(ry * tw + rx) as usize]);
                    }
                },
            )
        })
    }

    /// The film of a frame's pixels: the image, the denoiser's guides (`aovs`) and the AOV
    /// layers.
    fn film(&self, pixels: Vec<PixelResult>, aovs: bool) -> Frame {
        let s = self.settings;
        let n = pixels.len();
        let mut img = Image::new(s.width, s.height);
        let (mut albedo, mut normal) = if aovs {
            (Some(Image::new(s.width, s.height)), Some(Image::new(s.width, s.height)))
        } else {
            (None, None)
        };
        let mut layers: Vec<Layer> = self.layers.iter().map(|&a| Layer::new(a, n)).collect();
        let mut stats = FrameStats::default();
        let mut denoise = aovs.then(|| Layer::new(Aov::Denoise, n));
        for (i, PixelResult { sum: p, half, centre, .. }) in pixels.into_iter().enumerate() {
            stats.invalid_samples += p.invalid;
            stats.samples += p.samples as u64;
            img.pixels[i] = p.radiance();
            if let (Some(a), Some(n)) = (albedo.as_mut(), normal.as_mut()) {
                (a.pixels[i], n.pixels[i]) = p.guides();
            }
            if let Some(d) = denoise.as_mut() {
                d.set(i, &film::denoise_values(&p, &half));
            }
            for l in layers.iter_mut() {
                match (l.aov, centre) {
                    (Aov::Albedo, _) => l.set(i, &p.guides().0.to_array()),
                    (Aov::Alpha, _) => l.set(i, &[p.alpha()]),
                    (Aov::Samples, _) => l.set(i, &[p.samples as f32]),
                    (Aov::Denoise, _) => l.set(i, &film::denoise_values(&p, &half)),
                    (Aov::Normal, Some(c)) => l.set(i, &c.normal.to_array()),
                    (Aov::Depth, Some(c)) => l.set(i, &[c.depth]),
                    (Aov::Position, Some(c)) => l.set(i, &c.position.to_array()),
                    (Aov::ObjectId, Some(c)) => l.set(i, &[(c.object + 1) as f32]),
                    (Aov::MaterialId, Some(c)) => l.set(i, &[(c.material + 1) as f32]),
                    (Aov::Motion, Some(c)) => l.set(i, &c.motion),
                    (
                        Aov::Normal | Aov::Depth | Aov::Position | Aov::ObjectId | Aov::MaterialId | Aov::Motion,
                        None,
                    ) => {}
                }
            }
        }
        Frame { image: img, albedo, normal, denoise, layers, stats }
    }

    /// Adaptive sampling's rounds (see `film::Adaptive`): each round, a pixel that has not
    /// converged, or has a neighbour (in its 3x3 block) that has not, doubles its samples and
    /// is checked again — Cycles' dilation of the unconverged pixels, which keeps a pixel
    /// whose first samples all missed a small bright feature that its neighbours see from
    /// stopping. Rounds cover the whole image, so the result does not depend on the threads.
    fn adapt(
        &self,
        a: film::Adaptive,
        pixels: &mut [PixelResult],
        samples: &SamplesFn<'_>,
        on_tile: &(dyn Fn(u64) + Sync),
        cancel: &AtomicBool,
    ) -> Option<()> {
        let s = self.settings;
        let (w, h) = (s.width as usize, s.height as usize);
        loop {
            // The unconverged pixels, dilated by one pixel across, then down.
            let open: Vec<bool> = pixels.iter().map(|p| !p.converged && p.sum.samples < s.spp).collect();
            let across: Vec<bool> = (0..w * h)
                .map(|i| {
                    let (x, row) = (i % w, i - i % w);
                    open[row + x.saturating_sub(1)..=row + (x + 1).min(w - 1)].iter().any(|&o| o)
                })
                .collect();
            let mut work: Vec<(usize, &mut PixelResult)> = pixels
                .iter_mut()
                .enumerate()
                .filter(|(i, p)| {
                    let (x, y) = (i % w, i / w);
                    p.sum.samples < s.spp && (y.saturating_sub(1)..=(y + 1).min(h - 1)).any(|yy| across[yy * w + x])
                })
                .collect();
            if work.is_empty() {
                return Some(());
            }
            // The round's pixels in parallel, a few at a time (they are few and costly: the
            // tiles they lie in would leave a core idle).
            work.par_chunks_mut(8).with_max_len(1).try_for_each(|chunk| {
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                let mut taken = 0;
                let mut smp = Sampler::blank();
                for (i, p) in chunk.iter_mut() {
                    let (x, y) = ((*i % w) as u32, (*i / w) as u32);
                    let n = p.sum.samples;
                    let end = (2 * n).min(s.spp);
                    // (`half` is the sum at n = end / 2 where the check below looks at it.)
                    samples(&mut smp, x, y, *i as u64, n..end, p);
                    p.converged = end == 2 * n && a.converged(p.sum.radiance_sum(), p.half.radiance_sum(), end);
                    taken += (end - n) as u64;
                }
                on_tile(taken);
                Some(())
            })?;
        }
    }

    /// Renders one frame's image (no AOVs).
    pub fn render(
        &self,
        frame: i64,
        on_tile: &(dyn Fn(u64) + Sync),
        cancel: &AtomicBool,
    ) -> Option<(Image, FrameStats)> {
        self.render_frame(frame, false, on_tile, cancel).map(|f| (f.image, f.stats))
    }
}

/// The SIMD level of `choice`: a cap on the CPU's (`None`: no cap).
fn simd_level(choice: SimdChoice) -> Option<crate::simd::Level> {
    use crate::simd::Level;
    match choice {
        SimdChoice::Auto => None,
        SimdChoice::Avx2 => Some(Level::Avx2),
        SimdChoice::Portable => Some(Level::Portable),
    }
}

/// Caps the SIMD instructions the process uses at `choice` (the command line's `--simd`):
/// the portable code runs where it says so, on a CPU that has the fast paths, with the same
/// frames.
pub fn cap_simd(choice: SimdChoice) {
    crate::simd::cap(simd_level(choice));
}

/// Lowers the process's SIMD cap to `choice` where that is lower (a scene's `[render] simd`).
pub fn lower_simd(choice: SimdChoice) {
    if let Some(l) = simd_level(choice) {
        crate::simd::lower(l);
    }
}

/// Whether the path loop can run at `lanes` here: 8 lanes need AVX2 (and a SIMD cap that
/// allows it).
pub fn check_lanes(lanes: Lanes) -> Result<(), String> {
    use crate::simd::Level;
    match lanes {
        Lanes::Auto | Lanes::One => Ok(()),
        Lanes::Eight if crate::simd::level() >= Level::Avx2 => Ok(()),
        Lanes::Eight => Err(format!(
            "8 lanes (render.lanes, --lanes) need AVX2 with FMA: {}",
            if crate::simd::cpu_level() < Level::Avx2 {
                "this CPU has none"
            } else {
                "the SIMD cap (--simd) forbids it"
            }
        )),
    }
}

/// Samples per frame at these settings.
pub fn samples_per_frame(s: &Settings) -> u64 {
    s.width as u64 * s.height as u64 * s.spp as u64
}
