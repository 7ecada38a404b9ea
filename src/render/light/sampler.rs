//! Choosing the light a path vertex samples, among all lights (area, point, spot, sun,
//! environment), by inverting a cumulative table. `power` (the default) weighs each light by
//! its emitted power, pbrt-v4's `PowerLightSampler`; `area` weighs the emissive triangles by
//! their area instead (within the share of the power they have together), which suits a few
//! large emitters of similar radiance.
//!
//! `light_strategy` (`model::LightStrategy`) chooses between that one pick per vertex and
//! sampling every light at every vertex (pbrt-v3's `UniformSampleAllLights`, Cycles' old
//! "Sample All Direct Lights"): each point, spot, sun and environment light then gets its own
//! sample with probability 1, and the emissive triangles, together one light, one pick among
//! them. A delta light's sample is exact, so with a few lights the picking is all the noise
//! their direct light has; but a shadow ray per light makes the time per sample grow with
//! their count (see `AUTO_ALL_LIGHTS`).
//!
//! A constant environment is never picked: for it the BSDF's own sampling is at least as
//! good a proposal as any light sample (a uniform sphere), so rays that escape carry it
//! with full weight, and a diffuse object in a white furnace renders exactly its albedo.

use super::Light;
use crate::model::{LightSampling, LightStrategy};

/// `LightStrategy::Auto` samples every light at every vertex up to this many lights besides
/// the emissive triangles. Sampling each pays in 1 / (variance x time) at every count
/// measured (benches/results/2026-12-17-sampling-archive.md), but the time per sample grows
/// with the count, which a user who chose `spp` does not expect, so the line is drawn at 8.
pub const AUTO_ALL_LIGHTS: usize = 8;

/// The largest f32 below 1.
const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

pub struct LightSampler {
    /// Cumulative selection probabilities (last = 1).
    cdf: Vec<f32>,
    /// Selection probability per light (1 for those in `every`).
    pmf: Vec<f32>,
    /// Lights sampled at every vertex, besides the one picked from `cdf`.
    every: Vec<u32>,
}

impl LightSampler {
    /// `radius` bounds the scene (for the power of lights at infinity).
    pub fn new(lights: &[Light], mode: LightSampling, strategy: LightStrategy, radius: f32) -> LightSampler {
        let mut weight: Vec<f64> =
            lights.iter().map(|l| if l.is_constant() { 0.0 } else { l.power(radius).max(0.0) }).collect();
        if mode == LightSampling::Area {
            let area_power: f64 = lights.iter().zip(&weight).filter(|(l, _)| l.is_area()).map(|(_, w)| w).sum();
            let area_sum: f64 =
                lights.iter().filter_map(|l| if let Light::Area(a) = l { Some(a.area as f64) } else { None }).sum();
            for (l, w) in lights.iter().zip(weight.iter_mut()) {
                if let Light::Area(a) = l {
                    *w = if area_sum > 0.0 { area_power * a.area as f64 / area_sum } else { 0.0 };
                }
            }
        }
        // The lights sampled at every vertex leave the pick: all but the emissive triangles.
        let singles: Vec<u32> =
            (0..lights.len() as u32).filter(|&k| weight[k as usize] > 0.0 && !lights[k as usize].is_area()).collect();
        let all = match strategy {
            LightStrategy::One => false,
            LightStrategy::All => true,
            LightStrategy::Auto => singles.len() <= AUTO_ALL_LIGHTS,
        };
        let every = if all { singles } else { Vec::new() };
        for &k in &every {
            weight[k as usize] = 0.0;
        }
        let total: f64 = weight.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            // Nothing to pick: every pick probability 0 (and no next-event estimation
            // unless some light is sampled at every vertex).
            let mut pmf = vec![0.0; lights.len()];
            for &k in &every {
                pmf[k as usize] = 1.0;
            }
            return LightSampler { cdf: Vec::new(), pmf, every };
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
        let mut pmf: Vec<f32> = weight.iter().map(|w| (w / total) as f32).collect();
        for &k in &every {
            pmf[k as usize] = 1.0;
        }
        LightSampler { cdf, pmf, every }
    }

    /// No light to pick (those in `every` aside).
    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// The lights every vertex samples, each with probability 1, besides its pick.
    #[inline]
    pub fn every(&self) -> &[u32] {
        &self.every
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

    /// The probability that a vertex samples light `k`.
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
        let s = LightSampler::new(&lights, LightSampling::Power, LightStrategy::One, 1.0);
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
    fn area(area: f32) -> Light {
        Light::Area(super::super::AreaLight {
            triangle: 0,
            p: [Vec3::ZERO, Vec3::X, Vec3::Y],
            normal: Vec3::Z,
            area,
            two_sided: false,
            mean_radiance: Vec3::ONE,
            radiance: Some(Vec3::ONE),
        })
    }

    #[test]
    fn all_samples_each_light_but_the_triangles_which_share_one_pick() {
        let point = |i: f32| Light::Point { position: Vec3::ZERO, intensity: Vec3::splat(i) };
        let lights = [area(1.0), point(1.0), area(3.0), point(0.0), point(2.0)];
        let all = LightSampler::new(&lights, LightSampling::Power, LightStrategy::All, 1.0);
        // The lit point lights, each with probability 1; the dark one nowhere.
        assert_eq!(all.every(), &[1, 4]);
        assert_eq!((all.pmf(1), all.pmf(3), all.pmf(4)), (1.0, 0.0, 1.0));
        // The triangles by power among themselves.
        assert!((all.pmf(0) - 0.25).abs() < 1e-6 && (all.pmf(2) - 0.75).abs() < 1e-6);
        for i in 0..1000 {
            let (k, _, _) = all.pick((i as f32 + 0.5) / 1000.0);
            assert!(k == 0 || k == 2, "picked light {k}, which every vertex samples anyway");
        }
        // One: a single pick among everything, by power.
        let one = LightSampler::new(&lights, LightSampling::Power, LightStrategy::One, 1.0);
        assert!(one.every().is_empty());
        let total: f32 = (0..5).map(|k| one.pmf(k)).sum();
        assert!((total - 1.0).abs() < 1e-6 && one.pmf(4) > one.pmf(1));
        // Auto: all, up to AUTO_ALL_LIGHTS lights besides the triangles.
        let auto = LightSampler::new(&lights, LightSampling::Power, LightStrategy::Auto, 1.0);
        assert_eq!(auto.every(), all.every());
        let many: Vec<Light> = (0..=AUTO_ALL_LIGHTS).map(|_| point(1.0)).collect();
        let auto = LightSampler::new(&many, LightSampling::Power, LightStrategy::Auto, 1.0);
        assert!(auto.every().is_empty() && !auto.is_empty());
        // Only delta lights: nothing left to pick, every light sampled.
        let all = LightSampler::new(&many[..2], LightSampling::Power, LightStrategy::All, 1.0);
        assert!(all.is_empty() && all.every().len() == 2);
        // Only triangles: the same table either way.
        let tris = [area(1.0), area(2.0)];
        let (a, b) = (
            LightSampler::new(&tris, LightSampling::Power, LightStrategy::All, 1.0),
            LightSampler::new(&tris, LightSampling::Power, LightStrategy::One, 1.0),
        );
        assert!(a.every().is_empty() && a.cdf == b.cdf && a.pmf == b.pmf);
    }
}
