//! Firefly clamping for the denoisers: pixels far brighter than their neighbourhood, where
//! their own variance says the excess is noise, scaled down before a filter spreads them.

use rayon::prelude::*;

/// Radiance (planar RGB) with its outliers clamped, by the rule of Cycles' NLM denoiser
/// (`filter_detect_outliers`): a pixel whose luminance L (the mean of its clamped-at-0 RGB)
/// exceeds `threshold` times the 75th percentile of the luminances of its 5 x 5
/// neighbourhood (itself included; border pixels repeated) is scaled down to that level
/// where its own variance `var` does not explain the excess: where that variance is over 9
/// times the largest of its neighbours', or L less 3 standard deviations is under the level.
/// A highlight the samples agree on keeps its value. The energy taken is lost: the
/// denoised image is darker where fireflies were (docs/scene-format.md gives the measures).
/// `var` is the variance of each channel of `color`.
pub fn clamp(color: &[Vec<f32>; 3], var: &[&[f32]], (w, h): (usize, usize), threshold: f32) -> [Vec<f32>; 3] {
    let lum = |c: &[Vec<f32>; 3], i: usize| (c[0][i].max(0.0) + c[1][i].max(0.0) + c[2][i].max(0.0)) / 3.0;
    let l: Vec<f32> = (0..w * h).map(|i| lum(color, i)).collect();
    let v: Vec<f32> = (0..w * h).map(|i| (var[0][i] + var[1][i] + var[2][i]) / 3.0).collect();
    let factor: Vec<f32> = (0..h)
        .into_par_iter()
        .flat_map_iter(|y| {
            let (l, v) = (&l, &v);
            (0..w).map(move |x| {
                let (mut window, mut max_var) = ([0f32; 25], 0f32);
                for (k, (dy, dx)) in (-2i64..=2).flat_map(|dy| (-2i64..=2).map(move |dx| (dy, dx))).enumerate() {
                    let yy = (y as i64 + dy).clamp(0, h as i64 - 1) as usize;
                    let xx = (x as i64 + dx).clamp(0, w as i64 - 1) as usize;
                    window[k] = l[yy * w + xx];
                    if (dy, dx) != (0, 0) {
                        max_var = max_var.max(v[yy * w + xx]);
                    }
                }
                window.sort_unstable_by(f32::total_cmp);
                // Offsets keep (almost) black neighbourhoods from flagging noise.
                let level = threshold * window[18] - 1e-5;
                let (li, vi) = (l[y * w + x], v[y * w + x]);
                let outlier = li > level.max(0.0) && (vi > 9.0 * (max_var + 1e-5) || li - 3.0 * vi.sqrt() < level);
                if outlier { level / li } else { 1.0 }
            })
        })
        .collect();
    std::array::from_fn(|c| color[c].iter().zip(&factor).map(|(x, f)| x * f).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outliers_the_variance_does_not_explain_are_clamped_and_highlights_kept() {
        // A grey field of 0.5 (variance 0.01) with, at (3, 3), a firefly of 50 whose variance
        // is 100 times its neighbours', and at (12, 12) a highlight of 50 with the field's
        // variance (its samples agree: 50 - 3 sd is far above the neighbourhood).
        let (w, h) = (16, 16);
        let mut c: [Vec<f32>; 3] = std::array::from_fn(|_| vec![0.5; w * h]);
        let mut var = vec![0.01f32; w * h];
        for ch in c.iter_mut() {
            ch[3 * w + 3] = 50.0;
            ch[12 * w + 12] = 50.0;
        }
        var[3 * w + 3] = 1.0;
        let v: Vec<&[f32]> = vec![&var, &var, &var];
        let out = clamp(&c, &v, (w, h), 4.0);
        for ch in &out {
            assert!(
                (ch[3 * w + 3] - (4.0 * 0.5 - 1e-5)).abs() < 1e-5,
                "the firefly at 4 x the 75th percentile: {}",
                ch[3 * w + 3]
            );
            assert_eq!(ch[12 * w + 12], 50.0, "the highlight stays");
            assert!(ch.iter().enumerate().all(|(i, &x)| i == 3 * w + 3 || i == 12 * w + 12 || x == 0.5));
        }
        // Nothing to clamp in a field without outliers.
        let flat: [Vec<f32>; 3] = std::array::from_fn(|_| (0..w * h).map(|i| 0.4 + 0.01 * (i % 7) as f32).collect());
        assert_eq!(clamp(&flat, &v, (w, h), 4.0), flat);
    }
}
