//! The command line as clap parses it: the bake's arguments, the job options a bake shares
//! with the farm commands, and the subcommands. Value enums mirror the library's own (which
//! know nothing of clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(name = "bake", version, about = "Render a TOML scene to a PNG/EXR frame sequence with a path tracer")]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub bake: BakeArgs,
    /// The SIMD instructions bake may use: auto (the CPU's best), avx2, or portable (none
    /// beyond baseline x86-64). Every choice renders the same frames. A scene's
    /// `[render] simd` may lower it further.
    #[arg(long, global = true, value_enum, env = "BAKE_SIMD", value_name = "LEVEL")]
    pub simd: Option<SimdArg>,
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
    #[command(flatten)]
    pub engine: EngineArgs,
}

/// How the renderer runs on this CPU: the same frames either way (docs/cli.md).
#[derive(Args, Debug, Clone, Default)]
pub struct EngineArgs {
    /// Paths traced together, 1 or 8 (overrides render.lanes; 8 needs AVX2).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(["1", "8"]))]
    pub lanes: Option<String>,
    /// Coherent camera rays as 8-ray packets, on or off (overrides render.packets).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(["on", "off"]))]
    pub packets: Option<String>,
    /// Meshes placed several times stored once (a two-level tree): auto, always or never
    /// (overrides render.instances).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(["auto", "always", "never"]))]
    pub instances: Option<String>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdArg {
    Auto,
    Avx2,
    Portable,
}

impl From<SimdArg> for crate::model::SimdChoice {
    fn from(s: SimdArg) -> Self {
        match s {
            SimdArg::Auto => crate::model::SimdChoice::Auto,
            SimdArg::Avx2 => crate::model::SimdChoice::Avx2,
            SimdArg::Portable => crate::model::SimdChoice::Portable,
        }
    }
}

impl SimdArg {
    pub fn name(self) -> &'static str {
        match self {
            SimdArg::Auto => "auto",
            SimdArg::Avx2 => "avx2",
            SimdArg::Portable => "portable",
        }
    }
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
    /// Write every frame's camera for vision tools to this JSON file: intrinsics K (fx, fy,
    /// cx, cy in pixels), world-to-camera in OpenCV's and OpenGL's conventions (docs/aovs.md).
    #[arg(long, value_name = "OUT.json")]
    pub export_cameras: Option<PathBuf>,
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
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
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
    pub method: MethodArg,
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
        build: BuildArg,
        /// BVH layout.
        #[arg(long, value_enum, default_value = "bvh8")]
        layout: LayoutArg,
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
    /// Load scenes (any format bake reads) ROUNDS times each, in turn, in one process: the
    /// first load's time and the best and median of all.
    Load {
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        #[arg(long, default_value_t = 20)]
        rounds: usize,
        #[arg(long)]
        json: bool,
    },
    /// Build a scene's frame 0 and report its memory by part (meshes, textures, world,
    /// instances, trees, film), the peak resident set and the load and build times.
    Memory {
        scene: PathBuf,
        #[command(flatten)]
        engine: EngineArgs,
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
        /// The reference's per-pixel standard error (linear EXR): also the RMSE without the
        /// 1% of pixels where it is largest (the material kits' masked RMSE).
        #[arg(long, requires = "reference")]
        reference_stderr: Option<PathBuf>,
        /// Save each render as EXR in this folder.
        #[arg(long)]
        save: Option<PathBuf>,
        /// The sampler instead of the scene's (for error-vs-spp curves per sampler).
        #[arg(long, value_enum)]
        sampler: Option<SamplerArg>,
        /// The seed instead of the scene's.
        #[arg(long)]
        seed: Option<u64>,
        /// Adaptive sampling's noise threshold instead of the scene's (0 = off); --spp is
        /// then each pixel's maximum.
        #[arg(long)]
        adaptive: Option<f32>,
        /// Samples before adaptive sampling's first check instead of the scene's (a power of two).
        #[arg(long)]
        adaptive_min_spp: Option<u32>,
        /// Adaptive sampling's error measure instead of the scene's.
        #[arg(long, value_enum)]
        adaptive_metric: Option<AdaptiveMetricArg>,
        /// Which lights a path vertex samples, instead of the scene's.
        #[arg(long, value_enum)]
        light_strategy: Option<LightStrategyArg>,
        #[command(flatten)]
        engine: EngineArgs,
        #[arg(long)]
        json: bool,
    },
}

/// The samplers (`bake bench render --sampler`), as `[render] sampler` names them.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerArg {
    Sobol,
    Zsobol,
    Pmj02,
    Independent,
}

impl From<SamplerArg> for crate::model::SamplerKind {
    fn from(s: SamplerArg) -> Self {
        use crate::model::SamplerKind as K;
        match s {
            SamplerArg::Sobol => K::Sobol,
            SamplerArg::Zsobol => K::ZSobol,
            SamplerArg::Pmj02 => K::Pmj02,
            SamplerArg::Independent => K::Independent,
        }
    }
}

/// Adaptive sampling's error measures (`bake bench render --adaptive-metric`), as
/// `[render] adaptive_metric` names them.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdaptiveMetricArg {
    Relative,
    Absolute,
}

impl From<AdaptiveMetricArg> for crate::model::AdaptiveMetric {
    fn from(m: AdaptiveMetricArg) -> Self {
        match m {
            AdaptiveMetricArg::Relative => crate::model::AdaptiveMetric::Relative,
            AdaptiveMetricArg::Absolute => crate::model::AdaptiveMetric::Absolute,
        }
    }
}

/// `bake bench render --light-strategy`, as `[render] light_strategy` names them.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightStrategyArg {
    Auto,
    One,
    All,
}

impl From<LightStrategyArg> for crate::model::LightStrategy {
    fn from(m: LightStrategyArg) -> Self {
        use crate::model::LightStrategy as L;
        match m {
            LightStrategyArg::Auto => L::Auto,
            LightStrategyArg::One => L::One,
            LightStrategyArg::All => L::All,
        }
    }
}

/// A `--resolution` clap cannot take.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ResolutionError {
    #[error("expected WIDTHxHEIGHT, e.g. 640x360")]
    Syntax,
    #[error("bad width \"{0}\"")]
    Width(String),
    #[error("bad height \"{0}\"")]
    Height(String),
    #[error("width and height must be at least 1")]
    Zero,
}

pub(super) fn parse_resolution(s: &str) -> Result<(u32, u32), ResolutionError> {
    let (w, h) = s.split_once(['x', 'X']).ok_or(ResolutionError::Syntax)?;
    let w: u32 = w.trim().parse().map_err(|_| ResolutionError::Width(w.to_string()))?;
    let h: u32 = h.trim().parse().map_err(|_| ResolutionError::Height(h.to_string()))?;
    if w == 0 || h == 0 {
        return Err(ResolutionError::Zero);
    }
    Ok((w, h))
}

/// ICP's error metric (`bake align --method`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodArg {
    PointToPoint,
    PointToPlane,
}

impl From<MethodArg> for crate::align::Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::PointToPoint => crate::align::Method::PointToPoint,
            MethodArg::PointToPlane => crate::align::Method::PointToPlane,
        }
    }
}

/// obvhs's build presets (`bake bench rays --build`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildArg {
    VeryFast,
    Fast,
    Medium,
    Slow,
}

impl From<BuildArg> for crate::render::accel::BuildQuality {
    fn from(b: BuildArg) -> Self {
        use crate::render::accel::BuildQuality as Q;
        match b {
            BuildArg::VeryFast => Q::VeryFast,
            BuildArg::Fast => Q::Fast,
            BuildArg::Medium => Q::Medium,
            BuildArg::Slow => Q::Slow,
        }
    }
}

/// The BVH layouts (`bake bench rays --layout`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutArg {
    Bvh8,
    Cwbvh,
    Bvh2,
}

impl From<LayoutArg> for crate::render::accel::Layout {
    fn from(l: LayoutArg) -> Self {
        use crate::render::accel::Layout;
        match l {
            LayoutArg::Bvh8 => Layout::Bvh8,
            LayoutArg::Cwbvh => Layout::Cwbvh,
            LayoutArg::Bvh2 => Layout::Bvh2,
        }
    }
}
