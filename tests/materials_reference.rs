//! The material kits of the shared benchmark (scenes/materials/*: conductors, glass, an HDR
//! environment map, a texture, point and sun lights) against Mitsuba 3's references
//! (tests/data/materials/<kit>/reference.exr, 10,000+ spp; copied with their spp tables from
//! shared/bench/materials beside the repository). At the kit's resolution and 256 spp: every channel mean within
//! 1 % (2 % for cornell-glass-metal, whose caustics converge slowly), and an RMSE at most 1.2x
//! Mitsuba's own at 256 spp (the lower of its llvm_ad_rgb and scalar_rgb rows). For
//! spheres-envmap, whose error is almost all in a few sun highlights and caustics
//! (`variance_share_of_top_pixels` in its reference.json), the kit's masked RMSE (the 1 % of
//! pixels with the largest reference standard error left out, the same pixels for every
//! renderer) is the one compared, as its README says.

mod common;
use common::*;

struct Kit {
    name: &'static str,
    mean_tolerance: f32,
    /// Mitsuba 3.9.1's RMSE at 256 spp (mitsuba-spp-table.md), and whether it is the masked one.
    mitsuba_rmse: f64,
    masked: bool,
}

fn check(kit: Kit) {
    let dir = repo().join("scenes/materials").join(kit.name);
    let scene = bake::io::load_scene(&dir.join(format!("{}.toml", kit.name))).unwrap();
    assert_eq!(scene.render.spp, 256);
    let data = repo().join("tests/data/materials").join(kit.name);
    let reference = bake::output::read_exr(&data.join("reference.exr")).unwrap();
    let stderr = bake::output::read_exr(&data.join("reference-stderr.exr")).unwrap();
    let img = render_scene(&scene, 0);
    assert_eq!((img.width, img.height), (reference.width, reference.height));
    let (m, r) = (img.mean(), reference.mean());
    // The masked one leaves out the 1 % of pixels with the largest reference standard error
    // (max over channels), as `exr_rmse.py --mask-top 0.01`.
    let plain = bake::compare::rmse(&img, &reference).unwrap();
    let masked = bake::compare::rmse_masked(&img, &reference, &stderr, 0.01).unwrap();
    eprintln!(
        "{}: mean {m} (Mitsuba {r}), RMSE {plain:.5}, masked {masked:.5} (Mitsuba 256 spp: {} {:.5})",
        kit.name,
        if kit.masked { "masked" } else { "plain" },
        kit.mitsuba_rmse
    );
    for k in 0..3 {
        let rel = (m[k] - r[k]).abs() / r[k];
        assert!(
            rel < kit.mean_tolerance,
            "{}: channel {k} mean {} vs Mitsuba {} ({:.2}% off)",
            kit.name,
            m[k],
            r[k],
            rel * 100.0
        );
    }
    let e = if kit.masked { masked } else { plain };
    assert!(e <= 1.2 * kit.mitsuba_rmse, "{}: RMSE {e:.5} above 1.2 x Mitsuba's {:.5}", kit.name, kit.mitsuba_rmse);
}

#[test]
fn lights_texture_matches_mitsuba() {
    check(Kit { name: "lights-texture", mean_tolerance: 0.01, mitsuba_rmse: 0.00417, masked: false });
}

#[test]
fn cornell_glass_metal_matches_mitsuba() {
    check(Kit { name: "cornell-glass-metal", mean_tolerance: 0.02, mitsuba_rmse: 0.02045, masked: false });
}

#[test]
fn spheres_envmap_matches_mitsuba() {
    check(Kit { name: "spheres-envmap", mean_tolerance: 0.01, mitsuba_rmse: 0.07183, masked: true });
}

#[test]
fn thinlens_matches_mitsuba() {
    check(Kit { name: "thinlens", mean_tolerance: 0.01, mitsuba_rmse: 0.01261, masked: false });
}
