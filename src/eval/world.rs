//! World geometry: the scene in one pose, as world-space triangles and instances.
//!
//! This is the hand-off between evaluation and the renderer: plain triangles with a material
//! index and per-vertex attributes (shading normals, texture coordinates, tangents) in
//! shared arrays, the camera, materials, lights and environment of that moment; nothing
//! that refers back to the scene file.
//!
//! A mesh placed by several objects (the same loaded mesh, `Arc`-shared by the loader) that
//! stays rigid is not copied: it is one `Prototype` in object space with a `Placement` per
//! object (`instancing.rs` decides which). Everything else (skinned, morphed, single-use,
//! emissive) is flattened into `World::triangles`.

use glam::{DMat4, Mat3, Mat4, Vec2, Vec3, Vec4};

use super::instancing::object_matrix_f64;
pub use super::instancing::{FLAT, FLATTEN_BUDGET, Instancing, Placement, PlacementMotion, Prototype, instanced};
use crate::anim::Pose;
use crate::model::{Camera, Environment, Light, LightKind, Material, Scene};
use crate::rig::Deformed;

#[derive(Debug, Clone, Copy)]
pub struct WorldTriangle {
    /// Vertices; the winding (v1 - v0) x (v2 - v0) is the front (emitting) side.
    pub p: [Vec3; 3],
    /// Indices of the vertices in the world's attribute arrays.
    pub v: [u32; 3],
    pub material: u32,
    /// Index of the triangle's object in the scene (the object ID AOV is this + 1).
    pub object: u32,
    /// Which attributes the triangle's object has (`ATTR_*`).
    pub attrs: u8,
}

/// The triangle's object has shading normals.
pub const ATTR_NORMALS: u8 = 1;
/// … texture coordinates (set 0).
pub const ATTR_UV0: u8 = 2;
/// … a second set of texture coordinates.
pub const ATTR_UV1: u8 = 4;
/// … tangents.
pub const ATTR_TANGENTS: u8 = 8;

/// A light placed in the world for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldLight(pub LightKind);

/// Everything the renderer needs for one frame.
#[derive(Debug, Clone)]
pub struct World {
    pub triangles: Vec<WorldTriangle>,
    /// Per-vertex attributes in world space, indexed by `WorldTriangle::v` (zeros for the
    /// vertices of objects without the attribute).
    pub normals: Vec<Vec3>,
    pub uv0: Vec<Vec2>,
    pub uv1: Vec<Vec2>,
    pub tangents: Vec<Vec4>,
    pub materials: Vec<Material>,
    pub camera: Camera,
    pub environment: Environment,
    pub lights: Vec<WorldLight>,
    /// What moves while the shutter is open (`None`: nothing, or shutter 0).
    pub motion: Option<Motion>,
    /// Shared meshes placed by several objects, in object space.
    pub instancing: Instancing,
}

/// The motion across a frame's shutter, at `steps + 1` instants spread evenly from its
/// opening to its closing; between two instants everything moves linearly (Embree's
/// multi-segment linear motion). The triangles, materials and lights of the `World` are
/// those of the frame's own time.
#[derive(Debug, Clone)]
pub struct Motion {
    /// Where the frame's time lies in the shutter, in [0, 1] (0.5 for a centred shutter):
    /// the time of the AOVs.
    pub frame_time: f32,
    /// Per step, every vertex's position, indexed as `WorldTriangle::v`; empty when the
    /// geometry does not move.
    pub positions: Vec<Vec<Vec3>>,
    /// Per step, the vertex normals (as `World::normals`); empty when the geometry does not
    /// move or has none.
    pub normals: Vec<Vec<Vec3>>,
    /// The camera at each step; empty when it does not move.
    pub cameras: Vec<Camera>,
    /// Per object, its rigid motion between the steps when it moves rigidly (a node
    /// transform: no skin, no changing morph weights, a constant scale), so its vertices
    /// follow arcs; `None` for objects that deform (their vertices move linearly) or stay.
    pub rigid: Vec<Option<Arcs>>,
    /// The shutter curve: how far open the shutter is at evenly spaced points of the interval
    /// (empty: fully open throughout).
    pub curve: Vec<f32>,
    /// Per step, the lights (as `World::lights`); empty when none moves.
    pub lights: Vec<Vec<WorldLight>>,
    /// Per object, the motion of its placement if it is instanced and moves (empty when
    /// none does).
    pub placements: Vec<Option<PlacementMotion>>,
}

/// A rigidly moving object's motion between consecutive steps, as pbrt's animated
/// transforms interpolate it: translation linearly, rotation by slerp — which, relative to
/// step k, is a turn of f·φ about one world axis w: p(t) = T(f) + R(w, f φ) (p_k − T_k).
#[derive(Debug, Clone)]
pub struct Arcs {
    pub segments: Vec<ArcSegment>,
    /// Per step, how far a vertex's arc strays from the straight line between steps (the
    /// larger of the two segments it ends): r (1 − cos(φ/2)), r the object's largest
    /// distance from its origin. A box around the step's triangles grown by it and
    /// interpolated between steps holds the arcs.
    pub pad: Vec<f32>,
}

#[derive(Debug, Clone, Copy)]
pub struct ArcSegment {
    /// The object's origin at the segment's two ends.
    pub t0: Vec3,
    pub t1: Vec3,
    /// The unit world axis of the turn and its angle in turns (φ / 2π).
    pub axis: Vec3,
    pub turns: f32,
}

impl ArcSegment {
    /// The segment between two world matrices; `None` if the scale changes (not rigid).
    pub fn new(m0: &DMat4, m1: &DMat4) -> Option<ArcSegment> {
        let (s0, q0, t0) = m0.to_scale_rotation_translation();
        let (s1, mut q1, t1) = m1.to_scale_rotation_translation();
        if !s0.abs_diff_eq(s1, 1e-9 * s0.abs().max_element().max(1.0)) {
            return None;
        }
        if q0.dot(q1) < 0.0 {
            q1 = -q1;
        }
        let (w, phi) = (q1 * q0.inverse()).normalize().to_axis_angle();
        let w = if w.is_finite() && w.length_squared() > 0.5 { w.normalize() } else { glam::DVec3::Y };
        Some(ArcSegment {
            t0: t0.as_vec3(),
            t1: t1.as_vec3(),
            axis: w.as_vec3(),
            turns: (phi / std::f64::consts::TAU) as f32,
        })
    }

    /// The turn at fraction f: (sin, cos) of f φ.
    #[inline]
    pub fn sin_cos(&self, f: f32) -> (f32, f32) {
        crate::math::trig::sin_cos_turns(self.turns * f)
    }

    /// `v` turned by the angle whose (sin, cos) is `sc` about the axis (Rodrigues).
    #[inline]
    pub fn turn(&self, v: Vec3, (s, c): (f32, f32)) -> Vec3 {
        let w = self.axis;
        v * c + w.cross(v) * s + w * (w.dot(v) * (1.0 - c))
    }

    /// A point `p` of step k at fraction f.
    #[inline]
    pub fn point(&self, p: Vec3, f: f32, sc: (f32, f32)) -> Vec3 {
        self.t0.lerp(self.t1, f) + self.turn(p - self.t0, sc)
    }

    /// `point` as a matrix acting on step k's world points: T(f) + R(f φ) (p − T_k).
    pub fn matrix(&self, f: f32) -> Mat4 {
        let sc = self.sin_cos(f);
        let r = Mat3::from_cols(self.turn(Vec3::X, sc), self.turn(Vec3::Y, sc), self.turn(Vec3::Z, sc));
        Mat4::from_mat3_translation(r, self.t0.lerp(self.t1, f) - r * self.t0)
    }
}

impl Motion {
    /// The segment a time in [0, 1] falls in and the fraction along it, for `n` steps.
    #[inline]
    pub fn segment(n: usize, time: f32) -> (usize, f32) {
        let segments = n - 1;
        let x = time.clamp(0.0, 1.0) * segments as f32;
        let k = (x as usize).min(segments - 1);
        (k, x - k as f32)
    }

    /// Triangle `t`'s vertices at `time` (the geometry moves): on their arcs for a rigid
    /// object, linearly between the steps for a deforming one.
    #[inline]
    pub fn triangle(&self, t: &WorldTriangle, time: f32) -> [Vec3; 3] {
        let (k, f) = Self::segment(self.positions.len(), time);
        let (a, b) = (&self.positions[k], &self.positions[k + 1]);
        match self.rigid.get(t.object as usize).and_then(Option::as_ref) {
            Some(arcs) => {
                let seg = &arcs.segments[k];
                let sc = seg.sin_cos(f);
                t.v.map(|i| seg.point(a[i as usize], f, sc))
            }
            None => t.v.map(|i| a[i as usize].lerp(b[i as usize], f)),
        }
    }

    /// Vertex normals `v` of a triangle of object `object` at `time` (unnormalised).
    #[inline]
    pub fn vertex_normals(&self, object: u32, v: [u32; 3], time: f32) -> [Vec3; 3] {
        let (k, f) = Self::segment(self.normals.len(), time);
        let (a, b) = (&self.normals[k], &self.normals[k + 1]);
        match self.rigid.get(object as usize).and_then(Option::as_ref) {
            Some(arcs) => {
                let seg = &arcs.segments[k];
                let sc = seg.sin_cos(f);
                v.map(|i| seg.turn(a[i as usize], sc))
            }
            None => v.map(|i| a[i as usize].lerp(b[i as usize], f)),
        }
    }

    /// Per triangle of `world`, its object's arc padding at each step (0 for linear motion):
    /// `[step][triangle]`.
    pub fn pads(&self, world: &World) -> Vec<Vec<f32>> {
        (0..self.positions.len())
            .map(|s| {
                world
                    .triangles
                    .iter()
                    .map(|t| self.rigid.get(t.object as usize).and_then(Option::as_ref).map_or(0.0, |a| a.pad[s]))
                    .collect()
            })
            .collect()
    }

    /// Every triangle of `world` at each step (what the motion tree is built over).
    pub fn triangle_steps(&self, world: &World) -> Vec<Vec<[Vec3; 3]>> {
        self.positions.iter().map(|p| world.triangles.iter().map(|t| t.v.map(|i| p[i as usize])).collect()).collect()
    }
}

/// Interpolates a per-vertex attribute with barycentrics (w0, w1, w2).
#[inline]
fn lerp3<T>(a: &[T], v: [u32; 3], w: [f32; 3]) -> T
where
    T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
{
    a[v[0] as usize] * w[0] + a[v[1] as usize] * w[1] + a[v[2] as usize] * w[2]
}

impl World {
    /// The triangle of a hit in world space: `instance` `FLAT` (as the frame gives it; the
    /// caller moves it to the ray's time) or a placement (where it is at `time` in the
    /// shutter; `v` then indexes its prototype's vertices).
    #[inline]
    pub fn triangle(&self, instance: u32, triangle: u32, time: f32) -> WorldTriangle {
        if instance == FLAT {
            return self.triangles[triangle as usize];
        }
        let pl = &self.instancing.placements[instance as usize];
        let proto = &self.instancing.prototypes[pl.prototype as usize];
        let v = proto.triangles[triangle as usize];
        let m = self.moving_placement(pl, time).unwrap_or(pl.to_world);
        WorldTriangle {
            p: v.map(|i| m.transform_point3(proto.mesh.positions[i as usize])),
            v,
            material: pl.material,
            object: pl.object,
            attrs: proto.attrs,
        }
    }

    /// The material of a hit's triangle.
    #[inline]
    pub fn material_of(&self, instance: u32, triangle: u32) -> u32 {
        if instance == FLAT {
            self.triangles[triangle as usize].material
        } else {
            self.instancing.placements[instance as usize].material
        }
    }

    /// A placement's object-to-world matrix at `time` if it moves during the shutter.
    #[inline]
    fn moving_placement(&self, pl: &Placement, time: f32) -> Option<Mat4> {
        let m = self.motion.as_ref()?.placements.get(pl.object as usize)?.as_ref()?;
        Some(m.at(time))
    }

    /// The world-space vertex normals of `tri` (which has `ATTR_NORMALS`) of `instance` (at
    /// `time`), as the flattened path stores them: transformed, normalised, turned with
    /// flipped faces.
    #[inline]
    pub fn vertex_normals(&self, instance: u32, tri: &WorldTriangle, time: f32) -> [Vec3; 3] {
        if instance == FLAT {
            return tri.v.map(|i| self.normals[i as usize]);
        }
        let pl = &self.instancing.placements[instance as usize];
        let proto = &self.instancing.prototypes[pl.prototype as usize];
        let ns = proto.mesh.normals.as_deref().unwrap_or(&[]);
        let sign = if proto.flip { -1.0 } else { 1.0 };
        let nm = match self.moving_placement(pl, time) {
            Some(m) => Mat3::from_mat4(m).inverse().transpose(),
            None => pl.normal_matrix,
        };
        tri.v.map(|i| (nm * ns[i as usize]).normalize_or_zero() * sign)
    }

    /// The texture coordinates (sets 0 and 1) at barycentrics `w` of `tri` of `instance`
    /// (zero where the object has none).
    #[inline]
    pub fn uvs(&self, instance: u32, tri: &WorldTriangle, w: [f32; 3]) -> (Vec2, Vec2) {
        let (a, b): (&[Vec2], &[Vec2]) = if instance == FLAT {
            (&self.uv0, &self.uv1)
        } else {
            let proto = self.prototype_of(instance);
            (proto.uv0.as_deref().map_or(&[], |v| v), proto.uv1.as_deref().map_or(&[], |v| v))
        };
        let uv0 = if tri.attrs & ATTR_UV0 != 0 { lerp3(a, tri.v, w) } else { Vec2::ZERO };
        let uv1 = if tri.attrs & ATTR_UV1 != 0 { lerp3(b, tri.v, w) } else { Vec2::ZERO };
        (uv0, uv1)
    }

    /// The interpolated world-space tangent at barycentrics `w` of `tri` (which has
    /// `ATTR_TANGENTS`) of `instance` (at `time`).
    #[inline]
    pub fn tangent(&self, instance: u32, tri: &WorldTriangle, w: [f32; 3], time: f32) -> Vec4 {
        if instance == FLAT {
            return lerp3(&self.tangents, tri.v, w);
        }
        let pl = &self.instancing.placements[instance as usize];
        let ts = self.prototype_of(instance).tangents.as_deref().map_or(&[][..], |v| v);
        let m = Mat3::from_mat4(self.moving_placement(pl, time).unwrap_or(pl.to_world));
        let t = tri.v.map(|i| (m * ts[i as usize].truncate()).normalize_or_zero().extend(ts[i as usize].w));
        t[0] * w[0] + t[1] * w[1] + t[2] * w[2]
    }

    #[inline]
    fn prototype_of(&self, instance: u32) -> &Prototype {
        &self.instancing.prototypes[self.instancing.placements[instance as usize].prototype as usize]
    }

    /// Bounds of all geometry, flattened and instanced.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for t in &self.triangles {
            for p in t.p {
                (lo, hi) = (lo.min(p), hi.max(p));
            }
        }
        for pl in &self.instancing.placements {
            let (a, b) = pl.world_bounds(&self.instancing.prototypes[pl.prototype as usize]);
            (lo, hi) = (lo.min(a), hi.max(b));
        }
        (lo, hi)
    }
}

impl World {
    /// The vertices of every triangle, in order (what a BVH is built over).
    pub fn triangle_positions(&self) -> Vec<[Vec3; 3]> {
        self.triangles.iter().map(|t| t.p).collect()
    }

    /// The world at a frame, with its motion over the shutter (`[render] shutter`).
    pub fn at_frame(scene: &Scene, frame: i64) -> World {
        let pose = super::pose(scene, scene.frame_time(frame));
        let mut w = World::from_pose(scene, &pose, &deform_flat(scene, &pose, &instanced(scene)));
        w.motion = shutter_motion(scene, frame);
        w
    }

    /// Whether triangles move while the shutter is open.
    pub fn geometry_moves(&self) -> bool {
        self.motion.as_ref().is_some_and(|m| !m.positions.is_empty())
    }

    /// Flattens the scene's objects, deformed for `pose` (`deformed[i]` is object i, as
    /// [`deform_flat`] or [`deform_all`] gives), and places the instanced ones
    /// ([`instanced`]; their `deformed` entries are not read). Degenerate (zero-area)
    /// triangles are dropped: they can be neither hit nor sampled.
    pub fn from_pose(scene: &Scene, pose: &Pose, deformed: &[Deformed]) -> World {
        let instanced = instanced(scene);
        let flat = |i: usize| !instanced[i];
        let total: usize = deformed.iter().enumerate().filter(|(i, _)| flat(*i)).map(|(_, d)| d.positions.len()).sum();
        let any = |f: &dyn Fn(usize) -> bool| (0..scene.objects.len()).filter(|&i| flat(i)).any(f);
        let has_normals = any(&|i| deformed[i].normals.is_some());
        let has_uv0 = any(&|i| scene.objects[i].uvs.is_some());
        let has_uv1 = any(&|i| scene.objects[i].uvs1.is_some());
        let has_tangents = any(&|i| deformed[i].tangents.is_some());
        let sized = |on: bool, n: usize| if on { n } else { 0 };
        let mut normals = Vec::with_capacity(sized(has_normals, total));
        let mut uv0 = Vec::with_capacity(sized(has_uv0, total));
        let mut uv1 = Vec::with_capacity(sized(has_uv1, total));
        let mut tangents = Vec::with_capacity(sized(has_tangents, total));
        let mut triangles = Vec::new();
        let mut base = 0u32;
        for (oi, (obj, d)) in scene.objects.iter().zip(deformed).enumerate() {
            if instanced[oi] {
                continue;
            }
            let n = d.positions.len();
            // A flipped object's normals turn with its faces.
            let sign = if obj.flip_normals { -1.0 } else { 1.0 };
            let mut attrs = 0;
            if has_normals {
                match &d.normals {
                    Some(ns) => {
                        normals.extend(ns.iter().map(|&v| v * sign));
                        attrs |= ATTR_NORMALS;
                    }
                    None => normals.extend(std::iter::repeat_n(Vec3::ZERO, n)),
                }
            }
            let mut push_uv = |dst: &mut Vec<Vec2>, src: &Option<std::sync::Arc<Vec<Vec2>>>, on: bool, flag: u8| {
                if on {
                    match src {
                        Some(uv) => {
                            dst.extend(uv.iter().copied());
                            attrs |= flag;
                        }
                        None => dst.extend(std::iter::repeat_n(Vec2::ZERO, n)),
                    }
                }
            };
            push_uv(&mut uv0, &obj.uvs, has_uv0, ATTR_UV0);
            push_uv(&mut uv1, &obj.uvs1, has_uv1, ATTR_UV1);
            if has_tangents {
                match &d.tangents {
                    Some(ts) => {
                        tangents.extend(ts.iter().copied());
                        attrs |= ATTR_TANGENTS;
                    }
                    None => tangents.extend(std::iter::repeat_n(Vec4::ZERO, n)),
                }
            }
            for &[a, b, c] in &obj.mesh.indices {
                let idx = if obj.flip_normals { [a, c, b] } else { [a, b, c] };
                let p = idx.map(|i| d.positions[i as usize]);
                let ng = (p[1] - p[0]).cross(p[2] - p[0]);
                if ng.length_squared() <= 0.0 || !ng.is_finite() {
                    continue;
                }
                triangles.push(WorldTriangle {
                    p,
                    v: idx.map(|i| base + i),
                    material: obj.material,
                    object: oi as u32,
                    attrs,
                });
            }
            base += n as u32;
        }
        World {
            triangles,
            normals,
            uv0,
            uv1,
            tangents,
            materials: materials_at(scene, pose),
            camera: camera_of(pose),
            environment: scene.environment.clone(),
            lights: scene.lights.iter().enumerate().map(|(i, l)| place_light(l, i, pose)).collect(),
            motion: None,
            instancing: Instancing::at(scene, pose, &instanced),
        }
    }

    /// This world at another pose of a scene whose geometry does not move (node transforms
    /// static): the camera, materials and lights of `pose`, the triangles and instances kept
    /// (they are what `from_pose` would build again); the motion is the caller's to set.
    pub fn repose(&mut self, scene: &Scene, pose: &Pose) {
        self.materials = materials_at(scene, pose);
        self.camera = camera_of(pose);
        self.lights = scene.lights.iter().enumerate().map(|(i, l)| place_light(l, i, pose)).collect();
        self.motion = None;
    }
}

/// The scene's materials with the pose's animated values applied.
fn materials_at(scene: &Scene, pose: &Pose) -> Vec<Material> {
    let mut materials = scene.materials.clone();
    for (mat, anim) in materials.iter_mut().zip(&pose.materials) {
        if let Some((albedo, emission, strength)) = anim {
            if let Some(a) = albedo {
                mat.kind.set_base_color(a.as_vec3());
            }
            let color = emission.map(|e| e.as_vec3()).unwrap_or(mat.emission_color);
            let strength = strength.map(|s| s as f32).unwrap_or(mat.emission_strength);
            mat.emission = color * strength;
        }
    }
    materials
}

/// The camera of a pose.
pub fn camera_of(pose: &Pose) -> Camera {
    let c = pose.camera;
    Camera {
        camera_to_world: DMat4::as_mat4(&c.camera_to_world),
        vfov_deg: c.vfov_deg as f32,
        aperture_radius: c.aperture_radius as f32,
        focus_distance: c.focus_distance as f32,
        blades: c.blades,
        blade_rotation_deg: c.blade_rotation_deg as f32,
        ortho_height: c.ortho_height.map(|h| h as f32),
        shift: c.shift.map(|x| x as f32),
    }
}

/// Every vertex position of the deformed flattened objects (not `instanced`), in the order
/// of the world's attribute arrays; and their normals (turned with flipped objects; zeros for
/// objects without), if any of them has normals.
pub fn flatten_vertices(scene: &Scene, deformed: &[Deformed], instanced: &[bool]) -> (Vec<Vec3>, Vec<Vec3>) {
    let flat = || deformed.iter().zip(instanced).filter(|(_, i)| !**i).map(|(d, _)| d);
    let positions = flat().flat_map(|d| d.positions.iter().copied()).collect();
    let mut normals = Vec::new();
    if flat().any(|d| d.normals.is_some()) {
        for ((obj, d), _) in scene.objects.iter().zip(deformed).zip(instanced).filter(|(_, i)| !**i) {
            let sign = if obj.flip_normals { -1.0 } else { 1.0 };
            match &d.normals {
                Some(ns) => normals.extend(ns.iter().map(|&v| v * sign)),
                None => normals.extend(std::iter::repeat_n(Vec3::ZERO, d.positions.len())),
            }
        }
    }
    (positions, normals)
}

/// Where the geometry and the camera are at a frame: what the motion AOV needs of the
/// neighbouring frames.
#[derive(Debug, Clone)]
pub struct Neighbour {
    /// Every flattened vertex, indexed as `WorldTriangle::v`.
    pub positions: Vec<Vec3>,
    /// The instanced objects' object-to-world matrices, indexed by object (`Placement::object`).
    pub placements: Vec<Mat4>,
    pub camera: Camera,
}

/// The scene at frame `frame`, for the motion AOV of its neighbour.
pub fn neighbour(scene: &Scene, frame: i64) -> Neighbour {
    let pose = super::pose(scene, scene.frame_time(frame));
    let instanced = instanced(scene);
    let (positions, _) = flatten_vertices(scene, &deform_flat(scene, &pose, &instanced), &instanced);
    Neighbour { positions, placements: Instancing::matrices(scene, &pose, &instanced), camera: camera_of(&pose) }
}

/// An object's world matrix and morph weights at a step, if it is not skinned.
type RigidAt<'a> = Option<(DMat4, &'a [f64])>;

/// What moves while frame `frame`'s shutter is open: the scene evaluated at
/// `motion_steps + 1` instants over it. `None` at shutter 0 or when nothing moves, so a
/// still frame costs what it did without motion blur.
pub fn shutter_motion(scene: &Scene, frame: i64) -> Option<Motion> {
    let r = &scene.render;
    if r.shutter <= 0.0 || scene.animation.is_static() {
        return None;
    }
    let t = scene.frame_time(frame);
    let (open, close) = r.shutter_interval(t, scene.output.fps);
    let steps = r.motion_steps.max(1) as usize;
    let geometry = !scene.animation.geometry_is_static();
    let (mut positions, mut normals, mut cameras) = (Vec::new(), Vec::new(), Vec::new());
    // Per step, each object's world matrix if it is rigid there (no skin), and its morph
    // weights.
    let mut rigid_steps: Vec<Vec<RigidAt>> = Vec::new();
    let poses: Vec<Pose> =
        (0..=steps).map(|s| super::pose(scene, open + (close - open) * s as f64 / steps as f64)).collect();
    let instanced = instanced(scene);
    for pose in &poses {
        if geometry {
            let (p, n) = flatten_vertices(scene, &deform_flat(scene, pose, &instanced), &instanced);
            positions.push(p);
            normals.push(n);
            rigid_steps.push(
                scene
                    .objects
                    .iter()
                    .map(|o| {
                        let skinned = o.deform.as_deref().is_some_and(|d| d.skin.is_some());
                        let m = match o.node {
                            Some(n) => pose.node_world[n] * o.object_to_world.as_dmat4(),
                            None => o.object_to_world.as_dmat4(),
                        };
                        let w: &[f64] = o.node.map_or(&[], |n| &pose.weights[n]);
                        (!skinned).then_some((m, w))
                    })
                    .collect(),
            );
        }
        cameras.push(camera_of(pose));
    }
    let mut lights: Vec<Vec<WorldLight>> = poses
        .iter()
        .map(|pose| scene.lights.iter().enumerate().map(|(i, l)| place_light(l, i, pose)).collect())
        .collect();
    if lights.windows(2).all(|w| w[0] == w[1]) {
        lights.clear();
    }
    let mut rigid = Vec::new();
    if positions.windows(2).all(|w| w[0] == w[1]) {
        positions.clear();
        normals.clear();
    } else {
        let mut base = 0usize;
        for (oi, o) in scene.objects.iter().enumerate() {
            if instanced[oi] {
                rigid.push(None);
                continue;
            }
            let n = o.mesh.positions.len();
            let steps_of: Option<Vec<(DMat4, &[f64])>> = rigid_steps.iter().map(|r| r[oi]).collect();
            let arcs = steps_of.and_then(|ms| {
                // Still objects and ones whose morph weights change keep linear motion.
                if ms.windows(2).all(|w| w[0].0 == w[1].0) || ms.windows(2).any(|w| w[0].1 != w[1].1) {
                    return None;
                }
                let segments: Option<Vec<ArcSegment>> =
                    ms.windows(2).map(|w| ArcSegment::new(&w[0].0, &w[1].0)).collect();
                let segments = segments?;
                let origin = segments[0].t0;
                let r = positions[0][base..base + n].iter().map(|p| (*p - origin).length()).fold(0.0f32, f32::max);
                // The arcs must end where the next step's vertices are: a transform with shear
                // (a non-uniform scale under a rotation) does not decompose into T R S, and
                // then the object moves linearly instead.
                let ends_meet = segments.iter().enumerate().all(|(k, g)| {
                    let sc = g.sin_cos(1.0);
                    positions[k][base..base + n]
                        .iter()
                        .zip(&positions[k + 1][base..base + n])
                        .all(|(a, b)| (g.point(*a, 1.0, sc) - *b).length() <= 1e-4 * r.max(1e-6))
                });
                if !ends_meet {
                    return None;
                }
                let sag: Vec<f32> = segments
                    .iter()
                    .map(|g| r * (1.0 - (g.turns * std::f32::consts::PI).cos()) * 1.001 + r * 1e-6)
                    .collect();
                let pad = (0..=segments.len())
                    .map(|s| sag[s.saturating_sub(1)].max(sag[s.min(segments.len() - 1)]))
                    .collect();
                Some(Arcs { segments, pad })
            });
            rigid.push(arcs);
            base += n;
        }
    }
    if normals.iter().all(Vec::is_empty) {
        normals.clear();
    }
    if cameras.windows(2).all(|w| w[0] == w[1]) {
        cameras.clear();
    }
    let mut placements = Vec::new();
    if geometry {
        placements = scene
            .objects
            .iter()
            .zip(&instanced)
            .map(|(o, &i)| {
                let ms: Vec<DMat4> = poses.iter().map(|pose| object_matrix_f64(o, pose)).collect();
                (i && ms.windows(2).any(|w| w[0].as_mat4() != w[1].as_mat4())).then(|| PlacementMotion::new(&ms))
            })
            .collect();
        if placements.iter().all(Option::is_none) {
            placements.clear();
        }
    }
    if positions.is_empty() && cameras.is_empty() && lights.is_empty() && placements.is_empty() {
        return None;
    }
    Some(Motion {
        frame_time: ((t - open) / (close - open)) as f32,
        positions,
        normals,
        cameras,
        rigid,
        curve: r.shutter_curve.clone(),
        lights,
        placements,
    })
}

/// A light in world space at the pose: its node's transform applied.
/// Light `i` of the scene in `pose`: on its node, with its animated intensity.
fn place_light(l: &Light, i: usize, pose: &Pose) -> WorldLight {
    let mut kind = l.kind;
    if let Some(Some(v)) = pose.lights.get(i) {
        match &mut kind {
            LightKind::Point { intensity, .. } | LightKind::Spot { intensity, .. } => *intensity = v.as_vec3(),
            LightKind::Distant { irradiance, .. } => *irradiance = v.as_vec3(),
        }
    }
    let Some(n) = l.node else { return WorldLight(kind) };
    let m = pose.node_world[n].as_mat4();
    let dir = |d: Vec3| m.transform_vector3(d).normalize_or_zero();
    WorldLight(match kind {
        LightKind::Point { position, intensity } => {
            LightKind::Point { position: m.transform_point3(position), intensity }
        }
        LightKind::Spot { position, direction, intensity, inner_angle, outer_angle } => LightKind::Spot {
            position: m.transform_point3(position),
            direction: dir(direction),
            intensity,
            inner_angle,
            outer_angle,
        },
        LightKind::Distant { direction, irradiance, angle } => {
            LightKind::Distant { direction: dir(direction), irradiance, angle }
        }
    })
}

/// Every object's world-space vertices in `pose`, in the scene's object order.
pub fn deform_all(scene: &Scene, pose: &Pose) -> Vec<Deformed> {
    scene.objects.iter().map(|o| crate::rig::deform(o, pose)).collect()
}

/// As `deform_all`, but nothing (no vertices) for the `instanced` objects: what a world needs.
pub fn deform_flat(scene: &Scene, pose: &Pose, instanced: &[bool]) -> Vec<Deformed> {
    scene
        .objects
        .iter()
        .zip(instanced)
        .map(|(o, &i)| if i { Deformed::default() } else { crate::rig::deform(o, pose) })
        .collect()
}

/// Transforms tangents (xyz, w the handedness) by the linear part `m`.
pub fn transform_tangents(m: Mat3, t: &[Vec4]) -> Vec<Vec4> {
    t.iter().map(|t| (m * t.truncate()).normalize_or_zero().extend(t.w)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pose's animated intensity replaces the light's own, and only that light's.
    #[test]
    fn an_animated_intensity_replaces_the_lights_own() {
        let point = Light { kind: LightKind::Point { position: Vec3::ONE, intensity: Vec3::splat(2.0) }, node: None };
        let sun = Light {
            kind: LightKind::Distant { direction: Vec3::Y, irradiance: Vec3::splat(1.0), angle: 0.0 },
            node: None,
        };
        let mut pose = crate::anim::Animation::default().evaluate(0.0);
        pose.lights = vec![None, Some(glam::DVec3::new(1.0, 2.0, 3.0))];
        assert_eq!(place_light(&point, 0, &pose), WorldLight(point.kind));
        let WorldLight(LightKind::Distant { irradiance, direction, .. }) = place_light(&sun, 1, &pose) else {
            panic!("a distant light stays distant")
        };
        assert_eq!((irradiance, direction), (Vec3::new(1.0, 2.0, 3.0), Vec3::Y));
        // A light past the end of the pose's list holds its own.
        assert_eq!(place_light(&point, 5, &pose), WorldLight(point.kind));
    }
}
