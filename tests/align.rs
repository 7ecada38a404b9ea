//! ICP against the ground truth and Open3D 0.20 on the shared bunny case
//! (tests/data/icp/: 35,947 source points; target = R p + t + noise, 10 % dropped).

mod common;
use common::*;

use bake::align::{IcpOptions, Method, icp};
use bake::io::points;
use bake::model::points::PointSet;
use glam::{DMat3, DMat4, DVec3};
use serde_json::Value;

fn data(name: &str) -> std::path::PathBuf {
    repo().join("tests/data/icp").join(name)
}

fn truth() -> (DMat4, f64, Value) {
    let t: Value = serde_json::from_str(&std::fs::read_to_string(data("bunny_transform.json")).unwrap()).unwrap();
    let r: Vec<Vec<f64>> = t["R"]
        .as_array()
        .unwrap()
        .iter()
        .map(|row| row.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect())
        .collect();
    let tr: Vec<f64> = t["t"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let m = DMat3::from_cols(
        DVec3::new(r[0][0], r[1][0], r[2][0]),
        DVec3::new(r[0][1], r[1][1], r[2][1]),
        DVec3::new(r[0][2], r[1][2], r[2][2]),
    );
    let o3d: Value =
        serde_json::from_str(&std::fs::read_to_string(data("open3d_bunny_results.json")).unwrap()).unwrap();
    (
        DMat4::from_mat3_translation(m, DVec3::new(tr[0], tr[1], tr[2])),
        t["bbox_diagonal"].as_f64().unwrap(),
        o3d["runs"][0].clone(),
    )
}

fn errors(est: &DMat4, truth: &DMat4) -> (f64, f64) {
    let r = DMat3::from_mat4(*est).transpose() * DMat3::from_mat4(*truth);
    let rot_deg = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    (rot_deg, (est.w_axis - truth.w_axis).truncate().length())
}

#[test]
fn bunny_matches_ground_truth_and_open3d() {
    let src = points::load(&data("bunny_source.npy")).unwrap();
    let dst = points::load(&data("bunny_target.npy")).unwrap();
    let (truth, diag, o3d) = truth();
    for (method, key) in [(Method::PointToPoint, "open3d_p2p"), (Method::PointToPlane, "open3d_p2plane")] {
        let r = icp(&src, &dst, &IcpOptions { method, ..Default::default() }, &|_, _| {}).unwrap();
        let (rot, trans) = errors(&r.transform, &truth);
        let o3d_rmse = o3d[key]["inlier_rmse"].as_f64().unwrap();
        eprintln!(
            "{method:?}: {} iterations, RMSE {:.7e} (Open3D {o3d_rmse:.7e}), rotation error {rot:.5} deg, translation error {:.2e} D",
            r.iterations,
            r.rmse,
            trans / diag
        );
        assert!(r.converged);
        assert!(rot < 0.05, "rotation error {rot} deg");
        assert!(trans < 0.0005 * diag, "translation error {trans}");
        assert!(r.rmse <= o3d_rmse * (1.0 + 1e-9), "RMSE {} worse than Open3D's {o3d_rmse}", r.rmse);
        assert!((r.fitness - 1.0).abs() < 1e-12);
        if method == Method::PointToPoint {
            // Same algorithm and stopping rule as Open3D: the same iteration count.
            assert_eq!(r.iterations, o3d[key]["iterations"].as_u64().unwrap() as usize);
        }
    }
}

#[test]
fn exact_correspondences_recover_the_transform_to_1e6() {
    let src = points::load(&data("bunny_source.npy")).unwrap();
    let (truth, _, _) = truth();
    let dst = PointSet {
        points: src.points.iter().map(|p| truth.transform_point3(DVec3::from_array(*p)).to_array()).collect(),
        ..Default::default()
    };
    let r = icp(&src, &dst, &IcpOptions { tolerance: 1e-12, max_iterations: 200, ..Default::default() }, &|_, _| {})
        .unwrap();
    let err = (r.transform - truth).to_cols_array().iter().fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(err < 1e-6, "max element error {err}");
}

#[test]
fn trimmed_icp_tolerates_partial_overlap() {
    let src = points::load(&data("bunny_source.npy")).unwrap();
    let dst = points::load(&data("bunny_target.npy")).unwrap();
    let (truth, diag, _) = truth();
    // Keep only the target's lower 60 %: 40 % of the source has no true partner.
    let mut ys: Vec<f64> = dst.points.iter().map(|p| p[1]).collect();
    ys.sort_by(f64::total_cmp);
    let cut = ys[ys.len() * 6 / 10];
    let part = PointSet { points: dst.points.iter().filter(|p| p[1] < cut).copied().collect(), ..Default::default() };
    let plain = icp(&src, &part, &IcpOptions::default(), &|_, _| {}).unwrap();
    let trimmed =
        icp(&src, &part, &IcpOptions { trim: Some(0.55), max_iterations: 100, ..Default::default() }, &|_, _| {})
            .unwrap();
    let (rp, tp) = errors(&plain.transform, &truth);
    let (rt, tt) = errors(&trimmed.transform, &truth);
    eprintln!("partial overlap: plain {rp:.4} deg / {:.2e} D, trimmed {rt:.4} deg / {:.2e} D", tp / diag, tt / diag);
    assert!(rt < 0.25 && tt < 0.002 * diag, "trimmed: {rt} deg, {tt}");
    assert!(rt < rp, "trimming should help: {rt} vs {rp}");
}

#[test]
fn coarse_to_fine_reaches_the_same_answer() {
    let src = points::load(&data("bunny_source.npy")).unwrap();
    let dst = points::load(&data("bunny_target.npy")).unwrap();
    let (truth, diag, _) = truth();
    let r = icp(&src, &dst, &IcpOptions { coarse_to_fine: true, ..Default::default() }, &|_, _| {}).unwrap();
    let (rot, trans) = errors(&r.transform, &truth);
    assert!(rot < 0.05 && trans < 0.0005 * diag, "{rot} {trans}");
}

#[test]
fn cli_json_and_apply() {
    let dir = tempfile::tempdir().unwrap();
    let (s, t) = (data("bunny_source.npy"), data("bunny_target.npy"));
    let o = bake(
        dir.path(),
        &[
            "align",
            s.to_str().unwrap(),
            t.to_str().unwrap(),
            "--json",
            "--method",
            "point-to-plane",
            "--apply",
            "moved.obj",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in ["rotation", "translation", "quaternion", "rmse", "inlier_fraction", "iterations", "converged"] {
        assert!(!v[k].is_null(), "missing {k}");
    }
    // target ≈ rotation · source + translation, with the truth's R and t.
    let (truth, diag, _) = truth();
    let r = &v["rotation"];
    for i in 0..3 {
        for j in 0..3 {
            assert!((r[i][j].as_f64().unwrap() - truth.col(j)[i]).abs() < 1e-3);
        }
        assert!((v["translation"][i].as_f64().unwrap() - truth.w_axis[i]).abs() < 0.0005 * diag);
    }
    let moved = points::load(&dir.path().join("moved.obj")).unwrap();
    assert_eq!(moved.points.len(), 35947);
}

#[test]
fn bad_inputs_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    points::write_npy(&dir.path().join("two.npy"), &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]).unwrap();
    points::write_npy(&dir.path().join("nan.npy"), &[[0.0, 0.0, 0.0], [1.0, f64::NAN, 0.0], [0.0, 1.0, 0.0]]).unwrap();
    points::write_npy(
        &dir.path().join("line.npy"),
        &[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [3.0, 3.0, 3.0]],
    )
    .unwrap();
    let t = data("bunny_target.npy");
    // Inputs that cannot be registered or are not point sets are bad input (2); a file that
    // cannot be read is an I/O error (1), as docs/cli.md says.
    for (f, msg, code) in [
        ("two.npy", "at least 3", 2),
        ("nan.npy", "non-finite", 2),
        ("line.npy", "collinear", 2),
        ("missing.ply", "No such file", 1),
    ] {
        let o = bake(dir.path(), &["align", f, t.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(code), "{f}: {}", stderr(&o));
        assert!(stderr(&o).contains(msg) && !stderr(&o).contains("panicked"), "{f}: {}", stderr(&o));
    }
    let o = bake(
        dir.path(),
        &["align", data("bunny_source.npy").to_str().unwrap(), t.to_str().unwrap(), "--init", "100,0,0"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no target point"), "{}", stderr(&o));
}

#[test]
fn scene_mesh_is_placed_by_align_to() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = repo().join("scenes/assets/stanford-bunny.obj.gz");
    let scan = data("bunny_target.npy");
    let text = format!(
        "[camera]\nposition = [0, 0.1, 1]\nlook_at = [0, 0.1, 0]\n[[material]]\nname = \"m\"\n[[mesh]]\nfile = \"{}\"\nmaterial = \"m\"\nalign_to = \"{}\"\nalign = {{ method = \"point-to-plane\", max_distance = 0.025 }}\n",
        bunny.display(),
        scan.display()
    );
    std::fs::write(dir.path().join("s.toml"), &text).unwrap();
    let o = bake(dir.path(), &["check", "s.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("aligned to") && stderr(&o).contains("transform = { translation"), "{}", stderr(&o));
    let mut s = bake::io::load_scene(&dir.path().join("s.toml")).unwrap();
    assert_eq!(bake::align::place::place_objects(&mut s).unwrap().len(), 1);
    let (truth, diag, _) = truth();
    let (rot, trans) = errors(&s.objects[0].object_to_world.as_dmat4(), &truth);
    assert!(rot < 0.05 && trans < 0.0005 * diag, "{rot} deg, {trans}");
    // A bad scan path is a located scene error.
    std::fs::write(dir.path().join("bad.toml"), text.replace(&scan.display().to_string(), "nope.ply")).unwrap();
    let o = bake(dir.path(), &["check", "bad.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml:9:12") && stderr(&o).contains("scan not found"), "{}", stderr(&o));
}
