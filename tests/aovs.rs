//! The AOV layers against analytic answers: the depth of a plane seen by a tilted camera
//! (exact to 1e-5 relative), the normals of a finely tessellated sphere against its radial
//! directions (1e-3), object and material IDs of a known layout (exact), alpha.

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

#[test]
fn depth_of_a_plane_is_exact() {
    // The 2 x 2 plane y = 0 scaled to 40 x 40; the camera above it, tilted.
    let (w, h) = (48u32, 32u32);
    let eye = glam::DVec3::new(0.3, 3.0, 0.2);
    let target = glam::DVec3::new(0.1, 0.0, -0.4);
    let vfov = 50.0f64;
    let text = format!(
        "[output]\npath = \"out/d.exr\"\nresolution = [{w}, {h}]\n[render]\nspp = 1\nmax_depth = 1\n\
         [camera]\nposition = [{}, {}, {}]\nlook_at = [{}, {}, {}]\nvfov = {vfov}\n\
         [[material]]\nname = \"g\"\nalbedo = [0.5, 0.5, 0.5]\n\
         [[mesh]]\nshape = \"plane\"\nmaterial = \"g\"\ntransform = {{ scale = [20, 1, 20] }}\n",
        eye.x, eye.y, eye.z, target.x, target.y, target.z
    );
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
            let sx = (2.0 * (x as f64 + 0.5) / w as f64 - 1.0) * th * w as f64 / h as f64;
            let sy = (1.0 - 2.0 * (y as f64 + 0.5) / h as f64) * th;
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
