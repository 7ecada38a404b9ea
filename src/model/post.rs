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
    /// The regression denoiser (`post::denoise`) with a (2 radius + 1)² window.
    Denoise {
        radius: usize,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct PostPass {
    pub pass: Pass,
    pub stage: Stage,
}

impl PostPass {
    /// Whether the pass needs the renderer's buffers: first-hit albedo and normal, and the
    /// denoiser's half buffers.
    pub fn needs_guides(&self) -> bool {
        match self.pass {
            Pass::JointBilateral { .. } | Pass::Denoise { .. } => true,
            Pass::Gaussian { .. } | Pass::Bilateral { .. } | Pass::Harris { .. } | Pass::Canny { .. } => false,
        }
    }
}
