//! Render benchmark: a scene's frame 0 at each of several sample counts, timed, with its
//! RMSE against a reference image when one is given.

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::Serialize;

use super::BenchError;
use crate::eval::World;
use crate::model::{ExrPrecision, Scene};
use crate::render::film::Image;
use crate::render::{self, Renderer};

#[derive(Debug, Serialize)]
pub struct RenderRun {
    /// Samples per pixel (with adaptive sampling, the most a pixel takes).
    pub spp: u32,
    /// Samples taken per pixel on average.
    pub mean_spp: f64,
    pub wall_s: f64,
    pub samples_per_s: f64,
    pub rmse: Option<f64>,
    /// The RMSE outside the 1% of pixels with the largest reference standard error (the
    /// material kits' masked RMSE), with `--reference-stderr`.
    pub rmse_masked: Option<f64>,
    pub mean: [f32; 3],
}

#[derive(Debug, Serialize)]
pub struct RenderReport {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub threads: usize,
    pub triangles: usize,
    /// `sobol`, `zsobol`, `pmj02` or `independent`.
    pub sampler: String,
    pub seed: u64,
    /// Paths the path loop traces together: 8 (AVX2 lanes) or 1.
    pub lanes: usize,
    /// Adaptive sampling's threshold, first check and metric (`relative` or `absolute`;
    /// none: off).
    pub adaptive: Option<(f32, u32, String)>,
    pub build_s: f64,
    /// Of the first run.
    pub samples_per_s: f64,
    pub wall_s: f64,
    pub runs: Vec<RenderRun>,
}

/// The fraction of pixels the masked RMSE leaves out (the kits' convention).
pub const MASK_TOP: f64 = 0.01;

/// Renders frame 0 of a scene at each spp; RMSE against `reference` (linear) if given, and
/// the masked RMSE with the reference's per-pixel standard error `stderr`; each render saved
/// as `render-<spp>spp.exr` in `save` if given.
pub fn run(
    scene: &Scene,
    spps: &[u32],
    reference: Option<&Image>,
    stderr: Option<&Image>,
    save: Option<&Path>,
) -> Result<RenderReport, BenchError> {
    let t0 = Instant::now();
    let mut settings = render::Settings::new(&scene.render, &scene.output);
    let mut renderer = Renderer::new(World::at_frame(scene, 0), settings);
    let build_s = t0.elapsed().as_secs_f64();
    let cancel = AtomicBool::new(false);
    let mut runs = Vec::new();
    for &spp in spps {
        settings.spp = spp;
        renderer.settings = settings;
        let t = Instant::now();
        let (img, stats) = renderer.render(0, &|_| {}, &cancel).ok_or(BenchError::Cancelled)?;
        let wall_s = t.elapsed().as_secs_f64();
        let samples = stats.samples as f64;
        let mean_spp = samples / (settings.width as f64 * settings.height as f64);
        let rmse = reference.map(|r| crate::compare::rmse(&img, r)).transpose()?;
        let rmse_masked = match (reference, stderr) {
            (Some(r), Some(se)) => Some(crate::compare::rmse_masked(&img, r, se, MASK_TOP)?),
            _ => None,
        };
        if let Some(dir) = save {
            let bytes = crate::output::encode_exr(&img, ExrPrecision::F32)?;
            crate::output::write_atomic(&dir.join(format!("render-{spp}spp.exr")), &bytes)?;
        }
        let mean = img.mean().to_array();
        runs.push(RenderRun { spp, mean_spp, wall_s, samples_per_s: samples / wall_s, rmse, rmse_masked, mean });
    }
    Ok(RenderReport {
        scene: scene.source.display().to_string(),
        width: settings.width,
        height: settings.height,
        threads: rayon::current_num_threads(),
        triangles: renderer.accel.len(),
        sampler: format!("{:?}", settings.sampler).to_lowercase(),
        seed: settings.seed,
        lanes: renderer.lane_width(),
        adaptive: settings.adaptive.map(|a| {
            let last = spps.last().copied().unwrap_or(1);
            (a.threshold, a.first_check(last).unwrap_or(0), format!("{:?}", a.metric).to_lowercase())
        }),
        build_s,
        samples_per_s: runs.first().map_or(0.0, |r| r.samples_per_s),
        wall_s: runs.first().map_or(0.0, |r| r.wall_s),
        runs,
    })
}

impl std::fmt::Display for RenderReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        write!(
            f,
            "{} at {}x{}, {} triangles, {} thread(s), sampler {} seed {}, {}; BVH + lights {:.3} s",
            r.scene,
            r.width,
            r.height,
            r.triangles,
            r.threads,
            r.sampler,
            r.seed,
            if r.lanes == 8 { "paths in lanes of 8" } else { "a path at a time" },
            r.build_s
        )?;
        if let Some((t, first, metric)) = &r.adaptive {
            write!(f, "; adaptive sampling ({metric} error), threshold {t}, first check at {first} spp")?;
        }
        for run in &r.runs {
            let mut rmse = run.rmse.map(|e| format!("  RMSE {e:.5}")).unwrap_or_default();
            if let Some(e) = run.rmse_masked {
                rmse += &format!(", masked {e:.5}");
            }
            let taken = if r.adaptive.is_some() { format!(" (mean {:.1})", run.mean_spp) } else { String::new() };
            write!(
                f,
                "\n  {:5} spp{taken}: {:8.3} s  {:6.2} Msamples/s  mean ({:.5}, {:.5}, {:.5}){rmse}",
                run.spp,
                run.wall_s,
                run.samples_per_s / 1e6,
                run.mean[0],
                run.mean[1],
                run.mean[2]
            )?;
        }
        Ok(())
    }
}
