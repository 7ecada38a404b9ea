//! Motion blur is the time integral: a frame rendered with its shutter open equals, within
//! Monte Carlo noise, the mean of 64 instantaneous renders at times spread evenly over the
//! same interval (bake itself: the scene evaluated at each instant, no motion tree), for a
//! rigidly turning box, a moving camera and a skinned character (CesiumMan).
//!
//! Metric: both images are averaged over 4 x 4 pixel blocks (each block then holds 4,096
//! samples, so its noise is small against the blur's structure); the RMSE of the block
//! means between the blurred frame and the mean of the instants must be below 0.3x the RMSE
//! between the unblurred frame (shutter 0) and that mean — so the test fails if the blur is
//! missing, too short or misplaced — and below an absolute bound.

mod common;
use common::*;

use bake::eval::World;
use bake::eval::world::deform_all;
use bake::model::Scene;
use bake::render::Settings;
use bake::render::film::Image;

fn load(path: &str) -> Scene {
    bake::io::load_scene(&repo().join(path)).unwrap_or_else(|e| panic!("{e}"))
}

fn render_world(world: World, scene: &Scene, seed: u64, spp: u32, frame: i64) -> Image {
    let mut settings = Settings::new(&scene.render, &scene.output);
    settings.seed = seed;
    settings.spp = spp;
    render_frame_at_every_width(&world, settings, &[], frame).image
}

/// The shutter curve's density at s in [0, 1] (1 without a curve).
fn curve_at(curve: &[f32], s: f64) -> f64 {
    if curve.len() < 2 {
        return 1.0;
    }
    let x = s * (curve.len() - 1) as f64;
    let k = (x as usize).min(curve.len() - 2);
    curve[k] as f64 + (curve[k + 1] as f64 - curve[k] as f64) * (x - k as f64)
}

/// The mean of `n` instantaneous renders over frame `frame`'s shutter, `spp` samples each,
/// weighted by the shutter curve.
fn mean_of_instants(scene: &Scene, frame: i64, n: usize, spp: u32) -> Image {
    let (open, close) = scene.render.shutter_interval(scene.frame_time(frame), scene.output.fps);
    let mut sum = Image::new(scene.output.width, scene.output.height);
    let weights: Vec<f64> =
        (0..n).map(|i| curve_at(&scene.render.shutter_curve, (i as f64 + 0.5) / n as f64)).collect();
    let total: f64 = weights.iter().sum();
    for (i, wi) in weights.iter().enumerate() {
        let t = open + (close - open) * (i as f64 + 0.5) / n as f64;
        let w = (wi / total) as f32;
        if w == 0.0 {
            continue;
        }
        let pose = bake::eval::pose(scene, t);
        let world = World::from_pose(scene, &pose, &deform_all(scene, &pose));
        assert!(world.motion.is_none());
        let img = render_world(world, scene, 1000 + i as u64, spp, frame);
        for (s, p) in sum.pixels.iter_mut().zip(&img.pixels) {
            *s += *p * w;
        }
    }
    sum
}

/// RMSE of the 4 x 4 block means.
fn block_rmse(a: &Image, b: &Image) -> f64 {
    let (w, h) = (a.width as usize, a.height as usize);
    let mut se = 0.0f64;
    let mut n = 0usize;
    for by in 0..h / 4 {
        for bx in 0..w / 4 {
            let mut d = glam::DVec3::ZERO;
            for y in by * 4..by * 4 + 4 {
                for x in bx * 4..bx * 4 + 4 {
                    d += (a.pixels[y * w + x] - b.pixels[y * w + x]).as_dvec3() / 16.0;
                }
            }
            se += d.length_squared() / 3.0;
            n += 1;
        }
    }
    (se / n as f64).sqrt()
}

fn check(name: &str, scene: &Scene, frame: i64, spp: u32) {
    let blurred_world = World::at_frame(scene, frame);
    assert!(blurred_world.motion.is_some(), "{name}: the shutter is open and something moves");
    let blurred = render_world(blurred_world, scene, 7, spp, frame);
    let mean = mean_of_instants(scene, frame, 64, spp / 64);
    let mut still_scene = scene.clone();
    still_scene.render.shutter = 0.0;
    let sharp = render_world(World::at_frame(&still_scene, frame), scene, 7, spp, frame);
    let (e_blur, e_sharp) = (block_rmse(&blurred, &mean), block_rmse(&sharp, &mean));
    eprintln!("{name}: block RMSE blurred vs mean of 64 instants {e_blur:.5}; unblurred vs it {e_sharp:.5}");
    let dir = repo().join("target").join("motion-test");
    std::fs::create_dir_all(&dir).unwrap();
    write_png(&blurred, &dir.join(format!("{name}-blurred.png")));
    write_png(&mean, &dir.join(format!("{name}-mean-of-instants.png")));
    assert!(e_blur < 0.3 * e_sharp, "{name}: blurred frame is not the time integral ({e_blur} vs {e_sharp})");
    assert!(e_blur < 0.004, "{name}: blurred frame differs from the time integral by {e_blur}");
}

#[test]
fn a_turning_box_blurs_as_the_time_integral() {
    check("turntable", &load("tests/data/motion/turntable.toml"), 2, 1024);
}

#[test]
fn a_fast_spin_blurs_along_arcs_with_one_motion_step() {
    // 150 degrees a frame, 75 while the shutter is open, in one segment: straight lines
    // between the two ends would cut the box's corners by 21% of its size; the arcs of its
    // rigid motion must not.
    let text = std::fs::read_to_string(repo().join("tests/data/motion/turntable.toml"))
        .unwrap()
        .replace("motion_steps = 2", "motion_steps = 1")
        .replace("angle = 30 }", "angle = 150 }")
        .replace("angle = 60 }", "angle = 300 }")
        .replace("angle = 90 }", "angle = 450 }")
        .replace("angle = 120 }", "angle = 600 }");
    let scene = bake::io::load_scene_str(&repo().join("tests/data/motion/fast.toml"), &text).unwrap();
    check("fast-spin", &scene, 2, 1024);
}

#[test]
fn a_shutter_curve_weights_the_time_integral() {
    // A shutter opening and closing linearly (a triangle): the frame equals the instants'
    // mean weighted by the curve, not their plain mean.
    let mut scene = load("tests/data/motion/turntable.toml");
    scene.render.shutter = 1.0;
    scene.render.shutter_curve = vec![0.0, 1.0, 0.0];
    check("shutter-curve", &scene, 2, 1024);
    // And the curve matters: the same shutter fully open (a box) is measurably further from
    // the weighted mean than the curved one.
    let mean = mean_of_instants(&scene, 2, 64, 16);
    let curved = render_world(World::at_frame(&scene, 2), &scene, 7, 1024, 2);
    let mut boxed = scene.clone();
    boxed.render.shutter_curve.clear();
    let boxed = render_world(World::at_frame(&boxed, 2), &scene, 7, 1024, 2);
    let (e_curve, e_box) = (block_rmse(&curved, &mean), block_rmse(&boxed, &mean));
    eprintln!("shutter curve: {e_curve:.5} against the weighted mean; a box shutter {e_box:.5}");
    assert!(e_box > 2.0 * e_curve, "the curve changes the blur ({e_box} vs {e_curve})");
}

#[test]
fn a_moving_light_blurs_as_the_time_integral() {
    // The box still, a point light on the turning node circling it (60 degrees over a full
    // shutter): its shadow and shading sweep, and the frame equals the mean of the instants.
    let text = std::fs::read_to_string(repo().join("tests/data/motion/turntable.toml"))
        .unwrap()
        .replace("material = \"box\"\nnode = \"spin\"\n", "material = \"box\"\n")
        .replace("shutter = 0.5", "shutter = 1.0")
        .replace("angle = 60 }", "angle = 120 }")
        .replace("angle = 30 }", "angle = 60 }")
        .replace("sun_irradiance = [3.0, 3.0, 3.0]", "sun_irradiance = [0.0, 0.0, 0.0]")
        + "\n[[light]]\ntype = \"point\"\nposition = [1.2, 0.9, 0.0]\ncolor = [3.0, 3.0, 3.0]\nnode = \"spin\"\n";
    assert!(!text.contains("node = \"spin\"\ntransform = { scale"), "the box no longer turns");
    let scene = bake::io::load_scene_str(&repo().join("tests/data/motion/light.toml"), &text).unwrap();
    let m = World::at_frame(&scene, 2).motion.expect("the light moves");
    assert!(m.positions.is_empty() && !m.lights.is_empty(), "only the light moves");
    check("moving-light", &scene, 2, 1024);
}

#[test]
fn a_moving_camera_blurs_as_the_time_integral() {
    check("pan", &load("tests/data/motion/pan.toml"), 3, 1024);
}

#[test]
fn a_skinned_character_blurs_as_the_time_integral() {
    let mut scene = load("scenes/cesium-man/cesium-man.toml");
    scene.output.width = 64;
    scene.output.height = 96;
    // At 6 frames per second a frame's shutter spans a quarter of a stride.
    scene.output.fps = 6.0;
    scene.render.shutter = 1.0;
    scene.render.max_depth = Some(2);
    check("cesium-man", &scene, 4, 1024);
}

#[test]
fn golden_blurred_turntable() {
    // The box turning 15 degrees while the shutter is open: its ends smeared along arcs.
    blurred_golden("tests/data/motion/turntable.toml", "2", "96x72", "motion-blur-turntable-96x72-16spp");
}

#[test]
fn golden_blurred_character() {
    // The dataset example's CesiumMan, half-frame shutter: legs and arms blurred, the torso
    // nearly sharp.
    blurred_golden("scenes/dataset/dataset.toml", "10", "72x96", "motion-blur-cesium-man-72x96-16spp");
}

/// Renders one frame of a scene at 16 spp through the binary and checks it against a golden.
fn blurred_golden(scene: &str, frame: &str, resolution: &str, golden: &str) {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join(scene);
    let args =
        [scene.to_str().unwrap(), "--frames", frame, "--spp", "16", "--resolution", resolution, "-o", "g.png", "-q"];
    let o = bake(dir.path(), &args);
    assert!(o.status.success(), "{}", stderr(&o));
    check_golden(golden, &dir.path().join("g.png"));
}

#[test]
fn motion_blurred_frames_are_deterministic() {
    // The same frames with 1 and 2 threads, and frame 2 rendered alone, bit for bit.
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("tests/data/motion/turntable.toml");
    let s = scene.to_str().unwrap();
    for (threads, out, frames) in
        [("1", "a/f_{frame}.png", "1..4"), ("2", "b/f_{frame}.png", "1..4"), ("2", "c/f_{frame}.png", "2")]
    {
        let o = bake(dir.path(), &small_render_args(s, out, frames, threads, "48x36"));
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let read = |p: &str| std::fs::read(dir.path().join(p)).unwrap();
    for f in 1..4 {
        assert_eq!(read(&format!("a/f_{f}.png")), read(&format!("b/f_{f}.png")), "frame {f}: 1 and 2 threads differ");
    }
    assert_eq!(read("b/f_2.png"), read("c/f_2.png"), "frame 2 alone differs from frame 2 of the run");
}

#[test]
fn rigid_objects_turn_on_arcs_and_sheared_ones_move_linearly() {
    // The turntable's box moves rigidly (arcs), its floor not at all. Under a parent scaled
    // non-uniformly, a turning child's world transform is sheared (no T R S decomposition):
    // it must fall back to linear motion, whose ends are exact.
    let scene = load("tests/data/motion/turntable.toml");
    let m = World::at_frame(&scene, 2).motion.expect("the box moves");
    assert!(m.rigid[0].is_some() && m.rigid[1].is_none(), "box on arcs, floor still");
    let text = std::fs::read_to_string(repo().join("tests/data/motion/turntable.toml"))
        .unwrap()
        .replace(
            "[[node]]\nname = \"spin\"\n",
            "[[node]]\nname = \"squash\"\ntransform = { scale = [2, 1, 1] }\n\n[[node]]\nname = \"spin\"\nparent = \"squash\"\n",
        );
    assert!(text.contains("parent = \"squash\""));
    let sheared = bake::io::load_scene_str(&repo().join("tests/data/motion/sheared.toml"), &text).unwrap();
    let m = World::at_frame(&sheared, 2).motion.expect("the box moves");
    assert!(m.rigid[0].is_none(), "a sheared transform moves linearly");
}
