//! Four 2D Sobol numbers at once (a path vertex's three, and the camera's with the first
//! vertex's): the shuffled indices from the pool (`pool.rs`), then the second Sobol dimension
//! in four AVX2 lanes and the eight Owen scrambles and bit reversals in eight; and one
//! dimension of eight samples at once (`dimension_x8`, `pool_dimension_x8` with its indices
//! gathered from the pool: a vertex of eight samples, the pixel's table of first numbers). Integer
//! arithmetic only, so the result is bit-identical to the scalar path (a test checks), and
//! frames do not depend on the CPU. Each number costs a permutation, two scrambles and two
//! bit reversals, which x86 has no instruction for: eight at a time in lanes.

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

/// `[next_2d(); 4]` of a Sobol sampler whose next four dimensions have the shuffled sample
/// indices `j` (two per word, the first in the low half) and the Owen seeds `h0..h3` (x in the
/// low half, y in the high; see `Sampler::seeds`): a path vertex's three numbers, and the
/// camera's before the first vertex's (the fourth pair of lanes is free otherwise). Scalars,
/// not arrays: they come in registers, where arrays went through the stack and their 32-bit
/// stores stalled the vector loads that read them back (store forwarding fails from narrow
/// stores to a wide load: a quarter of this function's time).
///
/// # Safety
/// The CPU must have AVX2 (the caller checks `crate::simd::level()`).
#[target_feature(enable = "avx2")]
pub unsafe fn four_pairs(j01: u64, j23: u64, h0: u64, h1: u64, h2: u64, h3: u64) -> [(f32, f32); 4] {
    let j = _mm_set_epi64x(j23 as i64, j01 as i64);
    // x: the permuted index itself (van der Corput, reversed domain); y: its second Sobol
    // dimension. Lanes: x0 y0 x1 y1 x2 y2 x3 y3.
    let y = sobol_dim1_reversed_x4(j);
    let v = _mm256_set_m128i(_mm_unpackhi_epi32(j, y), _mm_unpacklo_epi32(j, y));
    let seeds = _mm256_set_epi64x(h3 as i64, h2 as i64, h1 as i64, h0 as i64);
    let r = reverse_bits_x8(owen_core_x8(v, seeds));
    let f = _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_srli_epi32(r, 8)), _mm256_set1_ps(1.0 / 16_777_216.0));
    let mut out = [0f32; 8];
    // SAFETY: `out` holds the 8 f32s an unaligned 256-bit store writes.
    unsafe { _mm256_storeu_ps(out.as_mut_ptr(), f) };
    [(out[0], out[1]), (out[2], out[3]), (out[4], out[5]), (out[6], out[7])]
}

/// `next_2d()` of eight samples in one dimension: the samples' shuffled indices `j` and the
/// dimension's Owen seeds of x and y; the numbers x in `out[..8]`, y in `out[8..]`.
///
/// # Safety
/// The CPU must have AVX2 (the caller checks `crate::simd::level()`).
#[target_feature(enable = "avx2")]
pub unsafe fn dimension_x8(j: &[u32; 8], sx: u32, sy: u32, out: &mut [f32; 16]) {
    // SAFETY: `j` is 8 u32s, the 32 bytes an unaligned 256-bit load reads.
    dimension_x8_v(unsafe { _mm256_loadu_si256(j.as_ptr() as *const __m256i) }, sx, sy, out)
}

/// `dimension_x8` of the eight indices `place | A[B[i]]`, i = first..first + 8, of the pool
/// shuffle at offsets (a, b) (`pool::element`): B's eight entries by one load, A's by a
/// gather, in place of two dependent scalar loads with their bounds checks per index (Intel
/// CPUs with the Downfall microcode gather more slowly; chosen on an AMD Zen 3).
///
/// # Safety
/// The CPU must have AVX2; `b + first + 8 <= pool.len()`, and every entry of B plus `a` is
/// below `pool.len() - 1` (the gather reads the two bytes after an entry too: a pool ends in
/// one spare entry, `pool::of`).
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn pool_dimension_x8(
    pool: &[u16],
    (a, b): (u32, u32),
    first: u32,
    place: u32,
    sx: u32,
    sy: u32,
    out: &mut [f32; 16],
) {
    debug_assert!((b + first + 8) as usize <= pool.len());
    // SAFETY: the caller guarantees b + first + 8 <= pool.len(): the 16 bytes read are in it.
    let bi = unsafe { _mm_loadu_si128(pool.as_ptr().add((b + first) as usize) as *const __m128i) };
    let idx = _mm256_add_epi32(_mm256_cvtepu16_epi32(bi), _mm256_set1_epi32(a as i32));
    // SAFETY: each lane reads 4 bytes at entry a + B[i] < pool.len() - 1 (the caller's
    // guarantee): that entry and the next, both in the pool.
    let g = unsafe { _mm256_i32gather_epi32::<2>(pool.as_ptr() as *const i32, idx) };
    let j = _mm256_or_si256(_mm256_and_si256(g, _mm256_set1_epi32(0xFFFF)), _mm256_set1_epi32(place as i32));
    dimension_x8_v(j, sx, sy, out)
}

#[target_feature(enable = "avx2")]
#[inline]
fn dimension_x8_v(v: __m256i, sx: u32, sy: u32, out: &mut [f32; 16]) {
    let y = _mm256_set_m128i(
        sobol_dim1_reversed_x4(_mm256_extracti128_si256::<1>(v)),
        sobol_dim1_reversed_x4(_mm256_castsi256_si128(v)),
    );
    let unit =
        |r: __m256i| _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_srli_epi32(r, 8)), _mm256_set1_ps(1.0 / 16_777_216.0));
    let x = unit(reverse_bits_x8(owen_core_x8(v, _mm256_set1_epi32(sx as i32))));
    let y = unit(reverse_bits_x8(owen_core_x8(y, _mm256_set1_epi32(sy as i32))));
    // SAFETY: `out` holds 16 f32s: two unaligned 256-bit stores of 8 each.
    unsafe {
        _mm256_storeu_ps(out.as_mut_ptr(), x);
        _mm256_storeu_ps(out.as_mut_ptr().add(8), y);
    }
}

/// `sobol::sobol_dim1_reversed` per lane.
#[target_feature(enable = "avx2")]
fn sobol_dim1_reversed_x4(i: __m128i) -> __m128i {
    let step = |r: __m128i, s: i32, m: u32| {
        _mm_xor_si128(r, _mm_and_si128(_mm_srl_epi32(r, _mm_cvtsi32_si128(s)), _mm_set1_epi32(m as i32)))
    };
    let mut r = step(i, 1, 0x5555_5555);
    r = step(r, 2, 0x3333_3333);
    r = step(r, 4, 0x0F0F_0F0F);
    r = step(r, 8, 0x00FF_00FF);
    step(r, 16, 0x0000_FFFF)
}

/// `sobol::owen_core` per lane.
#[target_feature(enable = "avx2")]
fn owen_core_x8(v: __m256i, seed: __m256i) -> __m256i {
    let mul = |a: __m256i, c: u32| _mm256_mullo_epi32(a, _mm256_set1_epi32(c as i32));
    let mut v = _mm256_xor_si256(v, mul(v, 0x3d20_adea));
    v = _mm256_add_epi32(v, seed);
    v = _mm256_mullo_epi32(v, _mm256_or_si256(_mm256_srli_epi32(seed, 16), _mm256_set1_epi32(1)));
    v = _mm256_xor_si256(v, mul(v, 0x0552_6c56));
    _mm256_xor_si256(v, mul(v, 0x53a2_2864))
}

/// `u32::reverse_bits` per lane: bytes reversed by a shuffle, the bits of each byte by two
/// nibble lookups.
#[target_feature(enable = "avx2")]
fn reverse_bits_x8(v: __m256i) -> __m256i {
    let bswap = _mm256_setr_epi8(
        3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12, 3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12,
    );
    let v = _mm256_shuffle_epi8(v, bswap);
    // rev4(x) for the nibble x, and rev4(x) << 4.
    let lo_tab = _mm256_setr_epi8(
        0x0, 0x8, 0x4, 0xC, 0x2, 0xA, 0x6, 0xE, 0x1, 0x9, 0x5, 0xD, 0x3, 0xB, 0x7, 0xF, 0x0, 0x8, 0x4, 0xC, 0x2, 0xA,
        0x6, 0xE, 0x1, 0x9, 0x5, 0xD, 0x3, 0xB, 0x7, 0xF,
    );
    let hi_tab = _mm256_slli_epi16(lo_tab, 4);
    let m = _mm256_set1_epi8(0x0F);
    let lo = _mm256_and_si256(v, m);
    let hi = _mm256_and_si256(_mm256_srli_epi16(v, 4), m);
    // The low nibble, reversed, becomes the high one, and the other way round.
    _mm256_or_si256(_mm256_shuffle_epi8(hi_tab, lo), _mm256_shuffle_epi8(lo_tab, hi))
}
