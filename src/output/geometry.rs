//! Geometry cache export: every deformed mesh of each sample time in world space, one file
//! per mesh and sample, in the source's vertex order (glTF: each primitive's POSITION
//! accessor order), so other tools can read the baked animation row for row.
//!
//! `{mesh}` in the pattern is the object's name (a `[[mesh]]`'s `name`; for glTF
//! `<instance>.<node>`, plus `.<k>` for primitive k when the mesh has several); `{frame}` is the
//! frame number, or with `--times` the index of the time. Formats: binary little-endian PLY
//! (float x y z nx ny nz per vertex, then the triangles) or Wavefront OBJ (`.obj`).

use std::path::PathBuf;

use glam::Vec3;

use super::OutputError;
use super::pattern::PatternError;
use crate::model::Object;
use crate::rig::Deformed;

/// One export sample: the number that fills `{frame}` and the scene time in seconds.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub number: i64,
    pub time: f64,
}

/// Binary little-endian PLY: vertices with normals (zero when the mesh has none), triangles.
pub fn encode_ply(positions: &[Vec3], normals: Option<&[Vec3]>, triangles: &[[u32; 3]]) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by bake (world space, source vertex order)\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        positions.len(),
        triangles.len()
    );
    let mut out = Vec::with_capacity(header.len() + positions.len() * 24 + triangles.len() * 13);
    out.extend_from_slice(header.as_bytes());
    for (i, p) in positions.iter().enumerate() {
        let n = normals.map_or(Vec3::ZERO, |ns| ns[i]);
        for v in [p.x, p.y, p.z, n.x, n.y, n.z] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    for t in triangles {
        out.push(3);
        for &i in t {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    out
}

/// Wavefront OBJ with `v`, `vn` (when present) and 1-based `f` lines.
pub fn encode_obj(positions: &[Vec3], normals: Option<&[Vec3]>, triangles: &[[u32; 3]]) -> Vec<u8> {
    use std::fmt::Write;
    let mut s = String::from("# written by bake (world space, source vertex order)\n");
    for p in positions {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    if let Some(ns) = normals {
        for n in ns {
            let _ = writeln!(s, "vn {} {} {}", n.x, n.y, n.z);
        }
    }
    for t in triangles {
        let [a, b, c] = t.map(|i| i + 1);
        let _ =
            if normals.is_some() { writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}") } else { writeln!(s, "f {a} {b} {c}") };
    }
    s.into_bytes()
}

/// The file of one mesh at one sample.
pub fn mesh_path(pattern: &str, mesh: &str, number: i64) -> Result<String, PatternError> {
    super::pattern::expand(&pattern.replace("{mesh}", mesh), number)
}

/// Checks an export pattern against what will be written; the error says what is missing.
pub fn check_pattern(pattern: &str, meshes: usize, samples: usize) -> Result<(), PatternError> {
    let lower = pattern.to_ascii_lowercase();
    if !(lower.ends_with(".ply") || lower.ends_with(".obj")) {
        return Err(PatternError::Extension { pattern: pattern.to_string(), expected: ".ply or .obj" });
    }
    super::pattern::check(&pattern.replace("{mesh}", "m"))?;
    if meshes > 1 && !pattern.contains("{mesh}") {
        return Err(PatternError::NoMesh { pattern: pattern.to_string(), meshes });
    }
    if samples > 1 && !super::pattern::has_frame(&pattern.replace("{mesh}", "m")) {
        return Err(PatternError::NoFrame { pattern: pattern.to_string(), samples });
    }
    Ok(())
}

/// Writes every object's deformed mesh of one sample (atomically, like frames); `deformed[i]`
/// is object i's, from `eval::world::deform_all`. Returns the files written.
pub fn write_sample(
    objects: &[Object],
    deformed: &[Deformed],
    pattern: &str,
    number: i64,
) -> Result<Vec<PathBuf>, OutputError> {
    let obj = pattern.to_ascii_lowercase().ends_with(".obj");
    let mut written = Vec::new();
    for (o, d) in objects.iter().zip(deformed) {
        // Vertices split from the source's (USD face-varying attributes) fold back onto the
        // vertex they copy, so rows stay the source's.
        let remapped;
        let (positions, normals, indices) = match &o.split_from {
            Some(split) => {
                let n = d.positions.len() - split.len();
                let back = |i: u32| if (i as usize) < n { i } else { split[i as usize - n] };
                remapped = o.mesh.indices.iter().map(|t| t.map(back)).collect::<Vec<_>>();
                (&d.positions[..n], d.normals.as_deref().map(|ns| &ns[..n]), &remapped[..])
            }
            None => (&d.positions[..], d.normals.as_deref(), &o.mesh.indices[..]),
        };
        let bytes = if obj { encode_obj(positions, normals, indices) } else { encode_ply(positions, normals, indices) };
        let path = PathBuf::from(mesh_path(pattern, &o.name, number)?);
        super::write_atomic(&path, &bytes)?;
        written.push(path);
    }
    Ok(written)
}

/// Reads the vertex positions of a PLY written by [`encode_ply`] (for tests and tools);
/// `None` if the bytes are not such a file.
pub fn read_ply_positions(bytes: &[u8]) -> Option<Vec<Vec3>> {
    let end = bytes.windows(11).position(|w| w == b"end_header\n")? + 11;
    let header = std::str::from_utf8(&bytes[..end]).ok()?;
    let n: usize =
        header.lines().find_map(|l| l.strip_prefix("element vertex ")).and_then(|s| s.trim().parse().ok())?;
    let body = &bytes[end..];
    if body.len() < n * 24 {
        return None;
    }
    let f = |o: usize| f32::from_le_bytes([body[o], body[o + 1], body[o + 2], body[o + 3]]);
    Some((0..n).map(|i| Vec3::new(f(i * 24), f(i * 24 + 4), f(i * 24 + 8))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ply_round_trips_positions() {
        let p = [Vec3::new(1.0, -2.0, 3.5), Vec3::ZERO, Vec3::X];
        let b = encode_ply(&p, None, &[[0, 1, 2]]);
        assert_eq!(read_ply_positions(&b).unwrap(), p.to_vec());
    }

    #[test]
    fn patterns_need_mesh_and_frame_placeholders() {
        assert!(check_pattern("c/{mesh}_{frame:04}.ply", 3, 10).is_ok());
        assert!(check_pattern("c/{frame:04}.ply", 3, 10).unwrap_err().to_string().contains("{mesh}"));
        assert!(check_pattern("c/{mesh}.ply", 3, 10).unwrap_err().to_string().contains("{frame}"));
        assert!(check_pattern("c/{mesh}.png", 1, 1).is_err());
        assert_eq!(mesh_path("c/{mesh}_{frame:03}.ply", "a.b", 7).unwrap(), "c/a.b_007.ply");
    }
}
