//! `bake bench <area>`: benchmark procedures that print their figures (text or `--json`).
//! Timings are for comparing ratios against peers measured in the same run; build with
//! `--release`.
//!
//! - `rays`: the ray-traversal procedure of `docs/bench-rays.md` (bunny, bunny-1m; primary
//!   and incoherent rays), identical to the Embree peer script so the numbers compare.
//! - `render`: samples/s and wall time of a scene, optionally RMSE against a reference EXR.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;

use crate::render::bvh::{BuildQuality, Bvh, Layout};
use crate::render::{RenderSettings, Renderer};
use crate::scene::{self, TriMesh};
use crate::world::World;

/// SplitMix64: the k-th output (k = 0, 1, ...) for `seed`.
fn splitmix(seed: u64, k: u64) -> u64 {
    crate::render::sampler::mix64(seed.wrapping_add((k + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)))
}

fn unit_f64(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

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
    pub build: BuildQuality,
    pub layout: Layout,
    pub build_s: f64,
    pub primary_mrays_s: f64,
    pub incoherent_mrays_s: f64,
    pub primary_hits: u64,
    pub incoherent_hits: u64,
    pub primary_t_sum: f64,
    pub incoherent_t_sum: f64,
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

/// Runs the ray procedure on the current rayon pool.
pub fn rays(
    mesh_path: &Path,
    subdivisions: u32,
    reps: u32,
    seed: u64,
    build: BuildQuality,
    layout: Layout,
) -> Result<RaysReport, String> {
    let mut mesh = scene::obj::load_obj(mesh_path, false)?;
    for _ in 0..subdivisions {
        mesh = subdivide(&mesh);
    }
    let tris: Vec<[Vec3; 3]> = mesh.indices.iter().map(|t| t.map(|i| mesh.positions[i as usize])).collect();
    let (bmin, bmax) = mesh
        .positions
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let (primary, incoherent) = make_rays(bmin, bmax, seed);

    let t0 = Instant::now();
    let bvh = Bvh::build_with(&tris, build.params(), layout);
    let build_s = t0.elapsed().as_secs_f64();

    let mut best = [f64::INFINITY; 2];
    let mut counts = [(0u64, 0.0f64); 2];
    for _ in 0..reps.max(1) {
        for (k, set) in [&primary, &incoherent].into_iter().enumerate() {
            let t = Instant::now();
            counts[k] = trace_all(&bvh, set);
            best[k] = best[k].min(t.elapsed().as_secs_f64());
        }
    }
    Ok(RaysReport {
        mesh: mesh_path.display().to_string()
            + &if subdivisions > 0 { format!(" (subdivided x{subdivisions})") } else { String::new() },
        triangles: tris.len(),
        threads: rayon::current_num_threads(),
        build,
        layout,
        build_s,
        primary_mrays_s: primary.len() as f64 / best[0] / 1e6,
        incoherent_mrays_s: incoherent.len() as f64 / best[1] / 1e6,
        primary_hits: counts[0].0,
        incoherent_hits: counts[1].0,
        primary_t_sum: counts[0].1,
        incoherent_t_sum: counts[1].1,
    })
}

/// Default bench mesh: the shipped bunny, found from the current folder or the source tree.
pub fn default_bunny() -> PathBuf {
    let rel = Path::new("scenes/assets/stanford-bunny.obj.gz");
    if rel.is_file() { rel.to_path_buf() } else { Path::new(env!("CARGO_MANIFEST_DIR")).join(rel) }
}

#[derive(Debug, Serialize)]
pub struct RenderRun {
    pub spp: u32,
    pub wall_s: f64,
    pub samples_per_s: f64,
    pub rmse: Option<f64>,
    pub mean: [f32; 3],
}

#[derive(Debug, Serialize)]
pub struct RenderReport {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub threads: usize,
    pub triangles: usize,
    pub build_s: f64,
    /// Of the first run.
    pub samples_per_s: f64,
    pub wall_s: f64,
    pub runs: Vec<RenderRun>,
}

/// Renders frame 0 of a scene at each spp; RMSE against `reference` (a linear EXR) if given.
pub fn render(
    scene: &scene::Scene,
    spps: &[u32],
    reference: Option<&Path>,
    save: Option<&Path>,
) -> Result<RenderReport, String> {
    let reference = reference.map(crate::output::read_exr).transpose()?;
    let t0 = Instant::now();
    let mut settings = RenderSettings::from_scene(scene);
    let mut renderer = Renderer::new(World::from_scene(scene), settings);
    let build_s = t0.elapsed().as_secs_f64();
    let cancel = AtomicBool::new(false);
    let mut runs = Vec::new();
    for &spp in spps {
        settings.spp = spp;
        renderer.settings = settings;
        let t = Instant::now();
        let (img, _) = renderer.render(0, &|_| {}, &cancel).ok_or("cancelled")?;
        let wall_s = t.elapsed().as_secs_f64();
        let samples = settings.width as f64 * settings.height as f64 * spp as f64;
        let rmse = reference.as_ref().map(|r| crate::compare::rmse(&img, r)).transpose()?;
        if let Some(dir) = save {
            let bytes = crate::output::encode_exr(&img, crate::scene::ExrPrecision::F32)?;
            crate::output::write_atomic(&dir.join(format!("render-{spp}spp.exr")), &bytes)?;
        }
        runs.push(RenderRun { spp, wall_s, samples_per_s: samples / wall_s, rmse, mean: img.mean().to_array() });
    }
    Ok(RenderReport {
        scene: scene.source.display().to_string(),
        width: settings.width,
        height: settings.height,
        threads: rayon::current_num_threads(),
        triangles: renderer.bvh.len(),
        build_s,
        samples_per_s: runs.first().map_or(0.0, |r| r.samples_per_s),
        wall_s: runs.first().map_or(0.0, |r| r.wall_s),
        runs,
    })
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

#[derive(Debug, Serialize)]
pub struct AnimReport {
    pub nodes: usize,
    pub tracks: usize,
    pub keys_per_track: usize,
    pub frames: usize,
    pub seconds: f64,
    pub frames_per_s: f64,
    pub node_evals_per_s: f64,
}

/// A synthetic rig: `n` nodes in a 4-ary tree, each with translation, rotation and scale
/// tracks mixing every interpolation mode (linear, bezier easing, step, cubic; slerp,
/// nlerp, squad), looping.
pub fn synthetic_animation(n: usize, keys: usize) -> crate::anim::Animation {
    use crate::anim::{Extrapolation, Interp, Key, Node, RotationMode, RotationTrack, Track};
    use glam::DQuat;
    let mut nodes = Vec::with_capacity(n);
    for i in 0..n {
        let mut node = Node::new(format!("n{i}"));
        node.parent = if i == 0 { None } else { Some((i - 1) / 4) };
        let interp = |k: usize| match (i + k) % 4 {
            0 => Interp::Linear,
            1 => Interp::Bezier([0.42, 0.0, 0.58, 1.0]),
            2 => Interp::Step,
            _ => Interp::Cubic,
        };
        let h = |k: usize, c: u64| unit_f64(splitmix(i as u64 * 1000 + k as u64, c)) - 0.5;
        let tk: Vec<Key<DVec3>> = (0..keys)
            .map(|k| Key {
                time: k as f64 * 0.5,
                value: DVec3::new(h(k, 0), h(k, 1), h(k, 2)),
                interp: interp(k),
                in_tangent: DVec3::ZERO,
                out_tangent: DVec3::X,
            })
            .collect();
        let sk: Vec<Key<DVec3>> = (0..keys)
            .map(|k| Key {
                time: k as f64 * 0.5,
                value: DVec3::splat(1.0 + 0.2 * h(k, 3)),
                interp: interp(k + 1),
                in_tangent: DVec3::ZERO,
                out_tangent: DVec3::ZERO,
            })
            .collect();
        let rk: Vec<Key<DQuat>> = (0..keys)
            .map(|k| {
                let q = DQuat::from_euler(glam::EulerRot::XYZ, h(k, 4) * 3.0, h(k, 5) * 3.0, h(k, 6) * 3.0);
                Key {
                    time: k as f64 * 0.5,
                    value: q,
                    interp: if (i + k) % 4 == 2 { Interp::Step } else { Interp::Linear },
                    in_tangent: q,
                    out_tangent: q,
                }
            })
            .collect();
        let mode = [RotationMode::Slerp, RotationMode::Nlerp, RotationMode::Squad][i % 3];
        node.translation_track = Some(Track::new(tk, Extrapolation::Loop).expect("increasing times"));
        node.scale_track = Some(Track::new(sk, Extrapolation::PingPong).expect("increasing times"));
        node.rotation_track = Some(RotationTrack::new(rk, mode, Extrapolation::Loop).expect("unit keys"));
        nodes.push(node);
    }
    crate::anim::Animation { nodes, ..Default::default() }
}

/// Evaluates `frames` frames at 24 fps of the synthetic rig (evaluation only), single thread.
pub fn anim(nodes: usize, frames: usize) -> AnimReport {
    let keys = 16;
    let a = synthetic_animation(nodes, keys);
    let t0 = Instant::now();
    let mut sink = 0.0f64;
    for f in 0..frames {
        let pose = a.evaluate(f as f64 / 24.0);
        sink += pose.node_world[nodes - 1].w_axis.x;
    }
    let seconds = t0.elapsed().as_secs_f64();
    std::hint::black_box(sink);
    AnimReport {
        nodes,
        tracks: nodes * 3,
        keys_per_track: keys,
        frames,
        seconds,
        frames_per_s: frames as f64 / seconds,
        node_evals_per_s: (frames * nodes) as f64 / seconds,
    }
}

#[derive(Debug, Serialize)]
pub struct AlignReport {
    pub kdtree_points: usize,
    pub kdtree_build_s: f64,
    pub queries: usize,
    pub nn_queries_per_s_1_thread: f64,
    pub nn_queries_per_s_2_threads: f64,
    pub bunny_source_points: usize,
    pub bunny_target_points: usize,
    pub bunny_point_to_point_s: f64,
    pub bunny_point_to_point_iterations: usize,
    pub bunny_point_to_point_rmse: f64,
    pub bunny_point_to_plane_s: f64,
    pub bunny_point_to_plane_iterations: usize,
    pub big: Option<BigIcp>,
}

#[derive(Debug, Serialize)]
pub struct BigIcp {
    pub source_points: usize,
    pub target_points: usize,
    pub point_to_point_s: f64,
    pub point_to_point_iterations: usize,
    pub point_to_point_rmse: f64,
    pub point_to_plane_s: f64,
    pub point_to_plane_iterations: usize,
}

type PointList = Vec<[f64; 3]>;

/// `n` points uniform by area on the bunny surface, and `n` queries near them.
fn surface_points(n: usize) -> Result<(PointList, PointList), String> {
    let mesh = scene::obj::load_obj(&default_bunny(), false)?;
    let tris: Vec<[DVec3; 3]> = mesh.indices.iter().map(|t| t.map(|i| mesh.positions[i as usize].as_dvec3())).collect();
    let mut cdf = Vec::with_capacity(tris.len());
    let mut acc = 0.0;
    for t in &tris {
        acc += 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
        cdf.push(acc);
    }
    let sample = |k: u64| {
        let u = |j: u64| unit_f64(splitmix(7, 4 * k + j));
        let i = cdf.partition_point(|&c| c < u(0) * acc).min(tris.len() - 1);
        let (r1, r2) = (u(1).sqrt(), u(2));
        let t = &tris[i];
        (t[0] * (1.0 - r1) + t[1] * (r1 * (1.0 - r2)) + t[2] * (r1 * r2)).to_array()
    };
    let pts: Vec<[f64; 3]> = (0..n as u64).into_par_iter().map(sample).collect();
    let queries = (0..n as u64)
        .into_par_iter()
        .map(|k| {
            let p = sample(k + n as u64);
            let j = |c: u64| (unit_f64(splitmix(11, 3 * k + c)) - 0.5) * 5e-4;
            [p[0] + j(0), p[1] + j(1), p[2] + j(2)]
        })
        .collect();
    Ok((pts, queries))
}

/// kd-tree and ICP figures. `bunny` = (source, target) .npy of the shared bunny case;
/// `big` optionally the 1M-point case written by the Open3D peer script.
pub fn align(n: usize, bunny: (&Path, &Path), big: Option<(&Path, &Path)>) -> Result<AlignReport, String> {
    use crate::align::{IcpOptions, Method, icp, kdtree::KdTree, points};
    let (pts, queries) = surface_points(n)?;
    let t0 = Instant::now();
    let tree = KdTree::build(&pts)?;
    let kdtree_build_s = t0.elapsed().as_secs_f64();
    let rate = |threads: usize| -> Result<f64, String> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
        let t = Instant::now();
        let r = pool.install(|| tree.nearest_all(&queries));
        std::hint::black_box(r);
        Ok(queries.len() as f64 / t.elapsed().as_secs_f64())
    };
    let (q1, q2) = (rate(1)?, rate(2)?);
    let run = |s: &points::PointSet,
               d: &points::PointSet,
               method: Method|
     -> Result<(f64, crate::align::IcpResult), String> {
        let t = Instant::now();
        let r = icp(s, d, &IcpOptions { method, ..Default::default() }, &|_, _| {})?;
        Ok((t.elapsed().as_secs_f64(), r))
    };
    let (bs, bt) = (points::load(bunny.0)?, points::load(bunny.1)?);
    let (p2p_s, p2p) = run(&bs, &bt, Method::PointToPoint)?;
    let (p2l_s, p2l) = run(&bs, &bt, Method::PointToPlane)?;
    let big = match big {
        None => None,
        Some((s, t)) => {
            let (s, t) = (points::load(s)?, points::load(t)?);
            let (a_s, a) = run(&s, &t, Method::PointToPoint)?;
            let (b_s, b) = run(&s, &t, Method::PointToPlane)?;
            Some(BigIcp {
                source_points: s.points.len(),
                target_points: t.points.len(),
                point_to_point_s: a_s,
                point_to_point_iterations: a.iterations,
                point_to_point_rmse: a.rmse,
                point_to_plane_s: b_s,
                point_to_plane_iterations: b.iterations,
            })
        }
    };
    Ok(AlignReport {
        kdtree_points: n,
        kdtree_build_s,
        queries: queries.len(),
        nn_queries_per_s_1_thread: q1,
        nn_queries_per_s_2_threads: q2,
        bunny_source_points: bs.points.len(),
        bunny_target_points: bt.points.len(),
        bunny_point_to_point_s: p2p_s,
        bunny_point_to_point_iterations: p2p.iterations,
        bunny_point_to_point_rmse: p2p.rmse,
        bunny_point_to_plane_s: p2l_s,
        bunny_point_to_plane_iterations: p2l.iterations,
        big,
    })
}

#[derive(Debug, Serialize)]
pub struct PostTiming {
    pub op: String,
    pub size: usize,
    pub ms_1_thread: f64,
    pub ms_2_threads: f64,
}

#[derive(Debug, Serialize)]
pub struct DenoiseRun {
    pub spp: u32,
    pub rmse_before: f64,
    pub rmse_after: f64,
    pub reduction: f64,
}

#[derive(Debug, Serialize)]
pub struct PostReport {
    pub timings: Vec<PostTiming>,
    pub denoise: Vec<DenoiseRun>,
    pub denoise_pass: String,
}

fn median_ms(f: &dyn Fn()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..5)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[2]
}

/// Filter timings on an 8-bit image (grey and RGB) at 512 and 2048 (4 x 4 tiles), 1 and 2
/// threads (median of 5 after a warm-up, like the OpenCV peer script); and the joint
/// bilateral denoiser on the Cornell box at 16 and 64 spp against `reference`.
pub fn post(
    grey: &crate::post::ImageU8,
    rgb: &crate::post::ImageU8,
    cornell: &scene::Scene,
    reference: &Path,
    pass: &str,
) -> Result<PostReport, String> {
    use crate::post::{ImageU8, features, filters, pipeline};
    let tile = |img: &ImageU8| {
        let (w, h, c) = (img.width * 4, img.height * 4, img.channels);
        let mut d = vec![0u8; w * h * c];
        for y in 0..h {
            for x in 0..w {
                let s = ((y % img.height) * img.width + x % img.width) * c;
                d[(y * w + x) * c..(y * w + x) * c + c].copy_from_slice(&img.data[s..s + c]);
            }
        }
        ImageU8 { width: w, height: h, channels: c, data: d }
    };
    let (grey4, rgb4) = (tile(grey), tile(rgb));
    let pools = [
        rayon::ThreadPoolBuilder::new().num_threads(1).build().map_err(|e| e.to_string())?,
        rayon::ThreadPoolBuilder::new().num_threads(2).build().map_err(|e| e.to_string())?,
    ];
    let mut timings = Vec::new();
    for (g, r) in [(grey, rgb), (&grey4, &rgb4)] {
        let (gf, rf) = (g.to_f32(), r.to_f32());
        type Op<'a> = (&'static str, Box<dyn Fn() + Sync + 'a>);
        let ops: Vec<Op> = vec![
            (
                "bilateral grey u8",
                Box::new(|| {
                    std::hint::black_box(filters::bilateral_u8(g, 9, 25.0, 3.0));
                }),
            ),
            (
                "bilateral grey f32",
                Box::new(|| {
                    std::hint::black_box(filters::bilateral_f32(&gf, 9, 25.0, 3.0));
                }),
            ),
            (
                "bilateral RGB u8",
                Box::new(|| {
                    std::hint::black_box(filters::bilateral_u8(r, 9, 25.0, 3.0));
                }),
            ),
            (
                "bilateral RGB f32",
                Box::new(|| {
                    std::hint::black_box(filters::bilateral_f32(&rf, 9, 25.0, 3.0));
                }),
            ),
            (
                "Gaussian grey u8",
                Box::new(|| {
                    std::hint::black_box(filters::gaussian_u8(g, 2.0));
                }),
            ),
            (
                "Gaussian grey f32",
                Box::new(|| {
                    std::hint::black_box(filters::gaussian_f32(&gf, 2.0));
                }),
            ),
            (
                "Gaussian RGB u8",
                Box::new(|| {
                    std::hint::black_box(filters::gaussian_u8(r, 2.0));
                }),
            ),
            (
                "Harris f32 + corner rule",
                Box::new(|| {
                    let h = features::harris(&gf, 3, 0.04, false);
                    std::hint::black_box(features::harris_corners(&h, gf.width, gf.height, 0.01));
                }),
            ),
            (
                "Canny u8",
                Box::new(|| {
                    std::hint::black_box(features::canny(g, 50.0, 150.0));
                }),
            ),
        ];
        for (name, op) in &ops {
            let t1 = pools[0].install(|| median_ms(op.as_ref()));
            let t2 = pools[1].install(|| median_ms(op.as_ref()));
            timings.push(PostTiming { op: name.to_string(), size: g.width, ms_1_thread: t1, ms_2_threads: t2 });
        }
    }
    let reference = crate::output::read_exr(reference)?;
    let p = pipeline::parse(pass)?;
    let mut denoise = Vec::new();
    for spp in [16u32, 64] {
        let mut settings = RenderSettings::from_scene(cornell);
        settings.spp = spp;
        let r = Renderer::new(World::from_scene(cornell), settings);
        let f = r.render_frame(0, true, &|_| {}, &AtomicBool::new(false)).ok_or("cancelled")?;
        let (a, n) = (f.albedo.as_ref().map(crate::output::to_f32), f.normal.as_ref().map(crate::output::to_f32));
        let out = pipeline::apply_linear(
            std::slice::from_ref(&p),
            &crate::output::to_f32(&f.image),
            &pipeline::Guides { albedo: a.as_ref(), normal: n.as_ref() },
        )?;
        let before = crate::compare::rmse(&f.image, &reference)?;
        let after = crate::compare::rmse(&crate::output::from_f32(&out), &reference)?;
        denoise.push(DenoiseRun { spp, rmse_before: before, rmse_after: after, reduction: 1.0 - after / before });
    }
    Ok(PostReport { timings, denoise, denoise_pass: pass.to_string() })
}

#[derive(Debug, Serialize)]
pub struct SkinReport {
    pub vertices: usize,
    pub joints: usize,
    pub influences: usize,
    /// Million vertices per second (positions + normals), best of the repetitions.
    pub lbs_mverts_per_s_1_thread: f64,
    pub lbs_mverts_per_s_2_threads: f64,
    pub dqs_mverts_per_s_1_thread: f64,
    pub dqs_mverts_per_s_2_threads: f64,
    pub scene: Option<SkinScene>,
}

/// Per-frame cost of a skinned scene, split by stage (milliseconds, means over the frames).
#[derive(Debug, Serialize)]
pub struct SkinScene {
    pub scene: String,
    pub frames: usize,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub triangles: usize,
    pub evaluate_ms: f64,
    /// Skinning, blend shapes and flattening into world triangles.
    pub skin_ms: f64,
    /// A fresh tree per frame (what `bake` did before it refitted).
    pub bvh_rebuild_ms: f64,
    pub render_ms: f64,
    pub png_encode_ms: f64,
    pub total_ms: f64,
    /// What `bake` does: one tree built at frame 0, refitted per frame, and the render time with it.
    pub refit_ms: f64,
    pub render_with_refit_ms: f64,
}

/// `n` vertices with `per` influences each on `joints` joints, and rigid joint matrices.
fn synthetic_skin(
    n: usize,
    joints: usize,
    per: usize,
) -> (Vec<Vec3>, Vec<Vec3>, crate::rig::Influences, Vec<glam::Mat4>) {
    let u = |k: u64| (splitmix(17, k) >> 11) as f32 / (1u64 << 53) as f32;
    let pos: Vec<Vec3> = (0..n).map(|i| Vec3::new(u(6 * i as u64), u(6 * i as u64 + 1), u(6 * i as u64 + 2))).collect();
    let nrm: Vec<Vec3> = (0..n)
        .map(|i| {
            Vec3::new(u(6 * i as u64 + 3) - 0.5, u(6 * i as u64 + 4) - 0.5, u(6 * i as u64 + 5) - 0.5)
                .normalize_or_zero()
        })
        .collect();
    let mut js = Vec::with_capacity(n * per);
    let mut ws = Vec::with_capacity(n * per);
    for i in 0..n {
        let mut sum = 0.0;
        let start = ws.len();
        for s in 0..per {
            let k = (i * per + s) as u64;
            js.push((splitmix(23, k) % joints as u64) as u16);
            let w = 0.05 + u(1 << 40 | k);
            ws.push(w);
            sum += w;
        }
        ws[start..].iter_mut().for_each(|w| *w /= sum);
    }
    let mats = (0..joints)
        .map(|j| {
            let a = u(1 << 50 | j as u64) * std::f32::consts::TAU;
            glam::Mat4::from_rotation_translation(
                glam::Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), a),
                Vec3::new(a, -a, 0.5 * a),
            )
        })
        .collect();
    (pos, nrm, crate::rig::Influences { per_vertex: per, joints: js, weights: ws }, mats)
}

pub fn skin(vertices: usize, scene: Option<&Path>, frames: usize) -> Result<SkinReport, String> {
    use crate::rig::skin::{DualQuat, dual_quaternion, lbs};
    let joints = 64;
    let (pos, nrm, infl, mats) = synthetic_skin(vertices, joints, 4);
    let dqs: Vec<DualQuat> = mats.iter().map(|m| DualQuat::from_mat4(*m)).collect();
    let (mut op, mut on) = (vec![Vec3::ZERO; vertices], vec![Vec3::ZERO; vertices]);
    let mut rate = |threads: usize, dual: bool| -> Result<f64, String> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t0 = Instant::now();
            pool.install(|| {
                if dual {
                    dual_quaternion(&dqs, &infl, &pos, Some(&nrm), &mut op, Some(&mut on))
                } else {
                    lbs(&mats, &infl, &pos, Some(&nrm), &mut op, Some(&mut on))
                }
            });
            best = best.min(t0.elapsed().as_secs_f64());
            std::hint::black_box(&op);
        }
        Ok(vertices as f64 / best / 1e6)
    };
    let (l1, l2, d1, d2) = (rate(1, false)?, rate(2, false)?, rate(1, true)?, rate(2, true)?);
    let scene = match scene {
        Some(p) => Some(skin_scene(p, frames)?),
        None => None,
    };
    Ok(SkinReport {
        vertices,
        joints,
        influences: 4,
        lbs_mverts_per_s_1_thread: l1,
        lbs_mverts_per_s_2_threads: l2,
        dqs_mverts_per_s_1_thread: d1,
        dqs_mverts_per_s_2_threads: d2,
        scene,
    })
}

/// Frames 0..frames of a scene at 320x240, 16 spp, max depth 5 (Cycles' setup in
/// the peers README, section 5: 4 bounces), on the current thread pool.
fn skin_scene(path: &Path, frames: usize) -> Result<SkinScene, String> {
    let glb = path.extension().is_some_and(|e| e == "glb" || e == "gltf");
    let mut s = if glb { scene::default_scene::for_gltf(path, None) } else { scene::load_scene(path) }
        .map_err(|e| e.to_string())?;
    (s.output.width, s.output.height, s.render.spp, s.render.max_depth) = (320, 240, 16, Some(5));
    let settings = RenderSettings::from_scene(&s);
    let cancel = AtomicBool::new(false);
    let display = crate::output::DisplaySettings { tonemap: s.render.tonemap, exposure: s.render.exposure };
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let (mut ev, mut sk, mut bv, mut re, mut png, mut refit, mut re2) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut refit_tree: Option<Bvh> = None;
    let mut triangles = 0;
    for f in 0..frames as i64 {
        let t = Instant::now();
        let pose = World::pose(&s, crate::world::frame_time(&s, f));
        ev += ms(t);
        let t = Instant::now();
        let world = World::from_pose(&s, &pose);
        sk += ms(t);
        let tris = world.triangle_positions();
        triangles = tris.len();
        let t = Instant::now();
        let bvh = Bvh::build(&tris, BuildQuality::default().params());
        bv += ms(t);
        let lights = crate::render::light::Lights::new(&world, settings.light_sampling);
        let r = Renderer { world: world.clone(), bvh, lights, settings };
        let t = Instant::now();
        let frame = r.render_frame(f, false, &|_| {}, &cancel).ok_or("cancelled")?;
        re += ms(t);
        let t = Instant::now();
        std::hint::black_box(crate::output::encode_png(&frame.image, 8, display)?);
        png += ms(t);
        // The bake's path: refit one tree built at frame 0 (the first frame here).
        let t = Instant::now();
        let ok = match &mut refit_tree {
            None => {
                refit_tree = Some(Bvh::build_with(&tris, BuildQuality::default().params(), Layout::Bvh8));
                true
            }
            Some(b) => b.refit(&tris),
        };
        if !ok {
            return Err(format!("frame {f}: the triangle count changed; a refit is impossible"));
        }
        refit += ms(t);
        let lights = crate::render::light::Lights::new(&world, settings.light_sampling);
        let r2 = Renderer { world, bvh: refit_tree.take().unwrap(), lights, settings };
        let t = Instant::now();
        r2.render_frame(f, false, &|_| {}, &cancel).ok_or("cancelled")?;
        re2 += ms(t);
        refit_tree = Some(r2.bvh);
    }
    let n = frames as f64;
    Ok(SkinScene {
        scene: path.display().to_string(),
        frames,
        width: 320,
        height: 240,
        spp: 16,
        triangles,
        evaluate_ms: ev / n,
        skin_ms: sk / n,
        bvh_rebuild_ms: bv / n,
        render_ms: re / n,
        png_encode_ms: png / n,
        total_ms: (ev + sk + bv + re + png) / n,
        refit_ms: refit / n,
        render_with_refit_ms: re2 / n,
    })
}
