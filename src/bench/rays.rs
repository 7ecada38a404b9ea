//! The ray benchmark of `docs/bench-rays.md`: a BVH over the bunny (or the bunny
//! subdivided to 1.1M triangles), 1024² primary rays from a pinhole camera and 1024²
//! incoherent rays between random points, generated exactly as the Embree peer script does.

use std::collections::HashMap;
use std::time::Instant;

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;

use super::{splitmix, unit_f64};
use crate::model::TriMesh;
use crate::render::accel::{BuildQuality, Bvh, Layout};

/// Splits every triangle 1-to-4 at its edge midpoints, sharing midpoints between neighbours.
pub fn subdivide(mesh: &TriMesh) -> TriMesh {
    let mut positions = mesh.positions.clone();
    let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
    let mut indices = Vec::with_capacity(mesh.indices.len() * 4);
    let mut m = |a: u32, b: u32, positions: &mut Vec<Vec3>| -> u32 {
        *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
            positions.push((positions[a as usize] + positions[b as usize]) * 0.5);
            positions.len() as u32 - 1
        })
    };
    for &[a, b, c] in &mesh.indices {
        let ab = m(a, b, &mut positions);
        let bc = m(b, c, &mut positions);
        let ca = m(c, a, &mut positions);
        indices.extend_from_slice(&[[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    TriMesh { positions, normals: None, indices }
}

/// Rays as (origin, direction).
pub type Rays = Vec<(Vec3, Vec3)>;

/// A renderer's camera rays (bake's own set, not the Embree procedure's): the primary rays'
/// camera at 256 x 256 pixels, 8 rays a pixel at jittered points in it (SplitMix64 outputs
/// 16 i .. 16 i + 15 of pixel i), a pixel's rays one after another.
pub fn make_pixel_rays(bmin: Vec3, bmax: Vec3, seed: u64) -> Rays {
    let (lo, hi) = (bmin.as_dvec3(), bmax.as_dvec3());
    let c = (lo + hi) * 0.5;
    let d = (hi - lo).length();
    let n = 256usize;
    let eye = c + DVec3::new(0.0, 0.0, 1.5 * d);
    let f = DVec3::new(0.0, 0.0, -1.0);
    let r = f.cross(DVec3::Y);
    let u = r.cross(f);
    let tan = 20f64.to_radians().tan();
    let mut rays = Vec::with_capacity(n * n * 8);
    for (i, (py, px)) in (0..n).flat_map(|py| (0..n).map(move |px| (py, px))).enumerate() {
        for k in 0..8u64 {
            let jx = unit_f64(splitmix(seed, 16 * i as u64 + 2 * k));
            let jy = unit_f64(splitmix(seed, 16 * i as u64 + 2 * k + 1));
            let sx = (2.0 * (px as f64 + jx) / n as f64 - 1.0) * tan;
            let sy = (1.0 - 2.0 * (py as f64 + jy) / n as f64) * tan;
            rays.push((eye.as_vec3(), (f + sx * r + sy * u).normalize().as_vec3()));
        }
    }
    rays
}

/// The two ray sets of the procedure (primary, incoherent), in f32.
pub fn make_rays(bmin: Vec3, bmax: Vec3, seed: u64) -> (Rays, Rays) {
    let (lo, hi) = (bmin.as_dvec3(), bmax.as_dvec3());
    let c = (lo + hi) * 0.5;
    let d = (hi - lo).length();
    let (w, h) = (1024usize, 1024usize);
    let eye = c + DVec3::new(0.0, 0.0, 1.5 * d);
    let f = DVec3::new(0.0, 0.0, -1.0);
    let r = f.cross(DVec3::Y);
    let u = r.cross(f);
    let tan = 20f64.to_radians().tan();
    let aspect = w as f64 / h as f64;
    let mut primary = Vec::with_capacity(w * h);
    for py in 0..h {
        for px in 0..w {
            let sx = (2.0 * (px as f64 + 0.5) / w as f64 - 1.0) * tan * aspect;
            let sy = (1.0 - 2.0 * (py as f64 + 0.5) / h as f64) * tan;
            primary.push((eye.as_vec3(), (f + sx * r + sy * u).normalize().as_vec3()));
        }
    }
    let n = w * h;
    let incoherent = (0..n as u64)
        .map(|i| {
            let uu: Vec<f64> = (0..5).map(|j| unit_f64(splitmix(seed, 5 * i + j))).collect();
            let zc = 1.0 - 2.0 * uu[0];
            let phi = 2.0 * std::f64::consts::PI * uu[1];
            let rc = (1.0 - zc * zc).max(0.0).sqrt();
            let origin = c + d * DVec3::new(rc * phi.cos(), rc * phi.sin(), zc);
            let target = lo + DVec3::new(uu[2], uu[3], uu[4]) * (hi - lo);
            (origin.as_vec3(), (target - origin).normalize().as_vec3())
        })
        .collect();
    (primary, incoherent)
}

#[derive(Debug, Serialize)]
pub struct RaysReport {
    pub mesh: String,
    pub triangles: usize,
    pub threads: usize,
    /// The obvhs build preset (`fast`, ...).
    pub build: &'static str,
    /// The tree layout (`bvh8`, `cwbvh`, `bvh2`).
    pub layout: &'static str,
    pub build_s: f64,
    pub primary_mrays_s: f64,
    pub incoherent_mrays_s: f64,
    pub primary_hits: u64,
    pub incoherent_hits: u64,
    pub primary_t_sum: f64,
    pub incoherent_t_sum: f64,
    /// The same rays traced 8 at a time (`Bvh::intersect8`, 8 consecutive rays a packet: 8
    /// pixels of a row, or 8 unrelated incoherent rays), with their hits and sums of t.
    pub primary_packet_mrays_s: f64,
    pub incoherent_packet_mrays_s: f64,
    pub primary_packet_hits: u64,
    pub incoherent_packet_hits: u64,
    pub primary_packet_t_sum: f64,
    pub incoherent_packet_t_sum: f64,
    /// A renderer's camera rays (`make_pixel_rays`), one at a time and a pixel's 8 as a packet.
    pub pixel_mrays_s: f64,
    pub pixel_packet_mrays_s: f64,
    pub pixel_hits: u64,
    pub pixel_packet_hits: u64,
    /// The SIMD level the traversal kernels ran at (`avx512`, `avx2`, `portable`).
    pub simd: &'static str,
}

fn trace_all(bvh: &Bvh, rays: &[(Vec3, Vec3)]) -> (u64, f64) {
    rays.par_chunks(4096)
        .map(|chunk| {
            let mut hits = 0u64;
            let mut tsum = 0.0f64;
            for &(o, d) in chunk {
                if let Some(h) = bvh.intersect(o, d, 1e37) {
                    hits += 1;
                    tsum += h.t as f64;
                }
            }
            (hits, tsum)
        })
        .reduce(|| (0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
}

fn trace_packets(bvh: &Bvh, rays: &[(Vec3, Vec3)]) -> (u64, f64) {
    rays.par_chunks(4096)
        .map(|chunk| {
            let mut hits = 0u64;
            let mut tsum = 0.0f64;
            for p in chunk.chunks(8) {
                // A short last packet repeats its first ray; only its own rays count.
                let o = std::array::from_fn(|r| p[r.min(p.len() - 1)].0);
                let d = std::array::from_fn(|r| p[r.min(p.len() - 1)].1);
                for h in bvh.intersect8(&o, &d, 1e37).iter().take(p.len()).flatten() {
                    hits += 1;
                    tsum += h.t as f64;
                }
            }
            (hits, tsum)
        })
        .reduce(|| (0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
}

/// Runs the ray procedure on the current rayon pool; `label` names the mesh in the report.
pub fn run(
    mesh: &TriMesh,
    label: &str,
    subdivisions: u32,
    reps: u32,
    seed: u64,
    build: BuildQuality,
    layout: Layout,
) -> RaysReport {
    let mut mesh = mesh.clone();
    for _ in 0..subdivisions {
        mesh = subdivide(&mesh);
    }
    let tris: Vec<[Vec3; 3]> = mesh.indices.iter().map(|t| t.map(|i| mesh.positions[i as usize])).collect();
    let (bmin, bmax) = mesh
        .positions
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let (primary, incoherent) = make_rays(bmin, bmax, seed);
    let pixel = make_pixel_rays(bmin, bmax, seed);

    let t0 = Instant::now();
    let bvh = Bvh::build_with(&tris, build.params(), layout);
    let build_s = t0.elapsed().as_secs_f64();

    let mut best = [f64::INFINITY; 6];
    let mut counts = [(0u64, 0.0f64); 6];
    for _ in 0..reps.max(1) {
        let sets = [&primary, &incoherent, &primary, &incoherent, &pixel, &pixel];
        for (k, set) in sets.into_iter().enumerate() {
            let t = Instant::now();
            counts[k] = if k == 2 || k == 3 || k == 5 { trace_packets(&bvh, set) } else { trace_all(&bvh, set) };
            best[k] = best[k].min(t.elapsed().as_secs_f64());
        }
    }
    RaysReport {
        mesh: label.to_string()
            + &if subdivisions > 0 { format!(" (subdivided x{subdivisions})") } else { String::new() },
        triangles: tris.len(),
        threads: rayon::current_num_threads(),
        build: build.name(),
        layout: layout.name(),
        build_s,
        primary_mrays_s: primary.len() as f64 / best[0] / 1e6,
        incoherent_mrays_s: incoherent.len() as f64 / best[1] / 1e6,
        primary_hits: counts[0].0,
        incoherent_hits: counts[1].0,
        primary_t_sum: counts[0].1,
        incoherent_t_sum: counts[1].1,
        primary_packet_mrays_s: primary.len() as f64 / best[2] / 1e6,
        incoherent_packet_mrays_s: incoherent.len() as f64 / best[3] / 1e6,
        primary_packet_hits: counts[2].0,
        incoherent_packet_hits: counts[3].0,
        primary_packet_t_sum: counts[2].1,
        incoherent_packet_t_sum: counts[3].1,
        pixel_mrays_s: pixel.len() as f64 / best[4] / 1e6,
        pixel_packet_mrays_s: pixel.len() as f64 / best[5] / 1e6,
        pixel_hits: counts[4].0,
        pixel_packet_hits: counts[5].0,
        simd: crate::simd::level().name(),
    }
}

impl std::fmt::Display for RaysReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(f, "mesh {} ({} triangles), {} thread(s), kernels {}", r.mesh, r.triangles, r.threads, r.simd)?;
        writeln!(f, "  BVH build ({}, {}): {:.3} s", r.layout, r.build, r.build_s)?;
        writeln!(
            f,
            "  primary:    {:7.2} Mrays/s  {} hits  sum t {:.2}",
            r.primary_mrays_s, r.primary_hits, r.primary_t_sum
        )?;
        writeln!(
            f,
            "  incoherent: {:7.2} Mrays/s  {} hits  sum t {:.2}",
            r.incoherent_mrays_s, r.incoherent_hits, r.incoherent_t_sum
        )?;
        writeln!(
            f,
            "  8-ray packets, primary:    {:7.2} Mrays/s  {} hits  sum t {:.2}",
            r.primary_packet_mrays_s, r.primary_packet_hits, r.primary_packet_t_sum
        )?;
        writeln!(
            f,
            "  8-ray packets, incoherent: {:7.2} Mrays/s  {} hits  sum t {:.2}",
            r.incoherent_packet_mrays_s, r.incoherent_packet_hits, r.incoherent_packet_t_sum
        )?;
        write!(
            f,
            "  camera rays, 8 a pixel (bake's set): one at a time {:.2} Mrays/s, a pixel's as a packet {:.2} Mrays/s ({} / {} hits)",
            r.pixel_mrays_s, r.pixel_packet_mrays_s, r.pixel_hits, r.pixel_packet_hits
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_match_the_published_first_rays() {
        let bmin = Vec3::new(-0.09469, 0.032987, -0.061874);
        let bmax = Vec3::new(0.061009, 0.187321, 0.0588);
        let (p, i) = make_rays(bmin, bmax, 1);
        assert!((p[0].1 - Vec3::new(-0.323366, 0.323366, -0.889308)).abs().max_element() < 1e-5, "{:?}", p[0]);
        assert!((p[0].0 - Vec3::new(-0.0168405, 0.110154, 0.373833)).abs().max_element() < 1e-5);
        assert!((i[0].0 - Vec3::new(-0.023413, -0.137778, -0.034851)).abs().max_element() < 1e-5, "{:?}", i[0]);
        assert!((i[0].1 - Vec3::new(0.314933, 0.943312, 0.104789)).abs().max_element() < 1e-5);
    }

    #[test]
    fn subdivision_shares_midpoints() {
        let m = TriMesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::ONE],
            normals: None,
            indices: vec![[0, 1, 2], [1, 3, 2]],
        };
        let s = subdivide(&m);
        assert_eq!(s.indices.len(), 8);
        assert_eq!(s.positions.len(), 4 + 5); // 5 distinct edges
    }
}
