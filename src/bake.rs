//! The frame loop: for every requested frame, the scene evaluated (pose, deformed meshes),
//! the world rendered, its post passes run, and its files written atomically; with
//! progress, `--skip-existing` resume, and the deformed meshes exported from the same
//! evaluation when asked.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::eval::World;
use crate::eval::world::{deform_all, deform_flat, instanced, neighbour, shutter_motion};
use crate::model::{ImageFormat, Scene};
use crate::output::{self, OutputError};
use crate::post::display::DisplaySettings;
use crate::post::pipeline::{self, PostError};
use crate::render::accel::refit::FrameTrees;
use crate::render::{self, Renderer};

pub struct BakeOptions {
    pub frames: Vec<i64>,
    pub skip_existing: bool,
    pub quiet: bool,
    /// Set by a signal handler: the frame in flight is abandoned, nothing partial is written.
    pub cancel: Arc<AtomicBool>,
    /// Also write every deformed mesh of each rendered frame (an `--export-geometry` pattern).
    pub export_geometry: Option<String>,
}

#[derive(Debug, Default)]
pub struct BakeSummary {
    pub rendered: usize,
    pub skipped: usize,
    pub written: Vec<PathBuf>,
    pub meshes_written: usize,
    pub samples: u64,
    pub elapsed: Duration,
    pub invalid_samples: u64,
    pub cancelled: bool,
}

/// What stops a bake.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    #[error("output path \"{pattern}\" has no {{frame}} placeholder, so {frames} frames would overwrite each other")]
    NoFramePlaceholder { pattern: String, frames: usize },
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Post(#[from] PostError),
    #[error(transparent)]
    Pattern(#[from] crate::output::PatternError),
}

/// The files frame `f` produces, one per format.
pub fn frame_files(scene: &Scene, f: i64) -> Vec<(ImageFormat, PathBuf)> {
    scene.output.formats.iter().map(|&fmt| (fmt, output::frame_path(&scene.output.pattern, f, fmt))).collect()
}

/// How one of a frame's files is encoded, on the writer thread.
enum Encode {
    /// The image's values are ready; PNG compresses them.
    Png(image::DynamicImage),
    /// The film and the AOV layers.
    Exr(Arc<(crate::render::film::Image, Vec<crate::render::film::Layer>)>, crate::model::ExrPrecision),
}

/// Encodes and writes (atomically) one frame's files, in order; the paths written.
fn write_frame(files: Vec<(PathBuf, Encode)>) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::with_capacity(files.len());
    for (path, encode) in files {
        let bytes = match encode {
            Encode::Png(img) => output::encode_png_image(&img)?,
            Encode::Exr(frame, precision) => output::encode_exr_layers(&frame.0, &frame.1, precision)?,
        };
        output::write_atomic(&path, &bytes)?;
        written.push(path);
    }
    Ok(written)
}

/// `ids.json` beside the frames: what each object and material ID of the AOV layers names
/// (ID = 1 + the index below; 0 is the background).
fn write_id_map(scene: &Scene) -> Result<PathBuf, BakeError> {
    let dir =
        std::path::Path::new(&scene.output.pattern).parent().map(std::path::Path::to_path_buf).unwrap_or_default();
    let path = dir.join("ids.json");
    let names = |it: &mut dyn Iterator<Item = String>| -> serde_json::Value {
        serde_json::Value::Object(
            it.enumerate().map(|(i, n)| ((i + 1).to_string(), serde_json::Value::String(n))).collect(),
        )
    };
    let json = serde_json::json!({
        "background": 0,
        "object_id": names(&mut scene.objects.iter().map(|o| o.name.clone())),
        "material_id": names(&mut scene.materials.iter().map(|m| m.name.clone())),
    });
    let text = serde_json::to_string_pretty(&json).expect("JSON of strings");
    output::write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

/// The frames of `opts` still to render (`--skip-existing` leaves out those on disk).
fn pending_frames(scene: &Scene, opts: &BakeOptions) -> Vec<i64> {
    opts.frames
        .iter()
        .copied()
        .filter(|&f| !(opts.skip_existing && frame_files(scene, f).iter().all(|(_, p)| p.is_file())))
        .collect()
}

/// The progress bars: frames done, and the current frame's samples.
struct Progress {
    all: ProgressBar,
    one: ProgressBar,
    samples_per_frame: u64,
    _multi: MultiProgress,
}

impl Progress {
    fn new(quiet: bool, frames: usize, samples_per_frame: u64) -> Progress {
        let multi = MultiProgress::with_draw_target(if quiet {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        });
        let all = multi.add(ProgressBar::new(frames as u64));
        all.set_style(
            ProgressStyle::with_template("{prefix:>6} [{bar:30}] {pos}/{len} frames  {elapsed} elapsed, ETA {eta}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        all.set_prefix("bake");
        let one = multi.add(ProgressBar::new(samples_per_frame));
        one.set_style(
            ProgressStyle::with_template("{prefix:>6} [{bar:30}] {percent:>3}%  {msg}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        Progress { all, one, samples_per_frame, _multi: multi }
    }

    /// Renders frame `f` with `render(on_tile)`, the bar following its tiles.
    fn frame<T>(&self, f: i64, render: impl FnOnce(&(dyn Fn(u64) + Sync)) -> T) -> T {
        self.one.set_prefix(format!("f{f}"));
        self.one.reset();
        let done = AtomicU64::new(0);
        let frame_start = Instant::now();
        let on_tile = |n: u64| {
            let d = done.fetch_add(n, Ordering::Relaxed) + n;
            self.one.set_position(d);
            let secs = frame_start.elapsed().as_secs_f64().max(1e-9);
            self.one.set_message(format!("{:.2} Msamples/s", d as f64 / secs / 1e6));
        };
        let out = render(&on_tile);
        // Adaptive sampling takes fewer samples than the bar's length: the frame is done.
        self.one.set_position(self.samples_per_frame);
        out
    }

    fn finish(&self) {
        self.one.finish_and_clear();
        self.all.finish_and_clear();
    }
}

/// A frame's renderer, evaluated and built (or refitted) from the last frame's where it can
/// be: a static scene builds one world and one BVH for every frame; one where only the
/// camera or materials move keeps its BVH and gets a new world per frame; one whose
/// geometry moves gets the frame-0 tree refitted per frame (see `accel::refit`).
struct Worlds<'a> {
    scene: &'a Scene,
    settings: render::Settings,
    renderer: Option<Renderer>,
    trees: FrameTrees,
}

impl<'a> Worlds<'a> {
    fn new(scene: &'a Scene) -> Worlds<'a> {
        Worlds {
            scene,
            settings: render::Settings::new(&scene.render, &scene.output),
            renderer: None,
            trees: FrameTrees::new(),
        }
    }

    /// The renderer of frame `f`, and the meshes written for `--export-geometry` (from the
    /// same evaluation).
    fn at(&mut self, f: i64, export_geometry: Option<&str>) -> Result<(&Renderer, usize), BakeError> {
        let scene = self.scene;
        let new_world = !(scene.animation.is_static() && self.renderer.is_some());
        let mut meshes = 0;
        if new_world || export_geometry.is_some() {
            let pose = crate::eval::pose(scene, scene.frame_time(f));
            // Exported meshes need every object's vertices; a new world only the flattened
            // ones'; a world whose geometry stays keeps its triangles (no per-frame copy).
            let keeps_geometry = scene.animation.geometry_is_static() && self.renderer.is_some();
            let deformed = match export_geometry {
                Some(_) => deform_all(scene, &pose),
                None if keeps_geometry => Vec::new(),
                None => deform_flat(scene, &pose, &instanced(scene)),
            };
            if let Some(pattern) = export_geometry {
                meshes = output::geometry::write_sample(&scene.objects, &deformed, pattern, f)?.len();
            }
            if new_world {
                let kept = if keeps_geometry { self.renderer.take() } else { None };
                let r = match kept {
                    Some(previous) => {
                        let (mut world, accel) = previous.into_parts();
                        world.repose(scene, &pose);
                        world.motion = shutter_motion(scene, f);
                        Renderer::with_accel(world, self.settings, accel)
                    }
                    None => {
                        let mut world = World::from_pose(scene, &pose, &deformed);
                        world.motion = shutter_motion(scene, f);
                        self.build(world)
                    }
                }
                .with_layers(&scene.output.aovs);
                // The motion AOV needs the vertices and camera of the neighbouring frames.
                let wants_flow = scene.output.aovs.contains(&crate::model::Aov::Motion);
                let neighbour = |g: i64| neighbour(scene, g);
                self.renderer = Some(if wants_flow { r.with_flow(neighbour(f - 1), neighbour(f + 1)) } else { r });
            }
        }
        Ok((self.renderer.as_ref().expect("built above"), meshes))
    }

    /// A renderer for `world`, with the last frame's tree kept or refitted where it can be.
    fn build(&mut self, world: World) -> Renderer {
        let (scene, settings) = (self.scene, self.settings);
        match (self.renderer.take(), scene.animation.geometry_is_static()) {
            (None, true) => Renderer::new(world, settings),
            (Some(r), true) => Renderer::with_accel(world, settings, r.into_accel()),
            // Triangles moving during the shutter: a motion tree of this frame.
            (previous, false) if world.geometry_moves() => {
                let mut bvh = Renderer::build_accel(&world);
                bvh.restore_instances(previous.map(Renderer::into_accel).and_then(|mut b| b.take_instances()));
                Renderer::with_accel(world, settings, bvh)
            }
            (previous, false) => {
                let tris = world.triangle_positions();
                let mut previous = previous.map(Renderer::into_accel);
                // The instances' prototype trees stay (object space); only their top level is
                // rebuilt for this frame's placements.
                let instances = previous.as_mut().and_then(|b| b.take_instances());
                let mut bvh = self.trees.tree_for(&tris, previous, || World::at_frame(scene, 0).triangle_positions());
                bvh.restore_instances(instances);
                Renderer::with_accel(world, settings, bvh)
            }
        }
    }
}

/// Frame `f`'s post passes, corner list and files to encode.
fn post_and_encode(
    scene: &Scene,
    f: i64,
    frame: crate::render::film::Frame,
    display: DisplaySettings,
) -> Result<Vec<(PathBuf, Encode)>, BakeError> {
    let (w, h) = (frame.image.width, frame.image.height);
    let denoise = frame.denoise.as_ref().map(|l| pipeline::denoise_input(l, w, h)).transpose()?;
    let aux = pipeline::Aux { albedo: frame.albedo.as_ref(), normal: frame.normal.as_ref(), denoise: denoise.as_ref() };
    let out = pipeline::process(&scene.post, &frame.image, aux, display)?;
    if let Some(pat) = &scene.output.corners {
        let json =
            serde_json::json!({"frame": f, "count": out.findings.corners.len(), "corners": out.findings.corners});
        let path = output::pattern::expand(pat, f)?;
        let text = serde_json::to_string_pretty(&json).expect("JSON of numbers");
        output::write_atomic(std::path::Path::new(&path), text.as_bytes())?;
    }
    // What runs in parallel (the PNG's display values) runs here, in rayon's pool; the
    // writer thread only compresses and writes.
    let exr = Arc::new((out.film, frame.layers));
    let mut job = Vec::new();
    for (fmt, path) in frame_files(scene, f) {
        let encode = match fmt {
            ImageFormat::Png => Encode::Png(match &out.display {
                Some(d) => output::png_image_u8(d)?,
                None => output::png_image(&exr.0, scene.output.png_depth, display)?,
            }),
            ImageFormat::Exr => Encode::Exr(exr.clone(), scene.output.exr_precision),
        };
        job.push((path, encode));
    }
    Ok(job)
}

/// The writer thread's end of the frame loop: frame f's files are compressed and written
/// there while frame f + 1 renders (PNG compression is serial, and a write waits now and
/// then for the file system's journal). One frame is in flight at a time (the loop takes a
/// frame's result before it hands over the next), so a failed write stops the bake one frame
/// later, and the frames on disk are still a prefix of those rendered.
struct Writer {
    jobs: std::sync::mpsc::Sender<Vec<(PathBuf, Encode)>>,
    written: std::sync::mpsc::Receiver<Result<Vec<PathBuf>, OutputError>>,
    in_flight: bool,
}

impl Writer {
    fn start<'s>(scope: &'s std::thread::Scope<'s, '_>) -> Writer {
        let (jobs, todo) = std::sync::mpsc::channel::<Vec<(PathBuf, Encode)>>();
        let (done, written) = std::sync::mpsc::channel();
        scope.spawn(move || {
            for job in todo {
                if done.send(write_frame(job)).is_err() {
                    break;
                }
            }
        });
        Writer { jobs, written, in_flight: false }
    }

    /// The files of the frame in flight, once written.
    fn take_written(&mut self) -> Result<Option<Vec<PathBuf>>, BakeError> {
        if !std::mem::take(&mut self.in_flight) {
            return Ok(None);
        }
        Ok(Some(self.written.recv().expect("the writer answers every frame it is given")?))
    }

    fn hand_over(&mut self, job: Vec<(PathBuf, Encode)>) {
        self.jobs.send(job).expect("the writer runs until the loop ends");
        self.in_flight = true;
    }
}

/// The frame loop: per frame, evaluate the scene and build or refit the renderer
/// (`Worlds::at`), render, run the post passes and encode (`post_and_encode`), and hand the
/// files to the writer thread.
pub fn run(scene: &Scene, opts: &BakeOptions) -> Result<BakeSummary, BakeError> {
    let start = Instant::now();
    let mut summary = BakeSummary::default();
    if opts.frames.len() > 1 && !output::pattern::has_frame(&scene.output.pattern) {
        return Err(BakeError::NoFramePlaceholder { pattern: scene.output.pattern.clone(), frames: opts.frames.len() });
    }
    let todo = pending_frames(scene, opts);
    summary.skipped = opts.frames.len() - todo.len();
    if scene.output.aovs.iter().any(|a| matches!(a, crate::model::Aov::ObjectId | crate::model::Aov::MaterialId)) {
        summary.written.push(write_id_map(scene)?);
    }
    let mut worlds = Worlds::new(scene);
    let progress = Progress::new(opts.quiet, todo.len(), render::samples_per_frame(&worlds.settings));
    let display = DisplaySettings { tonemap: scene.render.tonemap, exposure: scene.render.exposure };
    let needs_guides = scene.post.iter().any(|p| p.needs_guides());
    std::thread::scope(|scope| -> Result<(), BakeError> {
        let mut writer = Writer::start(scope);
        let take_written = |summary: &mut BakeSummary, writer: &mut Writer| -> Result<(), BakeError> {
            if let Some(paths) = writer.take_written()? {
                summary.written.extend(paths);
                progress.all.inc(1);
            }
            Ok(())
        };
        for &f in &todo {
            if opts.cancel.load(Ordering::Relaxed) {
                summary.cancelled = true;
                break;
            }
            let (r, meshes) = worlds.at(f, opts.export_geometry.as_deref())?;
            summary.meshes_written += meshes;
            let frame = progress.frame(f, |on_tile| r.render_frame(f, needs_guides, on_tile, &opts.cancel));
            let Some(frame) = frame else {
                summary.cancelled = true;
                break;
            };
            summary.samples += frame.stats.samples;
            summary.invalid_samples += frame.stats.invalid_samples;
            let job = post_and_encode(scene, f, frame, display)?;
            take_written(&mut summary, &mut writer)?;
            writer.hand_over(job);
            summary.rendered += 1;
        }
        take_written(&mut summary, &mut writer)
    })?;
    progress.finish();
    summary.elapsed = start.elapsed();
    Ok(summary)
}
