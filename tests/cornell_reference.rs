//! The Cornell box against Mitsuba 3's reference render (tests/data/reference.exr, 5,632 spp;
//! see tests/data/README.md): per-channel image means within 1 %, and RMSE at 256 spp no
//! worse than 1.2x Mitsuba's own at 256 spp (0.01421, llvm_ad_rgb, the lower of its two
//! variants; tests/data/mitsuba-spp-table.md).

mod common;
use common::*;

#[test]
fn cornell_box_matches_mitsuba_reference() {
    let scene = bake::io::load_scene(&repo().join("scenes/cornell-box/cornell-box.toml")).unwrap();
    assert_eq!((scene.output.width, scene.output.height, scene.render.spp), (256, 256, 256));
    let reference = bake::output::read_exr(&repo().join("tests/data/reference.exr")).unwrap();
    let img = render_scene(&scene, 0);
    let (m, r) = (img.mean(), reference.mean());
    for k in 0..3 {
        let rel = (m[k] - r[k]).abs() / r[k];
        assert!(rel < 0.01, "channel {k}: mean {} vs reference {} ({:.3}% off)", m[k], r[k], rel * 100.0);
    }
    let rmse = bake::compare::rmse(&img, &reference).unwrap();
    eprintln!("Cornell box 256 spp: mean {m} (reference {r}), RMSE {rmse:.5} (Mitsuba 256 spp: 0.01421)");
    assert!(rmse <= 1.2 * 0.01421, "RMSE {rmse}");
}
