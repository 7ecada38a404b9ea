//! Animation: property tests of the rotation/curve math, key-frame semantics, scene errors
//! for bad animation input, and baking (frame subsets, dry run, transform export, goldens).

mod common;
use common::*;

use bake::anim::{Extrapolation, Interp, Key, RotationMode, RotationTrack};
use bake::math::{bezier, rotation};
use glam::{DMat3, DQuat, DVec3, EulerRot};
use proptest::prelude::*;

fn unit_quat() -> impl Strategy<Value = DQuat> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("non-zero", |(w, x, y, z)| w * w + x * x + y * y + z * z > 0.01)
        .prop_map(|(w, x, y, z)| DQuat::from_xyzw(x, y, z, w).normalize())
}

/// Rotation angle between two unit quaternions, the short way.
fn angle(a: DQuat, b: DQuat) -> f64 {
    2.0 * a.dot(b).abs().min(1.0).acos()
}

proptest! {
    #[test]
    fn slerp_endpoints_norm_and_constant_speed(q0 in unit_quat(), q1 in unit_quat(), t in 0.0f64..1.0) {
        let same = |a: DQuat, b: DQuat| (a - b).length().min((a + b).length()) < 1e-9;
        prop_assert!(same(rotation::slerp(q0, q1, 0.0), q0));
        prop_assert!(same(rotation::slerp(q0, q1, 1.0), q1));
        let q = rotation::slerp(q0, q1, t);
        prop_assert!((q.length() - 1.0).abs() < 1e-12);
        // Constant angular speed: the angle covered is proportional to t.
        let total = angle(q0, q1);
        prop_assert!((angle(q0, q) - t * total).abs() < 1e-7, "{} vs {}", angle(q0, q), t * total);
    }

    #[test]
    fn euler_round_trips_in_all_orders(a in -180.0f64..180.0, b in -90.0f64..=90.0, c in -180.0f64..180.0, lock in 0u8..4) {
        // A quarter of the cases sit exactly at gimbal lock.
        let b = match lock { 0 => 90.0, 1 => -90.0, _ => b };
        for order in [EulerRot::XYZ, EulerRot::XZY, EulerRot::YXZ, EulerRot::YZX, EulerRot::ZXY, EulerRot::ZYX] {
            let q = rotation::from_euler(order, [a.to_radians(), b.to_radians(), c.to_radians()]);
            let m = DMat3::from_quat(q);
            let e = rotation::to_euler(&m, order);
            let m2 = DMat3::from_quat(rotation::from_euler(order, e));
            let err = (m - m2).to_cols_array().iter().fold(0.0f64, |x, y| x.max(y.abs()));
            prop_assert!(err < 1e-9, "{order:?} ({a}, {b}, {c}) -> {e:?}: {err}");
        }
    }

    #[test]
    fn rodrigues_equals_quaternion_rotation(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0, th in -7.0f64..7.0) {
        let axis = DVec3::new(x, y, z);
        prop_assume!(axis.length() > 1e-3);
        let m = rotation::rodrigues(axis, th);
        let q = DQuat::from_axis_angle(axis.normalize(), th);
        let err = (m - DMat3::from_quat(q)).to_cols_array().iter().fold(0.0f64, |a, b| a.max(b.abs()));
        prop_assert!(err < 1e-12);
    }

    #[test]
    fn quaternion_matrix_round_trip(q in unit_quat()) {
        let back = rotation::from_matrix(&DMat3::from_quat(q));
        prop_assert!((back - q).length().min((back + q).length()) < 1e-9);
    }

    #[test]
    fn arc_length_parameterisation_has_constant_speed(pts in proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0, -5.0f64..5.0), 3..6)) {
        let knots: Vec<DVec3> = pts.iter().map(|&(x, y, z)| DVec3::new(x, y, z)).collect();
        prop_assume!(knots.windows(2).all(|w| (w[1] - w[0]).length() > 0.5));
        // No cusps: automatic tangents (K[i+1] - K[i-1]) / 2 must not vanish.
        prop_assume!(knots.windows(3).all(|w| (w[2] - w[0]).length() > 0.5));
        let c = bezier::Composite::through(&knots).unwrap();
        // Regular curves only: at a near-cusp inside a segment (|dP/du| ~ 0, the curve turning
        // back) the chord over 2d is shorter than the arc whatever the parameterisation.
        let n = c.len_segments() as f64;
        let speeds: Vec<f64> = (0..=2000).map(|i| c.derivative(n * i as f64 / 2000.0).length()).collect();
        let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
        prop_assume!(speeds.iter().all(|&v| v > 0.05 * mean));
        let total = c.total_length();
        // Speed along s by central differences: |dP/ds| = 1 everywhere.
        let d = total * 1e-5;
        for i in 1..200 {
            let s = total * i as f64 / 200.0;
            let speed = (c.point(c.u_at_length(s + d)) - c.point(c.u_at_length(s - d))).length() / (2.0 * d);
            prop_assert!((speed - 1.0).abs() < 0.005, "speed {speed} at s = {s} of {total}");
        }
    }
}

fn rot_key(t: f64, q: DQuat) -> Key<DQuat> {
    Key { time: t, value: q, interp: Interp::Linear, in_tangent: q, out_tangent: q }
}

/// Angular velocity vector at time t by central differences.
fn omega(tr: &RotationTrack, t: f64, h: f64) -> DVec3 {
    let (a, b) = (tr.sample(t - h), tr.sample(t + h));
    let b = if a.dot(b) < 0.0 { -b } else { b };
    let d = b * a.conjugate();
    rotation::log(d) * (2.0 / (2.0 * h))
}

#[test]
fn squad_passes_through_keys_with_continuous_angular_velocity() {
    for times in [vec![0.0, 1.0, 2.0, 3.0, 4.0], vec![0.0, 0.5, 2.0, 2.5, 4.0]] {
        let qs = [
            DQuat::IDENTITY,
            DQuat::from_euler(EulerRot::XYZ, 0.4, 0.9, -0.2),
            DQuat::from_euler(EulerRot::XYZ, 1.2, 0.3, 0.6),
            DQuat::from_euler(EulerRot::XYZ, 0.2, -0.8, 1.4),
            DQuat::from_euler(EulerRot::XYZ, -0.5, 0.1, 2.0),
        ];
        let keys = times.iter().zip(qs).map(|(&t, q)| rot_key(t, q)).collect();
        let tr = RotationTrack::new(keys, RotationMode::Squad, Extrapolation::Hold).unwrap();
        for (t, q) in times.iter().zip(qs) {
            let s = tr.sample(*t);
            assert!((s - q).length().min((s + q).length()) < 1e-12, "misses key at {t}");
        }
        // C1 at inner keys: the angular velocity just before and just after agree.
        for &t in &times[1..times.len() - 1] {
            let h = 1e-6;
            let before = omega(&tr, t - 10.0 * h, h);
            let after = omega(&tr, t + 10.0 * h, h);
            let rel = (before - after).length() / before.length().max(after.length());
            assert!(rel < 2e-3, "times {times:?}: angular velocity jumps at {t}: {before} vs {after}");
        }
        // Slerp, by contrast, is only C0 at keys.
        let keys = times.iter().zip(qs).map(|(&t, q)| rot_key(t, q)).collect();
        let lin = RotationTrack::new(keys, RotationMode::Slerp, Extrapolation::Hold).unwrap();
        let (b, a) = (omega(&lin, times[1] - 1e-5, 1e-6), omega(&lin, times[1] + 1e-5, 1e-6));
        assert!((b - a).length() / b.length() > 0.05);
    }
}

const CAM: &str = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";

fn scene_err(text: &str) -> String {
    bake::io::load_scene_str(std::path::Path::new("a.toml"), text).unwrap_err().to_string()
}

#[test]
fn non_increasing_key_times_name_the_track_and_key() {
    let e = scene_err(&format!(
        "{CAM}[[node]]\nname = \"arm\"\n[[node.track]]\nproperty = \"translation\"\nkeys = [{{ time = 0, value = [0, 0, 0] }}, {{ time = 1, value = [1, 0, 0] }}, {{ time = 1, value = [2, 0, 0] }}]\n"
    ));
    assert!(e.contains("node \"arm\" track \"translation\", key 2") && e.contains("increase strictly"), "{e}");
    assert!(e.starts_with("a.toml:8:"), "{e}");
}

#[test]
fn unknown_interpolation_is_suggested() {
    let e = scene_err(&format!(
        "{CAM}[[node]]\nname = \"n\"\n[[node.track]]\nproperty = \"scale\"\ninterpolation = \"lienar\"\nkeys = [{{ time = 0, value = 1 }}]\n"
    ));
    assert!(e.contains("did you mean \"linear\""), "{e}");
    assert!(e.starts_with("a.toml:8:"), "{e}");
    let e = scene_err(&format!(
        "{CAM}[[node]]\nname = \"n\"\n[[node.track]]\nproperty = \"rotaton\"\nkeys = [{{ time = 0, value = 1 }}]\n"
    ));
    assert!(e.contains("did you mean \"rotation\""), "{e}");
}

#[test]
fn zero_quaternion_is_refused() {
    let e = scene_err(&format!(
        "{CAM}[[node]]\nname = \"n\"\n[[node.track]]\nproperty = \"rotation\"\nkeys = [{{ time = 0, value = [0, 0, 0, 0] }}]\n"
    ));
    assert!(e.contains("node \"n\" track \"rotation\", key 0") && e.contains("zero length"), "{e}");
    let e = scene_err(&format!(
        "{CAM}[[node]]\nname = \"n\"\ntransform = {{ rotation = {{ quaternion = [0, 0, 0, 0] }} }}\n"
    ));
    assert!(e.contains("zero quaternion"), "{e}");
}

#[test]
fn parent_cycles_are_named() {
    let e =
        scene_err(&format!("{CAM}[[node]]\nname = \"a\"\nparent = \"b\"\n[[node]]\nname = \"b\"\nparent = \"a\"\n"));
    assert!(e.contains("cycle") && e.contains("a -> b -> a") || e.contains("b -> a -> b"), "{e}");
    let e = scene_err(&format!("{CAM}[[node]]\nname = \"a\"\nparent = \"ghost\"\n"));
    assert!(e.contains("unknown parent \"ghost\""), "{e}");
}

#[test]
fn hierarchy_and_camera_path_evaluate_as_specified() {
    let s = scene_from_str(
        r#"
[output]
fps = 10
[camera]
look_at = [0, 0, 0]
[camera.path]
points = [[0, 0, 10], [10, 0, 10], [10, 0, 0], [10, 0, -10]]
start = 0
end = 2
[[node]]
name = "base"
[[node.track]]
property = "rotation"
keys = [{ time = 0, value = { axis = [0, 0, 1], angle = 0 } }, { time = 1, value = { axis = [0, 0, 1], angle = 90 } }]
[[node]]
name = "tip"
parent = "base"
transform = { translation = [2, 0, 0] }
[[node.track]]
property = "scale"
time_unit = "frames"
interpolation = "step"
keys = [{ time = 0, value = 1 }, { time = 5, value = 3 }]
"#,
    );
    let pose = s.animation.evaluate(1.0);
    let base = s.animation.nodes.iter().position(|n| n.name == "base").unwrap();
    let tip = s.animation.nodes.iter().position(|n| n.name == "tip").unwrap();
    let p = pose.node_world[tip].transform_point3(DVec3::ZERO);
    assert!((p - DVec3::new(0.0, 2.0, 0.0)).length() < 1e-12, "FK: {p}");
    let (sc, _, _) = pose.node_world[tip].to_scale_rotation_translation();
    assert!((sc - DVec3::splat(3.0)).length() < 1e-12, "step key at frame 5 = 0.5 s");
    assert!(pose.node_world[base].w_axis.truncate().length() < 1e-12);
    // The camera path is at its ends at start and end, and at half its length half-way.
    let c0 = s.animation.evaluate(0.0).camera.position();
    let c1 = s.animation.evaluate(2.0).camera.position();
    assert!((c0 - DVec3::new(0.0, 0.0, 10.0)).length() < 1e-9 && (c1 - DVec3::new(10.0, 0.0, -10.0)).length() < 1e-9);
    let bake::anim::camera::Position::Path(path) = &s.animation.camera.position else { panic!() };
    let half = path.curve.length_to(path.curve.u_at_length(path.curve.total_length() / 2.0));
    let mid = s.animation.evaluate(1.0).camera.position();
    let u_mid = path.curve.u_at_length(path.curve.total_length() / 2.0);
    assert!((mid - path.curve.point(u_mid)).length() < 1e-9 && (half - path.curve.total_length() / 2.0).abs() < 1e-9);
    // It looks at its target.
    let st = s.animation.evaluate(0.7).camera;
    assert!((st.forward() - (-st.position()).normalize()).length() < 1e-9);
}

#[test]
fn animated_frames_render_the_same_alone_or_in_a_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/flythrough/flythrough.toml");
    let s = scene.to_str().unwrap();
    assert!(bake(dir.path(), &small_render_args(s, "all/f_{frame:02}.exr", "0..6", "2", "40x24")).status.success());
    assert!(bake(dir.path(), &small_render_args(s, "sub/f_{frame:02}.exr", "3..5", "1", "40x24")).status.success());
    for f in 3..5 {
        let a = std::fs::read(dir.path().join(format!("all/f_{f:02}.exr"))).unwrap();
        let b = std::fs::read(dir.path().join(format!("sub/f_{f:02}.exr"))).unwrap();
        assert_eq!(a, b, "frame {f}");
    }
    // The scene moves: consecutive frames differ.
    assert_ne!(
        std::fs::read(dir.path().join("all/f_00.exr")).unwrap(),
        std::fs::read(dir.path().join("all/f_01.exr")).unwrap()
    );
}

#[test]
fn export_transforms_and_dry_run() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/flythrough/flythrough.toml");
    let o = bake(
        dir.path(),
        &[scene.to_str().unwrap(), "--frames", "0..=24", "--step", "12", "--dry-run", "--export-transforms", "t.json"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("frame 12 t=0.5000s camera pos") && out.contains("node turntable"), "{out}");
    assert!(!dir.path().join("out").exists(), "dry run must not render");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("t.json")).unwrap()).unwrap();
    assert_eq!(v["fps"], 24.0);
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.iter().map(|f| f["frame"].as_i64().unwrap()).collect::<Vec<_>>(), vec![0, 12, 24]);
    let f1 = &frames[2];
    assert_eq!(f1["time"], 1.0);
    assert_eq!(f1["camera"]["position"].as_array().unwrap().len(), 3);
    let w: Vec<f64> =
        f1["nodes"]["turntable"]["world"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(w.len(), 16);
    // Half a turn about +Y at t = 1 s, column-major: first column (cos 180, 0, -sin 180, 0).
    assert!((w[0] + 1.0).abs() < 1e-9 && w[2].abs() < 1e-9 && (w[15] - 1.0).abs() < 1e-12, "{w:?}");
}

#[test]
fn golden_flythrough_frames() {
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/flythrough/flythrough.toml");
    let o = bake(
        dir.path(),
        &[
            scene.to_str().unwrap(),
            "--spp",
            "16",
            "--resolution",
            "128x72",
            "--frames",
            "0,24,47",
            "-o",
            "g_{frame}.png",
            "-q",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [0, 24, 47] {
        check_golden(&format!("flythrough-{f}-128x72-16spp"), &dir.path().join(format!("g_{f}.png")));
    }
}

#[test]
fn golden_showreel_frames() {
    // The README's main job: glTF PBR textures and normal maps, a skinned character, glass and
    // metal under the HDRI, through a thin lens with motion blur.
    let dir = tempfile::tempdir().unwrap();
    let scene = repo().join("scenes/showreel/showreel.toml");
    let args = [scene.to_str().unwrap(), "--spp", "16", "--resolution", "128x72", "--frames", "0,24"];
    let o = bake(dir.path(), &[&args[..], &["-o", "g_{frame}.png", "-q"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [0, 24] {
        check_golden(&format!("showreel-{f}-128x72-16spp"), &dir.path().join(format!("g_{f}.png")));
    }
}
