//! A job: the scene (a scene file, or a `.glb` with the default scene around it), placed
//! (`align_to` registrations run), with the command line's overrides applied, checked
//! against the safety limits, and its frame list resolved.

use std::path::Path;

use super::args::{JobArgs, RenderOverrides, RotationInterpolationArg};
use super::error::{Error, usage};
use super::limits;
use crate::model::{ImageFormat, Scene};

/// A scene file, or a .glb/.gltf with the default scene around it; its `align_to` objects
/// placed; import warnings and placements printed.
pub(super) fn load(path: &Path) -> Result<Scene, Error> {
    load_with_clip(path, None)
}

fn load_with_clip(path: &Path, animation: Option<&str>) -> Result<Scene, Error> {
    let mut s = if crate::io::is_gltf(path) || crate::io::usd::is_usd(path) {
        let d = if crate::io::is_gltf(path) {
            crate::io::default_scene::for_gltf(path, animation)?
        } else {
            crate::io::default_scene::for_usd(path)?
        };
        let mut s = d.scene;
        if let Some(f) = d.framing {
            s.animation.camera = crate::eval::framing::frame_bounds(&s, f.start, f.end, f.vfov_deg, f.direction);
        }
        s
    } else {
        crate::io::load_scene(path)?
    };
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    for p in crate::align::place::place_objects(&mut s)? {
        eprintln!("{p}");
    }
    Ok(s)
}

/// A scene file, or a .glb/.gltf baked with the default scene; then the glTF options.
pub(super) fn load_job(path: &Path, job: &JobArgs) -> Result<Scene, Error> {
    let mode = job.rotation_interpolation.map(|r| match r {
        RotationInterpolationArg::Slerp => crate::anim::RotationMode::Slerp,
        RotationInterpolationArg::Nlerp => crate::anim::RotationMode::Nlerp,
    });
    if job.animation.is_some() && !crate::io::is_gltf(path) {
        return Err(usage(
            "--animation chooses the clip of a .glb/.gltf given in place of a scene; in a scene file set `animation` in [[gltf]]",
        ));
    }
    let mut s = load_with_clip(path, job.animation.as_deref())?;
    if let Some(mode) = mode {
        s.set_imported_rotation_mode(mode);
    }
    Ok(s)
}

pub(super) fn apply_overrides(scene: &mut Scene, o: &RenderOverrides) -> Result<(), Error> {
    if let Some(spp) = o.spp {
        if spp == 0 {
            return Err(usage("--spp must be at least 1"));
        }
        scene.render.spp = spp;
    }
    if let Some((w, h)) = o.resolution {
        scene.output.width = w;
        scene.output.height = h;
    }
    if let Some(seed) = o.seed {
        scene.render.seed = seed;
    }
    let e = &o.engine;
    if let Some(v) = &e.lanes {
        scene.render.lanes = if v == "1" { crate::model::Lanes::One } else { crate::model::Lanes::Eight };
    }
    if let Some(v) = &e.packets {
        scene.render.packets = v == "on";
    }
    if let Some(v) = &e.instances {
        use crate::model::InstanceMode;
        scene.render.instances = match v.as_str() {
            "always" => InstanceMode::Always,
            "never" => InstanceMode::Never,
            _ => InstanceMode::Auto,
        };
    }
    engine(scene)
}

/// Lowers the process's SIMD level to the scene's `simd` (the command line's `--simd` set it
/// before), and refuses 8 lanes where the CPU (or that cap) has no AVX2.
pub(super) fn engine(scene: &Scene) -> Result<(), Error> {
    crate::render::lower_simd(scene.render.simd);
    crate::render::check_lanes(scene.render.lanes).map_err(usage)
}

/// Runs `f` on a rayon pool with `threads` workers (all cores when `None`).
pub(super) fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, Error> {
    match threads {
        None => Ok(f()),
        Some(0) => Err(usage("--threads must be at least 1")),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| Error::System(format!("cannot start {n} threads: {e}")))?;
            Ok(pool.install(f))
        }
    }
}

/// Loads a scene, applies the command line's overrides and output pattern, checks the
/// safety limits, and resolves the frame list.
pub(super) fn resolve(path: &Path, job: &JobArgs) -> Result<(Scene, Vec<i64>), Error> {
    let (overrides, output, frames, step, no_limits) =
        (&job.overrides, job.output.as_ref(), job.frames.as_ref(), job.step, job.no_limits);
    let mut s = load_job(path, job)?;
    apply_overrides(&mut s, overrides)?;
    if let Some(out) = output {
        crate::output::pattern::check(out).map_err(|e| usage(format!("--output: {e}")))?;
        let fmt = ImageFormat::from_path(out)
            .ok_or_else(|| usage(format!("--output \"{out}\": expected a path ending in .png or .exr")))?;
        s.output.pattern = out.clone();
        s.output.formats = vec![fmt];
    }
    if !no_limits {
        limits::check(&s).map_err(|e| usage(e.to_string()))?;
    }
    let frames = match frames {
        Some(f) => crate::frames::parse(f, step).map_err(|e| usage(format!("--frames: {e}")))?,
        None if step == 0 => return Err(usage("--step must be at least 1")),
        None => s.output.frames.iter().copied().step_by(step as usize).collect(),
    };
    Ok((s, frames))
}

/// `0,0.25,1.5`: finite seconds.
pub(super) fn parse_times(list: &str) -> Result<Vec<f64>, Error> {
    let mut out = Vec::new();
    for part in list.split(',') {
        let t: f64 =
            part.trim().parse().map_err(|_| usage(format!("--times: \"{part}\" is not a number of seconds")))?;
        if !t.is_finite() {
            return Err(usage(format!("--times: {t} is not finite")));
        }
        out.push(t);
    }
    if out.len() as u64 > crate::frames::MAX_FRAMES {
        return Err(usage(format!("--times: more than {} times", crate::frames::MAX_FRAMES)));
    }
    Ok(out)
}
