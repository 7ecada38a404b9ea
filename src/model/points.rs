//! Point sets for rigid registration (`align`), and the settings of one registration.

/// Points (and optional normals and triangles) read from a scan or mesh file.
#[derive(Debug, Clone, Default)]
pub struct PointSet {
    pub points: Vec<[f64; 3]>,
    pub normals: Option<Vec<[f64; 3]>>,
    /// Triangles, when the file had them (kept so `--apply` can write a mesh back).
    pub faces: Option<Vec<[u32; 3]>>,
}

/// The error metric ICP minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IcpMethod {
    #[default]
    PointToPoint,
    PointToPlane,
}

/// The options a scene may set on an `align_to` (the rest are `bake align`'s defaults).
#[derive(Debug, Clone, Copy, Default)]
pub struct IcpSettings {
    pub method: Option<IcpMethod>,
    pub max_distance: Option<f64>,
    pub max_iterations: Option<usize>,
    pub trim: Option<f64>,
}
