//! Adaptive sampling (`[render] adaptive_threshold`, Cycles' noise threshold): on the
//! Cornell box against Mitsuba's reference, it spends its samples where the error is (the
//! anti-aliased edges of the light) and beats uniform sampling at the same cost; the
//! `samples` AOV says where they went; the absolute metric spends them where an RMSE counts
//! them; frames stay bit-identical across threads and subsets.

mod common;
use common::*;
use std::fs;

fn cornell() -> bake::model::Scene {
    bake::io::load_scene(&repo().join("scenes/cornell-box/cornell-box.toml")).unwrap()
}

fn render(scene: &bake::model::Scene, aovs: &[bake::model::Aov]) -> bake::render::film::Frame {
    let settings = bake::render::Settings::new(&scene.render, &scene.output);
    render_frame_at_every_width(&bake::eval::World::at_frame(scene, 0), settings, aovs, 0)
}

#[test]
fn adaptive_sampling_beats_uniform_sampling_at_the_same_cost() {
    let reference = bake::output::read_exr(&repo().join("tests/data/reference.exr")).unwrap();
    let mut scene = cornell();
    scene.render.spp = 16;
    let uniform = render(&scene, &[]);
    scene.render.spp = 256;
    scene.render.adaptive_threshold = 0.05;
    scene.render.adaptive_min_spp = 16;
    let adaptive = render(&scene, &[bake::model::Aov::Samples]);

    let pixels = (256 * 256) as f64;
    let mean_spp = adaptive.stats.samples as f64 / pixels;
    let (ru, ra) = (
        bake::compare::rmse(&uniform.image, &reference).unwrap(),
        bake::compare::rmse(&adaptive.image, &reference).unwrap(),
    );
    eprintln!("uniform 16 spp: RMSE {ru:.5}; adaptive: {mean_spp:.2} spp on average, RMSE {ra:.5}");
    assert_eq!(uniform.stats.samples as f64, 16.0 * pixels);
    assert!(mean_spp < 1.15 * 16.0, "{mean_spp}");
    assert!(ra < 0.75 * ru, "adaptive RMSE {ra} vs uniform {ru}");
    // Stopping early must not bias the image: means within 1% of Mitsuba's.
    let (m, r) = (adaptive.image.mean(), reference.mean());
    for k in 0..3 {
        assert!((m[k] - r[k]).abs() < 0.01 * r[k], "channel {k}: {} vs {}", m[k], r[k]);
    }

    // The sample counts: most pixels stop at the first check; the light's edge goes on.
    let counts = &adaptive.layers[0].channels[0].1;
    let at = |x: usize, y: usize| counts[y * 256 + x];
    let first = counts.iter().filter(|&&c| c == 16.0).count() as f64 / pixels;
    assert!(first > 0.9, "{first} of the pixels stopped at 16 samples");
    assert!(counts.iter().all(|&c| [16.0, 32.0, 64.0, 128.0, 256.0].contains(&c)));
    // The light's image spans rows ~ 30..35 near the top, columns ~ 104..152: pixels of its
    // outline take 8x the first check's samples, and the flat middle of the back wall 16.
    let edge = (95..161).flat_map(|x| (25..41).map(move |y| (x, y))).map(|(x, y)| at(x, y)).fold(0.0f32, f32::max);
    assert!(edge >= 128.0, "{edge}");
    assert_eq!(at(128, 128), 16.0);
}

#[test]
fn the_absolute_metric_spends_samples_where_an_rmse_counts_them() {
    // Cycles' error is relative to the square root of the pixel's brightness, so it stops dark
    // pixels late and bright ones early; in linear radiance (`absolute`) the light's bright,
    // anti-aliased edge takes more of the samples and the dark corners fewer, which lowers an
    // RMSE against the reference at no more samples.
    let reference = bake::output::read_exr(&repo().join("tests/data/reference.exr")).unwrap();
    let mut scene = cornell();
    scene.render.spp = 128;
    scene.render.adaptive_min_spp = 16;
    let mut run = |metric, threshold| {
        scene.render.adaptive_metric = metric;
        scene.render.adaptive_threshold = threshold;
        let f = render(&scene, &[bake::model::Aov::Samples]);
        let rmse = bake::compare::rmse(&f.image, &reference).unwrap();
        (f.stats.samples as f64 / (256.0 * 256.0), rmse, f.layers[0].channels[0].1.clone())
    };
    let (spp_r, rmse_r, counts_r) = run(bake::model::AdaptiveMetric::Relative, 0.04);
    let (spp_a, rmse_a, counts_a) = run(bake::model::AdaptiveMetric::Absolute, 0.02);
    eprintln!("relative: {spp_r:.2} spp, RMSE {rmse_r:.5}; absolute: {spp_a:.2} spp, RMSE {rmse_a:.5}");
    assert!(spp_a <= spp_r && rmse_a < rmse_r);
    // Where the samples went: the light's outline (rows ~25..41, columns ~95..161, see above)
    // and the darkest tenth of the reference's pixels.
    let edge =
        |c: &[f32]| (95..161).flat_map(|x| (25..41).map(move |y| (x, y))).map(|(x, y)| c[y * 256 + x]).sum::<f32>();
    assert!(edge(&counts_a) > 1.1 * edge(&counts_r), "{} vs {}", edge(&counts_a), edge(&counts_r));
    let mut by_lum: Vec<(f32, usize)> =
        reference.pixels.iter().enumerate().map(|(i, p)| (p.x + p.y + p.z, i)).collect();
    by_lum.sort_by(|a, b| a.0.total_cmp(&b.0));
    let dark = |c: &[f32]| by_lum[..by_lum.len() / 10].iter().map(|&(_, i)| c[i]).sum::<f32>();
    assert!(dark(&counts_a) < dark(&counts_r), "{} vs {}", dark(&counts_a), dark(&counts_r));
}

#[test]
fn adaptive_frames_are_bit_identical_across_thread_counts_and_subsets() {
    let dir = tempfile::tempdir().unwrap();
    let src = repo().join("scenes/cornell-box");
    let text = fs::read_to_string(src.join("cornell-box.toml")).unwrap();
    let text = text
        .replace("[render]\n", "[render]\nadaptive_threshold = 0.05\nadaptive_min_spp = 4\n")
        .replace("file = \"", &format!("file = \"{}/", src.display()));
    let scene = dir.path().join("adaptive.toml");
    fs::write(&scene, text).unwrap();
    let s = scene.to_str().unwrap();
    for (threads, out, frames) in
        [("1", "t1/f_{frame}.exr", "0..3"), ("2", "t2/f_{frame}.exr", "0..3"), ("2", "sub/f_{frame}.exr", "2")]
    {
        let args =
            [s, "--spp", "64", "--resolution", "48x48", "--threads", threads, "--frames", frames, "-o", out, "-q"];
        let o = bake(dir.path(), &args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for f in 0..3 {
        let a = fs::read(dir.path().join(format!("t1/f_{f}.exr"))).unwrap();
        assert_eq!(a, fs::read(dir.path().join(format!("t2/f_{f}.exr"))).unwrap(), "frame {f}: 1 vs 2 threads");
        if f == 2 {
            assert_eq!(a, fs::read(dir.path().join("sub/f_2.exr")).unwrap(), "frame 2 alone differs");
        }
    }
}
