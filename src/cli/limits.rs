//! Safety limits: requests that would exhaust memory or run for ages are refused up front,
//! naming the key and the limit (`--no-limits` lifts them).

use crate::model::Scene;

/// A request over a limit.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LimitError {
    #[error(
        "output.resolution {width}x{height} is {pixels} pixels, over the limit of {MAX_PIXELS} ({} GiB of film); pass --no-limits to allow it",
        (MAX_PIXELS * 12) >> 30
    )]
    Pixels { width: u32, height: u32, pixels: u64 },
    #[error("render.spp {0} is over the limit of {MAX_SPP} samples per pixel; pass --no-limits to allow it")]
    Spp(u32),
    #[error("the scene stores {0} triangles, over the limit of {MAX_TRIANGLES}; pass --no-limits to allow it")]
    Triangles(usize),
}

/// Film memory is 12 bytes a pixel: 2^28 pixels = 3 GiB.
pub const MAX_PIXELS: u64 = 1 << 28;
pub const MAX_SPP: u32 = 1 << 20;
pub const MAX_TRIANGLES: usize = 1 << 28;

pub fn check(s: &Scene) -> Result<(), LimitError> {
    let pixels = s.output.width as u64 * s.output.height as u64;
    if pixels > MAX_PIXELS {
        return Err(LimitError::Pixels { width: s.output.width, height: s.output.height, pixels });
    }
    if s.render.spp > MAX_SPP {
        return Err(LimitError::Spp(s.render.spp));
    }
    let tris = s.stored_triangle_count();
    if tris > MAX_TRIANGLES {
        return Err(LimitError::Triangles(tris));
    }
    Ok(())
}
