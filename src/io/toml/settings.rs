//! `[output]` and `[render]`: resolution, frames, formats, path patterns; samples, depth,
//! seeds, tone mapping.

use std::path::{Path, PathBuf};

use super::doc::{Ctx, Seg};
use super::schema::*;
use crate::io::error::SceneError;
use crate::model::{ImageFormat, OutputSettings, RenderSettings};
use Seg::K;

pub(super) fn output(ctx: &Ctx, dir: &Path, o: &OutputSpec) -> Result<OutputSettings, SceneError> {
    let p = |k| [K("output"), K(k)];
    let [w, h] = o.resolution;
    if w == 0 || h == 0 {
        return Err(ctx.err(&p("resolution"), format!("expected a width and height of at least 1, found [{w}, {h}]")));
    }
    if !(o.fps.is_finite() && o.fps > 0.0) {
        return Err(ctx.err(&p("fps"), format!("expected a positive number of frames per second, found {}", o.fps)));
    }
    if o.png_depth != 8 && o.png_depth != 16 {
        return Err(ctx.err(&p("png_depth"), format!("expected 8 or 16, found {}", o.png_depth)));
    }
    crate::output::pattern::check(&o.path).map_err(|e| ctx.err(&p("path"), e))?;
    let formats = match &o.formats {
        Some(list) if list.is_empty() => {
            return Err(ctx.err(&p("formats"), "expected at least one of \"png\", \"exr\""));
        }
        Some(list) => {
            let mut v: Vec<ImageFormat> = list.iter().map(|&f| f.into()).collect();
            v.dedup();
            v
        }
        None => match ImageFormat::from_path(&o.path) {
            Some(f) => vec![f],
            None => {
                return Err(
                    ctx.err(&p("path"), "expected a path ending in .png or .exr, or an explicit `formats` list")
                );
            }
        },
    };
    let frames = crate::frames::parse(&o.frames, 1).map_err(|e| ctx.err(&p("frames"), e))?;
    let pattern = normalize_lexically(&dir.join(&o.path)).to_string_lossy().into_owned();
    let corners = match &o.corners {
        Some(c) => {
            crate::output::pattern::check(c).map_err(|e| ctx.err(&p("corners"), e))?;
            Some(normalize_lexically(&dir.join(c)).to_string_lossy().into_owned())
        }
        None => None,
    };
    Ok(OutputSettings {
        pattern,
        formats,
        width: w,
        height: h,
        frames,
        corners,
        fps: o.fps,
        png_depth: o.png_depth,
        exr_precision: o.exr_precision.into(),
        aovs: {
            let mut a: Vec<crate::model::Aov> = Vec::new();
            for s in &o.aovs {
                if !a.contains(&(*s).into()) {
                    a.push((*s).into());
                }
            }
            a
        },
    })
}

/// Removes `.` and `dir/..` pairs without touching the file system (the folder may not exist yet).
fn normalize_lexically(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.components().next_back(), Some(Component::Normal(_))) => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

pub(super) fn render(ctx: &Ctx, r: &RenderSpec) -> Result<RenderSettings, SceneError> {
    let p = |k| [K("render"), K(k)];
    if r.spp < 1 || r.spp > u32::MAX as i64 {
        return Err(ctx.err(&p("spp"), format!("expected a number of samples per pixel >= 1, found {}", r.spp)));
    }
    let max_depth = match r.max_depth {
        -1 => None,
        d if (1..=1_000_000).contains(&d) => Some(d as u32),
        d => {
            return Err(ctx.err(
                &p("max_depth"),
                format!("expected -1 (no limit) or a depth >= 1 (path segments including the camera ray), found {d}"),
            ));
        }
    };
    if r.rr_depth < 1 || r.rr_depth > 1_000_000 {
        return Err(ctx.err(&p("rr_depth"), format!("expected a depth >= 1, found {}", r.rr_depth)));
    }
    ctx.finite(&p("exposure"), &[r.exposure])?;
    if !(0.0..=1.0).contains(&r.shutter) {
        return Err(ctx.err(
            &p("shutter"),
            format!("expected a fraction of the frame interval in [0, 1] (0 = no motion blur), found {}", r.shutter),
        ));
    }
    if !(1..=64).contains(&r.motion_steps) {
        return Err(ctx.err(
            &p("motion_steps"),
            format!("expected a number of motion segments in 1..=64, found {}", r.motion_steps),
        ));
    }
    let curve = &r.shutter_curve;
    if !curve.is_empty() {
        ctx.finite(&p("shutter_curve"), curve)?;
        if curve.len() < 2 || curve.iter().any(|&v| v < 0.0) || curve.iter().all(|&v| v == 0.0) {
            return Err(ctx.err(
                &p("shutter_curve"),
                format!(
                    "expected 2 or more weights >= 0, not all 0 (how far open the shutter is at evenly spaced points), found {curve:?}"
                ),
            ));
        }
    }
    ctx.finite(&p("adaptive_threshold"), &[r.adaptive_threshold])?;
    // An absolute error is in units of radiance, which has no upper bound.
    let absolute = r.adaptive_metric == AdaptiveMetricSpec::Absolute;
    if r.adaptive_threshold < 0.0 || (!absolute && r.adaptive_threshold > 1.0) {
        let range = if absolute {
            "a radiance >= 0 (0 = off)"
        } else {
            "a noise threshold in [0, 1] (0 = off; Cycles' typical values 0.1 to 0.001)"
        };
        return Err(ctx.err(&p("adaptive_threshold"), format!("expected {range}, found {}", r.adaptive_threshold)));
    }
    let m = r.adaptive_min_spp;
    if m != 0 && (m < 4 || m > r.spp || (m as u64).count_ones() != 1) {
        return Err(ctx.err(
            &p("adaptive_min_spp"),
            format!("expected 0 (automatic) or a power of two in 4..=spp ({}), found {m}", r.spp),
        ));
    }
    let lanes = match r.lanes {
        None => crate::model::Lanes::Auto,
        Some(1) => crate::model::Lanes::One,
        Some(8) => crate::model::Lanes::Eight,
        Some(n) => {
            return Err(ctx.err(
                &p("lanes"),
                format!("expected 1 or 8 (paths traced together; leave it out for 8 where the CPU can), found {n}"),
            ));
        }
    };
    Ok(RenderSettings {
        spp: r.spp as u32,
        max_depth,
        rr_depth: r.rr_depth as u32,
        seed: r.seed,
        tonemap: r.tonemap.into(),
        exposure: r.exposure as f32,
        light_sampling: r.light_sampling.into(),
        light_strategy: r.light_strategy.into(),
        sampler: r.sampler.into(),
        shutter: r.shutter as f32,
        shutter_position: r.shutter_position.into(),
        motion_steps: r.motion_steps as u32,
        shutter_curve: curve.iter().map(|&v| v as f32).collect(),
        adaptive_threshold: r.adaptive_threshold as f32,
        adaptive_min_spp: m as u32,
        adaptive_metric: r.adaptive_metric.into(),
        simd: r.simd.into(),
        lanes,
        packets: r.packets,
        instances: r.instances.into(),
    })
}
