//! The AOV layers against analytic answers: the depth of a plane seen by a tilted camera,
//! with and without a lens shift (exact to 1e-5 relative), the normals of a finely tessellated sphere against its radial
//! directions (1e-3), object and material IDs of a known layout (exact), alpha; an
//! orthographic camera's depths, positions and exported projection (exact to 1e-5), and a
//! sphere's size under it whatever the distance.

mod common;
use common::*;

use bake::model::Aov;
use bake::render::film::{Frame, Layer};

fn render(text: &str, aovs: &[Aov]) -> Frame {
    let scene = scene_from_str(text);
    let settings = bake::render::Settings::new(&scene.render, &scene.output);
    render_frame_at_every_width(&bake::eval::World::at_frame(&scene, 0), settings, aovs, 0)
}

fn channel(f: &Frame, aov: Aov, k: usize) -> &[f32] {
    let l: &Layer = f.layers.iter().find(|l| l.aov == aov).expect("the layer");
    &l.channels[k].1
}

/// The 2 x 2 plane y = 0 scaled to 40 x 40, seen from `eye` looking at `target` through a
/// camera with the keys `lens`, one sample per pixel at `w` x `h`.
fn plane_seen_from(w: u32, h: u32, eye: glam::DVec3, target: glam::DVec3, lens: &str) -> String {
    format!(
        "[output]\npath = \"out/d.exr\"\nresolution = [{w}, {h}]\n[render]\nspp = 1\nmax_depth = 1\n\
         [camera]\nposition = [{}, {}, {}]\nlook_at = [{}, {}, {}]\n{lens}\n\
         [[material]]\nname = \"g\"\nalbedo = [0.5, 0.5, 0.5]\n\
         [[mesh]]\nshape = \"plane\"\nmaterial = \"g\"\ntransform = {{ scale = [20, 1, 20] }}\n",
        eye.x, eye.y, eye.z, target.x, target.y, target.z
    )
}

#[test]
fn depth_of_a_plane_is_exact() {
    depth_of_a_plane_seen_with_shift([0.0, 0.0]);
    // A lens shift moves the view (Blender's Shift X / Y: fractions of the larger side).
    depth_of_a_plane_seen_with_shift([0.12, -0.07]);
}

fn depth_of_a_plane_seen_with_shift(shift: [f64; 2]) {
    // The 2 x 2 plane y = 0 scaled to 40 x 40; the camera above it, tilted.
    let (w, h) = (48u32, 32u32);
    let eye = glam::DVec3::new(0.3, 3.0, 0.2);
    let target = glam::DVec3::new(0.1, 0.0, -0.4);
    let vfov = 50.0f64;
    let text = plane_seen_from(w, h, eye, target, &format!("vfov = {vfov}\nshift = [{}, {}]", shift[0], shift[1]));
    let f = render(&text, &[Aov::Depth, Aov::Position]);
    let z = channel(&f, Aov::Depth, 0);
    // The exported camera (--export-cameras) projects each pixel's position to its centre,
    // at OpenCV depth Z.
    let scene = scene_from_str(&text);
    let pose = bake::eval::pose(&scene, 0.0);
    let cam = bake::output::cameras::CameraFrame::new(0, 0.0, &pose.camera, w, h);
    let w2c = glam::DMat4::from_cols_array_2d(&cam.world_to_camera_opencv).transpose();
    // The analytic depth: the pinhole ray through each pixel centre meets y = 0 at
    // t = eye.y / -d.y; its depth along the view axis is t (d . forward).
    let fwd = (target - eye).normalize();
    let right = fwd.cross(glam::DVec3::Y).normalize();
    let up = right.cross(fwd);
    let th = (vfov.to_radians() / 2.0).tan();
    let mut checked = 0;
    for y in 0..h {
        for x in 0..w {
            let larger = 2.0 * th * (w as f64 / h as f64).max(1.0);
            let sx = (2.0 * (x as f64 + 0.5) / w as f64 - 1.0) * th * w as f64 / h as f64 + shift[0] * larger;
            let sy = (1.0 - 2.0 * (y as f64 + 0.5) / h as f64) * th + shift[1] * larger;
            let d = (fwd + right * sx + up * sy).normalize();
            if d.y >= 0.0 {
                continue;
            }
            let t = eye.y / -d.y;
            let hit = eye + d * t;
            if hit.x.abs() > 19.0 || hit.z.abs() > 19.0 {
                continue;
            }
            let expect = t * d.dot(fwd);
            let got = z[(y * w + x) as usize] as f64;
            assert!(((got - expect) / expect).abs() < 1e-5, "pixel ({x}, {y}): depth {got} vs {expect}");
            let i = (y * w + x) as usize;
            let py = channel(&f, Aov::Position, 1)[i];
            assert!(py.abs() < 1e-6, "on the plane: P.Y = {py}");
            let p = glam::DVec3::new(
                channel(&f, Aov::Position, 0)[i] as f64,
                py as f64,
                channel(&f, Aov::Position, 2)[i] as f64,
            );
            let c = w2c.transform_point3(p);
            let (u, v) = (cam.fx * c.x / c.z + cam.cx, cam.fy * c.y / c.z + cam.cy);
            assert!(
                (u - x as f64).abs() < 1e-3 && (v - y as f64).abs() < 1e-3,
                "pixel ({x}, {y}) projects to ({u}, {v})"
            );
            assert!(((c.z - got) / got).abs() < 1e-5, "OpenCV z {} vs Z {got}", c.z);
            checked += 1;
        }
    }
    assert!(checked > (w * h / 2) as usize, "{checked} pixels on the plane");
}

#[test]
fn sphere_normals_are_radial_and_ids_and_alpha_exact() {
    // The thinlens kit's spheres (5,120 triangles, radial vertex normals), seen from the
    // front; objects 1..4 (ground, red, green, blue), materials 1..4 in the same order.
    let dir = repo().join("scenes/materials/thinlens");
    let mut scene = bake::io::load_scene(&dir.join("thinlens.toml")).unwrap();
    scene.output.width = 64;
    scene.output.height = 64;
    scene.render.spp = 4;
    scene.animation.camera.lens.aperture_radius = 0.0;
    let settings = bake::render::Settings::new(&scene.render, &scene.output);
    let aovs = [Aov::Normal, Aov::Position, Aov::ObjectId, Aov::MaterialId, Aov::Alpha];
    let f = render_frame_at_every_width(&bake::eval::World::at_frame(&scene, 0), settings, &aovs, 0);
    let centres = [
        (1u32, glam::Vec3::new(-0.8, 0.5001, 2.0)),
        (2, glam::Vec3::new(0.0, 0.5001, 0.0)),
        (3, glam::Vec3::new(1.2, 0.5001, -3.5)),
    ];
    let (ids, mids, alpha) =
        (channel(&f, Aov::ObjectId, 0), channel(&f, Aov::MaterialId, 0), channel(&f, Aov::Alpha, 0));
    let mut worst = 0.0f32;
    let mut seen = [0usize; 5];
    for i in 0..64 * 64 {
        let id = ids[i];
        assert_eq!(id.fract(), 0.0);
        assert_eq!(id, mids[i], "objects and materials are listed in the same order here");
        seen[id as usize] += 1;
        if id >= 2.0 {
            let (_, c) = centres[id as usize - 2];
            let p = glam::Vec3::new(
                channel(&f, Aov::Position, 0)[i],
                channel(&f, Aov::Position, 1)[i],
                channel(&f, Aov::Position, 2)[i],
            );
            let n = glam::Vec3::new(
                channel(&f, Aov::Normal, 0)[i],
                channel(&f, Aov::Normal, 1)[i],
                channel(&f, Aov::Normal, 2)[i],
            );
            assert!((n.length() - 1.0).abs() < 1e-5);
            worst = worst.max((n - (p - c).normalize()).length());
        }
        // Alpha: every sample of a pixel inside a region hits (1) or misses (0) alike.
        let (x, y) = (i % 64, i / 64);
        if x > 0 && x < 63 && y > 0 && y < 63 && [i - 1, i + 1, i - 64, i + 64].iter().all(|&j| ids[j] == id) {
            assert_eq!(alpha[i], if id == 0.0 { 0.0 } else { 1.0 }, "pixel ({x}, {y}), object {id}");
        }
    }
    assert!(worst < 1e-3, "sphere normals off the radial direction by {worst}");
    assert!(seen.iter().skip(1).all(|&n| n > 20), "each object covers pixels: {seen:?}");
    assert!(seen[0] > 0 && alpha.contains(&0.0), "some sky");
}

#[test]
fn orthographic_depth_and_projection_are_exact_and_size_does_not_fall_off() {
    // A tilted orthographic camera over the plane y = 0: every ray runs along the view
    // direction from the camera's plane, so a pixel's depth is where its ray meets y = 0.
    let (w, h) = (48u32, 32u32);
    let eye = glam::DVec3::new(0.3, 3.0, 0.2);
    let target = glam::DVec3::new(0.1, 0.0, -0.9);
    let height = 4.0f64;
    let text = plane_seen_from(w, h, eye, target, &format!("projection = \"orthographic\"\northo_height = {height}"));
    let f = render(&text, &[Aov::Depth, Aov::Position]);
    let z = channel(&f, Aov::Depth, 0);
    let scene = scene_from_str(&text);
    let pose = bake::eval::pose(&scene, 0.0);
    let cam = bake::output::cameras::CameraFrame::new(0, 0.0, &pose.camera, w, h);
    assert_eq!(cam.projection, "orthographic");
    let w2c = glam::DMat4::from_cols_array_2d(&cam.world_to_camera_opencv).transpose();
    let fwd = (target - eye).normalize();
    let right = fwd.cross(glam::DVec3::Y).normalize();
    let up = right.cross(fwd);
    let half = (height / 2.0 * w as f64 / h as f64, height / 2.0);
    for y in 0..h {
        for x in 0..w {
            let sx = (2.0 * (x as f64 + 0.5) / w as f64 - 1.0) * half.0;
            let sy = (1.0 - 2.0 * (y as f64 + 0.5) / h as f64) * half.1;
            let o = eye + right * sx + up * sy;
            let t = o.y / -fwd.y;
            let i = (y * w + x) as usize;
            let got = z[i] as f64;
            assert!(((got - t) / t).abs() < 1e-5, "pixel ({x}, {y}): depth {got} vs {t}");
            let p = glam::DVec3::new(
                channel(&f, Aov::Position, 0)[i] as f64,
                channel(&f, Aov::Position, 1)[i] as f64,
                channel(&f, Aov::Position, 2)[i] as f64,
            );
            assert!((p - (o + fwd * t)).length() < 1e-4, "pixel ({x}, {y}): P {p} vs {}", o + fwd * t);
            // The exported camera's affine K projects the point to the pixel's centre.
            let c = w2c.transform_point3(p);
            let (u, v) = (cam.fx * c.x + cam.cx, cam.fy * c.y + cam.cy);
            assert!((u - x as f64).abs() < 1e-3 && (v - y as f64).abs() < 1e-3, "pixel ({x}, {y}) -> ({u}, {v})");
        }
    }

    // A sphere of radius 0.5 covers pi r^2 (h / height)^2 pixels from near and from far alike.
    let coverage = |distance: f64| {
        let text = format!(
            "[output]\npath = \"out/s.exr\"\nresolution = [64, 64]\n[render]\nspp = 1\nmax_depth = 1\n\
             [camera]\nposition = [0, 0, {distance}]\nlook_at = [0, 0, 0]\nprojection = \"orthographic\"\n\
             ortho_height = 2\n\
             [[material]]\nname = \"g\"\nalbedo = [0.5, 0.5, 0.5]\n\
             [[mesh]]\nshape = \"sphere\"\nmaterial = \"g\"\ntransform = {{ scale = [0.5, 0.5, 0.5] }}\n"
        );
        let f = render(&text, &[Aov::ObjectId]);
        channel(&f, Aov::ObjectId, 0).iter().filter(|&&id| id > 0.0).count()
    };
    let (near, far) = (coverage(1.5), coverage(40.0));
    let expect = std::f64::consts::PI * 0.25 * (64.0f64 / 2.0).powi(2);
    assert!(near.abs_diff(far) <= 4, "near {near} vs far {far} pixels");
    assert!((near as f64 - expect).abs() < 0.04 * expect, "{near} pixels vs {expect:.0}");
}
