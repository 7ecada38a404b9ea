//! The TOML scene format: parse, validate with `file:line:column` errors, and assemble the
//! plain [`Scene`]. This file only orchestrates; each table has a file of its own:
//!
//! - `doc.rs`: spans of keys and values, the located-error context;
//! - `schema/`: the format as serde structs (every key documented; `[output]` and `[render]`
//!   in `schema/settings.rs`);
//! - `settings.rs`: `[output]`, `[render]`; `objects.rs`: `[[material]]`, `[[mesh]]`;
//! - `transform.rs`: transform and rotation tables; `environment.rs`: `[environment]`;
//! - `animation.rs`: `[[node]]`, `[camera]` and every track; `rigging.rs`: `[[gltf]]`,
//!   `[[rig]]`, `[[ik]]`; `usd.rs`: `[[usd]]`; `post.rs`: `[[post]]`.

mod animation;
mod doc;
mod environment;
mod objects;
mod post;
mod rigging;
pub(crate) mod schema;
mod settings;
mod transform;
mod usd;

use std::path::Path;

use toml::de::DeTable;

use crate::io::error::{SceneError, explain_serde_message};
use crate::model::Scene;
use doc::Ctx;
use schema::{SceneFile, TOP_LEVEL_KEYS};

/// Reads and validates the scene at `path`.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SceneError::whole_file(path, format!("cannot read scene file: {e}")))?;
    load_scene_str(path, &text)
}

/// Validates scene text as if read from `path` (relative paths resolve against its folder).
pub fn load_scene_str(path: &Path, text: &str) -> Result<Scene, SceneError> {
    let doc = DeTable::parse(text)
        .map_err(|e| SceneError::at(path, text, e.span(), format!("invalid TOML: {}", e.message().trim())))?;
    // Unknown top-level tables, with a suggestion (serde's message lists them too, but the
    // span is better here: it points at the key).
    for (key, _) in doc.get_ref().iter() {
        let k: &str = key.get_ref();
        if !TOP_LEVEL_KEYS.contains(&k) {
            let hint = crate::suggest::closest(k, TOP_LEVEL_KEYS)
                .map(|s| format!("; did you mean `{s}`?"))
                .unwrap_or_default();
            return Err(SceneError::at(
                path,
                text,
                Some(key.span()),
                format!("unknown table `{k}`{hint} (valid: {})", TOP_LEVEL_KEYS.join(", ")),
            ));
        }
    }
    let file: SceneFile = toml::from_str(text).map_err(|e| {
        let msg = explain_serde_message(e.message());
        let msg = if msg.contains("untagged enum ScaleSpec") {
            "expected a number or an array of 3 numbers".to_string()
        } else {
            msg
        };
        SceneError::at(path, text, e.span(), msg)
    })?;
    let ctx = Ctx { file: path, text, doc: &doc };
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    build(&ctx, &dir, file)
}

fn build(ctx: &Ctx, dir: &Path, f: SceneFile) -> Result<Scene, SceneError> {
    let output = settings::output(ctx, dir, &f.output)?;
    let render = settings::render(ctx, &f.render)?;
    let (mut nodes, mut node_by_name) = animation::nodes(ctx, &f.nodes, output.fps)?;
    let (mut materials, by_name) = objects::materials(ctx, dir, &f.materials)?;
    let mut material_tracks = Vec::new();
    for (i, m) in f.materials.iter().enumerate() {
        material_tracks.push(animation::material(ctx, i, m, output.fps)?);
    }
    let mut gltf_objects = Vec::new();
    let mut gltf_lights = Vec::new();
    let mut gltf_light_tracks = Vec::new();
    let mut parts = rigging::Parts {
        nodes: &mut nodes,
        node_by_name: &mut node_by_name,
        materials: &mut materials,
        material_tracks: &mut material_tracks,
        material_by_name: &by_name,
        objects: &mut gltf_objects,
        lights: &mut gltf_lights,
        light_tracks: &mut gltf_light_tracks,
    };
    let mut warnings = rigging::gltf_instances(ctx, dir, &f.gltf, output.fps, &mut parts)?;
    let (usd_warnings, usd_environment) = usd::usd_stages(ctx, dir, &f.usd, &mut parts)?;
    warnings.extend(usd_warnings);
    let camera = animation::camera(ctx, &f.camera, &node_by_name, output.fps)?;
    let node_ref = |at: &[doc::Seg], name: &str| animation::node_ref(ctx, at, name, &node_by_name);
    let mut objects = objects::meshes(ctx, dir, &f.meshes, &f.materials, &by_name, &node_ref)?;
    rigging::rigs(ctx, &f.rig, &nodes, &node_by_name, &mut objects)?;
    objects::instances(ctx, &f.instances, &f.meshes, &f.materials, &mut objects, &by_name, &node_ref)?;
    objects.extend(gltf_objects);
    let ik = rigging::ik_chains(ctx, &f.ik, &nodes, &node_by_name)?;
    let (mut environment, mut lights) = environment::environment(ctx, dir, &f.environment)?;
    let has_environment = ctx.doc.get_ref().iter().any(|(k, _)| k.get_ref() == "environment");
    if let (Some(env), false) = (usd_environment, has_environment) {
        environment = env;
    }
    lights.extend(environment::lights(ctx, &f.lights, &node_ref)?);
    // Light tracks are parallel to the lights: the scene's own do not animate.
    let mut light_tracks: Vec<_> = lights.iter().map(|_| None).collect();
    light_tracks.extend(gltf_light_tracks);
    lights.extend(gltf_lights);
    Ok(Scene {
        warnings,
        lights,
        source: ctx.file.to_path_buf(),
        output,
        render,
        materials,
        objects,
        environment,
        post: post::post_passes(ctx, dir, &f.post)?,
        animation: crate::anim::Animation { nodes, camera, materials: material_tracks, lights: light_tracks },
        ik,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rotation::euler_order;
    use glam::DQuat;

    fn err(text: &str) -> String {
        load_scene_str(Path::new("t.toml"), text).unwrap_err().to_string()
    }

    const CAM: &str = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";

    #[test]
    fn unknown_key_names_line_column_and_suggestion() {
        let e = err(&format!("{CAM}[render]\nsppp = 4\n"));
        assert!(e.starts_with("t.toml:5:1:"), "{e}");
        assert!(e.contains("did you mean `spp`"), "{e}");
    }

    #[test]
    fn negative_spp_is_located() {
        let e = err(&format!("{CAM}[render]\nspp = -3\n"));
        assert!(e.starts_with("t.toml:5:7:"), "{e}");
        assert!(e.contains("render.spp"), "{e}");
    }

    #[test]
    fn nan_is_refused() {
        let e = err(&format!("{CAM}[environment]\nradiance = [nan, 0, 0]\n"));
        assert!(e.contains("environment.radiance") && e.contains("finite"), "{e}");
        assert!(e.starts_with("t.toml:5:"), "{e}");
    }

    #[test]
    fn thin_lens_keys_are_checked_and_located() {
        let c = |body: &str| load_scene_str(Path::new("t.toml"), &format!("{CAM}{body}"));
        let e = c("aperture_radius = -0.1\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:4:19:") && e.contains("radius >= 0"), "{e}");
        let e = c("fstop = 2.8\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:4:9:") && e.contains("focal_length"), "{e}");
        let e = c("blades = 2\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:4:10:") && e.contains("3 or more"), "{e}");
        let e = c("aperture_radius = 0.1\nfstop = 2\nfocal_length = 0.05\n").unwrap_err().to_string();
        assert!(e.contains("not both"), "{e}");
        let e = c("focus_distance = 0\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:4:18:") && e.contains("> 0"), "{e}");
        // fstop and focal length give the radius; the focus defaults to the look_at distance.
        let s = c("fstop = 2\nfocal_length = 0.05\nblades = 6\n").unwrap();
        let lens = &s.animation.camera.lens;
        assert!((lens.aperture_radius - 0.0125).abs() < 1e-12 && (lens.focus_distance - 5.0).abs() < 1e-12);
        assert_eq!(lens.blades, 6);
        // Animated focus: a track on focus_distance, checked per key.
        let track = "[[camera.track]]\nproperty = \"focus_distance\"\nkeys = [{ time = 0, value = 2 }, { time = 1, value = -1 }]\n";
        let e = c(&format!("aperture_radius = 0.1\n{track}")).unwrap_err().to_string();
        assert!(e.contains("focus_distance") && e.contains("key 1"), "{e}");
    }

    #[test]
    fn shutter_keys_are_checked_and_located() {
        let r = |body: &str| load_scene_str(Path::new("t.toml"), &format!("{CAM}[render]\n{body}"));
        let e = r("shutter = 1.5\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:5:11:") && e.contains("[0, 1]"), "{e}");
        let e = r("motion_steps = 0\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:5:16:") && e.contains("1..=64"), "{e}");
        let e = r("shutter_position = \"middle\"\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:5:20:") && e.contains("center"), "{e}");
        let e = r("shuter = 0.5\n").unwrap_err().to_string();
        assert!(e.contains("shutter"), "the closest key is named: {e}");
        let e = r("shutter_curve = [0, 0]\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:5:17:") && e.contains("not all 0"), "{e}");
        let e = r("shutter_curve = [1, -1]\n").unwrap_err().to_string();
        assert!(e.contains(">= 0"), "{e}");
        let s =
            r("shutter = 0.5\nshutter_position = \"end\"\nmotion_steps = 4\nshutter_curve = [0, 1, 1, 0]\n").unwrap();
        assert_eq!(s.render.shutter_curve, vec![0.0, 1.0, 1.0, 0.0]);
        assert_eq!((s.render.shutter, s.render.motion_steps), (0.5, 4));
        assert_eq!(s.render.shutter_interval(1.0, 24.0), (1.0 - 0.5 / 24.0, 1.0));
    }

    #[test]
    fn adaptive_sampling_keys_are_checked_and_located() {
        let r = |body: &str| load_scene_str(Path::new("t.toml"), &format!("{CAM}[render]\nspp = 64\n{body}"));
        let e = r("adaptive_threshold = -0.1\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:6:22:") && e.contains("[0, 1]"), "{e}");
        let e = r("adaptive_min_spp = 12\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:6:20:") && e.contains("power of two"), "{e}");
        let e = r("adaptive_min_spp = 128\n").unwrap_err().to_string();
        assert!(e.contains("4..=spp (64)"), "{e}");
        let e = r("adaptive_treshold = 0.01\n").unwrap_err().to_string();
        assert!(e.contains("adaptive_threshold"), "the closest key is named: {e}");
        let s = r("adaptive_threshold = 0.01\nadaptive_min_spp = 16\n").unwrap();
        assert_eq!((s.render.adaptive_threshold, s.render.adaptive_min_spp), (0.01, 16));
        assert_eq!(s.render.adaptive_metric, crate::model::AdaptiveMetric::Relative);
        let s = r("adaptive_threshold = 0.01\nadaptive_metric = \"absolute\"\n").unwrap();
        assert_eq!(s.render.adaptive_metric, crate::model::AdaptiveMetric::Absolute);
        let e = r("adaptive_threshold = 2\n").unwrap_err().to_string();
        assert!(e.contains("[0, 1]"), "{e}");
        let s = r("adaptive_threshold = 2\nadaptive_metric = \"absolute\"\n").unwrap();
        assert_eq!(s.render.adaptive_threshold, 2.0, "an absolute threshold is a radiance, unbounded");
        let e = r("adaptive_metric = \"absolute\"\nadaptive_threshold = -1\n").unwrap_err().to_string();
        assert!(e.contains("radiance >= 0"), "{e}");
        let e = r("adaptive_metric = \"abs\"\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:6:19:") && e.contains("relative") && e.contains("absolute"), "{e}");
    }

    #[test]
    fn light_strategy_is_read_and_checked() {
        use crate::model::LightStrategy;
        let r = |body: &str| load_scene_str(Path::new("t.toml"), &format!("{CAM}[render]\n{body}"));
        assert_eq!(r("").unwrap().render.light_strategy, LightStrategy::Auto);
        assert_eq!(r("light_strategy = \"all\"\n").unwrap().render.light_strategy, LightStrategy::All);
        assert_eq!(r("light_strategy = \"one\"\n").unwrap().render.light_strategy, LightStrategy::One);
        let e = r("light_strategy = \"every\"\n").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:5:18:") && e.contains("auto") && e.contains("all"), "{e}");
        let e = r("light_stratgy = \"all\"\n").unwrap_err().to_string();
        assert!(e.contains("light_strategy"), "the closest key is named: {e}");
    }

    #[test]
    fn bad_materials_lights_and_maps_are_located() {
        let m = |body: &str| err(&format!("{CAM}[[material]]\nname = \"m\"\n{body}"));
        let e = m("type = \"plastic\"\n");
        assert!(e.starts_with("t.toml:6:8:") && e.contains("pbr") && e.contains("thin-dielectric"), "{e}");
        let e = m("type = \"pbr\"\nroughness = 1.5\n");
        assert!(e.starts_with("t.toml:7:13:") && e.contains("roughness") && e.contains("[0, 1]"), "{e}");
        let e = m("type = \"dielectric\"\nint_ior = 0\n");
        assert!(e.starts_with("t.toml:7:11:") && e.contains("> 0"), "{e}");
        let e = m("type = \"conductor\"\n");
        assert!(e.contains("eta") && e.contains("k"), "{e}");
        let e = m("texture = \"nope.png\"\n");
        assert!(e.starts_with("t.toml:6:11:") && e.contains("texture not found"), "{e}");
        let e = m("normal_map = \"tests/data/gltf-pbr/scene.json\"\n");
        assert!(e.contains("material[0].normal_map") && e.contains("cannot read image"), "{e}");
        let e = err(&format!("{CAM}[environment]\nmap = \"sky.exr\"\n"));
        assert!(e.starts_with("t.toml:5:7:") && e.contains("environment map not found"), "{e}");
        let e = err(&format!("{CAM}[[light]]\ntype = \"spot\"\nposition = [0, 1, 0]\n"));
        assert!(e.contains("light[0].direction") && e.contains("needs a `direction`"), "{e}");
        let e = err(&format!("{CAM}[[light]]\ntype = \"area\"\n"));
        assert!(e.starts_with("t.toml:5:8:") && e.contains("point"), "{e}");
    }

    #[test]
    fn a_normal_map_needs_texture_coordinates() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let png = root.join("scenes/materials/lights-texture/checker.png");
        let e = load_scene_str(
            &root.join("t.toml"),
            &format!(
                "{CAM}[[material]]\nname = \"m\"\nnormal_map = \"{}\"\n[[mesh]]\nshape = \"sphere\"\nmaterial = \"m\"\n",
                png.display()
            ),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("has a normal map") && e.contains("no texture coordinates"), "{e}");
    }

    #[test]
    fn unknown_material_is_suggested() {
        let e =
            err(&format!("{CAM}[[material]]\nname = \"white\"\n[[mesh]]\nshape = \"sphere\"\nmaterial = \"whte\"\n"));
        assert!(e.contains("did you mean \"white\""), "{e}");
        assert!(e.starts_with("t.toml:8:12:"), "{e}");
    }

    #[test]
    fn second_mesh_error_points_at_second_mesh() {
        let e = err(&format!(
            "{CAM}[[material]]\nname = \"w\"\n[[mesh]]\nshape = \"plane\"\nmaterial = \"w\"\n[[mesh]]\nshape = \"plane\"\nmaterial = \"w\"\ntransform = {{ scale = [1, nan, 1] }}\n"
        ));
        assert!(e.contains("mesh[1].transform.scale"), "{e}");
        assert!(e.starts_with("t.toml:12:"), "{e}");
    }

    #[test]
    fn euler_order_is_intrinsic() {
        // Intrinsic XYZ = Rx * Ry * Rz on column vectors.
        let q = DQuat::from_euler(euler_order("XYZ").unwrap(), 0.3, -0.7, 1.1);
        let m =
            glam::DMat3::from_rotation_x(0.3) * glam::DMat3::from_rotation_y(-0.7) * glam::DMat3::from_rotation_z(1.1);
        let d = glam::DMat3::from_quat(q) - m;
        assert!(d.to_cols_array().iter().all(|x| x.abs() < 1e-12));
    }
}
