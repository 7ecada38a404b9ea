//! Homogeneous coordinates: lines through points and their intersections by cross
//! products (2D), and perspective division (3D → 2D image points).

use glam::{DMat4, DVec2, DVec3, DVec4};

/// The line through two 2D points, as (a, b, c) with a x + b y + c = 0.
pub fn line_through(p: DVec2, q: DVec2) -> DVec3 {
    p.extend(1.0).cross(q.extend(1.0))
}

/// Intersection of two lines; `None` when they are parallel.
pub fn intersect_lines(l: DVec3, m: DVec3) -> Option<DVec2> {
    let x = l.cross(m);
    if x.z.abs() < 1e-12 * x.truncate().length().max(1e-300) { None } else { Some(x.truncate() / x.z) }
}

/// Projects a world point with a 4x4 (projection × view) matrix and divides by w.
/// `None` for points at or behind the projection centre.
pub fn project(m: &DMat4, p: DVec3) -> Option<DVec3> {
    let h: DVec4 = *m * p.extend(1.0);
    if h.w <= 0.0 { None } else { Some(h.truncate() / h.w) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_meet_where_expected() {
        let l = line_through(DVec2::new(0.0, 0.0), DVec2::new(2.0, 2.0));
        let m = line_through(DVec2::new(0.0, 2.0), DVec2::new(2.0, 0.0));
        assert!((intersect_lines(l, m).unwrap() - DVec2::ONE).length() < 1e-12);
        let par = line_through(DVec2::new(0.0, 1.0), DVec2::new(2.0, 3.0));
        assert!(intersect_lines(l, par).is_none());
    }

    #[test]
    fn perspective_division() {
        // A pinhole projection with w = -z (camera looks down -Z).
        let m = DMat4::from_cols(DVec4::X, DVec4::Y, DVec4::new(0.0, 0.0, 1.0, -1.0), DVec4::ZERO);
        assert!(project(&m, DVec3::new(0.0, 0.0, 1.0)).is_none());
        let p = project(&m, DVec3::new(0.0, 0.0, -10.0)).unwrap();
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12 && (p.z + 1.0).abs() < 1e-12);
        let q = project(&m, DVec3::new(2.0, 1.0, -4.0)).unwrap();
        assert!((q.x - 0.5).abs() < 1e-12 && (q.y - 0.25).abs() < 1e-12);
    }
}
