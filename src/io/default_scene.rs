//! The default scene for a `.glb` / `.gltf` given to `bake` in place of a scene file: the
//! file's first camera if it has one, else a camera framing the animated bounds (which the
//! caller computes with `eval::framing`, as framing needs the evaluated poses); a sun and a
//! constant sky; the chosen (default: first) animation over its whole key range at 24 fps.

use std::path::Path;

use glam::{DQuat, DVec3, Vec3};

use super::SceneError;
use super::gltf::{ClipChoice, InstanceOptions, sanitize};
use crate::anim::camera::{Aim, CameraRig, Position};
use crate::anim::{Animation, Extrapolation, MaterialTracks, RotationMode};
use crate::model::rig::SkinningMethod;
use crate::model::*;

/// The frame rate of the default scene.
pub const FPS: f64 = 24.0;

/// A default scene, and the view to frame when the file has no camera of its own.
pub struct DefaultScene {
    pub scene: Scene,
    /// Frame the animated bounds from this direction with this vertical field of view
    /// (degrees) and set the camera; `None` when the file's camera is used.
    pub framing: Option<Framing>,
}

#[derive(Debug, Clone, Copy)]
pub struct Framing {
    /// The clip's key range in seconds.
    pub start: f64,
    pub end: f64,
    pub vfov_deg: f32,
    /// Unit direction from the bounds' centre towards the camera.
    pub direction: Vec3,
}

/// Loads `file` with the default scene around it.
pub fn for_gltf(file: &Path, animation: Option<&str>) -> Result<DefaultScene, SceneError> {
    let abs =
        std::fs::canonicalize(file).map_err(|e| SceneError::whole_file(file, format!("cannot read glTF file: {e}")))?;
    let stem = sanitize(&abs.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
    let clip = match animation {
        None => ClipChoice::First,
        Some(a) => match a.parse::<usize>() {
            Ok(i) => ClipChoice::Index(i),
            Err(_) => ClipChoice::Name(a.to_string()),
        },
    };
    let opts = InstanceOptions {
        name: stem.clone(),
        transform: glam::DMat4::IDENTITY,
        parent: None,
        clip,
        time_offset: 0.0,
        speed: 1.0,
        mode: Extrapolation::Hold,
        rotation: RotationMode::Slerp,
        skinning: SkinningMethod::Linear,
        material_override: None,
        multiscatter: false,
    };
    let imp = super::gltf::import(&abs, &opts, 0, 0).map_err(|e| SceneError::whole_file(file, e.to_string()))?;
    // The clip's key range, over every animated node.
    let (mut start, mut end) = (0.0f64, 0.0f64);
    for n in &imp.nodes {
        if let Some(c) = n.clock {
            (start, end) = (c.start.min(start), c.end.max(end));
        }
    }
    let last = (end * FPS).ceil().max(0.0) as i64;
    let first = (start * FPS).floor().min(last as f64) as i64;
    let (camera, framing) = match imp.camera {
        Some((node, lens)) => (
            CameraRig {
                parent: Some(node),
                position: Position::Static(DVec3::ZERO),
                aim: Aim::Fixed(DQuat::IDENTITY),
                vfov_deg: match lens {
                    super::gltf::Lens::Perspective(yfov) => yfov,
                    super::gltf::Lens::Orthographic(_) => CameraRig::default().vfov_deg,
                },
                ortho_height: match lens {
                    super::gltf::Lens::Perspective(_) => None,
                    super::gltf::Lens::Orthographic(h) => Some(h),
                },
                ..CameraRig::default()
            },
            None,
        ),
        None => (
            CameraRig::default(),
            Some(Framing { start, end, vfov_deg: 35.0, direction: Vec3::new(0.35, 0.25, 1.0).normalize() }),
        ),
    };
    let mut scene = base_scene(file, &stem, first, last, FPS);
    scene.lights.extend(imp.lights.iter().copied());
    scene.animation = Animation {
        nodes: imp.nodes,
        camera,
        materials: imp.materials.iter().map(|_| MaterialTracks::default()).collect(),
        lights: Vec::new(),
    };
    scene.materials = imp.materials;
    scene.objects = imp.objects;
    scene.warnings = imp.warnings.iter().map(|w| format!("{}: {w}", abs.display())).collect();
    Ok(DefaultScene { scene, framing })
}

/// The scene around an imported file: its output beside the working directory, a sun and a
/// constant sky, frames `first..=last` at `fps`, nothing else yet.
fn base_scene(file: &Path, stem: &str, first: i64, last: i64, fps: f64) -> Scene {
    let cwd = std::env::current_dir().unwrap_or_default();
    let sun = DVec3::new(0.4, 1.0, 0.6).normalize().as_vec3();
    Scene {
        source: file.to_path_buf(),
        output: OutputSettings {
            pattern: cwd.join("out").join(format!("{stem}_{{frame:04}}.png")).to_string_lossy().into_owned(),
            formats: vec![ImageFormat::Png],
            width: 640,
            height: 360,
            corners: None,
            frames: (first..=last).collect(),
            fps,
            png_depth: 8,
            exr_precision: ExrPrecision::F32,
            aovs: Vec::new(),
        },
        render: RenderSettings {
            spp: 64,
            max_depth: Some(8),
            rr_depth: 5,
            seed: 0,
            tonemap: ToneMap::Aces,
            exposure: 0.0,
            light_sampling: LightSampling::Power,
            light_strategy: Default::default(),
            sampler: SamplerKind::Sobol,
            shutter: 0.0,
            shutter_position: crate::model::ShutterPosition::Center,
            motion_steps: 2,
            shutter_curve: Vec::new(),
            adaptive_threshold: 0.0,
            adaptive_min_spp: 0,
            adaptive_metric: Default::default(),
            simd: Default::default(),
            lanes: Default::default(),
            packets: true,
            instances: crate::model::InstanceMode::Auto,
        },
        environment: Environment::constant(Vec3::new(0.35, 0.4, 0.5)),
        lights: vec![Light {
            kind: LightKind::Distant { direction: sun, irradiance: Vec3::new(2.5, 2.4, 2.2), angle: 0.0 },
            node: None,
        }]
        .into_iter()
        .collect(),
        post: Vec::new(),
        animation: Animation::default(),
        materials: Vec::new(),
        objects: Vec::new(),
        warnings: Vec::new(),
        ik: Vec::new(),
    }
}

/// Loads a USD stage with the default scene around it: the stage's first camera (its film
/// aspect setting the image height) or a framing of the bounds; a sun and sky unless the
/// stage has lights of its own; the stage's time-code range at its `framesPerSecond`.
pub fn for_usd(file: &Path) -> Result<DefaultScene, SceneError> {
    let imp = super::usd::import(file, 0, 0)?;
    let abs = std::fs::canonicalize(file).unwrap_or_else(|_| file.to_path_buf());
    let stem = sanitize(&abs.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
    let fps = if imp.fps > 0.0 { imp.fps } else { FPS };
    let first = (imp.start * fps).round() as i64;
    let last = ((imp.end * fps).round() as i64).max(first);
    let mut scene = base_scene(file, &stem, first, last, fps);
    scene.output.fps = fps;
    let has_lights = !imp.lights.is_empty()
        || imp.environment.is_some()
        || imp.materials.iter().any(|m| m.emission.max_element() > 0.0)
        || imp.material_tracks.iter().any(|t| t.emission.is_some());
    if has_lights {
        scene.lights.clear();
        scene.environment = Environment::constant(Vec3::ZERO);
    }
    // Light tracks are parallel to the scene's lights: none for the defaults kept before the stage's.
    let mut lights: Vec<_> = scene.lights.iter().map(|_| None).collect();
    lights.extend(imp.light_tracks);
    scene.lights.extend(imp.lights.iter().copied());
    if let Some(env) = imp.environment {
        scene.environment = env;
    }
    let (camera, framing) = match imp.camera {
        Some((rig, aspect)) => {
            scene.output.height = ((scene.output.width as f64 / aspect).round() as u32).max(1);
            (rig, None)
        }
        None => (
            CameraRig::default(),
            Some(Framing {
                start: imp.start,
                end: imp.end,
                vfov_deg: 35.0,
                direction: Vec3::new(0.35, 0.25, 1.0).normalize(),
            }),
        ),
    };
    scene.animation = Animation { nodes: imp.nodes, camera, materials: imp.material_tracks, lights };
    scene.materials = imp.materials;
    scene.objects = imp.objects;
    scene.warnings = imp.warnings.iter().map(|w| format!("{}: {w}", file.display())).collect();
    Ok(DefaultScene { scene, framing })
}
