//! A frame's pixels, as pbrt layers them: tiles in parallel (`Renderer::render_frame`), a
//! pixel's samples in batches of up to eight (`FramePixels::samples`), a batch's camera rays
//! (`camera_batch`), and the path loop over the batch's lanes (`Renderer::li`, `path.rs`).
//!
//! A batch is consecutive samples of one pixel. Their camera rays are traced together as a
//! packet (`Bvh::intersect8`) only where they are coherent: a pinhole at a still instant over
//! an opaque still tree. A lens spreads the origins over the aperture and a shutter the times,
//! and the packet's traversal would visit the union of the rays' nodes.

use glam::Vec3;

use super::super::Renderer;
use super::super::camera::Camera;
use super::super::film::PixelSum;
use super::super::motion::Shutter;
use super::super::sampler::{FrameSampler, Sampler, StreamPosition};
use super::path::{CameraRays, Streams};
use crate::simd::lanes::MAX;

/// A pixel's sums over its samples, and the surface at its centre (for the geometric AOVs).
#[derive(Default, Clone, Copy)]
pub(crate) struct PixelResult {
    pub sum: PixelSum,
    /// The sums over the first half of the samples (for adaptive sampling's check and the
    /// denoiser's half buffers), and whether the last check found the pixel converged.
    pub half: PixelSum,
    pub converged: bool,
    pub centre: Option<super::aov::CentreHit>,
}

/// What a frame's pixels share.
pub(crate) struct FramePixels<'a> {
    pub r: &'a Renderer,
    pub cam: Camera,
    pub shutter: Option<&'a Shutter>,
    pub fs: FrameSampler,
    /// A batch's camera rays are traced as a packet (see the module's note).
    packets: bool,
}

/// A sample's camera numbers: film, lens (where there is one), time (where there is a shutter).
type CameraNumbers = ((f32, f32), (f32, f32), Option<f32>);

impl<'a> FramePixels<'a> {
    pub(crate) fn new(r: &'a Renderer, cam: Camera, shutter: Option<&'a Shutter>, fs: FrameSampler) -> Self {
        let pinhole = cam.is_pinhole() && shutter.is_none();
        FramePixels { r, cam, shutter, fs, packets: r.packets && pinhole }
    }

    /// A sample's camera numbers, in the order of its dimensions: film, lens, time.
    #[inline]
    fn camera_numbers(&self, smp: &mut Sampler) -> CameraNumbers {
        let lens = self.cam.has_lens();
        // Without a lens or a shutter the first vertex's numbers come next: one batch.
        let u_film = if lens || self.shutter.is_some() { smp.next_2d() } else { smp.next_2d_then_vertex() };
        // The lens and the time take a dimension only where there is one, so pinhole
        // renders of still frames keep their sample numbers.
        let u_lens = if lens { smp.next_2d() } else { (0.5, 0.5) };
        let u_time = self.shutter.map(|_| smp.next_1d());
        (u_film, u_lens, u_time)
    }

    /// The camera ray of a sample of pixel (x, y) with numbers `n`, and its time.
    #[inline]
    fn camera_ray(&self, x: u32, y: u32, (u_film, u_lens, u_time): CameraNumbers) -> (f32, (Vec3, Vec3)) {
        let (jx, jy) = self.r.filter.sample(u_film);
        let (fx, fy) = (x as f32 + jx, y as f32 + jy);
        match (self.shutter, u_time) {
            (Some(sh), Some(u)) => {
                let t = sh.time(u);
                (t, sh.ray(&self.cam, fx, fy, u_lens, t))
            }
            _ => (0.0, self.cam.generate_ray(fx, fy, u_lens)),
        }
    }

    /// The camera rays of samples `first..first + n` (n <= 8) of pixel (x, y), with their
    /// streams' places after the camera's numbers, traced as a packet where that pays.
    #[inline]
    fn camera_batch(
        &self,
        smp: &mut Sampler,
        (x, y, pixel): (u32, u32, u64),
        first: u32,
        n: usize,
    ) -> (CameraRays, [StreamPosition; MAX]) {
        let mut rays = CameraRays { o: [Vec3::ZERO; MAX], d: [Vec3::ZERO; MAX], time: [0.0; MAX], hits: None, n };
        let mut at = [smp.position(); MAX];
        if self.cam.is_pinhole() && self.shutter.is_none() {
            // A pinhole at a still instant: the film positions first, then the eight
            // directions at once (the bits of `generate_ray`).
            let (mut fx, mut fy) = ([0f32; MAX], [0f32; MAX]);
            for j in 0..n {
                self.fs.restart(smp, x, y, pixel, first + j as u32);
                let (jx, jy) = self.r.filter.sample(self.camera_numbers(smp).0);
                (fx[j], fy[j]) = (x as f32 + jx, y as f32 + jy);
                at[j] = smp.position();
            }
            // A short batch repeats its first ray.
            for j in n..MAX {
                (fx[j], fy[j]) = (fx[0], fy[0]);
            }
            rays.d = self.cam.pinhole_directions8(&fx, &fy);
            rays.o = [self.cam.origin(); MAX];
        } else {
            for (j, at) in at.iter_mut().enumerate().take(n) {
                self.fs.restart(smp, x, y, pixel, first + j as u32);
                (rays.time[j], (rays.o[j], rays.d[j])) = self.camera_ray(x, y, self.camera_numbers(smp));
                *at = smp.position();
            }
            for j in n..MAX {
                (rays.o[j], rays.d[j], rays.time[j]) = (rays.o[0], rays.d[0], rays.time[0]);
            }
        }
        // A packet of one is a single ray, traced alone.
        if self.packets && n > 1 {
            rays.hits = Some(self.r.accel.intersect8(&rays.o, &rays.d, f32::INFINITY));
        }
        (rays, at)
    }

    /// Samples `range` of pixel (x, y) (`pixel` its row-major index) into `p`, the sum of
    /// those before `range.end / 2` kept as `half`, drawing through `smp` (whose per-pixel
    /// tables it reuses across the pixel's samples).
    pub(crate) fn samples(
        &self,
        smp: &mut Sampler,
        x: u32,
        y: u32,
        pixel: u64,
        range: std::ops::Range<u32>,
        p: &mut PixelResult,
    ) {
        let (mut i, upto) = (range.start, range.end);
        while i < upto {
            let n = (upto - i).min(MAX as u32);
            let (rays, at) = self.camera_batch(smp, (x, y, pixel), i, n as usize);
            let mut streams = Streams::new(&self.fs, smp, (x, y, pixel), i, at);
            let results = self.r.li(&rays, &mut streams);
            for (j, r) in results.iter().enumerate().take(n as usize) {
                if i + j as u32 == upto / 2 {
                    p.half = p.sum;
                }
                p.sum.add(r);
            }
            i += n;
        }
    }
}
