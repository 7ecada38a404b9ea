//! Skinning benchmark: linear blend and dual-quaternion skinning throughput on a synthetic
//! mesh, and the per-frame cost of a skinned scene split into evaluate / skin / BVH /
//! render / PNG (the refit path the bake takes beside a rebuild per frame).

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use super::{BenchError, splitmix};
use crate::eval::World;
use crate::eval::world::deform_all;
use crate::model::Scene;
use crate::post::display::DisplaySettings;
use crate::render::accel::{BuildQuality, Bvh, Layout};
use crate::render::{self, Renderer};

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
) -> (Vec<Vec3>, Vec<Vec3>, crate::model::rig::Influences, Vec<glam::Mat4>) {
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
    (pos, nrm, crate::model::rig::Influences { per_vertex: per, joints: js, weights: ws }, mats)
}

/// LBS and DQS rates on `vertices` synthetic vertices, and `scene`'s per-frame split over
/// frames 0..`frames` when a scene is given.
pub fn run(vertices: usize, scene: Option<&Scene>, frames: usize) -> Result<SkinReport, BenchError> {
    use crate::rig::skin::{DualQuat, dual_quaternion, lbs};
    let joints = 64;
    let (pos, nrm, infl, mats) = synthetic_skin(vertices, joints, 4);
    let dqs: Vec<DualQuat> = mats.iter().map(|m| DualQuat::from_mat4(*m)).collect();
    let (mut op, mut on) = (vec![Vec3::ZERO; vertices], vec![Vec3::ZERO; vertices]);
    let mut rate = |threads: usize, dual: bool| -> Result<f64, BenchError> {
        let pool = super::pool(threads)?;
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
        Some(s) => Some(skin_scene(s, frames)?),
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
fn skin_scene(scene: &Scene, frames: usize) -> Result<SkinScene, BenchError> {
    let mut s = scene.clone();
    (s.output.width, s.output.height, s.render.spp, s.render.max_depth) = (320, 240, 16, Some(5));
    let settings = render::Settings::new(&s.render, &s.output);
    let cancel = AtomicBool::new(false);
    let display = DisplaySettings { tonemap: s.render.tonemap, exposure: s.render.exposure };
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let (mut ev, mut sk, mut bv, mut re, mut png, mut refit, mut re2) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut refit_tree: Option<Bvh> = None;
    let mut triangles = 0;
    for f in 0..frames as i64 {
        let t = Instant::now();
        let pose = crate::eval::pose(&s, s.frame_time(f));
        ev += ms(t);
        let t = Instant::now();
        let world = World::from_pose(&s, &pose, &deform_all(&s, &pose));
        sk += ms(t);
        let tris = world.triangle_positions();
        triangles = tris.len();
        let t = Instant::now();
        let bvh = Bvh::build(&tris, BuildQuality::default().params());
        bv += ms(t);
        let r = Renderer::with_accel(world.clone(), settings, bvh);
        let t = Instant::now();
        let frame = r.render_frame(f, false, &|_| {}, &cancel).ok_or(BenchError::Cancelled)?;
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
            return Err(BenchError::TriangleCountChanged(f));
        }
        refit += ms(t);
        let r2 = Renderer::with_accel(world, settings, refit_tree.take().expect("built above"));
        let t = Instant::now();
        r2.render_frame(f, false, &|_| {}, &cancel).ok_or(BenchError::Cancelled)?;
        re2 += ms(t);
        refit_tree = Some(r2.into_accel());
    }
    let n = frames as f64;
    Ok(SkinScene {
        scene: scene.source.display().to_string(),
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

impl std::fmt::Display for SkinReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(
            f,
            "skinning {} vertices, {} joints, {} influences, positions + normals:",
            r.vertices, r.joints, r.influences
        )?;
        write!(
            f,
            "  LBS {:.1} M vertices/s on 1 thread, {:.1} M/s on 2; DQS {:.1} / {:.1} M/s",
            r.lbs_mverts_per_s_1_thread,
            r.lbs_mverts_per_s_2_threads,
            r.dqs_mverts_per_s_1_thread,
            r.dqs_mverts_per_s_2_threads
        )?;
        if let Some(sc) = &r.scene {
            write!(
                f,
                "\n{} ({} triangles), {}x{} {} spp, frames 0..{}, ms per frame:",
                sc.scene, sc.triangles, sc.width, sc.height, sc.spp, sc.frames
            )?;
            write!(
                f,
                "\n  evaluate {:.3}  skin {:.3}  BVH rebuild {:.3}  render {:.1}  PNG {:.2}  total {:.1}",
                sc.evaluate_ms, sc.skin_ms, sc.bvh_rebuild_ms, sc.render_ms, sc.png_encode_ms, sc.total_ms
            )?;
            write!(
                f,
                "\n  bake's path: refit {:.3} + render {:.1} (vs rebuild {:.3} + render {:.1})",
                sc.refit_ms, sc.render_with_refit_ms, sc.bvh_rebuild_ms, sc.render_ms
            )?;
        }
        Ok(())
    }
}
