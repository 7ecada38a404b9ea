//! The default scene for a `.glb` / `.gltf` given to `bake` in place of a scene file: the
//! file's first camera if it has one, else a camera framing the animated bounds; a sun and a
//! constant sky; the chosen (default: first) animation over its whole key range at 24 fps.

use std::path::Path;

use glam::Vec3;

use super::{Scene, SceneError, load_scene_str};

fn toml_str(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn scene_text(file: &Path, stem: &str, animation: Option<&str>, frames: &str, camera: &str) -> String {
    let anim = match animation {
        None => String::new(),
        Some(a) => match a.parse::<u64>() {
            Ok(i) => format!("animation = {i}\n"),
            Err(_) => format!("animation = {}\n", toml_str(a)),
        },
    };
    format!(
        "[output]\npath = {path}\nresolution = [640, 360]\nfps = 24\nframes = {frames}\n\n\
         [render]\nspp = 64\ntonemap = \"aces\"\n\n{camera}\n\
         [environment]\nradiance = [0.35, 0.4, 0.5]\nsun_direction = [0.4, 1.0, 0.6]\nsun_irradiance = [2.5, 2.4, 2.2]\n\n\
         [[gltf]]\nname = {name}\nfile = {file}\n{anim}",
        path = toml_str(&format!("out/{stem}_{{frame:04}}.png")),
        frames = toml_str(frames),
        name = toml_str(stem),
        file = toml_str(&file.display().to_string()),
    )
}

/// Loads `file` with the default scene around it.
pub fn for_gltf(file: &Path, animation: Option<&str>) -> Result<Scene, SceneError> {
    let abs =
        std::fs::canonicalize(file).map_err(|e| SceneError::whole_file(file, format!("cannot read glTF file: {e}")))?;
    let stem = super::gltf::sanitize(&abs.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
    let cwd = std::env::current_dir().unwrap_or_default();
    let fake = cwd.join(format!("{stem}.default-scene.toml"));
    let placeholder = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";
    let first = load_scene_str(&fake, &scene_text(&abs, &stem, animation, "0", placeholder))
        .map_err(|e| strip(file, &abs, e))?;
    // The clip's key range, over every animated node.
    let (mut start, mut end) = (0.0f64, 0.0f64);
    for n in &first.animation.nodes {
        if let Some(c) = n.clock {
            (start, end) = (c.start.min(start), c.end.max(end));
        }
    }
    let last = (end * 24.0).ceil().max(0.0) as i64;
    let frames = format!("{}..={last}", (start * 24.0).floor().min(last as f64) as i64);
    let camera = match first_camera(&abs) {
        Some((node, yfov)) => format!("[camera]\nparent = {}\nvfov = {yfov}\n", toml_str(&format!("{stem}/{node}"))),
        None => {
            // Bounds over 9 times across the clip, so a walk stays in frame.
            let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
            for k in 0..9 {
                let t = start + (end - start) * k as f64 / 8.0;
                let pose = crate::world::World::pose(&first, t);
                for o in &first.objects {
                    for p in crate::rig::deform(o, &pose).positions {
                        (lo, hi) = (lo.min(p), hi.max(p));
                    }
                }
            }
            if !lo.is_finite() {
                (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
            }
            let c = (lo + hi) * 0.5;
            let r = ((hi - lo).length() * 0.5).max(1e-3);
            let vfov = 35.0f32;
            let dist = r / (vfov.to_radians() * 0.5).sin() * 1.05;
            let dir = Vec3::new(0.35, 0.25, 1.0).normalize();
            let p = c + dir * dist;
            format!(
                "[camera]\nposition = [{}, {}, {}]\nlook_at = [{}, {}, {}]\nvfov = {vfov}\n",
                p.x, p.y, p.z, c.x, c.y, c.z
            )
        }
    };
    load_scene_str(&fake, &scene_text(&abs, &stem, animation, &frames, &camera)).map_err(|e| strip(file, &abs, e))
}

/// The first perspective camera of the file's default scene: (node label, yfov in degrees).
fn first_camera(path: &Path) -> Option<(String, f64)> {
    let doc = gltf::Gltf::open(path).ok()?;
    let labels = super::gltf::node_labels(&doc.document);
    doc.document.nodes().find_map(|n| match n.camera()?.projection() {
        gltf::camera::Projection::Perspective(p) => Some((labels[n.index()].clone(), (p.yfov() as f64).to_degrees())),
        _ => None,
    })
}

/// Errors from the generated text are about the glTF file: report them against it.
fn strip(file: &Path, abs: &Path, e: SceneError) -> SceneError {
    let prefix = format!("{}: ", abs.display());
    SceneError::whole_file(file, e.message.strip_prefix(&prefix).unwrap_or(&e.message).to_string())
}
