//! Point sets for registration, read from OBJ (and `.obj.gz`), PLY (ASCII and binary
//! little-endian; vertices, optional normals), glTF/GLB (all mesh positions of the default
//! scene, in world space) and NumPy `.npy` arrays (N x 3, float32 or float64, C order).

use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

use super::obj::ObjError;
use crate::model::points::PointSet;

/// What went wrong reading a point set.
#[derive(Debug, thiserror::Error)]
pub enum PointsError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Obj(#[from] ObjError),
    #[error("{}: {source}", path.display())]
    Gltf {
        path: PathBuf,
        #[source]
        source: gltf::Error,
    },
    /// The file's content is not what its format allows, or not a point set.
    #[error("{}: {what}", path.display())]
    Format { path: PathBuf, what: String },
}

fn format_error(path: &Path, what: impl Into<String>) -> PointsError {
    PointsError::Format { path: path.to_path_buf(), what: what.into() }
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> PointsError + '_ {
    move |source| PointsError::Io { path: path.to_path_buf(), source }
}

/// Reads a point set, choosing the reader by the file's extension.
pub fn load(path: &Path) -> Result<PointSet, PointsError> {
    let name = path.to_string_lossy().to_ascii_lowercase();
    let set = if name.ends_with(".obj") || name.ends_with(".obj.gz") {
        match super::obj::load_obj(path, true) {
            Ok(m) => PointSet {
                points: m.positions.iter().map(|p| p.as_dvec3().to_array()).collect(),
                normals: m.normals.map(|n| n.iter().map(|v| v.as_dvec3().to_array()).collect()),
                faces: Some(m.indices),
            },
            // A point cloud saved as OBJ has `v` lines only.
            Err(ObjError::NoTriangles { .. }) => read_obj_vertices(path)?,
            Err(e) => return Err(e.into()),
        }
    } else if name.ends_with(".ply") {
        read_ply(path)?
    } else if name.ends_with(".npy") {
        PointSet { points: read_npy(path)?, ..Default::default() }
    } else if name.ends_with(".gltf") || name.ends_with(".glb") {
        read_gltf(path)?
    } else {
        return Err(format_error(path, "unknown point-set format (expected .obj, .ply, .npy, .gltf or .glb)"));
    };
    if let Some((i, p)) = set.points.iter().enumerate().find(|(_, p)| !p.iter().all(|x| x.is_finite())) {
        return Err(format_error(path, format!("point {i} has a non-finite coordinate {p:?}")));
    }
    Ok(set)
}

/// The `v` lines of an OBJ without faces.
fn read_obj_vertices(path: &Path) -> Result<PointSet, PointsError> {
    let text = std::fs::read_to_string(path).map_err(io_error(path))?;
    let mut points = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if let Some(rest) = line.strip_prefix("v ") {
            let v: Vec<f64> = rest
                .split_whitespace()
                .take(3)
                .map(|x| x.parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| format_error(path, format!("line {}: bad vertex", n + 1)))?;
            if v.len() != 3 {
                return Err(format_error(path, format!("line {}: a vertex needs x y z", n + 1)));
            }
            points.push([v[0], v[1], v[2]]);
        }
    }
    Ok(PointSet { points, normals: None, faces: None })
}

/// Reads an N x 3 float array in NumPy's `.npy` format (versions 1-3).
pub fn read_npy(path: &Path) -> Result<Vec<[f64; 3]>, PointsError> {
    let bad = |m: &str| format_error(path, m);
    let bytes = std::fs::read(path).map_err(io_error(path))?;
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("not a .npy file (bad magic)"));
    }
    let (hlen, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
        v => return Err(bad(&format!("unsupported .npy version {v}"))),
    };
    let header = std::str::from_utf8(bytes.get(start..start + hlen).ok_or_else(|| bad("truncated header"))?)
        .map_err(|_| bad("header is not text"))?;
    let descr = header
        .split("'descr':")
        .nth(1)
        .and_then(|s| s.split('\'').nth(1))
        .ok_or_else(|| bad("no 'descr' in header"))?;
    if header.contains("'fortran_order': True") {
        return Err(bad("Fortran-ordered arrays are not supported; save with C order"));
    }
    let shape = header
        .split("'shape':")
        .nth(1)
        .and_then(|s| s.split('(').nth(1))
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad("no 'shape' in header"))?;
    let dims: Vec<usize> = shape
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad("bad shape"))?;
    if dims.len() != 2 || dims[1] != 3 {
        return Err(bad(&format!("expected an N x 3 array, found shape {dims:?}")));
    }
    let data = &bytes[start + hlen..];
    let n = dims[0];
    let width = match descr {
        "<f8" => 8,
        "<f4" => 4,
        d => return Err(bad(&format!("expected little-endian float32 or float64 ('<f4', '<f8'), found '{d}'"))),
    };
    if data.len() < n * 3 * width {
        return Err(bad("truncated data"));
    }
    Ok((0..n)
        .map(|i| {
            let v = |k: usize| {
                let o = (i * 3 + k) * width;
                if width == 8 {
                    f64::from_le_bytes(data[o..o + 8].try_into().unwrap())
                } else {
                    f32::from_le_bytes(data[o..o + 4].try_into().unwrap()) as f64
                }
            };
            [v(0), v(1), v(2)]
        })
        .collect())
}

/// Writes an N x 3 float64 `.npy` (for tools and tests).
pub fn write_npy(path: &Path, pts: &[[f64; 3]]) -> std::io::Result<()> {
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, 3), }}", pts.len());
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for p in pts {
        for x in p {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    std::fs::write(path, out)
}

fn ply_size(ty: &str) -> Option<usize> {
    Some(match ty {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "int32" | "uint32" | "float" | "float32" => 4,
        "double" | "float64" => 8,
        _ => return None,
    })
}

fn ply_read(ty: &str, b: &[u8]) -> f64 {
    match ty {
        "char" | "int8" => b[0] as i8 as f64,
        "uchar" | "uint8" => b[0] as f64,
        "short" | "int16" => i16::from_le_bytes([b[0], b[1]]) as f64,
        "ushort" | "uint16" => u16::from_le_bytes([b[0], b[1]]) as f64,
        "int" | "int32" => i32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
        "uint" | "uint32" => u32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
        "float" | "float32" => f32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
        _ => f64::from_le_bytes(b[..8].try_into().unwrap()),
    }
}

/// PLY vertices (x, y, z and, if present, nx, ny, nz). Elements before `vertex` must have no
/// list properties in binary files; faces after the vertices are not read.
pub fn read_ply(path: &Path) -> Result<PointSet, PointsError> {
    let bad = |m: String| format_error(path, m);
    let io = io_error(path);
    let file = std::fs::File::open(path).map_err(&io)?;
    let mut r = std::io::BufReader::new(file);
    let mut line = String::new();
    r.read_line(&mut line).map_err(&io)?;
    if line.trim() != "ply" {
        return Err(bad("not a PLY file (first line is not \"ply\")".into()));
    }
    let mut format = String::new();
    // (element name, count, properties (name, type; list properties have type "list"))
    type Element = (String, usize, Vec<(String, String)>);
    let mut elements: Vec<Element> = Vec::new();
    loop {
        line.clear();
        if r.read_line(&mut line).map_err(&io)? == 0 {
            return Err(bad("header has no end_header".into()));
        }
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, _] => format = f.to_string(),
            ["element", name, n] => elements.push((
                name.to_string(),
                n.parse().map_err(|_| bad(format!("bad element count {n}")))?,
                Vec::new(),
            )),
            ["property", "list", _, _, name] => elements
                .last_mut()
                .ok_or_else(|| bad("property before element".into()))?
                .2
                .push((name.to_string(), "list".into())),
            ["property", ty, name] => {
                ply_size(ty).ok_or_else(|| bad(format!("unknown property type {ty}")))?;
                elements
                    .last_mut()
                    .ok_or_else(|| bad("property before element".into()))?
                    .2
                    .push((name.to_string(), ty.to_string()));
            }
            ["end_header"] => break,
            _ => {}
        }
    }
    let mut points = Vec::new();
    let mut normals = Vec::new();
    for (name, count, props) in &elements {
        let idx = |n: &str| props.iter().position(|(p, _)| p == n);
        let is_vertex = name == "vertex";
        let (ix, iy, iz) = (idx("x"), idx("y"), idx("z"));
        let inn = (idx("nx"), idx("ny"), idx("nz"));
        if is_vertex && (ix.is_none() || iy.is_none() || iz.is_none()) {
            return Err(bad("vertex element has no x, y, z".into()));
        }
        for _ in 0..*count {
            let vals: Vec<f64> = match format.as_str() {
                "ascii" => {
                    line.clear();
                    r.read_line(&mut line).map_err(&io)?;
                    line.split_whitespace()
                        .map(|s| s.parse::<f64>().map_err(|_| bad(format!("bad number \"{s}\""))))
                        .collect::<Result<_, _>>()?
                }
                "binary_little_endian" => {
                    if props.iter().any(|(_, t)| t == "list") {
                        if is_vertex {
                            return Err(bad("list properties in the vertex element are not supported".into()));
                        }
                        break; // faces etc. after the vertices: not needed
                    }
                    let mut v = Vec::with_capacity(props.len());
                    for (_, ty) in props {
                        let mut b = [0u8; 8];
                        let s = ply_size(ty).unwrap();
                        r.read_exact(&mut b[..s]).map_err(|e| bad(format!("truncated data: {e}")))?;
                        v.push(ply_read(ty, &b));
                    }
                    v
                }
                f => return Err(bad(format!("unsupported PLY format \"{f}\" (ascii or binary_little_endian)"))),
            };
            if is_vertex {
                let g = |i: Option<usize>| i.and_then(|i| vals.get(i).copied());
                let (Some(x), Some(y), Some(z)) = (g(ix), g(iy), g(iz)) else {
                    return Err(bad("short vertex line".into()));
                };
                points.push([x, y, z]);
                if let (Some(a), Some(b), Some(c)) = (g(inn.0), g(inn.1), g(inn.2)) {
                    normals.push([a, b, c]);
                }
            }
        }
        if is_vertex {
            break;
        }
    }
    let normals = if !normals.is_empty() && normals.len() == points.len() { Some(normals) } else { None };
    Ok(PointSet { points, normals, faces: None })
}

/// All mesh positions of a glTF's default scene, transformed to world space at the rest pose.
pub fn read_gltf(path: &Path) -> Result<PointSet, PointsError> {
    let (doc, buffers, _) =
        gltf::import(path).map_err(|source| PointsError::Gltf { path: path.to_path_buf(), source })?;
    if doc.default_scene().or_else(|| doc.scenes().next()).is_none() {
        return Err(format_error(path, "no scene"));
    }
    let tree = super::gltf::nodes::Hierarchy::of(&doc).map_err(|e| format_error(path, e.to_string()))?;
    let world = tree.rest_world(&doc);
    let nodes: Vec<gltf::Node> = doc.nodes().collect();
    let mut set = PointSet { faces: Some(Vec::new()), ..Default::default() };
    for &g in &tree.scene_preorder {
        let Some(mesh) = nodes[g].mesh() else { continue };
        for prim in mesh.primitives() {
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| d.0.as_slice()));
            let Some(pos) = reader.read_positions() else { continue };
            let base = set.points.len() as u32;
            let n0 = set.points.len();
            set.points.extend(pos.map(|p| {
                world[g].transform_point3(glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)).to_array()
            }));
            let faces = set.faces.get_or_insert_with(Vec::new);
            if let Some(ind) = reader.read_indices() {
                let ind: Vec<u32> = ind.into_u32().collect();
                faces.extend(ind.chunks_exact(3).map(|c| [c[0] + base, c[1] + base, c[2] + base]));
            } else {
                let n = (set.points.len() - n0) as u32;
                faces.extend((0..n / 3).map(|k| [base + 3 * k, base + 3 * k + 1, base + 3 * k + 2]));
            }
        }
    }
    if set.points.is_empty() {
        return Err(format_error(path, "no mesh positions in the default scene"));
    }
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trip_and_ply_ascii() {
        let dir = tempfile::tempdir().unwrap();
        let pts = vec![[1.0, 2.0, 3.0], [-0.5, 0.25, 1e-9]];
        let p = dir.path().join("a.npy");
        write_npy(&p, &pts).unwrap();
        assert_eq!(read_npy(&p).unwrap(), pts);
        let ply = dir.path().join("a.ply");
        std::fs::write(&ply, "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n1 2 3\n-0.5 0.25 0\n").unwrap();
        assert_eq!(read_ply(&ply).unwrap().points, vec![[1.0, 2.0, 3.0], [-0.5, 0.25, 0.0]]);
        let mut bin = b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nend_header\n".to_vec();
        for x in [4.0f64, 5.0, 6.0] {
            bin.extend_from_slice(&x.to_le_bytes());
        }
        bin.push(255);
        std::fs::write(&ply, bin).unwrap();
        assert_eq!(read_ply(&ply).unwrap().points, vec![[4.0, 5.0, 6.0]]);
    }
}
