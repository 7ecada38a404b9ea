//! Rotations. Conventions (those of SciPy, which the tests compare against): matrices act on
//! column vectors, rotations are active and right-handed, quaternions are Hamilton with
//! `q = (cos θ/2, sin θ/2 n)`. Euler orders are intrinsic: `XYZ` with (a, b, c) is
//! R = Rx(a) Ry(b) Rz(c); extrinsic `xyz` is Rz(c) Ry(b) Rx(a).

use glam::{DMat3, DQuat, DVec3, EulerRot};

/// The six Tait-Bryan orders by name, intrinsic (upper case, as in the scene file).
pub fn euler_order(name: &str) -> Option<EulerRot> {
    Some(match name {
        "XYZ" => EulerRot::XYZ,
        "XZY" => EulerRot::XZY,
        "YXZ" => EulerRot::YXZ,
        "YZX" => EulerRot::YZX,
        "ZXY" => EulerRot::ZXY,
        "ZYX" => EulerRot::ZYX,
        _ => return None,
    })
}

/// Quaternion of intrinsic Euler angles in radians (glam's plain `EulerRot` variants are
/// intrinsic; checked against SciPy in the tests).
pub fn from_euler(order: EulerRot, a: [f64; 3]) -> DQuat {
    DQuat::from_euler(order, a[0], a[1], a[2])
}

/// Axes of an order as indices (0 = X, 1 = Y, 2 = Z).
fn axes(order: EulerRot) -> [usize; 3] {
    match order {
        EulerRot::XYZ => [0, 1, 2],
        EulerRot::XZY => [0, 2, 1],
        EulerRot::YXZ => [1, 0, 2],
        EulerRot::YZX => [1, 2, 0],
        EulerRot::ZXY => [2, 0, 1],
        EulerRot::ZYX => [2, 1, 0],
        _ => unreachable!("only the six intrinsic Tait-Bryan orders are used"),
    }
}

/// Intrinsic Euler angles (radians) of a rotation matrix: middle angle in [-π/2, π/2], the
/// others in (-π, π]. At gimbal lock (middle angle within 1e-7 rad of ±π/2, SciPy's band)
/// the third angle is set to 0 and the whole remaining turn goes to the first, so the
/// matrix rebuilt from the angles is still the input.
pub fn to_euler(m: &DMat3, order: EulerRot) -> [f64; 3] {
    let [i, j, k] = axes(order);
    // Intrinsic i-j-k: R = R_i(a) R_j(b) R_k(c). Element (row, col) accessor.
    let r = |row: usize, col: usize| m.col(col)[row];
    // Parity: +1 for cyclic orders (XYZ, YZX, ZXY), -1 otherwise.
    let s = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    // atan2 rather than asin: asin is ill-conditioned next to ±1.
    let mut b = (s * r(i, k)).atan2(r(i, i).hypot(r(i, j)));
    let (a, c);
    if (b.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-7 {
        // Locked: only a ± c is determined; put it all in a.
        b = std::f64::consts::FRAC_PI_2.copysign(b);
        c = 0.0;
        // With c = 0: R = R_i(a) R_j(b); column j of R_i(a) R_j(b) = R_i(a) e_j.
        a = (s * r(k, j)).atan2(r(j, j));
    } else {
        a = (-s * r(j, k)).atan2(r(k, k));
        c = (-s * r(i, j)).atan2(r(i, i));
    }
    [a, b, c]
}

/// Rotation matrix of a turn by `angle` radians about unit `axis` (Rodrigues' formula,
/// R = I + sin θ K + (1 - cos θ) K², K the cross-product matrix of the axis).
pub fn rodrigues(axis: DVec3, angle: f64) -> DMat3 {
    let n = axis.normalize();
    let k = DMat3::from_cols(DVec3::new(0.0, n.z, -n.y), DVec3::new(-n.z, 0.0, n.x), DVec3::new(n.y, -n.x, 0.0));
    DMat3::IDENTITY + k * angle.sin() + (k * k) * (1.0 - angle.cos())
}

/// Quaternion of a rotation matrix, robust for every rotation including half turns
/// (glam's `from_mat3` branches on the largest of the trace and the diagonal, as
/// Shepperd's method does; checked on SciPy's half-turn cases in the tests).
pub fn from_matrix(m: &DMat3) -> DQuat {
    DQuat::from_mat3(m).normalize()
}

/// Quaternion logarithm of a unit quaternion: (0, θ/2 n), returned as the vector part.
pub fn log(q: DQuat) -> DVec3 {
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-300 {
        return DVec3::ZERO;
    }
    let half = s.atan2(q.w);
    v * (half / s)
}

/// Quaternion exponential of a pure quaternion (0, v): (cos |v|, sin |v| v/|v|).
pub fn exp(v: DVec3) -> DQuat {
    let a = v.length();
    // sin(a)/a with its series below 1e-4 (error < a^4/120 there).
    let sinc = if a < 1e-4 { 1.0 - a * a / 6.0 } else { a.sin() / a };
    let u = v * sinc;
    DQuat::from_xyzw(u.x, u.y, u.z, a.cos())
}

/// Spherical linear interpolation along the shorter arc: q0 exp(t log(q0⁻¹ q1')) with
/// q1' = ±q1 chosen so the dot product is non-negative. Computed through log/exp (atan2
/// of the half angle), which stays accurate for nearly equal quaternions without a lerp
/// fallback. Between q and -q (the same rotation) it returns q0 for every t.
pub fn slerp(q0: DQuat, q1: DQuat, t: f64) -> DQuat {
    let q1 = if q0.dot(q1) < 0.0 { -q1 } else { q1 };
    let d = q0.conjugate() * q1;
    (q0 * exp(log(d) * t)).normalize()
}

/// Normalised linear interpolation along the shorter arc (Blender's interpolation of
/// LINEAR rotation keys; not constant speed).
pub fn nlerp(q0: DQuat, q1: DQuat, t: f64) -> DQuat {
    let q1 = if q0.dot(q1) < 0.0 { -q1 } else { q1 };
    (q0 * (1.0 - t) + q1 * t).normalize()
}

/// Flips keys so consecutive quaternions have non-negative dot products (same rotations),
/// which Squad's control points assume.
pub fn make_sign_continuous(keys: &mut [DQuat]) {
    for i in 1..keys.len() {
        if keys[i - 1].dot(keys[i]) < 0.0 {
            keys[i] = -keys[i];
        }
    }
}

/// Squad's inner control points for keys at `times` (Shoemake 1987, with the interval
/// weighting of numpy-quaternion for unequal spacing; equal spacing gives Shoemake's s_i).
/// Returns (a, b): segment i runs q_i → q_{i+1} with controls a_i, b_i. End conditions:
/// a_0 = q_0, b_{n-2} = q_{n-1}. Keys must be sign-continuous.
pub fn squad_controls(q: &[DQuat], times: &[f64]) -> (Vec<DQuat>, Vec<DQuat>) {
    let n = q.len();
    let mut a = vec![DQuat::IDENTITY; n];
    let mut b = vec![DQuat::IDENTITY; n.saturating_sub(1)];
    if n < 2 {
        a.clone_from_slice(q);
        return (a, b);
    }
    let h = |i: usize| times[i + 1] - times[i];
    let rel = |i: usize, j: usize| log(q[i].conjugate() * q[j]);
    a[0] = q[0];
    for i in 1..n - 1 {
        let v = (-rel(i, i + 1) + rel(i - 1, i) * (h(i) / h(i - 1))) * 0.25;
        a[i] = q[i] * exp(v);
    }
    a[n - 1] = q[n - 1];
    for i in 0..n - 1 {
        b[i] = if i + 2 < n {
            let v = (rel(i, i + 1) - rel(i + 1, i + 2) * (h(i) / h(i + 1))) * 0.25;
            q[i + 1] * exp(v)
        } else {
            q[n - 1]
        };
    }
    (a, b)
}

/// One Squad segment at local parameter τ in [0, 1].
pub fn squad(q0: DQuat, q1: DQuat, a: DQuat, b: DQuat, tau: f64) -> DQuat {
    slerp(slerp(q0, q1, tau), slerp(a, b, tau), 2.0 * tau * (1.0 - tau))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close_q(a: DQuat, b: DQuat, tol: f64) -> bool {
        (a - b).length() <= tol || (a + b).length() <= tol
    }

    #[test]
    fn half_turn_from_matrix() {
        let n = DVec3::new(1.0, 2.0, 3.0).normalize();
        let m = rodrigues(n, std::f64::consts::PI);
        let q = from_matrix(&m);
        assert!(close_q(q, DQuat::from_xyzw(n.x, n.y, n.z, 0.0), 1e-12));
    }

    #[test]
    fn slerp_endpoints_and_short_arc() {
        let q0 = DQuat::from_rotation_z(0.3);
        let q1 = -DQuat::from_rotation_z(1.2);
        assert!(close_q(slerp(q0, q1, 0.0), q0, 1e-15));
        assert!(close_q(slerp(q0, q1, 1.0), q1, 1e-15));
        assert!(close_q(slerp(q0, q1, 0.5), DQuat::from_rotation_z(0.75), 1e-15));
    }

    #[test]
    fn euler_at_lock_rebuilds_the_matrix() {
        for order in [EulerRot::XYZ, EulerRot::XZY, EulerRot::YXZ, EulerRot::YZX, EulerRot::ZXY, EulerRot::ZYX] {
            for b in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
                let m = DMat3::from_quat(from_euler(order, [0.5, b, 0.7]));
                let e = to_euler(&m, order);
                let m2 = DMat3::from_quat(from_euler(order, e));
                assert!((m - m2).to_cols_array().iter().all(|x| x.abs() < 1e-12), "{order:?}");
            }
        }
    }
}
