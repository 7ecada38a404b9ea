//! Post passes as a scene or the command line describes them; `post` runs them.

/// Where in the pipeline a pass runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// On the linear HDR film (what EXR receives).
    Linear,
    /// On the 8-bit display image after tone mapping (what PNG receives).
    Display,
}

/// The auxiliary buffers a joint bilateral pass is guided by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guide {
    Albedo,
    Normal,
    AlbedoNormal,
}

/// How a corner is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    Cross,
    Circle,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Pass {
    Gaussian {
        sigma: f64,
    },
    Bilateral {
        d: i32,
        sigma_color: f64,
        sigma_space: f64,
    },
    JointBilateral {
        d: i32,
        sigma_color: f64,
        sigma_space: f64,
        guide: Guide,
        sigma_value: Option<f64>,
    },
    Harris {
        block: usize,
        k: f32,
        threshold: f32,
        overlay: Option<(Mark, usize, [f32; 3])>,
    },
    Canny {
        low: f64,
        high: f64,
        overlay: Option<[f32; 3]>,
    },
    /// A denoiser of the linear film.
    Denoise {
        method: Denoiser,
    },
}

/// The `denoise` pass's method.
#[derive(Debug, Clone, PartialEq)]
pub enum Denoiser {
    /// The regression denoiser (`post::denoise`) with a (2 radius + 1)² window; `outliers`:
    /// the threshold of its outlier clamping, or `None` to keep every sample's energy.
    Nfor { radius: usize, outliers: Option<f32> },
    /// Open Image Denoise (`post::oidn`), loaded at run time: `None` asks the dynamic loader
    /// for it by name.
    Oidn { guides: OidnGuides, quality: OidnQuality, library: Option<std::path::PathBuf> },
}

/// The guides Open Image Denoise reads besides the colour (it takes a normal only with an
/// albedo).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OidnGuides {
    None,
    Albedo,
    AlbedoNormal,
}

/// Open Image Denoise's quality setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OidnQuality {
    /// The library's default (high on the CPU).
    Default,
    Fast,
    Balanced,
    High,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PostPass {
    pub pass: Pass,
    pub stage: Stage,
}

impl PostPass {
    /// The pass's name (as `--pass` and `[[post]] pass` spell it).
    pub fn name(&self) -> &'static str {
        match &self.pass {
            Pass::Gaussian { .. } => "gaussian",
            Pass::Bilateral { .. } => "bilateral",
            Pass::JointBilateral { .. } => "joint-bilateral",
            Pass::Harris { overlay: None, .. } => "harris",
            Pass::Harris { overlay: Some(_), .. } => "harris-overlay",
            Pass::Canny { overlay: None, .. } => "canny",
            Pass::Canny { overlay: Some(_), .. } => "edges-overlay",
            Pass::Denoise { .. } => "denoise",
        }
    }

    /// Whether the pass needs the renderer's buffers: first-hit albedo and normal, and the
    /// denoiser's half buffers.
    pub fn needs_guides(&self) -> bool {
        match &self.pass {
            Pass::JointBilateral { .. } | Pass::Denoise { method: Denoiser::Nfor { .. } } => true,
            Pass::Denoise { method: Denoiser::Oidn { guides, .. } } => *guides != OidnGuides::None,
            Pass::Gaussian { .. } | Pass::Bilateral { .. } | Pass::Harris { .. } | Pass::Canny { .. } => false,
        }
    }
}
