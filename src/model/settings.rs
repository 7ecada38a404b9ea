//! Output and render settings, as validated from the scene file and the command line.

/// Where frames go and how large they are.
#[derive(Debug, Clone)]
pub struct OutputSettings {
    /// Path pattern with the `{frame}` placeholder, already resolved against the scene folder.
    pub pattern: String,
    pub formats: Vec<ImageFormat>,
    pub width: u32,
    pub height: u32,
    /// Corner-list JSON pattern (resolved), if any.
    pub corners: Option<String>,
    /// Default frame list (from `output.frames`).
    pub frames: Vec<i64>,
    pub fps: f64,
    pub png_depth: u32,
    pub exr_precision: ExrPrecision,
    /// Extra layers written into the EXR beside R, G, B (docs/aovs.md).
    pub aovs: Vec<Aov>,
}

/// An arbitrary output variable: a per-pixel layer beside the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aov {
    /// First-hit reflectance, the mean over the pixel's samples (`albedo.R/G/B`).
    Albedo,
    /// World-space shading normal at the pixel centre, facing the camera (`N.X/Y/Z`).
    Normal,
    /// Distance along the camera's view axis (-Z) to the surface at the pixel centre (`Z`).
    Depth,
    /// World position of the surface at the pixel centre (`P.X/Y/Z`).
    Position,
    /// 1 + the index of the object at the pixel centre, 0 for none (`object_id`).
    ObjectId,
    /// 1 + the index of the material at the pixel centre, 0 for none (`material_id`).
    MaterialId,
    /// The fraction of the pixel's camera rays that hit a surface (`A`).
    Alpha,
    /// Screen-space flow in pixels of the surface at the pixel centre to the next and the
    /// previous frame (`motion.forward.X/Y`, `motion.backward.X/Y`).
    Motion,
    /// The samples the pixel took (`samples`): `spp`, or fewer where adaptive sampling
    /// stopped it (Cycles' "Sample Count" pass).
    Samples,
    /// What the regression denoiser reads (`denoise.*`, docs/aovs.md): the radiance and the
    /// features of the two halves of the pixel's samples, and the radiance's variance.
    Denoise,
}

impl Aov {
    /// A property of the surface at the pixel centre (a ray through it, `integrator/aov.rs`),
    /// not a mean over the pixel's samples.
    pub fn is_geometric(self) -> bool {
        match self {
            Aov::Normal | Aov::Depth | Aov::Position | Aov::ObjectId | Aov::MaterialId | Aov::Motion => true,
            Aov::Albedo | Aov::Alpha | Aov::Samples | Aov::Denoise => false,
        }
    }
}

/// The SIMD instructions the process may use (`[render] simd`, `--simd`): a cap on what the
/// CPU has, so that the portable code can be run on a machine that has the fast paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SimdChoice {
    /// The CPU's best.
    #[default]
    Auto,
    /// At most AVX2 with FMA.
    Avx2,
    /// No x86 extensions beyond the baseline (and a path at a time).
    Portable,
}

/// How many paths the path loop traces together (`[render] lanes`, `--lanes`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Lanes {
    /// 8 where the CPU has AVX2 (and `simd` allows it), else 1.
    #[default]
    Auto,
    One,
    /// 8 AVX2 lanes; an error on a CPU without AVX2.
    Eight,
}

/// Which meshes placed by several objects are stored once and traced through a two-level tree
/// (`[render] instances`, `--instances`; `eval::world::instanced`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InstanceMode {
    /// Instances, but for the smallest copies, flattened while the triangles flattening adds
    /// stay within a budget (there a flat tree traces faster).
    #[default]
    Auto,
    Always,
    /// Every object flattened.
    Never,
}

/// Where the shutter interval lies relative to the frame's time (Blender's meaning).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ShutterPosition {
    /// Open from half the shutter before the frame to half after.
    #[default]
    Center,
    /// Opens at the frame.
    Start,
    /// Closes at the frame.
    End,
}

/// Integrator and display settings.
#[derive(Debug, Clone)]
pub struct RenderSettings {
    pub spp: u32,
    /// Maximum path segments including the camera ray; `None` = unlimited.
    pub max_depth: Option<u32>,
    pub rr_depth: u32,
    pub seed: u64,
    pub tonemap: ToneMap,
    pub exposure: f32,
    pub light_sampling: LightSampling,
    pub light_strategy: LightStrategy,
    pub sampler: SamplerKind,
    /// Shutter interval as a fraction of the frame interval (0 = an instant, no motion blur).
    pub shutter: f32,
    pub shutter_position: ShutterPosition,
    /// Linear segments the motion across the shutter is cut into (>= 1).
    pub motion_steps: u32,
    /// How far open the shutter is at evenly spaced points of its interval (Blender's
    /// shutter curve, piecewise linear); empty = fully open throughout (a box).
    pub shutter_curve: Vec<f32>,
    /// Adaptive sampling (Cycles' "noise threshold"): a pixel stops taking samples once its
    /// estimated error is below this; 0 = off (every pixel takes `spp`).
    pub adaptive_threshold: f32,
    /// Samples every pixel takes before its error is first estimated, and the step between
    /// estimates (a power of two); 0 = automatic.
    pub adaptive_min_spp: u32,
    /// What adaptive sampling's error is relative to.
    pub adaptive_metric: AdaptiveMetric,
    /// The SIMD instructions the process may use.
    pub simd: SimdChoice,
    /// The path loop's width.
    pub lanes: Lanes,
    /// Coherent camera rays traced as 8-ray packets (the same hits but for exact ties and
    /// hits within the triangle test's edge tolerance).
    pub packets: bool,
    /// Which shared meshes are stored once and placed (`eval::world::instanced`).
    pub instances: InstanceMode,
}

impl RenderSettings {
    /// The shutter interval of the frame at time `t` (seconds) at `fps`: (open, close).
    pub fn shutter_interval(&self, t: f64, fps: f64) -> (f64, f64) {
        let s = self.shutter as f64 / fps;
        match self.shutter_position {
            ShutterPosition::Center => (t - 0.5 * s, t + 0.5 * s),
            ShutterPosition::Start => (t, t + s),
            ShutterPosition::End => (t - s, t),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    Exr,
}

impl ImageFormat {
    /// The format an extension names (`.png`, `.exr`, case-insensitive).
    pub fn from_path(path: &str) -> Option<ImageFormat> {
        let ext = std::path::Path::new(path).extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "png" => Some(ImageFormat::Png),
            "exr" => Some(ImageFormat::Exr),
            _ => None,
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            ImageFormat::Png => "png",
            ImageFormat::Exr => "exr",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExrPrecision {
    F32,
    F16,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ToneMap {
    /// Clamp to [0, 1] then sRGB encode (Blender's "Standard").
    Clamp,
    /// Narkowicz's fit of the ACES filmic curve, then sRGB encode.
    Aces,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LightSampling {
    /// Pick an emissive triangle in proportion to its area.
    Area,
    /// Pick in proportion to emitted power (area x mean radiance).
    Power,
}

/// Which lights a path vertex samples (`[render] light_strategy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LightStrategy {
    /// `All` with at most 8 lights besides the emissive triangles, else `One`.
    #[default]
    Auto,
    /// One light, picked by `light_sampling` among all of them (Mitsuba's and pbrt-v4's way).
    One,
    /// Every light, each with its own sample, the emissive triangles together as one light
    /// (one of them picked): pbrt-v3's "all", Cycles' "Sample All Direct Lights".
    All,
}

/// Adaptive sampling's error measure (`[render] adaptive_metric`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AdaptiveMetric {
    /// Cycles': relative to the square root of the pixel's brightness, as the eye sees noise.
    #[default]
    Relative,
    /// In linear radiance, as an RMSE against a reference counts it (datasets, EXR ground truth).
    Absolute,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SamplerKind {
    /// A hashed random number per dimension (Mitsuba's `independent`).
    Independent,
    /// Owen-scrambled Sobol pairs with shuffled indices (pbrt-v4's `paddedsobol`).
    Sobol,
    /// One Sobol sequence over the image along a Morton curve (pbrt-v4's `zsobol`).
    ZSobol,
    /// `Sobol`'s padding over a progressive multi-jittered (0,2) sequence (Christensen et al.).
    Pmj02,
}
