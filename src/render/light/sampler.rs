//! Choosing the light a path vertex samples, among all lights (area, point, spot, sun,
//! environment), by inverting a cumulative table. `power` (the default) weighs each light by
//! its emitted power, pbrt-v4's `PowerLightSampler`; `area` weighs the emissive triangles by
//! their area instead (within the share of the power they have together), which suits a few
//! large emitters of similar radiance.
//!
//! A constant environment is never picked: for it the BSDF's own sampling is at least as
//! good a proposal as any light sample (a uniform sphere), so rays that escape carry it
//! with full weight, and a diffuse object in a white furnace renders exactly its albedo.

use super::Light;
use crate::model::LightSampling;

/// The largest f32 below 1.
const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

pub struct LightSampler {
    /// Cumulative selection probabilities (last = 1).
    cdf: Vec<f32>,
    /// Selection probability per light.
    pmf: Vec<f32>,
}

impl LightSampler {
    /// `radius` bounds the scene (for the power of lights at infinity).
    pub fn new(lights: &[Light], mode: LightSampling, radius: f32) -> LightSampler {
        let mut weight: Vec<f64> = lights
            .iter()
            .map(|l| if matches!(l, Light::Constant { .. }) { 0.0 } else { l.power(radius).max(0.0) })
            .collect();
        if mode == LightSampling::Area {
            let is_area = |l: &Light| matches!(l, Light::Area(_));
            let area_power: f64 = lights.iter().zip(&weight).filter(|(l, _)| is_area(l)).map(|(_, w)| w).sum();
            let area_sum: f64 =
                lights.iter().filter_map(|l| if let Light::Area(a) = l { Some(a.area as f64) } else { None }).sum();
            for (l, w) in lights.iter().zip(weight.iter_mut()) {
                if let Light::Area(a) = l {
                    *w = if area_sum > 0.0 { area_power * a.area as f64 / area_sum } else { 0.0 };
                }
            }
        }
        let total: f64 = weight.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            // Nothing to sample: no next-event estimation, every pick probability 0.
            return LightSampler { cdf: Vec::new(), pmf: vec![0.0; lights.len()] };
        }
        let mut cdf = Vec::with_capacity(weight.len());
        let mut acc = 0.0f64;
        for w in &weight {
            acc += w / total;
            cdf.push(acc as f32);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        let pmf = weight.iter().map(|w| (w / total) as f32).collect();
        LightSampler { cdf, pmf }
    }

    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// The light `u` picks, its probability, and `u` rescaled to [0, 1) within the light's
    /// step of the cumulative table: the rest of a 2D sample's first coordinate, so one
    /// stratified 2D number both picks the light and places the point on it (over a quad
    /// made of two triangles the points then stay stratified over the whole quad, which a
    /// separate pick dimension breaks).
    #[inline]
    pub fn pick(&self, u: f32) -> (usize, f32, f32) {
        // A few lights: count the steps below u without branches (a binary search's
        // branches go either way at random, and mispredict half the time).
        let k = if self.cdf.len() <= 16 {
            self.cdf.iter().map(|&c| (c <= u) as usize).sum::<usize>()
        } else {
            self.cdf.partition_point(|&c| c <= u)
        }
        .min(self.cdf.len() - 1);
        // A zero-probability light sits on a flat step of the cdf and is never returned.
        let lo = if k == 0 { 0.0 } else { self.cdf[k - 1] };
        let pmf = self.pmf[k];
        let rest = if pmf > 0.0 { ((u - lo) / pmf).clamp(0.0, ONE_MINUS_EPSILON) } else { 0.0 };
        (k, pmf, rest)
    }

    /// The probability of picking light `k`.
    #[inline]
    pub fn pmf(&self, k: usize) -> f32 {
        self.pmf[k]
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;

    #[test]
    fn picks_in_proportion_to_power() {
        let lights = [
            Light::Point { position: Vec3::ZERO, intensity: Vec3::splat(1.0) },
            Light::Point { position: Vec3::ZERO, intensity: Vec3::splat(3.0) },
            Light::Point { position: Vec3::ZERO, intensity: Vec3::ZERO },
        ];
        let s = LightSampler::new(&lights, LightSampling::Power, 1.0);
        assert!((s.pmf(0) - 0.25).abs() < 1e-6 && (s.pmf(1) - 0.75).abs() < 1e-6 && s.pmf(2) == 0.0);
        let n = 10_000;
        let mut count = [0usize; 3];
        for i in 0..n {
            count[s.pick((i as f32 + 0.5) / n as f32).0] += 1;
        }
        assert_eq!(count, [2500, 7500, 0]);
        // The rescaled rest of u is uniform within each light's step.
        let (k, _, rest) = s.pick(0.125);
        assert_eq!(k, 0);
        assert!((rest - 0.5).abs() < 1e-6);
        let (k, _, rest) = s.pick(0.625);
        assert_eq!(k, 1);
        assert!((rest - 0.5).abs() < 1e-6);
    }
}
