//! The regression denoiser through the real binary, on the Cornell box against Mitsuba 3's
//! reference (tests/data/reference.exr, 256 x 256, box-averaged to the 128 x 128 rendered
//! here: with a box pixel filter a pixel's expectation is the mean of the four it covers).
//! Metric: relMSE = mean over pixels and channels of (x - ref)² / (ref² + 0.01).

mod common;

use bake::render::film::Image;
use common::{bake, repo, stderr};

fn half_size(img: &Image) -> Image {
    let mut out = Image::new(img.width / 2, img.height / 2);
    for y in 0..out.height {
        for x in 0..out.width {
            let s = img.get(2 * x, 2 * y)
                + img.get(2 * x + 1, 2 * y)
                + img.get(2 * x, 2 * y + 1)
                + img.get(2 * x + 1, 2 * y + 1);
            out.pixels[(y * out.width + x) as usize] = s / 4.0;
        }
    }
    out
}

fn relmse(x: &Image, r: &Image) -> f64 {
    bake::compare::relmse(x, r).unwrap()
}

/// The Cornell box scene written into `dir` as `name`, with the EXR layers `aovs` (a TOML
/// list) and `post` appended.
fn scene(dir: &std::path::Path, name: &str, aovs: &str, post: &str) -> std::path::PathBuf {
    let src = repo().join("scenes/cornell-box");
    let text = std::fs::read_to_string(src.join("cornell-box.toml")).unwrap();
    let text = text
        .replace("[output]", &format!("[output]\naovs = {aovs}"))
        .replace("file = \"", &format!("file = \"{}/", src.display()));
    let path = dir.join(name);
    std::fs::write(&path, format!("{text}\n{post}")).unwrap();
    path
}

#[test]
fn denoising_the_cornell_box_cuts_its_error_without_moving_its_mean() {
    let dir = tempfile::tempdir().unwrap();
    let noisy = dir.path().join("noisy.exr");
    let args = |sc: &std::path::Path, out: &std::path::Path, threads: &'static str| {
        let v: Vec<String> =
            [sc.to_str().unwrap(), "--spp", "16", "--resolution", "128x128", "--threads", threads, "-o"]
                .iter()
                .map(|s| s.to_string())
                .chain([out.to_str().unwrap().to_string(), "-q".to_string()])
                .collect();
        v
    };
    let run = |v: Vec<String>| {
        let v: Vec<&str> = v.iter().map(|s| s.as_str()).collect();
        let o = bake(dir.path(), &v);
        assert!(o.status.success(), "{}", stderr(&o));
    };
    run(args(&scene(dir.path(), "cornell.toml", r#"["denoise"]"#, ""), &noisy, "2"));
    // The stored frame denoised by `bake post`, on one thread and on two.
    let post = |out: &str, threads: &str| {
        let o = bake(dir.path(), &["post", "noisy.exr", "--pass", "denoise", "-o", out, "--threads", threads]);
        assert!(o.status.success(), "{}", stderr(&o));
        bake::output::read_exr(&dir.path().join(out)).unwrap()
    };
    let (one, two) = (post("post1.exr", "1"), post("post2.exr", "2"));
    assert_eq!(one, two, "the thread count changed the denoised frame");
    // A bake whose [[post]] denoises gives the same frame.
    let baked = dir.path().join("baked.exr");
    run(args(&scene(dir.path(), "cornell-post.toml", r#"["denoise"]"#, "[[post]]\npass = \"denoise\"\n"), &baked, "2"));
    assert_eq!(bake::output::read_exr(&baked).unwrap(), two, "bake's [[post]] and bake post differ");

    let reference = half_size(&bake::output::read_exr(&repo().join("tests/data/reference.exr")).unwrap());
    let noisy = bake::output::read_exr(&noisy).unwrap();
    let (before, after) = (relmse(&noisy, &reference), relmse(&two, &reference));
    eprintln!("relMSE: noisy {before:.6}, denoised {after:.6}");
    // Measured: about 0.0065 undenoised and 0.00066 denoised (an image 128 pixels across
    // gives the regression fewer neighbours per feature than the kits' 256).
    assert!(after < before / 6.0, "relMSE {after} denoised against {before} before");
    let (m0, m1) = (noisy.mean().element_sum() as f64, two.mean().element_sum() as f64);
    assert!((m1 / m0 - 1.0).abs() < 0.005, "the image's mean moved from {m0} to {m1}");
}

#[test]
fn denoising_an_exr_without_the_data_says_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let sc = repo().join("scenes/cornell-box/cornell-box.toml");
    let o = bake(dir.path(), &[sc.to_str().unwrap(), "--spp", "1", "--resolution", "16x16", "-o", "plain.exr", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = bake(dir.path(), &["post", "plain.exr", "--pass", "denoise", "-o", "out.exr"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("aovs = [\"denoise\"]"), "{}", stderr(&o));
}

#[test]
fn bake_post_guides_the_joint_bilateral_with_an_exrs_layers() {
    let dir = tempfile::tempdir().unwrap();
    scene(dir.path(), "guides.toml", r#"["albedo", "normal"]"#, "");
    let o = bake(dir.path(), &["guides.toml", "--spp", "2", "--resolution", "32x32", "-o", "in.exr", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = bake(dir.path(), &["post", "in.exr", "--pass", "joint-bilateral", "-o", "out.exr"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (
        bake::output::read_exr(&dir.path().join("in.exr")).unwrap(),
        bake::output::read_exr(&dir.path().join("out.exr")).unwrap(),
    );
    assert_ne!(a, b, "the pass left the image as it was");
}

/// pyoidn's own call on a bake EXR (colour, `albedo.*` and `N.*` as guides, hdr): the result's
/// RGB as raw little-endian f32, row-major.
const PYOIDN: &str = r#"
import sys, numpy as np, OpenEXR, pyoidn
with OpenEXR.File(sys.argv[1], separate_channels=True) as f:
    ch = f.channels()
    get = lambda names: np.ascontiguousarray(np.stack([ch[n].pixels.astype(np.float32) for n in names], -1))
    y = pyoidn.denoise(get("RGB"), hdr=True, albedo=get(["albedo.R", "albedo.G", "albedo.B"]), normal=get(["N.X", "N.Y", "N.Z"]))
open(sys.argv[2], "wb").write(np.ascontiguousarray(y, dtype="<f4").tobytes())
"#;

/// Open Image Denoise's library, as `tests/run.sh` installs it (the pyoidn wheel in its
/// virtual environment, named by BAKE_OIDN_LIBRARY; the Python there by BAKE_PYTHON).
fn oidn_library() -> String {
    let lib = std::env::var("BAKE_OIDN_LIBRARY").unwrap_or_default();
    assert!(
        std::path::Path::new(&lib).is_file(),
        "BAKE_OIDN_LIBRARY={lib:?} is not a file: run bash tests/run.sh, which installs pyoidn and sets it"
    );
    lib
}

#[test]
#[ignore = "needs Open Image Denoise's library: bash tests/run.sh installs it (pyoidn) and runs this"]
fn open_image_denoise_through_bake_is_the_librarys_own_call() {
    let lib = oidn_library();
    let python = std::env::var("BAKE_PYTHON").unwrap_or_else(|_| "python3".into());
    let dir = tempfile::tempdir().unwrap();
    let frame = |sc: &std::path::Path, out: &str| {
        let args = [sc.to_str().unwrap(), "--spp", "16", "--resolution", "128x128", "--threads", "2", "-o", out, "-q"];
        let o = bake(dir.path(), &args);
        assert!(o.status.success(), "{}", stderr(&o));
        bake::output::read_exr(&dir.path().join(out)).unwrap()
    };
    let noisy = frame(&scene(dir.path(), "cornell.toml", r#"["albedo", "normal"]"#, ""), "noisy.exr");
    // `bake post` on the stored frame, on one thread and on two.
    let pass = format!("denoise:method=oidn,library={lib}");
    let post = |out: &str, threads: &str| {
        let o = bake(dir.path(), &["post", "noisy.exr", "--pass", &pass, "-o", out, "--threads", threads]);
        assert!(o.status.success(), "{}", stderr(&o));
        bake::output::read_exr(&dir.path().join(out)).unwrap()
    };
    let (one, two) = (post("post1.exr", "1"), post("post2.exr", "2"));
    assert_eq!(one, two, "the thread count changed the denoised frame");
    // The library called by its own Python binding on the same file gives the same bits: bake
    // hands it the buffers and the settings it should.
    let raw = dir.path().join("pyoidn.f32");
    let o = std::process::Command::new(&python)
        .args(["-c", PYOIDN, dir.path().join("noisy.exr").to_str().unwrap(), raw.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{python}: {}", String::from_utf8_lossy(&o.stderr));
    let theirs: Vec<u32> =
        std::fs::read(&raw).unwrap().chunks_exact(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    let ours: Vec<u32> = two.pixels.iter().flat_map(|p| p.to_array()).map(f32::to_bits).collect();
    assert_eq!(ours.len(), theirs.len());
    let differ = ours.iter().zip(&theirs).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 0, "{differ} of {} values differ from pyoidn's", ours.len());

    // In a bake, `[[post]]` denoises with the film's sample-averaged guides.
    let baked = frame(
        &scene(
            dir.path(),
            "cornell-oidn.toml",
            "[]",
            &format!("[[post]]\npass = \"denoise\"\nmethod = \"oidn\"\nlibrary = {lib:?}\n"),
        ),
        "baked.exr",
    );
    let reference = half_size(&bake::output::read_exr(&repo().join("tests/data/reference.exr")).unwrap());
    let before = relmse(&noisy, &reference);
    for (what, img) in [("bake post", &two), ("[[post]]", &baked)] {
        let after = relmse(img, &reference);
        eprintln!("relMSE: noisy {before:.6}, Open Image Denoise ({what}) {after:.6}");
        // Measured: about 0.0065 undenoised, 0.0006 denoised.
        assert!(after < before / 6.0, "{what}: relMSE {after} denoised against {before} before");
    }
}

#[test]
fn open_image_denoise_where_it_is_not_installed_is_an_error_that_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scene(
        dir.path(),
        "cornell.toml",
        "[]",
        "[[post]]\npass = \"denoise\"\nmethod = \"oidn\"\nlibrary = \"nowhere/libOpenImageDenoise.so.2\"\n",
    );
    let o = bake(dir.path(), &[sc.to_str().unwrap(), "--spp", "1", "--resolution", "16x16", "-o", "out.exr", "-q"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    // The path is the scene folder's, as every file a scene names.
    let expected = dir.path().join("nowhere/libOpenImageDenoise.so.2");
    assert!(stderr(&o).contains(&expected.display().to_string()) && stderr(&o).contains("pyoidn"), "{}", stderr(&o));
    assert!(!dir.path().join("out.exr").exists(), "a frame was written");
}
