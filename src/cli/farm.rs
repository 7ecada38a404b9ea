//! `bake farm`: Slurm job arrays of shards (written, submitted, waited for) and the list of
//! frames still missing.

use std::path::Path;

use super::args::{FarmCommand, RotationInterpolationArg, SimdArg};
use super::error::{Error, usage};
use super::job::resolve;
use crate::bake;
use crate::output::OutputError;

pub(super) fn run(f: FarmCommand, simd: Option<SimdArg>) -> Result<(), Error> {
    match f {
        FarmCommand::Status { job } => {
            let (s, frames) = resolve(&job.scene, &job.job)?;
            let missing: Vec<i64> = frames
                .iter()
                .copied()
                .filter(|&fr| !bake::frame_files(&s, fr).iter().all(|(_, p)| p.is_file()))
                .collect();
            if missing.is_empty() {
                println!("all {} frames present", frames.len());
            } else {
                println!(
                    "{} of {} frames missing: {}",
                    missing.len(),
                    frames.len(),
                    crate::farm::format_frames(&missing)
                );
            }
            Ok(())
        }
        FarmCommand::Slurm { job, tasks, partition, sbatch_args, script, logs, submit, wait } => {
            if tasks == 0 {
                return Err(usage("--tasks must be at least 1"));
            }
            if wait && !submit {
                return Err(usage("--wait goes with --submit"));
            }
            // Validate everything here, before anything reaches the cluster.
            let (_, frames) = resolve(&job.scene, &job.job)?;
            let cwd =
                std::env::current_dir().map_err(|e| Error::System(format!("cannot read the current folder: {e}")))?;
            let abs = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { cwd.join(p) };
            let exe =
                std::env::current_exe().map_err(|e| Error::System(format!("cannot find the bake executable: {e}")))?;
            let mut a: Vec<String> = vec![exe.display().to_string(), abs(&job.scene).display().to_string()];
            a.push("--frames".into());
            a.push(crate::farm::format_frames(&frames));
            let o = &job.job.overrides;
            if let Some(v) = o.spp {
                a.extend(["--spp".into(), v.to_string()]);
            }
            if let Some((w, h)) = o.resolution {
                a.extend(["--resolution".into(), format!("{w}x{h}")]);
            }
            if let Some(v) = o.seed {
                a.extend(["--seed".into(), v.to_string()]);
            }
            if let Some(v) = o.threads {
                a.extend(["--threads".into(), v.to_string()]);
            }
            if let Some(v) = simd {
                a.extend(["--simd".into(), v.name().into()]);
            }
            if let Some(v) = &o.engine.lanes {
                a.extend(["--lanes".into(), v.clone()]);
            }
            if let Some(v) = &o.engine.packets {
                a.extend(["--packets".into(), v.clone()]);
            }
            if let Some(v) = &o.engine.instances {
                a.extend(["--instances".into(), v.clone()]);
            }
            if let Some(out) = &job.job.output {
                a.extend(["--output".into(), abs(Path::new(out)).display().to_string()]);
            }
            if job.job.skip_existing {
                a.push("--skip-existing".into());
            }
            if job.job.no_limits {
                a.push("--no-limits".into());
            }
            if let Some(v) = &job.job.animation {
                a.extend(["--animation".into(), v.clone()]);
            }
            if let Some(v) = job.job.rotation_interpolation {
                let v = if v == RotationInterpolationArg::Nlerp { "nlerp" } else { "slerp" };
                a.extend(["--rotation-interpolation".into(), v.into()]);
            }
            a.push("--quiet".into());
            let logs = abs(&logs);
            std::fs::create_dir_all(&logs).map_err(|source| OutputError::CreateDir { path: logs.clone(), source })?;
            let stem =
                job.scene.file_stem().map(|x| x.to_string_lossy().into_owned()).unwrap_or_else(|| "scene".into());
            let name = format!("bake-{stem}");
            let text = crate::farm::slurm_script(&crate::farm::SlurmJob {
                name: &name,
                tasks,
                partition: partition.as_deref(),
                extra_sbatch: &sbatch_args,
                log_dir: &logs.display().to_string(),
                workdir: &cwd.display().to_string(),
                bake_args: a,
            });
            let script = script.map(|p| abs(&p)).unwrap_or_else(|| logs.join(format!("{name}.sbatch")));
            crate::output::write_atomic(&script, text.as_bytes())?;
            eprintln!("wrote {} ({} frames in {tasks} shards)", script.display(), frames.len());
            if !submit {
                println!("{}", script.display());
                return Ok(());
            }
            let mut cmd = std::process::Command::new("sbatch");
            cmd.arg("--parsable");
            if wait {
                cmd.arg("--wait");
            }
            cmd.arg(&script);
            let t0 = std::time::Instant::now();
            let out = cmd.output().map_err(|e| {
                Error::System(format!("cannot run sbatch (is Slurm installed and SLURM_CONF set?): {e}"))
            })?;
            let stdout = String::from_utf8_lossy(&out.stdout);
            let job_id = stdout.lines().next().unwrap_or("").split(';').next().unwrap_or("").trim().to_string();
            if !job_id.is_empty() {
                println!("{job_id}");
            }
            if !out.status.success() {
                let why = String::from_utf8_lossy(&out.stderr);
                let what = if wait && !job_id.is_empty() {
                    format!("job {job_id}: at least one array task failed (logs in {})", logs.display())
                } else {
                    "sbatch failed".to_string()
                };
                return Err(Error::System(format!("{what}: {}", why.trim())));
            }
            if wait {
                eprintln!("job {job_id}: all {tasks} tasks finished in {:.1} s", t0.elapsed().as_secs_f64());
            }
            Ok(())
        }
    }
}
