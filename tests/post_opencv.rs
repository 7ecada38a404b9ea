//! Post passes against OpenCV 5.1's outputs on the shared test images
//! (tests/data/opencv/, conventions and tolerances in its README).

use std::io::Read;
use std::path::PathBuf;

use bake::post::{ImageF32, ImageU8, features, filters};

fn data(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opencv").join(p)
}

fn png(p: &str) -> ImageU8 {
    let img = image::open(data(p)).unwrap();
    match img.color().channel_count() {
        1 => {
            let g = img.to_luma8();
            ImageU8 { width: g.width() as usize, height: g.height() as usize, channels: 1, data: g.into_raw() }
        }
        _ => {
            let c = img.to_rgb8();
            ImageU8 { width: c.width() as usize, height: c.height() as usize, channels: 3, data: c.into_raw() }
        }
    }
}

/// A gzip-compressed float32 .npy.
fn npy_gz(p: &str) -> Vec<f32> {
    let mut bytes = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(data(p)).unwrap()).read_to_end(&mut bytes).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert!(std::str::from_utf8(&bytes[10..10 + hlen]).unwrap().contains("'<f4'"));
    bytes[10 + hlen..].chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
}

fn count_diff(a: &ImageU8, b: &ImageU8) -> (usize, u8) {
    assert_eq!((a.width, a.height, a.channels), (b.width, b.height, b.channels));
    a.data.iter().zip(&b.data).fold((0, 0), |(n, m), (x, y)| {
        let d = x.abs_diff(*y);
        (n + (d > 0) as usize, m.max(d))
    })
}

#[test]
fn gaussian_u8_is_bit_exact() {
    for (input, want) in [
        ("camera/input_grey.png", "camera/cv_gauss_grey_u8.png"),
        ("astronaut/input_grey.png", "astronaut/cv_gauss_grey_u8.png"),
        ("astronaut/input_rgb.png", "astronaut/cv_gauss_rgb_u8.png"),
    ] {
        let out = filters::gaussian_u8(&png(input), 2.0);
        assert_eq!(count_diff(&out, &png(want)), (0, 0), "{want}");
    }
}

#[test]
fn bilateral_u8_matches() {
    let out = filters::bilateral_u8(&png("camera/input_grey.png"), 9, 25.0, 3.0);
    assert_eq!(count_diff(&out, &png("camera/cv_bilateral_grey_u8.png")), (0, 0));
    // Astronaut grey: 2 of 262144 pixels land on the other side of a rounding boundary
    // (f32 summation order inside OpenCV's vectorised loop).
    let out = filters::bilateral_u8(&png("astronaut/input_grey.png"), 9, 25.0, 3.0);
    let (n, m) = count_diff(&out, &png("astronaut/cv_bilateral_grey_u8.png"));
    assert!(n <= 4 && m <= 1, "{n} pixels differ, max {m}");
    // Colour: OpenCV's own float summation order leaves a few values 1 apart (README: 17).
    let out = filters::bilateral_u8(&png("astronaut/input_rgb.png"), 9, 25.0, 3.0);
    let (n, m) = count_diff(&out, &png("astronaut/cv_bilateral_rgb_u8.png"));
    eprintln!("bilateral RGB u8: {n} of 786432 values differ, by at most {m}");
    assert!(n <= 64 && m <= 1, "{n} values differ, max {m}");
}

#[test]
fn float_filters_match() {
    let grey = png("camera/input_grey.png").to_f32();
    let g = filters::gaussian_f32(&grey, 2.0);
    let want = npy_gz("camera/cv_gauss_grey_f32.npy.gz");
    let err = g.data.iter().zip(&want).fold(0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(err < 1e-4, "Gaussian f32: {err}");
    let b = filters::bilateral_f32(&grey, 9, 25.0, 3.0);
    let want = npy_gz("camera/cv_bilateral_grey_f32.npy.gz");
    let err = b.data.iter().zip(&want).fold(0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(err < 3e-4, "bilateral f32: {err}");
}

fn corners_json(p: &str) -> Vec<[usize; 2]> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(data(p)).unwrap()).unwrap();
    v["corners"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| [c[0].as_u64().unwrap() as usize, c[1].as_u64().unwrap() as usize])
        .collect()
}

#[test]
fn harris_response_and_corners_match() {
    let grey = png("camera/input_grey.png").to_f32();
    let r = features::harris(&grey, 3, 0.04, false);
    let want = npy_gz("camera/cv_harris.npy.gz");
    let max = want.iter().copied().fold(f32::MIN, f32::max);
    let err = r.iter().zip(&want).fold(0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(err <= 1e-6 * max, "Harris: {err} vs max {max}");
    for img in ["camera", "astronaut"] {
        let grey = png(&format!("{img}/input_grey.png")).to_f32();
        let r = features::harris(&grey, 3, 0.04, false);
        let c = features::harris_corners(&r, grey.width, grey.height, 0.01);
        assert_eq!(c, corners_json(&format!("{img}/cv_harris_corners.json")), "{img}");
    }
}

#[test]
fn canny_is_bit_exact() {
    for img in ["camera", "astronaut"] {
        let e = features::canny(&png(&format!("{img}/input_grey.png")), 50.0, 150.0);
        assert_eq!(count_diff(&e, &png(&format!("{img}/cv_canny.png"))), (0, 0), "{img}");
    }
}

#[test]
fn joint_bilateral_with_itself_is_the_bilateral() {
    let img = ImageF32 { width: 4, height: 3, channels: 1, data: (0..12).map(|v| v as f32).collect() };
    assert_eq!(filters::joint_bilateral(&img, &img, 5, 2.0, 1.0, None), filters::bilateral_f32(&img, 5, 2.0, 1.0));
}

mod common;
use common::{bake, repo, stderr};

#[test]
fn an_image_with_the_wrong_channel_count_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    image::RgbaImage::from_pixel(8, 8, image::Rgba([10, 20, 30, 128])).save(dir.path().join("rgba.png")).unwrap();
    let o = bake(dir.path(), &["post", "rgba.png", "--pass", "gaussian:sigma=2", "-o", "out.png"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("rgba.png") && e.contains("4 channels") && e.contains("1 (grey) or 3 (RGB)"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(!dir.path().join("out.png").exists());
}

#[test]
fn bake_post_on_8bit_pngs_is_bit_comparable_to_opencv() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("camera/input_grey.png");
    for (pass, want) in [
        ("gaussian:sigma=2", "camera/cv_gauss_grey_u8.png"),
        ("bilateral:d=9,sigma_color=25,sigma_space=3", "camera/cv_bilateral_grey_u8.png"),
        ("canny:low=50,high=150", "camera/cv_canny.png"),
    ] {
        let o = bake(dir.path(), &["post", input.to_str().unwrap(), "--pass", pass, "-o", "out.png"]);
        assert!(o.status.success(), "{pass}: {}", stderr(&o));
        let got = bake::output::read_png_u8(&dir.path().join("out.png")).unwrap();
        assert_eq!(count_diff(&got, &png(want)), (0, 0), "{pass}");
    }
    let o = bake(
        dir.path(),
        &[
            "post",
            input.to_str().unwrap(),
            "--pass",
            "harris-overlay:block=3,ksize=3,k=0.04,threshold=0.01,mark=circle,size=4,color=yellow",
            "-o",
            "h.png",
            "--corners",
            "c.json",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("c.json")).unwrap()).unwrap();
    assert_eq!(v["count"], 318);
    let h = bake::output::read_png_u8(&dir.path().join("h.png")).unwrap();
    assert_eq!(h.channels, 3, "the overlay is drawn in colour");
    let yellow = h.data.chunks_exact(3).filter(|p| p == &[255, 255, 0]).count();
    assert!(yellow > 318, "{yellow} yellow pixels");
    let o = bake(dir.path(), &["post", input.to_str().unwrap(), "--pass", "gausian", "-o", "x.png"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("did you mean \"gaussian\""), "{}", stderr(&o));
}

#[test]
fn scene_post_chain_runs_in_a_bake_and_on_a_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let cbox = repo().join("scenes/cornell-box/cornell-box.toml");
    let text = std::fs::read_to_string(&cbox)
        .unwrap()
        .replace("file = \"", &format!("file = \"{}/", cbox.parent().unwrap().display()))
        + "\n[[post]]\npass = \"joint-bilateral\"\nd = 9\nsigma_color = 0.05\nsigma_space = 3\nsigma_value = 0.5\n\n[[post]]\npass = \"edges-overlay\"\nlow = 50\nhigh = 150\ncolor = [0, 1, 1]\n\n[[post]]\npass = \"harris\"\nthreshold = 0.05\n";
    let text = text.replace("[output]\n", "[output]\ncorners = \"out/corners_{frame}.json\"\n");
    std::fs::write(dir.path().join("s.toml"), &text).unwrap();
    let o = bake(dir.path(), &["s.toml", "--spp", "8", "--resolution", "64x64", "--frames", "0..2", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // EXR: linear passes only (denoised, no overlay); PNG: with the cyan edges.
    let exr = bake::output::read_exr(&dir.path().join("out/cornell-box_0000.exr")).unwrap();
    assert!(exr.pixels.iter().all(|p| p.is_finite()));
    let pngi = bake::output::read_png_u8(&dir.path().join("out/cornell-box_0000.png")).unwrap();
    assert!(pngi.data.chunks_exact(3).any(|p| p == [0, 255, 255]), "no edges drawn");
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/corners_1.json")).unwrap()).unwrap();
    assert!(c["count"].as_u64().unwrap() > 0 && c["frame"] == 1);
    // bake post on the EXR sequence: the same chain from the scene file, to PNGs.
    let o = bake(
        dir.path(),
        &[
            "post",
            "out/cornell-box_{frame:04}.exr",
            "--frames",
            "0..2",
            "--pass",
            "gaussian:sigma=1",
            "--pass",
            "harris:threshold=0.05",
            "-o",
            "post/p_{frame}.png",
            "--corners",
            "post/c_{frame}.json",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in 0..2 {
        assert!(dir.path().join(format!("post/p_{f}.png")).is_file());
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(format!("post/c_{f}.json"))).unwrap())
                .unwrap();
        assert!(v["count"].as_u64().unwrap() > 0, "the box has corners");
    }
    // A bad [[post]] table is a located scene error.
    std::fs::write(
        dir.path().join("bad.toml"),
        text.replace("sigma_space = 3\nsigma_value", "sigma_spaec = 3\nsigma_value"),
    )
    .unwrap();
    let o = bake(dir.path(), &["check", "bad.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("did you mean `sigma_space`") && stderr(&o).contains("bad.toml:"), "{}", stderr(&o));
}

#[test]
fn golden_rendered_frame_with_each_overlay() {
    let dir = tempfile::tempdir().unwrap();
    let cbox = repo().join("scenes/cornell-box/cornell-box.toml");
    let o = bake(dir.path(), &[cbox.to_str().unwrap(), "--spp", "16", "--resolution", "128x128", "-o", "f.exr", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for (name, pass) in [
        ("cornell-harris-overlay", "harris-overlay:threshold=0.001,mark=cross,size=2,color=red"),
        ("cornell-edges-overlay", "edges-overlay:low=40,high=120,color=green"),
    ] {
        let out = dir.path().join(format!("{name}.png"));
        let o = bake(
            dir.path(),
            &["post", "f.exr", "--pass", "gaussian:sigma=1", "--pass", pass, "-o", out.to_str().unwrap()],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        common::check_golden(name, &out);
    }
}
