//! Memory benchmark: what a scene's frame 0 holds, part by part (the loaded meshes and
//! textures, the flattened world, the instances, the trees, the film), with the load and
//! build times and the process's peak resident set.

use std::collections::HashSet;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::eval::World;
use crate::eval::world::{Placement, WorldTriangle};
use crate::model::{MaterialKind, Scene, Texels, Texture};
use crate::render::{self, Renderer};

#[derive(Debug, Serialize)]
pub struct MemoryReport {
    pub scene: String,
    /// Objects placed (each an instance or flattened).
    pub objects: usize,
    /// Triangles over all objects (what a flattened scene would hold).
    pub triangles: usize,
    /// Triangles stored once (flattened ones plus each prototype's).
    pub unique_triangles: usize,
    pub instances: usize,
    pub prototypes: usize,
    /// Bytes by part.
    pub mesh_bytes: usize,
    pub texture_bytes: usize,
    pub world_bytes: usize,
    pub instance_bytes: usize,
    pub tree_bytes: usize,
    pub film_bytes: usize,
    /// Resident set before the scene was loaded (the caller's), and at its peak (Linux; 0
    /// elsewhere).
    pub baseline_rss: usize,
    pub peak_rss: usize,
    pub load_s: f64,
    pub build_s: f64,
}

impl MemoryReport {
    /// Peak resident bytes above the baseline, per unique triangle.
    pub fn bytes_per_unique_triangle(&self) -> f64 {
        self.peak_rss.saturating_sub(self.baseline_rss) as f64 / self.unique_triangles.max(1) as f64
    }
}

/// `VmRSS` and `VmHWM` of this process in bytes (0 where /proc is absent).
pub fn rss() -> (usize, usize) {
    let Ok(s) = std::fs::read_to_string("/proc/self/status") else { return (0, 0) };
    let field = |name: &str| {
        s.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<usize>().ok())
            .map_or(0, |kb| kb * 1024)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// Measures `scene` (loaded in `load_s` from a process at `baseline_rss`): builds frame 0's
/// world and renderer and counts what they hold.
pub fn run(scene: &Scene, label: &str, baseline_rss: usize, load_s: f64) -> MemoryReport {
    let t0 = Instant::now();
    let world = World::at_frame(scene, 0);
    let settings = render::Settings::new(&scene.render, &scene.output);
    let (objects, triangles) = (scene.objects.len(), scene.triangle_count());
    let flat = world.triangles.len();
    let inst = &world.instancing;
    let unique_triangles = flat + inst.prototypes.iter().map(|p| p.triangles.len()).sum::<usize>();
    let (instances, prototypes) = (inst.placements.len(), inst.prototypes.len());
    let world_bytes = flat * size_of::<WorldTriangle>()
        + size_of_val(&world.normals[..])
        + size_of_val(&world.uv0[..])
        + size_of_val(&world.uv1[..])
        + size_of_val(&world.tangents[..]);
    let instance_bytes = instances * size_of::<Placement>()
        + inst.prototypes.iter().map(|p| size_of_val(&p.triangles[..])).sum::<usize>();
    let mesh_bytes = mesh_bytes(scene);
    let texture_bytes = texture_bytes(scene);
    let renderer = Renderer::new(world, settings);
    let build_s = t0.elapsed().as_secs_f64();
    let tree_bytes = renderer.accel.bytes();
    // The film's accumulation: one pixel's sums per pixel.
    let film_bytes = (settings.width as usize * settings.height as usize) * Renderer::pixel_bytes();
    MemoryReport {
        scene: label.to_string(),
        objects,
        triangles,
        unique_triangles,
        instances,
        prototypes,
        mesh_bytes,
        texture_bytes,
        world_bytes,
        instance_bytes,
        tree_bytes,
        film_bytes,
        baseline_rss,
        peak_rss: rss().1,
        load_s,
        build_s,
    }
}

/// The scene's meshes and their attributes, each shared array counted once.
fn mesh_bytes(scene: &Scene) -> usize {
    let mut seen = HashSet::new();
    let mut once = |p: usize, bytes: usize| if seen.insert(p) { bytes } else { 0 };
    let mut sum = 0;
    for o in &scene.objects {
        let m = &o.mesh;
        sum += once(
            Arc::as_ptr(m) as usize,
            size_of_val(&m.positions[..])
                + m.normals.as_ref().map_or(0, |n| size_of_val(&n[..]))
                + size_of_val(&m.indices[..]),
        );
        for uv in [&o.uvs, &o.uvs1].into_iter().flatten() {
            sum += once(Arc::as_ptr(uv) as usize, size_of_val(&uv[..]));
        }
        if let Some(t) = &o.tangents {
            sum += once(Arc::as_ptr(t) as usize, size_of_val(&t[..]));
        }
    }
    sum
}

/// The scene's textures, each counted once.
fn texture_bytes(scene: &Scene) -> usize {
    let mut seen = HashSet::new();
    let mut sum = 0;
    let mut add = |t: &Arc<Texture>| {
        if seen.insert(Arc::as_ptr(t) as usize) {
            sum += match &t.texels {
                Texels::U8(v) => size_of_val(&v[..]),
                Texels::U16(v) => size_of_val(&v[..]),
                Texels::F32(v) => size_of_val(&v[..]),
            };
        }
    };
    for m in &scene.materials {
        let base = match &m.kind {
            MaterialKind::Diffuse { texture, .. } => texture.as_ref(),
            MaterialKind::Pbr(p) => p.base_texture.as_ref(),
            MaterialKind::Conductor { .. } | MaterialKind::Dielectric { .. } | MaterialKind::ThinDielectric { .. } => {
                None
            }
        };
        let mr = match &m.kind {
            MaterialKind::Pbr(p) => p.metallic_roughness_texture.as_ref(),
            _ => None,
        };
        for r in
            [base, mr, m.emission_texture.as_ref(), m.normal_map.as_ref().map(|n| &n.texture)].into_iter().flatten()
        {
            add(&r.texture);
        }
    }
    sum
}

impl std::fmt::Display for MemoryReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mb = |b: usize| b as f64 / (1 << 20) as f64;
        writeln!(
            f,
            "{}: {} objects, {} triangles placed, {} stored ({} instances of {} prototypes)",
            self.scene, self.objects, self.triangles, self.unique_triangles, self.instances, self.prototypes
        )?;
        writeln!(f, "  meshes (loaded)      {:10.1} MB", mb(self.mesh_bytes))?;
        writeln!(f, "  textures             {:10.1} MB", mb(self.texture_bytes))?;
        writeln!(f, "  flattened world      {:10.1} MB", mb(self.world_bytes))?;
        writeln!(f, "  instances            {:10.1} MB", mb(self.instance_bytes))?;
        writeln!(f, "  trees                {:10.1} MB", mb(self.tree_bytes))?;
        writeln!(f, "  film                 {:10.1} MB", mb(self.film_bytes))?;
        writeln!(
            f,
            "  peak RSS             {:10.1} MB ({:.1} MB before loading; {:.0} bytes per stored triangle above it)",
            mb(self.peak_rss),
            mb(self.baseline_rss),
            self.bytes_per_unique_triangle()
        )?;
        write!(f, "  load {:.2} s, world and trees {:.2} s", self.load_s, self.build_s)
    }
}
