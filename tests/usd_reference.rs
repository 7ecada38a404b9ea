//! USD stages read by bake against Pixar's own library (usd-core 26.11): world-space points
//! of every mesh and every point-instancer instance at every reference time, and camera
//! matrices and intrinsics, through the real command (`bake FILE --no-render --times ...
//! --export-geometry / --export-cameras`). References and tolerances:
//! tests/data/usd/refs/README.md (copied from the shared references/usd beside the repository), stages from
//! the shared assets/usd (copied to tests/data/usd/assets). The references are in stage units and axes; bake's output is in
//! metres, +Y up: a reference point maps by `mpu · p`, and for a Z-up stage
//! `(x, y, z) → (x, z, −y)` (that README's "Conventions").

mod common;

use std::path::{Path, PathBuf};

use common::{bake, repo, stderr};
use glam::{DMat4, DVec3};

/// Reads `path`, or `path.gz` where the reference is stored compressed (the larger arrays).
fn npy(path: &Path) -> (Vec<usize>, Vec<f64>) {
    let gz = path.with_extension("npy.gz");
    let b = if !path.exists() && gz.exists() {
        let mut b = Vec::new();
        let file = std::fs::File::open(&gz).unwrap_or_else(|e| panic!("{}: {e}", gz.display()));
        std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(file), &mut b).unwrap();
        b
    } else {
        std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    };
    assert!(&b[..6] == b"\x93NUMPY", "npy expected");
    let (h, start) = if b[6] == 1 {
        (u16::from_le_bytes([b[8], b[9]]) as usize, 10)
    } else {
        (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12)
    };
    let header = std::str::from_utf8(&b[start..start + h]).unwrap();
    assert!(header.contains("'fortran_order': False"));
    let s = &header[header.find("'shape': (").unwrap() + 10..];
    let shape: Vec<usize> = s[..s.find(')').unwrap()].split(',').filter_map(|x| x.trim().parse().ok()).collect();
    let body = &b[start + h..];
    let data = if header.contains("'<f8'") {
        body.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()
    } else {
        assert!(header.contains("'<f4'"));
        body.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64).collect()
    };
    (shape, data)
}

fn sanitize(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || "_-.".contains(c) { c } else { '_' }).collect()
}

fn data() -> PathBuf {
    repo().join("tests/data/usd")
}

/// The stage's frame mapped into bake's (metres, +Y up).
fn to_bake(meta: &serde_json::Value) -> DMat4 {
    let mpu = meta["stage"]["metersPerUnit"].as_f64().unwrap_or(0.01);
    let axes = if meta["stage"]["upAxis"] == "Z" {
        DMat4::from_rotation_x(-std::f64::consts::FRAC_PI_2)
    } else {
        DMat4::IDENTITY
    };
    DMat4::from_scale(DVec3::splat(mpu)) * axes
}

struct Run {
    meta: serde_json::Value,
    dir: tempfile::TempDir,
    times: Vec<f64>,
    root: DMat4,
}

/// Exports every mesh of `file` at the reference times of `refs`.
fn export(file: &str, refs: &str, extra: &[&str]) -> Run {
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data().join("refs").join(refs).join("meta.json")).unwrap())
            .unwrap();
    let times: Vec<f64> =
        meta["times"].as_array().unwrap().iter().map(|t| t["seconds"].as_f64().unwrap_or(0.0)).collect();
    let dir = tempfile::tempdir().unwrap();
    let stage = data().join("assets").join(file);
    let times_arg = times.iter().map(|t| format!("{t:?}")).collect::<Vec<_>>().join(",");
    let mut args = vec![
        stage.to_str().unwrap(),
        "--no-render",
        "--quiet",
        "--times",
        &times_arg,
        "--export-geometry",
        "g/{mesh}_{frame}.ply",
    ];
    args.extend_from_slice(extra);
    let out = bake(dir.path(), &args);
    assert!(out.status.success(), "{file}: {}", stderr(&out));
    let root = to_bake(&meta);
    Run { meta, dir, times, root }
}

impl Run {
    fn ply(&self, mesh: &str, ti: usize) -> Option<Vec<glam::Vec3>> {
        let f = self.dir.path().join(format!("g/{mesh}_{ti}.ply"));
        let bytes = std::fs::read(&f).ok()?;
        Some(bake::output::geometry::read_ply_positions(&bytes).expect("a PLY bake wrote"))
    }
}

/// Largest |difference| per coordinate over `rows` (reference rows `offset..`) at time `ti`,
/// and the bounding-box diagonal of the reference (in metres) over all times.
fn diagonal(p: &[f64], root: DMat4) -> f64 {
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for c in p.chunks_exact(3) {
        let v = root.transform_point3(DVec3::new(c[0], c[1], c[2]));
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    (hi - lo).length()
}

/// Checks every drawn mesh's points against `points.npy`; returns the report line.
/// `between` is the tolerance (times the diagonal) at the rows between authored times.
fn check_points(file: &str, refs: &str, skipped: &[&str], between: f64) -> String {
    let run = export(file, refs, &[]);
    let (shape, p) = npy(&data().join("refs").join(refs).join("points.npy"));
    let (nt, nv) = (shape[0], shape[1]);
    assert_eq!(nt, run.times.len());
    let diag = diagonal(&p, run.root);
    let tol = 1e-5 * diag;
    // Worst |diff| at rows between authored times and at authored rows.
    let mut worst = [0.0f64; 2];
    let mut meshes = 0;
    for m in run.meta["meshes"].as_array().unwrap() {
        let path = m["path"].as_str().unwrap();
        let name = sanitize(path.trim_start_matches('/'));
        let (offset, count) = (m["offset"].as_u64().unwrap() as usize, m["count"].as_u64().unwrap() as usize);
        if skipped.contains(&path) {
            assert!(run.ply(&name, 0).is_none(), "{file}: {path} should have been skipped as broken");
            continue;
        }
        meshes += 1;
        for ti in 0..nt {
            let authored = run.meta["times"][ti]["authored"].as_bool().unwrap_or(true);
            let tol = if authored { tol } else { between * diag };
            let got = run.ply(&name, ti).unwrap_or_else(|| panic!("{file}: no export of {path} ({name})"));
            // A point count that changes over time: bake keeps the first sample's topology
            // (and says so); compare the time where the reference has that count.
            let varying = m
                .get("count_per_time")
                .and_then(|c| c.as_array())
                .map(|c| c.iter().map(|v| v.as_u64().unwrap() as usize).collect::<Vec<_>>());
            match &varying {
                Some(c) if c[ti] != got.len() => continue,
                Some(_) => {}
                None => assert_eq!(got.len(), count, "{file}: {path} point count"),
            }
            for (i, g) in got.iter().enumerate() {
                let r = &p[(ti * nv + offset + i) * 3..][..3];
                let e = run.root.transform_point3(DVec3::new(r[0], r[1], r[2]));
                if !e.is_finite() {
                    continue;
                }
                let d = (g.as_dvec3() - e).abs().max_element();
                assert!(
                    d <= tol,
                    "{file}: {path} point {i} at t = {} s: {g} vs usd-core {e} (|diff| {d:.3e} > {tol:.3e})",
                    run.times[ti]
                );
                worst[authored as usize] = worst[authored as usize].max(d);
            }
        }
    }
    assert!(meshes > 0, "{file}: no mesh compared");
    format!(
        "{file:<40} {meshes:>3} meshes x {nt:>2} times: max {:.2e} x diagonal at authored times, {:.2e} between",
        worst[1] / diag,
        worst[0] / diag
    )
}

#[test]
fn points_match_usd_core_on_rigid_and_baked_stages() {
    let cases: &[(&str, &str, &[&str])] = &[
        ("handmade/xform_ops.usda", "xform_ops", &[]),
        ("handmade/units_zup_cm.usda", "units_zup_cm", &[]),
        ("handmade/camera_lights.usda", "camera_lights", &[]),
        ("handmade/composition.usda", "composition", &[]),
        ("handmade/composition_part.usda", "composition_part", &[]),
        ("handmade/composition_sublayer.usda", "composition_sublayer", &[]),
        ("handmade/materials_subsets.usda", "materials_subsets", &[]),
        // Meshes that cannot be drawn are skipped with a warning; the rest load (bad
        // primvars dropped, short faces skipped, a missing op or material reported).
        (
            "handmade/invalid_mesh.usda",
            "invalid_mesh",
            &[
                "/World/Bad/IndexOutOfRange",
                "/World/Bad/CountMismatch",
                "/World/Bad/NegativeIndex",
                "/World/Bad/NanPoint",
            ],
        ),
        ("blender/BoxAnimated/BoxAnimated.usdc", "BoxAnimated", &[]),
        ("blender/RiggedFigure/RiggedFigure_baked.usdc", "RiggedFigure_baked", &[]),
        ("blender/EmissiveStrengthTest/EmissiveStrengthTest.usdc", "EmissiveStrengthTest", &[]),
        ("blender/TextureTransformTest/TextureTransformTest.usdc", "TextureTransformTest", &[]),
        ("blender/WaterBottle/WaterBottle.usdz", "WaterBottle", &[]),
    ];
    let mut report = String::new();
    for (file, refs, skipped) in cases {
        report += &check_points(file, refs, skipped, 1e-5);
        report.push('\n');
    }
    eprintln!("{report}");
}

#[test]
fn skinned_points_match_usd_core() {
    // skel_handmade's SkelAnimation scales are half3: between samples USD rounds the
    // interpolated value to half precision, bake does not (the references' README allows
    // 1e-4 of the diagonal there).
    for (file, refs, between) in [
        ("blender/CesiumMan/CesiumMan.usdc", "CesiumMan", 1e-5),
        ("blender/RiggedFigure/RiggedFigure.usda", "RiggedFigure", 1e-5),
        ("blender/RiggedSimple/RiggedSimple.usdc", "RiggedSimple", 1e-5),
        ("blender/AnimatedMorphCube/AnimatedMorphCube.usdc", "AnimatedMorphCube", 1e-5),
        ("handmade/skel_handmade.usda", "skel_handmade", 1e-4),
    ] {
        eprintln!("{}", check_points(file, refs, &[], between));
    }
}

#[test]
fn point_instancer_instances_match_usd_core() {
    let run = export("handmade/instancer.usdc", "instancer", &[]);
    let (shape, p) = npy(&data().join("refs/instancer/instance_points.npy"));
    let (nt, nv) = (shape[0], shape[1]);
    let diag = diagonal(&p, run.root);
    let mut worst = [0.0f64; 2];
    let mut compared = 0;
    for inst in run.meta["instancers"].as_array().unwrap() {
        let base = sanitize(inst["path"].as_str().unwrap().trim_start_matches('/'));
        let protos: Vec<Vec<String>> = inst["prototype_meshes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                m.as_array().unwrap().iter().map(|s| sanitize(s.as_str().unwrap().trim_start_matches('/'))).collect()
            })
            .collect();
        let n = inst["n_instances"].as_u64().unwrap() as usize;
        for ti in 0..nt {
            let sample = &inst["samples"][ti];
            let proto: Vec<usize> =
                sample["protoIndices"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
            // An empty mask: every instance visible (the Ring has no invisibleIds).
            let mut mask: Vec<bool> = sample["mask"].as_array().unwrap().iter().map(|v| v.as_bool().unwrap()).collect();
            if mask.is_empty() {
                mask = vec![true; n];
            }
            assert_eq!(mask.len(), n);
            let authored = run.meta["times"][ti]["authored"].as_bool().unwrap();
            // Half-precision orientations interpolate to within 5e-3 of the diagonal at the
            // midpoints (README "Tolerances"); 1e-5 at authored times.
            let tol = if authored { 1e-5 } else { 5e-3 } * diag;
            let mut row = inst["point_offset"].as_u64().unwrap() as usize;
            for i in 0..n {
                for mesh in &protos[proto[i]] {
                    let name = format!("{base}.{i}.{mesh}");
                    let got = run.ply(&name, ti);
                    let count = match (&got, mask[i]) {
                        (Some(g), true) => g.len(),
                        (None, false) => {
                            // Invisible: not placed; its rows are skipped by the count of a
                            // visible instance of the same prototype.
                            let other = (0..n).find(|&j| mask[j] && proto[j] == proto[i]).expect("a visible twin");
                            run.ply(&format!("{base}.{other}.{mesh}"), ti).unwrap().len()
                        }
                        (g, m) => panic!("{name}: exported {} but visible {m}", g.is_some()),
                    };
                    if let Some(g) = got {
                        for (k, v) in g.iter().enumerate() {
                            let r = &p[(ti * nv + row + k) * 3..][..3];
                            let e = run.root.transform_point3(DVec3::new(r[0], r[1], r[2]));
                            let d = (v.as_dvec3() - e).abs().max_element();
                            assert!(
                                d <= tol,
                                "{name} point {k} at t = {}: {v} vs {e} ({d:.3e} > {tol:.3e})",
                                run.times[ti]
                            );
                            worst[authored as usize] = worst[authored as usize].max(d / diag);
                            compared += 1;
                        }
                    }
                    row += count;
                }
            }
            assert_eq!(
                row,
                inst["point_offset"].as_u64().unwrap() as usize + inst["n_instance_points"].as_u64().unwrap() as usize
            );
        }
    }
    eprintln!(
        "instancer: {compared} points, max {:.2e} x diagonal at authored times, {:.2e} between",
        worst[1], worst[0]
    );
}

/// Rows of a row-major 4x4 as bake's column-vector matrix.
fn mat(rows: &serde_json::Value) -> DMat4 {
    let r: Vec<f64> = rows
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|row| row.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
        .collect();
    DMat4::from_cols_array(&r.try_into().unwrap()).transpose()
}

#[test]
fn cameras_match_usd_core() {
    for (file, refs) in
        [("handmade/camera_lights.usda", "camera_lights"), ("handmade/units_zup_cm.usda", "units_zup_cm")]
    {
        let run = export(file, refs, &["--export-cameras", "cams.json"]);
        let cams: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.dir.path().join("cams.json")).unwrap()).unwrap();
        // The stage's first camera is the one bake renders through.
        let cam = &run.meta["cameras"][0];
        let samples = cam["samples"].as_array().unwrap();
        let h = cams["height"].as_f64().unwrap();
        let mut worst = (0.0f64, 0.0f64);
        for (ti, t) in run.times.iter().enumerate() {
            let code = run.meta["times"][ti]["time_code"].as_f64().unwrap_or(0.0);
            let Some(s) = samples.iter().find(|s| s["time_code"].as_f64().unwrap_or(0.0) == code) else { continue };
            assert!((cams["frames"][ti]["time"].as_f64().unwrap() - t).abs() < 1e-12);
            let frame = &cams["frames"][ti];
            // camera-to-world: the reference's rotation and its translation in metres.
            let w = DMat4::from_cols_array(
                &s["world"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect::<Vec<_>>()
                    .try_into()
                    .unwrap(),
            );
            let m = run.root * w;
            let (_, rot, tr) = m.to_scale_rotation_translation();
            let expect = DMat4::from_rotation_translation(rot, tr);
            let got = mat(&frame["camera_to_world_opengl"]);
            let d = (0..16).map(|k| (got.to_cols_array()[k] - expect.to_cols_array()[k]).abs()).fold(0.0, f64::max);
            assert!(d <= 1e-6 * (1.0 + tr.length()), "{file} at {t} s: camera-to-world\n{got}\nvs usd-core\n{expect}");
            worst.0 = worst.0.max(d);
            // Vertical focal length in pixels: focalLength · H / verticalAperture.
            let fy_ref = s["focalLength"].as_f64().unwrap() * h / s["verticalAperture"].as_f64().unwrap();
            let fy = frame["fy"].as_f64().unwrap();
            let rel = (fy - fy_ref).abs() / fy_ref;
            assert!(rel <= 1e-6, "{file} at {t} s: fy {fy} vs usd-core {fy_ref}");
            worst.1 = worst.1.max(rel);
            // The principal point: the aperture offsets move the film window (usd-core's
            // cx = W/2 - W hOffset / hAperture, cy = H/2 + H vOffset / vAperture, in corner
            // coordinates; bake's are OpenCV's, half a pixel less).
            let wpx = cams["width"].as_f64().unwrap();
            let (ha, va) = (s["horizontalAperture"].as_f64().unwrap(), s["verticalAperture"].as_f64().unwrap());
            let cx_ref = wpx / 2.0 - wpx * s["horizontalApertureOffset"].as_f64().unwrap() / ha - 0.5;
            let cy_ref = h / 2.0 + h * s["verticalApertureOffset"].as_f64().unwrap() / va - 0.5;
            let (cx, cy) = (frame["cx"].as_f64().unwrap(), frame["cy"].as_f64().unwrap());
            assert!(
                (cx - cx_ref).abs() < 1e-6 * wpx && (cy - cy_ref).abs() < 1e-6 * wpx,
                "{file} at {t} s: principal point ({cx}, {cy}) vs usd-core ({cx_ref}, {cy_ref})"
            );
            // The thin lens: aperture radius = focal length (scene units) / fStop / 2, metres.
            if let Some(dia) = s["lens_aperture_diameter_scene_units"].as_f64() {
                let mpu = run.meta["stage"]["metersPerUnit"].as_f64().unwrap();
                let r = frame["aperture_radius"].as_f64().unwrap();
                assert!(
                    (r - dia / 2.0 * mpu).abs() <= 1e-6 * r.max(1e-9),
                    "{file}: aperture radius {r} vs {}",
                    dia / 2.0 * mpu
                );
                let fd = frame["focus_distance"].as_f64().unwrap();
                let fd_ref = s["focusDistance"].as_f64().unwrap() * mpu;
                assert!((fd - fd_ref).abs() <= 1e-6 * fd_ref, "{file}: focus distance {fd} vs {fd_ref}");
            }
        }
        eprintln!("{file}: camera-to-world max {:.2e}, fy max relative {:.2e}", worst.0, worst.1);
    }
}

#[test]
fn malformed_files_exit_2_naming_the_file() {
    // The last two: what the usd_loader fuzz target found (time samples whose count runs past
    // the file, which openusd 0.6 allocated before reading; a token index read from the file
    // that openusd indexes with, and panics); an error like the others, no panic message.
    for f in [
        "handmade/malformed_syntax.usda",
        "handmade/malformed_truncated.usdc",
        "../fuzz/capacity_overflow.usdc",
        "../fuzz/token_index_in_metadata.usdc",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let path = data().join("assets").join(f);
        let out =
            bake(dir.path(), &[path.to_str().unwrap(), "--no-render", "--export-geometry", "g/{mesh}_{frame}.ply"]);
        assert_eq!(out.status.code(), Some(2), "{f}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(Path::new(f).file_name().unwrap().to_str().unwrap()), "{f}: {err}");
        assert!(!err.contains("panicked") && !err.contains("backtrace"), "{f}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{f}: one located error: {err}");
        if f.ends_with(".usda") {
            // The unclosed array of line 12 is found at the next line's first token.
            assert!(err.contains("line 13 column 9"), "{f}: where: {err}");
        }
    }
}

/// A glTF model exported to USD by Blender renders like the glTF itself: the same default
/// camera (framing the same animated bounds), sun and sky, through each loader. Metric: the
/// golden one (`bake::compare`: a pixel fails beyond 0.016 in any sRGB channel; at most 1 %
/// may fail), here with the same seed so only the scenes can differ.
#[test]
fn a_blender_usd_export_renders_like_its_gltf() {
    for (usd, gltf, frames) in [
        ("blender/BoxAnimated/BoxAnimated.usdc", "tests/data/gltf/BoxAnimated/BoxAnimated.gltf", "10..=10"),
        ("blender/CesiumMan/CesiumMan.usdc", "tests/data/gltf/CesiumMan/CesiumMan.glb", "12..=12"),
        ("blender/RiggedFigure/RiggedFigure.usda", "tests/data/gltf/RiggedFigure/RiggedFigure.glb", "10..=10"),
        (
            "blender/AnimatedMorphCube/AnimatedMorphCube.usdc",
            "tests/data/gltf/AnimatedMorphCube/AnimatedMorphCube.gltf",
            "24..=24",
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let mut images = Vec::new();
        for (k, f) in [data().join("assets").join(usd), repo().join(gltf)].iter().enumerate() {
            let out = format!("r{k}_{{frame}}.png");
            let o = bake(
                dir.path(),
                &[f.to_str().unwrap(), "--frames", frames, "--resolution", "96x54", "--spp", "16", "--output", &out],
            );
            assert!(o.status.success(), "{}: {}", f.display(), stderr(&o));
            let frame = frames.split("..=").next().unwrap();
            images.push(bake::output::read_png(&dir.path().join(format!("r{k}_{frame}.png"))).unwrap());
        }
        let d = bake::compare::diff(&images[0], &images[1], 0.016).unwrap();
        eprintln!("{usd}: {:.3}% of pixels beyond 0.016, mean |diff| {:.5}", d.failing_fraction * 100.0, d.mean_abs);
        assert!(d.failing_fraction <= 0.01, "{usd} vs {gltf}: {:.2}% of pixels differ", d.failing_fraction * 100.0);
    }
}

/// `[[usd]]` in a TOML scene: the same skinned stage twice, once as is and once moved and
/// retimed (`time_offset`, `speed`, `loop`), gives the points `bake CesiumMan.usdc` gives at
/// the mapped times (checked above against usd-core), moved.
#[test]
fn a_toml_scene_places_and_retimes_a_usd_stage() {
    let dir = tempfile::tempdir().unwrap();
    let stage = data().join("assets/blender/CesiumMan/CesiumMan.usdc");
    let scene = format!(
        "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0.5, 0]\n\
         [[usd]]\nfile = {stage:?}\n\
         [[usd]]\nname = \"late\"\nfile = {stage:?}\ntransform = {{ translation = [2, 0, 0.5] }}\n\
         time_offset = 0.5\nspeed = 2.0\nloop = \"loop\"\n"
    );
    std::fs::write(dir.path().join("s.toml"), scene).unwrap();
    let run = |args: &[&str]| {
        let out = bake(dir.path(), args);
        assert!(out.status.success(), "{}", stderr(&out));
    };
    // Scene times, and where the late copy is in its 0..2 s walk: (t − 0.5) × 2 wrapped.
    let (scene_t, late_t) = ("0.75,1.5,2.0", "0.5,0.0,1.0");
    run(&["s.toml", "--no-render", "--quiet", "--times", scene_t, "--export-geometry", "s/{mesh}_{frame}.ply"]);
    let st = stage.to_str().unwrap();
    run(&[st, "--no-render", "--quiet", "--times", scene_t, "--export-geometry", "d/{mesh}_{frame}.ply"]);
    run(&[st, "--no-render", "--quiet", "--times", late_t, "--export-geometry", "l/{mesh}_{frame}.ply"]);
    let read = |f: String| {
        let bytes = std::fs::read(dir.path().join(&f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        bake::output::geometry::read_ply_positions(&bytes).unwrap()
    };
    let mesh = "root_Node_0_Armature_Cesium_Man_Cesium_Man";
    let shift = glam::Vec3::new(2.0, 0.0, 0.5);
    for k in 0..3 {
        let (a, b) = (read(format!("s/CesiumMan.{mesh}_{k}.ply")), read(format!("d/{mesh}_{k}.ply")));
        let (c, d) = (read(format!("s/late.{mesh}_{k}.ply")), read(format!("l/{mesh}_{k}.ply")));
        assert!(a.len() == b.len() && c.len() == d.len() && !a.is_empty());
        let worst_a = a.iter().zip(&b).map(|(p, q)| (*p - *q).abs().max_element()).fold(0.0, f32::max);
        let worst_c = c.iter().zip(&d).map(|(p, q)| (*p - (*q + shift)).abs().max_element()).fold(0.0, f32::max);
        assert!(worst_a == 0.0, "time {k}: the unplaced stage is the stage itself ({worst_a})");
        assert!(worst_c < 1e-5, "time {k}: the placed, retimed stage is off by {worst_c} m");
        // The walk moves: the two copies differ at the same scene time beyond the shift.
        let apart = a.iter().zip(&c).map(|(p, q)| (*q - *p - shift).abs().max_element()).fold(0.0, f32::max);
        assert!(apart > 1e-2, "time {k}: the copies should be at different poses");
    }
}

/// Found by the fuzz target: an inherits path literal ending in `}` (malformed: no variant
/// selection opens it). openusd 0.6 gave such a path itself as parent, and composition's
/// ancestor walk grew a list until memory ran out; the vendored `Path::parent` always
/// shortens. The stage loads with its transform; the run is killed (and the test fails)
/// if it has not finished in a minute.
#[test]
fn a_malformed_path_literal_does_not_hang_composition() {
    let dir = tempfile::tempdir().unwrap();
    let path = data().join("fuzz/path_ending_in_brace.usda");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_bake"))
        .args([path.to_str().unwrap(), "--no-render", "--export-transforms", "t.json"])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > std::time::Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("still composing after a minute");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert!(status.success());
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("t.json")).unwrap()).unwrap();
    let world = &json["frames"][0]["nodes"]["/World/A"]["world"];
    let t: Vec<f64> = (12..15).map(|i| world[i].as_f64().unwrap()).collect();
    assert!((t[0] - 0.01).abs() < 1e-9 && (t[1] - 0.02).abs() < 1e-9 && (t[2] - 0.03).abs() < 1e-9, "{t:?}");
}

/// Nesting is file data: dictionaries 100,000 deep overflowed the stack of openusd 0.6's
/// recursive-descent `.usda` parser (an abort); the vendored parser stops at 256 open blocks
/// (vendor/openusd/PATCHES.md), while a prim hierarchy 200 deep still loads.
#[test]
fn deeply_nested_usda_is_an_error_not_a_stack_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let n = 100_000;
    let dict = format!("{}{{}}{}", "{ dictionary a = ".repeat(n), " }".repeat(n));
    std::fs::write(dir.path().join("deep.usda"), format!("#usda 1.0\n(\n    customLayerData = {dict}\n)\n")).unwrap();
    let out = bake(dir.path(), &["deep.usda", "--no-render", "--export-transforms", "t.json"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("nested deeper than 256"), "{}", stderr(&out));

    let depth = 200;
    let mut tall = String::from("#usda 1.0\n");
    for i in 0..depth {
        tall += &format!(
            "def Xform \"P{i}\" {{\n double3 xformOp:translate = (0, 1, 0)\n uniform token[] xformOpOrder = [\"xformOp:translate\"]\n"
        );
    }
    tall += "def Mesh \"M\" { int[] faceVertexCounts = [3]\n int[] faceVertexIndices = [0, 1, 2]\n point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)] }\n";
    tall += &"}\n".repeat(depth);
    std::fs::write(dir.path().join("tall.usda"), tall).unwrap();
    let out = bake(dir.path(), &["tall.usda", "--no-render", "--export-geometry", "m_{frame}.ply"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let points =
        bake::output::geometry::read_ply_positions(&std::fs::read(dir.path().join("m_0.ply")).unwrap()).unwrap();
    // 200 translations of one unit in Y, in centimetres (no metersPerUnit: USD's 0.01).
    assert!((points[0] - glam::Vec3::new(0.0, 2.0, 0.0)).abs().max_element() < 1e-5, "{:?}", points[0]);
}

/// Found by the usd_loader fuzz target: a `.usdc` whose TOKENS section declares an
/// uncompressed size of 7.9e18 bytes. openusd 0.6 allocated that size before checking it
/// against the file, and a failed allocation aborts the process (it cannot be caught as a
/// panic can); the vendored openusd bounds it by the block's size and LZ4's largest ratio
/// (vendor/openusd/PATCHES.md), so it is an error naming the section.
#[test]
fn a_usdc_declaring_more_memory_than_exists_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let path = data().join("fuzz/alloc_from_token_count.usdc");
    let out = bake(dir.path(), &[path.to_str().unwrap(), "--no-render", "--export-geometry", "g/{mesh}_{frame}.ply"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("alloc_from_token_count.usdc") && err.contains("TOKENS section"), "{err}");
}

/// Also found by the fuzz target: a relationship's target list (read when it is asked for,
/// long after the headers) whose count asks for 1.1e15 bytes. The vendored openusd's
/// `read_vec` grows as elements arrive instead of allocating the count
/// (vendor/openusd/PATCHES.md), so the short read is an error naming the relationship.
#[test]
fn a_usdc_array_larger_than_memory_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let path = data().join("fuzz/alloc_from_array_count.usdc");
    let out = bake(dir.path(), &[path.to_str().unwrap(), "--no-render", "--export-geometry", "g/{mesh}_{frame}.ply"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("alloc_from_array_count.usdc") && err.contains("</root/All/All.material:binding>"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn orthographic_camera_matches_usd_core() {
    // camera_lights' "Ortho" camera (its authored values, copied), alone on a stage:
    // looking straight down from y = 20 with apertures 100 x 56.25, i.e. a view of
    // 10 x 5.625 scene units (usd-core's `ortho_view_size`).
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data().join("refs/camera_lights/meta.json")).unwrap()).unwrap();
    let cam = meta["cameras"].as_array().unwrap().iter().find(|c| c["path"] == "/World/Cameras/Ortho").unwrap();
    let s = &cam["samples"][0];
    assert_eq!(s["projection"], "orthographic");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("ortho.usda"),
        "#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = \"Y\"\n)\n\
         def Xform \"World\"\n{\n    def Camera \"Ortho\"\n    {\n\
         float2 clippingRange = (0.1, 100)\n        float horizontalAperture = 100\n\
         token projection = \"orthographic\"\n        float verticalAperture = 56.25\n\
         float xformOp:rotateX = -90\n        double3 xformOp:translate = (0, 20, 0)\n\
         uniform token[] xformOpOrder = [\"xformOp:translate\", \"xformOp:rotateX\"]\n    }\n\
         def Cube \"Box\"\n    {\n    }\n}\n",
    )
    .unwrap();
    let [w, h] = [0, 1].map(|k| s["resolution"][k].as_u64().unwrap());
    let res = format!("{w}x{h}");
    let out = bake(
        dir.path(),
        &["ortho.usda", "--no-render", "--quiet", "--resolution", &res, "--export-cameras", "cams.json"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let cams: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("cams.json")).unwrap()).unwrap();
    let f = &cams["frames"][0];
    assert_eq!(f["projection"], "orthographic");
    let view = s["ortho_view_size"][1].as_f64().unwrap();
    assert!((f["ortho_height"].as_f64().unwrap() - view).abs() < 1e-9, "{} vs {view}", f["ortho_height"]);
    for (k, key) in ["fx", "fy"].iter().enumerate() {
        let want = s["ortho_pixels_per_unit"][k].as_f64().unwrap();
        assert!((f[key].as_f64().unwrap() - want).abs() < 1e-9 * want, "{key} {} vs {want}", f[key]);
    }
    // usd-core's principal point is the image centre in corner coordinates; bake's cx, cy
    // are OpenCV's (pixel centres at integers).
    for (k, key) in ["cx", "cy"].iter().enumerate() {
        let want = s["principal_point"][k].as_f64().unwrap() - 0.5;
        assert!((f[key].as_f64().unwrap() - want).abs() < 1e-9, "{key} {} vs {want}", f[key]);
    }
    let world = DMat4::from_cols_array(
        &s["world"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect::<Vec<_>>().try_into().unwrap(),
    );
    let got = mat(&f["camera_to_world_opengl"]);
    let d = (0..16).map(|k| (got.to_cols_array()[k] - world.to_cols_array()[k]).abs()).fold(0.0, f64::max);
    assert!(d <= 1e-6, "camera-to-world\n{got}\nvs usd-core\n{world}");
}
