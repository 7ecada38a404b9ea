//! How meshes deform beyond their rigid transform (skins, blend shapes) and the IK chains
//! that move joints: the data. `rig` applies them to a pose.

use glam::{DMat4, DVec3, Mat4, Vec3};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SkinningMethod {
    #[default]
    Linear,
    DualQuaternion,
}

/// Per-vertex joint influences, `per_vertex` slots per vertex (4 or 8), weights summing to 1.
#[derive(Debug, Clone, Default)]
pub struct Influences {
    pub per_vertex: usize,
    /// Index into the skin's joint list.
    pub joints: Vec<u16>,
    pub weights: Vec<f32>,
}

impl Influences {
    pub fn len(&self) -> usize {
        self.joints.len().checked_div(self.per_vertex).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Joint slots and weights of vertex v.
    #[inline]
    pub fn of(&self, v: usize) -> (&[u16], &[f32]) {
        let k = self.per_vertex;
        (&self.joints[v * k..v * k + k], &self.weights[v * k..v * k + k])
    }
}

/// A skin binding of one mesh.
#[derive(Debug, Clone)]
pub struct Skin {
    /// Scene node of each joint.
    pub joints: Vec<usize>,
    /// Bind-space → joint-space at the bind pose, per joint.
    pub inverse_bind: Vec<DMat4>,
    /// Applied to the mesh before skinning (for rigs built on an OBJ: its placement at the
    /// bind pose). `None` = identity, as in glTF 2.0.
    pub bind_shape: Option<Mat4>,
    pub influences: Influences,
    pub method: SkinningMethod,
}

/// Blend shapes of one mesh: per target, position deltas and optional normal deltas.
#[derive(Debug, Clone, Default)]
pub struct MorphTargets {
    pub positions: Vec<Vec<Vec3>>,
    pub normals: Vec<Option<Vec<Vec3>>>,
}

/// How an object's vertices move beyond its rigid transform.
#[derive(Debug, Clone, Default)]
pub struct Deformer {
    pub morph: Option<MorphTargets>,
    pub skin: Option<Skin>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkTarget {
    Point(DVec3),
    /// The world position of a scene node (animatable).
    Node(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IkSolver {
    TwoBone,
    Transpose,
    Dls,
}

#[derive(Debug, Clone)]
pub struct IkChain {
    pub name: String,
    /// Root joint first, end effector last; each the parent of the next.
    pub joints: Vec<usize>,
    pub target: IkTarget,
    pub pole: Option<IkTarget>,
    pub solver: IkSolver,
    pub iterations: u32,
    /// Stop when the end effector is this close to the target (world units).
    pub tolerance: f64,
    /// λ of damped least squares (world units).
    pub damping: f64,
    /// Per joint but the last: the largest angle (radians) away from its FK rotation.
    pub limits: Vec<Option<f64>>,
}
