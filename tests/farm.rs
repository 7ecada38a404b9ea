//! Render farms and faults, with the real binary: shards, the Slurm job array on a real
//! cluster (ignored by a plain `cargo test`; `.ci/run` starts a cluster and runs it), Ctrl-C,
//! SIGKILL at random points with resume, and the safety limits.

mod common;
use common::*;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn flythrough() -> String {
    repo().join("scenes/flythrough/flythrough.toml").display().to_string()
}

/// Files of a folder (name → bytes), ignoring sub-folders.
fn files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Default::default() };
    rd.flatten()
        .filter(|e| e.path().is_file())
        .filter_map(|e| Some((e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).ok()?)))
        .collect()
}

const OPTS: [&str; 4] = ["--spp", "2", "--resolution", "32x18"];

#[test]
fn shards_together_write_the_files_of_one_local_bake() {
    let dir = tempfile::tempdir().unwrap();
    let s = flythrough();
    let mut local = vec![s.as_str(), "--frames", "0..10", "-o", "local/f_{frame:03}.png", "-q"];
    local.extend(OPTS);
    assert!(bake(dir.path(), &local).status.success());
    for k in 0..3 {
        let shard = format!("{k}/3");
        let mut a =
            vec![s.as_str(), "--frames", "0..10", "--shard", shard.as_str(), "-o", "sharded/f_{frame:03}.png", "-q"];
        a.extend(OPTS);
        let o = bake(dir.path(), &a);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(files(&dir.path().join("local")), files(&dir.path().join("sharded")));
    assert_eq!(files(&dir.path().join("local")).len(), 10);
    // A shard resubmitted with --skip-existing renders nothing more.
    let mut again =
        vec![s.as_str(), "--frames", "0..10", "--shard", "1/3", "--skip-existing", "-o", "sharded/f_{frame:03}.png"];
    again.extend(OPTS);
    let o = bake(dir.path(), &again);
    assert!(stderr(&o).contains("baked 0 frames (3 skipped"), "{}", stderr(&o));
    let o = bake(dir.path(), &[s.as_str(), "--shard", "3/3"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn farm_status_lists_missing_frames_and_slurm_script_is_complete() {
    let dir = tempfile::tempdir().unwrap();
    let s = flythrough();
    let mut a = vec![s.as_str(), "--frames", "0..3", "-o", "o/f_{frame}.png", "-q"];
    a.extend(OPTS);
    assert!(bake(dir.path(), &a).status.success());
    let o = bake(dir.path(), &["farm", "status", &s, "--frames", "0..8", "-o", "o/f_{frame}.png"]);
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "5 of 8 frames missing: 3..8");
    let o = bake(
        dir.path(),
        &[
            "farm",
            "slurm",
            &s,
            "--frames",
            "0..8",
            "--tasks",
            "4",
            "--partition",
            "gpu",
            "--sbatch-arg=--time=00:10:00",
            "--spp",
            "2",
            "-o",
            "o/f_{frame}.png",
            "--skip-existing",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let script = std::fs::read_to_string(String::from_utf8_lossy(&o.stdout).trim()).unwrap();
    for want in [
        "#SBATCH --array=0-3",
        "#SBATCH --partition=gpu",
        "#SBATCH --time=00:10:00",
        "%x-%A_%a.out",
        "--shard \"$SLURM_ARRAY_TASK_ID/4\"",
        "--frames 0..8",
        "--spp 2",
        "--skip-existing",
        "--quiet",
    ] {
        assert!(script.contains(want), "missing {want} in:\n{script}");
    }
    assert!(
        script.contains(&format!("{}/o/f_{{frame}}.png", dir.path().canonicalize().unwrap().display()))
            || script.contains("/o/f_{frame}.png"),
        "{script}"
    );
}

fn slurm_available() -> Result<(), String> {
    if std::env::var("SLURM_CONF").is_err() {
        return Err("SLURM_CONF is not set (start a cluster: eval \"$(bash .ci/slurm/local-cluster.sh start)\")".into());
    }
    match Command::new("sinfo").arg("-h").output() {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(format!("sinfo failed: {}", String::from_utf8_lossy(&o.stderr))),
        Err(e) => Err(format!("no sinfo: {e}")),
    }
}

#[test]
#[ignore = "needs a running Slurm cluster: .ci/run starts one and runs this with --ignored"]
fn slurm_array_bake_equals_local_bake() {
    if let Err(why) = slurm_available() {
        panic!("Slurm is not usable: {why}");
    }
    // Job output must be on a path the (local) node sees: a temp dir on this machine.
    let dir = tempfile::tempdir().unwrap();
    let s = flythrough();
    let opts = ["--spp", "4", "--resolution", "64x36"];
    let t0 = Instant::now();
    let mut local = vec![s.as_str(), "--frames", "0..12", "-o", "local/f_{frame:03}.png", "-q"];
    local.extend(opts);
    assert!(bake(dir.path(), &local).status.success());
    let local_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let mut farm = vec![
        "farm",
        "slurm",
        s.as_str(),
        "--frames",
        "0..12",
        "--tasks",
        "4",
        "--threads",
        "1",
        "-o",
        "farm/f_{frame:03}.png",
        "--submit",
        "--wait",
    ];
    farm.extend(opts);
    let o = bake(dir.path(), &farm);
    let farm_s = t1.elapsed().as_secs_f64();
    assert!(o.status.success(), "farm bake failed: {}\n{}", stderr(&o), String::from_utf8_lossy(&o.stdout));
    let job: String = String::from_utf8_lossy(&o.stdout).trim().to_string();
    assert!(job.chars().all(|c| c.is_ascii_digit()) && !job.is_empty(), "job id {job:?}");
    let (a, b) = (files(&dir.path().join("local")), files(&dir.path().join("farm")));
    assert_eq!(a.len(), 12);
    assert_eq!(a, b, "sharded Slurm bake differs from the local bake");
    // One log per array task, named by task id.
    let logs: Vec<String> = std::fs::read_dir(dir.path().join("farm-logs"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    for t in 0..4 {
        assert!(logs.iter().any(|l| l.ends_with(&format!("_{t}.out"))), "no log of task {t}: {logs:?}");
    }
    eprintln!(
        "Slurm 4-task array: {farm_s:.2} s (submit to end) vs local bake {local_s:.2} s, 12 frames, identical bytes"
    );
}

fn no_temp_files(dir: &Path) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            assert!(!n.ends_with(".tmp"), "leftover temporary file {n}");
        }
    }
}

fn spawn_bake(dir: &Path, args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_bake"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for_file(p: &Path, timeout: Duration) {
    let t = Instant::now();
    while !p.exists() {
        assert!(t.elapsed() < timeout, "{} never appeared", p.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn ctrl_c_stops_cleanly_with_exit_130() {
    let dir = tempfile::tempdir().unwrap();
    let s = flythrough();
    let child = spawn_bake(
        dir.path(),
        &[&s, "--frames", "0..48", "--spp", "8", "--resolution", "96x54", "-o", "o/f_{frame:03}.png"],
    );
    wait_for_file(&dir.path().join("o/f_001.png"), Duration::from_secs(60));
    let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted") && err.contains("--skip-existing"), "{err}");
    let done = files(&dir.path().join("o"));
    assert!(done.len() < 48, "the interrupt came too late to test anything");
    for (name, bytes) in &done {
        image::load_from_memory(bytes).unwrap_or_else(|e| panic!("{name} is not a whole PNG: {e}"));
    }
    no_temp_files(&dir.path().join("o"));
}

#[test]
fn sigkill_at_random_points_never_leaves_a_partial_frame_and_resume_completes() {
    let dir = tempfile::tempdir().unwrap();
    let s = flythrough();
    let args = |out: &'static str| -> Vec<String> {
        [s.as_str(), "--frames", "0..12", "--spp", "2", "--resolution", "48x27", "-o", out, "-q"]
            .iter()
            .map(|x| x.to_string())
            .collect()
    };
    let reference = args("ref/f_{frame:03}.exr");
    assert!(bake(dir.path(), &reference.iter().map(String::as_str).collect::<Vec<_>>()).status.success());
    let reference = files(&dir.path().join("ref"));
    let mut a = args("run/f_{frame:03}.exr");
    a.push("--skip-existing".into());
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    for run in 0..12u64 {
        // Pseudo-random kill times over the bake's span (fixed, so failures reproduce).
        let delay = Duration::from_millis(20 + bake::render::sampler::hash(&[run]) % 400);
        let mut child = spawn_bake(dir.path(), &a);
        std::thread::sleep(delay);
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        // Every frame under its final name is complete and correct.
        for (name, bytes) in files(&dir.path().join("run")).iter().filter(|(n, _)| !n.starts_with('.')) {
            assert_eq!(Some(bytes), reference.get(name), "run {run}: {name} is partial or wrong");
        }
    }
    let o = bake(dir.path(), &a);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(files(&dir.path().join("run")), reference, "resume did not complete the sequence");
    no_temp_files(&dir.path().join("run"));
}

#[test]
fn absurd_requests_are_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let s = flythrough();
    for (args, want) in [
        (vec!["--resolution", "1000000x1000000"], "output.resolution 1000000x1000000"),
        (vec!["--spp", "1000000000"], "render.spp 1000000000 is over the limit"),
    ] {
        let mut a = vec![s.as_str(), "--frames", "0"];
        a.extend(args);
        let t = Instant::now();
        let o = bake(dir.path(), &a);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(want) && stderr(&o).contains("--no-limits"), "{}", stderr(&o));
        assert!(t.elapsed() < Duration::from_secs(20));
    }
    // In the scene file too.
    let text = std::fs::read_to_string(&s)
        .unwrap()
        .replace("spp = 24", "spp = 1000000000")
        .replace("\"../assets/", &format!("\"{}/scenes/assets/", repo().display()));
    std::fs::write(dir.path().join("big.toml"), text).unwrap();
    let o = bake(dir.path(), &["big.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("render.spp"), "{}", stderr(&o));
}
