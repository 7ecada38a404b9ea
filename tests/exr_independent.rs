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
