//! Drawing analysis results onto images: corner marks and edge colouring.

use super::ImageF32;
use crate::model::post::Mark;

/// Draws a mark of half-size `size` pixels in `color` at each [x, y] (3-channel image).
pub fn draw_marks(img: &mut ImageF32, points: &[[usize; 2]], mark: Mark, size: usize, color: [f32; 3]) {
    let (w, h) = (img.width as isize, img.height as isize);
    let mut put = |x: isize, y: isize| {
        if x >= 0 && y >= 0 && x < w && y < h {
            let (i, n) = ((y * w + x) as usize * img.channels, img.channels.min(3));
            img.data[i..i + n].copy_from_slice(&color[..n]);
        }
    };
    let s = size as isize;
    for &[x, y] in points {
        let (x, y) = (x as isize, y as isize);
        match mark {
            Mark::Cross => {
                for d in -s..=s {
                    put(x + d, y);
                    put(x, y + d);
                }
            }
            Mark::Circle => {
                // Midpoint circle.
                let (mut dx, mut dy, mut err) = (s, 0isize, 1 - s);
                while dx >= dy {
                    for (a, b) in
                        [(dx, dy), (dy, dx), (-dy, dx), (-dx, dy), (-dx, -dy), (-dy, -dx), (dy, -dx), (dx, -dy)]
                    {
                        put(x + a, y + b);
                    }
                    dy += 1;
                    if err < 0 {
                        err += 2 * dy + 1;
                    } else {
                        dx -= 1;
                        err += 2 * (dy - dx) + 1;
                    }
                }
            }
        }
    }
}

/// Paints `color` where `mask` (one value per pixel) is non-zero.
pub fn paint_mask(img: &mut ImageF32, mask: &[u8], color: [f32; 3]) {
    for (p, &m) in mask.iter().enumerate() {
        if m != 0 {
            let (i, n) = (p * img.channels, img.channels.min(3));
            img.data[i..i + n].copy_from_slice(&color[..n]);
        }
    }
}
