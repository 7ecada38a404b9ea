//! The film: the pixel filter, per-pixel accumulation of a pixel's samples, the AOV buffers
//! (first-hit albedo and normal, the denoiser's guides), and the linear RGB image.

use glam::Vec3;

use super::integrator::PathResult;
use crate::model::{AdaptiveMetric, Aov};

/// Linear RGB, one `Vec3` per pixel, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Vec3>,
}

impl Image {
    pub fn new(width: u32, height: u32) -> Self {
        Image { width, height, pixels: vec![Vec3::ZERO; width as usize * height as usize] }
    }

    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Per-channel mean over the image.
    pub fn mean(&self) -> Vec3 {
        let sum = self.pixels.iter().fold(glam::DVec3::ZERO, |s, p| s + p.as_dvec3());
        (sum / self.pixels.len().max(1) as f64).as_vec3()
    }
}

/// The pixel filter: where in (and around) the pixel a sample lands, and its weight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    /// Uniform over the pixel square, equal weights: a pixel is the mean of its samples.
    Box,
}

impl Filter {
    /// The film offset from the pixel's corner for the 2D number `u`.
    #[inline]
    pub fn sample(self, u: (f32, f32)) -> (f32, f32) {
        match self {
            Filter::Box => u,
        }
    }
}

/// One pixel's sums over its samples.
#[derive(Debug, Default, Clone, Copy)]
pub struct PixelSum {
    radiance: Vec3,
    /// Of the squared radiance, for the variance of the pixel's mean.
    radiance_sq: Vec3,
    albedo: Vec3,
    normal: Vec3,
    /// First-hit distances, over the `firsts` samples whose camera ray met a surface that
    /// reflects.
    depth: f32,
    firsts: u32,
    /// Samples whose camera ray hit a surface.
    hits: u32,
    /// Samples taken (every pixel's `spp`, fewer where adaptive sampling stopped it).
    pub samples: u32,
    /// Samples whose radiance was NaN or infinite (dropped, as pbrt does).
    pub invalid: u64,
}

impl PixelSum {
    #[inline]
    pub fn add(&mut self, r: &PathResult) {
        if let Some(f) = r.first {
            self.albedo += f.albedo;
            self.normal += f.normal;
            self.depth += f.depth;
            self.firsts += 1;
        }
        self.hits += r.hit as u32;
        self.samples += 1;
        if r.radiance.is_finite() {
            self.radiance += r.radiance;
            self.radiance_sq += r.radiance * r.radiance;
        } else {
            self.invalid += 1;
        }
    }

    /// The sum of the samples' radiance (a dropped sample counts as 0).
    #[inline]
    pub fn radiance_sum(&self) -> Vec3 {
        self.radiance
    }

    /// The pixel's value (box filter: the mean of its samples).
    #[inline]
    pub fn radiance(&self) -> Vec3 {
        self.radiance / self.samples.max(1) as f32
    }

    /// The fraction of the samples whose camera ray hit a surface.
    #[inline]
    pub fn alpha(&self) -> f32 {
        self.hits as f32 / self.samples.max(1) as f32
    }

    /// The guides: mean albedo and the direction of the summed normals.
    #[inline]
    pub fn guides(&self) -> (Vec3, Vec3) {
        (self.albedo / self.samples.max(1) as f32, self.normal.normalize_or_zero())
    }

    /// The sums of the samples in `self` that are not in `earlier` (a snapshot of the same
    /// pixel's sums taken before those samples).
    pub fn since(&self, earlier: &PixelSum) -> PixelSum {
        PixelSum {
            radiance: self.radiance - earlier.radiance,
            radiance_sq: self.radiance_sq - earlier.radiance_sq,
            albedo: self.albedo - earlier.albedo,
            normal: self.normal - earlier.normal,
            depth: self.depth - earlier.depth,
            firsts: self.firsts - earlier.firsts,
            hits: self.hits - earlier.hits,
            samples: self.samples - earlier.samples,
            invalid: self.invalid - earlier.invalid,
        }
    }

    /// The variance of the pixel's value (the mean of its samples): the samples' unbiased
    /// variance over their count. For quasi-random samples this overstates the error of the
    /// mean, which is what a denoiser's weights want to err on.
    pub fn radiance_variance(&self) -> Vec3 {
        let n = self.samples as f32;
        if n < 2.0 {
            return Vec3::ZERO;
        }
        let mean = self.radiance / n;
        ((self.radiance_sq - mean * self.radiance) / (n - 1.0)).max(Vec3::ZERO) / n
    }

    /// The denoiser's features: mean albedo (misses count as 0), mean shading normal (not
    /// renormalised: an edge pixel's is shorter) and mean first-hit distance (infinite where
    /// no sample met a reflecting surface).
    pub fn features(&self) -> (Vec3, Vec3, f32) {
        let n = self.samples.max(1) as f32;
        let depth = if self.firsts > 0 { self.depth / self.firsts as f32 } else { f32::INFINITY };
        (self.albedo / n, self.normal / n, depth)
    }
}

/// The denoiser's data of a frame (`[output] aovs = ["denoise"]`, docs/aovs.md): the two
/// halves of each pixel's samples (the first and the second half in sample order) as
/// separate images of the radiance and of the features, and the variance of the radiance.
pub const DENOISE_CHANNELS: [&str; 23] = [
    "denoise.A.R",
    "denoise.A.G",
    "denoise.A.B",
    "denoise.B.R",
    "denoise.B.G",
    "denoise.B.B",
    "denoise.variance.R",
    "denoise.variance.G",
    "denoise.variance.B",
    "denoise.albedo.A.R",
    "denoise.albedo.A.G",
    "denoise.albedo.A.B",
    "denoise.albedo.B.R",
    "denoise.albedo.B.G",
    "denoise.albedo.B.B",
    "denoise.normal.A.X",
    "denoise.normal.A.Y",
    "denoise.normal.A.Z",
    "denoise.normal.B.X",
    "denoise.normal.B.Y",
    "denoise.normal.B.Z",
    "denoise.depth.A",
    "denoise.depth.B",
];

/// A pixel's values of `DENOISE_CHANNELS`, from its sums over all its samples and over the
/// first half of them.
pub fn denoise_values(all: &PixelSum, first_half: &PixelSum) -> [f32; 23] {
    let second = all.since(first_half);
    let (a, b) = (first_half.radiance(), second.radiance());
    let var = all.radiance_variance();
    let (aa, na, da) = first_half.features();
    let (ab, nb, db) = second.features();
    [
        a.x, a.y, a.z, b.x, b.y, b.z, var.x, var.y, var.z, aa.x, aa.y, aa.z, ab.x, ab.y, ab.z, na.x, na.y, na.z, nb.x,
        nb.y, nb.z, da, db,
    ]
}

/// A rendered frame: the image and, when asked for, the denoiser's guides and AOV layers.
pub struct Frame {
    pub image: Image,
    pub albedo: Option<Image>,
    pub normal: Option<Image>,
    /// The regression denoiser's data (a layer of `DENOISE_CHANNELS`), with the guides.
    pub denoise: Option<Layer>,
    /// The `[output] aovs` layers, in the order asked.
    pub layers: Vec<Layer>,
    pub stats: FrameStats,
}

/// One AOV as EXR channels: names (docs/aovs.md) and row-major values.
#[derive(Debug, Clone)]
pub struct Layer {
    pub aov: Aov,
    pub channels: Vec<(&'static str, Vec<f32>)>,
}

impl Layer {
    /// An empty layer of `n` pixels with the AOV's channels (their background values).
    pub fn new(aov: Aov, n: usize) -> Layer {
        let names: &[&'static str] = match aov {
            Aov::Albedo => &["albedo.R", "albedo.G", "albedo.B"],
            Aov::Normal => &["N.X", "N.Y", "N.Z"],
            Aov::Depth => &["Z"],
            Aov::Position => &["P.X", "P.Y", "P.Z"],
            Aov::ObjectId => &["object_id"],
            Aov::MaterialId => &["material_id"],
            Aov::Alpha => &["A"],
            Aov::Motion => &["motion.forward.X", "motion.forward.Y", "motion.backward.X", "motion.backward.Y"],
            Aov::Samples => &["samples"],
            Aov::Denoise => &DENOISE_CHANNELS,
        };
        // Depth of the background: infinitely far (Blender writes 1e10).
        let empty = if aov == Aov::Depth { f32::INFINITY } else { 0.0 };
        Layer { aov, channels: names.iter().map(|&c| (c, vec![empty; n])).collect() }
    }

    #[inline]
    pub fn set(&mut self, i: usize, v: &[f32]) {
        for (c, x) in self.channels.iter_mut().zip(v) {
            c.1[i] = *x;
        }
    }
}

/// Counts of what went wrong in a frame without stopping it.
#[derive(Debug, Default, Clone, Copy)]
pub struct FrameStats {
    /// Samples whose radiance was NaN or infinite (dropped, as pbrt does).
    pub invalid_samples: u64,
    /// Samples taken over the frame (pixels x spp unless sampling is adaptive).
    pub samples: u64,
}

/// Adaptive sampling as Cycles does it ("noise threshold"; `Integrator::get_adaptive_sampling`
/// and `film_adaptive_sampling_convergence_check`): a pixel's error is estimated as
/// Σ|I − A| / (10⁻⁴ + √ΣI) over the RGB channels, I the mean of all its samples and A the
/// mean of the first half, and the pixel stops once that is below 5 x the threshold (Cycles'
/// factor, which keeps its thresholds' familiar meaning). The √I makes the error relative
/// to what the eye sees, as Cycles intends, not an absolute (RMSE) one. Cycles checks every
/// 16 samples against the interleaved half of its samples; here the checks come at
/// `first` x 2^k samples, so I and A are both the first 2^m samples of the pixel's
/// sequence, each a (0, m, 2)-net in every pair of dimensions (`FrameSampler::with_blocks`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adaptive {
    pub threshold: f32,
    /// Samples before the first check; 0 = Cycles' automatic choice.
    pub min_spp: u32,
    pub metric: AdaptiveMetric,
}

impl Adaptive {
    /// The samples taken before the first check at `spp` samples at most (a power of two, at
    /// least 4; `None` when `spp` is too small to adapt).
    pub fn first_check(&self, spp: u32) -> Option<u32> {
        let min = if self.min_spp > 0 {
            self.min_spp
        } else {
            // Cycles: threshold 0.1 -> 32, 0.01 -> 64, 0.001 -> 128.
            ((16.0 / self.threshold.powf(0.3)).ceil() as u32).max(4).next_power_of_two()
        };
        let cap = if spp.is_power_of_two() { spp } else { spp.next_power_of_two() / 2 };
        let min = min.min(cap);
        (min >= 4 && min < spp).then_some(min)
    }

    /// Whether a pixel whose radiance sums are `all` over `n` samples and `half` over the
    /// first `n / 2` has converged.
    #[inline]
    pub fn converged(&self, all: Vec3, half: Vec3, n: u32) -> bool {
        let i = all / n as f32;
        let a = half / (n / 2) as f32;
        let diff = (i - a).abs().element_sum();
        let error = match self.metric {
            AdaptiveMetric::Relative => diff / (1e-4 + i.element_sum().sqrt()),
            AdaptiveMetric::Absolute => diff,
        };
        error < 5.0 * self.threshold
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sums over `n` samples whose mean is `mean` and whose first half's mean is `mean + d`.
    fn sums(mean: f32, d: f32, n: u32) -> (Vec3, Vec3) {
        (Vec3::splat(mean * n as f32), Vec3::splat((mean + d) * (n / 2) as f32))
    }

    #[test]
    fn the_two_metrics_judge_bright_and_dark_pixels_differently() {
        let at = |metric, threshold| Adaptive { threshold, min_spp: 16, metric };
        // A bright pixel (mean 10 per channel) whose halves differ by 0.1 per channel:
        // Σ|I − A| = 0.3, relative 0.3 / √30 ≈ 0.055.
        let (all, half) = sums(10.0, 0.1, 64);
        assert!(at(AdaptiveMetric::Relative, 0.02).converged(all, half, 64));
        assert!(!at(AdaptiveMetric::Absolute, 0.02).converged(all, half, 64));
        // A dark one (mean 0.01) whose halves differ by 0.0015: Σ = 0.0045, relative
        // 0.0045 / (1e-4 + √0.03) ≈ 0.026.
        let (all, half) = sums(0.01, 0.0015, 64);
        assert!(!at(AdaptiveMetric::Relative, 0.004).converged(all, half, 64));
        assert!(at(AdaptiveMetric::Absolute, 0.004).converged(all, half, 64));
    }
}
