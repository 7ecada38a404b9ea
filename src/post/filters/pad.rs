//! Padding with REFLECT_101: a channel as a padded plane, and the 8-bit bilateral's banded
//! f32 planes laid out against the L1 cache's set period.

use std::mem::MaybeUninit;

use super::super::{ImageU8, reflect101};

/// Channel `k` of an interleaved image as a plane padded by `r` on every side with
/// REFLECT_101 (rows in parallel; the border pixels copied from the row's own inside).
pub(super) fn pad_plane<T: Copy + Default + Send + Sync>(
    src: &[T],
    w: usize,
    h: usize,
    c: usize,
    k: usize,
    r: usize,
) -> Vec<T> {
    let pw = w + 2 * r;
    let n = pw * (h + 2 * r);
    // Written without zeroing first (see `crate::par`): each row's every element once.
    let fill_row = |_: &mut (), yy: usize, row: &mut [MaybeUninit<T>]| {
        let srow = &src[reflect101(yy as isize - r as isize, h) * w * c..][..w * c];
        if c == 1 {
            for (d, &v) in row[r..r + w].iter_mut().zip(srow) {
                d.write(v);
            }
        } else {
            for (d, px) in row[r..r + w].iter_mut().zip(srow.chunks_exact(c)) {
                d.write(px[k]);
            }
        }
        for x in 0..r {
            row[x].write(srow[reflect101(x as isize - r as isize, w) * c + k]);
            row[r + w + x].write(srow[reflect101((w + x) as isize, w) * c + k]);
        }
    };
    // SAFETY: `fill_row` writes all of its row: r + w + r elements.
    unsafe { crate::par::fill(n, pw, || (), fill_row) }
}

/// A band of an 8-bit image's rows, its channels as f32 planes, padded by r
/// with REFLECT_101, in one buffer laid out against the L1 cache's 4 KB set period: the
/// rows of a window and the planes fall in different cache sets (a plain pitch of w + 2r
/// floats put a 2048-wide window's 27 row segments in about 6 of the 64 sets).
#[cfg(target_arch = "x86_64")]
pub(super) struct ScaledPlanes {
    pub data: Vec<f32>,
    /// Floats per padded row.
    pub pitch: usize,
    /// Floats from one plane's start to the next.
    pub stride: usize,
}

#[cfg(target_arch = "x86_64")]
impl ScaledPlanes {
    const SET_PERIOD: usize = 1024; // floats: 4 KB
    const LINE: usize = 16; // floats: 64 B

    /// (pitch, stride) for bands of up to `band` rows of width w.
    pub fn layout(w: usize, band: usize, r: usize) -> (usize, usize) {
        let period_lines = Self::SET_PERIOD / Self::LINE;
        // A pitch of L lines modulo the period puts the 2r + 1 rows of a window L sets
        // apart; L = 3..: a block's row segment spans 2 or 3 lines.
        let spread = (period_lines / (2 * r + 1)).max(3);
        let mut pitch = (w + 2 * r).next_multiple_of(Self::LINE);
        while !(3..=spread).contains(&(pitch / Self::LINE % period_lines)) {
            pitch += Self::LINE;
        }
        // Planes a third of the period apart.
        let mut stride = ((band + 2 * r) * pitch).next_multiple_of(Self::LINE);
        while stride / Self::LINE % period_lines != period_lines / 3 {
            stride += Self::LINE;
        }
        (pitch, stride)
    }

    /// Pads source rows y0 - r .. y0 + rows + r (reflected at the image's edges) into the
    /// buffer: padded row j of the band is source row y0 + j - r.
    #[inline(always)]
    pub fn fill(&mut self, src: &ImageU8, y0: usize, rows: usize, r: usize) {
        let (w, h, c) = (src.width, src.height, src.channels);
        let (pitch, stride) = (self.pitch, self.stride);
        assert!((rows + 2 * r) * pitch <= stride && pitch >= w + 2 * r);
        // Sized (zeros in the gaps after rows and planes, which no load reads) once per buffer.
        self.data.resize(stride * c, 0.0);
        for k in 0..c {
            let plane = &mut self.data[k * stride..][..(rows + 2 * r) * pitch];
            for (j, row) in plane.chunks_exact_mut(pitch).enumerate() {
                let sy = reflect101((y0 + j) as isize - r as isize, h);
                let srow = &src.data[sy * w * c..][..w * c];
                for x in 0..r {
                    row[x] = srow[reflect101(x as isize - r as isize, w) * c + k] as f32;
                    row[r + w + x] = srow[reflect101((w + x) as isize, w) * c + k] as f32;
                }
                // Constant strides, so that the loops vectorise.
                let inside = &mut row[r..r + w];
                if c == 1 {
                    for (d, &v) in inside.iter_mut().zip(srow) {
                        *d = v as f32;
                    }
                } else {
                    for (d, px) in inside.iter_mut().zip(srow.chunks_exact(3)) {
                        *d = px[k] as f32;
                    }
                }
            }
        }
    }

    /// `fill` compiled for AVX-512 (the only caller runs there).
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl")]
    pub fn fill_avx512(&mut self, src: &ImageU8, y0: usize, rows: usize, r: usize) {
        self.fill(src, y0, rows, r)
    }

    pub fn plane(&self, k: usize) -> &[f32] {
        &self.data[k * self.stride..][..self.stride]
    }
}
