//! The `post` stage: image passes on rendered frames, before output. Each matches OpenCV's
//! conventions exactly where the issue asks (documented in `tests/data/opencv/README.md`):
//!
//! - `filters.rs`: Gaussian blur (8-bit fixed point, bit-exact; float with OpenCV's tap
//!   count) and the bilateral filter (disc window, L1 colour distance), plus a joint
//!   (cross) bilateral guided by other buffers;
//! - `features.rs`: Harris-Stephens response and corner picking, Canny edges;
//! - `overlay.rs`: drawing corners and edges onto an image;
//! - `denoise.rs`: the regression denoiser (NFOR) on the film's half buffers, with
//!   `outliers.rs` clamping fireflies before it where asked; `oidn.rs`: Open Image Denoise.
//!
//! Images are interleaved channels (1 or 3), row 0 at the top, border REFLECT_101 unless
//! stated.

// Channel loops index several parallel arrays at once; iterators would obscure them.
#![allow(clippy::needless_range_loop)]

pub mod denoise;
pub mod display;
pub mod features;
pub mod filters;
pub mod oidn;
pub mod outliers;
pub(crate) mod overlay;
pub(crate) mod pipeline;

/// An 8-bit image with 1 or 3 interleaved channels.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageU8 {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub data: Vec<u8>,
}

/// A float image with 1 or 3 interleaved channels.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageF32 {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub data: Vec<f32>,
}

impl ImageU8 {
    pub fn to_f32(&self) -> ImageF32 {
        ImageF32 {
            width: self.width,
            height: self.height,
            channels: self.channels,
            data: self.data.iter().map(|&v| v as f32).collect(),
        }
    }
}

impl ImageF32 {
    pub fn new(width: usize, height: usize, channels: usize) -> Self {
        ImageF32 { width, height, channels, data: vec![0.0; width * height * channels] }
    }
}

/// BORDER_REFLECT_101: `c b | a b c d | c b` (the edge pixel is not repeated).
#[inline]
pub fn reflect101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut i = i;
    loop {
        if i < 0 {
            i = -i;
        } else if i >= n {
            i = 2 * n - 2 - i;
        } else {
            return i as usize;
        }
    }
}

/// BORDER_REPLICATE: `a a | a b c d | d d`.
#[inline]
pub fn replicate(i: isize, n: usize) -> usize {
    i.clamp(0, n as isize - 1) as usize
}

/// OpenCV's cvRound: round half to even (as `lrint` in the default rounding mode).
#[inline]
pub fn cv_round(x: f64) -> i64 {
    x.round_ties_even() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn borders() {
        let r: Vec<usize> = (-3..7).map(|i| reflect101(i, 4)).collect();
        assert_eq!(r, vec![3, 2, 1, 0, 1, 2, 3, 2, 1, 0]);
        assert_eq!(replicate(-2, 4), 0);
        assert_eq!(replicate(9, 4), 3);
        assert_eq!(cv_round(2.5), 2);
        assert_eq!(cv_round(3.5), 4);
    }
}
