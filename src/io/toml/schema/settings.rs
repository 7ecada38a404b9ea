//! The `[output]` and `[render]` tables as written (see the parent module).

use serde::Deserialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FormatSpec {
    Png,
    Exr,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExrPrecisionSpec {
    F32,
    F16,
}

/// `[output]`: where frames go and how large they are.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Path pattern, relative to the scene file; `{frame}` or `{frame:04}` is the frame number.
    #[serde(default = "default_output_path")]
    pub path: String,
    /// Formats to write; the pattern's extension is replaced per format. Default: from the extension.
    pub formats: Option<Vec<FormatSpec>>,
    /// `[width, height]` in pixels.
    #[serde(default = "default_resolution")]
    pub resolution: [u32; 2],
    /// Frames baked when the command line gives no `--frames` (same syntax). Default "0".
    #[serde(default = "default_frames")]
    pub frames: String,
    /// Frames per second: frame f is evaluated at time f / fps.
    #[serde(default = "default_fps")]
    pub fps: f64,
    /// 8 or 16 bits per channel for PNG.
    #[serde(default = "default_png_depth")]
    pub png_depth: u32,
    /// Where a Harris pass's corners go per frame, as JSON (pattern with `{frame}`).
    pub corners: Option<String>,
    /// Sample type of EXR channels.
    #[serde(default = "default_exr_precision")]
    pub exr_precision: ExrPrecisionSpec,
    /// Extra EXR layers (docs/aovs.md).
    #[serde(default)]
    pub aovs: Vec<AovSpec>,
}

/// A name in `[output] aovs`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AovSpec {
    Albedo,
    Normal,
    Depth,
    Position,
    ObjectId,
    MaterialId,
    Alpha,
    Motion,
    Samples,
    Denoise,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            path: default_output_path(),
            formats: None,
            resolution: default_resolution(),
            frames: default_frames(),
            corners: None,
            fps: default_fps(),
            png_depth: default_png_depth(),
            exr_precision: default_exr_precision(),
            aovs: Vec::new(),
        }
    }
}

fn default_output_path() -> String {
    "out/frame_{frame:04}.png".into()
}
fn default_resolution() -> [u32; 2] {
    [640, 360]
}
fn default_frames() -> String {
    "0".into()
}
fn default_fps() -> f64 {
    24.0
}
fn default_png_depth() -> u32 {
    8
}
fn default_exr_precision() -> ExrPrecisionSpec {
    ExrPrecisionSpec::F32
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ToneMapSpec {
    /// Clamp to [0, 1] then sRGB encode (Blender's "Standard").
    Clamp,
    /// Narkowicz's fit of the ACES filmic curve, then sRGB encode.
    Aces,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightSamplingSpec {
    /// Pick an emissive triangle in proportion to its area.
    Area,
    /// Pick in proportion to emitted power (area x mean radiance).
    Power,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SamplerSpec {
    /// A hashed random number per dimension (Mitsuba's `independent`).
    Independent,
    /// Owen-scrambled Sobol pairs with shuffled indices (pbrt-v4's `paddedsobol`).
    Sobol,
    /// A Morton-ordered global Sobol sequence (pbrt-v4's `zsobol`).
    ZSobol,
    /// Padded progressive multi-jittered (0,2) points (Christensen et al. 2018).
    Pmj02,
}

/// `[render]`: integrator settings.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderSpec {
    #[serde(default = "default_spp")]
    pub spp: i64,
    /// Path segments including the camera ray (Mitsuba's convention); -1 = no limit.
    #[serde(default = "default_max_depth")]
    pub max_depth: i64,
    /// Depth (in segments) from which Russian roulette may end a path.
    #[serde(default = "default_rr_depth")]
    pub rr_depth: i64,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "default_tonemap")]
    pub tonemap: ToneMapSpec,
    /// Exposure in stops applied before tone mapping (PNG only; EXR stays linear and unscaled).
    #[serde(default)]
    pub exposure: f64,
    #[serde(default = "default_light_sampling")]
    pub light_sampling: LightSamplingSpec,
    /// Which lights a path vertex samples.
    #[serde(default)]
    pub light_strategy: LightStrategySpec,
    #[serde(default = "default_sampler")]
    pub sampler: SamplerSpec,
    /// Shutter interval, a fraction of the frame interval (0 = no motion blur).
    #[serde(default)]
    pub shutter: f64,
    #[serde(default)]
    pub shutter_position: ShutterPositionSpec,
    /// Linear motion segments across the shutter.
    #[serde(default = "default_motion_steps")]
    pub motion_steps: i64,
    /// How far open the shutter is at evenly spaced points over its interval.
    #[serde(default)]
    pub shutter_curve: Vec<f64>,
    /// Adaptive sampling's noise threshold (0 = off).
    #[serde(default)]
    pub adaptive_threshold: f64,
    /// Samples before the first error estimate, and between estimates (0 = automatic).
    #[serde(default)]
    pub adaptive_min_spp: i64,
    /// What the error estimate is relative to.
    #[serde(default)]
    pub adaptive_metric: AdaptiveMetricSpec,
    /// The SIMD instructions bake may use.
    #[serde(default)]
    pub simd: SimdSpec,
    /// Paths the path loop traces together: 1 or 8 (absent: 8 where the CPU can).
    #[serde(default)]
    pub lanes: Option<i64>,
    /// Coherent camera rays traced as 8-ray packets.
    #[serde(default = "default_packets")]
    pub packets: bool,
    /// Shared meshes stored once and placed (a two-level tree), or flattened.
    #[serde(default)]
    pub instances: InstanceModeSpec,
}

/// `[render] instances`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum InstanceModeSpec {
    #[default]
    Auto,
    Always,
    Never,
}

/// `[render] simd`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SimdSpec {
    /// The CPU's best.
    #[default]
    Auto,
    /// At most AVX2 with FMA.
    Avx2,
    /// The baseline x86-64 instructions only.
    Portable,
}

/// `[render] light_strategy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LightStrategySpec {
    /// `all` with at most 8 lights besides the emissive triangles, else `one`.
    #[default]
    Auto,
    /// One light per vertex, picked by `light_sampling`.
    One,
    /// Every light per vertex, the emissive triangles together as one.
    All,
}

/// `[render] adaptive_metric`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AdaptiveMetricSpec {
    /// Cycles' noise threshold: relative to the square root of the pixel's brightness.
    #[default]
    Relative,
    /// In linear radiance.
    Absolute,
}

/// `[render] shutter_position`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ShutterPositionSpec {
    #[default]
    Center,
    Start,
    End,
}

impl Default for RenderSpec {
    fn default() -> Self {
        RenderSpec {
            spp: default_spp(),
            max_depth: default_max_depth(),
            rr_depth: default_rr_depth(),
            seed: 0,
            tonemap: default_tonemap(),
            exposure: 0.0,
            light_sampling: default_light_sampling(),
            light_strategy: LightStrategySpec::Auto,
            sampler: default_sampler(),
            shutter: 0.0,
            shutter_position: ShutterPositionSpec::Center,
            motion_steps: default_motion_steps(),
            shutter_curve: Vec::new(),
            adaptive_threshold: 0.0,
            adaptive_min_spp: 0,
            adaptive_metric: AdaptiveMetricSpec::Relative,
            simd: SimdSpec::Auto,
            lanes: None,
            packets: default_packets(),
            instances: InstanceModeSpec::Auto,
        }
    }
}

fn default_packets() -> bool {
    true
}

fn default_spp() -> i64 {
    16
}
fn default_max_depth() -> i64 {
    8
}
fn default_motion_steps() -> i64 {
    2
}
fn default_rr_depth() -> i64 {
    5
}
fn default_tonemap() -> ToneMapSpec {
    ToneMapSpec::Clamp
}
fn default_sampler() -> SamplerSpec {
    SamplerSpec::Sobol
}
fn default_light_sampling() -> LightSamplingSpec {
    LightSamplingSpec::Power
}
