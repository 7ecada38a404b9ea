//! Post benchmark: the filters at 512² and 2048² on 1 and 2 threads (median of 5 after a
//! warm-up, as the OpenCV peer script times), and the joint bilateral denoiser's RMSE on the
//! Cornell box against the reference.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::Serialize;

use super::{BenchError, median_ms};
use crate::eval::World;
use crate::model::Scene;
use crate::post::display::DisplaySettings;
use crate::post::{ImageU8, features, filters, pipeline};
use crate::render::film::Image;
use crate::render::{self, Renderer};

#[derive(Debug, Serialize)]
pub struct PostTiming {
    pub op: String,
    pub size: usize,
    pub ms_1_thread: f64,
    pub ms_2_threads: f64,
}

#[derive(Debug, Serialize)]
pub struct DenoiseRun {
    pub spp: u32,
    pub rmse_before: f64,
    pub rmse_after: f64,
    pub reduction: f64,
    pub relmse_before: f64,
    pub relmse_after: f64,
    /// The pass alone (the frame's post processing on the current thread pool).
    pub denoise_ms: f64,
}

#[derive(Debug, Serialize)]
pub struct PostReport {
    pub timings: Vec<PostTiming>,
    pub denoise: Vec<DenoiseRun>,
    pub denoise_pass: String,
}

/// Filter timings on an 8-bit image (grey and RGB) at 512 and 2048 (4 x 4 tiles), 1 and 2
/// threads (median of 5 after a warm-up, like the OpenCV peer script); and the joint
/// bilateral denoiser on the Cornell box at 16 and 64 spp against `reference`.
pub fn run(
    grey: &ImageU8,
    rgb: &ImageU8,
    cornell: &Scene,
    reference: &Image,
    pass: &str,
) -> Result<PostReport, BenchError> {
    let tile = |img: &ImageU8| {
        let (w, h, c) = (img.width * 4, img.height * 4, img.channels);
        let mut d = vec![0u8; w * h * c];
        for y in 0..h {
            for x in 0..w {
                let s = ((y % img.height) * img.width + x % img.width) * c;
                d[(y * w + x) * c..(y * w + x) * c + c].copy_from_slice(&img.data[s..s + c]);
            }
        }
        ImageU8 { width: w, height: h, channels: c, data: d }
    };
    let (grey4, rgb4) = (tile(grey), tile(rgb));
    let pools = [super::pool(1)?, super::pool(2)?];
    let mut timings = Vec::new();
    for (g, r) in [(grey, rgb), (&grey4, &rgb4)] {
        let (gf, rf) = (g.to_f32(), r.to_f32());
        type Op<'a> = (&'static str, Box<dyn Fn() + Sync + 'a>);
        let ops: Vec<Op> = vec![
            (
                "bilateral grey u8",
                Box::new(|| {
                    std::hint::black_box(filters::bilateral_u8(g, 9, 25.0, 3.0));
                }),
            ),
            (
                "bilateral grey f32",
                Box::new(|| {
                    std::hint::black_box(filters::bilateral_f32(&gf, 9, 25.0, 3.0));
                }),
            ),
            (
                "bilateral RGB u8",
                Box::new(|| {
                    std::hint::black_box(filters::bilateral_u8(r, 9, 25.0, 3.0));
                }),
            ),
            (
                "bilateral RGB f32",
                Box::new(|| {
                    std::hint::black_box(filters::bilateral_f32(&rf, 9, 25.0, 3.0));
                }),
            ),
            (
                "Gaussian grey u8",
                Box::new(|| {
                    std::hint::black_box(filters::gaussian_u8(g, 2.0));
                }),
            ),
            (
                "Gaussian grey f32",
                Box::new(|| {
                    std::hint::black_box(filters::gaussian_f32(&gf, 2.0));
                }),
            ),
            (
                "Gaussian RGB u8",
                Box::new(|| {
                    std::hint::black_box(filters::gaussian_u8(r, 2.0));
                }),
            ),
            (
                "Harris f32 + corner rule",
                Box::new(|| {
                    let h = features::harris(&gf, 3, 0.04, false);
                    std::hint::black_box(features::harris_corners(&h, gf.width, gf.height, 0.01));
                }),
            ),
            (
                "Canny u8",
                Box::new(|| {
                    std::hint::black_box(features::canny(g, 50.0, 150.0));
                }),
            ),
        ];
        for (name, op) in &ops {
            let t1 = pools[0].install(|| median_ms(op.as_ref()));
            let t2 = pools[1].install(|| median_ms(op.as_ref()));
            timings.push(PostTiming { op: name.to_string(), size: g.width, ms_1_thread: t1, ms_2_threads: t2 });
        }
    }
    let p = pipeline::parse(pass)?;
    let mut denoise = Vec::new();
    for spp in [16u32, 64] {
        let mut settings = render::Settings::new(&cornell.render, &cornell.output);
        settings.spp = spp;
        let r = Renderer::new(World::at_frame(cornell, 0), settings);
        let f = r.render_frame(0, true, &|_| {}, &AtomicBool::new(false)).ok_or(BenchError::Cancelled)?;
        let disp = DisplaySettings { tonemap: cornell.render.tonemap, exposure: cornell.render.exposure };
        let (w, h) = (f.image.width, f.image.height);
        let halves = f.denoise.as_ref().map(|l| pipeline::denoise_input(l, w, h)).transpose()?;
        let aux = pipeline::Aux { albedo: f.albedo.as_ref(), normal: f.normal.as_ref(), denoise: halves.as_ref() };
        let t = Instant::now();
        let out = pipeline::process(std::slice::from_ref(&p), &f.image, aux, disp)?;
        let denoise_ms = t.elapsed().as_secs_f64() * 1e3;
        let before = crate::compare::rmse(&f.image, reference)?;
        let after = crate::compare::rmse(&out.film, reference)?;
        denoise.push(DenoiseRun {
            spp,
            rmse_before: before,
            rmse_after: after,
            reduction: 1.0 - after / before,
            relmse_before: crate::compare::relmse(&f.image, reference)?,
            relmse_after: crate::compare::relmse(&out.film, reference)?,
            denoise_ms,
        });
    }
    Ok(PostReport { timings, denoise, denoise_pass: pass.to_string() })
}

impl std::fmt::Display for PostReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{:28} {:>6} {:>10} {:>10}", "op", "size", "1 thr ms", "2 thr ms")?;
        for t in &self.timings {
            writeln!(f, "{:28} {:>6} {:>10.2} {:>10.2}", t.op, t.size, t.ms_1_thread, t.ms_2_threads)?;
        }
        write!(f, "denoise ({}), Cornell box vs Mitsuba reference:", self.denoise_pass)?;
        for d in &self.denoise {
            write!(
                f,
                "\n  {:3} spp: RMSE {:.5} -> {:.5} ({:.1}% lower), relMSE {:.6} -> {:.6}, in {:.1} ms",
                d.spp,
                d.rmse_before,
                d.rmse_after,
                d.reduction * 100.0,
                d.relmse_before,
                d.relmse_after,
                d.denoise_ms
            )?;
        }
        Ok(())
    }
}
