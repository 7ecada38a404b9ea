//! Instances: a mesh placed by several objects is stored once and traced through a two-level
//! tree. Checked against the same scene flattened (`[render] instances = false`):
//! - the image, within the golden metric of `compare.rs` and a mean absolute difference
//!   (rays meet the triangles in object space, so hits differ from the flattened ones in
//!   the last bits of t; the bits are not the same);
//! - the object-ID AOV per instance and the motion AOV of animated instances, exactly but for
//!   pixels on silhouettes;
//! - memory: 144 placements of the bunny hold about what one does (`bake bench memory`);
//! - glTF: EXT_mesh_gpu_instancing places a mesh as 125 nodes would, stored once.

mod common;
use common::*;

use bake::model::Aov;

/// Three bunnies (one the `[[mesh]]`, two instances of another material: turned, scaled
/// unevenly), two spheres (a rough conductor and a diffuse one), a floor and an area light.
fn scene(instances: &str, extra: &str) -> String {
    let bunny = repo().join("scenes/assets/stanford-bunny.obj.gz");
    format!(
        r#"
[output]
resolution = [64, 48]
[render]
spp = 8
seed = 3
instances = "{instances}"
[camera]
position = [0.02, 0.17, 0.36]
look_at = [-0.017, 0.1, 0.0]
vfov = 45
[environment]
radiance = [0.3, 0.4, 0.5]
[[material]]
name = "clay"
albedo = [0.8, 0.62, 0.45]
[[material]]
name = "grey"
albedo = [0.5, 0.5, 0.5]
[[material]]
name = "gold"
type = "conductor"
eta = [0.143, 0.374, 1.442]
k = [3.983, 2.385, 1.603]
alpha = 0.05
[[material]]
name = "light"
albedo = [0, 0, 0]
emission = [1, 1, 1]
emission_strength = 10
[[mesh]]
name = "bunny"
file = "{bunny}"
material = "clay"
[[instance]]
of = "bunny"
material = "grey"
transforms = [
  {{ translation = [-0.12, 0, -0.05], rotation = {{ euler = [0, 60, 10] }}, scale = [1.2, 0.8, 1.0] }},
  {{ translation = [0.1, 0.0, -0.1], rotation = {{ euler = [0, -90, 0] }}, scale = 0.7 }},
]
[[mesh]]
name = "ball"
shape = "sphere"
material = "gold"
transform = {{ translation = [0.08, 0.06, 0.05], scale = 0.025 }}
[[mesh]]
shape = "sphere"
material = "grey"
transform = {{ translation = [-0.07, 0.05, 0.08], scale = 0.02 }}
[[mesh]]
shape = "plane"
material = "grey"
transform = {{ translation = [0, 0.0334, 0], scale = 2 }}
[[mesh]]
shape = "plane"
material = "light"
flip_normals = true
transform = {{ translation = [0.15, 0.45, 0.2], rotation = {{ euler = [-30, 0, 20] }}, scale = 0.12 }}
{extra}
"#,
        bunny = bunny.display()
    )
}

fn render(text: &str, layers: &[Aov], frame: i64) -> (bake::render::film::Frame, bake::eval::World) {
    let s = scene_from_str(text);
    let world = bake::eval::World::at_frame(&s, frame);
    let settings = bake::render::Settings::new(&s.render, &s.output);
    let f = render_frame_at_every_width(&world, settings, layers, frame);
    (f, world)
}

fn layer<'a>(f: &'a bake::render::film::Frame, name: &str) -> &'a [f32] {
    f.layers.iter().flat_map(|l| &l.channels).find(|(n, _)| *n == name).map(|(_, v)| &v[..]).expect(name)
}

#[test]
fn instanced_copies_render_the_image_of_flattened_copies() {
    let (on, w_on) = render(&scene("always", ""), &[Aov::ObjectId], 0);
    let (off, w_off) = render(&scene("never", ""), &[Aov::ObjectId], 0);
    // The bunnies and the two spheres are instances; the floor and the light (planes) stay
    // flat: the light emits, so the floor is the plane's only placement.
    assert_eq!(w_on.instancing.placements.len(), 5);
    assert_eq!(w_on.instancing.prototypes.len(), 2, "the bunny (whatever the material), the sphere");
    assert_eq!(w_off.instancing.placements.len(), 0);
    // `auto` flattens copies this small (a flat tree traces them faster).
    let auto = bake::eval::World::at_frame(&scene_from_str(&scene("auto", "")), 0);
    assert_eq!(auto.instancing.placements.len(), 0);
    assert_eq!(w_on.triangles.len(), 4);
    let d = bake::compare::diff(&on.image, &off.image, 0.016).unwrap();
    eprintln!("instanced vs flattened: {d:?}");
    assert!(d.failing_fraction <= 0.002, "{d:?}");
    assert!(d.mean_abs <= 2e-4, "{d:?}");
    // Each instance has its own object ID (its object's index + 1), as when flattened.
    let (a, b) = (layer(&on, "object_id"), layer(&off, "object_id"));
    let differ = a.iter().zip(b).filter(|(x, y)| x != y).count();
    let ids: std::collections::BTreeSet<u32> = a.iter().map(|&x| x as u32).collect();
    assert!(ids.len() >= 6, "{ids:?}");
    assert!(differ <= a.len() / 200, "{differ} of {} object IDs differ", a.len());
}

/// Two more bunnies on a node that turns and slides.
const SPINNING: &str = r#"
[[node]]
name = "spin"
[[node.track]]
property = "rotation"
keys = [{ time = 0, value = { euler = [0, 0, 0] } }, { time = 1, value = { euler = [0, 90, 0] } }]
[[node.track]]
property = "translation"
keys = [{ time = 0, value = [0, 0, 0] }, { time = 1, value = [0.05, 0.02, 0] }]
[[instance]]
of = "bunny"
node = "spin"
transforms = [{ translation = [0.05, 0, 0.05], scale = 0.5 }, { translation = [-0.06, 0, 0.04], scale = 0.4 }]
"#;

#[test]
fn animated_instances_have_the_motion_vectors_of_flattened_copies() {
    // Both extra bunnies ride on a node that slides and turns: their flow must be what the
    // flattened copies' is.
    let extra = SPINNING;
    let w = bake::eval::World::at_frame(&scene_from_str(&scene("always", extra)), 12);
    assert_eq!(w.instancing.placements.len(), 7);
    // Through the binary: the bake gives the renderer its neighbouring frames.
    let dir = tempfile::tempdir().unwrap();
    let channels = |mode: &str| {
        let text = scene(mode, extra).replace("[output]\n", "[output]\naovs = [\"motion\", \"object_id\"]\n");
        let path = dir.path().join(format!("{mode}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = dir.path().join(format!("{mode}.exr"));
        let o = bake(dir.path(), &[path.to_str().unwrap(), "--frames", "12", "-o", out.to_str().unwrap(), "-q"]);
        assert!(o.status.success(), "{}", stderr(&o));
        bake::output::read_exr_channels(&out).unwrap().2.into_iter().collect::<std::collections::HashMap<_, _>>()
    };
    let (on, off) = (channels("always"), channels("never"));
    let ids = (&on["object_id"], &off["object_id"]);
    let mut moving = 0;
    for c in ["motion.forward.X", "motion.forward.Y", "motion.backward.X", "motion.backward.Y"] {
        let (a, b) = (&on[c], &off[c]);
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            if ids.0[i] != ids.1[i] {
                continue; // a silhouette pixel: another surface
            }
            moving += (x.abs() > 0.01) as usize;
            assert!((x - y).abs() <= 1e-3 * (1.0 + y.abs()), "{c} at pixel {i}: {x} vs {y}");
        }
    }
    assert!(moving > 100, "the spinning instances move in {moving} samples of the flow");
}

#[test]
fn copies_placed_as_instances_cost_about_what_one_copy_does() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = repo().join("scenes/assets/stanford-bunny.obj.gz");
    let write = |name: &str, instances: &str| {
        let text = format!(
            "[output]\nresolution = [64, 48]\n[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n\
             [[material]]\nname = \"clay\"\nalbedo = [0.8, 0.6, 0.4]\n\
             [[mesh]]\nname = \"bunny\"\nfile = \"{}\"\nmaterial = \"clay\"\n{instances}",
            bunny.display()
        );
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let one = write("one.toml", "");
    let many = write(
        "many.toml",
        "[[instance]]\nof = \"bunny\"\nscatter = { count = 143, seed = 5, min = [-2, 0, -2], max = [2, 0, 2] }\n",
    );
    let report = |p: &std::path::Path, extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["bench", "memory", p.to_str().unwrap(), "--json"];
        args.extend(extra);
        let out = bake(dir.path(), &args);
        assert!(out.status.success(), "{}", stderr(&out));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let held = |r: &serde_json::Value| {
        ["mesh_bytes", "world_bytes", "instance_bytes", "tree_bytes"]
            .iter()
            .map(|k| r[k].as_u64().unwrap())
            .sum::<u64>()
    };
    let (a, b, flat) = (report(&one, &[]), report(&many, &[]), report(&many, &["--instances", "never"]));
    assert_eq!(b["instances"], 144);
    assert_eq!(b["triangles"].as_u64().unwrap(), 144 * a["triangles"].as_u64().unwrap());
    // One placement: a position, two matrices, a normal matrix, ids (`eval::world::Placement`),
    // and a top-level leaf.
    let records = 144 * 256;
    let (ha, hb, hf) = (held(&a), held(&b), held(&flat));
    eprintln!("held: one bunny {ha} B, 144 instanced {hb} B, 144 flattened {hf} B");
    assert!(hb as f64 <= 1.1 * ha as f64 + records as f64, "{hb} vs {ha}");
    assert!(hf > 100 * ha, "the flattened copies hold {hf} B");
}

#[test]
fn an_instance_names_a_mesh_and_says_which_there_are() {
    let text = scene("always", "[[instance]]\nof = \"buny\"\ntransform = { scale = 2 }\n");
    let err = bake::io::load_scene_str(&repo().join("tests/scenes/inline.toml"), &text).unwrap_err().to_string();
    assert!(err.contains("no [[mesh]] is named \"buny\"; did you mean \"bunny\"?"), "{err}");
    let text = scene("always", "[[instance]]\nof = \"bunny\"\n");
    let err = bake::io::load_scene_str(&repo().join("tests/scenes/inline.toml"), &text).unwrap_err().to_string();
    assert!(err.contains("expected `transform`, `transforms` or `scatter`"), "{err}");
    let text =
        scene("always", "[[instance]]\nof = \"bunny\"\nscatter = { count = 0, min = [0, 0, 0], max = [1, 0, 1] }\n");
    let err = bake::io::load_scene_str(&repo().join("tests/scenes/inline.toml"), &text).unwrap_err().to_string();
    assert!(err.contains("expected a count in 1..="), "{err}");
}

#[test]
fn a_scatter_places_the_same_copies_every_time_inside_its_box() {
    let extra = "[[instance]]\nof = \"bunny\"\nscatter = { count = 500, seed = 9, min = [-1, 0, -2], max = [1, 0.5, 0], scale = [0.5, 2], rotate = \"any\" }\n";
    let (a, b) = (scene_from_str(&scene("always", extra)), scene_from_str(&scene("always", extra)));
    let placed: Vec<_> = a.objects.iter().filter(|o| o.name.starts_with("bunny#")).collect();
    // Two from the transforms list, 500 scattered.
    assert_eq!(placed.len(), 502);
    for (x, y) in a.objects.iter().zip(&b.objects) {
        assert_eq!(x.object_to_world, y.object_to_world);
    }
    let scattered = &placed[2..];
    for o in scattered {
        // The bunny's own transform is the identity here: the origin is the placement's.
        let t = o.object_to_world.w_axis.truncate();
        assert!(t.x >= -1.0 && t.x <= 1.0 && t.y >= 0.0 && t.y <= 0.5 && t.z >= -2.0 && t.z <= 0.0, "{t}");
        let s = o.object_to_world.x_axis.truncate().length();
        assert!((0.5..=2.0).contains(&s), "{s}");
    }
    // Not all alike: the streams differ per placement.
    let xs: std::collections::BTreeSet<u32> = scattered.iter().map(|o| o.object_to_world.w_axis.x.to_bits()).collect();
    assert_eq!(xs.len(), 500);
}

/// A cube (8 vertices, 12 triangles) placed 125 times in a 5 x 5 x 5 grid, turned and scaled
/// per placement (Khronos' SimpleInstancing sample): as a node with EXT_mesh_gpu_instancing,
/// or as 125 nodes. Returns the two .gltf paths.
fn instancing_gltfs(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let mut bin: Vec<u8> = Vec::new();
    let corners: Vec<[f32; 3]> =
        (0..8).map(|i| [(i & 1) as f32 - 0.5, ((i >> 1) & 1) as f32 - 0.5, ((i >> 2) & 1) as f32 - 0.5]).collect();
    for c in &corners {
        c.iter().for_each(|x| bin.extend(x.to_le_bytes()));
    }
    // Outward windings of the six faces.
    let quads = [[0u16, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    for q in quads {
        for i in [q[0], q[1], q[2], q[0], q[2], q[3]] {
            bin.extend(i.to_le_bytes());
        }
    }
    let (mut t, mut r, mut s) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..125 {
        let (x, y, z) = ((k % 5) as f32, ((k / 5) % 5) as f32, (k / 25) as f32);
        t.push([x * 2.0 - 4.0, y * 2.0 - 4.0, z * 2.0 - 4.0]);
        let q = glam::Quat::from_axis_angle(glam::Vec3::new(x + 1.0, y, z + 0.5).normalize(), k as f32 * 0.37);
        r.push(q.to_array());
        s.push([0.5 + 0.1 * x, 0.5 + 0.1 * y, 0.6]);
    }
    let t_off = bin.len();
    t.iter().flatten().chain(r.iter().flatten()).chain(s.iter().flatten()).for_each(|x| bin.extend(x.to_le_bytes()));
    std::fs::write(dir.join("cubes.bin"), &bin).unwrap();
    let accessors = r#"[
  {"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3", "min": [-0.5, -0.5, -0.5], "max": [0.5, 0.5, 0.5]},
  {"bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR"},
  {"bufferView": 2, "byteOffset": 0, "componentType": 5126, "count": 125, "type": "VEC3"},
  {"bufferView": 2, "byteOffset": 1500, "componentType": 5126, "count": 125, "type": "VEC4"},
  {"bufferView": 2, "byteOffset": 3500, "componentType": 5126, "count": 125, "type": "VEC3"}
]"#;
    let views = format!(
        r#"[{{"buffer": 0, "byteOffset": 0, "byteLength": 96}}, {{"buffer": 0, "byteOffset": 96, "byteLength": 72}},
           {{"buffer": 0, "byteOffset": {t_off}, "byteLength": 5000}}]"#
    );
    let common = format!(
        r#""asset": {{"version": "2.0"}}, "buffers": [{{"uri": "cubes.bin", "byteLength": {}}}], "bufferViews": {views},
  "accessors": {accessors}, "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}}]"#,
        bin.len()
    );
    let ext = format!(
        r#"{{{common}, "extensionsUsed": ["EXT_mesh_gpu_instancing"], "scene": 0, "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"mesh": 0, "extensions": {{"EXT_mesh_gpu_instancing": {{"attributes": {{"TRANSLATION": 2, "ROTATION": 3, "SCALE": 4}}}}}}}}]}}"#
    );
    let nodes: Vec<String> = (0..125)
        .map(|k| format!(r#"{{"mesh": 0, "translation": {:?}, "rotation": {:?}, "scale": {:?}}}"#, t[k], r[k], s[k]))
        .collect();
    let list: Vec<String> = (0..125).map(|k| k.to_string()).collect();
    let many = format!(
        r#"{{{common}, "scene": 0, "scenes": [{{"nodes": [{}]}}], "nodes": [{}]}}"#,
        list.join(", "),
        nodes.join(",\n")
    );
    let (a, b) = (dir.join("instanced.gltf"), dir.join("nodes.gltf"));
    std::fs::write(&a, ext).unwrap();
    std::fs::write(&b, many).unwrap();
    (a, b)
}

#[test]
fn ext_mesh_gpu_instancing_renders_what_125_nodes_do_and_stores_the_mesh_once() {
    let dir = tempfile::tempdir().unwrap();
    let (ext, nodes) = instancing_gltfs(dir.path());
    let mut images = Vec::new();
    for (name, file) in [("ext", &ext), ("nodes", &nodes)] {
        let out = dir.path().join(format!("{name}.exr"));
        let o = bake(
            dir.path(),
            &[
                file.to_str().unwrap(),
                "--spp",
                "4",
                "--resolution",
                "64x48",
                "--instances",
                "always",
                "-o",
                out.to_str().unwrap(),
                "-q",
            ],
        );
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        images.push(bake::output::read_exr(&out).unwrap());
        let o = bake(dir.path(), &["bench", "memory", file.to_str().unwrap(), "--instances", "always", "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!((r["instances"].as_u64(), r["prototypes"].as_u64()), (Some(125), Some(1)), "{name}: {r}");
        assert_eq!(r["unique_triangles"], 12, "{name}");
    }
    let d = bake::compare::diff(&images[0], &images[1], 0.016).unwrap();
    // The cubes are in view: the image is not the default sky alone.
    let lum: Vec<f32> = images[0].pixels.iter().map(|p| p.x + p.y + p.z).collect();
    let mean = lum.iter().sum::<f32>() / lum.len() as f32;
    let spread = lum.iter().map(|l| (l - mean).abs()).sum::<f32>() / lum.len() as f32;
    eprintln!("EXT_mesh_gpu_instancing vs 125 nodes: {d:?}; mean deviation {spread}");
    assert!(spread > 0.05 * mean, "a flat image: {spread} about {mean}");
    assert!(d.failing_fraction <= 0.002 && d.mean_abs <= 1e-4, "{d:?}");
}

#[test]
fn an_animated_instanced_frame_is_the_same_bits_alone_as_in_a_full_bake_on_any_thread_count() {
    // The placements ride on a moving node: each frame rebuilds the top level over the
    // prototype trees it keeps from the frame before; a frame baked alone builds all afresh.
    let extra = SPINNING;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("spin.toml");
    std::fs::write(&path, scene("always", extra)).unwrap();
    let run = |frames: &str, threads: &str, name: &str| {
        let pattern = dir.path().join(format!("{name}_{{frame:04}}.exr"));
        let o = bake(
            dir.path(),
            &[path.to_str().unwrap(), "--frames", frames, "--threads", threads, "-o", pattern.to_str().unwrap(), "-q"],
        );
        assert!(o.status.success(), "{}", stderr(&o));
    };
    run("0..4", "2", "full");
    run("2", "1", "alone");
    let read = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    assert!(read("full_0002.exr") == read("alone_0002.exr"), "frame 2 alone differs from frame 2 of the full bake");
    assert!(read("full_0001.exr") != read("full_0002.exr"), "the instances move between frames");
}

#[test]
fn motion_blurred_instances_blur_as_flattened_copies_do() {
    // The shutter open over the whole frame: the two placements on the moving node turn and
    // slide while it is open. Their blur (the placement's matrix interpolated at each ray's
    // time) must be the flattened copies' (their vertices along the same arcs), which
    // tests/motion.rs checks against the mean of instants.
    let text = |mode: &str| {
        scene(mode, SPINNING).replace("[render]\n", "[render]\nshutter = 1.0\nmotion_steps = 2\n").replace(
            "keys = [{ time = 0, value = { euler = [0, 0, 0] } }, { time = 1, value = { euler = [0, 90, 0] } }]",
            "keys = [{ time = 0, value = { euler = [0, 0, 0] } }, { time = 1, value = { euler = [0, 720, 0] } }]",
        )
    };
    let (on, w) = render(&text("always"), &[], 12);
    let (off, _) = render(&text("never"), &[], 12);
    let m = w.motion.as_ref().expect("the shutter is open on moving instances");
    assert_eq!(m.placements.iter().filter(|p| p.is_some()).count(), 2);
    assert!(m.positions.is_empty(), "nothing flattened moves");
    let (still, _) = render(&text("always").replace("shutter = 1.0", "shutter = 0.0"), &[], 12);
    let d = bake::compare::diff(&on.image, &off.image, 0.016).unwrap();
    let blur = bake::compare::diff(&on.image, &still.image, 0.016).unwrap();
    eprintln!("blurred instances vs blurred flattened copies: {d:?}; vs no blur: {blur:?}");
    assert!(blur.failing_fraction > 0.01, "the blur shows: {blur:?}");
    // Both are 8-spp estimates of the same blur with the same sample numbers.
    assert!(d.failing_fraction <= 0.01 && d.mean_abs <= 1e-3, "{d:?}");
}
