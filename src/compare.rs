//! Image metrics for golden tests, the Cornell-box reference comparison and `bake diff`.
//!
//! Golden metric (Blender's render tests, `idiff -fail 0.016 -failpercent 1`): a pixel
//! fails when any channel of the display-encoded (sRGB, [0, 1]) images differs by more than
//! 0.016; the comparison fails when more than 1 % of pixels fail.

use glam::Vec3;

use crate::render::film::Image;

#[derive(Debug, Clone, Copy)]
pub struct Diff {
    /// Fraction of pixels whose largest channel difference exceeds the threshold.
    pub failing_fraction: f64,
    pub max_abs: f32,
    pub mean_abs: f64,
    pub rmse: f64,
}

/// Two images that cannot be compared.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("image sizes differ: {}x{} vs {}x{}", a.0, a.1, b.0, b.1)]
pub struct SizeMismatch {
    pub a: (u32, u32),
    pub b: (u32, u32),
}

/// Per-pixel comparison; the images must have the same size.
pub fn diff(a: &Image, b: &Image, threshold: f32) -> Result<Diff, SizeMismatch> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(SizeMismatch { a: (a.width, a.height), b: (b.width, b.height) });
    }
    let mut failing = 0usize;
    let mut max_abs = 0.0f32;
    let mut sum_abs = 0.0f64;
    let mut sum_sq = 0.0f64;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        let d = (*p - *q).abs();
        if d.max_element() > threshold {
            failing += 1;
        }
        max_abs = max_abs.max(d.max_element());
        sum_abs += (d.x + d.y + d.z) as f64;
        sum_sq += (d * d).to_array().iter().map(|&x| x as f64).sum::<f64>();
    }
    let n = a.pixels.len().max(1) as f64;
    Ok(Diff {
        failing_fraction: failing as f64 / n,
        max_abs,
        mean_abs: sum_abs / (3.0 * n),
        rmse: (sum_sq / (3.0 * n)).sqrt(),
    })
}

/// RMSE over all pixels and channels (the Mitsuba table's metric on linear radiance).
pub fn rmse(a: &Image, b: &Image) -> Result<f64, SizeMismatch> {
    diff(a, b, f32::INFINITY).map(|d| d.rmse)
}

/// A visual diff: |a - b| scaled by 16 (as Blender's test reports do), clamped to [0, 1].
pub fn diff_image(a: &Image, b: &Image) -> Image {
    let mut out = Image::new(a.width, a.height);
    for (o, (p, q)) in out.pixels.iter_mut().zip(a.pixels.iter().zip(&b.pixels)) {
        *o = ((*p - *q).abs() * 16.0).min(Vec3::ONE);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_failing_pixels() {
        let a = Image::new(10, 10);
        let mut b = a.clone();
        b.pixels[3] = Vec3::new(0.0, 0.02, 0.0);
        b.pixels[4] = Vec3::new(0.01, 0.0, 0.0);
        let d = diff(&a, &b, 0.016).unwrap();
        assert!((d.failing_fraction - 0.01).abs() < 1e-12);
        assert!((d.max_abs - 0.02).abs() < 1e-7);
        assert!(diff(&a, &Image::new(5, 5), 0.1).is_err());
    }
}
