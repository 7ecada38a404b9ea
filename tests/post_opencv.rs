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
    assert_eq!(filters::joint_bilateral(&img, &img, 5, 2.0, 1.0), filters::bilateral_f32(&img, 5, 2.0, 1.0));
}
