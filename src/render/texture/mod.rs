//! Texture lookup: nearest or bilinear filtering with glTF's wrap modes, sRGB decoding of the
//! colour channels (filtering happens on linear values), and the UV transform of the
//! reference. Texel centres are at (i + ½) / width, as GL samples them.

use std::sync::OnceLock;

use glam::{Vec2, Vec4};

use crate::math::floor_i64;
use crate::model::{ColorSpace, Texels, Texture, TextureFilter, TextureRef, TextureWrap};

/// Texel index `i` wrapped into 0..n.
#[inline]
fn wrap(i: i64, n: u32, mode: TextureWrap) -> usize {
    // Inside the texture every mode agrees; a tiled texture (UVs beyond 0..1) is the common
    // case outside it, and a power-of-two width repeats with a mask instead of a division.
    if (i as u64) < n as u64 {
        return i as usize;
    }
    if mode == TextureWrap::Repeat && n.is_power_of_two() {
        return (i & (n as i64 - 1)) as usize;
    }
    wrap_by_definition(i, n, mode)
}

/// glTF's wrap modes as its specification defines them.
fn wrap_by_definition(i: i64, n: u32, mode: TextureWrap) -> usize {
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

/// One texel of `c` channels starting at value `i`, as linear RGBA, given how to read a colour
/// value and an alpha value (missing channels: grey replicates its one channel into RGB, grey +
/// alpha likewise; alpha defaults to 1).
#[inline(always)]
fn decode(c: usize, i: usize, color: impl Fn(usize) -> f32, alpha: impl Fn(usize) -> f32) -> Vec4 {
    match c {
        1 => {
            let g = color(i);
            Vec4::new(g, g, g, 1.0)
        }
        2 => {
            let g = color(i);
            // The second channel is alpha: linear whatever the colour encoding.
            Vec4::new(g, g, g, alpha(i + 1))
        }
        3 => Vec4::new(color(i), color(i + 1), color(i + 2), 1.0),
        _ => Vec4::new(color(i), color(i + 1), color(i + 2), alpha(i + 3)),
    }
}

/// The texels at flat indices `at` (y * width + x) as linear RGBA. The storage type and the
/// colour space are matched once for all of them, not once per channel.
#[inline]
fn texels<const N: usize>(t: &Texture, at: [usize; N]) -> [Vec4; N] {
    let c = t.channels as usize;
    let srgb = t.color_space == ColorSpace::Srgb;
    match &t.texels {
        Texels::U8(d) => {
            let linear = |k: usize| d[k] as f32 / 255.0;
            if srgb {
                let lut = srgb_lut();
                gather(c, at, |k| lut[d[k] as usize], linear)
            } else {
                gather(c, at, linear, linear)
            }
        }
        Texels::U16(d) => {
            let linear = |k: usize| d[k] as f32 / 65535.0;
            if srgb {
                gather(c, at, |k| crate::math::srgb::decode(linear(k)), linear)
            } else {
                gather(c, at, linear, linear)
            }
        }
        Texels::F32(d) => gather(c, at, |k| d[k], |k| d[k]),
    }
}

/// `decode` of each texel (a loop rather than `array::map`, whose closure was not inlined).
#[inline(always)]
fn gather<const N: usize>(
    c: usize,
    at: [usize; N],
    color: impl Fn(usize) -> f32 + Copy,
    alpha: impl Fn(usize) -> f32 + Copy,
) -> [Vec4; N] {
    let mut out = [Vec4::ZERO; N];
    for k in 0..N {
        out[k] = decode(c, at[k] * c, color, alpha);
    }
    out
}

/// Texel (x, y) as linear RGBA (see `decode` for textures of fewer than 4 channels).
#[inline]
pub fn texel(t: &Texture, x: usize, y: usize) -> Vec4 {
    texels(t, [y * t.width as usize + x])[0]
}

/// The texture at `uv` (no transform).
pub fn sample_texture(t: &Texture, uv: Vec2) -> Vec4 {
    if t.width == 0 || t.height == 0 || !uv.is_finite() {
        return Vec4::ONE;
    }
    // Beyond any texel index, but where the i64 arithmetic below cannot overflow (and where
    // every f32 is an integer, so the floor is exact).
    const FAR: f32 = 1.0e15;
    let x = (uv.x * t.width as f32 - 0.5).clamp(-FAR, FAR);
    let y = (uv.y * t.height as f32 - 0.5).clamp(-FAR, FAR);
    let (w, h) = (t.width, t.height);
    if t.filter == TextureFilter::Nearest {
        let (i, j) = (floor_i64(x + 0.5), floor_i64(y + 0.5));
        return texel(t, wrap(i, w, t.wrap[0]), wrap(j, h, t.wrap[1]));
    }
    let (x0, y0) = (floor_i64(x), floor_i64(y));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let (c0, c1) = (wrap(x0, w, t.wrap[0]), wrap(x0 + 1, w, t.wrap[0]));
    let (r0, r1) = (wrap(y0, h, t.wrap[1]) * w as usize, wrap(y0 + 1, h, t.wrap[1]) * w as usize);
    let [a, b, c, d] = texels(t, [r0 + c0, r0 + c1, r1 + c0, r1 + c1]);
    let top = a * (1.0 - fx) + b * fx;
    let bottom = c * (1.0 - fx) + d * fx;
    top * (1.0 - fy) + bottom * fy
}

/// Starts the loads `sample(r, uv0, uv1)` makes (its two rows of texels): a hint, for lanes
/// that look up textures one after another.
#[inline]
pub fn prefetch(r: &TextureRef, uv0: Vec2, uv1: Vec2) {
    let t = &r.texture;
    // A texture that fits in a core's L2 stays there: the hint would only cost.
    let bytes = match &t.texels {
        Texels::U8(d) => d.len(),
        Texels::U16(d) => 2 * d.len(),
        Texels::F32(d) => 4 * d.len(),
    };
    if bytes < 1 << 19 {
        return;
    }
    let uv = r.transform.apply(if r.tex_coord == 1 { uv1 } else { uv0 });
    if t.width == 0 || t.height == 0 || !uv.is_finite() {
        return;
    }
    const FAR: f32 = 1.0e15;
    let x = (uv.x * t.width as f32 - 0.5).clamp(-FAR, FAR);
    let y = (uv.y * t.height as f32 - 0.5).clamp(-FAR, FAR);
    let (w, h) = (t.width, t.height);
    let c = wrap(floor_i64(x), w, t.wrap[0]);
    for r in [wrap(floor_i64(y), h, t.wrap[1]), wrap(floor_i64(y) + 1, h, t.wrap[1])] {
        let k = (r * w as usize + c) * t.channels as usize;
        match &t.texels {
            Texels::U8(d) => hint(&d[k]),
            Texels::U16(d) => hint(&d[k]),
            Texels::F32(d) => hint(&d[k]),
        }
    }
}

/// Starts loading the cache line that holds `x` (nothing changes but timing).
#[inline(always)]
fn hint<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing and cannot fault (SSE, in every x86-64); `x` is a
    // valid reference anyway.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>((x as *const T).cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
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

    /// The lookup by its definition, one texel and one channel at a time: wrap each texel's
    /// coordinates, decode each channel, interpolate.
    fn by_definition(t: &Texture, uv: Vec2) -> Vec4 {
        let value = |k: usize, colour: bool| -> f32 {
            let srgb = colour && t.color_space == ColorSpace::Srgb;
            match &t.texels {
                Texels::U8(d) => {
                    let v = d[k] as f32 / 255.0;
                    if srgb { crate::math::srgb::decode(v) } else { v }
                }
                Texels::U16(d) => {
                    let v = d[k] as f32 / 65535.0;
                    if srgb { crate::math::srgb::decode(v) } else { v }
                }
                Texels::F32(d) => d[k],
            }
        };
        let at = |i: i64, j: i64| -> Vec4 {
            let c = t.channels as usize;
            let k = (wrap_by_definition(j, t.height, t.wrap[1]) * t.width as usize
                + wrap_by_definition(i, t.width, t.wrap[0]))
                * c;
            match c {
                1 => Vec4::new(value(k, true), value(k, true), value(k, true), 1.0),
                2 => Vec4::new(value(k, true), value(k, true), value(k, true), value(k + 1, false)),
                3 => Vec4::new(value(k, true), value(k + 1, true), value(k + 2, true), 1.0),
                _ => Vec4::new(value(k, true), value(k + 1, true), value(k + 2, true), value(k + 3, false)),
            }
        };
        let x = uv.x * t.width as f32 - 0.5;
        let y = uv.y * t.height as f32 - 0.5;
        if t.filter == TextureFilter::Nearest {
            return at((x + 0.5).floor() as i64, (y + 0.5).floor() as i64);
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (i, j) = (x0 as i64, y0 as i64);
        let top = at(i, j) * (1.0 - fx) + at(i + 1, j) * fx;
        let bottom = at(i, j + 1) * (1.0 - fx) + at(i + 1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    #[test]
    fn lookups_equal_the_definition_bit_for_bit() {
        // Every storage type, channel count, colour space, wrap mode and filter, widths that
        // are and are not powers of two, UVs inside, far outside and on texel centres.
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let wraps = [TextureWrap::Repeat, TextureWrap::Clamp, TextureWrap::Mirror];
        for (w, h) in [(1, 1), (4, 8), (5, 3), (64, 64), (7, 16)] {
            for channels in 1..=4u8 {
                let n = (w * h * channels as u32) as usize;
                let stores = [
                    Texels::U8((0..n).map(|_| next() as u8).collect()),
                    Texels::U16((0..n).map(|_| next() as u16).collect()),
                    Texels::F32((0..n).map(|_| next() as f32 / u32::MAX as f32).collect()),
                ];
                for texels in stores {
                    for color_space in [ColorSpace::Srgb, ColorSpace::Linear] {
                        for filter in [TextureFilter::Bilinear, TextureFilter::Nearest] {
                            for wrap in [[wraps[0], wraps[1]], [wraps[1], wraps[2]], [wraps[2], wraps[0]]] {
                                let t = Texture {
                                    width: w,
                                    height: h,
                                    channels,
                                    texels: texels.clone(),
                                    color_space,
                                    wrap,
                                    filter,
                                };
                                for k in 0..200 {
                                    let s = if k % 3 == 0 { 40.0 } else { 3.0 };
                                    let mut uv = Vec2::new(
                                        (next() as f32 / u32::MAX as f32 - 0.5) * s,
                                        (next() as f32 / u32::MAX as f32 - 0.5) * s,
                                    );
                                    if k % 7 == 0 {
                                        uv = (uv * Vec2::new(w as f32, h as f32)).floor() + Vec2::splat(0.5);
                                        uv /= Vec2::new(w as f32, h as f32);
                                    }
                                    let (a, b) = (sample_texture(&t, uv), by_definition(&t, uv));
                                    assert_eq!(a.to_array().map(f32::to_bits), b.to_array().map(f32::to_bits), "{uv}");
                                }
                            }
                        }
                    }
                }
            }
        }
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
