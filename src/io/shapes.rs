//! Built-in shapes (`shape = "sphere"`, `shape = "plane"`), tessellated into triangle meshes
//! so that one BVH and one intersector serve everything.

use std::collections::HashMap;

use glam::Vec3;

use crate::model::TriMesh;

/// Icosphere of radius 1: an icosahedron whose faces are split in four `subdivisions` times,
/// vertices pushed onto the sphere. Outward-facing (counter-clockwise seen from outside).
pub fn icosphere(subdivisions: u32) -> TriMesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32, positions: &mut Vec<Vec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *midpoint.entry(key).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                positions.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = mid(a, b, &mut positions);
            let bc = mid(b, c, &mut positions);
            let ca = mid(c, a, &mut positions);
            next.extend_from_slice(&[[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        faces = next;
    }
    let normals = positions.clone();
    TriMesh { positions, normals: Some(normals), indices: faces }
}

/// The square [-1, 1]^2 in the XZ plane, normal +Y.
pub fn plane() -> TriMesh {
    let positions = vec![
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, -1.0),
    ];
    TriMesh { positions, normals: None, indices: vec![[0, 1, 2], [0, 2, 3]] }
}

/// The cube [-1, 1]^3, outward-facing, flat (no shading normals).
pub fn cube() -> TriMesh {
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    // Each face: normal axis k and sign; corners in counter-clockwise order seen from outside.
    for k in 0..3 {
        for sign in [1.0f32, -1.0] {
            let (u, v) = ((k + 1) % 3, (k + 2) % 3);
            let base = positions.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let mut p = [0.0f32; 3];
                p[k] = sign;
                p[u] = a;
                p[v] = b * sign;
                positions.push(Vec3::from_array(p));
            }
            indices.push([base, base + 1, base + 2]);
            indices.push([base, base + 2, base + 3]);
        }
    }
    TriMesh { positions, normals: None, indices }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_faces_outwards_and_sits_on_the_unit_sphere() {
        let m = icosphere(2);
        assert_eq!(m.indices.len(), 20 * 16);
        for t in &m.indices {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let n = (b - a).cross(c - a);
            assert!(n.dot(a + b + c) > 0.0, "face points inwards");
        }
        for p in &m.positions {
            assert!((p.length() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn cube_faces_outwards() {
        let m = cube();
        assert_eq!(m.indices.len(), 12);
        for t in &m.indices {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            assert!((b - a).cross(c - a).dot(a + b + c) > 0.0);
        }
    }

    #[test]
    fn plane_faces_up() {
        let m = plane();
        for t in &m.indices {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            assert!((b - a).cross(c - a).y > 0.0);
        }
    }
}
