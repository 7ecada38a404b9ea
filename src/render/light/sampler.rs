//! Choosing the area light a path vertex samples: in proportion to area or to emitted power
//! (area x mean radiance), by inverting a cumulative table.

use super::Light;
use crate::model::LightSampling;

pub struct LightSampler {
    /// Cumulative selection probabilities (last = 1).
    cdf: Vec<f32>,
    /// Selection probability / area, per light: the area density of a sampled point.
    pdf_area: Vec<f32>,
}

impl LightSampler {
    pub fn new(lights: &[Light], mode: LightSampling) -> LightSampler {
        let weight: Vec<f64> = lights
            .iter()
            .map(|l| match mode {
                LightSampling::Area => l.area() as f64,
                LightSampling::Power => l.power(),
            })
            .collect();
        let total: f64 = weight.iter().sum();
        let mut cdf = Vec::with_capacity(weight.len());
        let mut acc = 0.0f64;
        for w in &weight {
            acc += w / total;
            cdf.push(acc as f32);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        let pdf_area = weight.iter().zip(lights).map(|(w, l)| ((w / total) / l.area() as f64) as f32).collect();
        LightSampler { cdf, pdf_area }
    }

    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// The light `u` picks.
    #[inline]
    pub fn pick(&self, u: f32) -> usize {
        self.cdf.partition_point(|&c| c <= u).min(self.cdf.len() - 1)
    }

    /// The density over area with which picking then sampling produces a point on light k.
    #[inline]
    pub fn pdf_area(&self, k: usize) -> f32 {
        self.pdf_area[k]
    }
}
