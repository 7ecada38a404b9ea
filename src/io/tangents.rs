//! MikkTSpace tangents (the convention glTF normal maps are baked in) for meshes that have
//! texture coordinates but no tangents, by the `mikktspace` crate (the reference algorithm's
//! port). It gives a tangent per face corner; corners that share a vertex get the vertex's
//! (the importers split vertices at UV seams and mirror lines, where the corners differ).

use glam::{Vec2, Vec3, Vec4};

use crate::model::TriMesh;

struct Geometry<'a> {
    mesh: &'a TriMesh,
    normals: &'a [Vec3],
    uvs: &'a [Vec2],
    out: Vec<Vec4>,
}

impl mikktspace::Geometry for Geometry<'_> {
    fn num_faces(&self) -> usize {
        self.mesh.indices.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.positions[self.mesh.indices[face][vert] as usize].to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.normals[self.mesh.indices[face][vert] as usize].to_array()
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        // MikkTSpace works with v up (OpenGL); the model's v points down the image.
        let t = self.uvs[self.mesh.indices[face][vert] as usize];
        [t.x, 1.0 - t.y]
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        // With v flipped to point up, MikkTSpace's bitangent points up the image, which is
        // where glTF's B = w N × T points (a normal map's +y is up in the image).
        self.out[self.mesh.indices[face][vert] as usize] = Vec4::from_array(tangent);
    }
}

/// Per-vertex tangents (xyz, w the bitangent sign) of `mesh` with per-vertex `uvs`; the
/// mesh's normals, or area-weighted face normals where it has none.
pub fn generate(mesh: &TriMesh, uvs: &[Vec2]) -> Option<Vec<Vec4>> {
    if uvs.len() != mesh.positions.len() {
        return None;
    }
    let normals = match &mesh.normals {
        Some(n) => n.clone(),
        None => {
            let mut n = vec![Vec3::ZERO; mesh.positions.len()];
            for t in &mesh.indices {
                let p = t.map(|i| mesh.positions[i as usize]);
                let f = (p[1] - p[0]).cross(p[2] - p[0]);
                for &i in t {
                    n[i as usize] += f;
                }
            }
            n.into_iter().map(|v| v.normalize_or(Vec3::Z)).collect()
        }
    };
    let mut g =
        Geometry { mesh, normals: &normals, uvs, out: vec![Vec4::new(1.0, 0.0, 0.0, 1.0); mesh.positions.len()] };
    mikktspace::generate_tangents(&mut g).then_some(g.out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quad_mapped_straight_has_the_u_axis_as_tangent() {
        // The plane y = 0 facing +y, u along +x and v (down the image) along +z.
        let mesh = TriMesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 1.0),
                Vec3::new(0.0, 0.0, 1.0),
            ],
            normals: Some(vec![Vec3::Y; 4]),
            indices: vec![[0, 2, 1], [0, 3, 2]],
        };
        let uvs = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        let t = generate(&mesh, &uvs).unwrap();
        for v in t {
            assert!((v.truncate() - Vec3::X).length() < 1e-4, "{v}");
            // B = w N × T = w (Y × X) = −w Z must point up the image (−v), i.e. −z here.
            assert!(v.w > 0.0, "{v}");
        }
    }
}
