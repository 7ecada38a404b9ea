//! Emissive triangles as area lights: selection by area or power, uniform points on the
//! chosen triangle, and the matching densities for multiple importance sampling.

use glam::Vec3;

use crate::scene::LightSampling;
use crate::world::World;

pub struct Lights {
    /// World-triangle index of each emitter.
    pub triangle: Vec<u32>,
    /// Cumulative selection probabilities (last = 1).
    cdf: Vec<f32>,
    /// Selection probability / area, per emitter: the area density of a sampled point.
    pdf_area: Vec<f32>,
    /// For each world triangle, its emitter index or u32::MAX.
    pub emitter_of: Vec<u32>,
}

pub struct LightSample {
    pub point: Vec3,
    /// Unit geometric normal on the emitting side.
    pub normal: Vec3,
    pub radiance: Vec3,
    /// Density with respect to area.
    pub pdf_area: f32,
}

impl Lights {
    pub fn new(world: &World, mode: LightSampling) -> Lights {
        let mut triangle = Vec::new();
        let mut weight = Vec::new();
        let mut areas = Vec::new();
        let mut emitter_of = vec![u32::MAX; world.triangles.len()];
        for (i, t) in world.triangles.iter().enumerate() {
            let le = world.materials[t.material as usize].emission;
            if le.max_element() <= 0.0 {
                continue;
            }
            let area = 0.5 * (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]).length();
            let w = match mode {
                LightSampling::Area => area as f64,
                LightSampling::Power => area as f64 * (le.x + le.y + le.z) as f64 / 3.0,
            };
            emitter_of[i] = triangle.len() as u32;
            triangle.push(i as u32);
            weight.push(w);
            areas.push(area);
        }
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
        let pdf_area = weight.iter().zip(&areas).map(|(w, a)| ((w / total) / *a as f64) as f32).collect();
        Lights { triangle, cdf, pdf_area, emitter_of }
    }

    pub fn is_empty(&self) -> bool {
        self.triangle.is_empty()
    }

    /// Picks an emitter with `u` and a uniform point on it with (u1, u2).
    pub fn sample(&self, world: &World, u: f32, (u1, u2): (f32, f32)) -> LightSample {
        let k = self.cdf.partition_point(|&c| c <= u).min(self.cdf.len() - 1);
        let t = &world.triangles[self.triangle[k] as usize];
        // Uniform on the triangle (pbrt-v4's SampleUniformTriangle, area-preserving).
        let (b0, b1) = if u1 < u2 {
            let b0 = u1 / 2.0;
            (b0, u2 - b0)
        } else {
            let b1 = u2 / 2.0;
            (u1 - b1, b1)
        };
        let point = b0 * t.p[0] + b1 * t.p[1] + (1.0 - b0 - b1) * t.p[2];
        let normal = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]).normalize();
        LightSample {
            point,
            normal,
            radiance: world.materials[t.material as usize].emission,
            pdf_area: self.pdf_area[k],
        }
    }

    /// Area density with which `sample` produces points on world triangle `tri`.
    #[inline]
    pub fn pdf_area(&self, tri: u32) -> f32 {
        match self.emitter_of.get(tri as usize) {
            Some(&k) if k != u32::MAX => self.pdf_area[k as usize],
            _ => 0.0,
        }
    }
}
