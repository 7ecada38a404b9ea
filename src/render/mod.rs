//! The `render` stage: world geometry in, linear film out.
//!
//! `bvh.rs` (obvhs wrapper), `camera.rs`, `sampler.rs`, `light.rs` (emitters),
//! `integrator.rs` (path tracing), `film.rs` (the image). A frame is cut into tiles that
//! rayon renders in parallel; every pixel's samples depend only on
//! (seed, frame, pixel, sample, dimension), so the result is the same for any thread count.

pub mod bvh;
pub mod bvh8;
pub mod camera;
pub mod film;
pub mod huge_pages;
pub mod integrator;
pub mod light;
pub mod sampler;
pub mod texture;

use std::sync::atomic::{AtomicBool, Ordering};

use glam::Vec3;
use rayon::prelude::*;

use crate::scene::{LightSampling, SamplerKind};
use crate::world::World;
use bvh::Bvh;
use camera::PinholeCamera;
use film::Image;
use light::Lights;
use sampler::Sampler;

/// What the integrator needs to know, independent of the scene file.
#[derive(Debug, Clone, Copy)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub max_depth: Option<u32>,
    pub rr_depth: u32,
    pub seed: u64,
    pub sampler: SamplerKind,
    pub light_sampling: LightSampling,
}

impl RenderSettings {
    pub fn from_scene(scene: &crate::scene::Scene) -> Self {
        RenderSettings {
            width: scene.output.width,
            height: scene.output.height,
            spp: scene.render.spp,
            max_depth: scene.render.max_depth,
            rr_depth: scene.render.rr_depth,
            seed: scene.render.seed,
            sampler: scene.render.sampler,
            light_sampling: scene.render.light_sampling,
        }
    }
}

/// A world prepared for rendering: BVH built, emitters collected.
pub struct Renderer {
    pub world: World,
    pub bvh: Bvh,
    pub lights: Lights,
    pub settings: RenderSettings,
}

/// Tile edge in pixels: small enough to balance two cores, large enough to amortise scheduling.
pub const TILE: u32 = 16;

/// A rendered frame with its optional guide buffers.
pub struct Frame {
    pub image: Image,
    pub albedo: Option<Image>,
    pub normal: Option<Image>,
    pub stats: FrameStats,
}

/// Counts of what went wrong in a frame without stopping it.
#[derive(Debug, Default, Clone, Copy)]
pub struct FrameStats {
    /// Samples whose radiance was NaN or infinite (dropped, as pbrt does).
    pub invalid_samples: u64,
}

impl Renderer {
    pub fn new(world: World, settings: RenderSettings) -> Renderer {
        let bvh = Bvh::build(&world.triangle_positions(), bvh::BuildQuality::default().params());
        Self::with_bvh(world, settings, bvh)
    }

    /// With a BVH the caller built (or refitted) over `world.triangles`, in their order.
    pub fn with_bvh(world: World, settings: RenderSettings, bvh: Bvh) -> Renderer {
        let lights = Lights::new(&world, settings.light_sampling);
        Renderer { world, bvh, lights, settings }
    }

    /// Renders one frame. `on_tile(samples)` is called after each tile (for progress);
    /// `cancel` stops early (the partial image is then meaningless and returned as `None`).
    pub fn render(
        &self,
        frame: i64,
        on_tile: &(dyn Fn(u64) + Sync),
        cancel: &AtomicBool,
    ) -> Option<(Image, FrameStats)> {
        self.render_frame(frame, false, on_tile, cancel).map(|f| (f.image, f.stats))
    }

    /// Renders a frame; with `aovs`, also the per-pixel mean first-hit albedo and shading
    /// normal (the guides of the joint bilateral denoiser).
    pub fn render_frame(
        &self,
        frame: i64,
        aovs: bool,
        on_tile: &(dyn Fn(u64) + Sync),
        cancel: &AtomicBool,
    ) -> Option<Frame> {
        let s = self.settings;
        let cam = PinholeCamera::new(&self.world.camera, s.width, s.height);
        let tiles_x = s.width.div_ceil(TILE);
        let tiles_y = s.height.div_ceil(TILE);
        let tiles: Vec<(u32, u32)> = (0..tiles_y).flat_map(|ty| (0..tiles_x).map(move |tx| (tx, ty))).collect();
        type TileOut = (Vec<Vec3>, Vec<(Vec3, Vec3)>, u64);
        let results: Vec<Option<TileOut>> = tiles
            .par_iter()
            .map(|&(tx, ty)| {
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                let x0 = tx * TILE;
                let y0 = ty * TILE;
                let x1 = (x0 + TILE).min(s.width);
                let y1 = (y0 + TILE).min(s.height);
                let mut out = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
                let mut aux = Vec::with_capacity(if aovs { out.capacity() } else { 0 });
                let mut invalid = 0u64;
                for y in y0..y1 {
                    for x in x0..x1 {
                        let pixel = y as u64 * s.width as u64 + x as u64;
                        let mut sum = Vec3::ZERO;
                        let (mut asum, mut nsum) = (Vec3::ZERO, Vec3::ZERO);
                        for i in 0..s.spp {
                            let mut smp = Sampler::new(s.sampler, s.seed, frame, pixel, i, s.spp);
                            // Box filter: a uniform position inside the pixel square.
                            let (jx, jy) = smp.next_2d();
                            let (o, d) = cam.ray(x as f32 + jx, y as f32 + jy);
                            let mut first = None;
                            let li = self.radiance_aov(o, d, &mut smp, &mut first);
                            if let Some((a, n)) = first {
                                asum += a;
                                nsum += n;
                            }
                            if li.is_finite() {
                                sum += li;
                            } else {
                                invalid += 1;
                            }
                        }
                        out.push(sum / s.spp as f32);
                        if aovs {
                            aux.push((asum / s.spp as f32, nsum.normalize_or_zero()));
                        }
                    }
                }
                on_tile(((x1 - x0) * (y1 - y0)) as u64 * s.spp as u64);
                Some((out, aux, invalid))
            })
            .collect();
        let mut img = Image::new(s.width, s.height);
        let (mut albedo, mut normal) = (Image::new(s.width, s.height), Image::new(s.width, s.height));
        let mut stats = FrameStats::default();
        for (&(tx, ty), r) in tiles.iter().zip(results) {
            let (px, aux, invalid) = r?;
            stats.invalid_samples += invalid;
            let x0 = tx * TILE;
            let y0 = ty * TILE;
            let w = (x0 + TILE).min(s.width) - x0;
            for (k, v) in px.into_iter().enumerate() {
                let x = x0 + k as u32 % w;
                let y = y0 + k as u32 / w;
                let i = (y * s.width + x) as usize;
                img.pixels[i] = v;
                if let Some((a, n)) = aux.get(k) {
                    albedo.pixels[i] = *a;
                    normal.pixels[i] = *n;
                }
            }
        }
        let (albedo, normal) = if aovs { (Some(albedo), Some(normal)) } else { (None, None) };
        Some(Frame { image: img, albedo, normal, stats })
    }
}
