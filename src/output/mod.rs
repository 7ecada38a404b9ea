//! The `output` stage: linear film in, files out. Owns tone mapping (PNG only), sRGB
//! encoding, the PNG and EXR encoders, path patterns, and atomic writes (a frame is
//! written to a temporary file beside its target and renamed into place, so an
//! interrupted bake never leaves a truncated frame under the final name).

pub mod cameras;
pub mod geometry;
pub mod pattern;
pub(crate) mod transforms;

use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use crate::math::srgb;
use crate::model::{ExrPrecision, ImageFormat};
use crate::post::display::{DisplaySettings, tonemap};
use crate::render::film::Image;
pub use pattern::PatternError;

/// The file a frame is written to for one format: the pattern expanded, with the extension
/// replaced by the format's.
pub fn frame_path(pattern: &str, frame: i64, format: ImageFormat) -> PathBuf {
    let expanded = pattern::expand(pattern, frame).unwrap_or_else(|_| pattern.to_string());
    let mut p = PathBuf::from(expanded);
    p.set_extension(format.extension());
    p
}

/// What went wrong writing or reading an image or file.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("cannot create output folder {}: {source}", path.display())]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("PNG encoding failed: {0}")]
    EncodePng(#[source] image::ImageError),
    #[error("EXR encoding failed: {0}")]
    EncodeExr(#[source] exr::error::Error),
    #[error("cannot read PNG {}: {source}", path.display())]
    ReadPng {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("cannot read EXR {}: {source}", path.display())]
    ReadExr {
        path: PathBuf,
        #[source]
        source: exr::error::Error,
    },
    #[error(
        "{}: the image has {channels} channels ({layout}); the post passes take 1 (grey) or 3 (RGB) channels: flatten or drop the alpha first",
        path.display()
    )]
    Alpha { path: PathBuf, channels: u8, layout: String },
    #[error("image buffer of {got} values for {width}x{height}")]
    Size { width: u32, height: u32, got: usize },
    #[error(transparent)]
    Pattern(#[from] PatternError),
}

/// Encodes film as an sRGB PNG (8 or 16 bits per channel).
pub fn encode_png(img: &Image, depth: u32, display: DisplaySettings) -> Result<Vec<u8>, OutputError> {
    encode_png_image(&png_image(img, depth, display)?)
}

/// Film as the image a PNG stores: tone-mapped, sRGB-encoded values of 8 or 16 bits,
/// computed in parallel (the part of `encode_png` that is not the serial compression, so a
/// bake can compress and write on another thread what it made here).
pub fn png_image(img: &Image, depth: u32, display: DisplaySettings) -> Result<image::DynamicImage, OutputError> {
    let (w, h) = (img.width, img.height);
    let to_display = |v: f32| srgb::encode(tonemap(v, display));
    let size = |got: usize| OutputError::Size { width: w, height: h, got };
    Ok(if depth == 16 {
        let data: Vec<u16> = display_values(img, |v| (to_display(v) * 65535.0 + 0.5) as u16);
        let got = data.len();
        image::DynamicImage::ImageRgb16(image::ImageBuffer::from_raw(w, h, data).ok_or(size(got))?)
    } else {
        let data: Vec<u8> = display_values(img, |v| (to_display(v) * 255.0 + 0.5) as u8);
        let got = data.len();
        image::DynamicImage::ImageRgb8(image::ImageBuffer::from_raw(w, h, data).ok_or(size(got))?)
    })
}

/// The film's channel values through `f`, in order, computed in parallel: the tone map and the
/// sRGB curve (a `powf`) per value are most of a PNG's encoding, which would run on one thread
/// while the other cores idle.
fn display_values<T: Send>(img: &Image, f: impl Fn(f32) -> T + Sync) -> Vec<T> {
    use rayon::prelude::*;
    img.pixels.par_chunks(4096).flat_map_iter(|c| c.iter().flat_map(|p| p.to_array()).map(&f)).collect()
}

/// An 8-bit grey or RGB image as the image a PNG stores, as is.
pub fn png_image_u8(img: &crate::post::ImageU8) -> Result<image::DynamicImage, OutputError> {
    let (w, h) = (img.width as u32, img.height as u32);
    let size = OutputError::Size { width: w, height: h, got: img.data.len() };
    Ok(if img.channels == 1 {
        image::DynamicImage::ImageLuma8(image::ImageBuffer::from_raw(w, h, img.data.clone()).ok_or(size)?)
    } else {
        image::DynamicImage::ImageRgb8(image::ImageBuffer::from_raw(w, h, img.data.clone()).ok_or(size)?)
    })
}

/// Encodes an 8-bit grey or RGB image as PNG as is.
pub fn encode_png_u8(img: &crate::post::ImageU8) -> Result<Vec<u8>, OutputError> {
    encode_png_image(&png_image_u8(img)?)
}

/// Compresses an image into PNG bytes (one thread: the `png` crate's encoder is serial).
pub fn encode_png_image(img: &image::DynamicImage) -> Result<Vec<u8>, OutputError> {
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png).map_err(OutputError::EncodePng)?;
    Ok(bytes)
}

/// Reads a PNG as 8-bit grey or RGB (16-bit is reduced to 8). An image with alpha is an
/// error: the passes are defined on 1 or 3 channels, and dropping alpha silently would
/// filter colours that the alpha hides.
pub fn read_png_u8(path: &Path) -> Result<crate::post::ImageU8, OutputError> {
    let img = image::open(path).map_err(|source| OutputError::ReadPng { path: path.to_path_buf(), source })?;
    if img.color().has_alpha() {
        return Err(OutputError::Alpha {
            path: path.to_path_buf(),
            channels: img.color().channel_count(),
            layout: format!("{:?}", img.color()),
        });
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
pub fn encode_exr(img: &Image, precision: ExrPrecision) -> Result<Vec<u8>, OutputError> {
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
    result.map_err(OutputError::EncodeExr)?;
    Ok(cursor.into_inner())
}

/// An EXR with R, G, B (at `precision`) and the AOV layers' channels beside them (always
/// f32: object and material IDs must stay exact integers), names as docs/aovs.md lists.
pub fn encode_exr_layers(
    img: &Image,
    layers: &[crate::render::film::Layer],
    precision: ExrPrecision,
) -> Result<Vec<u8>, OutputError> {
    use exr::prelude::*;
    if layers.is_empty() {
        return encode_exr(img, precision);
    }
    let rgb = |k: usize| -> FlatSamples {
        let v = img.pixels.iter().map(|p| p[k]);
        match precision {
            ExrPrecision::F32 => FlatSamples::F32(v.collect()),
            ExrPrecision::F16 => FlatSamples::F16(v.map(f16::from_f32).collect()),
        }
    };
    let mut list: Vec<AnyChannel<FlatSamples>> =
        vec![AnyChannel::new("R", rgb(0)), AnyChannel::new("G", rgb(1)), AnyChannel::new("B", rgb(2))];
    for l in layers {
        for (name, v) in &l.channels {
            list.push(AnyChannel::new(*name, FlatSamples::F32(v.clone())));
        }
    }
    let size = (img.width as usize, img.height as usize);
    let layer = Layer::new(size, LayerAttributes::default(), Encoding::SMALL_LOSSLESS, AnyChannels::sort(list.into()));
    let mut cursor = Cursor::new(Vec::new());
    exr::image::Image::from_layer(layer).write().to_buffered(&mut cursor).map_err(OutputError::EncodeExr)?;
    Ok(cursor.into_inner())
}

/// Reads the R, G, B channels of an EXR's first layer as linear f32 film.
pub fn read_exr(path: &Path) -> Result<Image, OutputError> {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| Image::new(res.width() as u32, res.height() as u32),
        |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let w = img.width as usize;
            img.pixels[pos.y() * w + pos.x()] = glam::Vec3::new(r, g, b);
        },
    )
    .map_err(|source| OutputError::ReadExr { path: path.to_path_buf(), source })?;
    Ok(img.layer_data.channel_data.pixels)
}

/// Named channels of an image, each row-major (row 0 at the top).
pub type Channels = Vec<(String, Vec<f32>)>;

/// Reads every channel of an EXR's first layer, by name, as f32, and the layer's size.
pub fn read_exr_channels(path: &Path) -> Result<(u32, u32, Channels), OutputError> {
    let img = exr::prelude::read_first_flat_layer_from_file(path)
        .map_err(|source| OutputError::ReadExr { path: path.to_path_buf(), source })?;
    let layer = &img.layer_data;
    let (w, h) = (layer.size.width() as u32, layer.size.height() as u32);
    let channels =
        layer.channel_data.list.iter().map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect())).collect();
    Ok((w, h, channels))
}

/// Reads a PNG (8 or 16 bit) as display values in [0, 1] per channel (no decoding of sRGB).
pub fn read_png(path: &Path) -> Result<Image, OutputError> {
    let dynimg = image::open(path).map_err(|source| OutputError::ReadPng { path: path.to_path_buf(), source })?;
    let rgb = dynimg.to_rgb32f();
    let mut img = Image::new(rgb.width(), rgb.height());
    for (i, p) in rgb.pixels().enumerate() {
        img.pixels[i] = glam::Vec3::new(p[0], p[1], p[2]);
    }
    Ok(img)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed and
/// synced, renamed over the target, then the folder synced so the rename itself survives a
/// power cut. The folder is created if missing.
///
/// The temporary file's name is the target's, predictably: `.NAME.tmp`. A bake killed
/// mid-write (SIGKILL) leaves it behind, and the next writer of the same frame truncates and
/// reuses it, so no write has to list the folder (which made frame n of a sequence cost O(n):
/// 300 tiny frames took 0.21 s, 3,000 took 5.2 s). Only one process writes a given frame
/// (shards are disjoint).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|source| OutputError::CreateDir { path: dir.to_path_buf(), source })?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp"));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        sync_dir(dir)
    };
    write().map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        OutputError::Write { path: path.to_path_buf(), source }
    })
}

/// Makes a folder's entries (a rename into it) durable.
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    std::fs::File::open(dir)?.sync_all()?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_path_replaces_extension() {
        let p = frame_path("out/a_{frame:03}.png", 4, ImageFormat::Exr);
        assert_eq!(p, PathBuf::from("out/a_004.exr"));
    }
}
