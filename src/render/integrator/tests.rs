//! The path loop on scenes with closed-form answers, at both widths (the frames must be the
//! same bits): a white furnace, a diffuse plane under a constant sky, a diffuse plane under a
//! delta sun.

use glam::Vec3;

use crate::model::Lanes;
use crate::render::film::Frame;
use crate::render::{Renderer, Settings};

/// Frame 0 of the scene `text` at every width this CPU runs (1, and 8 with AVX2): the first,
/// after checking the others are its bits.
fn render(text: &str) -> Frame {
    let scene = crate::io::load_scene_str(std::path::Path::new("inline.toml"), text).unwrap_or_else(|e| panic!("{e}"));
    let mut widths = vec![Lanes::One];
    if crate::simd::x8::Avx2::detect().is_some() {
        widths.push(Lanes::Eight);
    } else {
        eprintln!("width 8 skipped: this CPU has no AVX2 with FMA");
    }
    let mut first: Option<Frame> = None;
    for lanes in widths {
        let settings = Settings { lanes, ..Settings::new(&scene.render, &scene.output) };
        let r = Renderer::new(crate::eval::World::at_frame(&scene, 0), settings);
        let f = r.render_frame(0, true, &|_| {}, &std::sync::atomic::AtomicBool::new(false)).unwrap();
        let bits = |f: &Frame| f.image.pixels.iter().flat_map(|p| p.to_array()).map(f32::to_bits).collect::<Vec<_>>();
        match &first {
            None => first = Some(f),
            Some(a) => assert_eq!(bits(a), bits(&f), "8 lanes render other bits than 1"),
        }
    }
    first.expect("a width")
}

const CAMERA_ABOVE: &str = "[camera]\nposition = [0, 3, 0.001]\nlook_at = [0, 0, 0]\nvfov = 20\n";

#[test]
fn a_sphere_of_albedo_08_in_a_white_furnace_reads_08() {
    let f = render(
        "[output]\nresolution = [24, 24]\n[render]\nspp = 8\nmax_depth = -1\n\
         [camera]\nposition = [0, 0, 3]\nlook_at = [0, 0, 0]\nvfov = 40\n\
         [environment]\nradiance = [1, 1, 1]\n\
         [[material]]\nname = \"m\"\nalbedo = [0.8, 0.8, 0.8]\n\
         [[mesh]]\nshape = \"sphere\"\nsubdivisions = 3\nmaterial = \"m\"\nsmooth = false\n",
    );
    // The centre sees the sphere, the corner the furnace.
    assert!((f.image.get(12, 12) - Vec3::splat(0.8)).abs().max_element() < 1e-4, "{}", f.image.get(12, 12));
    assert!((f.image.get(0, 0) - Vec3::ONE).abs().max_element() < 1e-5, "{}", f.image.get(0, 0));
}

#[test]
fn a_diffuse_plane_under_a_constant_sky_reflects_albedo_times_the_sky() {
    // A 40 x 40 plane seen from above sees nothing but the sky's upper hemisphere: radiance
    // albedo × L exactly, whatever the sample (its bounce escapes or, at the last segment,
    // ends; the sky is found by BSDF sampling with full weight).
    let f = render(&format!(
        "[output]\nresolution = [16, 16]\n[render]\nspp = 4\nmax_depth = 2\n{CAMERA_ABOVE}\
         [environment]\nradiance = [0.5, 1.0, 2.0]\n\
         [[material]]\nname = \"m\"\nalbedo = [0.6, 0.3, 0.25]\n\
         [[mesh]]\nshape = \"plane\"\nmaterial = \"m\"\ntransform = {{ scale = 20 }}\n"
    ));
    let want = Vec3::new(0.6 * 0.5, 0.3, 0.25 * 2.0);
    for p in &f.image.pixels {
        assert!((*p - want).abs().max_element() < 2e-6, "{p} against {want}");
    }
}

#[test]
fn a_diffuse_plane_under_a_sun_reads_albedo_over_pi_times_e_cos() {
    // A delta sun of irradiance E at 60 degrees from the zenith, a black sky: every pixel of
    // the plane is albedo / π × E × cos 60° (one shadow ray, nothing above the plane).
    let f = render(&format!(
        "[output]\nresolution = [16, 16]\n[render]\nspp = 2\nmax_depth = 2\n{CAMERA_ABOVE}\
         [[light]]\ntype = \"directional\"\ndirection = [0.8660254, -0.5, 0]\ncolor = [2, 3, 4]\n\
         [[material]]\nname = \"m\"\nalbedo = [0.5, 0.5, 0.5]\n\
         [[mesh]]\nshape = \"plane\"\nmaterial = \"m\"\ntransform = {{ scale = 20 }}\n"
    ));
    let want = Vec3::new(2.0, 3.0, 4.0) * (0.5 / std::f32::consts::PI * 0.5);
    for p in &f.image.pixels {
        assert!((*p - want).abs().max_element() < 1e-5, "{p} against {want}");
    }
}
