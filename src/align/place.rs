//! Placing a scene's `align_to` objects: each is registered onto its scan by ICP, starting
//! from the transform the scene gives, and takes the registered transform.

use crate::model::points::PointSet;
use crate::model::{AlignRequest, Object, Scene};

use super::{IcpError, IcpOptions, icp};

/// A registration that failed, with where the scene asked for it.
#[derive(Debug, thiserror::Error)]
#[error("{origin}: ICP failed: {source}")]
pub struct PlaceError {
    pub origin: String,
    #[source]
    pub source: IcpError,
}

/// What one placement did, for the user to paste or check.
#[derive(Debug, Clone)]
pub struct Placement {
    pub object: usize,
    pub request: AlignRequest,
    pub result: super::IcpResult,
}

impl std::fmt::Display for Placement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = &self.result;
        let (_, q, t) = r.transform.to_scale_rotation_translation();
        write!(
            f,
            "{}: mesh {} aligned to {}: RMSE {:.4e}, inlier fraction {:.4}, {} iterations{}; transform = {{ translation = [{:.6}, {:.6}, {:.6}], rotation = {{ quaternion = [{:.6}, {:.6}, {:.6}, {:.6}] }} }}",
            self.request.origin,
            self.object,
            self.request.scan,
            r.rmse,
            r.fitness,
            r.iterations,
            if r.converged { "" } else { " (not converged)" },
            t.x,
            t.y,
            t.z,
            q.w,
            q.x,
            q.y,
            q.z
        )
    }
}

/// Registers every object that has an `align_to` and replaces its transform; the objects'
/// indices count `[[mesh]]` tables in the scene's order.
pub fn place_objects(scene: &mut Scene) -> Result<Vec<Placement>, PlaceError> {
    let mut out = Vec::new();
    for (i, obj) in scene.objects.iter_mut().enumerate() {
        let Some(req) = obj.align.take() else { continue };
        let result = place(obj, &req).map_err(|source| PlaceError { origin: req.origin.clone(), source })?;
        obj.object_to_world = result.transform.as_mat4();
        out.push(Placement { object: i, request: req, result });
    }
    Ok(out)
}

fn place(obj: &Object, req: &AlignRequest) -> Result<super::IcpResult, IcpError> {
    let source =
        PointSet { points: obj.mesh.positions.iter().map(|v| v.as_dvec3().to_array()).collect(), ..Default::default() };
    let mut opts = IcpOptions { init: req.init, ..Default::default() };
    let s = req.settings;
    if let Some(m) = s.method {
        opts.method = m;
    }
    opts.max_distance = s.max_distance;
    if let Some(n) = s.max_iterations {
        opts.max_iterations = n;
    }
    opts.trim = s.trim;
    icp(&source, &req.target, &opts, &|_, _| {})
}
