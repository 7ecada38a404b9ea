//! Instances: meshes stored once in object space and placed many times. Which objects are
//! placed rather than flattened (`instanced`), the prototypes and placements of a pose
//! (`Instancing`), and how a placement moves over an open shutter (`PlacementMotion`: by its
//! matrix, along the arcs a flattened object would follow). `World` holds the result; the
//! renderer's `accel::Instances` traces it.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{DMat4, Mat3, Mat4, Vec2, Vec3, Vec4};

use super::world::{ATTR_NORMALS, ATTR_TANGENTS, ATTR_UV0, ATTR_UV1, ArcSegment, Motion};
use crate::anim::Pose;
use crate::model::{InstanceMode, Object, Scene, TriMesh};

/// Meshes stored once and placed many times.
#[derive(Debug, Clone, Default)]
pub struct Instancing {
    pub prototypes: Vec<Prototype>,
    pub placements: Vec<Placement>,
}

/// A mesh in its own object space, as its placements share it.
#[derive(Debug, Clone)]
pub struct Prototype {
    pub mesh: Arc<TriMesh>,
    /// Its non-degenerate triangles, wound as placed (reversed for flipped objects).
    pub triangles: Vec<[u32; 3]>,
    pub uv0: Option<Arc<Vec<Vec2>>>,
    pub uv1: Option<Arc<Vec<Vec2>>>,
    /// Object-space tangents (w the handedness).
    pub tangents: Option<Arc<Vec<Vec4>>>,
    /// Which attributes it has (`ATTR_*`).
    pub attrs: u8,
    /// Its objects reverse their winding: vertex normals turn with the faces.
    pub flip: bool,
    /// Object-space bounds of its vertices.
    pub bounds: (Vec3, Vec3),
}

/// One placement of a prototype: one object of the scene.
#[derive(Debug, Clone, Copy)]
pub struct Placement {
    pub prototype: u32,
    /// Object to world, as the flattened path would apply it (node world × object).
    pub to_world: Mat4,
    pub to_object: Mat4,
    /// Inverse transpose of the linear part (for normals).
    pub normal_matrix: Mat3,
    pub material: u32,
    /// The scene's object index (the object ID AOV is this + 1).
    pub object: u32,
}

impl Placement {
    fn new(prototype: u32, to_world: Mat4, material: u32, object: u32) -> Placement {
        Placement {
            prototype,
            to_world,
            to_object: to_world.inverse(),
            normal_matrix: Mat3::from_mat4(to_world).inverse().transpose(),
            material,
            object,
        }
    }

    /// World-space bounds of the prototype's box under this placement.
    pub fn world_bounds(&self, p: &Prototype) -> (Vec3, Vec3) {
        let (lo, hi) = p.bounds;
        let (mut a, mut b) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for k in 0..8 {
            let c = Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let w = self.to_world.transform_point3(c);
            (a, b) = (a.min(w), b.max(w));
        }
        (a, b)
    }
}

/// Which triangle a hit is on: `instance` is `FLAT` for `World::triangles[triangle]`, else a
/// placement index with `triangle` indexing its prototype's triangles.
pub const FLAT: u32 = u32::MAX;

/// An instance's motion across the shutter: its object-to-world matrix at each step and, per
/// segment, the rigid turn between them (as `Arcs` for a flattened object: translation
/// lerped, rotation slerped) or `None` where the matrix cannot turn rigidly into the next
/// (a changing scale, a shear): there it moves linearly, as a deforming vertex does.
#[derive(Debug, Clone)]
pub struct PlacementMotion {
    pub steps: Vec<Mat4>,
    pub arcs: Vec<Option<ArcSegment>>,
}

impl PlacementMotion {
    /// The segments between `steps` (two or more; decomposed in f64, as the flattened
    /// objects' are).
    pub(super) fn new(steps: &[DMat4]) -> PlacementMotion {
        let arcs = steps
            .windows(2)
            .map(|w| {
                let g = ArcSegment::new(&w[0], &w[1])?;
                // The turn must carry this step's matrix onto the next one's (no shear).
                let end = g.matrix(1.0) * w[0].as_mat4();
                let scale = w[0].as_mat4().abs().to_cols_array().into_iter().fold(1.0f32, f32::max);
                end.abs_diff_eq(w[1].as_mat4(), 1e-4 * scale).then_some(g)
            })
            .collect();
        PlacementMotion { steps: steps.iter().map(DMat4::as_mat4).collect(), arcs }
    }

    /// The object-to-world matrix at `time` in [0, 1] over the shutter.
    #[inline]
    pub fn at(&self, time: f32) -> Mat4 {
        let (k, f) = Motion::segment(self.steps.len(), time);
        match &self.arcs[k] {
            Some(g) => g.matrix(f) * self.steps[k],
            None => self.steps[k] * (1.0 - f) + self.steps[k + 1] * f,
        }
    }

    /// Bounds of `lo`..`hi` (object space) under the motion: the union over the steps, grown
    /// by the farthest a turning corner strays from the straight line between two steps.
    pub fn bounds(&self, lo: Vec3, hi: Vec3) -> (Vec3, Vec3) {
        let corners: Vec<Vec3> = (0..8)
            .map(|k| {
                Vec3::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                )
            })
            .collect();
        let (mut a, mut b) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let mut pad = 0.0f32;
        for (k, m) in self.steps.iter().enumerate() {
            for &c in &corners {
                let w = m.transform_point3(c);
                (a, b) = (a.min(w), b.max(w));
                if let Some(Some(g)) = self.arcs.get(k) {
                    let r = (w - g.t0).length();
                    pad = pad.max(r * (1.0 - (g.turns * std::f32::consts::PI).cos()) * 1.001 + r * 1e-6);
                }
            }
        }
        (a - Vec3::splat(pad), b + Vec3::splat(pad))
    }
}

/// Under `InstanceMode::Auto`, the most triangles that flattening small shared meshes may add
/// to the world: below it a flat tree traces faster than a two-level one (rays enter no
/// placements; camera rays go as packets), above it the copies' memory is what instancing
/// saves. About a third of a gigabyte of flattened triangles.
pub const FLATTEN_BUDGET: usize = 1 << 20;

/// Per object, whether it is placed as an instance of a shared prototype rather than
/// flattened. It can be when its mesh (the same `Arc`) is placed by another such object too,
/// it neither skins nor morphs and its material does not emit (emitters are area lights,
/// sampled per world triangle); a moving one moves by its matrix (`PlacementMotion`). Under
/// `Auto` the meshes whose copies hold the fewest triangles are
/// flattened while the total stays within `FLATTEN_BUDGET`. A property of the scene, not of
/// a frame, so every frame indexes its vertices alike (the motion AOV compares frames).
pub fn instanced(scene: &Scene) -> Vec<bool> {
    let mode = scene.render.instances;
    if mode == InstanceMode::Never {
        return vec![false; scene.objects.len()];
    }
    let emits = |m: u32| {
        let m = m as usize;
        let mat = &scene.materials[m];
        mat.emission.max_element() > 0.0
            || mat.emission_texture.is_some()
            || scene.animation.materials.get(m).is_some_and(|t| t.emission.is_some() || t.emission_strength.is_some())
    };
    let can: Vec<bool> = scene.objects.iter().map(|o| o.deform.is_none() && !emits(o.material)).collect();
    // Per mesh: its placements that can be instances.
    let mut uses: HashMap<*const TriMesh, usize> = HashMap::new();
    for (o, _) in scene.objects.iter().zip(&can).filter(|(_, c)| **c) {
        *uses.entry(Arc::as_ptr(&o.mesh)).or_default() += 1;
    }
    let mut flat_meshes = std::collections::HashSet::new();
    if mode == InstanceMode::Auto {
        // (flattened triangles, first object placing it): the order is the scene's, not the
        // allocator's, so every run flattens the same meshes.
        let mut first: HashMap<*const TriMesh, usize> = HashMap::new();
        for (i, o) in scene.objects.iter().enumerate() {
            first.entry(Arc::as_ptr(&o.mesh)).or_insert(i);
        }
        let mut sizes: Vec<(usize, usize, *const TriMesh)> = uses
            .iter()
            .filter(|(_, n)| **n > 1)
            .map(|(&p, &n)| (n * scene.objects[first[&p]].mesh.indices.len(), first[&p], p))
            .collect();
        sizes.sort_unstable_by_key(|&(n, i, _)| (n, i));
        let mut added = 0;
        for (n, _, p) in sizes {
            if added + n > FLATTEN_BUDGET {
                break;
            }
            added += n;
            flat_meshes.insert(p);
        }
    }
    scene
        .objects
        .iter()
        .zip(&can)
        .map(|(o, &c)| {
            let p = Arc::as_ptr(&o.mesh);
            c && uses[&p] > 1 && !flat_meshes.contains(&p)
        })
        .collect()
}

/// An object's world matrix at a pose (what `rig::deform` applies to a rigid object).
fn object_matrix(o: &Object, pose: &Pose) -> Mat4 {
    match o.node {
        Some(n) => (pose.node_world[n] * o.object_to_world.as_dmat4()).as_mat4(),
        None => o.object_to_world,
    }
}

/// `object_matrix` before its rounding to f32.
pub(super) fn object_matrix_f64(o: &Object, pose: &Pose) -> DMat4 {
    match o.node {
        Some(n) => pose.node_world[n] * o.object_to_world.as_dmat4(),
        None => o.object_to_world.as_dmat4(),
    }
}

impl Instancing {
    /// The instanced objects' prototypes and placements at `pose`.
    pub(super) fn at(scene: &Scene, pose: &Pose, instanced: &[bool]) -> Instancing {
        type Key = (*const TriMesh, usize, usize, usize, bool);
        fn ptr<T>(a: &Option<Arc<T>>) -> usize {
            a.as_ref().map_or(0, |a| Arc::as_ptr(a) as usize)
        }
        let mut by_key: HashMap<Key, u32> = HashMap::new();
        let mut out = Instancing::default();
        for (oi, o) in scene.objects.iter().enumerate().filter(|(i, _)| instanced[*i]) {
            let key = (Arc::as_ptr(&o.mesh), ptr(&o.uvs), ptr(&o.uvs1), ptr(&o.tangents), o.flip_normals);
            let proto = *by_key.entry(key).or_insert_with(|| {
                out.prototypes.push(Prototype::new(o));
                out.prototypes.len() as u32 - 1
            });
            let m = object_matrix(o, pose);
            // A flattening placement holds no area (its triangles would all be dropped).
            if !(m.determinant().abs() > 0.0 && m.is_finite()) {
                continue;
            }
            out.placements.push(Placement::new(proto, m, o.material, oi as u32));
        }
        out
    }

    /// Per object, its object-to-world matrix at `pose` if it is `instanced` (the motion
    /// AOV's neighbours; the identity for the others).
    pub fn matrices(scene: &Scene, pose: &Pose, instanced: &[bool]) -> Vec<Mat4> {
        scene
            .objects
            .iter()
            .zip(instanced)
            .map(|(o, &i)| if i { object_matrix(o, pose) } else { Mat4::IDENTITY })
            .collect()
    }
}

impl Prototype {
    fn new(o: &Object) -> Prototype {
        let mesh = o.mesh.clone();
        let triangles = mesh
            .indices
            .iter()
            .map(|&[a, b, c]| if o.flip_normals { [a, c, b] } else { [a, b, c] })
            .filter(|idx| {
                let p = idx.map(|i| mesh.positions[i as usize]);
                let ng = (p[1] - p[0]).cross(p[2] - p[0]);
                ng.length_squared() > 0.0 && ng.is_finite()
            })
            .collect();
        let bounds = mesh
            .positions
            .iter()
            .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(a, b), &p| (a.min(p), b.max(p)));
        let attrs = (mesh.normals.is_some() as u8 * ATTR_NORMALS)
            | (o.uvs.is_some() as u8 * ATTR_UV0)
            | (o.uvs1.is_some() as u8 * ATTR_UV1)
            | (o.tangents.is_some() as u8 * ATTR_TANGENTS);
        Prototype {
            mesh,
            triangles,
            uv0: o.uvs.clone(),
            uv1: o.uvs1.clone(),
            tangents: o.tangents.clone(),
            attrs,
            flip: o.flip_normals,
            bounds,
        }
    }

    /// Its triangles' object-space vertices (what its tree is built over).
    pub fn triangle_positions(&self) -> Vec<[Vec3; 3]> {
        self.triangles.iter().map(|t| t.map(|i| self.mesh.positions[i as usize])).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    fn trs(s: f64, axis: DVec3, deg: f64, t: DVec3) -> DMat4 {
        DMat4::from_scale_rotation_translation(
            DVec3::splat(s),
            DQuat::from_axis_angle(axis.normalize(), deg.to_radians()),
            t,
        )
    }

    #[test]
    fn a_placement_turns_along_the_arcs_a_flattened_object_follows() {
        // Two segments of a rigid motion: at any time the placement's matrix must carry an
        // object-space point to where the flattened object's arc puts the same vertex.
        let axis = DVec3::new(0.2, 1.0, -0.3);
        let steps = vec![
            trs(1.5, axis, 0.0, DVec3::new(1.0, 0.0, 0.0)),
            trs(1.5, axis, 50.0, DVec3::new(1.5, 0.2, -0.4)),
            trs(1.5, axis, 130.0, DVec3::new(2.5, 0.1, -0.2)),
        ];
        let m = PlacementMotion::new(&steps);
        assert!(m.arcs.iter().all(Option::is_some), "a rigid motion turns");
        let steps: Vec<Mat4> = steps.iter().map(DMat4::as_mat4).collect();
        let q = Vec3::new(0.3, -0.7, 0.4);
        for time in [0.0f32, 0.1, 0.37, 0.5, 0.81, 1.0] {
            let (k, f) = Motion::segment(3, time);
            let g = m.arcs[k].unwrap();
            let want = g.point(steps[k].transform_point3(q), f, g.sin_cos(f));
            let got = m.at(time).transform_point3(q);
            assert!((got - want).length() < 1e-5, "t {time}: {got} vs {want}");
        }
        assert!(m.at(1.0).abs_diff_eq(steps[2], 1e-5));
        // Its bounds hold the box's corners at every time.
        let (lo, hi) = m.bounds(Vec3::splat(-1.0), Vec3::splat(1.0));
        for k in 0..=200 {
            for c in 0..8 {
                let p = Vec3::new([-1.0, 1.0][c & 1], [-1.0, 1.0][(c >> 1) & 1], [-1.0, 1.0][c >> 2]);
                let w = m.at(k as f32 / 200.0).transform_point3(p);
                assert!(w.cmpge(lo - 1e-5).all() && w.cmple(hi + 1e-5).all(), "{w} outside {lo}..{hi}");
            }
        }
    }

    #[test]
    fn a_placement_whose_scale_changes_moves_linearly() {
        let steps = vec![trs(1.0, DVec3::Y, 0.0, DVec3::ZERO), trs(2.0, DVec3::Y, 90.0, DVec3::X)];
        let m = PlacementMotion::new(&steps);
        assert!(m.arcs[0].is_none());
        let steps: Vec<Mat4> = steps.iter().map(DMat4::as_mat4).collect();
        let q = Vec3::new(0.5, 0.25, -1.0);
        let want = steps[0].transform_point3(q).lerp(steps[1].transform_point3(q), 0.3);
        assert!((m.at(0.3).transform_point3(q) - want).length() < 1e-5);
    }
}
