//! Texture lookup: bilinear filtering of a linear RGB texture with glTF's wrap modes.

use glam::{Vec2, Vec3};

use crate::model::{Texture, TextureWrap};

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

/// The texture at `uv` (texel centres at (i + ½) / width, as GL samples).
pub fn sample(t: &Texture, uv: Vec2) -> Vec3 {
    if t.width == 0 || t.height == 0 || !uv.is_finite() {
        return Vec3::ONE;
    }
    let x = uv.x * t.width as f32 - 0.5;
    let y = uv.y * t.height as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let at = |i: i64, j: i64| t.texels[wrap(j, t.height, t.wrap[1]) * t.width as usize + wrap(i, t.width, t.wrap[0])];
    let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
    let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_and_wrap() {
        let t = Texture {
            width: 2,
            height: 1,
            texels: vec![Vec3::ZERO, Vec3::ONE],
            wrap: [TextureWrap::Clamp, TextureWrap::Clamp],
        };
        assert_eq!(sample(&t, Vec2::new(0.25, 0.5)), Vec3::ZERO);
        assert_eq!(sample(&t, Vec2::new(0.5, 0.5)), Vec3::splat(0.5));
        assert_eq!(sample(&t, Vec2::new(2.0, 0.5)), Vec3::ONE);
        let r = Texture { wrap: [TextureWrap::Repeat; 2], ..t.clone() };
        assert_eq!(sample(&r, Vec2::new(1.25, 0.5)), Vec3::ZERO);
        assert_eq!(wrap(-1, 4, TextureWrap::Mirror), 0);
        assert_eq!(wrap(4, 4, TextureWrap::Mirror), 3);
    }
}
