//! The scene file as written: one serde struct per TOML table, documented key by key.
//!
//! These types mirror `docs/scene-format.md`. They accept only what the format defines
//! (`deny_unknown_fields`), and hold raw values; range checks and references between
//! tables (a mesh's material name, say) are done in `load.rs`, which knows where each
//! value sits in the file.

use serde::Deserialize;

mod settings;
pub use settings::*;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default)]
    pub render: RenderSpec,
    pub camera: CameraSpec,
    #[serde(default, rename = "material")]
    pub materials: Vec<MaterialSpec>,
    #[serde(default, rename = "mesh")]
    pub meshes: Vec<MeshSpec>,
    /// More placements of `[[mesh]]`es, stored once (instances).
    #[serde(default, rename = "instance")]
    pub instances: Vec<InstanceSpec>,
    #[serde(default, rename = "node")]
    pub nodes: Vec<NodeSpec>,
    /// glTF 2.0 instances (`.glb` / `.gltf`): nodes, skinned and morphing meshes, clips.
    #[serde(default)]
    pub gltf: Vec<GltfSpec>,
    /// USD stages (`.usd`, `.usda`, `.usdc`, `.usdz`): prims, skeletons, instancers, lights.
    #[serde(default)]
    pub usd: Vec<UsdSpec>,
    /// Skeletons over `[[node]]`s that skin a `[[mesh]]` with automatic weights.
    #[serde(default)]
    pub rig: Vec<RigSpec>,
    /// Inverse-kinematics chains, solved every frame after the tracks.
    #[serde(default)]
    pub ik: Vec<IkSpec>,
    /// Post passes applied in order to every frame: `pass = "NAME"` and its parameters.
    #[serde(default)]
    pub post: Vec<toml::Table>,
    #[serde(default)]
    pub environment: EnvironmentSpec,
    #[serde(default, rename = "light")]
    pub lights: Vec<LightSpec>,
}

/// `[[node]]`: a transform in the scene graph; meshes and the camera attach to nodes.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    pub name: String,
    /// Name of the parent node; world = parent world × local.
    pub parent: Option<String>,
    /// The rest (unanimated) local transform; tracks replace its components.
    #[serde(default)]
    pub transform: TransformSpec,
    /// Animated properties: translation, rotation, scale.
    #[serde(default, rename = "track")]
    pub tracks: Vec<TrackSpec>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InterpSpec {
    Step,
    Linear,
    Bezier,
    Cubic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RotationInterpSpec {
    Slerp,
    Nlerp,
    Squad,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExtrapolationSpec {
    Hold,
    Loop,
    PingPong,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeUnit {
    Seconds,
    Frames,
}

/// Timing handles of a `bezier` key: a CSS name or `[x1, y1, x2, y2]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum EaseSpec {
    Named(String),
    Points([f64; 4]),
}

/// `[[node.track]]`, `[[camera.track]]`, `[[material.track]]`: keys of one property.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    pub property: String,
    pub keys: Vec<KeySpec>,
    /// Default interpolation of keys that do not set their own.
    pub interpolation: Option<InterpSpec>,
    /// Default easing of `bezier` keys.
    pub ease: Option<EaseSpec>,
    /// Rotation tracks: slerp (default), nlerp or squad.
    pub rotation_interpolation: Option<RotationInterpSpec>,
    pub extrapolation: Option<ExtrapolationSpec>,
    /// Unit of `time` in the keys (`frame` keys are always frames).
    pub time_unit: Option<TimeUnit>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeySpec {
    /// Key time in the track's `time_unit` (seconds by default).
    pub time: Option<f64>,
    /// Key time in frames (time = frame / fps).
    pub frame: Option<f64>,
    pub value: toml::Value,
    pub interpolation: Option<InterpSpec>,
    pub ease: Option<EaseSpec>,
    /// `cubic` keys: tangents in value units per second.
    pub in_tangent: Option<toml::Value>,
    pub out_tangent: Option<toml::Value>,
}

/// `[camera.path]`: a composite cubic Bézier the camera travels along.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSpec {
    /// Control points: 3n+1 points (P0 P1 P2 P3 P4 P5 P6 ...), or with `through = true`
    /// points the curve passes through (C1, automatic tangents).
    pub points: Vec<[f64; 3]>,
    #[serde(default)]
    pub through: bool,
    /// Seconds at which the camera is at the first and the last point.
    #[serde(default)]
    pub start: f64,
    pub end: f64,
    /// "constant" (default), "parameter", a CSS easing name, or [x1, y1, x2, y2].
    pub speed: Option<EaseSpec>,
    pub extrapolation: Option<ExtrapolationSpec>,
}

/// `[camera]`: a pinhole, thin-lens or orthographic camera, given by look-at or by a full
/// transform.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    pub position: Option<[f64; 3]>,
    pub look_at: Option<[f64; 3]>,
    pub up: Option<[f64; 3]>,
    /// Vertical field of view in degrees.
    #[serde(default = "default_vfov")]
    pub vfov: f64,
    /// Camera-to-world transform; the camera looks down its local -Z with +Y up.
    pub transform: Option<TransformSpec>,
    /// A node the camera rides on (its transform is applied after the camera's own).
    pub parent: Option<String>,
    /// Travel along a Bézier path (replaces `position`).
    pub path: Option<PathSpec>,
    /// Animated position, look_at, vfov, orientation, aperture_radius, focus_distance or
    /// ortho_height.
    #[serde(default, rename = "track")]
    pub tracks: Vec<TrackSpec>,
    /// Thin lens: radius of the aperture (scene units); 0 or absent: a pinhole.
    pub aperture_radius: Option<f64>,
    /// Thin lens: the f-number, with `focal_length`, instead of `aperture_radius`.
    pub fstop: Option<f64>,
    /// Thin lens: the focal length in scene units (0.05 for 50 mm in a scene in metres).
    pub focal_length: Option<f64>,
    /// Distance of the plane in focus along the view direction (default: to `look_at`).
    pub focus_distance: Option<f64>,
    /// Aperture blades: 0 (default) round, 3 or more a regular polygon.
    pub blades: Option<u32>,
    /// Rotation of the aperture polygon, degrees.
    pub blade_rotation: Option<f64>,
    /// "perspective" (default) or "orthographic".
    pub projection: Option<ProjectionSpec>,
    /// An orthographic camera's film height in scene units (its width follows the aspect).
    pub ortho_height: Option<f64>,
    /// Lens shift [x, y] in fractions of the frame's larger side (Blender's Shift X / Y).
    pub shift: Option<[f64; 2]>,
}

/// `projection` of `[camera]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProjectionSpec {
    #[default]
    Perspective,
    Orthographic,
}

fn default_vfov() -> f64 {
    40.0
}

/// `type` of a `[[material]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MaterialType {
    #[default]
    Diffuse,
    Pbr,
    Conductor,
    Dielectric,
    ThinDielectric,
}

/// `[[material]]`: a surface (Lambertian by default), optionally emitting on its front side.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub name: String,
    #[serde(default, rename = "type")]
    pub kind: MaterialType,
    /// Diffuse albedo, or the pbr base colour (linear RGB).
    #[serde(default = "default_albedo", alias = "base_color")]
    pub albedo: [f64; 3],
    /// An image multiplying `albedo` (sRGB-decoded; its alpha is the coverage of `alpha_mode`).
    pub texture: Option<String>,
    /// pbr: metalness, 0..1.
    #[serde(default)]
    pub metallic: f64,
    /// pbr: glTF (perceptual) roughness 0..1, alpha = roughness². conductor/dielectric:
    /// another way to give `alpha`.
    pub roughness: Option<f64>,
    /// pbr: metalness in B, roughness in G (linear), multiplying the factors.
    pub metallic_roughness_texture: Option<String>,
    /// A tangent-space normal map (glTF convention); the mesh needs texture coordinates.
    pub normal_map: Option<String>,
    #[serde(default = "one")]
    pub normal_scale: f64,
    /// conductor/dielectric: GGX alpha (0 = smooth).
    pub alpha: Option<f64>,
    /// conductor: complex index of refraction per channel.
    pub eta: Option<[f64; 3]>,
    pub k: Option<[f64; 3]>,
    /// dielectric: interior and exterior index (the normal points to the exterior).
    pub int_ior: Option<f64>,
    pub ext_ior: Option<f64>,
    /// pbr and thin-dielectric: index of refraction (1.5).
    pub ior: Option<f64>,
    /// pbr: Kulla-Conty multiple-scattering compensation (off: the glTF specification).
    #[serde(default)]
    pub multiscatter: bool,
    /// Reflect on both sides (default true; dielectrics are interfaces and ignore it).
    #[serde(default = "yes")]
    pub two_sided: bool,
    /// Emit on both sides (default: only on the side the triangle normal faces).
    #[serde(default)]
    pub emission_two_sided: bool,
    /// An image multiplying `emission` (sRGB-decoded).
    pub emission_texture: Option<String>,
    /// "opaque" (default), "mask" (cut out below `alpha_cutoff`) or "blend".
    pub alpha_mode: Option<AlphaModeSpec>,
    #[serde(default = "half")]
    pub alpha_cutoff: f64,
    /// Emitted radiance (W sr^-1 m^-2 per channel), on the side the triangle normal faces.
    #[serde(default)]
    pub emission: [f64; 3],
    /// Multiplier on `emission` (Blender's "Strength").
    #[serde(default = "one")]
    pub emission_strength: f64,
    /// Animated albedo, emission or emission_strength.
    #[serde(default, rename = "track")]
    pub tracks: Vec<TrackSpec>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AlphaModeSpec {
    Opaque,
    Mask,
    Blend,
}

fn half() -> f64 {
    0.5
}

fn default_albedo() -> [f64; 3] {
    [0.8, 0.8, 0.8]
}
fn one() -> f64 {
    1.0
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// An icosphere of radius 1 centred on the origin.
    Sphere,
    /// A 2 x 2 square in the XZ plane, centred on the origin, facing +Y.
    Plane,
    /// The cube [-1, 1]^3.
    Cube,
}

/// `[[mesh]]`: geometry placed in the world.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    pub name: Option<String>,
    /// Wavefront OBJ file, relative to the scene file.
    pub file: Option<String>,
    /// A built-in shape instead of a file.
    pub shape: Option<Shape>,
    /// Icosphere subdivision level for `shape = "sphere"`.
    #[serde(default = "default_subdivisions")]
    pub subdivisions: u32,
    pub material: String,
    /// The node the mesh is attached to: world = node world × `transform`.
    pub node: Option<String>,
    /// Reverse the triangles' orientation (which side emits).
    #[serde(default)]
    pub flip_normals: bool,
    /// Use the OBJ's vertex normals for shading when it has them.
    #[serde(default = "yes")]
    pub smooth: bool,
    #[serde(default)]
    pub transform: TransformSpec,
    /// A scan (OBJ, PLY, glTF, .npy) to place this mesh onto by ICP at load time;
    /// `transform` is the initial guess and is replaced by the registered transform.
    pub align_to: Option<String>,
    /// ICP settings for `align_to`.
    pub align: Option<AlignSpec>,
    /// Rendered where it is; `false`: only where `[[instance]]`s place it (a template).
    #[serde(default = "yes")]
    pub visible: bool,
}

/// `[[instance]]`: more placements of a `[[mesh]]`, its geometry stored once.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceSpec {
    /// The `[[mesh]]` placed (by name).
    pub of: String,
    /// Instead of the mesh's material.
    pub material: Option<String>,
    /// The node the placements ride on: world = node world × placement × mesh transform.
    pub node: Option<String>,
    /// One placement (applied after the mesh's own transform).
    pub transform: Option<TransformSpec>,
    /// Several placements.
    pub transforms: Option<Vec<TransformSpec>>,
    /// Many placements, scattered at random (deterministically, by seed).
    pub scatter: Option<ScatterSpec>,
}

/// `scatter = { ... }` of an instance: `count` placements in a box, turned and scaled.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScatterSpec {
    pub count: i64,
    #[serde(default)]
    pub seed: u64,
    /// The box the origins are spread over, uniformly.
    pub min: [f64; 3],
    pub max: [f64; 3],
    /// Uniform scale drawn from [a, b] (default 1).
    pub scale: Option<[f64; 2]>,
    /// `"y"` (default): a turn about +Y; `"any"`: a uniformly random rotation; `"none"`.
    #[serde(default)]
    pub rotate: ScatterRotation,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScatterRotation {
    #[default]
    Y,
    Any,
    None,
}

/// `align = { ... }` of a mesh: ICP options (as `bake align`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlignSpec {
    pub method: Option<AlignMethodSpec>,
    pub max_distance: Option<f64>,
    pub max_iterations: Option<usize>,
    pub trim: Option<f64>,
}

/// ICP's error metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlignMethodSpec {
    PointToPoint,
    PointToPlane,
}

fn default_subdivisions() -> u32 {
    3
}
fn yes() -> bool {
    true
}

/// A transform: either TRS (applied scale, then rotation, then translation) or a matrix.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransformSpec {
    pub translation: Option<[f64; 3]>,
    pub rotation: Option<RotationSpec>,
    pub scale: Option<ScaleSpec>,
    /// 4x4 row-major matrix acting on column vectors; excludes the TRS keys.
    pub matrix: Option<[[f64; 4]; 4]>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(untagged)]
pub enum ScaleSpec {
    Uniform(f64),
    PerAxis([f64; 3]),
}

/// A rotation: exactly one of `euler` (+ `order`), `quaternion`, or `axis` + `angle`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationSpec {
    /// Angles in degrees about the axes named by `order`, in that order.
    pub euler: Option<[f64; 3]>,
    /// Intrinsic order of the Euler angles: XYZ (default), XZY, YXZ, YZX, ZXY, ZYX.
    pub order: Option<String>,
    /// `[w, x, y, z]`, normalised on load.
    pub quaternion: Option<[f64; 4]>,
    pub axis: Option<[f64; 3]>,
    /// Degrees about `axis`.
    pub angle: Option<f64>,
}

/// `[environment]`: light arriving from infinitely far away.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSpec {
    /// Constant radiance from every direction.
    #[serde(default)]
    pub radiance: [f64; 3],
    /// A sun: direction the light travels *towards the scene from* (pointing at the sun).
    pub sun_direction: Option<[f64; 3]>,
    /// The sun's irradiance on a surface facing it (W m^-2 per channel).
    pub sun_irradiance: Option<[f64; 3]>,
    /// The sun's angular diameter in degrees (0: a delta light).
    #[serde(default)]
    pub sun_angle: f64,
    /// A lat-long HDR environment map (OpenEXR or Radiance .hdr), replacing `radiance`.
    pub map: Option<String>,
    /// Multiplies the map's radiance.
    #[serde(default = "one")]
    pub scale: f64,
    /// Rotation of the map about +y, degrees (positive turns its +z towards +x).
    #[serde(default)]
    pub rotation: f64,
}

/// `type` of a `[[light]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightType {
    Point,
    Spot,
    #[serde(alias = "sun")]
    Directional,
}

/// `[[light]]`: a point, spot or directional light.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    #[serde(rename = "type")]
    pub kind: LightType,
    #[serde(default)]
    pub position: [f64; 3],
    /// Spot: the way it shines; directional: the way the light travels.
    pub direction: Option<[f64; 3]>,
    /// Point and spot: W/sr per channel (times `power`-free `intensity`).
    #[serde(default = "rgb_one")]
    pub color: [f64; 3],
    #[serde(default = "one")]
    pub intensity: f64,
    /// Spot cone angles (degrees, from the axis), KHR_lights_punctual's smooth falloff.
    #[serde(default)]
    pub inner_angle: f64,
    #[serde(default = "default_outer")]
    pub outer_angle: f64,
    /// Directional: angular diameter in degrees (0: a delta light).
    #[serde(default)]
    pub angle: f64,
    /// A `[[node]]` the light rides on.
    pub node: Option<String>,
}

fn rgb_one() -> [f64; 3] {
    [1.0, 1.0, 1.0]
}

fn default_outer() -> f64 {
    45.0
}

/// How skinned vertices blend their joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SkinningSpec {
    Linear,
    DualQuaternion,
}

/// `[[gltf]]`: an instance of a glTF 2.0 file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GltfSpec {
    /// Instance name (default: the file stem); prefixes its nodes, materials and meshes.
    pub name: Option<String>,
    /// `.glb` or `.gltf`, relative to the scene file.
    pub file: String,
    /// Placement of the whole file (its root nodes hang under it).
    #[serde(default)]
    pub transform: TransformSpec,
    /// A `[[node]]` the instance rides on.
    pub node: Option<String>,
    /// The clip to play: a name, an index, or `false` for the rest pose (default: the first).
    pub animation: Option<toml::Value>,
    /// Scene time (seconds) at which the clip's time 0 plays.
    #[serde(default)]
    pub time_offset: f64,
    /// Clip seconds per scene second.
    #[serde(default = "one")]
    pub speed: f64,
    /// Outside the clip's key range: "hold" (default, as glTF), "loop" or "ping-pong".
    #[serde(rename = "loop")]
    pub loop_mode: Option<ExtrapolationSpec>,
    /// LINEAR rotation keys: "slerp" (the glTF spec, default) or "nlerp" (as Blender).
    pub rotation_interpolation: Option<RotationInterpSpec>,
    /// "linear" (default) or "dual-quaternion".
    pub skinning: Option<SkinningSpec>,
    /// A scene material for every primitive instead of the file's.
    pub material: Option<String>,
    /// Kulla-Conty multiple scattering for the file's metallic-roughness materials.
    #[serde(default)]
    pub multiscatter: bool,
    /// Morph weight tracks: `property = "weight:<target name or index>"`.
    #[serde(default, rename = "track")]
    pub tracks: Vec<TrackSpec>,
}

/// `[[usd]]`: a USD stage placed in the scene. Its prims become nodes named
/// `<name>/<prim path>` (`<name>` the stage root); its lights join the scene's; its cameras are not used (the scene's
/// `[camera]` is; `bake shot.usdc` renders through the stage's own camera).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UsdSpec {
    /// Instance name (default: the file stem); prefixes its nodes, materials and objects.
    pub name: Option<String>,
    /// `.usd`, `.usda`, `.usdc` or `.usdz`, relative to the scene file.
    pub file: String,
    /// Placement of the whole stage (after its `metersPerUnit` and `upAxis` are applied).
    #[serde(default)]
    pub transform: TransformSpec,
    /// A `[[node]]` the stage rides on.
    pub node: Option<String>,
    /// Scene time (seconds) at which the stage's time code 0 plays.
    #[serde(default)]
    pub time_offset: f64,
    /// Stage seconds per scene second.
    #[serde(default = "one")]
    pub speed: f64,
    /// Outside the stage's start..end time codes: "hold" (default: each attribute holds its
    /// first and last samples, as USD does), "loop" or "ping-pong" over start..end.
    #[serde(rename = "loop")]
    pub loop_mode: Option<ExtrapolationSpec>,
    /// Import the stage's lights (default true); a dome light becomes the environment
    /// unless the scene has an `[environment]` table.
    #[serde(default = "yes")]
    pub lights: bool,
    /// A scene material for every mesh instead of the stage's.
    pub material: Option<String>,
}

/// `[[rig]]`: skins an OBJ `[[mesh]]` to a chain of `[[node]]`s with automatic weights.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigSpec {
    /// The `[[mesh]]` (by name) to deform; it must not sit on a node itself.
    pub mesh: String,
    /// Node names, root first; bone i runs from joint i to joint i + 1 at the rest pose
    /// (the nodes' untracked transforms) and is driven by joint i.
    pub joints: Vec<String>,
    /// Weight ∝ 1 / distance^falloff to each bone, nearest 4 kept; 0 = rigid (nearest bone only).
    #[serde(default = "default_falloff")]
    pub falloff: f64,
    pub skinning: Option<SkinningSpec>,
}

fn default_falloff() -> f64 {
    4.0
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IkSolverSpec {
    TwoBone,
    Dls,
    Transpose,
}

/// `[[ik]]`: moves a joint chain so its last joint reaches a target.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IkSpec {
    pub name: Option<String>,
    /// Node names from the root joint to the end effector, each the parent of the next.
    pub chain: Vec<String>,
    /// A fixed world-space target, or `target_node` (a node's world position, animatable).
    pub target: Option<[f64; 3]>,
    pub target_node: Option<String>,
    /// Two-bone: the elbow bends towards this point (or node).
    pub pole: Option<[f64; 3]>,
    pub pole_node: Option<String>,
    /// "two-bone" (3 joints; default for 3), "dls" (default otherwise) or "transpose".
    pub solver: Option<IkSolverSpec>,
    #[serde(default = "default_ik_iterations")]
    pub iterations: u32,
    #[serde(default = "default_ik_tolerance")]
    pub tolerance: f64,
    #[serde(default = "default_ik_damping")]
    pub damping: f64,
    /// Per joint but the last: the largest angle (degrees) away from its animated rotation.
    pub limits: Option<Vec<f64>>,
}

fn default_ik_iterations() -> u32 {
    100
}
fn default_ik_tolerance() -> f64 {
    1e-5
}
fn default_ik_damping() -> f64 {
    0.05
}

/// Keys of each table, for suggestions where serde has no list (the top level).
pub const TOP_LEVEL_KEYS: &[&str] = &[
    "output",
    "render",
    "camera",
    "material",
    "mesh",
    "instance",
    "node",
    "gltf",
    "usd",
    "rig",
    "ik",
    "environment",
    "light",
    "post",
];

macro_rules! into_model {
    ($spec:ident => $model:path { $($v:ident),* }) => {
        impl From<$spec> for $model {
            fn from(s: $spec) -> Self {
                match s {
                    $($spec::$v => <$model>::$v,)*
                }
            }
        }
    };
}
into_model!(FormatSpec => crate::model::ImageFormat { Png, Exr });
into_model!(ExtrapolationSpec => crate::anim::Extrapolation { Hold, Loop, PingPong });
into_model!(ExrPrecisionSpec => crate::model::ExrPrecision { F32, F16 });
into_model!(ToneMapSpec => crate::model::ToneMap { Clamp, Aces });
into_model!(AovSpec => crate::model::Aov { Albedo, Normal, Depth, Position, ObjectId, MaterialId, Alpha, Motion, Samples, Denoise });
into_model!(ShutterPositionSpec => crate::model::ShutterPosition { Center, Start, End });
into_model!(LightSamplingSpec => crate::model::LightSampling { Area, Power });
into_model!(LightStrategySpec => crate::model::LightStrategy { Auto, One, All });
into_model!(AdaptiveMetricSpec => crate::model::AdaptiveMetric { Relative, Absolute });
into_model!(SamplerSpec => crate::model::SamplerKind { Independent, Sobol, ZSobol, Pmj02 });
into_model!(SimdSpec => crate::model::SimdChoice { Auto, Avx2, Portable });
into_model!(InstanceModeSpec => crate::model::InstanceMode { Auto, Always, Never });
