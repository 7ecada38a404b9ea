//! An HDR environment map as a light: radiance looked up bilinearly in a lat-long image
//! (Mitsuba 3's `envmap` mapping, see `model::EnvMap`), sampled by luminance × sin θ over a
//! piecewise-constant 2D distribution (marginal over rows, conditional over columns), less
//! the map's mean luminance (MIS compensation, below).
//!
//! The distribution's cells are the squares between texel centres (columns at (i + ½)/W,
//! rows at j/(H − 1)): inside one, the bilinear lookup blends exactly its four corner texels,
//! so a cell weighted by their mean is non-zero wherever the radiance is above the map's
//! mean, however bright a single texel is (a sun). Where it is not, light sampling has
//! density 0 and the BSDF's sampling, MIS-combined with it at every vertex that samples
//! lights, takes the whole weight; so the estimator stays unbiased. (On spheres-envmap's
//! ground and diffuse sphere alone, 160x120, 64 spp: RMSE against a 4096-spp render 0.0136
//! without the compensation, 0.0104 with it, and the samples a little cheaper, the light's
//! samples falling in fewer cells.)

use std::f32::consts::PI;
use std::sync::Arc;

use glam::{Mat3, Vec3};

use crate::math::floor_i64;
use crate::math::trig::{acos_over_pi, atan2_turns};
use crate::model::EnvMap;
use crate::simd::lanes::{MAX, Real, Soa3, V3, lanes_of};

/// A piecewise-constant 1D distribution on [0, 1).
#[derive(Debug, Clone)]
pub(crate) struct Distribution1d {
    /// Per cell i: [cdf[i], probability of i], where cdf[i] = the weights of cells ..i / total;
    /// then [1, 0]. Side by side, so that the search's last load brings the probability with
    /// it: a 1k map's conditional rows do not stay in cache.
    cells: Vec<[f32; 2]>,
    /// guide[k]: a cell at or before the one that holds any u in [k / n, (k + 1) / n), so a
    /// search starts there and steps a cell or two, instead of a binary search's ten dependent
    /// loads over the row. Same cell as the binary search, always.
    guide: Vec<u32>,
    total: f64,
}

impl Distribution1d {
    pub(crate) fn new(func: Vec<f32>) -> Distribution1d {
        let n = func.len();
        let total: f64 = func.iter().map(|&f| f as f64).sum();
        let mut cells = Vec::with_capacity(n + 1);
        let mut acc = 0.0f64;
        for &f in &func {
            let (cdf, pmf) = if total > 0.0 { ((acc / total) as f32, (f as f64 / total) as f32) } else { (0.0, 0.0) };
            cells.push([cdf, pmf]);
            acc += f as f64;
        }
        cells.push([1.0, 0.0]);
        // The last cell whose start is at or below the bucket's lowest u, less a margin for the
        // rounding of u * n (the search below corrects either way).
        let mut guide = Vec::with_capacity(n);
        let mut i = 0usize;
        for k in 0..n {
            let lo = (k as f64 / n as f64 - 1e-6) as f32;
            while i + 1 < n && cells[i + 1][0] <= lo {
                i += 1;
            }
            guide.push(i as u32);
        }
        Distribution1d { cells, guide, total }
    }

    /// Picks a cell for `u`: (cell, position in the cell in [0, 1), probability of the cell).
    #[inline]
    pub(crate) fn sample(&self, u: f32) -> (usize, f32, f32) {
        let i = self.cell(u);
        let ([lo, pmf], [hi, _]) = (self.cells[i], self.cells[i + 1]);
        let w = hi - lo;
        let du = if w > 0.0 { ((u - lo) / w).clamp(0.0, 1.0 - f32::EPSILON) } else { 0.5 };
        (i, du, pmf)
    }

    /// The last cell i with cdf[i] <= u (so empty cells, where the cdf is flat, are skipped),
    /// at most n - 1: what a binary search over the cdf gives.
    #[inline]
    fn cell(&self, u: f32) -> usize {
        let n = self.guide.len();
        let mut i = self.guide[((u * n as f32) as usize).min(n - 1)] as usize;
        while i + 1 < n && self.cells[i + 1][0] <= u {
            i += 1;
        }
        while i > 0 && self.cells[i][0] > u {
            i -= 1;
        }
        i
    }

    /// Probability of cell `i`.
    #[inline]
    pub(crate) fn pmf(&self, i: usize) -> f32 {
        self.cells[i][1]
    }

    /// Starts the loads `sample(u)` begins with: its guide entry.
    #[inline]
    fn prefetch_guide(&self, u: f32) {
        let n = self.guide.len();
        prefetch(&self.guide[((u * n as f32) as usize).min(n - 1)]);
    }

    /// Starts the loads of the cells `sample(u)` searches from (its guide entry loaded).
    #[inline]
    fn prefetch_cells(&self, u: f32) {
        let n = self.guide.len();
        prefetch(&self.cells[self.guide[((u * n as f32) as usize).min(n - 1)] as usize]);
    }
}

#[derive(Debug, Clone)]
pub struct ImageEnv {
    map: Arc<EnvMap>,
    scale: f32,
    /// World from map space (rotation about +y).
    to_world: Mat3,
    /// Rows of cells (H − 1), then a conditional over the W columns of each.
    marginal: Distribution1d,
    conditional: Vec<Distribution1d>,
    /// Mean radiance over the sphere (mean of the channels), times the scale.
    mean: f64,
}

impl ImageEnv {
    /// The light of `map` times `scale`, turned by `rotation_y` radians about +y. The map has
    /// at least 2 rows and 1 column (the loader checks).
    pub fn new(map: Arc<EnvMap>, scale: f32, rotation_y: f32) -> ImageEnv {
        let (w, h) = (map.width as usize, map.height as usize);
        let rows = h - 1;
        let lum = |i: usize, j: usize| {
            let k = 3 * (j * w + i);
            let t = &map.texels[k..k + 3];
            (0.2126 * t[0] + 0.7152 * t[1] + 0.0722 * t[2]).max(0.0)
        };
        let mean_rgb = |i: usize, j: usize| {
            let k = 3 * (j * w + i);
            let t = &map.texels[k..k + 3];
            ((t[0] + t[1] + t[2]) / 3.0).max(0.0) as f64
        };
        // Each cell's luminance (the mean of its corners), computed once for the mean and the
        // weights below.
        let cell_lum: Vec<f32> = (0..rows)
            .flat_map(|j| {
                (0..w).map(move |i| {
                    let i1 = (i + 1) % w;
                    0.25 * (lum(i, j) + lum(i1, j) + lum(i, j + 1) + lum(i1, j + 1))
                })
            })
            .collect();
        let sin_of = |j: usize| (PI * (j as f32 + 0.5) / rows as f32).sin();
        // MIS compensation (Karlík et al. 2019, pbrt-v4's `compensatedDistribution`): the
        // light is sampled by max(0, L − L̄), L̄ the mean over the sphere, so its samples go where
        // the map outshines its mean; every light sample is MIS-combined with BSDF sampling,
        // which covers the rest. A map with nothing above its mean keeps the plain weights.
        let (mut sum, mut solid) = (0.0f64, 0.0f64);
        for (j, row) in cell_lum.chunks(w).enumerate() {
            let sin = sin_of(j) as f64;
            sum += row.iter().map(|&l| l as f64).sum::<f64>() * sin;
            solid += w as f64 * sin;
        }
        let average = (sum / solid) as f32;
        let floor = if cell_lum.iter().any(|&l| l > average) { average } else { 0.0 };
        let mut conditional = Vec::with_capacity(rows);
        let mut row_weight = Vec::with_capacity(rows);
        let mut mean = 0.0f64;
        for j in 0..rows {
            let sin = sin_of(j);
            let mut func = Vec::with_capacity(w);
            let mut rgb_row = 0.0f64;
            for i in 0..w {
                let i1 = (i + 1) % w;
                func.push((cell_lum[j * w + i] - floor).max(0.0) * sin);
                rgb_row += 0.25 * (mean_rgb(i, j) + mean_rgb(i1, j) + mean_rgb(i, j + 1) + mean_rgb(i1, j + 1));
            }
            mean += rgb_row * sin as f64;
            let d = Distribution1d::new(func);
            row_weight.push(d.total as f32);
            conditional.push(d);
        }
        // ∫ L dω / 4π with dω = 2π² sin θ du dv over cells of area 1 / (W (H − 1)).
        let mean = mean * (2.0 * std::f64::consts::PI.powi(2)) / (w * rows) as f64 / (4.0 * std::f64::consts::PI);
        let (s, c) = rotation_y.sin_cos();
        let to_world = Mat3::from_cols(Vec3::new(c, 0.0, -s), Vec3::Y, Vec3::new(s, 0.0, c));
        ImageEnv {
            map,
            scale,
            to_world,
            marginal: Distribution1d::new(row_weight),
            conditional,
            mean: mean * scale as f64,
        }
    }

    /// Mean radiance over the sphere (mean of the channels).
    pub fn mean_radiance(&self) -> f64 {
        self.mean
    }

    /// The map's (u, v) of world directions, in lanes (polynomial atan2 and acos).
    #[inline(always)]
    fn uv<F: Real>(&self, dir: V3<F>) -> (F, F) {
        // Map space: the transposed rotation's rows are the matrix's columns.
        let m = &self.to_world;
        let col = |c: Vec3| V3::<F>::splat(c);
        let (cx, cy, cz) = (col(m.x_axis), col(m.y_axis), col(m.z_axis));
        let l = V3::new(dir.dot(cx), dir.dot(cy), dir.dot(cz));
        let u = atan2_turns(l.x, -l.z);
        // u is in [-1/2, 1/2]: the floor is -1 or 0.
        let u = F::select(u.lt(F::zero()), u + F::one(), u);
        let v = acos_over_pi(l.y.clamp(F::splat(-1.0), F::one()));
        (u, v)
    }

    /// What `le` (and, in the lanes `with_pdf`, `pdf`) give for the directions `dir` in the
    /// lanes `live`: (u, v) in lanes, the texels and densities a lane at a time.
    #[inline(always)]
    pub fn le_pdf_lanes<F: Real>(&self, dir: V3<F>, live: u32, with_pdf: u32) -> (V3<F>, F) {
        let (u, v) = self.uv(dir);
        let (ua, va) = (u.to_array(), v.to_array());
        let (mut le, mut pdf) = (Soa3::ZERO, [0f32; MAX]);
        // Every lane's loads started before any lane waits on its own: they miss the cache.
        if live.count_ones() > 1 {
            for j in lanes_of(live) {
                self.prefetch_lookup(ua[j], va[j], with_pdf >> j & 1 != 0);
            }
        }
        for j in lanes_of(live) {
            le.set(j, self.lookup(ua[j], va[j]) * self.scale);
            if with_pdf >> j & 1 != 0 {
                pdf[j] = self.pdf_uv(ua[j], va[j]);
            }
        }
        (le.load(), F::from_array(&pdf))
    }

    /// Radiance arriving from world direction `dir` (unit).
    #[cfg(test)]
    pub fn le(&self, dir: Vec3) -> Vec3 {
        self.le_pdf(dir).0
    }

    /// Where the bilinear lookup at (u, v) reads: columns i0 and i1 (centred, wrapping) and
    /// their weight of i1, row j0 (and j0 + 1) and its weight of j0 + 1 (rows on the corners,
    /// clamped).
    #[inline]
    fn texel_place(&self, u: f32, v: f32) -> (usize, usize, f32, usize, f32) {
        let (w, h) = (self.map.width as usize, self.map.height as usize);
        let fu = u * w as f32 - 0.5;
        let fl = floor_i64(fu);
        let tu = fu - fl as f32;
        let i0 = wrap_column(fl, w);
        let i1 = if i0 + 1 == w { 0 } else { i0 + 1 };
        let fv = (v * (h - 1) as f32).clamp(0.0, (h - 1) as f32);
        let j0 = (fv as usize).min(h - 2);
        (i0, i1, tu, j0, fv - j0 as f32)
    }

    /// Starts the loads of the lookup at (u, v) (its two rows) and, with `pdf`, of the
    /// density's cell.
    #[inline]
    fn prefetch_lookup(&self, u: f32, v: f32, pdf: bool) {
        let w = self.map.width as usize;
        let (i0, _, _, j0, _) = self.texel_place(u, v);
        prefetch(&self.map.texels[3 * (j0 * w + i0)]);
        prefetch(&self.map.texels[3 * ((j0 + 1) * w + i0)]);
        if pdf {
            let h = self.map.height as usize;
            let i = wrap_column(floor_i64(u * w as f32 - 0.5), w);
            let j = ((v * (h - 1) as f32) as usize).min(h - 2);
            prefetch(&self.conditional[j].cells[i]);
        }
    }

    /// Bilinear lookup: columns centred and wrapping, rows on the corners, clamped.
    #[inline]
    fn lookup(&self, u: f32, v: f32) -> Vec3 {
        let w = self.map.width as usize;
        let (i0, i1, tu, j0, tv) = self.texel_place(u, v);
        let t = |i: usize, j: usize| {
            let k = 3 * (j * w + i);
            Vec3::new(self.map.texels[k], self.map.texels[k + 1], self.map.texels[k + 2])
        };
        let top = t(i0, j0) * (1.0 - tu) + t(i1, j0) * tu;
        let bottom = t(i0, j0 + 1) * (1.0 - tu) + t(i1, j0 + 1) * tu;
        top * (1.0 - tv) + bottom * tv
    }

    /// Starts, for a set of lanes' numbers `u`, the loads their `sample` makes, a level at a
    /// time (the conditional row's guide, then its cells, then the texels): each level's
    /// loads for all the lanes before any waits for its own. The same numbers come out.
    pub fn prefetch_samples(&self, u: &[(f32, f32)]) {
        if u.len() < 2 {
            return;
        }
        let mut rows = [0usize; MAX];
        for (k, &(u0, u1)) in u.iter().enumerate() {
            rows[k] = self.marginal.sample(u0).0;
            self.conditional[rows[k]].prefetch_guide(u1);
        }
        for (k, &(_, u1)) in u.iter().enumerate() {
            self.conditional[rows[k]].prefetch_cells(u1);
        }
        let (w, h) = (self.map.width as usize, self.map.height as usize);
        for (k, &(u0, u1)) in u.iter().enumerate() {
            let (j, dv, _) = self.marginal.sample(u0);
            let (i, du, _) = self.conditional[rows[k]].sample(u1);
            let uu = (i as f32 + 0.5 + du) / w as f32;
            self.prefetch_lookup(if uu >= 1.0 { uu - 1.0 } else { uu }, (j as f32 + dv) / (h - 1) as f32, false);
        }
    }

    /// A direction towards the map, its solid-angle density and the radiance from it, for the
    /// 2D number `u`. The radiance is looked up at the sampled (u, v) itself: turning the
    /// direction back into (u, v) took an atan2 and an acos per sample.
    #[inline]
    pub fn sample(&self, u: (f32, f32)) -> Option<(Vec3, f32, Vec3)> {
        let (w, h) = (self.map.width as usize, self.map.height as usize);
        let (j, dv, pv) = self.marginal.sample(u.0);
        let (i, du, pu) = self.conditional[j].sample(u.1);
        let pdf_uv = pu * pv * (w * (h - 1)) as f32;
        let mut uu = (i as f32 + 0.5 + du) / w as f32;
        if uu >= 1.0 {
            uu -= 1.0;
        }
        let vv = (j as f32 + dv) / (h - 1) as f32;
        // sin and cos of θ = π v.
        let (st, ct) = crate::math::trig::sin_cos_turns(0.5 * vv);
        if st <= 0.0 || pdf_uv <= 0.0 {
            return None;
        }
        let (sp, cp) = crate::math::trig::sin_cos_turns(uu);
        let local = Vec3::new(st * sp, ct, -st * cp);
        let pdf = pdf_uv / (2.0 * PI * PI * st);
        Some(((self.to_world * local).normalize(), pdf, self.lookup(uu, vv) * self.scale))
    }

    /// The solid-angle density with which `sample` gives `dir`.
    #[cfg(test)]
    pub fn pdf(&self, dir: Vec3) -> f32 {
        self.le_pdf(dir).1
    }

    /// `(le(dir), pdf(dir))`, with one (u, v) for both.
    #[cfg(test)]
    pub fn le_pdf(&self, dir: Vec3) -> (Vec3, f32) {
        let (le, pdf) = self.le_pdf_lanes::<f32>(dir.into(), 1, 1);
        (le.into(), pdf)
    }

    #[inline]
    fn pdf_uv(&self, u: f32, v: f32) -> f32 {
        let (w, h) = (self.map.width as usize, self.map.height as usize);
        let st = crate::math::trig::sin_cos_turns(0.5 * v).0;
        if st <= 0.0 {
            return 0.0;
        }
        // The cell holding (u, v): columns start half a texel in.
        let fu = u * w as f32 - 0.5;
        let i = wrap_column(floor_i64(fu), w);
        let j = ((v * (h - 1) as f32) as usize).min(h - 2);
        let pdf_uv = self.marginal.pmf(j) * self.conditional[j].pmf(i) * (w * (h - 1)) as f32;
        pdf_uv / (2.0 * PI * PI * st)
    }
}

/// Starts loading the cache line that holds `x` (a hint: nothing changes but timing).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing and cannot fault (SSE, in every x86-64); `x` is a
    // valid reference anyway.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>((x as *const T).cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Column `i` of a map `w` wide, wrapped: `i.rem_euclid(w)` without the division (two of
/// them per lookup) where i is -1..w, as it is for u in [0, 1].
#[inline]
fn wrap_column(i: i64, w: usize) -> usize {
    match i {
        -1 => w - 1,
        i if (0..w as i64).contains(&i) => i as usize,
        i => i.rem_euclid(w as i64) as usize,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::hash;

    fn unit(h: u64) -> f32 {
        (h >> 40) as f32 * (1.0 / 16_777_216.0)
    }

    /// A small map with a bright spot, a dim band and black texels.
    fn test_map() -> Arc<EnvMap> {
        let (w, h) = (16u32, 9u32);
        let mut texels = Vec::new();
        for j in 0..h {
            for i in 0..w {
                let v = if (i, j) == (5, 3) {
                    [200.0, 150.0, 100.0]
                } else if j == 6 {
                    [0.0, 0.0, 0.0]
                } else {
                    [0.2 + 0.05 * i as f32, 0.3, 0.1 + 0.1 * j as f32]
                };
                texels.extend(v);
            }
        }
        Arc::new(EnvMap { width: w, height: h, texels })
    }

    #[test]
    fn the_guided_search_finds_the_binary_searchs_cell() {
        // Zero cells at the ends and inside, one heavy cell, and a row of equal ones.
        let mut func = vec![0.0f32; 3];
        func.extend((0..200).map(|i| if i % 17 == 0 { 0.0 } else { 1.0 + (i % 5) as f32 }));
        func.push(5000.0);
        func.extend([0.0, 0.0]);
        for f in [func, vec![1.0; 1024], vec![0.0, 1.0], vec![3.0]] {
            let d = Distribution1d::new(f);
            let n = d.guide.len();
            let cdf: Vec<f32> = d.cells.iter().map(|c| c[0]).collect();
            let binary = |u: f32| (cdf.partition_point(|&c| c <= u).max(1) - 1).min(n - 1);
            let mut us: Vec<f32> = (0..200_000u64).map(|k| unit(hash(&[k, 9]))).collect();
            // Every cell boundary, and the floats beside it.
            for &c in &cdf {
                us.extend([c, f32::from_bits(c.to_bits().saturating_sub(1)), f32::from_bits(c.to_bits() + 1)]);
            }
            us.extend([0.0, 1.0 - f32::EPSILON / 2.0]);
            for u in us.into_iter().filter(|u| (0.0..1.0).contains(u)) {
                assert_eq!(d.cell(u), binary(u), "u = {u} (n = {n})");
            }
        }
    }

    #[test]
    fn light_samples_go_where_the_map_outshines_its_mean() {
        // The test map's dim band and background are below its mean (the bright spot lifts
        // it): no light sample lands there, and the pdf says so.
        let env = ImageEnv::new(test_map(), 1.0, 0.0);
        let (w, h) = (env.map.width as usize, env.map.height as usize);
        for k in 0..20_000u64 {
            let Some((d, pdf, _)) = env.sample((unit(hash(&[k, 11])), unit(hash(&[k, 12])))) else { continue };
            assert!(pdf > 0.0);
            let (u, v) = env.uv::<f32>(d.into());
            let (i, j) = (((u * w as f32 - 0.5).rem_euclid(w as f32)) as usize, (v * (h - 1) as f32) as usize);
            // The cells beside the spot at (5, 3): columns 4..=5, rows 2..=3.
            assert!((4..=5).contains(&i) && (2..=3).contains(&j), "sample {k} in cell ({i}, {j})");
        }
        assert_eq!(env.pdf(Vec3::new(0.0, -1.0, 0.0)), 0.0, "below the mean: BSDF sampling's");
        // A map with nothing above its mean (a constant one) keeps the plain weights: every
        // direction can be sampled, every row is.
        let flat = Arc::new(EnvMap { width: 8, height: 5, texels: vec![0.5; 8 * 5 * 3] });
        let env = ImageEnv::new(flat, 1.0, 0.0);
        for d in [Vec3::X, -Vec3::X, Vec3::Z, -Vec3::Z, Vec3::new(0.1, 0.99, 0.0), Vec3::new(0.0, -0.99, 0.1)] {
            assert!(env.pdf(d.normalize()) > 0.0, "{d}");
        }
        let mut rows = [0u32; 4];
        for k in 0..1000u64 {
            let (d, pdf, le) = env.sample((unit(hash(&[k, 13])), unit(hash(&[k, 14])))).unwrap();
            assert!(pdf > 0.0 && (le - Vec3::splat(0.5)).length() < 1e-6);
            rows[((env.uv::<f32>(d.into()).1 * 4.0) as usize).min(3)] += 1;
        }
        assert!(rows.iter().all(|&n| n > 100), "{rows:?}");
    }

    #[test]
    fn columns_wrap_as_rem_euclid() {
        for w in [1usize, 2, 7, 1024] {
            for i in -3 * w as i64 - 2..3 * w as i64 + 2 {
                assert_eq!(wrap_column(i, w), i.rem_euclid(w as i64) as usize, "{i} in {w}");
            }
        }
    }

    #[test]
    fn mapping_follows_mitsuba() {
        // The centre column looks along +z, a quarter from the left along +x, the top row up.
        let (w, h) = (8u32, 5u32);
        let mut texels = vec![0.0; (w * h * 3) as usize];
        let set = |t: &mut Vec<f32>, i: u32, j: u32, v: f32| t[(3 * (j * w + i)) as usize] = v;
        set(&mut texels, 3, 2, 1.0); // column 3 is centred at u = 3.5/8 (φ just below π)
        set(&mut texels, 4, 2, 1.0);
        set(&mut texels, 1, 2, 2.0);
        set(&mut texels, 2, 2, 2.0);
        for i in 0..w {
            set(&mut texels, i, 0, 3.0);
        }
        let env = ImageEnv::new(Arc::new(EnvMap { width: w, height: h, texels }), 1.0, 0.0);
        assert!((env.le(Vec3::Z).x - 1.0).abs() < 1e-5);
        assert!((env.le(Vec3::X).x - 2.0).abs() < 1e-5);
        assert!((env.le(Vec3::Y).x - 3.0).abs() < 1e-5);
        // Rotating by +90° turns the map's +z to world +x.
        let rot = ImageEnv::new(env.map.clone(), 1.0, std::f32::consts::FRAC_PI_2);
        assert!((rot.le(Vec3::X).x - 1.0).abs() < 1e-5);
    }

    #[test]
    fn pdf_integrates_to_one_and_matches_sampling() {
        let env = ImageEnv::new(test_map(), 1.0, 0.7);
        // ∫ pdf dω over the sphere, by a fine midpoint rule in (cos θ, φ).
        let (nt, np) = (400, 800);
        let mut total = 0.0f64;
        for a in 0..nt {
            let z = -1.0 + 2.0 * (a as f64 + 0.5) / nt as f64;
            let r = (1.0 - z * z).sqrt();
            for b in 0..np {
                let phi = 2.0 * std::f64::consts::PI * (b as f64 + 0.5) / np as f64;
                let d = Vec3::new((r * phi.cos()) as f32, z as f32, (r * phi.sin()) as f32);
                total += env.pdf(d) as f64;
            }
        }
        total *= 4.0 * std::f64::consts::PI / (nt * np) as f64;
        assert!((total - 1.0).abs() < 0.01, "∫pdf = {total}");
        for k in 0..2000u64 {
            let u = (unit(hash(&[k, 1])), unit(hash(&[k, 2])));
            let Some((d, pdf, le)) = env.sample(u) else { continue };
            let p = env.pdf(d);
            assert!((p - pdf).abs() <= 2e-3 * pdf.max(1.0), "sample {k}: {pdf} vs pdf() {p}");
            assert!(env.le(d).max_element() > 0.0 || pdf == 0.0);
            // The radiance from the sampled (u, v) is the lookup along the direction.
            let (le2, pdf2) = env.le_pdf(d);
            assert!((le - le2).length() <= 1e-3 * le.length().max(1e-3), "sample {k}: {le} vs {le2}");
            assert_eq!(pdf2, p);
        }
    }

    /// Chi-square goodness of fit of `sample` against `pdf` (pbrt's and Mitsuba's method).
    /// The histogram's bins are quarters of the distribution's cells in (u, v), where the
    /// density in uv is constant, so each bin's expected count is exact: pdf(d) at the bin's
    /// centre times the Jacobian 2π² sin θ times the bin's area.
    #[test]
    fn sampling_matches_pdf_chi_square() {
        let env = ImageEnv::new(test_map(), 1.0, -1.2);
        let (w, h) = (env.map.width as usize, env.map.height as usize);
        let (bu, bv) = (2 * w, 2 * (h - 1));
        // Bins start where the cells do: half a texel into the columns.
        let bin_of = |u: f32, v: f32| {
            let mut x = u * w as f32 - 0.5;
            if x < 0.0 {
                x += w as f32;
            }
            let i = ((x * 2.0) as usize).min(bu - 1);
            let j = ((v * (h - 1) as f32 * 2.0) as usize).min(bv - 1);
            j * bu + i
        };
        let n = 1_000_000u64;
        let mut observed = vec![0f64; bu * bv];
        for k in 0..n {
            let Some((d, _, _)) = env.sample((unit(hash(&[k, 5])), unit(hash(&[k, 6])))) else { continue };
            let (u, v) = env.uv::<f32>(d.into());
            observed[bin_of(u, v)] += 1.0;
        }
        let mut expected = vec![0f64; bu * bv];
        for j in 0..bv {
            for i in 0..bu {
                let mut u = ((i as f32 + 0.5) / 2.0 + 0.5) / w as f32;
                if u >= 1.0 {
                    u -= 1.0;
                }
                let v = (j as f32 + 0.5) / 2.0 / (h - 1) as f32;
                let (st, ct) = (PI * v).sin_cos();
                let (sp, cp) = (2.0 * PI * u).sin_cos();
                let d = env.to_world * Vec3::new(st * sp, ct, -st * cp);
                let pdf_uv = env.pdf(d) as f64 * 2.0 * (PI as f64).powi(2) * st as f64;
                expected[j * bu + i] = pdf_uv / (bu * bv) as f64 * n as f64;
            }
        }
        let p = crate::render::stats::chi2_p_value(&observed, &expected);
        eprintln!("environment map: chi-square p-value {p:.3}");
        assert!(p > 0.01, "p-value {p:.3e}: sampling disagrees with the pdf");
    }

    #[test]
    fn mean_radiance_is_the_spherical_mean() {
        let env = ImageEnv::new(test_map(), 2.0, 0.3);
        let n = 200_000u64;
        let mut s = 0.0f64;
        for k in 0..n {
            let d = crate::render::light::uniform_sphere((unit(hash(&[k, 3])), unit(hash(&[k, 4]))));
            let l = env.le(d.into());
            s += ((l.x + l.y + l.z) / 3.0) as f64;
        }
        let mc = s / n as f64;
        assert!((mc - env.mean_radiance()).abs() < 0.03 * mc, "{mc} vs {}", env.mean_radiance());
    }
}
