//! The display transform: linear film to display values (exposure, tone mapping, sRGB), and
//! film to and from the post passes' float images.

use crate::math::srgb;
use crate::model::ToneMap;
use crate::render::film::Image;

/// How film becomes displayable 8/16-bit values.
#[derive(Debug, Clone, Copy)]
pub struct DisplaySettings {
    pub tonemap: ToneMap,
    /// Stops: radiance is multiplied by 2^exposure first.
    pub exposure: f32,
}

/// Maps linear radiance to display-linear [0, 1].
pub fn tonemap(x: f32, s: DisplaySettings) -> f32 {
    let x = (x * s.exposure.exp2()).max(0.0);
    match s.tonemap {
        ToneMap::Clamp => x.min(1.0),
        ToneMap::Aces => {
            // Narkowicz 2015, "ACES Filmic Tone Mapping Curve": fitted to the RRT+ODT on
            // input pre-exposed by 0.6.
            let x = x * 0.6;
            ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
        }
    }
}

/// Film to 8-bit display values (tone map, sRGB), RGB, for display-stage post passes.
pub fn to_display_u8(img: &Image, display: DisplaySettings) -> super::ImageU8 {
    let data = img
        .pixels
        .iter()
        .flat_map(|p| p.to_array())
        .map(|v| (srgb::encode(tonemap(v, display)) * 255.0 + 0.5) as u8)
        .collect();
    super::ImageU8 { width: img.width as usize, height: img.height as usize, channels: 3, data }
}

/// Film as a 3-channel float image (and back), for linear-stage post passes.
pub fn to_f32(img: &Image) -> super::ImageF32 {
    super::ImageF32 {
        width: img.width as usize,
        height: img.height as usize,
        channels: 3,
        data: img.pixels.iter().flat_map(|p| p.to_array()).collect(),
    }
}

pub fn from_f32(img: &super::ImageF32) -> Image {
    let c = img.channels;
    let pixels = img
        .data
        .chunks_exact(c)
        .map(|p| if c == 3 { glam::Vec3::new(p[0], p[1], p[2]) } else { glam::Vec3::splat(p[0]) })
        .collect();
    Image { width: img.width as u32, height: img.height as u32, pixels }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aces_is_monotone_and_bounded() {
        let s = DisplaySettings { tonemap: ToneMap::Aces, exposure: 0.0 };
        let mut last = -1.0;
        for i in 0..1000 {
            let y = tonemap(i as f32 * 0.05, s);
            assert!(y >= last && y <= 1.0);
            last = y;
        }
    }
}
