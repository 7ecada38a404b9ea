//! Fast exponentials: 2^t by a polynomial on the fraction and the exponent bits, portable
//! and on 16 AVX-512 lanes (operation for operation where the bits must match).

/// 2^e on 16 lanes for e in [-125, 0] (the callers clamp): p(e - floor e) · 2^floor(e), the
/// fraction in one instruction (reduce, floor mode) and the scaling in another (scalef floors
/// its exponent itself). `poly` is 2^f on [0, 1), highest power first (`EXP2_UNIT_POLY`,
/// `EXP2_FINE_UNIT_POLY`). Not bit-equal to the portable `exp2_neg`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
pub(super) fn exp2_floor_avx512<const N: usize>(
    e: std::arch::x86_64::__m512,
    poly: &[std::arch::x86_64::__m512; N],
) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    let f = _mm512_reduce_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(e);
    let p = poly[1..].iter().fold(poly[0], |acc, &k| _mm512_fmadd_ps(acc, f, k));
    _mm512_scalef_ps(p, e)
}

/// `exp2_neg` / `exp2_fine` on 16 lanes, operation for operation (`poly` is the polynomial,
/// highest power first), so vectorised loops built on it keep the portable loops' bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) fn exp2_split_avx512<const N: usize>(
    t: std::arch::x86_64::__m512,
    poly: &[std::arch::x86_64::__m512; N],
) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    let (lo, magic) = (_mm512_set1_ps(-125.0), _mm512_set1_ps(12_582_912.0));
    // f32::max(t, -125) is -125 for a NaN t, as max_ps with -125 second.
    let tc = _mm512_max_ps(t, lo);
    let y = _mm512_add_ps(tc, magic);
    let f = _mm512_sub_ps(tc, _mm512_sub_ps(y, magic));
    let scale =
        _mm512_castsi512_ps(_mm512_slli_epi32::<23>(_mm512_add_epi32(_mm512_castps_si512(y), _mm512_set1_epi32(127))));
    let p = poly[1..].iter().fold(poly[0], |acc, &k| _mm512_fmadd_ps(acc, f, k));
    _mm512_maskz_mul_ps(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(t, lo), p, scale)
}

/// exp(-x) for x ≥ 0 (0 for NaN and beyond 86.6).
#[inline(always)]
pub(crate) fn exp_neg(x: f32) -> f32 {
    exp2_neg(-x * std::f32::consts::LOG2_E)
}

/// For 2^t with t ≤ 0 (0 below -125 and for NaN, in the callers): the fraction
/// f = t - round(t) in [-0.5, 0.5], whose 2^f a polynomial fitted at Chebyshev nodes gives,
/// and 2^round(t) from the exponent bits, with no float-to-int conversion (Rust's saturating
/// `as` would stop the loops around it from vectorising): adding 1.5·2^23 rounds t to an
/// integer held in the low mantissa bits, and (bits + 127) << 23 is then 2^round(t).
#[inline(always)]
pub(super) fn exp2_split(t: f32) -> (f32, f32) {
    const MAGIC: f32 = 12_582_912.0; // 1.5 · 2^23
    let tc = t.max(-125.0);
    let y = tc + MAGIC;
    (tc - (y - MAGIC), f32::from_bits(y.to_bits().wrapping_add(127) << 23))
}

/// 2^f on [-0.5, 0.5], degree 4, highest power first: relative error 3.8e-6.
pub(super) const EXP2_POLY: [f32; 5] = [0.009_676_037, 0.055_922_035, 0.240_221_07, 0.693_121, 1.0];

/// 2^f on [0, 1), degree 4, highest power first (minimax, Remez): relative error 2.7e-6.
pub(super) const EXP2_UNIT_POLY: [f32; 5] = [0.013_534_168, 0.052_011_46, 0.241_442_75, 0.693_003_83, 1.000_002_6];

/// 2^f on [0, 1), degree 5, highest power first (minimax): relative error 1.8e-7 in f32.
pub(super) const EXP2_FINE_UNIT_POLY: [f32; 6] =
    [0.001_893_754, 0.008_949_591, 0.055_860_337, 0.240_141_82, 0.693_154_5, 0.999_999_9];

/// 2^t by `EXP2_POLY`. (Horner written out: a loop over the coefficients left the 8-bit
/// bilateral's loop unvectorised.)
#[inline(always)]
pub(super) fn exp2_neg(t: f32) -> f32 {
    let (f, scale) = exp2_split(t);
    let [c0, c1, c2, c3, c4] = EXP2_POLY;
    let p = c0.mul_add(f, c1).mul_add(f, c2).mul_add(f, c3).mul_add(f, c4);
    if t > -125.0 { p * scale } else { 0.0 }
}

/// 2^f on [-0.5, 0.5], degree 5, highest power first: relative error 2.5e-7.
pub(super) const EXP2_FINE_POLY: [f32; 6] =
    [0.001_340_043_2, 0.009_676_037, 0.055_503_27, 0.240_221_07, std::f32::consts::LN_2, 1.0];

/// 2^t by `EXP2_FINE_POLY`. Degree 5: relative error 2.5e-7, about f32 rounding; fine enough for the 8-bit
/// bilateral's weights, whose sums are rounded to integers like OpenCV's table of f32
/// exponentials.
#[inline(always)]
pub(super) fn exp2_fine(t: f32) -> f32 {
    let (f, scale) = exp2_split(t);
    let [c0, c1, c2, c3, c4, c5] = EXP2_FINE_POLY;
    let p = c0.mul_add(f, c1).mul_add(f, c2).mul_add(f, c3).mul_add(f, c4).mul_add(f, c5);
    if t > -125.0 { p * scale } else { 0.0 }
}
