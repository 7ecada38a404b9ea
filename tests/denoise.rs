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
    let mut s = 0f64;
    for (a, b) in x.pixels.iter().zip(&r.pixels) {
        for c in 0..3 {
            let (a, b) = (a[c] as f64, b[c] as f64);
            s += (a - b).powi(2) / (b * b + 0.01);
        }
    }
    s / (3 * x.pixels.len()) as f64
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
