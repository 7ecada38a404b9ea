//! The frame loop: scene → world → render → output, for every requested frame, with
//! progress, `--skip-existing` resume, and atomic frame writes.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::output::{self, DisplaySettings};
use crate::render::bvh::Bvh;
use crate::render::{RenderSettings, Renderer};
use crate::scene::{ImageFormat, Scene};
use crate::world::World;

pub struct BakeOptions {
    pub frames: Vec<i64>,
    pub skip_existing: bool,
    pub quiet: bool,
    /// Set by a signal handler: the frame in flight is abandoned, nothing partial is written.
    pub cancel: Arc<AtomicBool>,
}

#[derive(Debug, Default)]
pub struct BakeSummary {
    pub rendered: usize,
    pub skipped: usize,
    pub written: Vec<PathBuf>,
    pub samples: u64,
    pub elapsed: Duration,
    pub invalid_samples: u64,
    pub cancelled: bool,
}

/// The files frame `f` produces, one per format.
pub fn frame_files(scene: &Scene, f: i64) -> Vec<(ImageFormat, PathBuf)> {
    scene.output.formats.iter().map(|&fmt| (fmt, output::frame_path(&scene.output.pattern, f, fmt))).collect()
}

/// Film for EXR, the display image for PNG (when display passes ran), and what analysis found.
type PostOutput = (crate::render::film::Image, Option<crate::post::ImageU8>, crate::post::pipeline::Findings);

/// Applies the scene's post passes: linear ones to the film (what EXR receives), display
/// ones to the 8-bit tone-mapped image (what PNG receives, when there are any).
fn post_process(scene: &Scene, frame: &crate::render::Frame, display: DisplaySettings) -> Result<PostOutput, String> {
    use crate::post::pipeline::{Guides, Stage, apply_display, apply_linear};
    if scene.post.is_empty() {
        return Ok((frame.image.clone(), None, Default::default()));
    }
    let (a, n) = (frame.albedo.as_ref().map(output::to_f32), frame.normal.as_ref().map(output::to_f32));
    let lin =
        apply_linear(&scene.post, &output::to_f32(&frame.image), &Guides { albedo: a.as_ref(), normal: n.as_ref() })?;
    let img = output::from_f32(&lin);
    let (disp, found) = if scene.post.iter().any(|p| p.stage == Stage::Display) {
        let (d, f) = apply_display(&scene.post, &output::to_display_u8(&img, display));
        (Some(d), f)
    } else {
        (None, Default::default())
    };
    Ok((img, disp, found))
}

pub fn run(scene: &Scene, opts: &BakeOptions) -> Result<BakeSummary, String> {
    let start = Instant::now();
    let mut summary = BakeSummary::default();
    if opts.frames.len() > 1 && !output::pattern::has_frame(&scene.output.pattern) {
        return Err(format!(
            "output path \"{}\" has no {{frame}} placeholder, so {} frames would overwrite each other",
            scene.output.pattern,
            opts.frames.len()
        ));
    }
    let todo: Vec<i64> = opts
        .frames
        .iter()
        .copied()
        .filter(|&f| !(opts.skip_existing && frame_files(scene, f).iter().all(|(_, p)| p.is_file())))
        .collect();
    summary.skipped = opts.frames.len() - todo.len();

    let settings = RenderSettings::from_scene(scene);
    let samples_per_frame = settings.width as u64 * settings.height as u64 * settings.spp as u64;
    let multi = MultiProgress::with_draw_target(if opts.quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    });
    let all = multi.add(ProgressBar::new(todo.len() as u64));
    all.set_style(
        ProgressStyle::with_template("{prefix:>6} [{bar:30}] {pos}/{len} frames  {elapsed} elapsed, ETA {eta}")
            .unwrap()
            .progress_chars("=> "),
    );
    all.set_prefix("bake");
    let one = multi.add(ProgressBar::new(samples_per_frame));
    one.set_style(
        ProgressStyle::with_template("{prefix:>6} [{bar:30}] {percent:>3}%  {msg}").unwrap().progress_chars("=> "),
    );

    let display_settings = DisplaySettings { tonemap: scene.render.tonemap, exposure: scene.render.exposure };
    let display = display_settings;
    // A static scene builds one world and one BVH for every frame; an animated one is
    // evaluated per frame and its BVH refitted (see `frame_bvh`).
    let is_static = scene.animation.is_static();
    let mut renderer: Option<Renderer> = None;
    let mut base: Option<BaseBvh> = None;
    for &f in &todo {
        if opts.cancel.load(Ordering::Relaxed) {
            summary.cancelled = true;
            break;
        }
        if is_static && renderer.is_none() {
            renderer = Some(Renderer::new(World::at_frame(scene, f), settings));
        } else if !is_static {
            let world = World::at_frame(scene, f);
            let bvh = frame_bvh(scene, &world, &mut base);
            renderer = Some(Renderer::with_bvh(world, settings, bvh));
        }
        let r = renderer.as_ref().unwrap();
        one.set_prefix(format!("f{f}"));
        one.reset();
        let done = AtomicU64::new(0);
        let frame_start = Instant::now();
        let on_tile = |n: u64| {
            let d = done.fetch_add(n, Ordering::Relaxed) + n;
            one.set_position(d);
            let secs = frame_start.elapsed().as_secs_f64().max(1e-9);
            one.set_message(format!("{:.2} Msamples/s", d as f64 / secs / 1e6));
        };
        let needs_guides =
            scene.post.iter().any(|p| matches!(p.pass, crate::post::pipeline::Pass::JointBilateral { .. }));
        let Some(frame) = r.render_frame(f, needs_guides, &on_tile, &opts.cancel) else {
            summary.cancelled = true;
            break;
        };
        let stats = frame.stats;
        let (img, display, found) = post_process(scene, &frame, display)?;
        if let Some(pat) = &scene.output.corners {
            let json = serde_json::json!({"frame": f, "count": found.corners.len(), "corners": found.corners});
            let path = output::pattern::expand(pat, f)?;
            output::write_atomic(std::path::Path::new(&path), serde_json::to_string_pretty(&json).unwrap().as_bytes())?;
        }
        summary.samples += samples_per_frame;
        summary.invalid_samples += stats.invalid_samples;
        for (fmt, path) in frame_files(scene, f) {
            let bytes = match fmt {
                ImageFormat::Png => match &display {
                    Some(d) => output::encode_png_u8(d)?,
                    None => output::encode_png(&img, scene.output.png_depth, display_settings)?,
                },
                ImageFormat::Exr => output::encode_exr(&img, scene.output.exr_precision)?,
            };
            output::write_atomic(&path, &bytes)?;
            summary.written.push(path);
        }
        summary.rendered += 1;
        all.inc(1);
    }
    one.finish_and_clear();
    all.finish_and_clear();
    summary.elapsed = start.elapsed();
    Ok(summary)
}

/// The BVH topology of a scene at frame 0 and its node area there.
struct BaseBvh {
    bvh: Bvh,
    area: f64,
}

/// How much looser than at frame 0 (node area) a refitted tree may get before the frame gets
/// its own tree instead.
const MAX_REFIT_LOOSENING: f64 = 2.0;

/// The BVH of an animated frame: the tree built at frame 0 (whatever frames the bake covers,
/// so a subset bake gets the same trees as a full one: frames stay bit-identical) refitted to
/// this frame's triangles; a fresh tree where the triangle count differs or the refit has
/// loosened the tree more than `MAX_REFIT_LOOSENING` (large rigid motions). Measured with
/// `bake bench skin` (CesiumMan 320x240 16 spp, per frame): refit 0.17-0.19 ms vs CWBVH
/// rebuild 1.7-2.0 ms, and refit + render 3-8 % faster in total (with obvhs's BVH2; the 8-wide
/// tree refits the same way).
fn frame_bvh(scene: &Scene, world: &World, base: &mut Option<BaseBvh>) -> Bvh {
    use crate::render::bvh::{BuildQuality, Layout};
    let tris = world.triangle_positions();
    let base = base.get_or_insert_with(|| {
        let t0 = World::at_frame(scene, 0).triangle_positions();
        let bvh = Bvh::build_with(&t0, BuildQuality::default().params(), Layout::Bvh8);
        let area = bvh.node_area().unwrap_or(0.0);
        BaseBvh { bvh, area }
    });
    let mut bvh = base.bvh.clone();
    if bvh.refit(&tris) && bvh.node_area().is_some_and(|a| a <= MAX_REFIT_LOOSENING * base.area) {
        return bvh;
    }
    Bvh::build(&tris, BuildQuality::default().params())
}
