//! Rotation and curve math against independent implementations (SciPy, numpy-quaternion,
//! npm bezier-easing), from tests/data/anim/ (see its README for conventions and tolerances).

use bake::math::{bezier, rotation};
use glam::{DMat3, DQuat, DVec3};
use serde_json::Value;

fn load(name: &str) -> Value {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/anim").join(name);
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}
fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}
fn vec(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}
fn v3(v: &Value) -> DVec3 {
    let a = vec(v);
    DVec3::new(a[0], a[1], a.get(2).copied().unwrap_or(0.0))
}
fn quat(v: &Value) -> DQuat {
    let a = vec(v);
    DQuat::from_xyzw(a[1], a[2], a[3], a[0])
}
/// Row-major nested array -> glam (column-major).
fn mat(v: &Value) -> DMat3 {
    let r: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(vec).collect();
    DMat3::from_cols(
        DVec3::new(r[0][0], r[1][0], r[2][0]),
        DVec3::new(r[0][1], r[1][1], r[2][1]),
        DVec3::new(r[0][2], r[1][2], r[2][2]),
    )
}
fn mat_err(a: &DMat3, b: &DMat3) -> f64 {
    (*a - *b).to_cols_array().iter().fold(0.0, |m, x| m.max(x.abs()))
}
fn q_err(a: DQuat, b: DQuat) -> f64 {
    (a - b).length().min((a + b).length())
}

#[test]
fn euler_all_orders_against_scipy() {
    let d = load("euler.json");
    let mut checked = 0;
    for case in d["cases"].as_array().unwrap() {
        let ang: Vec<f64> = vec(&case["angles_deg"]).iter().map(|a| a.to_radians()).collect();
        let tag = case["tag"].as_str().unwrap();
        for (seq, r) in case["by_seq"].as_object().unwrap() {
            let Some(order) = rotation::euler_order(seq) else { continue }; // extrinsic lower case: below
            let q = rotation::from_euler(order, [ang[0], ang[1], ang[2]]);
            let m = mat(&r["matrix"]);
            assert!(mat_err(&DMat3::from_quat(q), &m) < 1e-9, "{tag} {seq}");
            assert!(q_err(q, quat(&r["quat_wxyz"])) < 1e-9, "{tag} {seq}");
            // Matrix -> angles -> matrix, including gimbal lock.
            let e = rotation::to_euler(&m, order);
            let tol = if tag.starts_with("pitch_near") { 1e-7 } else { 1e-9 };
            let back = DMat3::from_quat(rotation::from_euler(order, e));
            assert!(mat_err(&back, &m) < tol, "{tag} {seq}: round trip {}", mat_err(&back, &m));
            // Off the lock, the angles themselves match SciPy's (mod 360).
            if !r["gimbal_lock"].as_bool().unwrap() && !tag.starts_with("pitch_near") {
                for (k, want) in vec(&r["as_euler_deg"]).iter().enumerate() {
                    let diff = (e[k].to_degrees() - want).rem_euclid(360.0);
                    assert!(diff.min(360.0 - diff) < 1e-9, "{tag} {seq} angle {k}: {} vs {want}", e[k].to_degrees());
                }
            }
            // Extrinsic "cba" (the reversed lower-case sequence) with (a0, a1, a2) is
            // R_a(a2) R_b(a1) R_c(a0): this intrinsic order with the angles reversed.
            let ext: String = seq.chars().rev().collect::<String>().to_lowercase();
            let m_ext = mat(&case["by_seq"][&ext]["matrix"]);
            let q_ext = rotation::from_euler(order, [ang[2], ang[1], ang[0]]);
            assert!(mat_err(&DMat3::from_quat(q_ext), &m_ext) < 1e-9, "{tag} {ext}");
            checked += 1;
        }
    }
    assert_eq!(checked, 215 * 6);
}

#[test]
fn rodrigues_against_scipy() {
    let d = load("rodrigues.json");
    for case in d["cases"].as_array().unwrap() {
        let axis = v3(&case["axis"]);
        let angle = f(&case["angle_rad"]);
        let m = rotation::rodrigues(axis, angle);
        assert!(mat_err(&m, &mat(&case["matrix"])) < 1e-12, "{axis} {angle}");
        // Rodrigues equals the quaternion rotation.
        let q = DQuat::from_axis_angle(axis.normalize(), angle);
        assert!(mat_err(&m, &DMat3::from_quat(q)) < 1e-12);
        assert!(q_err(q, quat(&case["quat_wxyz"])) < 1e-9);
    }
}

#[test]
fn quaternion_from_matrix_including_half_turns() {
    let d = load("quat_from_matrix.json");
    let mut half = 0;
    for case in d["cases"].as_array().unwrap() {
        let m = mat(&case["matrix"]);
        let q = rotation::from_matrix(&m);
        assert!(q_err(q, quat(&case["quat_wxyz"])) < 1e-9, "{}", case["tag"]);
        assert!(mat_err(&DMat3::from_quat(q), &m) < 1e-9);
        half += (case["tag"].as_str().unwrap() == "half_turn") as usize;
    }
    assert_eq!(half, 30);
}

#[test]
fn slerp_against_scipy_and_numpy_quaternion() {
    let d = load("slerp.json");
    for case in d["cases"].as_array().unwrap() {
        let tag = case["tag"].as_str().unwrap();
        if tag == "180deg_apart_dot_zero_q1_negated" {
            continue; // two equally short arcs; the libraries disagree (README); we follow numpy-quaternion's sign rule
        }
        let (q0, q1) = (quat(&case["q0_wxyz"]), quat(&case["q1_wxyz"]));
        for (i, t) in vec(&case["t"]).iter().enumerate() {
            let ours = rotation::slerp(q0, q1, *t);
            assert!(q_err(ours, quat(&case["scipy_wxyz"][i])) < 1e-12, "{tag} t={t}");
            assert!(q_err(ours, quat(&case["npquat_wxyz"][i])) < 1e-12, "{tag} t={t}");
        }
    }
}

#[test]
fn squad_against_numpy_quaternion() {
    let d = load("squad.json");
    for case in d["cases"].as_array().unwrap() {
        let tag = case["tag"].as_str().unwrap();
        let times = vec(&case["key_times"]);
        let mut keys: Vec<DQuat> = case["keys_wxyz"].as_array().unwrap().iter().map(quat).collect();
        rotation::make_sign_continuous(&mut keys);
        let (a, b) = rotation::squad_controls(&keys, &times);
        for (i, ai) in case["ctrl_out_a_wxyz"].as_array().unwrap().iter().enumerate() {
            assert!(q_err(a[i], quat(ai)) < 1e-9, "{tag} a_{i}");
        }
        for (i, bi) in case["ctrl_in_b_wxyz"].as_array().unwrap().iter().enumerate() {
            assert!(q_err(b[i], quat(bi)) < 1e-9, "{tag} b_{i}");
        }
        for (t, want) in vec(&case["t"]).iter().zip(case["npquat_squad_wxyz"].as_array().unwrap()) {
            let i = times.partition_point(|&k| k <= *t).saturating_sub(1).min(times.len() - 2);
            let tau = (t - times[i]) / (times[i + 1] - times[i]);
            let q = rotation::squad(keys[i], keys[i + 1], a[i], b[i], tau);
            assert!(q_err(q, quat(want)) < 1e-9, "{tag} t={t}");
        }
    }
}

#[test]
fn bezier_points_lengths_and_constant_speed_against_scipy() {
    let d = load("bezier.json");
    for c in d["curves"].as_array().unwrap() {
        let tag = c["tag"].as_str().unwrap();
        let segs: Vec<bezier::Segment> = c["segments"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                let p: Vec<DVec3> = s.as_array().unwrap().iter().map(v3).collect();
                [p[0], p[1], p[2], p[3]]
            })
            .collect();
        let curve = bezier::Composite::new(segs);
        let total = f(&c["arc_length"]);
        assert!(
            (curve.total_length() - total).abs() <= 1e-9 * total,
            "{tag}: length {} vs {total}",
            curve.total_length()
        );
        for (k, u) in vec(&c["u"]).iter().enumerate() {
            assert!((curve.point(*u) - v3(&c["points"][k])).length() < 1e-9, "{tag} point u={u}");
            assert!((curve.derivative(*u) - v3(&c["derivatives"][k])).length() < 1e-9, "{tag} derivative u={u}");
            let cum = f(&c["arc_length_cumulative"][k]);
            assert!((curve.length_to(*u) - cum).abs() <= 1e-9 * total, "{tag} S(u={u})");
        }
        for (k, s) in vec(&c["s_even"]).iter().enumerate() {
            let u = curve.u_at_length(*s);
            assert!((u - f(&c["u_at_s"][k])).abs() < 1e-7, "{tag} u(s={s}) = {u}");
            assert!((curve.point(u) - v3(&c["points_at_s"][k])).length() < 1e-7 * total.max(1.0), "{tag}");
        }
    }
}

#[test]
fn css_easing_against_bezier_easing() {
    let d = load("bezier.json");
    for e in d["css_easing"].as_array().unwrap() {
        let p = vec(&e["p1p2"]);
        for (x, y) in vec(&e["x"]).iter().zip(vec(&e["y_bezier_easing"])) {
            let ours = bezier::css_ease([p[0], p[1], p[2], p[3]], *x);
            assert!((ours - y).abs() < 1e-9, "{} x={x}: {ours} vs {y}", e["name"]);
        }
    }
}

#[test]
fn gltf_hermite_transcription() {
    let d = load("hermite.json");
    for c in d["cases"].as_array().unwrap() {
        let (tk, tk1) = (f(&c["t_k"]), f(&c["t_k1"]));
        let get = |key: &str, field: &str| -> Vec<f64> {
            let v = &c[key][field];
            if v.is_array() { vec(v) } else { vec![f(v)] }
        };
        let (v0, b0, v1, a1) = (
            get("key_k", "value_v"),
            get("key_k", "out_tangent_b"),
            get("key_k1", "value_v"),
            get("key_k1", "in_tangent_a"),
        );
        for (i, s) in vec(&c["s"]).iter().enumerate() {
            let want = &c["p"][i];
            let want = if want.is_array() { vec(want) } else { vec![f(want)] };
            for k in 0..v0.len() {
                let p = bezier::hermite(v0[k], b0[k], v1[k], a1[k], tk1 - tk, *s);
                assert!((p - want[k]).abs() < 1e-12, "{} s={s}", c["tag"]);
            }
        }
    }
}
