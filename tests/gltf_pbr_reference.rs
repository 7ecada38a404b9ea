//! The glTF metallic-roughness material through glTF import against the exact images of
//! shared/references/gltf-pbr beside the repository (the specification's Appendix B BRDF integrated by
//! quadrature; copied to tests/data/gltf-pbr with its scene.json): 14 spheres (metallic 0 and
//! 1, seven roughnesses) under a constant sky of radiance 1 and under a sun, 64 x 64, with the
//! tolerances of its README §4:
//! - env images: the mean over the 2488 inside pixels within 0.5 % per channel, background
//!   exactly 1;
//! - sun images: the image sum within 1 %; inside pixels off the shadow terminator and outside
//!   the highlight zone within 0.5 % or 1e-3; for roughness ≤ 0.2 the highlight zone's sum
//!   within 1 %.

mod common;
use common::*;

use bake::render::film::Image;

fn render(file: &str, env: bool, spp: u32) -> Image {
    let gltf = repo().join("tests/data/gltf-pbr").join(file);
    let light = if env {
        "[environment]\nradiance = [1, 1, 1]\n".to_string()
    } else {
        "[environment]\nsun_direction = [1, 1, 1]\nsun_irradiance = [3, 3, 3]\n".to_string()
    };
    let text = format!(
        r#"
[output]
path = "out/s.exr"
resolution = [64, 64]
[render]
spp = {spp}
max_depth = 6
seed = 3
[camera]
position = [0, 0, 4]
look_at = [0, 0, 0]
vfov = 32
{light}
[[gltf]]
file = "{}"
"#,
        gltf.display()
    );
    render_scene(&scene_from_str(&text), 0)
}

#[test]
fn spheres_match_the_appendix_b_reference() {
    let dir = repo().join("tests/data/gltf-pbr");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("scene.json")).unwrap()).unwrap();
    let classes = bake::output::read_exr(&dir.join("images/pixel_classes.exr")).unwrap();
    let inside: Vec<usize> = (0..classes.pixels.len()).filter(|&i| classes.pixels[i].x == 2.0).collect();
    assert_eq!(inside.len(), 2488);
    let mut worst_env = 0.0f32;
    let mut worst_sun = 0.0f32;
    for im in meta["images"].as_array().unwrap() {
        let file = im["file"].as_str().unwrap();
        let env = im["kind"] == "env";
        let (m, r) = (im["metallic"].as_f64().unwrap(), im["roughness"].as_f64().unwrap());
        let gltf = format!("gltf/sphere_m{m}_r{r}.gltf");
        let reference = bake::output::read_exr(&dir.join(file)).unwrap();
        // The sharp highlights (up to 637 per pixel on a tenth of a pixel at roughness 0.05)
        // converge slowly under random sub-pixel positions (README §4): more samples there.
        let spp = match (env, r) {
            (false, r) if r <= 0.1 => 4096,
            (false, r) if r <= 0.2 => 1024,
            _ => 64,
        };
        let img = render(&gltf, env, spp);
        if env {
            let mean = |im: &Image| {
                inside.iter().fold(glam::DVec3::ZERO, |s, &i| s + im.pixels[i].as_dvec3()) / inside.len() as f64
            };
            let (a, b) = (mean(&img), mean(&reference));
            for k in 0..3 {
                let rel = ((a[k] - b[k]) / b[k]).abs() as f32;
                worst_env = worst_env.max(rel);
                assert!(rel < 0.005, "{file}: inside mean {a} vs {b} (channel {k}, {:.3}% off)", rel * 100.0);
            }
            for (i, c) in classes.pixels.iter().enumerate() {
                if c.x == 0.0 {
                    assert!(
                        (img.pixels[i] - glam::Vec3::ONE).abs().max_element() <= 1e-6,
                        "{file}: background {}",
                        img.pixels[i]
                    );
                }
            }
        } else {
            let sum = |im: &Image, f: &dyn Fn(usize) -> bool| {
                (0..im.pixels.len()).filter(|&i| f(i)).fold(glam::DVec3::ZERO, |s, i| s + im.pixels[i].as_dvec3())
            };
            let zone = im.get("highlight_zone_radius_px").and_then(|v| v.as_f64());
            let centre = &im["highlight_center_raster"];
            let (cx, cy) = (centre[0].as_f64().unwrap_or(0.0), centre[1].as_f64().unwrap_or(0.0));
            let in_zone = |i: usize| {
                zone.is_some_and(|rz| {
                    let (x, y) = ((i % 64) as f64 + 0.5, (i / 64) as f64 + 0.5);
                    ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() <= rz
                })
            };
            let all = |_: usize| true;
            let (a, b) = (sum(&img, &all), sum(&reference, &all));
            for k in 0..3 {
                let rel = ((a[k] - b[k]) / b[k]).abs();
                assert!(rel < 0.01, "{file}: image sum {a} vs {b} (channel {k}, {:.3}% off)", rel * 100.0);
            }
            if zone.is_some() {
                let (a, b) = (sum(&img, &in_zone), sum(&reference, &in_zone));
                for k in 0..3 {
                    let rel = ((a[k] - b[k]) / b[k]).abs();
                    assert!(rel < 0.01, "{file}: highlight zone sum {a} vs {b} ({:.3}% off)", rel * 100.0);
                }
            }
            for &i in &inside {
                if classes.pixels[i].y != 0.0 || in_zone(i) {
                    continue;
                }
                let (p, q) = (img.pixels[i], reference.pixels[i]);
                for k in 0..3 {
                    let d = (p[k] - q[k]).abs();
                    worst_sun = worst_sun.max(d / q[k].abs().max(0.2));
                    assert!(
                        d <= (0.005 * q[k].abs()).max(1e-3),
                        "{file}: pixel ({}, {}) channel {k}: {} vs {}",
                        i % 64,
                        i / 64,
                        p[k],
                        q[k]
                    );
                }
            }
        }
    }
    eprintln!("gltf-pbr: worst env inside-mean error {:.3}%, worst sun pixel error {worst_sun:.2e}", worst_env * 100.0);
}

/// Golden images (small, few samples) of every model in scenes/assets/gltf-pbr, each baked as
/// `bake model.gltf` bakes it (the default camera, sun and sky).
#[test]
fn golden_gltf_pbr_models() {
    let models = [
        "FlightHelmet/FlightHelmet.gltf",
        "WaterBottle/WaterBottle.gltf",
        "MetalRoughSpheresNoTextures/MetalRoughSpheresNoTextures.glb",
        "NormalTangentTest/NormalTangentTest.glb",
        "NormalTangentMirrorTest/NormalTangentMirrorTest.glb",
        "TextureTransformTest/TextureTransformTest.gltf",
        "EmissiveStrengthTest/EmissiveStrengthTest.glb",
    ];
    let dir = tempfile::tempdir().unwrap();
    for m in models {
        let path = repo().join("scenes/assets/gltf-pbr").join(m);
        let name = std::path::Path::new(m).file_stem().unwrap().to_string_lossy().into_owned();
        let out = format!("{name}.png");
        let o = bake(
            dir.path(),
            &[path.to_str().unwrap(), "--frames", "0", "--spp", "16", "--resolution", "96x72", "-o", &out, "-q"],
        );
        assert!(o.status.success(), "{m}: {}", stderr(&o));
        check_golden(&format!("gltf-pbr-{name}-96x72-16spp"), &dir.path().join(&out));
    }
}
