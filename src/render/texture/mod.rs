//! Texture lookup: nearest or bilinear filtering with glTF's wrap modes, sRGB decoding of the
//! colour channels (filtering happens on linear values), and the UV transform of the
//! reference. Texel centres are at (i + ½) / width, as GL samples them.

use std::sync::OnceLock;

use glam::{Vec2, Vec4};

use crate::model::{ColorSpace, Texels, Texture, TextureFilter, TextureRef, TextureWrap};

fn wrap(i: i64, n: u32, mode: TextureWrap) -> usize {
    let n = n as i64;
    (match mode {
        TextureWrap::Repeat => i.rem_euclid(n),
        TextureWrap::Clamp => i.clamp(0, n - 1),
        TextureWrap::Mirror => {
            let m = i.rem_euclid(2 * n);
            if m < n { m } else { 2 * n - 1 - m }
        }
    }) as usize
}

/// The sRGB decode of every 8-bit value.
fn srgb_lut() -> &'static [f32; 256] {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| crate::math::srgb::decode(i as f32 / 255.0)))
}

/// Texel (x, y) as linear RGBA (missing channels: grey replicates its one channel into RGB,
/// grey + alpha likewise; alpha defaults to 1).
#[inline]
pub fn texel(t: &Texture, x: usize, y: usize) -> Vec4 {
    let c = t.channels as usize;
    let i = (y * t.width as usize + x) * c;
    let srgb = t.color_space == ColorSpace::Srgb;
    let raw = |k: usize| -> (f32, bool) {
        match &t.texels {
            Texels::U8(d) => {
                let v = d[i + k];
                (if srgb && k < 3 { srgb_lut()[v as usize] } else { v as f32 / 255.0 }, true)
            }
            Texels::U16(d) => {
                let v = d[i + k] as f32 / 65535.0;
                (if srgb && k < 3 { crate::math::srgb::decode(v) } else { v }, true)
            }
            Texels::F32(d) => (d[i + k], true),
        }
    };
    match c {
        1 => {
            let g = raw(0).0;
            Vec4::new(g, g, g, 1.0)
        }
        2 => {
            let g = raw(0).0;
            // The second channel is alpha: linear whatever the colour encoding.
            let a = match &t.texels {
                Texels::U8(d) => d[i + 1] as f32 / 255.0,
                Texels::U16(d) => d[i + 1] as f32 / 65535.0,
                Texels::F32(d) => d[i + 1],
            };
            Vec4::new(g, g, g, a)
        }
        3 => Vec4::new(raw(0).0, raw(1).0, raw(2).0, 1.0),
        _ => {
            let a = match &t.texels {
                Texels::U8(d) => d[i + 3] as f32 / 255.0,
                Texels::U16(d) => d[i + 3] as f32 / 65535.0,
                Texels::F32(d) => d[i + 3],
            };
            Vec4::new(raw(0).0, raw(1).0, raw(2).0, a)
        }
    }
}

/// The texture at `uv` (no transform).
pub fn sample_texture(t: &Texture, uv: Vec2) -> Vec4 {
    if t.width == 0 || t.height == 0 || !uv.is_finite() {
        return Vec4::ONE;
    }
    let x = uv.x * t.width as f32 - 0.5;
    let y = uv.y * t.height as f32 - 0.5;
    if t.filter == TextureFilter::Nearest {
        let (i, j) = ((x + 0.5).floor() as i64, (y + 0.5).floor() as i64);
        return texel(t, wrap(i, t.width, t.wrap[0]), wrap(j, t.height, t.wrap[1]));
    }
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let at = |i: i64, j: i64| texel(t, wrap(i, t.width, t.wrap[0]), wrap(j, t.height, t.wrap[1]));
    let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
    let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// A material's texture at a point with texture coordinates `uv0` and `uv1`.
#[inline]
pub fn sample(r: &TextureRef, uv0: Vec2, uv1: Vec2) -> Vec4 {
    let uv = if r.tex_coord == 1 { uv1 } else { uv0 };
    sample_texture(&r.texture, r.transform.apply(uv))
}

/// The mean texel (linear RGBA), for light powers.
pub fn mean(t: &Texture) -> Vec4 {
    let n = t.width as usize * t.height as usize;
    if n == 0 {
        return Vec4::ONE;
    }
    let mut sum = glam::DVec4::ZERO;
    for y in 0..t.height as usize {
        for x in 0..t.width as usize {
            sum += texel(t, x, y).as_dvec4();
        }
    }
    (sum / n as f64).as_vec4()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::UvTransform;

    fn tex(texels: Vec<f32>, w: u32, wrap: TextureWrap) -> Texture {
        Texture {
            width: w,
            height: 1,
            channels: 1,
            texels: Texels::F32(texels),
            color_space: ColorSpace::Linear,
            wrap: [wrap; 2],
            filter: TextureFilter::Bilinear,
        }
    }

    #[test]
    fn bilinear_and_wrap() {
        let t = tex(vec![0.0, 1.0], 2, TextureWrap::Clamp);
        assert_eq!(sample_texture(&t, Vec2::new(0.25, 0.5)).x, 0.0);
        assert_eq!(sample_texture(&t, Vec2::new(0.5, 0.5)).x, 0.5);
        assert_eq!(sample_texture(&t, Vec2::new(2.0, 0.5)).x, 1.0);
        let r = tex(vec![0.0, 1.0], 2, TextureWrap::Repeat);
        assert_eq!(sample_texture(&r, Vec2::new(1.25, 0.5)).x, 0.0);
        assert_eq!(wrap(-1, 4, TextureWrap::Mirror), 0);
        assert_eq!(wrap(4, 4, TextureWrap::Mirror), 3);
    }

    #[test]
    fn srgb_colour_linear_alpha() {
        let t = Texture {
            width: 1,
            height: 1,
            channels: 4,
            texels: Texels::U8(vec![188, 188, 188, 128]),
            color_space: ColorSpace::Srgb,
            wrap: [TextureWrap::Repeat; 2],
            filter: TextureFilter::Nearest,
        };
        let v = texel(&t, 0, 0);
        assert!((v.x - 0.5).abs() < 0.005 && (v.w - 128.0 / 255.0).abs() < 1e-6, "{v}");
    }

    #[test]
    fn uv_transform_scales_rotates_then_offsets() {
        let t =
            UvTransform { offset: Vec2::new(0.5, 0.0), rotation: std::f32::consts::FRAC_PI_2, scale: Vec2::splat(2.0) };
        // (1, 0) scaled to (2, 0), turned a quarter (v down: u' = sin r v + cos r u, v' = -sin r u)
        // to (0, -2), offset to (0.5, -2).
        let p = t.apply(Vec2::new(1.0, 0.0));
        assert!((p - Vec2::new(0.5, -2.0)).length() < 1e-5, "{p}");
    }
}
