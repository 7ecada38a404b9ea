//! The `output` stage: linear film in, files out. Owns tone mapping (PNG only), sRGB
//! encoding, the PNG and EXR encoders, path patterns, and atomic writes (a frame is
//! written to a temporary file beside its target and renamed into place, so an
//! interrupted bake never leaves a truncated frame under the final name).

pub mod geometry;
pub mod pattern;
pub mod transforms;

use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use crate::render::film::Image;
use crate::scene::{ExrPrecision, ImageFormat, ToneMap};

/// The format an extension names (`.png`, `.exr`, case-insensitive).
pub fn format_from_extension(path: &str) -> Option<ImageFormat> {
    let ext = Path::new(path).extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "png" => Some(ImageFormat::Png),
        "exr" => Some(ImageFormat::Exr),
        _ => None,
    }
}

/// The file a frame is written to for one format: the pattern expanded, with the extension
/// replaced by the format's.
pub fn frame_path(pattern: &str, frame: i64, format: ImageFormat) -> PathBuf {
    let expanded = pattern::expand(pattern, frame).unwrap_or_else(|_| pattern.to_string());
    let ext = match format {
        ImageFormat::Png => "png",
        ImageFormat::Exr => "exr",
    };
    let mut p = PathBuf::from(expanded);
    p.set_extension(ext);
    p
}

/// How film becomes displayable 8/16-bit values.
#[derive(Debug, Clone, Copy)]
pub struct DisplaySettings {
    pub tonemap: ToneMap,
    /// Stops: radiance is multiplied by 2^exposure first.
    pub exposure: f32,
}

/// sRGB opto-electronic transfer function (IEC 61966-2-1).
pub fn srgb_encode(linear: f32) -> f32 {
    let x = linear.clamp(0.0, 1.0);
    if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }
}

/// Inverse of [`srgb_encode`].
pub fn srgb_decode(encoded: f32) -> f32 {
    let x = encoded.clamp(0.0, 1.0);
    if x <= 0.040_45 { x / 12.92 } else { ((x + 0.055) / 1.055).powf(2.4) }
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

/// Encodes film as an sRGB PNG (8 or 16 bits per channel).
pub fn encode_png(img: &Image, depth: u32, display: DisplaySettings) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    let w = img.width;
    let h = img.height;
    let to_display = |v: f32| srgb_encode(tonemap(v, display));
    let result = if depth == 16 {
        let data: Vec<u16> =
            img.pixels.iter().flat_map(|p| p.to_array()).map(|v| (to_display(v) * 65535.0 + 0.5) as u16).collect();
        let buf = image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(w, h, data).ok_or("film size mismatch")?;
        buf.write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
    } else {
        let data: Vec<u8> =
            img.pixels.iter().flat_map(|p| p.to_array()).map(|v| (to_display(v) * 255.0 + 0.5) as u8).collect();
        let buf = image::ImageBuffer::<image::Rgb<u8>, _>::from_raw(w, h, data).ok_or("film size mismatch")?;
        buf.write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
    };
    result.map_err(|e| format!("PNG encoding failed: {e}"))?;
    Ok(bytes)
}

/// Film to 8-bit display values (tone map, sRGB), RGB, for display-stage post passes.
pub fn to_display_u8(img: &Image, display: DisplaySettings) -> crate::post::ImageU8 {
    let data = img
        .pixels
        .iter()
        .flat_map(|p| p.to_array())
        .map(|v| (srgb_encode(tonemap(v, display)) * 255.0 + 0.5) as u8)
        .collect();
    crate::post::ImageU8 { width: img.width as usize, height: img.height as usize, channels: 3, data }
}

/// Film as a 3-channel float image (and back), for linear-stage post passes.
pub fn to_f32(img: &Image) -> crate::post::ImageF32 {
    crate::post::ImageF32 {
        width: img.width as usize,
        height: img.height as usize,
        channels: 3,
        data: img.pixels.iter().flat_map(|p| p.to_array()).collect(),
    }
}

pub fn from_f32(img: &crate::post::ImageF32) -> Image {
    let c = img.channels;
    let pixels = img
        .data
        .chunks_exact(c)
        .map(|p| if c == 3 { glam::Vec3::new(p[0], p[1], p[2]) } else { glam::Vec3::splat(p[0]) })
        .collect();
    Image { width: img.width as u32, height: img.height as u32, pixels }
}

/// Encodes an 8-bit grey or RGB image as PNG as is.
pub fn encode_png_u8(img: &crate::post::ImageU8) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    let (w, h) = (img.width as u32, img.height as u32);
    let r = if img.channels == 1 {
        image::ImageBuffer::<image::Luma<u8>, _>::from_raw(w, h, img.data.clone())
            .ok_or("size mismatch")?
            .write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
    } else {
        image::ImageBuffer::<image::Rgb<u8>, _>::from_raw(w, h, img.data.clone())
            .ok_or("size mismatch")?
            .write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
    };
    r.map_err(|e| format!("PNG encoding failed: {e}"))?;
    Ok(bytes)
}

/// Reads a PNG as 8-bit grey or RGB (16-bit is reduced to 8). An image with alpha is an
/// error: the passes are defined on 1 or 3 channels, and dropping alpha silently would
/// filter colours that the alpha hides.
pub fn read_png_u8(path: &Path) -> Result<crate::post::ImageU8, String> {
    let img = image::open(path).map_err(|e| format!("cannot read PNG {}: {e}", path.display()))?;
    if img.color().has_alpha() {
        return Err(format!(
            "{}: the image has {} channels ({:?}); the post passes take 1 (grey) or 3 (RGB) channels: flatten or drop the alpha first",
            path.display(),
            img.color().channel_count(),
            img.color()
        ));
    }
    Ok(if img.color().has_color() {
        let c = img.to_rgb8();
        crate::post::ImageU8 { width: c.width() as usize, height: c.height() as usize, channels: 3, data: c.into_raw() }
    } else {
        let g = img.to_luma8();
        crate::post::ImageU8 { width: g.width() as usize, height: g.height() as usize, channels: 1, data: g.into_raw() }
    })
}

/// Encodes film as a single-part scanline EXR with channels R, G, B (linear, ZIP).
pub fn encode_exr(img: &Image, precision: ExrPrecision) -> Result<Vec<u8>, String> {
    use exr::prelude::*;
    let w = img.width as usize;
    let size = (w, img.height as usize);
    let px = |p: Vec2<usize>| img.pixels[p.y() * w + p.x()];
    let mut cursor = Cursor::new(Vec::new());
    let result = match precision {
        ExrPrecision::F32 => {
            let ch = SpecificChannels::rgb(|p: Vec2<usize>| {
                let c = px(p);
                (c.x, c.y, c.z)
            });
            Image::from_encoded_channels(size, Encoding::SMALL_LOSSLESS, ch).write().to_buffered(&mut cursor)
        }
        ExrPrecision::F16 => {
            let ch = SpecificChannels::rgb(|p: Vec2<usize>| {
                let c = px(p);
                (f16::from_f32(c.x), f16::from_f32(c.y), f16::from_f32(c.z))
            });
            Image::from_encoded_channels(size, Encoding::SMALL_LOSSLESS, ch).write().to_buffered(&mut cursor)
        }
    };
    result.map_err(|e| format!("EXR encoding failed: {e}"))?;
    Ok(cursor.into_inner())
}

/// Reads the R, G, B channels of an EXR's first layer as linear f32 film.
pub fn read_exr(path: &Path) -> Result<Image, String> {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| Image::new(res.width() as u32, res.height() as u32),
        |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let w = img.width as usize;
            img.pixels[pos.y() * w + pos.x()] = glam::Vec3::new(r, g, b);
        },
    )
    .map_err(|e| format!("cannot read EXR {}: {e}", path.display()))?;
    Ok(img.layer_data.channel_data.pixels)
}

/// Reads a PNG (8 or 16 bit) as display values in [0, 1] per channel (no decoding of sRGB).
pub fn read_png(path: &Path) -> Result<Image, String> {
    let dynimg = image::open(path).map_err(|e| format!("cannot read PNG {}: {e}", path.display()))?;
    let rgb = dynimg.to_rgb32f();
    let mut img = Image::new(rgb.width(), rgb.height());
    for (i, p) in rgb.pixels().enumerate() {
        img.pixels[i] = glam::Vec3::new(p[0], p[1], p[2]);
    }
    Ok(img)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed and
/// synced, then renamed over the target. The folder is created if missing.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create output folder {}: {e}", dir.display()))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    // A bake killed mid-write (SIGKILL) leaves its temporary file behind; the next writer
    // of the same frame removes such leftovers. Only one process writes a given frame.
    let prefix = format!(".{name}.tmp-");
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    let tmp = dir.join(format!("{prefix}{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot write {}: {e}", path.display())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips() {
        for i in 0..=100 {
            let x = i as f32 / 100.0;
            assert!((srgb_decode(srgb_encode(x)) - x).abs() < 1e-5);
        }
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        assert_eq!(srgb_encode(0.0), 0.0);
    }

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

    #[test]
    fn frame_path_replaces_extension() {
        let p = frame_path("out/a_{frame:03}.png", 4, ImageFormat::Exr);
        assert_eq!(p, PathBuf::from("out/a_004.exr"));
    }
}
