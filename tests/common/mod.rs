//! Helpers shared by the integration tests: running the real binary, golden comparisons.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use bake::compare;
use bake::render::film::{Frame, Image};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `bake` with arguments in `dir`.
pub fn bake(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bake")).args(args).current_dir(dir).output().expect("run bake")
}

/// Whether the width-8 path loop can run in this test run: a CPU with AVX2 and FMA, and no
/// `BAKE_SIMD=portable` (CI's second pass, which the binaries inherit). Prints why not.
pub fn lanes8_run_here() -> bool {
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    let avx2 = false;
    if !avx2 {
        eprintln!("skipped: this CPU has no AVX2 with FMA, so the width-8 path loop cannot run here");
        return false;
    }
    if std::env::var("BAKE_SIMD").is_ok_and(|v| v == "portable") {
        eprintln!("skipped: BAKE_SIMD=portable, so the width-8 path loop cannot run in this pass");
        return false;
    }
    true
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

/// The path loop's widths this run tests: 1, and 8 where `lanes8_run_here`.
pub fn widths() -> Vec<bake::model::Lanes> {
    if std::env::var("BAKE_SIMD").is_ok_and(|v| v == "portable") {
        bake::render::cap_simd(bake::model::SimdChoice::Portable);
    }
    let mut w = vec![bake::model::Lanes::One];
    if lanes8_run_here() {
        w.push(bake::model::Lanes::Eight);
    }
    w
}

/// A frame's bits: the image, the guides and every layer's values.
fn frame_bits(f: &Frame) -> Vec<u32> {
    let img = |i: &Image| i.pixels.iter().flat_map(|p| p.to_array()).map(f32::to_bits).collect::<Vec<_>>();
    let mut v = img(&f.image);
    for g in [&f.albedo, &f.normal].into_iter().flatten() {
        v.extend(img(g));
    }
    for l in &f.layers {
        for (_, c) in &l.channels {
            v.extend(c.iter().map(|x| x.to_bits()));
        }
    }
    v
}

/// Renders frame `frame` of `world` with `settings` (and `layers`) through the library, at
/// every width of `widths()`: the frames must be the same bits (the first is returned).
pub fn render_frame_at_every_width(
    world: &bake::eval::World,
    settings: bake::render::Settings,
    layers: &[bake::model::Aov],
    frame: i64,
) -> Frame {
    let mut first: Option<Frame> = None;
    for lanes in widths() {
        let s = bake::render::Settings { lanes, ..settings };
        let r = bake::render::Renderer::new(world.clone(), s).with_layers(layers);
        let f = r.render_frame(frame, true, &|_| {}, &std::sync::atomic::AtomicBool::new(false)).unwrap();
        match &first {
            None => first = Some(f),
            Some(a) => assert!(frame_bits(a) == frame_bits(&f), "{lanes:?} renders other bits than 1 lane"),
        }
    }
    first.expect("a width")
}

/// Renders frame `frame` of a scene through the library (no process), at every width (the
/// same bits), on the portable SIMD paths under `BAKE_SIMD=portable` (as the binary would).
pub fn render_scene(scene: &bake::model::Scene, frame: i64) -> Image {
    let settings = bake::render::Settings::new(&scene.render, &scene.output);
    render_frame_at_every_width(&bake::eval::World::at_frame(scene, frame), settings, &[], frame).image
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
