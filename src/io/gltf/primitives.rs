//! One glTF mesh primitive as triangles: positions, normals, UVs, indices (triangle lists,
//! strips and fans), skin influences and morph targets, every accessor checked against the
//! vertex count.

use glam::{Vec2, Vec3, Vec4};

use super::{GltfError, bad};
use crate::model::TriMesh;
use crate::model::rig::MorphTargets;

/// Morph target names: the mesh's `extras.targetNames` (the common convention), else the
/// names of the first primitive's target POSITION accessors, else none (address by index).
pub(super) fn target_names(mesh: &gltf::Mesh) -> Vec<String> {
    if let Some(extras) = mesh.extras() {
        let v: serde_json::Value = serde_json::from_str(extras.get()).unwrap_or_default();
        if let Some(a) = v.get("targetNames").and_then(|t| t.as_array()) {
            return a.iter().map(|s| s.as_str().unwrap_or_default().to_string()).collect();
        }
    }
    let Some(prim) = mesh.primitives().next() else { return Vec::new() };
    let names: Vec<Option<String>> =
        prim.morph_targets().map(|t| t.positions().and_then(|a| a.name().map(str::to_string))).collect();
    if names.iter().all(Option::is_some) { names.into_iter().flatten().collect() } else { Vec::new() }
}

/// Skin influences as read: up to 8 joints and weights per vertex, and how many are used.
pub(super) type RawInfluences = (Vec<[u16; 8]>, Vec<[f32; 8]>, usize);

/// One triangle primitive, in its POSITION order.
pub(super) struct Primitive {
    pub mesh: TriMesh,
    pub uvs: Option<Vec<Vec2>>,
    pub uvs1: Option<Vec<Vec2>>,
    /// TANGENT (xyz, w the bitangent sign).
    pub tangents: Option<Vec<Vec4>>,
    pub influences: Option<RawInfluences>,
    pub morph: Option<MorphTargets>,
}

/// Reads one primitive as triangles in its POSITION order. `None` for non-triangle modes.
pub(super) fn read<'a, 's, F>(
    prim: &'a gltf::Primitive<'a>,
    get: &F,
    what: &str,
    warnings: &mut Vec<String>,
) -> Result<Option<Primitive>, GltfError>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    use gltf::mesh::Mode;
    let reader = prim.reader(get.clone());
    let oob = |attr: &str| bad(format!("{what}: accessor of {attr} is out of bounds"));
    let n = prim.get(&gltf::Semantic::Positions).ok_or_else(|| bad(format!("{what}: has no POSITION")))?.count();
    let positions: Vec<Vec3> = reader.read_positions().ok_or_else(|| oob("POSITION"))?.map(Vec3::from_array).collect();
    if positions.len() != n {
        return Err(oob("POSITION"));
    }
    if positions.iter().any(|p| !p.is_finite()) {
        return Err(bad(format!("{what}: POSITION has a non-finite value")));
    }
    let check = |len: usize, attr: &str| if len == n { Ok(()) } else { Err(oob(attr)) };
    let normals: Option<Vec<Vec3>> = match reader.read_normals() {
        Some(it) => {
            let v: Vec<Vec3> = it.map(Vec3::from_array).collect();
            check(v.len(), "NORMAL")?;
            Some(v)
        }
        None => None,
    };
    let uvs: Option<Vec<Vec2>> = match reader.read_tex_coords(0) {
        Some(it) => {
            let v: Vec<Vec2> = it.into_f32().map(Vec2::from_array).collect();
            check(v.len(), "TEXCOORD_0")?;
            Some(v)
        }
        None => None,
    };
    let uvs1: Option<Vec<Vec2>> = match reader.read_tex_coords(1) {
        Some(it) => {
            let v: Vec<Vec2> = it.into_f32().map(Vec2::from_array).collect();
            check(v.len(), "TEXCOORD_1")?;
            Some(v)
        }
        None => None,
    };
    let tangents: Option<Vec<Vec4>> = match reader.read_tangents() {
        Some(it) => {
            let v: Vec<Vec4> = it.map(Vec4::from_array).collect();
            check(v.len(), "TANGENT")?;
            Some(v)
        }
        None => None,
    };
    let flat: Vec<u32> = match reader.read_indices() {
        Some(it) => {
            let v: Vec<u32> = it.into_u32().collect();
            if prim.indices().map(|a| a.count()) != Some(v.len()) {
                return Err(oob("indices"));
            }
            if let Some(i) = v.iter().find(|&&i| i as usize >= n) {
                return Err(bad(format!("{what}: index {i} is out of range ({n} vertices)")));
            }
            v
        }
        None => (0..n as u32).collect(),
    };
    let indices: Vec<[u32; 3]> = match prim.mode() {
        Mode::Triangles => flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        Mode::TriangleStrip => (0..flat.len().saturating_sub(2))
            .map(|i| if i % 2 == 0 { [flat[i], flat[i + 1], flat[i + 2]] } else { [flat[i + 1], flat[i], flat[i + 2]] })
            .collect(),
        Mode::TriangleFan => (1..flat.len().saturating_sub(1)).map(|i| [flat[0], flat[i], flat[i + 1]]).collect(),
        m => {
            warnings.push(format!("{what}: {m:?} primitives are not rendered"));
            return Ok(None);
        }
    };
    // Skin influences: JOINTS_0/WEIGHTS_0 and, for up to 8, JOINTS_1/WEIGHTS_1.
    let mut influences = None;
    if let (Some(j0), Some(w0)) = (reader.read_joints(0), reader.read_weights(0)) {
        let j0: Vec<[u16; 4]> = j0.into_u16().collect();
        let w0: Vec<[f32; 4]> = w0.into_f32().collect();
        check(j0.len(), "JOINTS_0")?;
        check(w0.len(), "WEIGHTS_0")?;
        let mut js = vec![[0u16; 8]; n];
        let mut ws = vec![[0f32; 8]; n];
        for i in 0..n {
            js[i][..4].copy_from_slice(&j0[i]);
            ws[i][..4].copy_from_slice(&w0[i]);
        }
        let mut per = 4;
        if let (Some(j1), Some(w1)) = (reader.read_joints(1), reader.read_weights(1)) {
            let j1: Vec<[u16; 4]> = j1.into_u16().collect();
            let w1: Vec<[f32; 4]> = w1.into_f32().collect();
            check(j1.len(), "JOINTS_1")?;
            check(w1.len(), "WEIGHTS_1")?;
            for i in 0..n {
                js[i][4..].copy_from_slice(&j1[i]);
                ws[i][4..].copy_from_slice(&w1[i]);
            }
            per = 8;
        }
        influences = Some((js, ws, per));
    }
    let mut morph: Option<MorphTargets> = None;
    for (t, (p, nn, _)) in reader.read_morph_targets().enumerate() {
        let m = morph.get_or_insert_with(MorphTargets::default);
        let dp: Vec<Vec3> = match p {
            Some(it) => it.map(Vec3::from_array).collect(),
            None => vec![Vec3::ZERO; n],
        };
        check(dp.len(), &format!("target {t} POSITION"))?;
        if dp.iter().any(|d| !d.is_finite()) {
            return Err(bad(format!("{what}: morph target {t} has a non-finite position delta")));
        }
        let dn: Option<Vec<Vec3>> = nn.map(|it| it.map(Vec3::from_array).collect());
        if let Some(d) = &dn {
            check(d.len(), &format!("target {t} NORMAL"))?;
        }
        m.positions.push(dp);
        m.normals.push(dn);
    }
    Ok(Some(Primitive { mesh: TriMesh { positions, normals, indices }, uvs, uvs1, tangents, influences, morph }))
}
