//! The real binary: error classes with locations and exit codes, determinism across thread
//! counts and frame subsets, resume, atomic writes, golden images.

mod common;
use common::*;

use std::fs;
use std::path::Path;

const CAM: &str = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";

fn write(dir: &Path, name: &str, text: &str) -> String {
    fs::write(dir.join(name), text).unwrap();
    name.to_string()
}

fn assert_scene_error(text: &str, expect_loc: &str, expect_msg: &str) {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "s.toml", text);
    for args in [vec!["check", f.as_str()], vec![f.as_str()]] {
        let o = bake(dir.path(), &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains(&format!("s.toml:{expect_loc}")), "{args:?}: expected location {expect_loc} in:\n{err}");
        assert!(err.contains(expect_msg), "expected '{expect_msg}' in:\n{err}");
    }
}

#[test]
fn malformed_toml_is_located() {
    assert_scene_error(&format!("{CAM}[render]\nspp = = 3\n"), "5:", "invalid TOML");
}

#[test]
fn unknown_key_is_located_with_suggestion() {
    assert_scene_error(&format!("{CAM}[render]\nmax_dpeth = 3\n"), "5:1", "did you mean `max_depth`");
    assert_scene_error(&format!("{CAM}[rendr]\nspp = 3\n"), "4:2", "did you mean `render`");
}

#[test]
fn missing_obj_is_located() {
    assert_scene_error(
        &format!("{CAM}[[material]]\nname = \"m\"\n[[mesh]]\nfile = \"nope.obj\"\nmaterial = \"m\"\n"),
        "7:8",
        "mesh file not found",
    );
}

#[test]
fn nan_and_bad_values_are_located() {
    assert_scene_error(&format!("{CAM}[camera.transform]\n"), "4:1", "either `transform`");
    assert_scene_error(&format!("{CAM}vfov = nan\n"), "4:8", "field of view");
    assert_scene_error(&format!("[output]\nresolution = [0, 10]\n{CAM}"), "2:14", "at least 1");
    assert_scene_error(&format!("{CAM}[render]\nspp = -4\n"), "5:7", "samples per pixel");
    assert_scene_error(&format!("{CAM}[render]\nspp = \"many\"\n"), "5:7", "integer");
}

#[test]
fn usage_errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let o = bake(dir.path(), &["--frames", "0..2"]);
    assert_eq!(o.status.code(), Some(2));
    let scene = repo().join("scenes/cornell-box/cornell-box.toml");
    let o = bake(dir.path(), &[scene.to_str().unwrap(), "--frames", "5..2"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("empty"));
}

#[test]
fn unwritable_output_is_a_render_error() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("blocker"), "a file where a folder should be").unwrap();
    let scene = repo().join("scenes/cornell-box/cornell-box.toml");
    let o = bake(
        dir.path(),
        &[scene.to_str().unwrap(), "--spp", "1", "--resolution", "8x8", "-o", "blocker/f_{frame}.png", "-q"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("blocker"), "{}", stderr(&o));
}

#[test]
fn a_moving_camera_over_still_geometry_renders_a_frame_alone_as_in_the_full_run() {
    // The bunny scene with a zooming camera: its geometry stays, so each frame after the
    // first keeps the last frame's triangles and trees and takes the camera, materials and
    // lights of its own pose.
    let dir = tempfile::tempdir().unwrap();
    let text = fs::read_to_string(repo().join("scenes/bunny/bunny.toml")).unwrap().replace(
        "[environment]",
        "[[camera.track]]\nproperty = \"vfov\"\nkeys = [{ time = 0, value = 38 }, { time = 1, value = 20 }]\n\n[environment]",
    );
    let scene = dir.path().join("zoom.toml");
    fs::write(&scene, text.replace("../assets/", &format!("{}/", repo().join("scenes/assets").display()))).unwrap();
    let s = scene.to_str().unwrap();
    for (out, frames) in [("full/f_{frame:03}.exr", "0..3"), ("alone/f_{frame:03}.exr", "2")] {
        let o = bake(dir.path(), &small_render_args(s, out, frames, "2", "32x24"));
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let read = |p: &str| fs::read(dir.path().join(p)).unwrap();
    assert!(read("full/f_002.exr") == read("alone/f_002.exr"), "frame 2 alone differs from the full run's");
    assert!(read("full/f_001.exr") != read("full/f_002.exr"), "the camera moves");
}

#[test]
fn frames_are_bit_identical_across_thread_counts_and_subsets() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/cornell-box/cornell-box.toml");
    let s = scene.to_str().unwrap();
    for (threads, out, frames) in [
        ("1", "t1/f_{frame:03}.exr", "0..4"),
        ("2", "t2/f_{frame:03}.exr", "0..4"),
        ("2", "sub/f_{frame:03}.exr", "2..=3"),
    ] {
        let o = bake(dir.path(), &small_render_args(s, out, frames, threads, "48x48"));
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for f in 0..4 {
        let a = fs::read(dir.path().join(format!("t1/f_{f:03}.exr"))).unwrap();
        let b = fs::read(dir.path().join(format!("t2/f_{f:03}.exr"))).unwrap();
        assert_eq!(a, b, "frame {f}: 1 thread and 2 threads differ");
        if f >= 2 {
            let c = fs::read(dir.path().join(format!("sub/f_{f:03}.exr"))).unwrap();
            assert_eq!(a, c, "frame {f}: rendering a subset differs from the full run");
        }
    }
    // Different frames use different random numbers (noise is not frozen across a sequence).
    assert_ne!(fs::read(dir.path().join("t1/f_000.exr")).unwrap(), fs::read(dir.path().join("t1/f_001.exr")).unwrap());
    // No temporary files are left behind.
    for entry in fs::read_dir(dir.path().join("t1")).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp"), "leftover {name}");
    }
}

#[test]
fn camera_ray_packets_render_what_single_rays_render() {
    // A pixel's camera rays are traced 8 at a time; each must find the hit it finds alone, but
    // for the rare ray that grazes a box (a hit within the triangle test's edge tolerance just
    // outside it) or an exact tie: 2 of the flythrough's 48 frames differ from single rays in a
    // few pixels, by at most 2/255. 12 spp: a full packet and a short one of 4. The flythrough's
    // bunny is a deep tree, the kit a textured sphere under a point light and a sun.
    let dir = tempfile::tempdir().unwrap();
    for (name, scene) in [
        ("cbox", "scenes/cornell-box/cornell-box.toml"),
        ("kit", "scenes/materials/lights-texture/lights-texture.toml"),
        ("fly", "scenes/flythrough/flythrough.toml"),
    ] {
        let s = repo().join(scene);
        let mut images = Vec::new();
        for packets in ["on", "off"] {
            let out = format!("{name}-{packets}.exr");
            let o = bake(
                dir.path(),
                &[
                    s.to_str().unwrap(),
                    "--spp",
                    "12",
                    "--resolution",
                    "96x72",
                    "--frames",
                    "5",
                    "-o",
                    &out,
                    "-q",
                    "--packets",
                    packets,
                ],
            );
            assert!(o.status.success(), "{}", stderr(&o));
            images.push(bake::output::read_exr(&dir.path().join(&out)).unwrap());
        }
        let (a, b) = (&images[0], &images[1]);
        let mean = a.pixels.iter().map(|p| p.x + p.y + p.z).sum::<f32>() / (3 * a.pixels.len()) as f32;
        let diffs: Vec<f32> = a.pixels.iter().zip(&b.pixels).map(|(p, q)| (*p - *q).abs().max_element()).collect();
        let differing = diffs.iter().filter(|&&d| d > 0.0).count();
        let worst = diffs.iter().copied().fold(0.0f32, f32::max);
        assert!(differing * 1000 <= a.pixels.len(), "{scene}: {differing} pixels differ with packets");
        assert!(worst <= 0.01 * mean, "{scene}: a pixel differs by {worst} with packets (image mean {mean})");
    }
}

#[test]
fn every_width_renders_the_same_bits() {
    // The path loop at width 8 (AVX2 lanes) must give every sample what width 1 gives it,
    // to the bit, so a frame does not depend on the CPU it ran on: every shipped scene (the
    // Cornell box's one-sided light and Russian roulette, the flythrough's vertex normals
    // and sky, the kits' glass, metal, textures, point and spot lights, sun and HDRI, the
    // thin lens, the glTF models' PBR textures, normal maps and alpha, the CesiumMan
    // dataset's motion blur and AOVs), and the Cornell box with adaptive sampling and the
    // albedo and normal layers (the first hits): blocks of 2 samples, which the lanes draw a
    // sample at a time, and of 8, drawn eight at once. 12 spp: a full batch and one of 4.
    if !lanes8_run_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cbox = repo().join("scenes/cornell-box");
    let text = fs::read_to_string(cbox.join("cornell-box.toml")).unwrap();
    let text = text.replace("file = \"", &format!("file = \"{}/", cbox.display()));
    let text = text.replace("[output]\n", "[output]\naovs = [\"albedo\", \"normal\"]\n");
    for min in [4, 16] {
        let text =
            text.replace("[render]\n", &format!("[render]\nadaptive_threshold = 0.05\nadaptive_min_spp = {min}\n"));
        assert!(text.contains("adaptive_threshold") && text.contains("aovs"), "the scene's sections moved");
        fs::write(dir.path().join(format!("adaptive{min}.toml")), text).unwrap();
    }
    let mut scenes: Vec<(String, std::path::PathBuf, &str)> = vec![
        ("adaptive".into(), dir.path().join("adaptive4.toml"), "32"),
        ("adaptive-x8".into(), dir.path().join("adaptive16.toml"), "64"),
    ];
    let mut shipped: Vec<_> = glob_scenes(&repo().join("scenes"));
    shipped.sort();
    assert!(shipped.len() >= 13, "the shipped scenes moved: {shipped:?}");
    for s in shipped {
        scenes.push((s.file_stem().unwrap().to_string_lossy().into_owned(), s, "12"));
    }
    for (name, scene, spp) in &scenes {
        let mut files = Vec::new();
        // (And the traversal compiled for AVX2 where the CPU's best is AVX-512.)
        for (lanes, simd) in [("1", "auto"), ("8", "auto"), ("8", "avx2")] {
            let out = format!("{name}-{lanes}-{simd}.exr");
            let args =
                [scene.to_str().unwrap(), "--spp", spp, "--resolution", "64x48", "--frames", "5", "-o", &out, "-q"];
            let o = bake(dir.path(), &[&args[..], &["--lanes", lanes, "--simd", simd]].concat());
            assert!(o.status.success(), "{name}: {}", stderr(&o));
            files.push(fs::read(dir.path().join(&out)).unwrap());
        }
        assert!(files[0] == files[1], "{name}: 8 lanes render other bits than 1");
        assert!(files[1] == files[2], "{name}: the AVX2 build of the traversal renders other bits");
    }
    // bake bench says which width ran: 8 where the CPU can, whatever the scene.
    for scene in ["scenes/cornell-box/cornell-box.toml", "scenes/materials/spheres-envmap/spheres-envmap.toml"] {
        let o = bake(repo().as_path(), &["bench", "render", scene, "--spp", "1", "--resolution", "8x8"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout).into_owned() + &stderr(&o);
        assert!(text.contains("paths in lanes of 8"), "{scene}: expected 8 lanes in {text}");
    }
}

/// The scene files under `dir`, recursively.
fn glob_scenes(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(glob_scenes(&p));
        } else if p.extension().is_some_and(|x| x == "toml") {
            out.push(p);
        }
    }
    out
}

#[test]
fn eight_lanes_where_the_cpu_cannot_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/cornell-box/cornell-box.toml");
    let o = bake(
        dir.path(),
        &[
            scene.to_str().unwrap(),
            "--spp",
            "1",
            "--resolution",
            "8x8",
            "-o",
            "a.png",
            "--simd",
            "portable",
            "--lanes",
            "8",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("8 lanes") && stderr(&o).contains("AVX2"), "{}", stderr(&o));
}

#[test]
fn skip_existing_resumes_a_bake() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/cornell-box/cornell-box.toml");
    let s = scene.to_str().unwrap();
    let args = ["--spp", "1", "--resolution", "8x8", "-o", "r/f_{frame}.png", "--frames", "0..3"];
    let mut first = vec![s, "--frames", "1"];
    first.extend_from_slice(&args[..6]);
    assert!(bake(dir.path(), &first).status.success());
    let before = fs::metadata(dir.path().join("r/f_1.png")).unwrap().modified().unwrap();
    let mut resume = vec![s, "--skip-existing"];
    resume.extend_from_slice(&args);
    let o = bake(dir.path(), &resume);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("baked 2 frames (1 skipped"), "{}", stderr(&o));
    assert_eq!(fs::metadata(dir.path().join("r/f_1.png")).unwrap().modified().unwrap(), before);
    for f in 0..3 {
        assert!(dir.path().join(format!("r/f_{f}.png")).is_file());
    }
}

#[test]
fn golden_cornell_box() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/cornell-box/cornell-box.toml");
    let o = bake(dir.path(), &[scene.to_str().unwrap(), "--spp", "16", "--resolution", "64x64", "-o", "g.png", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    check_golden("cornell-box-64-16spp", &dir.path().join("g.png"));
}

#[test]
fn golden_depth_of_field() {
    // The thinlens kit: the red sphere in front and the blue one behind the plane in focus
    // blurred, the green one sharp.
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/materials/thinlens/thinlens.toml");
    let o = bake(dir.path(), &[scene.to_str().unwrap(), "--spp", "16", "--resolution", "96x96", "-o", "g.png", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    check_golden("thinlens-96-16spp", &dir.path().join("g.png"));
}

#[test]
fn golden_bunny() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/bunny/bunny.toml");
    let o = bake(dir.path(), &[scene.to_str().unwrap(), "--spp", "16", "--resolution", "128x72", "-o", "g.png", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    check_golden("bunny-128x72-16spp", &dir.path().join("g.png"));
}

#[test]
fn png_16_bit_and_exr_half_are_written() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(
        dir.path(),
        "s.toml",
        &format!(
            "[output]\npath = \"o/x_{{frame}}.png\"\nformats = [\"png\", \"exr\"]\npng_depth = 16\nexr_precision = \"f16\"\nresolution = [8, 4]\n{CAM}[environment]\nradiance = [0.25, 0.5, 1.0]\n"
        ),
    );
    let o = bake(dir.path(), &[&f, "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = image::open(dir.path().join("o/x_0.png")).unwrap();
    assert!(matches!(png, image::DynamicImage::ImageRgb16(_)));
    let exr = bake::output::read_exr(&dir.path().join("o/x_0.exr")).unwrap();
    assert_eq!((exr.width, exr.height), (8, 4));
    assert_eq!(exr.get(3, 2), glam::Vec3::new(0.25, 0.5, 1.0)); // exact in f16
}

#[test]
fn a_failed_write_stops_the_bake_with_the_frames_before_it_on_disk() {
    // Frames are written on a writer thread while the next one renders: frame 1's folder
    // cannot be made (a file is in its way), so the bake fails naming it, frame 0's files
    // are whole on disk, and no frame after the failure is written.
    let dir = tempfile::tempdir().unwrap();
    let f = write(
        dir.path(),
        "s.toml",
        &format!(
            "[output]\npath = \"o_{{frame}}/x.png\"\nformats = [\"exr\", \"png\"]\nframes = \"0..4\"\nresolution = [8, 4]\n{CAM}[environment]\nradiance = [0.25, 0.5, 1.0]\n"
        ),
    );
    std::fs::write(dir.path().join("o_1"), b"in the way").unwrap();
    let o = bake(dir.path(), &[&f, "-q"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("o_1"), "{}", stderr(&o));
    let png = image::open(dir.path().join("o_0/x.png")).unwrap();
    assert_eq!((png.width(), png.height()), (8, 4));
    assert!(bake::output::read_exr(&dir.path().join("o_0/x.exr")).is_ok());
    for later in ["o_2", "o_3"] {
        assert!(!dir.path().join(later).exists(), "{later} was written after the failure");
    }
}

#[test]
fn export_cameras_writes_intrinsics_and_both_extrinsics() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/flythrough/flythrough.toml");
    let out = dir.path().join("cams.json");
    let o = bake(
        dir.path(),
        &[scene.to_str().unwrap(), "--frames", "0..3", "--no-render", "--export-cameras", out.to_str().unwrap(), "-q"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!((v["width"].as_u64(), v["height"].as_u64()), (Some(320), Some(180)));
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 3);
    let f = &frames[0];
    // fy from the vertical field of view (42 degrees at frame 0), principal point at the centre.
    let fy = 90.0 / (21f64).to_radians().tan();
    assert!((f["fy"].as_f64().unwrap() - fy).abs() < 1e-9 && f["cx"].as_f64() == Some(159.5), "{f}");
    assert_eq!(f["K"][2], serde_json::json!([0.0, 0.0, 1.0]));
    assert!(f["world_to_camera_opencv"].is_array() && f["camera_to_world_opengl"].is_array());
    assert!(v["conventions"]["K"].as_str().unwrap().contains("OpenCV"));
}

#[test]
fn a_closed_output_pipe_ends_bake_without_a_panic() {
    // `bake ... | head` whose reader has gone: the first write fails. bake must end as Unix
    // tools do (by SIGPIPE), not with a panic's backtrace.
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let scene = common::repo().join("scenes/flythrough/flythrough.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bake"))
        .args([scene.to_str().unwrap(), "--dry-run"])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .expect("run bake");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{:?} {err}", out.status);
    }
}

#[test]
fn a_gltf_orthographic_camera_is_rendered_orthographic() {
    // One triangle and a camera node at z = 5 (looking down -Z) with an orthographic camera
    // of ymag 1.5: a view 3 units tall.
    let dir = tempfile::tempdir().unwrap();
    let mut bin: Vec<u8> = Vec::new();
    for v in [[-1.0f32, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]] {
        v.iter().for_each(|x| bin.extend(x.to_le_bytes()));
    }
    std::fs::write(dir.path().join("t.bin"), &bin).unwrap();
    let gltf = r#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "t.bin", "byteLength": 36}],
  "bufferViews": [{"buffer": 0, "byteLength": 36}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
  "cameras": [{"type": "orthographic", "orthographic": {"xmag": 2.0, "ymag": 1.5, "znear": 0.01, "zfar": 100}}],
  "scene": 0, "scenes": [{"nodes": [0, 1]}],
  "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 0, 5]}]}"#;
    std::fs::write(dir.path().join("ortho.gltf"), gltf).unwrap();
    let out = bake(
        dir.path(),
        &["ortho.gltf", "--spp", "1", "--resolution", "40x30", "-o", "o.exr", "-q", "--export-cameras", "c.json"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let cams: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("c.json")).unwrap()).unwrap();
    let f = &cams["frames"][0];
    assert_eq!(f["projection"], "orthographic");
    assert!((f["ortho_height"].as_f64().unwrap() - 3.0).abs() < 1e-6, "{}", f["ortho_height"]);
    assert!((f["fy"].as_f64().unwrap() - 10.0).abs() < 1e-5, "30 pixels over 3 units: {}", f["fy"]);
    assert!(dir.path().join("o.exr").exists());
}

#[test]
fn orthographic_camera_settings_are_checked() {
    let base = "[output]\npath = \"o.png\"\n[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";
    for (extra, key, msg) in [
        ("projection = \"orthographic\"\n", "projection", "needs `ortho_height`"),
        ("ortho_height = 2\n", "ortho_height", "set `projection = \"orthographic\"` too"),
        ("projection = \"orthographic\"\northo_height = -1\n", "ortho_height", "expected a height > 0"),
        ("projection = \"orthographic\"\northo_height = 2\naperture_radius = 0.1\n", "aperture_radius", "no lens"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let scene = write(dir.path(), "s.toml", &format!("{base}{extra}"));
        let out = bake(dir.path(), &[&scene, "--no-render", "-q"]);
        assert_eq!(out.status.code(), Some(2), "{extra}: {}", stderr(&out));
        let e = stderr(&out);
        assert!(e.contains(key) && e.contains(msg), "{extra}: {e}");
    }
}
