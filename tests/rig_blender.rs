//! Deformed glTF vertices against Blender 5.3 (an independent evaluator: its glTF importer,
//! f-curves, armature deform and shape keys), through the real command:
//! `bake MODEL.gltf --no-render --times ... --export-geometry` and the PLY files it writes.
//! References and their tolerances: tests/data/blender/README.md (copied from
//! the shared Blender references, which a clean clone lacks).

mod common;

use std::path::{Path, PathBuf};

use common::{bake, repo, stderr};

fn read_npy_f32(path: &Path) -> (Vec<usize>, Vec<f32>) {
    let b = std::fs::read(path).unwrap();
    assert!(&b[..6] == b"\x93NUMPY" && b[6] == 1, "npy 1.0 expected");
    let h = u16::from_le_bytes([b[8], b[9]]) as usize;
    let header = std::str::from_utf8(&b[10..10 + h]).unwrap();
    assert!(header.contains("'<f4'") && header.contains("'fortran_order': False"));
    let s = &header[header.find("'shape': (").unwrap() + 10..];
    let shape: Vec<usize> = s[..s.find(')').unwrap()].split(',').filter_map(|x| x.trim().parse().ok()).collect();
    let data = b[10 + h..].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    (shape, data)
}

struct Model {
    name: &'static str,
    file: &'static str,
    /// Max |Blender − spec| (m) from the README's "slerp (spec)" column: the room a slerp
    /// (spec) implementation needs against Blender's nlerp between keys.
    slerp_tolerance: f64,
}

const MODELS: &[Model] = &[
    Model { name: "RiggedSimple", file: "RiggedSimple.glb", slerp_tolerance: 3.99e-3 },
    Model { name: "RiggedFigure", file: "RiggedFigure.glb", slerp_tolerance: 9.61e-4 },
    Model { name: "CesiumMan", file: "CesiumMan.glb", slerp_tolerance: 4.10e-5 },
    Model { name: "SimpleSkin", file: "SimpleSkin.gltf", slerp_tolerance: 2.43e-3 },
    Model { name: "SimpleMorph", file: "SimpleMorph.gltf", slerp_tolerance: 2.2e-7 },
    Model { name: "AnimatedMorphCube", file: "AnimatedMorphCube.gltf", slerp_tolerance: 1.65e-6 },
    Model { name: "BoxAnimated", file: "BoxAnimated.gltf", slerp_tolerance: 7.57e-2 },
    Model { name: "AnimatedTriangle", file: "AnimatedTriangle.gltf", slerp_tolerance: 1.60e-2 },
    Model { name: "InterpolationSuite", file: "InterpolationSuite.gltf", slerp_tolerance: 7.03e-2 },
];

struct Comparison {
    /// Worst distance per vertex row over all times.
    per_row: Vec<f64>,
    diagonal: f64,
}

/// Runs the export and measures the distance of every row to Blender's.
fn compare(m: &Model, rotation: &str) -> Comparison {
    let refdir = repo().join("tests/data/blender").join(m.name);
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(refdir.join("meta.json")).unwrap()).unwrap();
    let (shape, expected) = read_npy_f32(&refdir.join("positions.npy"));
    let (nt, nv) = (shape[0], shape[1]);
    let times: Vec<f64> = meta["times_s"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap()).collect();
    assert_eq!(times.len(), nt);
    let tmp = tempfile::tempdir().unwrap();
    let model: PathBuf = repo().join("tests/data/gltf").join(m.name).join(m.file);
    let times_arg = times.iter().map(|t| format!("{t:?}")).collect::<Vec<_>>().join(",");
    let out = bake(
        tmp.path(),
        &[
            model.to_str().unwrap(),
            "--no-render",
            "--quiet",
            "--times",
            &times_arg,
            "--rotation-interpolation",
            rotation,
            "--export-geometry",
            "cache/{mesh}_{frame:02}.ply",
        ],
    );
    assert!(out.status.success(), "{}: {}", m.name, stderr(&out));
    // Rows: glTF nodes with a mesh in node order, their primitives in order (README).
    let inst = m.file.rsplit_once('.').unwrap().0;
    let mut per_row = vec![0.0f64; nv];
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for e in expected.chunks_exact(3) {
        for c in 0..3 {
            lo[c] = lo[c].min(e[c] as f64);
            hi[c] = hi[c].max(e[c] as f64);
        }
    }
    let diagonal = (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum::<f64>().sqrt();
    for entry in meta["layout"].as_array().unwrap() {
        let node = entry["node"].as_u64().unwrap();
        let label = entry["node_name"].as_str().map(str::to_string).unwrap_or_else(|| format!("node{node}"));
        let prims = entry["primitives"].as_array().unwrap();
        for p in prims {
            let k = p["primitive"].as_u64().unwrap();
            let (offset, count) = (p["offset"].as_u64().unwrap() as usize, p["count"].as_u64().unwrap() as usize);
            let mesh = if prims.len() > 1 { format!("{inst}.{label}.{k}") } else { format!("{inst}.{label}") };
            let mesh: String =
                mesh.chars().map(|c| if c.is_ascii_alphanumeric() || "_-.".contains(c) { c } else { '_' }).collect();
            for (ti, _) in times.iter().enumerate() {
                let f = tmp.path().join(format!("cache/{mesh}_{ti:02}.ply"));
                let bytes = std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
                let got = bake::output::geometry::read_ply_positions(&bytes).unwrap();
                assert_eq!(got.len(), count, "{}: {mesh} vertex count", m.name);
                for (i, g) in got.iter().enumerate() {
                    let row = offset + i;
                    let e = &expected[(ti * nv + row) * 3..(ti * nv + row) * 3 + 3];
                    let d = ((g.x as f64 - e[0] as f64).powi(2)
                        + (g.y as f64 - e[1] as f64).powi(2)
                        + (g.z as f64 - e[2] as f64).powi(2))
                    .sqrt();
                    per_row[row] = per_row[row].max(d);
                }
            }
        }
    }
    Comparison { per_row, diagonal }
}

#[test]
fn nlerp_matches_blender_to_1e5_of_the_diagonal() {
    let mut report = String::new();
    let mut failed = Vec::new();
    for m in MODELS {
        let c = compare(m, "nlerp");
        let worst = c.per_row.iter().cloned().fold(0.0, f64::max);
        let rel = worst / c.diagonal;
        report += &format!("{:<20} max {:.3e} m = {:.2e} x diagonal ({:.3} m)\n", m.name, worst, rel, c.diagonal);
        if rel > 1e-5 {
            failed.push(m.name);
        }
    }
    eprintln!("{report}");
    assert!(failed.is_empty(), "beyond 1e-5 x diagonal: {failed:?}\n{report}");
}

#[test]
fn slerp_matches_blender_within_the_readme_tolerances() {
    let mut report = String::new();
    let mut failed = Vec::new();
    for m in MODELS {
        let c = compare(m, "slerp");
        let floor = 1e-5 * c.diagonal;
        let mut worst: f64 = 0.0;
        for (row, d) in c.per_row.iter().enumerate() {
            // InterpolationSuite: only rotation_LINEAR (rows 96..120) differs between the two;
            // every other row must still match to 1e-5 x diagonal.
            let tol = if m.name == "InterpolationSuite" && !(96..120).contains(&row) {
                floor
            } else {
                m.slerp_tolerance * 1.01 + floor
            };
            if *d > tol {
                failed.push(format!("{} row {row}: {d:.3e} > {tol:.3e}", m.name));
            }
            worst = worst.max(*d);
        }
        report += &format!("{:<20} max {:.3e} m (README spec-vs-Blender {:.3e})\n", m.name, worst, m.slerp_tolerance);
    }
    eprintln!("{report}");
    assert!(failed.is_empty(), "{}\n{report}", failed[..failed.len().min(10)].join("\n"));
}
