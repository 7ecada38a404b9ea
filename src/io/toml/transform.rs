//! Transform and rotation tables: TRS (scale, then rotation, then translation), an affine
//! matrix, and the three ways to write a rotation (Euler angles, quaternion, axis-angle).

use glam::{DMat4, DQuat, DVec3};

use super::doc::{Ctx, Seg};
use super::schema::{RotationSpec, ScaleSpec, TransformSpec};
use crate::io::error::SceneError;
use crate::math::rotation::euler_order;
use Seg::K;

/// Builds the object-to-world matrix of a transform table (in f64; callers narrow to f32).
pub(super) fn transform_matrix(ctx: &Ctx, at: &[Seg], t: &TransformSpec) -> Result<DMat4, SceneError> {
    let (tr, rot, sc, m) = transform_parts(ctx, at, t)?;
    Ok(m.unwrap_or_else(|| DMat4::from_scale_rotation_translation(sc, rot, tr)))
}

/// The parts of a transform table: TRS, or a matrix (then the TRS parts are identity).
pub(super) fn transform_parts(
    ctx: &Ctx,
    at: &[Seg],
    t: &TransformSpec,
) -> Result<(DVec3, DQuat, DVec3, Option<DMat4>), SceneError> {
    let sub = |k: &'static str| {
        let mut v = at.to_vec();
        v.push(K(k));
        v
    };
    if let Some(m) = t.matrix {
        if t.translation.is_some() || t.rotation.is_some() || t.scale.is_some() {
            return Err(ctx.err(&sub("matrix"), "`matrix` excludes `translation`, `rotation` and `scale`"));
        }
        let flat: Vec<f64> = m.iter().flatten().copied().collect();
        ctx.finite(&sub("matrix"), &flat)?;
        if m[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(ctx.err(
                &sub("matrix"),
                "expected an affine matrix: the last row must be [0, 0, 0, 1] (rows act on column vectors)",
            ));
        }
        // Rows in the file, glam stores columns.
        return Ok((DVec3::ZERO, DQuat::IDENTITY, DVec3::ONE, Some(DMat4::from_cols_array_2d(&m).transpose())));
    }
    let translation = DVec3::from(t.translation.unwrap_or([0.0; 3]));
    ctx.finite(&sub("translation"), &translation.to_array())?;
    let scale = match t.scale {
        None => DVec3::ONE,
        Some(ScaleSpec::Uniform(s)) => DVec3::splat(s),
        Some(ScaleSpec::PerAxis(s)) => DVec3::from(s),
    };
    ctx.finite(&sub("scale"), &scale.to_array())?;
    let rotation = match &t.rotation {
        None => DQuat::IDENTITY,
        Some(r) => rotation(ctx, &sub("rotation"), r)?,
    };
    Ok((translation, rotation, scale, None))
}

pub(super) fn rotation(ctx: &Ctx, at: &[Seg], r: &RotationSpec) -> Result<DQuat, SceneError> {
    let sub = |k: &'static str| {
        let mut v = at.to_vec();
        v.push(K(k));
        v
    };
    let forms = r.euler.is_some() as u8 + r.quaternion.is_some() as u8 + (r.axis.is_some() || r.angle.is_some()) as u8;
    if forms != 1 {
        return Err(ctx
            .err(at, "expected exactly one of `euler` (+ `order`), `quaternion` ([w, x, y, z]), or `axis` + `angle`"));
    }
    if r.order.is_some() && r.euler.is_none() {
        return Err(ctx.err(&sub("order"), "`order` goes with `euler`"));
    }
    if let Some(e) = r.euler {
        ctx.finite(&sub("euler"), &e)?;
        let order_name = r.order.as_deref().unwrap_or("XYZ");
        let order = euler_order(order_name).ok_or_else(|| {
            let all = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"];
            let upper = order_name.to_ascii_uppercase();
            let hint = if all.contains(&upper.as_str()) {
                format!("; did you mean \"{upper}\"? (orders are upper case: intrinsic)")
            } else {
                String::new()
            };
            ctx.err(
                &sub("order"),
                format!("unknown Euler order \"{order_name}\"{hint}; expected one of {}", all.join(", ")),
            )
        })?;
        let [a, b, c] = e.map(f64::to_radians);
        return Ok(DQuat::from_euler(order, a, b, c));
    }
    if let Some(q) = r.quaternion {
        ctx.finite(&sub("quaternion"), &q)?;
        let q = DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
        if q.length() < 1e-12 {
            return Err(ctx.err(&sub("quaternion"), "a zero quaternion is not a rotation"));
        }
        return Ok(q.normalize());
    }
    let (Some(axis), Some(angle)) = (r.axis, r.angle) else {
        let missing = if r.axis.is_none() { "axis" } else { "angle" };
        return Err(ctx.err(at, format!("axis-angle rotation needs both `axis` and `angle`; `{missing}` is missing")));
    };
    ctx.finite(&sub("axis"), &axis)?;
    ctx.finite(&sub("angle"), &[angle])?;
    let axis = DVec3::from(axis);
    if axis.length() < 1e-12 {
        return Err(ctx.err(&sub("axis"), "the rotation axis is zero"));
    }
    Ok(DQuat::from_axis_angle(axis.normalize(), angle.to_radians()))
}
