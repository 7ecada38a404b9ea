//! Our EXR files read by an independent reader: the OpenEXR project's own Python bindings
//! (C++ library, not the `exr` crate we write with). It needs them installed, so it is
//! ignored by a plain `cargo test`; `bash tests/run.sh` (the README's test command, which CI
//! runs) installs them and runs it with `--ignored`, where a missing reader is a failure.

use std::process::Command;

use bake::model::ExrPrecision;
use bake::render::film::Image;
use glam::Vec3;

const READER: &str = r#"
import sys, json, OpenEXR, numpy as np
with OpenEXR.File(sys.argv[1], separate_channels=True) as f:
    ch = f.channels()
    names = sorted(ch.keys())
    out = {"names": names}
    for n in ("R", "G", "B"):
        a = ch[n].pixels
        out[n] = a.astype(np.float64).ravel().tolist()
        out[n + "_dtype"] = str(a.dtype)
        out["shape"] = list(a.shape)
print(json.dumps(out))
"#;

fn python() -> String {
    std::env::var("BAKE_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn reader_available() -> Result<(), String> {
    let o = Command::new(python()).args(["-c", "import OpenEXR, numpy"]).output().map_err(|e| e.to_string())?;
    if o.status.success() { Ok(()) } else { Err(String::from_utf8_lossy(&o.stderr).into_owned()) }
}

#[test]
#[ignore = "needs the OpenEXR Python bindings: bash tests/run.sh installs them and runs this"]
fn openexr_reads_our_files() {
    if let Err(why) = reader_available() {
        panic!(
            "no OpenEXR Python module for {} ({why}); pip install OpenEXR numpy, or run bash tests/run.sh",
            python()
        );
    }
    let (w, h) = (7u32, 5u32);
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            img.pixels[(y * w + x) as usize] = Vec3::new(x as f32 * 0.5, y as f32 * 0.25, 100.0 + (x * y) as f32);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    for (prec, dtype) in [(ExrPrecision::F32, "float32"), (ExrPrecision::F16, "float16")] {
        let path = dir.path().join(format!("{prec:?}.exr"));
        std::fs::write(&path, bake::output::encode_exr(&img, prec).unwrap()).unwrap();
        let o = Command::new(python()).args(["-c", READER, path.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["names"], serde_json::json!(["B", "G", "R"]));
        assert_eq!(v["shape"], serde_json::json!([h, w]), "rows x columns");
        for (k, name) in ["R", "G", "B"].iter().enumerate() {
            assert_eq!(v[format!("{name}_dtype")], dtype);
            let vals = v[*name].as_array().unwrap();
            for (i, val) in vals.iter().enumerate() {
                let expect = img.pixels[i][k] as f64;
                assert!((val.as_f64().unwrap() - expect).abs() <= 1e-3 * expect.abs().max(1.0), "{name}[{i}]");
            }
        }
    }
}

const AOV_READER: &str = r#"
import sys, json, OpenEXR, numpy as np
with OpenEXR.File(sys.argv[1], separate_channels=True) as f:
    ch = f.channels()
    out = {"names": sorted(ch.keys())}
    h, w = ch["Z"].pixels.shape
    out["Z_centre"] = float(ch["Z"].pixels[h // 2, w // 2])
    out["Z_corner"] = str(ch["Z"].pixels[0, 0])
    out["ids"] = sorted(set(int(v) for v in ch["object_id"].pixels.ravel()))
    out["id_dtype"] = str(ch["object_id"].pixels.dtype)
    out["flow_centre"] = float(ch["motion.forward.X"].pixels[h // 2, w // 2])
print(json.dumps(out))
"#;

#[test]
#[ignore = "needs the OpenEXR Python bindings: bash tests/run.sh installs them and runs this"]
fn openexr_reads_the_aov_channels_by_their_documented_names() {
    if let Err(why) = reader_available() {
        panic!("no OpenEXR Python module for {} ({why}); run bash tests/run.sh", python());
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("a.toml");
    std::fs::write(
        &scene,
        "[output]\npath = \"a_{frame}.exr\"\nresolution = [32, 24]\n\
         aovs = [\"albedo\", \"normal\", \"depth\", \"position\", \"object_id\", \"material_id\", \"alpha\", \"motion\"]\n\
         [render]\nspp = 2\n[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\nvfov = 40\n\
         [[material]]\nname = \"grey\"\nalbedo = [0.5, 0.5, 0.5]\n\
         [[node]]\nname = \"n\"\n[[node.track]]\nproperty = \"translation\"\n\
         keys = [{ frame = 0, value = [0, 0, 0] }, { frame = 10, value = [1, 0, 0] }]\n\
         [[mesh]]\nshape = \"cube\"\nmaterial = \"grey\"\nnode = \"n\"\n",
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_bake")).args([scene.to_str().unwrap(), "-q"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let exr = dir.path().join("a_0.exr");
    let o = Command::new(python()).args(["-c", AOV_READER, exr.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let names: Vec<&str> = v["names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    for n in [
        "R",
        "G",
        "B",
        "A",
        "albedo.R",
        "albedo.G",
        "albedo.B",
        "N.X",
        "N.Y",
        "N.Z",
        "Z",
        "P.X",
        "P.Y",
        "P.Z",
        "object_id",
        "material_id",
        "motion.forward.X",
        "motion.forward.Y",
        "motion.backward.X",
        "motion.backward.Y",
    ] {
        assert!(names.contains(&n), "channel {n} missing from {names:?}");
    }
    // The cube's front face z = 1 is 4 units in front of the camera at the centre.
    assert!((v["Z_centre"].as_f64().unwrap() - 4.0).abs() < 1e-5, "{}", v["Z_centre"]);
    assert_eq!(v["Z_corner"], "inf");
    assert_eq!(v["ids"], serde_json::json!([0, 1]));
    assert_eq!(v["id_dtype"], "float32");
    // The cube slides 0.1 along +x per frame, 4 units away: (0.1 / 4) x (12 / tan 20°) px.
    let want = 0.1 / 4.0 * 12.0 / 20f64.to_radians().tan();
    assert!((v["flow_centre"].as_f64().unwrap() - want).abs() < 1e-3, "{} vs {want}", v["flow_centre"]);
    assert!(dir.path().join("ids.json").is_file());
}
