//! `[[usd]]`: a USD stage placed in a TOML scene beside its other objects. The stage is read
//! by `io::usd` exactly as `bake shot.usdc` reads it; this file places it (transform, parent
//! node), renames what it brings (`<name>/<prim path>`), retimes it, and merges its lights.

use std::collections::HashSet;
use std::path::Path;

use super::doc::{Ctx, Seg};
use super::rigging::{Parts, Placement, PlacementSpec, placement};
use super::schema::UsdSpec;
use glam::DVec3;

use crate::anim::track::{Interp, Key, Track};
use crate::anim::{Clock, Extrapolation};
use crate::io::error::SceneError;
use crate::model::Environment;
use Seg::{I, K};

/// Reads every `[[usd]]` stage into `parts`; returns the import warnings and the environment
/// of the last stage with a dome light (the caller keeps the scene's own `[environment]`
/// where one is written).
pub(super) fn usd_stages(
    ctx: &Ctx,
    dir: &Path,
    specs: &[UsdSpec],
    parts: &mut Parts,
) -> Result<(Vec<String>, Option<Environment>), SceneError> {
    let mut warnings = Vec::new();
    let mut environment = None;
    let mut names = HashSet::new();
    for (i, u) in specs.iter().enumerate() {
        let p = |k: &'static str| vec![K("usd"), I(i), K(k)];
        if !crate::io::usd::is_usd(Path::new(&u.file)) {
            return Err(ctx.err(&p("file"), "expected a .usd, .usda, .usdc or .usdz file"));
        }
        let spec = PlacementSpec {
            table: "usd",
            what: "USD",
            file: &u.file,
            name: u.name.as_deref(),
            transform: &u.transform,
            node: u.node.as_deref(),
            material: u.material.as_deref(),
            time_offset: u.time_offset,
            speed: u.speed,
        };
        let Placement { full, name, transform, parent, material_override } =
            placement(ctx, dir, i, &spec, parts, &mut names)?;
        let node_base = parts.nodes.len();
        let mut imp = crate::io::usd::import(&full, node_base, parts.materials.len() as u32)
            .map_err(|e| ctx.err(&p("file"), e))?;
        let mode = u.loop_mode.map_or(Extrapolation::Hold, Into::into);
        // Hold needs no range: every USD attribute already holds its end samples, so the
        // clock only shifts and scales (an infinite range leaves `wrap` the identity).
        let (start, end) = match mode {
            Extrapolation::Hold => (f64::NEG_INFINITY, f64::INFINITY),
            _ if imp.end > imp.start => (imp.start, imp.end),
            _ => {
                return Err(ctx.err(
                    &p("loop"),
                    format!("{} has no startTimeCode..endTimeCode range to loop over", full.display()),
                ));
            }
        };
        let retimed = u.time_offset != 0.0 || u.speed != 1.0 || mode != Extrapolation::Hold;
        // Names as a [[gltf]] instance's: `name/<prim path>` for nodes and materials,
        // `name.<mesh>` for objects (the exported geometry's file names).
        let under = |s: &str| if s.starts_with('/') { format!("{name}{s}") } else { format!("{name}/{s}") };
        // Node 0 of the import is the stage root (units and up axis); placement goes above it.
        for (k, n) in imp.nodes.iter_mut().enumerate() {
            n.name = if k == 0 { name.clone() } else { under(&n.name) };
            if k == 0 {
                n.matrix = n.matrix.map(|m| transform * m);
                n.parent = parent;
            }
            if retimed {
                n.clock = Some(Clock { offset: u.time_offset, speed: u.speed, start, end, mode });
            }
            if parts.node_by_name.insert(n.name.clone(), node_base + k).is_some() {
                return Err(ctx.err(&p("name"), format!("node name \"{}\" is used twice", n.name)));
            }
        }
        for o in &mut imp.objects {
            o.name = format!("{name}.{}", o.name);
            if let Some(m) = material_override {
                o.material = m;
            }
        }
        for m in &mut imp.materials {
            m.name = under(&m.name);
        }
        warnings.extend(imp.warnings.iter().map(|w| format!("{}: {w}", full.display())));
        parts.nodes.extend(imp.nodes);
        // Material and light tracks run on scene time, not on a node's clock: a retimed stage's
        // keys move with it (a loop plays once, with a warning).
        if retimed {
            // The stage's lights are only retimed when they are imported.
            let light_tracks = imp.light_tracks.iter_mut().flatten().filter(|_| u.lights);
            let mut any = false;
            for track in imp.material_tracks.iter_mut().filter_map(|t| t.emission.as_mut()).chain(light_tracks) {
                *track = retime(track, u.time_offset, u.speed).map_err(|(i, m)| {
                    ctx.err(&p("time_offset"), format!("the retimed intensity of a light, key {i}: {m}"))
                })?;
                any = true;
            }
            if any && mode != Extrapolation::Hold {
                warnings.push(format!("{}: an animated light's intensity plays once, not looped", full.display()));
            }
        }
        parts.material_tracks.extend(imp.material_tracks);
        parts.materials.extend(imp.materials);
        parts.objects.extend(imp.objects);
        if u.lights {
            parts.lights.extend(imp.lights);
            parts.light_tracks.extend(imp.light_tracks);
            if imp.environment.is_some() {
                environment = imp.environment;
            }
        }
    }
    Ok((warnings, environment))
}

/// `track`, on stage time, on scene time for a stage whose time 0 plays at `offset` at `speed`
/// stage seconds per scene second (stage time = (t - offset) × speed); constant at speed 0.
fn retime(track: &Track<DVec3>, offset: f64, speed: f64) -> Result<Track<DVec3>, (usize, String)> {
    if speed == 0.0 {
        let value = track.sample(0.0);
        let key = Key { time: offset, value, interp: Interp::Linear, in_tangent: value, out_tangent: value };
        return Track::new(vec![key], track.extrapolation);
    }
    let mut keys: Vec<Key<DVec3>> = track.keys().iter().map(|k| Key { time: offset + k.time / speed, ..*k }).collect();
    if speed < 0.0 {
        keys.reverse();
    }
    Track::new(keys, track.extrapolation)
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use crate::model::{LightKind, Scene};

    const CAM: &str = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";

    /// A scene file beside the hand-made stages, so `file` is relative as users write it.
    fn load(body: &str) -> Result<Scene, String> {
        let at = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/usd/assets/handmade/t.toml");
        crate::io::toml::load_scene_str(&at, &format!("{CAM}{body}")).map_err(|e| e.to_string())
    }

    /// A retimed stage's animated light emission is on the stage's clock: scene time t shows
    /// stage time (t - time_offset) x speed, forwards and backwards.
    #[test]
    fn a_retimed_stage_retimes_its_light_emission() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/usd/assets/handmade");
        let direct = crate::io::usd::import(&dir.join("camera_lights.usda"), 0, 0).unwrap();
        let m = direct.materials.iter().position(|m| m.name.ends_with("/World/Lights/Rect")).unwrap();
        let stage_track = direct.material_tracks[m].emission.as_ref().unwrap();
        for (offset, speed) in [(1.5, 2.0), (0.5, -0.5), (2.0, 0.0)] {
            let s = load(&format!("[[usd]]\nfile = \"camera_lights.usda\"\ntime_offset = {offset}\nspeed = {speed}\n"))
                .unwrap();
            let sm = s.materials.iter().position(|m| m.name.ends_with("/World/Lights/Rect")).unwrap();
            let track = s.animation.materials[sm].emission.as_ref().expect("the emission still animates");
            for t in [0.0, 1.0, 1.6, 2.0, 2.5, 3.0, 5.0] {
                let (got, want) = (track.sample(t), stage_track.sample((t - offset) * speed));
                assert!(
                    (got - want).abs().max_element() < 1e-9,
                    "offset {offset} speed {speed} t {t}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn a_stage_brings_its_lights_and_dome_unless_told_not_to() {
        let s = load("[[usd]]\nfile = \"camera_lights.usda\"\n").unwrap();
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/usd/assets/handmade");
        let direct = crate::io::usd::import(&dir.join("camera_lights.usda"), 0, 0).unwrap();
        assert!(!direct.lights.is_empty());
        assert_eq!(s.lights.len(), direct.lights.len(), "the stage's lights, as `bake camera_lights.usda` has them");
        assert!(s.lights.iter().any(|l| matches!(l.kind, LightKind::Distant { .. })));
        let dome = direct.environment.as_ref().expect("the stage has a dome light");
        assert_eq!(s.environment.map.is_some(), dome.map.is_some(), "the dome light is the environment");
        assert_eq!((s.environment.radiance, s.environment.scale), (dome.radiance, dome.scale));
        assert_ne!((dome.radiance, dome.map.is_some()), (glam::Vec3::ZERO, false), "the dome emits");
        // Every light rides on a node of the stage, renamed under the instance.
        for l in &s.lights {
            let n = l.node.expect("a stage light rides on its prim's node");
            assert!(
                s.animation.nodes[n].name.starts_with("camera_lights/World/Lights/"),
                "{}",
                s.animation.nodes[n].name
            );
        }
        let s = load("[[usd]]\nfile = \"camera_lights.usda\"\nlights = false\n").unwrap();
        assert!(s.lights.is_empty() && s.environment.map.is_none() && s.environment.radiance == glam::Vec3::ZERO);
        // The scene's own [environment] wins over the stage's dome.
        let s = load("[[usd]]\nfile = \"camera_lights.usda\"\n[environment]\nradiance = [1, 0, 0]\n").unwrap();
        assert!(s.environment.map.is_none() && s.environment.radiance.x == 1.0);
    }

    #[test]
    fn placement_names_and_overrides() {
        let body = "[[material]]\nname = \"grey\"\nalbedo = [0.5, 0.5, 0.5]\n[[node]]\nname = \"rig\"\n\
                    [[usd]]\nname = \"a\"\nfile = \"materials_subsets.usda\"\nnode = \"rig\"\nmaterial = \"grey\"\n\
                    transform = { translation = [1, 2, 3] }\n[[usd]]\nname = \"b\"\nfile = \"materials_subsets.usda\"\n";
        let s = load(body).unwrap();
        let root = s.animation.nodes.iter().position(|n| n.name == "a").unwrap();
        assert_eq!(s.animation.nodes[root].parent, Some(0), "the stage root hangs under [[node]] rig");
        let m = s.animation.nodes[root].matrix.unwrap();
        assert!((m.w_axis.truncate() - glam::DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
        let a: Vec<_> = s.objects.iter().filter(|o| o.name.starts_with("a.")).collect();
        let b: Vec<_> = s.objects.iter().filter(|o| o.name.starts_with("b.")).collect();
        assert!(!a.is_empty() && a.len() == b.len());
        assert!(a.iter().all(|o| o.material == 0), "every mesh of `a` takes the override");
        assert!(b.iter().all(|o| o.material > 0), "`b` keeps the stage's materials");
        assert!(s.materials.iter().skip(1).all(|m| m.name.starts_with("a/") || m.name.starts_with("b/")));
    }

    #[test]
    fn mistakes_are_located() {
        let e = load("[[usd]]\nfile = \"nope.usda\"\n").unwrap_err();
        assert!(e.contains("t.toml:5:8") && e.contains("not found"), "{e}");
        let e = load("[[material]]\nname = \"m\"\n[[mesh]]\nfile = \"camera_lights.usda\"\nmaterial = \"m\"\n")
            .unwrap_err();
        assert!(e.contains("t.toml:7:8") && e.contains("[[usd]]"), "{e}");
        let e = load("[[usd]]\nfile = \"camera_lights.obj\"\n").unwrap_err();
        assert!(e.contains("t.toml:5:8") && e.contains(".usdz"), "{e}");
        let e = load("[[usd]]\nfile = \"materials_subsets.usda\"\nloop = \"loop\"\n").unwrap_err();
        assert!(e.contains("t.toml:6:8") && e.contains("startTimeCode"), "{e}");
        let e = load("[[usd]]\nfile = \"malformed_syntax.usda\"\n").unwrap_err();
        assert!(e.contains("t.toml:5:8") && e.contains("malformed_syntax.usda"), "{e}");
        let e = load("[[usd]]\nfile = \"materials_subsets.usda\"\n[[usd]]\nfile = \"materials_subsets.usda\"\n")
            .unwrap_err();
        assert!(e.contains("give each a `name`"), "{e}");
        let e = load("[[usd]]\nfile = \"materials_subsets.usda\"\nlight = false\n").unwrap_err();
        assert!(e.contains("lights"), "the closest key is named: {e}");
    }
}
