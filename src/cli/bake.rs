//! `bake SCENE`: the bake itself, or with `--dry-run` / `--no-render` the animation only
//! (printed, or exported as transforms and deformed meshes).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::args::BakeArgs;
use super::error::{Error, usage};
use super::job::{parse_times, resolve, with_threads};
use crate::bake::{self, BakeOptions};
use crate::model::Scene;
use crate::output::transforms::{FrameRecord, TransformsExport};

/// One evaluation of an export: the number that fills `{frame}` and the scene time.
struct Sample {
    number: i64,
    time: f64,
}

pub(super) fn run(args: BakeArgs) -> Result<(), Error> {
    let path = args.scene.clone().ok_or_else(|| usage("no scene file given (bake SCENE.toml --frames 0..120)"))?;
    let (s, mut frames) = resolve(&path, &args.job)?;
    if let Some(sh) = &args.shard {
        let (k, n) = crate::farm::parse_shard(sh).map_err(|e| usage(e.to_string()))?;
        frames = crate::farm::shard(&frames, k, n);
    }
    let samples: Vec<Sample> = match &args.times {
        Some(list) => {
            if !args.no_render {
                return Err(usage("--times evaluates at arbitrary times: add --no-render"));
            }
            if args.job.frames.is_some() {
                return Err(usage("give --frames or --times, not both"));
            }
            parse_times(list)?.into_iter().enumerate().map(|(i, time)| Sample { number: i as i64, time }).collect()
        }
        None => frames.iter().map(|&f| Sample { number: f, time: s.frame_time(f) }).collect(),
    };
    if args.no_render
        && args.export_geometry.is_none()
        && args.export_transforms.is_none()
        && args.export_cameras.is_none()
    {
        return Err(usage("--no-render needs --export-geometry, --export-transforms or --export-cameras"));
    }
    if let Some(pat) = &args.export_geometry {
        crate::output::geometry::check_pattern(pat, s.objects.len(), samples.len())
            .map_err(|e| usage(format!("--export-geometry {e}")))?;
    }
    let renders = !args.no_render && !args.dry_run;
    // A bake writes the meshes from the evaluation it renders; without one they are
    // evaluated here.
    if let (Some(pat), false) = (&args.export_geometry, renders) {
        let t0 = std::time::Instant::now();
        let mut files = 0;
        for smp in &samples {
            let pose = crate::eval::pose(&s, smp.time);
            let deformed = crate::eval::world::deform_all(&s, &pose);
            files += crate::output::geometry::write_sample(&s.objects, &deformed, pat, smp.number)?.len();
        }
        if !args.quiet {
            eprintln!(
                "wrote {files} mesh files ({} meshes x {} samples) in {:.2} s",
                s.objects.len(),
                samples.len(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    if let Some(out) = &args.export_transforms {
        let export = transforms(&s, &frames);
        let json = serde_json::to_vec_pretty(&export).expect("JSON of numbers and names");
        crate::output::write_atomic(out, &json)?;
        if !args.quiet {
            eprintln!("wrote transforms of {} frames to {}", frames.len(), out.display());
        }
    }
    if let Some(out) = &args.export_cameras {
        use crate::output::cameras::{CameraFrame, CamerasExport, conventions};
        let (w, h) = (s.output.width, s.output.height);
        // With --times, one entry per time ({frame} = its index), as for geometry.
        let cams: Vec<CameraFrame> = samples
            .iter()
            .map(|smp| CameraFrame::new(smp.number, smp.time, &crate::eval::pose(&s, smp.time).camera, w, h))
            .collect();
        let cams_len = cams.len();
        let export = CamerasExport { conventions: conventions(), width: w, height: h, fps: s.output.fps, frames: cams };
        let json = serde_json::to_vec_pretty(&export).expect("JSON of numbers");
        crate::output::write_atomic(out, &json)?;
        if !args.quiet {
            eprintln!("wrote cameras of {} samples to {}", cams_len, out.display());
        }
    }
    if args.no_render {
        return Ok(());
    }
    if args.dry_run {
        dry_run(&s, &frames);
        return Ok(());
    }
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        // A second Ctrl-C while the first is being honoured ends the process at once.
        let _ = ctrlc::set_handler(move || {
            if c.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    }
    let opts = BakeOptions {
        frames,
        skip_existing: args.job.skip_existing,
        quiet: args.quiet,
        cancel,
        export_geometry: args.export_geometry.clone(),
    };
    let summary = with_threads(args.job.overrides.threads, || bake::run(&s, &opts))??;
    let secs = summary.elapsed.as_secs_f64();
    if !args.quiet {
        eprintln!(
            "baked {} frame{} ({} skipped as existing) in {:.2} s, {:.2} Msamples/s; {} file{} written{}",
            summary.rendered,
            if summary.rendered == 1 { "" } else { "s" },
            summary.skipped,
            secs,
            summary.samples as f64 / secs.max(1e-9) / 1e6,
            summary.written.len(),
            if summary.written.len() == 1 { "" } else { "s" },
            summary.written.last().map(|p| format!(", last: {}", p.display())).unwrap_or_default()
        );
        if summary.meshes_written > 0 {
            eprintln!("wrote {} mesh files", summary.meshes_written);
        }
        if summary.invalid_samples > 0 {
            eprintln!("warning: {} samples had NaN/infinite radiance and were dropped", summary.invalid_samples);
        }
    }
    if summary.cancelled {
        return Err(Error::Interrupted(format!(
            "{} frames finished before the interrupt; re-run with --skip-existing to resume",
            summary.rendered
        )));
    }
    Ok(())
}

/// The camera and every node's world transform at each frame.
fn transforms(s: &Scene, frames: &[i64]) -> TransformsExport {
    let records = frames
        .iter()
        .map(|&f| FrameRecord::new(f, &crate::eval::pose(s, s.frame_time(f)), &s.animation.nodes))
        .collect();
    TransformsExport { fps: s.output.fps, frames: records }
}

/// Prints per frame the camera, every node's world transform and each IK chain's outcome.
fn dry_run(s: &Scene, frames: &[i64]) {
    for &f in frames {
        let (pose, ik) = crate::eval::pose::pose_and_ik(s, s.frame_time(f));
        let rec = FrameRecord::new(f, &pose, &s.animation.nodes);
        let c = &rec.camera;
        let v = |a: [f64; 3]| format!("({:.4}, {:.4}, {:.4})", a[0], a[1], a[2]);
        println!(
            "frame {} t={:.4}s camera pos {} forward {} up {} vfov {:.3}",
            rec.frame,
            rec.time,
            v(c.position),
            v(c.forward),
            v(c.up),
            c.vfov_deg
        );
        for (name, n) in &rec.nodes {
            let m = glam::DMat4::from_cols_array(&n.world);
            let (sc, r, t) = m.to_scale_rotation_translation();
            println!(
                "  node {name}: translation {} rotation [w,x,y,z] ({:.4}, {:.4}, {:.4}, {:.4}) scale {}",
                v(t.to_array()),
                r.w,
                r.x,
                r.y,
                r.z,
                v(sc.to_array())
            );
        }
        for (chain, rep) in s.ik.iter().zip(&ik) {
            println!(
                "  ik {}: {} iterations, end effector {:.3e} from the target",
                chain.name, rep.iterations, rep.error
            );
        }
    }
}
