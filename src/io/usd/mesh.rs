//! `UsdGeomMesh` to triangles: polygons fanned (as Hydra does), holes dropped, left-handed
//! winding reversed, normals and one texture-coordinate primvar at any interpolation
//! (constant, uniform, vertex, varying, face-varying; indexed or not), and `GeomSubset`s of
//! the `materialBind` family as triangle groups.
//!
//! Invariant: vertices `0..points.len()` are the authored points in order (so exported
//! geometry reads row for row against the source); where a point's corners disagree on a
//! normal or texture coordinate it is split, and the copies follow, `split_from` naming the
//! point each came from.

use glam::{Vec2, Vec3};
use openusd::usd::Prim;

use super::values::{self, Problem, Sampled};

/// A primvar's values and how they map onto the mesh.
struct Primvar<T> {
    values: Vec<T>,
    indices: Option<Vec<i64>>,
    interpolation: String,
}

/// A `GeomSubset`'s path and the material paths it binds.
pub type Subset = (String, Vec<String>);

/// Points per sample, and vertex normals at the same samples when those vary too.
pub type PointSamples = (Sampled<Vec<Vec3>>, Option<Vec<Vec<Vec3>>>);

/// A triangulated mesh, still in its own space.
pub struct MeshData {
    pub positions: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
    pub uvs: Option<Vec<Vec2>>,
    /// Per added vertex (past the points), the point it copies.
    pub split_from: Vec<u32>,
    /// Triangle groups: the subset's name and bound material path (`None`: the mesh's own
    /// binding), and its triangles.
    pub groups: Vec<(Option<Subset>, Vec<[u32; 3]>)>,
    /// The points over time when they are time-sampled with a constant count (per sample, in
    /// the order of the points; copies follow their points), and the vertex normals at the
    /// same samples when they are time-sampled too.
    pub point_samples: Option<PointSamples>,
    pub double_sided: bool,
    /// Problems repaired or skipped (e.g. faces of fewer than three vertices).
    pub warnings: Vec<String>,
}

fn primvar<T>(
    prim: &Prim,
    name: &str,
    tcps: f64,
    expected: &str,
    conv: impl Fn(&openusd::sdf::Value) -> Option<Vec<T>>,
) -> Result<Option<Primvar<T>>, Problem>
where
    T: Clone,
{
    let attr = prim.attribute(name);
    let Some(values) = values::first(&attr, tcps, expected, conv)? else { return Ok(None) };
    let indices = values::first(&prim.attribute(format!("{name}:indices").as_str()), tcps, "int[]", values::ints_of)?;
    let interpolation = attr
        .get_metadata::<openusd::sdf::Value>("interpolation")
        .ok()
        .flatten()
        .and_then(|v| values::token_of(&v))
        .unwrap_or_else(|| "vertex".into());
    Ok(Some(Primvar { values, indices, interpolation }))
}

impl<T: Copy> Primvar<T> {
    /// Whether the primvar has an entry for every element its interpolation names, and its
    /// indices (if any) stay within its values.
    fn check(&self, faces: usize, corners: usize, points: usize) -> Result<(), String> {
        let need = match self.interpolation.as_str() {
            "constant" => 1,
            "uniform" => faces,
            "vertex" | "varying" => points,
            "faceVarying" => corners,
            other => return Err(format!("has unknown interpolation `{other}`")),
        };
        let (what, have) = match &self.indices {
            Some(ix) => ("indices", ix.len()),
            None => ("values", self.values.len()),
        };
        if have < need {
            return Err(format!("({}) has {have} {what}, needs {need}", self.interpolation));
        }
        if let Some(ix) = &self.indices
            && let Some(bad) = ix.iter().find(|&&j| j < 0 || j as usize >= self.values.len())
        {
            return Err(format!("has index {bad} outside its {} values", self.values.len()));
        }
        Ok(())
    }

    /// The value at a corner (face `f`, corner `c` counting over all faces, point `p`), or
    /// why there is none.
    fn at(&self, f: usize, c: usize, p: usize) -> Result<T, String> {
        let i = match self.interpolation.as_str() {
            "constant" => 0,
            "uniform" => f,
            "vertex" | "varying" => p,
            "faceVarying" => c,
            other => return Err(format!("unknown interpolation `{other}`")),
        };
        let j = match &self.indices {
            Some(ix) => {
                let j = *ix.get(i).ok_or_else(|| format!("{} indices, needs index {i}", ix.len()))?;
                usize::try_from(j).map_err(|_| format!("negative index {j}"))?
            }
            None => i,
        };
        self.values.get(j).copied().ok_or_else(|| format!("{} values, index {j} out of range", self.values.len()))
    }
}

/// Reads and triangulates `prim`. `uv_names` are the primvar names to try for texture
/// coordinates, in order (the materials' readers, then `st`); failing those, the mesh's only
/// `texCoord2f[]` primvar is taken (Blender's exports read "UVMap" where the mesh has "st").
pub fn read(prim: &Prim, tcps: f64, uv_names: &[String]) -> Result<MeshData, Problem> {
    let pts_attr = prim.attribute("points");
    let mut warnings = Vec::new();
    let points = match values::read(&pts_attr, tcps, "point3f[]", values::vec3s_of) {
        Ok(p) => p,
        Err(e) => {
            // usd-core reads a double3[] `points` too; take it, and say so.
            let p = values::read(&pts_attr, tcps, "point3f[]", |v| {
                values::dvec3s_of(v).map(|d| d.iter().map(|p| p.as_vec3()).collect())
            })
            .map_err(|_| e.clone())?;
            warnings.push(format!("{} (read as points anyway)", e.0));
            p
        }
    }
    .ok_or_else(|| Problem::prim(prim, "a mesh without `points`"))?;
    let counts = values::first(&prim.attribute("faceVertexCounts"), tcps, "int[]", values::ints_of)?
        .ok_or_else(|| Problem::prim(prim, "a mesh without `faceVertexCounts`"))?;
    let indices = values::first(&prim.attribute("faceVertexIndices"), tcps, "int[]", values::ints_of)?
        .ok_or_else(|| Problem::prim(prim, "a mesh without `faceVertexIndices`"))?;
    let holes = values::first(&prim.attribute("holeIndices"), tcps, "int[]", values::ints_of)?.unwrap_or_default();
    let orientation = values::first(&prim.attribute("orientation"), tcps, "token", values::token_of)?;
    let left = orientation.as_deref() == Some("leftHanded");
    let double_sided = values::first(&prim.attribute("doubleSided"), tcps, "bool", values::bool_of)?.unwrap_or(false);
    let base = points.first().clone();
    let n = base.len();
    if let Some((i, p)) = base.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(Problem::at(&pts_attr, format!("point {i} is {p} (not finite)")));
    }
    let total: i64 = counts.iter().sum();
    if counts.iter().any(|&c| c < 0) || total != indices.len() as i64 {
        return Err(Problem::prim(
            prim,
            format!("faceVertexCounts add up to {total} but there are {} faceVertexIndices", indices.len()),
        ));
    }
    if let Some((k, &i)) = indices.iter().enumerate().find(|(_, i)| **i < 0 || **i >= n as i64) {
        return Err(Problem::prim(prim, format!("faceVertexIndices[{k}] = {i} is outside the {n} points")));
    }
    let normals = match primvar(prim, "primvars:normals", tcps, "normal3f[]", values::vec3s_of)? {
        Some(p) => Some(p),
        None => primvar(prim, "normals", tcps, "normal3f[]", values::vec3s_of)?,
    };
    let mut uv = None;
    for name in uv_names.iter().map(String::as_str).chain(["st"]) {
        uv = primvar(prim, &format!("primvars:{name}"), tcps, "texCoord2f[]", values::vec2s_of)?;
        if uv.is_some() {
            break;
        }
    }
    if uv.is_none() {
        uv = only_texcoord(prim, tcps)?;
    }
    // A primvar that does not fit the mesh is dropped (with what was wrong), not the mesh.
    let faces = counts.len();
    let normals = normals.and_then(|p| match p.check(faces, indices.len(), n) {
        Ok(()) => Some(p),
        Err(e) => {
            warnings.push(format!("<{}>: normals {e}; left out", prim.path()));
            None
        }
    });
    let uv = uv.and_then(|p| match p.check(faces, indices.len(), n) {
        Ok(()) => Some(p),
        Err(e) => {
            warnings.push(format!("<{}>: texture coordinates {e}; left out", prim.path()));
            None
        }
    });

    // Subsets: face → group.
    let mut group_of = vec![0usize; faces];
    let mut groups: Vec<Option<Subset>> = vec![None];
    for child in prim.children().map_err(|e| Problem::prim(prim, format!("{e:#}")))? {
        let ty = child.type_name().ok().flatten().map(|t| t.as_str().to_string());
        if ty.as_deref() != Some("GeomSubset") {
            continue;
        }
        let family = values::first(&child.attribute("familyName"), tcps, "token", values::token_of)?;
        if family.as_deref() != Some("materialBind") {
            continue;
        }
        let ix = values::first(&child.attribute("indices"), tcps, "int[]", values::ints_of)?.unwrap_or_default();
        let binding = values::targets(&child, "material:binding")?;
        let g = groups.len();
        groups.push(Some((child.path().to_string(), binding)));
        for f in ix {
            match usize::try_from(f).ok().filter(|&f| f < faces) {
                Some(f) => group_of[f] = g,
                None => warnings.push(format!("<{}>: face index {f} outside the {faces} faces", child.path())),
            }
        }
    }

    let mut positions = base.clone();
    let mut vn: Vec<Option<Vec3>> = vec![None; n];
    let mut vt: Vec<Option<Vec2>> = vec![None; n];
    let mut split_from = Vec::new();
    type Key = (usize, Option<[u32; 3]>, Option<[u32; 2]>);
    let mut copies: std::collections::HashMap<Key, usize> = std::collections::HashMap::new();
    let mut tris: Vec<Vec<[u32; 3]>> = vec![Vec::new(); groups.len()];
    let is_hole = {
        let mut h = vec![false; faces];
        for &f in &holes {
            if let Some(x) = usize::try_from(f).ok().and_then(|f| h.get_mut(f)) {
                *x = true;
            }
        }
        h
    };
    let mut corner = 0usize;
    let mut short = 0usize;
    for (f, &count) in counts.iter().enumerate() {
        let count = count as usize;
        let first = corner;
        corner += count;
        if count < 3 {
            short += 1;
            continue;
        }
        if is_hole[f] {
            continue;
        }
        let mut verts = Vec::with_capacity(count);
        for (c, &p) in indices.iter().enumerate().skip(first).take(count) {
            let p = p as usize;
            let nrm = match &normals {
                Some(pv) => Some(pv.at(f, c, p).map_err(|e| Problem::prim(prim, format!("normals: {e}")))?),
                None => None,
            };
            let t = match &uv {
                Some(pv) => Some(pv.at(f, c, p).map_err(|e| Problem::prim(prim, format!("texture coordinates: {e}")))?),
                None => None,
            };
            // The point itself if unclaimed or claimed with the same attributes, else a copy.
            let v = if vn[p].is_none() && vt[p].is_none() || (vn[p] == nrm && vt[p] == t) {
                vn[p] = nrm;
                vt[p] = t;
                p
            } else {
                let key = (p, nrm.map(|v| v.to_array().map(f32::to_bits)), t.map(|v| v.to_array().map(f32::to_bits)));
                let found = copies.get(&key).copied();
                match found {
                    Some(v) => v,
                    None => {
                        split_from.push(p as u32);
                        positions.push(base[p]);
                        vn.push(nrm);
                        vt.push(t);
                        copies.insert(key, positions.len() - 1);
                        positions.len() - 1
                    }
                }
            };
            verts.push(v as u32);
        }
        for k in 1..count - 1 {
            let t = if left { [verts[0], verts[k + 1], verts[k]] } else { [verts[0], verts[k], verts[k + 1]] };
            tris[group_of[f]].push(t);
        }
    }
    if short > 0 {
        warnings.push(format!("<{}>: {short} face(s) of fewer than three vertices skipped", prim.path()));
    }
    let normal_src = point_samples_src(prim, tcps, &normals);
    let normals = normals.map(|_| vn.iter().map(|n| n.unwrap_or(Vec3::Y).normalize_or_zero()).collect());
    let uvs = uv.map(|_| vt.iter().map(|t| t.map_or(Vec2::ZERO, |t| Vec2::new(t.x, 1.0 - t.y))).collect());
    // Time-sampled vertex normals (Blender's baked deformation) follow the points.
    let normal_samples = match (&normal_src, &normals) {
        (Some(ns), Some(_)) if ns.samples.iter().all(|(_, v)| v.len() == n) => Some(ns.samples.clone()),
        _ => None,
    };
    let point_samples = if points.is_animated() {
        if points.samples.iter().any(|(_, p)| p.len() != n) {
            warnings.push(format!("<{}>: the point count changes over time; the first sample is used", prim.path()));
            None
        } else {
            let extend = |p: &Vec<Vec3>| {
                let mut out = p.clone();
                out.extend(split_from.iter().map(|&s| p[s as usize]));
                out
            };
            Some(Sampled { samples: points.samples.iter().map(|(t, p)| (*t, extend(p))).collect() }).map(|ps| {
                let ns = normal_samples
                    .as_ref()
                    .filter(|ns| ns.len() == ps.samples.len() && ns.iter().zip(&ps.samples).all(|(a, b)| a.0 == b.0));
                (ps, ns.map(|ns| ns.iter().map(|(_, v)| extend(v)).collect::<Vec<_>>()))
            })
        }
    } else {
        None
    };
    Ok(MeshData {
        positions,
        normals,
        uvs,
        split_from,
        groups: groups.into_iter().zip(tris).filter(|(_, t)| !t.is_empty()).collect(),
        point_samples,
        double_sided,
        warnings,
    })
}

/// The mesh's only `texCoord2f[]` primvar, if it has exactly one.
fn only_texcoord(prim: &Prim, tcps: f64) -> Result<Option<Primvar<Vec2>>, Problem> {
    let attrs = prim.attributes().map_err(|e| Problem::prim(prim, format!("{e:#}")))?;
    // Names first: each type name is a composed lookup, and most attributes are not primvars.
    let found: Vec<String> = attrs
        .iter()
        .filter_map(|a| {
            let path = a.path().to_string();
            let name = path.rsplit_once('.')?.1;
            (name.starts_with("primvars:") && !name.ends_with(":indices")).then(|| name.to_string()).map(|n| (a, n))
        })
        .filter(|(a, _)| a.type_name().ok().flatten().is_some_and(|t| t.as_str() == "texCoord2f[]"))
        .map(|(_, n)| n)
        .collect();
    match found.as_slice() {
        [one] => primvar(prim, one, tcps, "texCoord2f[]", values::vec2s_of),
        _ => Ok(None),
    }
}

/// The time samples of a mesh's vertex normals (not indexed), when they vary.
fn point_samples_src(prim: &Prim, tcps: f64, normals: &Option<Primvar<Vec3>>) -> Option<Sampled<Vec<Vec3>>> {
    let p = normals.as_ref()?;
    if p.indices.is_some() || !matches!(p.interpolation.as_str(), "vertex" | "varying") {
        return None;
    }
    for name in ["primvars:normals", "normals"] {
        if let Ok(Some(s)) = values::read(&prim.attribute(name), tcps, "normal3f[]", values::vec3s_of) {
            return s.is_animated().then_some(s);
        }
    }
    None
}
