//! Wavefront OBJ import through tobj: triangulated, single index, all models merged.
//! A `.obj.gz` file is decompressed on the fly (large meshes ship compressed).

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

use crate::model::TriMesh;

/// What went wrong reading an OBJ file.
#[derive(Debug, thiserror::Error)]
pub enum ObjError {
    #[error("cannot read OBJ {}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot read OBJ {}: {source}", path.display())]
    Parse {
        path: PathBuf,
        #[source]
        source: tobj::LoadError,
    },
    #[error("OBJ {}: no triangles", path.display())]
    NoTriangles { path: PathBuf },
    /// Faces or vertices the file gets wrong, named in `what`.
    #[error("OBJ {}: {what}", path.display())]
    Invalid { path: PathBuf, what: String },
}

/// Loads every model of an OBJ file into one triangle mesh. Materials (`.mtl`) are ignored:
/// the scene file assigns materials.
pub fn load_obj(path: &Path, smooth: bool) -> Result<TriMesh, ObjError> {
    load_obj_uv(path, smooth).map(|(m, _)| m)
}

/// As `load_obj`, with the texture coordinates (`vt`, v flipped so that v = 0 is the top row
/// of an image, as glTF and the texture lookup address it) when every vertex has them.
pub fn load_obj_uv(path: &Path, smooth: bool) -> Result<(TriMesh, Option<Vec<Vec2>>), ObjError> {
    let opts = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    let invalid = |what: String| ObjError::Invalid { path: path.to_path_buf(), what };
    let file = std::fs::File::open(path).map_err(|source| ObjError::Read { path: path.to_path_buf(), source })?;
    let gz = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("gz"));
    let mut reader: Box<dyn std::io::BufRead> = if gz {
        Box::new(std::io::BufReader::new(flate2::read::GzDecoder::new(file)))
    } else {
        Box::new(std::io::BufReader::new(file))
    };
    // Materials come from the scene file, so `mtllib` lines are answered with nothing.
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &opts, |_| Ok((Vec::new(), Default::default())))
        .map_err(|source| ObjError::Parse { path: path.to_path_buf(), source })?;
    let mut mesh = TriMesh::default();
    let mut normals: Vec<Vec3> = Vec::new();
    let mut all_have_normals = smooth;
    let mut uvs: Vec<Vec2> = Vec::new();
    let mut all_have_uvs = true;
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u64;
        let nverts = m.positions.len() / 3;
        for p in m.positions.chunks_exact(3) {
            mesh.positions.push(Vec3::new(p[0], p[1], p[2]));
        }
        if m.normals.len() == m.positions.len() {
            for n in m.normals.chunks_exact(3) {
                normals.push(Vec3::new(n[0], n[1], n[2]).normalize_or_zero());
            }
        } else {
            all_have_normals = false;
        }
        if m.texcoords.len() / 2 == nverts {
            uvs.extend(m.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0], 1.0 - t[1])));
        } else {
            all_have_uvs = false;
        }
        for tri in m.indices.chunks_exact(3) {
            let mut t = [0u32; 3];
            for (k, &i) in tri.iter().enumerate() {
                if i as usize >= nverts {
                    return Err(invalid(format!("face index {} out of range ({nverts} vertices)", i + 1)));
                }
                let g = base + i as u64;
                t[k] = u32::try_from(g).map_err(|_| invalid("more than 2^32 vertices".into()))?;
            }
            mesh.indices.push(t);
        }
    }
    for p in &mesh.positions {
        if !p.is_finite() {
            return Err(invalid(format!("vertex position is not finite ({p})")));
        }
    }
    if mesh.indices.is_empty() {
        return Err(ObjError::NoTriangles { path: path.to_path_buf() });
    }
    if all_have_normals && normals.iter().all(|n| n.is_finite() && *n != Vec3::ZERO) {
        mesh.normals = Some(normals);
    }
    let uvs = (all_have_uvs && !uvs.is_empty() && uvs.iter().all(|t| t.is_finite())).then_some(uvs);
    Ok((mesh, uvs))
}
