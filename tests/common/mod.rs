//! Helpers shared by the integration tests: running the real binary, golden comparisons.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use bake::compare;
use bake::render::film::Image;

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `bake` with arguments in `dir`.
pub fn bake(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bake")).args(args).current_dir(dir).output().expect("run bake")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Golden metric (see golden/README.md): a pixel fails when a channel of the 8-bit sRGB
/// images differs by more than 0.016; the test fails when more than 1 % of pixels fail.
pub const GOLDEN_THRESHOLD: f32 = 0.016;
pub const GOLDEN_FAIL_FRACTION: f64 = 0.01;

/// Compares a rendered PNG against `golden/<name>.png`. With `BAKE_BLESS=1` a golden that
/// fails (or is missing) is replaced by the render; one within the tolerance is left as it
/// is, so re-blessing does not churn last-bit noise into git. On failure the actual image
/// and a diff (|a-b| x 16) are written under `target/golden-failures/` and their paths are
/// printed.
pub fn check_golden(name: &str, actual_png: &Path) {
    let golden = repo().join("golden").join(format!("{name}.png"));
    let bless = std::env::var("BAKE_BLESS").is_ok_and(|v| v == "1");
    if !golden.is_file() {
        assert!(bless, "missing golden image {}; run BAKE_BLESS=1 cargo test to create it", golden.display());
        std::fs::copy(actual_png, &golden).expect("bless golden image");
        eprintln!("blessed new {}", golden.display());
        return;
    }
    let a = bake::output::read_png(actual_png).expect("read actual");
    let g = bake::output::read_png(&golden).expect("read golden");
    let d = compare::diff(&a, &g, GOLDEN_THRESHOLD);
    let ok = matches!(&d, Ok(d) if d.failing_fraction <= GOLDEN_FAIL_FRACTION);
    if ok {
        return;
    }
    if bless {
        std::fs::copy(actual_png, &golden).expect("bless golden image");
        eprintln!("blessed {} (it differed: {d:?})", golden.display());
        return;
    }
    let dir = repo().join("target").join("golden-failures");
    std::fs::create_dir_all(&dir).unwrap();
    let actual_out = dir.join(format!("{name}.actual.png"));
    std::fs::copy(actual_png, &actual_out).unwrap();
    let mut msg = format!(
        "golden image {name} differs: {d:?}\n  golden: {}\n  actual: {}",
        golden.display(),
        actual_out.display()
    );
    if d.is_ok() {
        let diff_out = dir.join(format!("{name}.diff.png"));
        write_png(&compare::diff_image(&a, &g), &diff_out);
        msg.push_str(&format!("\n  diff:   {}", diff_out.display()));
    }
    panic!("{msg}\n  (if the change is intended: BAKE_BLESS=1 cargo test)");
}

pub fn write_png(img: &Image, path: &Path) {
    let disp = bake::post::display::DisplaySettings { tonemap: bake::model::ToneMap::Clamp, exposure: 0.0 };
    let bytes = bake::output::encode_png(img, 8, disp).unwrap();
    bake::output::write_atomic(path, &bytes).unwrap();
}

/// Renders frame `frame` of a scene through the library (no process).
pub fn render_scene(scene: &bake::model::Scene, frame: i64) -> Image {
    let settings = bake::render::Settings::new(&scene.render, &scene.output);
    let r = bake::render::Renderer::new(bake::eval::World::at_frame(scene, 0), settings);
    r.render(frame, &|_| {}, &std::sync::atomic::AtomicBool::new(false)).unwrap().0
}

pub fn scene_from_str(text: &str) -> bake::model::Scene {
    bake::io::load_scene_str(&repo().join("tests/scenes/inline.toml"), text).unwrap_or_else(|e| panic!("{e}"))
}

/// Arguments of a small, fast render of `scene` to the pattern `out`.
pub fn small_render_args<'a>(
    scene: &'a str,
    out: &'a str,
    frames: &'a str,
    threads: &'a str,
    resolution: &'a str,
) -> Vec<&'a str> {
    vec![scene, "--spp", "4", "--resolution", resolution, "--threads", threads, "--frames", frames, "-o", out, "-q"]
}
