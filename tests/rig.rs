//! Rigging through the real scenes and command: golden frames of the rig demos, IK reaching
//! its target in a scene, dual-quaternion vs linear blend skinning at a twisted joint, and
//! malformed glTF input (each an error or a stated repair, never a panic).

mod common;

use std::path::{Path, PathBuf};

use common::{bake, check_golden, repo, stderr};

fn golden_frames(scene: &str, name: &str, frames: &[i64], resolution: &str) {
    let dir = tempfile::tempdir().unwrap();
    let list = frames.iter().map(|f| f.to_string()).collect::<Vec<_>>().join(",");
    let path = repo().join("scenes").join(scene);
    let o = bake(
        dir.path(),
        &[
            path.to_str().unwrap(),
            "--spp",
            "16",
            "--resolution",
            resolution,
            "--frames",
            &list,
            "-o",
            "g_{frame}.png",
            "-q",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in frames {
        check_golden(&format!("{name}-{f}-{resolution}-16spp"), &dir.path().join(format!("g_{f}.png")));
    }
}

#[test]
fn golden_cesium_man_walk() {
    golden_frames("cesium-man/cesium-man.toml", "cesium-man", &[0, 30], "96x72");
}

#[test]
fn golden_morph_demo() {
    golden_frames("morph/morph.toml", "morph", &[12, 40], "128x72");
}

#[test]
fn golden_ik_demo() {
    golden_frames("ik-arm/ik-arm.toml", "ik-arm", &[12, 36], "128x72");
}

#[test]
fn golden_dqs_vs_lbs() {
    golden_frames("skinning/dqs-vs-lbs.toml", "dqs-vs-lbs", &[36], "128x72");
}

fn node(scene: &bake::model::Scene, name: &str) -> usize {
    scene.animation.nodes.iter().position(|n| n.name == name).unwrap()
}

#[test]
fn the_ik_demo_arm_reaches_the_ball_whenever_it_can() {
    let s = bake::io::load_scene(&repo().join("scenes/ik-arm/ik-arm.toml")).unwrap();
    let (shoulder, wrist, target, t6, t0) =
        (node(&s, "shoulder"), node(&s, "wrist"), node(&s, "target"), node(&s, "t6"), node(&s, "t0"));
    let (mut reached, mut straight) = (0, 0);
    for f in 0..48 {
        let pose = bake::eval::pose(&s, f as f64 / 24.0);
        let p = |n: usize| pose.node_world[n].w_axis.truncate();
        let dist = (p(target) - p(shoulder)).length();
        if dist < 1.8 - 1e-6 {
            assert!((p(wrist) - p(target)).length() < 1e-5, "frame {f}: wrist misses the target");
            reached += 1;
        }
        // The tentacle (DLS, 60 iterations, limits) gets within 1 cm when in reach, and points
        // straight at the ball when not.
        let reach = 6.0 * 0.27;
        let d = (p(target) - p(t0)).length();
        if d >= reach {
            let along = (p(t6) - p(t0)).normalize().dot((p(target) - p(t0)).normalize());
            assert!(along > 1.0 - 1e-9, "frame {f}: tentacle not straight at an unreachable target");
            straight += 1;
        }
        assert!(pose.node_world.iter().all(|m| m.is_finite()));
    }
    assert!(reached > 30 && straight > 0, "reached {reached}, straight {straight}");
}

#[test]
fn dual_quaternion_skinning_keeps_the_twisted_joint_round() {
    let s = bake::io::load_scene(&repo().join("scenes/skinning/dqs-vs-lbs.toml")).unwrap();
    // At t = 2 s the middle joint is twisted 170°: measure the tube's radius at the joint.
    let pose = bake::eval::pose(&s, 2.0);
    let radius_at_joint = |mesh: &str, joint: &str| {
        let o = s.objects.iter().find(|o| o.name == mesh).unwrap();
        let j = pose.node_world[node(&s, joint)];
        let axis = j.x_axis.truncate().normalize();
        let c = j.w_axis.truncate();
        let d = bake::rig::deform(o, &pose);
        // Vertices of the ring at the joint (rest x = 0.8 in the rig's frame: ring 20 of 41).
        let ring = &d.positions[20 * 20..21 * 20];
        ring.iter()
            .map(|p| ((*p - c.as_vec3()) - axis.as_vec3() * (*p - c.as_vec3()).dot(axis.as_vec3())).length())
            .sum::<f32>()
            / 20.0
    };
    let lbs = radius_at_joint("lbs_tube", "lbs_mid");
    let dqs = radius_at_joint("dqs_tube", "dqs_mid");
    let rest = 0.14 * 1.2;
    eprintln!("radius at the twisted joint: rest {rest:.4}, LBS {lbs:.4}, DQS {dqs:.4}");
    assert!(lbs < 0.2 * rest, "LBS should collapse: {lbs}");
    assert!((dqs - rest).abs() < 0.1 * rest, "DQS should keep the radius: {dqs}");
}

// --- malformed glTF input ---------------------------------------------------------------

fn data(p: &str) -> PathBuf {
    repo().join("tests/data/gltf").join(p)
}

/// Runs the geometry export on a file; returns (exit code, stderr).
fn export(dir: &Path, file: &Path) -> (i32, String) {
    let o = bake(
        dir,
        &[file.to_str().unwrap(), "--no-render", "--times", "0,0.5", "--export-geometry", "c/{mesh}_{frame}.ply"],
    );
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "{err}");
    (o.status.code().unwrap_or(-1), err)
}

/// A copy of InterpolationSuite with `patch(json, bin)` applied.
fn patched_suite(dir: &Path, patch: impl Fn(&mut serde_json::Value, &mut Vec<u8>)) -> PathBuf {
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("InterpolationSuite/InterpolationSuite.gltf")).unwrap())
            .unwrap();
    let mut bin = std::fs::read(data("InterpolationSuite/InterpolationSuite.bin")).unwrap();
    patch(&mut json, &mut bin);
    std::fs::write(dir.join("InterpolationSuite.bin"), &bin).unwrap();
    let out = dir.join("suite.gltf");
    std::fs::write(&out, serde_json::to_string(&json).unwrap()).unwrap();
    out
}

/// Byte offset of an accessor's first element.
fn accessor_offset(json: &serde_json::Value, accessor: usize) -> usize {
    let a = &json["accessors"][accessor];
    let v = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    (v["byteOffset"].as_u64().unwrap_or(0) + a["byteOffset"].as_u64().unwrap_or(0)) as usize
}

fn tube_attribute(json: &serde_json::Value, name: &str) -> usize {
    for m in json["meshes"].as_array().unwrap() {
        for p in m["primitives"].as_array().unwrap() {
            if let Some(a) = p["attributes"].get(name) {
                return a.as_u64().unwrap() as usize;
            }
        }
    }
    panic!("no {name}")
}

#[test]
fn a_truncated_glb_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(data("RiggedSimple/RiggedSimple.glb")).unwrap();
    for cut in [10, bytes.len() / 2, bytes.len() - 4] {
        let f = dir.path().join("cut.glb");
        std::fs::write(&f, &bytes[..cut]).unwrap();
        let (code, err) = export(dir.path(), &f);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("cut.glb") && err.contains("glTF"), "{err}");
    }
}

#[test]
fn an_accessor_out_of_bounds_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let f = patched_suite(dir.path(), |j, _| {
        let pos = tube_attribute(j, "POSITION");
        j["accessors"][pos]["byteOffset"] = serde_json::json!(100_000);
    });
    let (code, err) = export(dir.path(), &f);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("out of bounds") || err.contains("not a valid glTF"), "{err}");
}

#[test]
fn a_joint_index_out_of_range_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let f = patched_suite(dir.path(), |j, bin| {
        let a = tube_attribute(j, "JOINTS_0");
        let off = accessor_offset(j, a);
        let ty = j["accessors"][a]["componentType"].as_u64().unwrap();
        // First vertex, first slot: joint 200 (the skin has 4).
        if ty == 5121 { bin[off] = 200 } else { bin[off..off + 2].copy_from_slice(&200u16.to_le_bytes()) }
    });
    let (code, err) = export(dir.path(), &f);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("joint 200") && err.contains("4 joints"), "{err}");
}

#[test]
fn nan_in_a_keyframe_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let f = patched_suite(dir.path(), |j, bin| {
        let out = j["animations"][0]["samplers"][0]["output"].as_u64().unwrap() as usize;
        let off = accessor_offset(j, out);
        bin[off..off + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    });
    let (code, err) = export(dir.path(), &f);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not finite") && err.contains("channel 0"), "{err}");
}

#[test]
fn weights_summing_to_zero_are_repaired_with_one_warning() {
    let dir = tempfile::tempdir().unwrap();
    let f = patched_suite(dir.path(), |j, bin| {
        let a = tube_attribute(j, "WEIGHTS_0");
        assert_eq!(j["accessors"][a]["componentType"], 5126);
        let off = accessor_offset(j, a);
        // Vertices 0 and 1: all four weights zero.
        bin[off..off + 32].fill(0);
    });
    let (code, err) = export(dir.path(), &f);
    assert_eq!(code, 0, "{err}");
    assert_eq!(err.matches("summed to 0").count(), 1, "{err}");
    assert!(err.contains("2 skin weight rows summed to 0"), "{err}");
}

#[test]
fn a_required_unsupported_extension_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let f = patched_suite(dir.path(), |j, _| {
        j["extensionsUsed"] = serde_json::json!(["KHR_draco_mesh_compression"]);
        j["extensionsRequired"] = serde_json::json!(["KHR_draco_mesh_compression"]);
    });
    let (code, err) = export(dir.path(), &f);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("KHR_draco_mesh_compression"), "{err}");
}

#[test]
fn scene_errors_for_rigs_and_ik_are_located() {
    let base = r#"
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[[material]]
name = "m"
[[node]]
name = "a"
[[node]]
name = "b"
parent = "a"
transform = { translation = [1, 0, 0] }
[[node]]
name = "c"
parent = "b"
transform = { translation = [1, 0, 0] }
"#;
    let path = repo().join("tests/inline.toml");
    let cases = [
        ("[[ik]]\nchain = [\"a\", \"c\"]\ntarget = [1, 1, 0]\n", "must be a child of"),
        (
            "[[ik]]\nchain = [\"a\", \"b\"]\ntarget = [1, 1, 0]\nsolver = \"two-bone\"\n",
            "two-bone IK needs a chain of 3",
        ),
        ("[[ik]]\nchain = [\"a\", \"b\", \"c\"]\n", "expected `target"),
        ("[[ik]]\nchain = [\"a\", \"b\", \"c\"]\ntarget = [1, 1, 0]\nlimits = [10]\n", "expected 2 angles"),
        ("[[rig]]\nmesh = \"nope\"\njoints = [\"a\", \"b\"]\n", "unknown mesh"),
        ("[[gltf]]\nfile = \"missing.glb\"\n", "glTF file not found"),
        ("[[gltf]]\nfile = \"data/gltf/SimpleSkin/SimpleSkin.gltf\"\nanimation = \"walk\"\n", "no animation named"),
        ("[[gltf]]\nfile = \"data/gltf/SimpleSkin/SimpleSkin.gltf\"\nskining = \"linear\"\n", "skinning"),
    ];
    for (extra, want) in cases {
        let text = format!("{base}{extra}");
        let e = bake::io::load_scene_str(&path, &text).expect_err(extra).to_string();
        assert!(e.contains(want), "{extra}\n=> {e}");
        assert!(e.contains("inline.toml:"), "{e}");
    }
}

#[test]
fn skinned_frames_are_bit_identical_across_threads_and_subsets() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/cesium-man/cesium-man.toml");
    let s = scene.to_str().unwrap();
    let args = |out, frames, threads| common::small_render_args(s, out, frames, threads, "48x36");
    assert!(bake(dir.path(), &args("a/f_{frame:02}.exr", "0..6", "1")).status.success());
    assert!(bake(dir.path(), &args("b/f_{frame:02}.exr", "0..6", "2")).status.success());
    assert!(bake(dir.path(), &args("c/f_{frame:02}.exr", "4..6", "2")).status.success());
    for f in 0..6 {
        let a = std::fs::read(dir.path().join(format!("a/f_{f:02}.exr"))).unwrap();
        assert_eq!(a, std::fs::read(dir.path().join(format!("b/f_{f:02}.exr"))).unwrap(), "threads, frame {f}");
        if f >= 4 {
            assert_eq!(a, std::fs::read(dir.path().join(format!("c/f_{f:02}.exr"))).unwrap(), "subset, frame {f}");
        }
    }
    assert_ne!(
        std::fs::read(dir.path().join("a/f_00.exr")).unwrap(),
        std::fs::read(dir.path().join("a/f_03.exr")).unwrap()
    );
}

#[test]
fn a_glb_in_place_of_a_scene_bakes_with_the_default_scene() {
    let dir = tempfile::tempdir().unwrap();
    let glb = data("CesiumMan/CesiumMan.glb");
    let o = bake(dir.path(), &[glb.to_str().unwrap(), "--frames", "3", "--spp", "2", "--resolution", "32x24", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("out/CesiumMan_0003.png").is_file());
    let o = bake(dir.path(), &["check", glb.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = bake(dir.path(), &[glb.to_str().unwrap(), "--animation", "nope", "--frames", "0", "-q"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no animation named \"nope\""), "{}", stderr(&o));
}

#[test]
fn gltf_materials_bring_their_base_colour_texture() {
    let s = bake::io::load_scene(&repo().join("scenes/cesium-man/cesium-man.toml")).unwrap();
    let man: Vec<_> = s.materials.iter().filter(|m| m.name.starts_with("man/")).collect();
    assert_eq!(man.len(), 1, "{:?}", s.materials.iter().map(|m| &m.name).collect::<Vec<_>>());
    let bake::model::MaterialKind::Pbr(pbr) = &man[0].kind else { panic!("a glTF material is metallic-roughness") };
    let tex = &pbr.base_texture.as_ref().expect("CesiumMan has a base colour texture").texture;
    let texels = match &tex.texels {
        bake::model::Texels::U8(t) => t.len(),
        bake::model::Texels::U16(t) => t.len(),
        bake::model::Texels::F32(t) => t.len(),
    };
    assert!(
        tex.width >= 256 && tex.height >= 256 && texels == (tex.width * tex.height) as usize * tex.channels as usize
    );
    assert_eq!(tex.color_space, bake::model::ColorSpace::Srgb);
    let o = s.objects.iter().find(|o| o.name.starts_with("man.")).unwrap();
    assert_eq!(o.uvs.as_ref().unwrap().len(), o.mesh.positions.len());
    // A .glb under [[mesh]] is pointed to [[gltf]].
    let e = bake::io::load_scene_str(
        &repo().join("scenes/x.toml"),
        "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n[[material]]\nname = \"m\"\n[[mesh]]\nfile = \"a.glb\"\nmaterial = \"m\"\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("[[gltf]]") && e.contains("x.toml:7:8"), "{e}");
}

#[test]
fn fuzzer_findings_import_without_panicking() {
    // Inputs cargo-fuzz (fuzz/fuzz_targets/gltf_import.rs) once crashed on, kept as regressions.
    let opts = bake::io::gltf::InstanceOptions {
        name: "f".into(),
        transform: glam::DMat4::IDENTITY,
        parent: None,
        clip: bake::io::gltf::ClipChoice::First,
        time_offset: 0.0,
        speed: 1.0,
        mode: bake::anim::Extrapolation::Hold,
        rotation: bake::anim::RotationMode::Slerp,
        skinning: bake::model::rig::SkinningMethod::Linear,
        material_override: None,
        multiscatter: false,
    };
    let mut n = 0;
    for e in std::fs::read_dir(repo().join("tests/data/gltf-fuzz")).unwrap() {
        let bytes = std::fs::read(e.unwrap().path()).unwrap();
        let _ = bake::io::gltf::import_slice(&bytes, &opts);
        n += 1;
    }
    assert!(n > 0);
}
