//! `bake check SCENE`: validates a scene (and a frame list) without rendering.

use std::path::Path;

use super::error::{Error, usage};

pub(super) fn run(scene: &Path, frames: Option<&str>) -> Result<(), Error> {
    let s = super::job::load(scene)?;
    if let Some(fr) = frames {
        crate::frames::parse(fr, 1).map_err(|e| usage(e.to_string()))?;
    }
    let emitters = s.objects.iter().filter(|o| s.materials[o.material as usize].emission.max_element() > 0.0).count();
    println!(
        "ok: {}: {} objects, {} triangles, {} emissive objects, {}x{}, {} spp, {} frames from output.frames",
        scene.display(),
        s.objects.len(),
        s.triangle_count(),
        emitters,
        s.output.width,
        s.output.height,
        s.render.spp,
        s.output.frames.len()
    );
    Ok(())
}
