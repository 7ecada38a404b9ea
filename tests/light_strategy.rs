//! `[render] light_strategy`: sampling every light at each path vertex (`all`) against one
//! light picked by power (`one`). Both must estimate the same image (no light counted twice
//! or missed, the emissive triangles' pick and its MIS weights right); `all` must be less
//! noisy where delta lights throw shadows, against Mitsuba 3's reference of lights-texture.

mod common;
use bake::model::{Light, LightKind, LightStrategy};
use common::*;
use glam::Vec3;

fn with_strategy(scene: &bake::model::Scene, strategy: LightStrategy) -> bake::render::film::Image {
    let mut s = scene.clone();
    s.render.light_strategy = strategy;
    render_scene(&s, 0)
}

/// The Cornell box's area light with a point light and a sun added (through the open front):
/// the triangles are picked among themselves under `all`, among everything under `one`.
#[test]
fn all_and_one_estimate_the_same_image_with_area_point_and_sun_lights() {
    let mut scene = bake::io::load_scene(&repo().join("scenes/cornell-box/cornell-box.toml")).unwrap();
    scene.output.width = 48;
    scene.output.height = 48;
    scene.render.spp = 512;
    scene.lights.push(Light {
        kind: LightKind::Point { position: Vec3::new(150.0, 400.0, 200.0), intensity: Vec3::new(4e4, 3e4, 2e4) },
        node: None,
    });
    scene.lights.push(Light {
        kind: LightKind::Distant {
            direction: Vec3::new(0.2, 0.5, -1.0).normalize(),
            irradiance: Vec3::splat(0.3),
            angle: 0.0,
        },
        node: None,
    });
    let (one, all) = (with_strategy(&scene, LightStrategy::One), with_strategy(&scene, LightStrategy::All));
    let (a, b) = (one.mean(), all.mean());
    eprintln!("means: one {a}, all {b}");
    for k in 0..3 {
        let rel = (a[k] - b[k]).abs() / a[k];
        assert!(rel < 0.01, "channel {k}: one {} against all {} ({:.2}% apart)", a[k], b[k], rel * 100.0);
    }
    // Without the added lights, `all` is `one` (the triangles' table is the same): same bits.
    scene.lights.clear();
    scene.render.spp = 4;
    let (one, all) = (with_strategy(&scene, LightStrategy::One), with_strategy(&scene, LightStrategy::All));
    assert!(one.pixels == all.pixels, "area lights alone render differently under all");
}

#[test]
fn all_is_less_noisy_than_one_on_lights_texture() {
    let mut scene = bake::io::load_scene(&repo().join("scenes/materials/lights-texture/lights-texture.toml")).unwrap();
    scene.render.spp = 32;
    let reference = bake::output::read_exr(&repo().join("tests/data/materials/lights-texture/reference.exr")).unwrap();
    let r = reference.mean();
    let mut rmse = [0.0; 2];
    for (i, s) in [LightStrategy::One, LightStrategy::All].into_iter().enumerate() {
        let img = with_strategy(&scene, s);
        let m = img.mean();
        for k in 0..3 {
            let rel = (m[k] - r[k]).abs() / r[k];
            assert!(rel < 0.01, "{s:?}: channel {k} mean {} vs Mitsuba {} ({:.2}% off)", m[k], r[k], rel * 100.0);
        }
        rmse[i] = bake::compare::rmse(&img, &reference).unwrap();
    }
    eprintln!("lights-texture 32 spp: RMSE one {:.5}, all {:.5}", rmse[0], rmse[1]);
    // Measured 0.00359 against 0.00239: the pick between the two lights is most of the noise.
    assert!(rmse[1] < 0.8 * rmse[0], "RMSE all {:.5}, one {:.5}", rmse[1], rmse[0]);
}
