//! Transform-operation stacks (USD's `xformOpOrder`): a node's local transform as a product
//! of operations, each with its own keyed value, evaluated at t by interpolating every
//! operation's value first and composing after (how USD resolves an animated stack; a
//! rotation of 0 → 720° over a segment turns twice, which a composed-matrix track cannot).
//!
//! Invariant: the stack's matrix for column vectors is `G(op₁) · G(op₂) · … · G(opₙ)`, the
//! first operation outermost (USD's order read left to right).

use glam::{DMat3, DMat4, DQuat, DVec3};

use super::track::{RotationTrack, Track};

/// A rotation axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    fn rotation(self, degrees: f64) -> DMat4 {
        let a = degrees.to_radians();
        match self {
            Axis::X => DMat4::from_rotation_x(a),
            Axis::Y => DMat4::from_rotation_y(a),
            Axis::Z => DMat4::from_rotation_z(a),
        }
    }

    fn pick(self, v: DVec3) -> f64 {
        match self {
            Axis::X => v.x,
            Axis::Y => v.y,
            Axis::Z => v.z,
        }
    }
}

/// One operation of a stack and its keyed value.
#[derive(Debug, Clone)]
pub enum XformOp {
    Translate(Track<DVec3>),
    Scale(Track<DVec3>),
    /// A rotation about one axis, degrees.
    Rotate(Axis, Track<f64>),
    /// Euler angles in degrees (x, y, z components, whatever the order), applied about
    /// `order[0]` first, then `order[1]`, then `order[2]` (USD's `rotateXYZ` = [X, Y, Z]).
    Euler([Axis; 3], Track<DVec3>),
    /// A rotation given by a quaternion, slerped along the shorter arc between keys.
    Orient(RotationTrack),
    /// A whole matrix (column vectors), interpolated component by component.
    Transform(Track<DMat4>),
}

/// An operation of a stack, possibly inverted (USD's `!invert!` prefix).
#[derive(Debug, Clone)]
pub struct StackOp {
    pub op: XformOp,
    pub inverse: bool,
}

impl XformOp {
    /// The operation's matrix at time t (column vectors).
    pub fn matrix(&self, t: f64) -> DMat4 {
        match self {
            XformOp::Translate(k) => DMat4::from_translation(k.sample(t)),
            XformOp::Scale(k) => DMat4::from_scale(k.sample(t)),
            XformOp::Rotate(axis, k) => axis.rotation(k.sample(t)),
            XformOp::Euler(order, k) => {
                let v = k.sample(t);
                order.iter().fold(DMat4::IDENTITY, |m, &a| a.rotation(a.pick(v)) * m)
            }
            XformOp::Orient(k) => DMat4::from_mat3(DMat3::from_quat(k.sample(t))),
            XformOp::Transform(k) => k.sample(t),
        }
    }

    /// Whether the value has a single key (nothing changes over time).
    pub fn is_static(&self) -> bool {
        match self {
            XformOp::Translate(k) | XformOp::Scale(k) | XformOp::Euler(_, k) => k.keys().len() == 1,
            XformOp::Rotate(_, k) => k.keys().len() == 1,
            XformOp::Orient(k) => k.keys().len() == 1,
            XformOp::Transform(k) => k.keys().len() == 1,
        }
    }

    /// Key times of the value (seconds).
    pub fn key_times(&self) -> Vec<f64> {
        match self {
            XformOp::Translate(k) | XformOp::Scale(k) | XformOp::Euler(_, k) => {
                k.keys().iter().map(|k| k.time).collect()
            }
            XformOp::Rotate(_, k) => k.keys().iter().map(|k| k.time).collect(),
            XformOp::Orient(k) => k.keys().iter().map(|k| k.time).collect(),
            XformOp::Transform(k) => k.keys().iter().map(|k| k.time).collect(),
        }
    }
}

/// The stack's local matrix at time t: the product of its operations in order.
pub fn stack_matrix(stack: &[StackOp], t: f64) -> DMat4 {
    stack.iter().fold(DMat4::IDENTITY, |m, s| {
        let g = s.op.matrix(t);
        m * if s.inverse { g.inverse() } else { g }
    })
}

/// A quaternion from USD's real-first components (w, x, y, z).
pub fn quat_wxyz(w: f64, x: f64, y: f64, z: f64) -> DQuat {
    DQuat::from_xyzw(x, y, z, w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::anim::track::{Extrapolation, Interp, Key};

    fn keys<T: crate::anim::track::Lerp>(v: &[(f64, T)]) -> Track<T> {
        let k = v
            .iter()
            .map(|&(time, value)| Key { time, value, interp: Interp::Linear, in_tangent: value, out_tangent: value })
            .collect();
        Track::new(k, Extrapolation::Hold).unwrap()
    }

    #[test]
    fn euler_orders_rotate_about_the_first_axis_first() {
        let v = DVec3::new(30.0, 45.0, 60.0);
        let xyz = XformOp::Euler([Axis::X, Axis::Y, Axis::Z], keys(&[(0.0, v)])).matrix(0.0);
        let expect = DMat4::from_rotation_z(60f64.to_radians())
            * DMat4::from_rotation_y(45f64.to_radians())
            * DMat4::from_rotation_x(30f64.to_radians());
        assert!(xyz.abs_diff_eq(expect, 1e-12));
        let zyx = XformOp::Euler([Axis::Z, Axis::Y, Axis::X], keys(&[(0.0, v)])).matrix(0.0);
        let expect = DMat4::from_rotation_x(30f64.to_radians())
            * DMat4::from_rotation_y(45f64.to_radians())
            * DMat4::from_rotation_z(60f64.to_radians());
        assert!(zyx.abs_diff_eq(expect, 1e-12));
    }

    #[test]
    fn angles_interpolate_before_composing() {
        // 0 → 720° over one segment: at a quarter it has turned 180°, not stayed put.
        let op = XformOp::Rotate(Axis::X, keys(&[(0.0, 0.0), (1.0, 720.0)]));
        let m = op.matrix(0.25);
        assert!(m.abs_diff_eq(DMat4::from_rotation_x(std::f64::consts::PI), 1e-12));
    }

    #[test]
    fn the_first_operation_is_outermost_and_invert_inverts() {
        let t = StackOp { op: XformOp::Translate(keys(&[(0.0, DVec3::new(1.0, 2.0, 3.0))])), inverse: false };
        let s = StackOp { op: XformOp::Scale(keys(&[(0.0, DVec3::splat(2.0))])), inverse: false };
        let m = stack_matrix(&[t.clone(), s], 0.0);
        assert!(m.transform_point3(DVec3::ONE).abs_diff_eq(DVec3::new(3.0, 4.0, 5.0), 1e-12));
        let back = StackOp { inverse: true, ..t.clone() };
        assert!(stack_matrix(&[t, back], 0.0).abs_diff_eq(DMat4::IDENTITY, 1e-12));
    }
}
