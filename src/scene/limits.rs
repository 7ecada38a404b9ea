//! Safety limits: requests that would exhaust memory or run for ages are refused up front,
//! naming the key and the limit (`--no-limits` lifts them).

use super::Scene;

/// Film memory is 12 bytes a pixel: 2^28 pixels = 3 GiB.
pub const MAX_PIXELS: u64 = 1 << 28;
pub const MAX_SPP: u32 = 1 << 20;
pub const MAX_TRIANGLES: usize = 1 << 28;

pub fn check(s: &Scene) -> Result<(), String> {
    let px = s.output.width as u64 * s.output.height as u64;
    if px > MAX_PIXELS {
        return Err(format!(
            "output.resolution {}x{} is {px} pixels, over the limit of {MAX_PIXELS} ({} GiB of film); pass --no-limits to allow it",
            s.output.width,
            s.output.height,
            (MAX_PIXELS * 12) >> 30
        ));
    }
    if s.render.spp > MAX_SPP {
        return Err(format!(
            "render.spp {} is over the limit of {MAX_SPP} samples per pixel; pass --no-limits to allow it",
            s.render.spp
        ));
    }
    let tris: usize = s.objects.iter().map(|o| o.mesh.indices.len()).sum();
    if tris > MAX_TRIANGLES {
        return Err(format!(
            "the scene has {tris} triangles, over the limit of {MAX_TRIANGLES}; pass --no-limits to allow it"
        ));
    }
    Ok(())
}
