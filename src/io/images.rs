//! Image files a scene names: textures (PNG, JPEG; 8 or 16 bits, 1 to 4 channels, kept as
//! stored and decoded at lookup) and environment maps (lat-long OpenEXR or Radiance `.hdr`,
//! linear RGB radiance).

use std::path::{Path, PathBuf};

use crate::model::{ColorSpace, EnvMap, Texels, Texture, TextureFilter, TextureWrap};

#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("cannot read image {}: {source}", path.display())]
    Decode { path: PathBuf, source: image::ImageError },
    #[error("cannot read OpenEXR {}: {source}", path.display())]
    Exr { path: PathBuf, source: exr::error::Error },
    #[error("{}: {what}", path.display())]
    Invalid { path: PathBuf, what: String },
}

/// Any image the `image` crate reads, by its content (not its extension).
fn decode(path: &Path) -> Result<image::DynamicImage, ImageError> {
    let io = |e| ImageError::Decode { path: path.into(), source: image::ImageError::IoError(e) };
    image::ImageReader::open(path)
        .map_err(io)?
        .with_guessed_format()
        .map_err(io)?
        .decode()
        .map_err(|source| ImageError::Decode { path: path.into(), source })
}

/// A texture from a PNG or JPEG file; `srgb` says how its colour channels are encoded.
pub fn load_texture(path: &Path, srgb: bool) -> Result<Texture, ImageError> {
    texture_of(decode(path)?, srgb)
}

/// A texture a USD layer names: a file (relative paths from the layer's folder) or, as
/// `package.usdz[inner/path.png]`, an entry of a `.usdz` package.
pub fn load_texture_asset(layer: &Path, asset: &str, srgb: bool) -> Result<Texture, ImageError> {
    let dir = layer.parent().unwrap_or(Path::new("."));
    if let Some((pkg, inner)) = asset.strip_suffix(']').and_then(|a| a.split_once('[')) {
        let pkg = dir.join(pkg);
        let invalid = |what: String| ImageError::Invalid { path: pkg.clone(), what };
        let file = std::fs::File::open(&pkg).map_err(|e| invalid(e.to_string()))?;
        let mut zip = zip::ZipArchive::new(file).map_err(|e| invalid(e.to_string()))?;
        let mut entry = zip.by_name(inner).map_err(|e| invalid(format!("{inner}: {e}")))?;
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut entry, &mut bytes).map_err(|e| invalid(e.to_string()))?;
        let img =
            image::load_from_memory(&bytes).map_err(|source| ImageError::Decode { path: pkg.join(inner), source })?;
        return texture_of(img, srgb);
    }
    load_texture(&dir.join(asset), srgb)
}

fn texture_of(img: image::DynamicImage, srgb: bool) -> Result<Texture, ImageError> {
    let (width, height) = (img.width(), img.height());
    use image::DynamicImage as D;
    let (channels, texels) = match img {
        D::ImageLuma8(b) => (1, Texels::U8(b.into_raw())),
        D::ImageLumaA8(b) => (2, Texels::U8(b.into_raw())),
        D::ImageRgb8(b) => (3, Texels::U8(b.into_raw())),
        D::ImageRgba8(b) => (4, Texels::U8(b.into_raw())),
        D::ImageLuma16(b) => (1, Texels::U16(b.into_raw())),
        D::ImageLumaA16(b) => (2, Texels::U16(b.into_raw())),
        D::ImageRgb16(b) => (3, Texels::U16(b.into_raw())),
        D::ImageRgba16(b) => (4, Texels::U16(b.into_raw())),
        other => (4, Texels::F32(other.into_rgba32f().into_raw())),
    };
    let float = matches!(texels, Texels::F32(_));
    Ok(Texture {
        width,
        height,
        channels,
        texels,
        color_space: if srgb && !float { ColorSpace::Srgb } else { ColorSpace::Linear },
        wrap: [TextureWrap::Repeat; 2],
        filter: TextureFilter::Bilinear,
    })
}

/// A lat-long environment map: RGB radiance from an OpenEXR (`.exr`) or Radiance (`.hdr`).
pub fn load_envmap(path: &Path) -> Result<EnvMap, ImageError> {
    let invalid = |what: String| ImageError::Invalid { path: path.into(), what };
    let is_exr = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let (width, height, texels) = if is_exr {
        use exr::prelude::*;
        let img = read()
            .no_deep_data()
            .largest_resolution_level()
            .rgb_channels(
                |res, _| (res.width(), vec![0f32; res.width() * res.height() * 3]),
                |(w, px), pos, (r, g, b): (f32, f32, f32)| {
                    let k = 3 * (pos.y() * *w + pos.x());
                    px[k..k + 3].copy_from_slice(&[r, g, b]);
                },
            )
            .first_valid_layer()
            .all_attributes()
            .from_file(path)
            .map_err(|e| match e {
                exr::error::Error::Invalid(_) | exr::error::Error::NotSupported(_) => {
                    invalid(format!("an environment map needs R, G and B channels ({e})"))
                }
                source => ImageError::Exr { path: path.into(), source },
            })?;
        let size = img.layer_data.size;
        (size.width() as u32, size.height() as u32, img.layer_data.channel_data.pixels.1)
    } else {
        let img = decode(path)?;
        if !img.color().has_color() {
            return Err(invalid("an environment map must be RGB, not grey".into()));
        }
        let rgb = img.into_rgb32f();
        (rgb.width(), rgb.height(), rgb.into_raw())
    };
    if width < 1 || height < 2 {
        return Err(invalid(format!("an environment map needs at least 1 x 2 pixels, found {width} x {height}")));
    }
    if texels.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(invalid("the environment map has negative or non-finite values".into()));
    }
    Ok(EnvMap { width, height, texels })
}
