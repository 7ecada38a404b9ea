//! Animation benchmark: evaluation only (tracks, forward kinematics) of a synthetic rig.

use std::time::Instant;

use glam::DVec3;
use serde::Serialize;

use super::{splitmix, unit_f64};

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
        node.translation_track = Some(Track::new(tk, Extrapolation::Loop).expect("increasing key times"));
        node.scale_track = Some(Track::new(sk, Extrapolation::PingPong).expect("increasing key times"));
        node.rotation_track = Some(RotationTrack::new(rk, mode, Extrapolation::Loop).expect("unit keys"));
        nodes.push(node);
    }
    crate::anim::Animation { nodes, ..Default::default() }
}

/// Evaluates `frames` frames at 24 fps of the synthetic rig (evaluation only), single thread.
pub fn run(nodes: usize, frames: usize) -> AnimReport {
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

impl std::fmt::Display for AnimReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(
            f,
            "{} nodes ({} tracks, {} keys each, FK over a 4-ary tree), {} frames in {:.3} s",
            r.nodes, r.tracks, r.keys_per_track, r.frames, r.seconds
        )?;
        write!(f, "  {:.0} frames/s, {:.2} M node evaluations/s (1 thread)", r.frames_per_s, r.node_evals_per_s / 1e6)
    }
}
