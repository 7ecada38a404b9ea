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

/// Relative MSE: the mean over pixels and channels of (a - b)² / (b² + 0.01), `b` the
/// reference (the denoising literature's measure, which weighs dark pixels as bright ones).
pub fn relmse(a: &Image, b: &Image) -> Result<f64, SizeMismatch> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(SizeMismatch { a: (a.width, a.height), b: (b.width, b.height) });
    }
    let mut s = 0f64;
    for (x, r) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let (x, r) = (x[c] as f64, r[c] as f64);
            s += (x - r).powi(2) / (r * r + 0.01);
        }
    }
    Ok(s / (3 * a.pixels.len().max(1)) as f64)
}

/// RMSE over all channels of the pixels outside the `top` fraction with the largest
/// reference standard error (the largest of its channels): the material kits' masked RMSE
/// (`shared/peers/render/mitsuba_cbox.py --mask-top`), which leaves out the few pixels whose
/// fireflies no number of samples settles. Ties are broken as that script's reversed stable
/// sort breaks them (the later pixel left out first), so both leave out the same pixels.
pub fn rmse_masked(a: &Image, b: &Image, stderr: &Image, top: f64) -> Result<f64, SizeMismatch> {
    for other in [b, stderr] {
        if (other.width, other.height) != (a.width, a.height) {
            return Err(SizeMismatch { a: (a.width, a.height), b: (other.width, other.height) });
        }
    }
    let n = a.pixels.len();
    let se: Vec<f32> = stderr.pixels.iter().map(|p| p.max_element()).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_unstable_by(|&i, &j| se[j].total_cmp(&se[i]).then(j.cmp(&i)));
    let mut keep = vec![true; n];
    for &i in order.iter().take((top.clamp(0.0, 1.0) * n as f64).round() as usize) {
        keep[i] = false;
    }
    let (mut sum, mut count) = (0.0f64, 0usize);
    for ((p, q), _) in a.pixels.iter().zip(&b.pixels).zip(&keep).filter(|(_, k)| **k) {
        let d = (*p - *q).as_dvec3();
        sum += d.length_squared();
        count += 3;
    }
    Ok(if count == 0 { 0.0 } else { (sum / count as f64).sqrt() })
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
    fn relmse_weighs_each_error_by_the_reference_squared() {
        let mut reference = Image::new(2, 1);
        reference.pixels = vec![Vec3::splat(0.0), Vec3::splat(1.0)];
        let mut img = reference.clone();
        img.pixels = vec![Vec3::splat(0.1), Vec3::splat(1.1)];
        // (0.01 / 0.01 + 0.01 / 1.01) / 2 per channel.
        let expected = (1.0 + 0.01 / 1.01) / 2.0;
        assert!((relmse(&img, &reference).unwrap() - expected).abs() < 1e-6);
        assert!(relmse(&Image::new(1, 1), &reference).is_err());
    }

    #[test]
    fn the_masked_rmse_leaves_out_the_noisiest_reference_pixels() {
        // 100 pixels: an error of 1 in the two with the largest reference stderr, 0.1 in the
        // rest; the 1% mask leaves out one of them (the later of two equal ones).
        let reference = Image::new(10, 10);
        let mut img = reference.clone();
        let mut se = Image::new(10, 10);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = Vec3::splat(if i == 3 || i == 7 { 1.0 } else { 0.1 });
        }
        se.pixels[3] = Vec3::new(0.0, 5.0, 0.0);
        se.pixels[7] = Vec3::new(5.0, 0.0, 0.0);
        let all = rmse(&img, &reference).unwrap();
        let one_out = rmse_masked(&img, &reference, &se, 0.01).unwrap();
        let two_out = rmse_masked(&img, &reference, &se, 0.02).unwrap();
        let expect = |big: usize, n: usize| ((big as f64 + (n - big) as f64 * 0.01) / n as f64).sqrt();
        assert!((all - expect(2, 100)).abs() < 1e-6, "{all}");
        assert!((one_out - expect(1, 99)).abs() < 1e-6, "{one_out}");
        assert!((two_out - 0.1).abs() < 1e-6, "{two_out}");
        assert!((rmse_masked(&img, &reference, &se, 0.0).unwrap() - all).abs() < 1e-6);
        assert!(rmse_masked(&img, &reference, &Image::new(5, 5), 0.01).is_err());
    }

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
