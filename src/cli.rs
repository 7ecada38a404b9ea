//! Command line: clap definitions, option overrides on the scene, and dispatch to the
//! bake loop, `check` and `bench`. Exit codes: 0 success, 1 render/IO error, 2 usage or
//! scene error, 130 interrupted.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Args, Parser, Subcommand};

use crate::bake::{self, BakeOptions};
use crate::scene::{self, Scene, SceneError};

#[derive(Parser, Debug)]
#[command(name = "bake", version, about = "Render a TOML scene to a PNG/EXR frame sequence with a path tracer")]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub bake: BakeArgs,
}

#[derive(Args, Debug, Clone)]
pub struct RenderOverrides {
    /// Samples per pixel (overrides render.spp).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Image size as WIDTHxHEIGHT (overrides output.resolution).
    #[arg(long, value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Random seed (overrides render.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct BakeArgs {
    /// The scene file (TOML).
    #[arg(required = true)]
    pub scene: Option<PathBuf>,
    #[command(flatten)]
    pub job: JobArgs,
    /// No progress bars and no summary.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Evaluate the animation and print per frame the camera and every node's world
    /// transform, without rendering.
    #[arg(long)]
    pub dry_run: bool,
    /// Render only shard K of N (0-based) of the frames: contiguous blocks (see docs/farm.md).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Write the baked camera and node transforms of every frame to this JSON file.
    #[arg(long, value_name = "OUT.json")]
    pub export_transforms: Option<PathBuf>,
    /// Write every deformed mesh of each frame in world space: a pattern with {mesh} and
    /// {frame}, ending in .ply (binary) or .obj (see docs/cli.md).
    #[arg(long, value_name = "PATTERN")]
    pub export_geometry: Option<String>,
    /// Evaluate at these times in seconds (comma list) instead of frames; {frame} is then
    /// the index of the time. Needs --no-render.
    #[arg(long, value_name = "T0,T1,...", allow_hyphen_values = true)]
    pub times: Option<String>,
    /// Do not render (with --export-geometry or --export-transforms).
    #[arg(long)]
    pub no_render: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RotationInterpolationArg {
    Slerp,
    Nlerp,
}

/// Which frames, where to, and with which render settings: shared by a bake and the
/// farm commands (which pass them on to every task).
#[derive(Args, Debug)]
pub struct JobArgs {
    /// Frames: N, A..B (half-open), A..=B (inclusive), or a comma list. Default: output.frames.
    #[arg(long, short = 'f', allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// Keep every K-th frame of each range.
    #[arg(long, default_value_t = 1)]
    pub step: u32,
    /// Output path pattern (relative to the current folder); its extension (.png or .exr) picks the format.
    #[arg(long, short = 'o')]
    pub output: Option<String>,
    /// Do not render frames whose files already exist (resume a bake).
    #[arg(long)]
    pub skip_existing: bool,
    /// Allow requests beyond the safety limits (resolution, spp; see docs/cli.md).
    #[arg(long)]
    pub no_limits: bool,
    /// For a .glb/.gltf given in place of a scene: the animation to play (name or index).
    #[arg(long, value_name = "NAME|INDEX")]
    pub animation: Option<String>,
    /// LINEAR glTF rotation keys: slerp (the spec, default) or nlerp (as Blender).
    #[arg(long, value_enum)]
    pub rotation_interpolation: Option<RotationInterpolationArg>,
    #[command(flatten)]
    pub overrides: RenderOverrides,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Validate a scene without rendering.
    Check {
        scene: PathBuf,
        /// Also check a frame list.
        #[arg(long, allow_hyphen_values = true)]
        frames: Option<String>,
    },
    /// Benchmarks; build with --release.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Render farms: write/submit a Slurm job array, or list frames still missing.
    #[command(subcommand)]
    Farm(FarmCommand),
    /// Run a post chain on existing images (PNG or EXR, one file or a numbered sequence).
    Post(PostArgs),
    /// Rigid registration (ICP): find the transform that places SOURCE onto TARGET.
    Align(AlignArgs),
    /// Compare two images (PNG or EXR) with the golden-test metric.
    Diff {
        a: PathBuf,
        b: PathBuf,
        /// Per-pixel threshold on any channel.
        #[arg(long, default_value_t = 0.016)]
        threshold: f32,
        /// Write a diff image (|a-b| x 16) here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Args, Debug)]
pub struct PostArgs {
    /// Input image or pattern with {frame} (PNG or EXR).
    pub input: String,
    /// Frames for a pattern input (same syntax as bake --frames).
    #[arg(long, short = 'f', allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// A pass, in order: NAME or NAME:key=value,... (repeatable), e.g. bilateral:d=9,sigma_color=25,sigma_space=3.
    #[arg(long = "pass")]
    pub passes: Vec<String>,
    /// Take the passes from this scene's [[post]] tables (before any --pass).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Output image or pattern (.png or .exr).
    #[arg(long, short = 'o')]
    pub output: String,
    /// Write the Harris corners per frame as JSON (pattern with {frame} for sequences).
    #[arg(long)]
    pub corners: Option<String>,
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

#[derive(Subcommand, Debug)]
pub enum FarmCommand {
    /// Write an `sbatch --array` script whose task i renders shard i/TASKS (and submit it).
    Slurm {
        #[command(flatten)]
        job: FarmJobArgs,
        /// Number of array tasks (shards).
        #[arg(long, default_value_t = 4)]
        tasks: usize,
        #[arg(long)]
        partition: Option<String>,
        /// Extra `#SBATCH` line, e.g. --sbatch-arg=--time=01:00:00 (repeatable).
        #[arg(long = "sbatch-arg", allow_hyphen_values = true)]
        sbatch_args: Vec<String>,
        /// Where to write the script (default: LOGS/bake-<scene>.sbatch).
        #[arg(long)]
        script: Option<PathBuf>,
        /// Folder for the per-task logs (%x-%A_%a.out/.err).
        #[arg(long, default_value = "farm-logs")]
        logs: PathBuf,
        /// Submit with sbatch and print the job id.
        #[arg(long)]
        submit: bool,
        /// With --submit: block until the array ends; exit 1 if any task failed.
        #[arg(long)]
        wait: bool,
    },
    /// List the frames whose files are still missing (to resubmit just those).
    Status {
        #[command(flatten)]
        job: FarmJobArgs,
    },
}

/// The scene and the job options a farm job passes to every task.
#[derive(Args, Debug)]
pub struct FarmJobArgs {
    pub scene: PathBuf,
    #[command(flatten)]
    pub job: JobArgs,
}

#[derive(Args, Debug)]
pub struct AlignArgs {
    /// Points to move: OBJ, PLY, glTF/GLB or .npy (N x 3).
    pub source: PathBuf,
    /// Points to align to.
    pub target: PathBuf,
    #[arg(long, value_enum, default_value = "point-to-point")]
    pub method: crate::align::Method,
    #[arg(long, default_value_t = 50)]
    pub max_iterations: usize,
    /// Maximum correspondence distance (default: 0.1 x the source's bounding-box diagonal, as in the Open3D reference runs).
    #[arg(long)]
    pub max_distance: Option<f64>,
    /// Initial guess: "tx,ty,tz" or "tx,ty,tz,rx,ry,rz" (Euler XYZ degrees) or 16 numbers (row-major 4x4).
    #[arg(long, allow_hyphen_values = true)]
    pub init: Option<String>,
    /// Trimmed ICP: keep only this fraction of the closest pairs (partial overlap).
    #[arg(long)]
    pub trim: Option<f64>,
    /// Iterate on 1/16 then 1/4 of the source points first.
    #[arg(long)]
    pub coarse_to_fine: bool,
    /// Convergence threshold on the change of inlier fraction and of RMSE.
    #[arg(long, default_value_t = 1e-6)]
    pub tolerance: f64,
    /// Write the transformed source here (OBJ).
    #[arg(long)]
    pub apply: Option<PathBuf>,
    /// One line per iteration.
    #[arg(long, short = 'v')]
    pub verbose: bool,
    #[arg(long)]
    pub json: bool,
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Parses `--init`.
pub fn parse_init(s: &str) -> Result<glam::DMat4, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|_| format!("--init: bad number \"{x}\"")))
        .collect::<Result<_, _>>()?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err("--init: numbers must be finite".into());
    }
    match v.len() {
        3 => Ok(glam::DMat4::from_translation(glam::DVec3::new(v[0], v[1], v[2]))),
        6 => {
            let q =
                glam::DQuat::from_euler(glam::EulerRot::XYZ, v[3].to_radians(), v[4].to_radians(), v[5].to_radians());
            Ok(glam::DMat4::from_rotation_translation(q, glam::DVec3::new(v[0], v[1], v[2])))
        }
        16 => Ok(glam::DMat4::from_cols_array(&v.try_into().unwrap()).transpose()),
        n => Err(format!(
            "--init: expected 3 (translation), 6 (translation + Euler XYZ degrees) or 16 (row-major 4x4) numbers, found {n}"
        )),
    }
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// BVH build and closest-hit traversal on the bunny (docs/bench-rays.md).
    Rays {
        /// OBJ mesh (default: the shipped Stanford bunny).
        #[arg(long)]
        mesh: Option<PathBuf>,
        /// Split each triangle 1-to-4 this many times (2 = bunny-1m).
        #[arg(long, default_value_t = 0)]
        subdivide: u32,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Best of this many runs.
        #[arg(long, default_value_t = 3)]
        reps: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// BVH build preset.
        #[arg(long, value_enum, default_value = "fast")]
        build: crate::render::bvh::BuildQuality,
        /// BVH layout.
        #[arg(long, value_enum, default_value = "bvh8")]
        layout: crate::render::bvh::Layout,
        #[arg(long)]
        json: bool,
    },
    /// kd-tree build and 1-NN query rate on 1M points; ICP wall time on the bunny case.
    Align {
        #[arg(long, default_value_t = 1_000_000)]
        points: usize,
        /// Source and target .npy of the bunny case (default: tests/data/icp).
        #[arg(long, num_args = 2, value_names = ["SOURCE", "TARGET"])]
        bunny: Option<Vec<PathBuf>>,
        /// Source and target .npy of a large case (e.g. the Open3D peer's 1M-point cloud).
        #[arg(long, num_args = 2, value_names = ["SOURCE", "TARGET"])]
        big: Option<Vec<PathBuf>>,
        #[arg(long)]
        json: bool,
    },
    /// Post filters on the test images (512 and 2048, 1 and 2 threads) and the joint
    /// bilateral denoiser on the Cornell box at 16 and 64 spp.
    Post {
        /// The denoising pass to measure.
        #[arg(
            long,
            default_value = "joint-bilateral:d=9,sigma_color=0.05,sigma_space=3,sigma_value=0.5,guide=albedo-normal"
        )]
        denoise: String,
        #[arg(long)]
        json: bool,
    },
    /// Animation evaluation only (no rendering): frames/s for a rig of animated nodes.
    Anim {
        #[arg(long, default_value_t = 1000)]
        nodes: usize,
        #[arg(long, default_value_t = 2400)]
        frames: usize,
        #[arg(long)]
        json: bool,
    },
    /// Skinning throughput (4 influences, positions + normals) on 1 and 2 threads, and the
    /// per-frame time of a skinned scene split into evaluate / skin / BVH / render.
    Skin {
        /// Vertices of the synthetic mesh.
        #[arg(long, default_value_t = 1_000_000)]
        vertices: usize,
        /// The skinned scene (default: scenes/cesium-man/cesium-man.toml; "none" to skip).
        #[arg(long)]
        scene: Option<String>,
        /// Frames of the scene to time (0..N, as the Cycles peer script times: 25).
        #[arg(long, default_value_t = 25)]
        frames: usize,
        #[arg(long)]
        json: bool,
    },
    /// Render a scene's frame 0 and report samples/s (and RMSE against --reference).
    Render {
        scene: PathBuf,
        /// Samples per pixel; a comma list runs each.
        #[arg(long, value_delimiter = ',')]
        spp: Vec<u32>,
        #[arg(long, value_parser = parse_resolution)]
        resolution: Option<(u32, u32)>,
        #[arg(long)]
        threads: Option<usize>,
        /// Linear EXR to compute the RMSE against.
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Save each render as EXR in this folder.
        #[arg(long)]
        save: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or("expected WIDTHxHEIGHT, e.g. 640x360")?;
    let w: u32 = w.trim().parse().map_err(|_| format!("bad width \"{w}\""))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("bad height \"{h}\""))?;
    if w == 0 || h == 0 {
        return Err("width and height must be at least 1".into());
    }
    Ok((w, h))
}

/// An error with its exit code.
#[derive(Debug)]
pub enum CliError {
    Usage(String),
    Scene(SceneError),
    Render(String),
    Interrupted(String),
}

impl CliError {
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) | CliError::Scene(_) => 2,
            CliError::Render(_) => 1,
            CliError::Interrupted(_) => 130,
        }
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Usage(m) => write!(f, "error: {m}"),
            CliError::Scene(e) => write!(f, "error: {e}"),
            CliError::Render(m) => write!(f, "error: {m}"),
            CliError::Interrupted(m) => write!(f, "interrupted: {m}"),
        }
    }
}

/// A scene file, or a .glb/.gltf with the default scene around it; import warnings printed.
fn load(path: &Path) -> Result<Scene, CliError> {
    load_with_clip(path, None)
}

fn load_with_clip(path: &Path, animation: Option<&str>) -> Result<Scene, CliError> {
    let s = if is_gltf(path) {
        scene::default_scene::for_gltf(path, animation).map_err(CliError::Scene)?
    } else {
        scene::load_scene(path).map_err(CliError::Scene)?
    };
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    Ok(s)
}

/// `0,0.25,1.5`: finite seconds.
fn parse_times(list: &str) -> Result<Vec<f64>, CliError> {
    let mut out = Vec::new();
    for part in list.split(',') {
        let t: f64 = part
            .trim()
            .parse()
            .map_err(|_| CliError::Usage(format!("--times: \"{part}\" is not a number of seconds")))?;
        if !t.is_finite() {
            return Err(CliError::Usage(format!("--times: {t} is not finite")));
        }
        out.push(t);
    }
    if out.len() as u64 > crate::frames::MAX_FRAMES {
        return Err(CliError::Usage(format!("--times: more than {} times", crate::frames::MAX_FRAMES)));
    }
    Ok(out)
}

fn is_gltf(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"))
}

/// A scene file, or a .glb/.gltf baked with the default scene; then the glTF options.
fn load_job(path: &Path, job: &JobArgs) -> Result<Scene, CliError> {
    let mode = job.rotation_interpolation.map(|r| match r {
        RotationInterpolationArg::Slerp => crate::anim::RotationMode::Slerp,
        RotationInterpolationArg::Nlerp => crate::anim::RotationMode::Nlerp,
    });
    if job.animation.is_some() && !is_gltf(path) {
        return Err(CliError::Usage(
            "--animation chooses the clip of a .glb/.gltf given in place of a scene; in a scene file set `animation` in [[gltf]]".into(),
        ));
    }
    let mut s = load_with_clip(path, job.animation.as_deref())?;
    if let Some(mode) = mode {
        s.set_imported_rotation_mode(mode);
    }
    Ok(s)
}

fn apply_overrides(scene: &mut Scene, o: &RenderOverrides) -> Result<(), CliError> {
    if let Some(spp) = o.spp {
        if spp == 0 {
            return Err(CliError::Usage("--spp must be at least 1".into()));
        }
        scene.render.spp = spp;
    }
    if let Some((w, h)) = o.resolution {
        scene.output.width = w;
        scene.output.height = h;
    }
    if let Some(seed) = o.seed {
        scene.render.seed = seed;
    }
    Ok(())
}

/// Runs `f` on a rayon pool with `threads` workers (all cores when `None`).
fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, CliError> {
    match threads {
        None => Ok(f()),
        Some(0) => Err(CliError::Usage("--threads must be at least 1".into())),
        Some(n) => {
            let pool =
                rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| CliError::Render(e.to_string()))?;
            Ok(pool.install(f))
        }
    }
}

pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Some(Command::Check { scene, frames }) => {
            let s = load(&scene)?;
            if let Some(fr) = frames {
                crate::frames::parse(&fr, 1).map_err(CliError::Usage)?;
            }
            let tris: usize = s.objects.iter().map(|o| o.mesh.indices.len()).sum();
            let emitters =
                s.objects.iter().filter(|o| s.materials[o.material as usize].emission.max_element() > 0.0).count();
            println!(
                "ok: {}: {} objects, {} triangles, {} emissive objects, {}x{}, {} spp, {} frames from output.frames",
                scene.display(),
                s.objects.len(),
                tris,
                emitters,
                s.output.width,
                s.output.height,
                s.render.spp,
                s.output.frames.len()
            );
            Ok(())
        }
        Some(Command::Bench(b)) => bench(b),
        Some(Command::Farm(f)) => farm_command(f),
        Some(Command::Post(p)) => post_command(p),
        Some(Command::Align(a)) => {
            let threads = a.threads;
            with_threads(threads, move || align_command(a))?
        }
        Some(Command::Diff { a, b, threshold, out }) => {
            let read = |p: &Path| -> Result<_, CliError> {
                match crate::output::format_from_extension(&p.to_string_lossy()) {
                    Some(scene::ImageFormat::Exr) => crate::output::read_exr(p),
                    _ => crate::output::read_png(p),
                }
                .map_err(CliError::Usage)
            };
            let (ia, ib) = (read(&a)?, read(&b)?);
            let d = crate::compare::diff(&ia, &ib, threshold).map_err(CliError::Usage)?;
            println!(
                "{:.3}% of pixels differ by more than {threshold}; max {:.5}, mean {:.6}, RMSE {:.6}",
                d.failing_fraction * 100.0,
                d.max_abs,
                d.mean_abs,
                d.rmse
            );
            if let Some(out) = out {
                let img = crate::compare::diff_image(&ia, &ib);
                let disp = crate::output::DisplaySettings { tonemap: scene::ToneMap::Clamp, exposure: 0.0 };
                let bytes = crate::output::encode_png(&img, 8, disp).map_err(CliError::Render)?;
                crate::output::write_atomic(&out, &bytes).map_err(CliError::Render)?;
            }
            Ok(())
        }
        None => bake_command(cli.bake),
    }
}

/// Loads a scene, applies the command line's overrides and output pattern, checks the
/// safety limits, and resolves the frame list.
fn resolve(path: &Path, job: &JobArgs) -> Result<(Scene, Vec<i64>), CliError> {
    let (overrides, output, frames, step, no_limits) =
        (&job.overrides, job.output.as_ref(), job.frames.as_ref(), job.step, job.no_limits);
    let mut s = load_job(path, job)?;
    apply_overrides(&mut s, overrides)?;
    if let Some(out) = output {
        crate::output::pattern::check(out).map_err(|e| CliError::Usage(format!("--output: {e}")))?;
        let fmt = crate::output::format_from_extension(out)
            .ok_or_else(|| CliError::Usage(format!("--output \"{out}\": expected a path ending in .png or .exr")))?;
        s.output.pattern = out.clone();
        s.output.formats = vec![fmt];
    }
    if !no_limits {
        scene::limits::check(&s).map_err(CliError::Usage)?;
    }
    let frames = match frames {
        Some(f) => crate::frames::parse(f, step).map_err(|e| CliError::Usage(format!("--frames: {e}")))?,
        None if step == 0 => return Err(CliError::Usage("--step must be at least 1".into())),
        None => s.output.frames.iter().copied().step_by(step as usize).collect(),
    };
    Ok((s, frames))
}

fn bake_command(args: BakeArgs) -> Result<(), CliError> {
    let path = args
        .scene
        .clone()
        .ok_or_else(|| CliError::Usage("no scene file given (bake SCENE.toml --frames 0..120)".into()))?;
    let (s, mut frames) = resolve(&path, &args.job)?;
    if let Some(sh) = &args.shard {
        let (k, n) = crate::farm::parse_shard(sh).map_err(CliError::Usage)?;
        frames = crate::farm::shard(&frames, k, n);
    }
    let samples: Vec<crate::output::geometry::Sample> = match &args.times {
        Some(list) => {
            if !args.no_render {
                return Err(CliError::Usage("--times evaluates at arbitrary times: add --no-render".into()));
            }
            if args.job.frames.is_some() {
                return Err(CliError::Usage("give --frames or --times, not both".into()));
            }
            parse_times(list)?
                .into_iter()
                .enumerate()
                .map(|(i, time)| crate::output::geometry::Sample { number: i as i64, time })
                .collect()
        }
        None => frames
            .iter()
            .map(|&f| crate::output::geometry::Sample { number: f, time: crate::world::frame_time(&s, f) })
            .collect(),
    };
    if args.no_render && args.export_geometry.is_none() && args.export_transforms.is_none() {
        return Err(CliError::Usage("--no-render needs --export-geometry or --export-transforms".into()));
    }
    if let Some(pat) = &args.export_geometry {
        crate::output::geometry::check_pattern(pat, s.objects.len(), samples.len())
            .map_err(|e| CliError::Usage(format!("--export-geometry {e}")))?;
        let t0 = std::time::Instant::now();
        let files = crate::output::geometry::export(&s, pat, &samples).map_err(CliError::Render)?;
        if !args.quiet {
            eprintln!(
                "wrote {} mesh files ({} meshes x {} samples) in {:.2} s",
                files.len(),
                s.objects.len(),
                samples.len(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    if let Some(out) = &args.export_transforms {
        let export = crate::output::transforms::bake_transforms(&s, &frames);
        let json = serde_json::to_vec_pretty(&export).map_err(|e| CliError::Render(e.to_string()))?;
        crate::output::write_atomic(out, &json).map_err(CliError::Render)?;
        if !args.quiet {
            eprintln!("wrote transforms of {} frames to {}", frames.len(), out.display());
        }
    }
    if args.no_render {
        return Ok(());
    }
    if args.dry_run {
        for rec in crate::output::transforms::bake_transforms(&s, &frames).frames {
            let c = &rec.camera;
            let v = |a: [f64; 3]| format!("({:.4}, {:.4}, {:.4})", a[0], a[1], a[2]);
            println!(
                "frame {} t={:.4}s camera pos {} forward {} up {} vfov {:.3}",
                rec.frame,
                rec.time,
                v(c.position),
                v(c.forward),
                v(c.up),
                c.vfov_deg
            );
            for (name, n) in &rec.nodes {
                let m = glam::DMat4::from_cols_array(&n.world);
                let (sc, r, t) = m.to_scale_rotation_translation();
                println!(
                    "  node {name}: translation {} rotation [w,x,y,z] ({:.4}, {:.4}, {:.4}, {:.4}) scale {}",
                    v(t.to_array()),
                    r.w,
                    r.x,
                    r.y,
                    r.z,
                    v(sc.to_array())
                );
            }
        }
        return Ok(());
    }
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        // A second Ctrl-C while the first is being honoured ends the process at once.
        let _ = ctrlc::set_handler(move || {
            if c.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    }
    let opts = BakeOptions { frames, skip_existing: args.job.skip_existing, quiet: args.quiet, cancel };
    let summary = with_threads(args.job.overrides.threads, || bake::run(&s, &opts))?.map_err(CliError::Render)?;
    let secs = summary.elapsed.as_secs_f64();
    if !args.quiet {
        eprintln!(
            "baked {} frame{} ({} skipped as existing) in {:.2} s, {:.2} Msamples/s; {} file{} written{}",
            summary.rendered,
            if summary.rendered == 1 { "" } else { "s" },
            summary.skipped,
            secs,
            summary.samples as f64 / secs.max(1e-9) / 1e6,
            summary.written.len(),
            if summary.written.len() == 1 { "" } else { "s" },
            summary.written.last().map(|p| format!(", last: {}", p.display())).unwrap_or_default()
        );
        if summary.invalid_samples > 0 {
            eprintln!("warning: {} samples had NaN/infinite radiance and were dropped", summary.invalid_samples);
        }
    }
    if summary.cancelled {
        return Err(CliError::Interrupted(format!(
            "{} frames finished before the interrupt; re-run with --skip-existing to resume",
            summary.rendered
        )));
    }
    Ok(())
}

fn post_command(a: PostArgs) -> Result<(), CliError> {
    use crate::post::pipeline::{self, Guides, Stage};
    let mut passes = Vec::new();
    if let Some(sc) = &a.scene {
        passes.extend(load(sc)?.post);
    }
    for p in &a.passes {
        passes.push(pipeline::parse(p).map_err(|e| CliError::Usage(format!("--pass: {e}")))?);
    }
    if passes.is_empty() {
        return Err(CliError::Usage("no passes: give --pass NAME:key=value,... or --scene".into()));
    }
    let pattern_in = crate::output::pattern::has_frame(&a.input);
    let frames: Vec<Option<i64>> = match (&a.frames, pattern_in) {
        (Some(f), true) => crate::frames::parse(f, 1)
            .map_err(|e| CliError::Usage(format!("--frames: {e}")))?
            .into_iter()
            .map(Some)
            .collect(),
        (None, false) => vec![None],
        (Some(_), false) => {
            return Err(CliError::Usage(format!(
                "--frames given, but the input \"{}\" has no {{frame}} placeholder",
                a.input
            )));
        }
        (None, true) => return Err(CliError::Usage(format!("the input \"{}\" is a pattern: give --frames", a.input))),
    };
    if frames.len() > 1 && !crate::output::pattern::has_frame(&a.output) {
        return Err(CliError::Usage("several frames need an output pattern with {frame}".into()));
    }
    let out_fmt = crate::output::format_from_extension(&a.output)
        .ok_or_else(|| CliError::Usage(format!("-o {}: expected .png or .exr", a.output)))?;
    let bar = indicatif::ProgressBar::new(frames.len() as u64);
    if a.quiet || frames.len() == 1 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let expand = |p: &str, f: Option<i64>| -> Result<PathBuf, CliError> {
        Ok(PathBuf::from(match f {
            Some(f) => crate::output::pattern::expand(p, f).map_err(CliError::Usage)?,
            None => p.to_string(),
        }))
    };
    let disp = crate::output::DisplaySettings { tonemap: scene::ToneMap::Clamp, exposure: 0.0 };
    for f in frames {
        let input = expand(&a.input, f)?;
        let output = expand(&a.output, f)?;
        let is_exr = crate::output::format_from_extension(&input.to_string_lossy()) == Some(scene::ImageFormat::Exr);
        let (bytes, found) = if is_exr {
            let film = crate::output::read_exr(&input).map_err(CliError::Usage)?;
            let lin =
                pipeline::apply_linear(&passes, &crate::output::to_f32(&film), &Guides { albedo: None, normal: None })
                    .map_err(CliError::Usage)?;
            let film = crate::output::from_f32(&lin);
            match out_fmt {
                scene::ImageFormat::Exr => {
                    if passes.iter().any(|p| p.stage == Stage::Display) {
                        return Err(CliError::Usage(
                            "display-stage passes (overlays, Harris, Canny) need a PNG output".into(),
                        ));
                    }
                    (
                        crate::output::encode_exr(&film, scene::ExrPrecision::F32).map_err(CliError::Render)?,
                        Default::default(),
                    )
                }
                scene::ImageFormat::Png => {
                    let (img, found) = pipeline::apply_display(&passes, &crate::output::to_display_u8(&film, disp));
                    (crate::output::encode_png_u8(&img).map_err(CliError::Render)?, found)
                }
            }
        } else {
            // An 8-bit PNG: every pass runs with OpenCV's 8-bit semantics, grey stays grey.
            if out_fmt == scene::ImageFormat::Exr {
                return Err(CliError::Usage("an 8-bit PNG input gives a PNG output".into()));
            }
            let img = crate::output::read_png_u8(&input).map_err(CliError::Usage)?;
            let as_display: Vec<_> = passes
                .iter()
                .cloned()
                .map(|mut p| {
                    p.stage = Stage::Display;
                    p
                })
                .collect();
            if passes.iter().any(|p| matches!(p.pass, pipeline::Pass::JointBilateral { .. })) {
                return Err(CliError::Usage(
                    "joint-bilateral needs the renderer's albedo/normal buffers; it runs in a bake's [[post]]".into(),
                ));
            }
            let (img, found) = pipeline::apply_display(&as_display, &img);
            (crate::output::encode_png_u8(&img).map_err(CliError::Render)?, found)
        };
        crate::output::write_atomic(&output, &bytes).map_err(CliError::Render)?;
        if let Some(c) = &a.corners {
            let json = serde_json::json!({"frame": f, "image": input.display().to_string(), "count": found.corners.len(), "corners": found.corners});
            crate::output::write_atomic(&expand(c, f)?, serde_json::to_string_pretty(&json).unwrap().as_bytes())
                .map_err(CliError::Render)?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(())
}

fn farm_command(f: FarmCommand) -> Result<(), CliError> {
    match f {
        FarmCommand::Status { job } => {
            let (s, frames) = resolve(&job.scene, &job.job)?;
            let missing: Vec<i64> = frames
                .iter()
                .copied()
                .filter(|&fr| !bake::frame_files(&s, fr).iter().all(|(_, p)| p.is_file()))
                .collect();
            if missing.is_empty() {
                println!("all {} frames present", frames.len());
            } else {
                println!(
                    "{} of {} frames missing: {}",
                    missing.len(),
                    frames.len(),
                    crate::farm::format_frames(&missing)
                );
            }
            Ok(())
        }
        FarmCommand::Slurm { job, tasks, partition, sbatch_args, script, logs, submit, wait } => {
            if tasks == 0 {
                return Err(CliError::Usage("--tasks must be at least 1".into()));
            }
            if wait && !submit {
                return Err(CliError::Usage("--wait goes with --submit".into()));
            }
            // Validate everything here, before anything reaches the cluster.
            let (_, frames) = resolve(&job.scene, &job.job)?;
            let cwd = std::env::current_dir().map_err(|e| CliError::Render(e.to_string()))?;
            let abs = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { cwd.join(p) };
            let exe = std::env::current_exe().map_err(|e| CliError::Render(e.to_string()))?;
            let mut a: Vec<String> = vec![exe.display().to_string(), abs(&job.scene).display().to_string()];
            a.push("--frames".into());
            a.push(crate::farm::format_frames(&frames));
            let o = &job.job.overrides;
            if let Some(v) = o.spp {
                a.extend(["--spp".into(), v.to_string()]);
            }
            if let Some((w, h)) = o.resolution {
                a.extend(["--resolution".into(), format!("{w}x{h}")]);
            }
            if let Some(v) = o.seed {
                a.extend(["--seed".into(), v.to_string()]);
            }
            if let Some(v) = o.threads {
                a.extend(["--threads".into(), v.to_string()]);
            }
            if let Some(out) = &job.job.output {
                a.extend(["--output".into(), abs(Path::new(out)).display().to_string()]);
            }
            if job.job.skip_existing {
                a.push("--skip-existing".into());
            }
            if job.job.no_limits {
                a.push("--no-limits".into());
            }
            if let Some(v) = &job.job.animation {
                a.extend(["--animation".into(), v.clone()]);
            }
            if let Some(v) = job.job.rotation_interpolation {
                let v = if v == RotationInterpolationArg::Nlerp { "nlerp" } else { "slerp" };
                a.extend(["--rotation-interpolation".into(), v.into()]);
            }
            a.push("--quiet".into());
            let logs = abs(&logs);
            std::fs::create_dir_all(&logs)
                .map_err(|e| CliError::Render(format!("cannot create {}: {e}", logs.display())))?;
            let stem =
                job.scene.file_stem().map(|x| x.to_string_lossy().into_owned()).unwrap_or_else(|| "scene".into());
            let name = format!("bake-{stem}");
            let text = crate::farm::slurm_script(&crate::farm::SlurmJob {
                name: &name,
                tasks,
                partition: partition.as_deref(),
                extra_sbatch: &sbatch_args,
                log_dir: &logs.display().to_string(),
                workdir: &cwd.display().to_string(),
                bake_args: a,
            });
            let script = script.map(|p| abs(&p)).unwrap_or_else(|| logs.join(format!("{name}.sbatch")));
            crate::output::write_atomic(&script, text.as_bytes()).map_err(CliError::Render)?;
            eprintln!("wrote {} ({} frames in {tasks} shards)", script.display(), frames.len());
            if !submit {
                println!("{}", script.display());
                return Ok(());
            }
            let mut cmd = std::process::Command::new("sbatch");
            cmd.arg("--parsable");
            if wait {
                cmd.arg("--wait");
            }
            cmd.arg(&script);
            let t0 = std::time::Instant::now();
            let out = cmd.output().map_err(|e| {
                CliError::Render(format!("cannot run sbatch (is Slurm installed and SLURM_CONF set?): {e}"))
            })?;
            let stdout = String::from_utf8_lossy(&out.stdout);
            let job_id = stdout.lines().next().unwrap_or("").split(';').next().unwrap_or("").trim().to_string();
            if !job_id.is_empty() {
                println!("{job_id}");
            }
            if !out.status.success() {
                let why = String::from_utf8_lossy(&out.stderr);
                let what = if wait && !job_id.is_empty() {
                    format!("job {job_id}: at least one array task failed (logs in {})", logs.display())
                } else {
                    "sbatch failed".to_string()
                };
                return Err(CliError::Render(format!("{what}: {}", why.trim())));
            }
            if wait {
                eprintln!("job {job_id}: all {tasks} tasks finished in {:.1} s", t0.elapsed().as_secs_f64());
            }
            Ok(())
        }
    }
}

fn align_command(a: AlignArgs) -> Result<(), CliError> {
    use crate::align::{IcpOptions, icp, points};
    let src = points::load(&a.source).map_err(CliError::Usage)?;
    let dst = points::load(&a.target).map_err(CliError::Usage)?;
    let init = match &a.init {
        Some(s) => parse_init(s).map_err(CliError::Usage)?,
        None => glam::DMat4::IDENTITY,
    };
    let opts = IcpOptions {
        method: a.method,
        max_iterations: a.max_iterations,
        max_distance: a.max_distance,
        init,
        tolerance: a.tolerance,
        trim: a.trim,
        coarse_to_fine: a.coarse_to_fine,
        ..Default::default()
    };
    let verbose = a.verbose && !a.json;
    let t0 = std::time::Instant::now();
    let r = icp(&src, &dst, &opts, &|i, s| {
        if verbose {
            eprintln!("iteration {i:3}: inlier fraction {:.6}, RMSE {:.6e}", s.fitness, s.rmse);
        }
    })
    .map_err(CliError::Usage)?;
    let seconds = t0.elapsed().as_secs_f64();
    let (_, rot, t) = r.transform.to_scale_rotation_translation();
    let m = glam::DMat3::from_mat4(r.transform);
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [m.col(0)[i], m.col(1)[i], m.col(2)[i]]).collect();
    let e = crate::math::rotation::to_euler(&m, glam::EulerRot::XYZ).map(f64::to_degrees);
    let q = [rot.w, rot.x, rot.y, rot.z];
    if a.json {
        let j = serde_json::json!({
            "rotation": rows, "translation": t.to_array(), "quaternion": q, "euler_xyz_deg": e,
            "rmse": r.rmse, "inlier_fraction": r.fitness, "iterations": r.iterations, "converged": r.converged,
            "max_distance": r.max_distance, "seconds": seconds,
            "source_points": src.points.len(), "target_points": dst.points.len(),
        });
        println!("{}", serde_json::to_string_pretty(&j).unwrap());
    } else {
        println!(
            "{} ({} points) -> {} ({} points), {:?}",
            a.source.display(),
            src.points.len(),
            a.target.display(),
            dst.points.len(),
            a.method
        );
        println!("rotation (rows):");
        for row in &rows {
            println!("  [{:+.9}, {:+.9}, {:+.9}]", row[0], row[1], row[2]);
        }
        println!("quaternion [w, x, y, z]: [{:.9}, {:.9}, {:.9}, {:.9}]", q[0], q[1], q[2], q[3]);
        println!("euler XYZ (deg): [{:.6}, {:.6}, {:.6}]", e[0], e[1], e[2]);
        println!("translation: [{:.9}, {:.9}, {:.9}]", t.x, t.y, t.z);
        println!(
            "RMSE {:.6e}, inlier fraction {:.6}, {} iterations, {} ({:.3} s)",
            r.rmse,
            r.fitness,
            r.iterations,
            if r.converged { "converged" } else { "did not converge (iteration limit)" },
            seconds
        );
        println!("\n# paste into the source's [[mesh]]:");
        println!(
            "transform = {{ translation = [{:.9}, {:.9}, {:.9}], rotation = {{ quaternion = [{:.9}, {:.9}, {:.9}, {:.9}] }} }}",
            t.x, t.y, t.z, q[0], q[1], q[2], q[3]
        );
    }
    if let Some(out) = &a.apply {
        let mut obj = String::from("# transformed by bake align\n");
        for p in &src.points {
            let v = r.transform.transform_point3(glam::DVec3::from_array(*p));
            obj.push_str(&format!("v {} {} {}\n", v.x, v.y, v.z));
        }
        for f in src.faces.iter().flatten() {
            obj.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
        }
        crate::output::write_atomic(out, obj.as_bytes()).map_err(CliError::Render)?;
    }
    Ok(())
}

fn bench(b: BenchCommand) -> Result<(), CliError> {
    match b {
        BenchCommand::Align { points, bunny, big, json } => {
            let base = if Path::new("tests/data/icp").is_dir() {
                PathBuf::from("tests/data/icp")
            } else {
                Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/icp")
            };
            let bunny = bunny.unwrap_or_else(|| vec![base.join("bunny_source.npy"), base.join("bunny_target.npy")]);
            if points < 3 {
                return Err(CliError::Usage("--points must be at least 3".into()));
            }
            let r = crate::bench::align(
                points,
                (&bunny[0], &bunny[1]),
                big.as_ref().map(|b| (b[0].as_path(), b[1].as_path())),
            )
            .map_err(CliError::Usage)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r).unwrap());
            } else {
                println!(
                    "kd-tree (kiddo ImmutableKdTree) over {} surface points: build {:.3} s",
                    r.kdtree_points, r.kdtree_build_s
                );
                println!(
                    "  1-NN queries: {:.0}/s on 1 thread, {:.0}/s on 2 threads",
                    r.nn_queries_per_s_1_thread, r.nn_queries_per_s_2_threads
                );
                println!("ICP bunny {} -> {} points:", r.bunny_source_points, r.bunny_target_points);
                println!(
                    "  point-to-point {:.3} s ({} iterations, RMSE {:.6e})",
                    r.bunny_point_to_point_s, r.bunny_point_to_point_iterations, r.bunny_point_to_point_rmse
                );
                println!(
                    "  point-to-plane {:.3} s ({} iterations, normals included)",
                    r.bunny_point_to_plane_s, r.bunny_point_to_plane_iterations
                );
                if let Some(b) = &r.big {
                    println!(
                        "ICP large {} -> {} points: point-to-point {:.3} s ({} it., RMSE {:.4e}); point-to-plane {:.3} s ({} it.)",
                        b.source_points,
                        b.target_points,
                        b.point_to_point_s,
                        b.point_to_point_iterations,
                        b.point_to_point_rmse,
                        b.point_to_plane_s,
                        b.point_to_plane_iterations
                    );
                }
            }
            Ok(())
        }
        BenchCommand::Post { denoise, json } => {
            let root = if Path::new("tests/data/opencv").is_dir() {
                PathBuf::new()
            } else {
                PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            };
            let grey = crate::output::read_png_u8(&root.join("tests/data/opencv/camera/input_grey.png"))
                .map_err(CliError::Usage)?;
            let rgb = crate::output::read_png_u8(&root.join("tests/data/opencv/astronaut/input_rgb.png"))
                .map_err(CliError::Usage)?;
            let cornell = load(&root.join("scenes/cornell-box/cornell-box.toml"))?;
            let r = crate::bench::post(&grey, &rgb, &cornell, &root.join("tests/data/reference.exr"), &denoise)
                .map_err(CliError::Usage)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r).unwrap());
            } else {
                println!("{:28} {:>6} {:>10} {:>10}", "op", "size", "1 thr ms", "2 thr ms");
                for t in &r.timings {
                    println!("{:28} {:>6} {:>10.2} {:>10.2}", t.op, t.size, t.ms_1_thread, t.ms_2_threads);
                }
                println!("denoise ({}), Cornell box vs Mitsuba reference:", r.denoise_pass);
                for d in &r.denoise {
                    println!(
                        "  {:3} spp: RMSE {:.5} -> {:.5} ({:.1}% lower)",
                        d.spp,
                        d.rmse_before,
                        d.rmse_after,
                        d.reduction * 100.0
                    );
                }
            }
            Ok(())
        }
        BenchCommand::Skin { vertices, scene, frames, json } => {
            if vertices == 0 || frames == 0 {
                return Err(CliError::Usage("--vertices and --frames must be at least 1".into()));
            }
            let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
            let scene = match scene.as_deref() {
                Some("none") => None,
                Some(p) => Some(PathBuf::from(p)),
                None => Some(root.join("scenes/cesium-man/cesium-man.toml")),
            };
            let r = crate::bench::skin(vertices, scene.as_deref(), frames).map_err(CliError::Render)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r).unwrap());
            } else {
                println!(
                    "skinning {} vertices, {} joints, {} influences, positions + normals:",
                    r.vertices, r.joints, r.influences
                );
                println!(
                    "  LBS {:.1} M vertices/s on 1 thread, {:.1} M/s on 2; DQS {:.1} / {:.1} M/s",
                    r.lbs_mverts_per_s_1_thread,
                    r.lbs_mverts_per_s_2_threads,
                    r.dqs_mverts_per_s_1_thread,
                    r.dqs_mverts_per_s_2_threads
                );
                if let Some(sc) = &r.scene {
                    println!(
                        "{} ({} triangles), {}x{} {} spp, frames 0..{}, ms per frame:",
                        sc.scene, sc.triangles, sc.width, sc.height, sc.spp, sc.frames
                    );
                    println!(
                        "  evaluate {:.3}  skin {:.3}  BVH rebuild {:.3}  render {:.1}  PNG {:.2}  total {:.1}",
                        sc.evaluate_ms, sc.skin_ms, sc.bvh_rebuild_ms, sc.render_ms, sc.png_encode_ms, sc.total_ms
                    );
                    println!(
                        "  bake's path: refit {:.3} + render {:.1} (vs rebuild {:.3} + render {:.1})",
                        sc.refit_ms, sc.render_with_refit_ms, sc.bvh_rebuild_ms, sc.render_ms
                    );
                }
            }
            Ok(())
        }
        BenchCommand::Anim { nodes, frames, json } => {
            if nodes == 0 || frames == 0 {
                return Err(CliError::Usage("--nodes and --frames must be at least 1".into()));
            }
            let r = crate::bench::anim(nodes, frames);
            if json {
                println!("{}", serde_json::to_string_pretty(&r).unwrap());
            } else {
                println!(
                    "{} nodes ({} tracks, {} keys each, FK over a 4-ary tree), {} frames in {:.3} s",
                    r.nodes, r.tracks, r.keys_per_track, r.frames, r.seconds
                );
                println!(
                    "  {:.0} frames/s, {:.2} M node evaluations/s (1 thread)",
                    r.frames_per_s,
                    r.node_evals_per_s / 1e6
                );
            }
            Ok(())
        }
        BenchCommand::Rays { mesh, subdivide, threads, reps, seed, build, layout, json } => {
            let mesh = mesh.unwrap_or_else(crate::bench::default_bunny);
            let r = with_threads(Some(threads), || crate::bench::rays(&mesh, subdivide, reps, seed, build, layout))?
                .map_err(CliError::Usage)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r).unwrap());
            } else {
                println!("mesh {} ({} triangles), {} thread(s), best of {reps}", r.mesh, r.triangles, r.threads);
                println!("  BVH build ({:?}, {:?}): {:.3} s", r.layout, r.build, r.build_s);
                println!(
                    "  primary:    {:7.2} Mrays/s  {} hits  sum t {:.2}",
                    r.primary_mrays_s, r.primary_hits, r.primary_t_sum
                );
                println!(
                    "  incoherent: {:7.2} Mrays/s  {} hits  sum t {:.2}",
                    r.incoherent_mrays_s, r.incoherent_hits, r.incoherent_t_sum
                );
            }
            Ok(())
        }
        BenchCommand::Render { scene, spp, resolution, threads, reference, save, json } => {
            let mut s = load(&scene)?;
            apply_overrides(&mut s, &RenderOverrides { spp: None, resolution, seed: None, threads: None })?;
            let spps = if spp.is_empty() { vec![s.render.spp] } else { spp };
            if spps.contains(&0) {
                return Err(CliError::Usage("--spp must be at least 1".into()));
            }
            let r = with_threads(threads, || crate::bench::render(&s, &spps, reference.as_deref(), save.as_deref()))?
                .map_err(CliError::Render)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r).unwrap());
            } else {
                println!(
                    "{} at {}x{}, {} triangles, {} thread(s); BVH + lights {:.3} s",
                    r.scene, r.width, r.height, r.triangles, r.threads, r.build_s
                );
                for run in &r.runs {
                    let rmse = run.rmse.map(|e| format!("  RMSE {e:.5}")).unwrap_or_default();
                    println!(
                        "  {:5} spp: {:8.3} s  {:6.2} Msamples/s  mean ({:.5}, {:.5}, {:.5}){rmse}",
                        run.spp,
                        run.wall_s,
                        run.samples_per_s / 1e6,
                        run.mean[0],
                        run.mean[1],
                        run.mean[2]
                    );
                }
            }
            Ok(())
        }
    }
}
