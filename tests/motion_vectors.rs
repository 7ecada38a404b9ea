//! The motion AOV against independent answers, through the real binary and its files:
//! - a translating and a turning box: each pixel's flow equals the analytic motion of its
//!   surface point (P from the position layer, moved by the object's known translation or
//!   rotation over one frame) projected with the exported cameras (`--export-cameras`);
//! - CesiumMan (skinned): the flow equals the projection, at the next and previous frames,
//!   of the point with the same barycentrics on the same triangle of the exported geometry
//!   (`--export-geometry`, OBJ) — found by locating P on the current frame's mesh.
//!
//! Both within 1e-3 pixels.

mod common;
use common::*;

use glam::DVec3;
use std::collections::HashMap;
use std::path::Path;

/// Every channel of an EXR by name.
fn exr_channels(path: &Path) -> (usize, HashMap<String, Vec<f32>>) {
    let img = exr::prelude::read_all_flat_layers_from_file(path).expect("read EXR");
    let layer = &img.layer_data[0];
    let w = layer.size.width();
    let mut out = HashMap::new();
    for c in &layer.channel_data.list {
        let v: Vec<f32> = c.sample_data.values_as_f32().collect();
        out.insert(c.name.to_string(), v);
    }
    (w, out)
}

/// (K entries fx, fy, cx, cy, world-to-camera OpenCV) per frame of an --export-cameras file.
struct Cam {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    w2c: glam::DMat4,
}

fn cameras(path: &Path) -> HashMap<i64, Cam> {
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut out = HashMap::new();
    for f in j["frames"].as_array().unwrap() {
        let m: Vec<f64> = f["world_to_camera_opencv"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
            .collect();
        let w2c = glam::DMat4::from_cols_slice(&m).transpose();
        let g = |k: &str| f[k].as_f64().unwrap();
        out.insert(f["frame"].as_i64().unwrap(), Cam { fx: g("fx"), fy: g("fy"), cx: g("cx"), cy: g("cy"), w2c });
    }
    out
}

impl Cam {
    fn project(&self, p: DVec3) -> (f64, f64) {
        let c = self.w2c.transform_point3(p);
        (self.fx * c.x / c.z + self.cx, self.fy * c.y / c.z + self.cy)
    }
}

fn pixel_p(ch: &HashMap<String, Vec<f32>>, i: usize) -> DVec3 {
    DVec3::new(ch["P.X"][i] as f64, ch["P.Y"][i] as f64, ch["P.Z"][i] as f64)
}

fn flow(ch: &HashMap<String, Vec<f32>>, i: usize) -> [f64; 4] {
    ["motion.forward.X", "motion.forward.Y", "motion.backward.X", "motion.backward.Y"].map(|c| ch[c][i] as f64)
}

#[test]
fn rigid_flow_is_the_analytic_motion_projected() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    let scene = r#"
[output]
path = "out/f_{frame:04}.exr"
resolution = [64, 48]
aovs = ["position", "object_id", "motion"]
fps = 24
[render]
spp = 1
max_depth = 1
[camera]
look_at = [0, 0.4, 0]
vfov = 45
[camera.path]
points = [[-0.6, 1.4, 3.0], [-0.2, 1.5, 3.0], [0.2, 1.6, 3.0], [0.6, 1.7, 3.0]]
start = 0
end = 0.5
[[material]]
name = "m"
albedo = [0.5, 0.5, 0.5]
[[node]]
name = "slide"
[[node.track]]
property = "translation"
keys = [{ frame = 0, value = [-0.5, 0.3, 0] }, { frame = 12, value = [0.7, 0.6, -0.6] }]
[[node]]
name = "spin"
transform = { translation = [0.6, 0.4, -0.5] }
[[node.track]]
property = "rotation"
keys = [{ frame = 0, value = { axis = [0, 1, 0], angle = 0 } }, { frame = 12, value = { axis = [0, 1, 0], angle = 120 } }]
[[mesh]]
name = "slider"
shape = "cube"
material = "m"
node = "slide"
transform = { scale = 0.25 }
[[mesh]]
name = "spinner"
shape = "cube"
material = "m"
node = "spin"
transform = { scale = [0.5, 0.2, 0.1] }
"#;
    std::fs::write(dir.join("s.toml"), scene).unwrap();
    let o = bake(&dir, &["s.toml", "--frames", "5", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (w, ch) = exr_channels(&dir.join("out/f_0005.exr"));
    // The exported cameras of the frame and its neighbours (cameras only, no render).
    let o = bake(&dir, &["s.toml", "--frames", "4..7", "--no-render", "--export-cameras", "cams3.json", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cams3 = cameras(&dir.join("cams3.json"));
    // Per frame: the slider moves by (1.2, 0.3, -0.6) / 12; the spinner turns 10 degrees
    // about +y through (0.6, 0.4, -0.5).
    let v = DVec3::new(1.2, 0.3, -0.6) / 12.0;
    let c = DVec3::new(0.6, 0.4, -0.5);
    let turn = |p: DVec3, deg: f64| c + glam::DQuat::from_rotation_y(deg.to_radians()) * (p - c);
    let (mut checked, mut worst, mut largest) = ([0usize; 3], 0.0f64, 0.0f64);
    for i in 0..ch["object_id"].len() {
        let id = ch["object_id"][i] as usize;
        let fl = flow(&ch, i);
        if id == 0 {
            assert_eq!(fl, [0.0; 4], "background flow is 0");
            continue;
        }
        let p = pixel_p(&ch, i);
        let (next, prev) = if id == 1 { (p + v, p - v) } else { (turn(p, 10.0), turn(p, -10.0)) };
        let now = cams3[&5].project(p);
        // The pixel's centre in OpenCV's convention is (x, y).
        let (x, y) = ((i % w) as f64, (i / w) as f64);
        assert!((now.0 - x).abs() < 1e-3 && (now.1 - y).abs() < 1e-3, "P projects to its pixel: {now:?} ({x}, {y})");
        let (n, b) = (cams3[&6].project(next), cams3[&4].project(prev));
        let want = [n.0 - now.0, n.1 - now.1, b.0 - now.0, b.1 - now.1];
        for k in 0..4 {
            worst = worst.max((want[k] - fl[k]).abs());
        }
        largest = largest.max(want[0].hypot(want[1]));
        assert!(
            want.iter().zip(&fl).all(|(a, b)| (a - b).abs() < 1e-3),
            "pixel ({x}, {y}) object {id}: {fl:?} vs {want:?}"
        );
        checked[id] += 1;
    }
    eprintln!("rigid flow: {checked:?} pixels, worst error {worst:.2e} px, largest flow {largest:.2} px");
    assert!(checked[1] > 30 && checked[2] > 30, "{checked:?}");
    assert!(largest > 2.0, "the objects move on screen");
}

/// Triangles of an OBJ (positions only).
fn obj_triangles(path: &Path) -> Vec<[DVec3; 3]> {
    let (models, _) = tobj::load_obj(path, &tobj::LoadOptions { triangulate: true, ..Default::default() }).unwrap();
    let mut out = Vec::new();
    for m in models {
        let p = &m.mesh.positions;
        let v =
            |i: u32| DVec3::new(p[3 * i as usize] as f64, p[3 * i as usize + 1] as f64, p[3 * i as usize + 2] as f64);
        for t in m.mesh.indices.chunks(3) {
            out.push([v(t[0]), v(t[1]), v(t[2])]);
        }
    }
    out
}

/// Barycentrics of the point of triangle t closest to p, and the distance to it (points on
/// the triangle's plane inside it only; others get an infinite distance).
fn locate(t: &[DVec3; 3], p: DVec3) -> ([f64; 3], f64) {
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let n = e1.cross(e2);
    let d = (p - t[0]).dot(n) / n.length();
    let q = p - n.normalize() * d;
    let a = |x: DVec3, y: DVec3| (x - q).cross(y - q).dot(n) / n.length_squared();
    let w = [a(t[1], t[2]), a(t[2], t[0]), a(t[0], t[1])];
    if w.iter().all(|&x| x >= -1e-6) { (w, d.abs()) } else { (w, f64::INFINITY) }
}

#[test]
fn skinned_flow_is_the_exported_geometry_projected() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    let src = std::fs::read_to_string(repo().join("scenes/cesium-man/cesium-man.toml")).unwrap();
    let assets = repo().join("scenes/assets").display().to_string();
    let text = src
        .replace("../assets", &assets)
        .replace(
            "path = \"out/cesium-man_{frame:04}.png\"",
            "path = \"out/m_{frame:04}.exr\"\naovs = [\"position\", \"object_id\", \"motion\"]",
        )
        .replace("resolution = [320, 240]", "resolution = [48, 64]")
        .replace("spp = 32", "spp = 1");
    std::fs::write(dir.join("s.toml"), text).unwrap();
    let o = bake(
        &dir,
        &[
            "s.toml",
            "--frames",
            "9..12",
            "--export-geometry",
            "geo/{mesh}_{frame}.obj",
            "--export-cameras",
            "cams.json",
            "-q",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (w, ch) = exr_channels(&dir.join("out/m_0010.exr"));
    let cams = cameras(&dir.join("cams.json"));
    let mesh = |f: i64| {
        let mut found: Vec<_> = std::fs::read_dir(dir.join("geo"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.file_name().unwrap().to_string_lossy().ends_with(&format!("_{f}.obj")))
            .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with("ground"))
            .collect();
        found.sort();
        assert_eq!(found.len(), 1, "one character mesh per frame: {found:?}");
        obj_triangles(&found[0])
    };
    let (prev, now_m, next) = (mesh(9), mesh(10), mesh(11));
    assert_eq!(prev.len(), now_m.len());
    let (mut checked, mut worst, mut largest) = (0usize, 0.0f64, 0.0f64);
    for i in 0..ch["object_id"].len() {
        // Object 1 is the ground; the character is object 2.
        if ch["object_id"][i] != 2.0 {
            continue;
        }
        let p = pixel_p(&ch, i);
        let Some((k, (wts, d))) =
            now_m.iter().enumerate().map(|(k, t)| (k, locate(t, p))).min_by(|a, b| a.1.1.total_cmp(&b.1.1))
        else {
            continue;
        };
        if d > 1e-5 {
            continue;
        }
        let at = |m: &Vec<[DVec3; 3]>| m[k][0] * wts[0] + m[k][1] * wts[1] + m[k][2] * wts[2];
        let now = cams[&10].project(p);
        let (n, b) = (cams[&11].project(at(&next)), cams[&9].project(at(&prev)));
        let want = [n.0 - now.0, n.1 - now.1, b.0 - now.0, b.1 - now.1];
        let fl = flow(&ch, i);
        for k in 0..4 {
            worst = worst.max((want[k] - fl[k]).abs());
        }
        largest = largest.max(want[0].hypot(want[1]));
        let (x, y) = (i % w, i / w);
        assert!(want.iter().zip(&fl).all(|(a, b)| (a - b).abs() < 1e-3), "pixel ({x}, {y}): {fl:?} vs {want:?}");
        checked += 1;
    }
    eprintln!("skinned flow: {checked} pixels, worst error {worst:.2e} px, largest flow {largest:.2} px");
    assert!(checked > 100, "{checked} pixels checked");
    assert!(largest > 0.5, "the character moves on screen");
}
