//! Math the stages share: rotations (Euler orders, Rodrigues, quaternions, slerp, nlerp,
//! Squad), cubic Bézier curves with arc-length parameterisation, CSS-style easing, Hermite
//! splines (all in f64: animation is evaluated in double precision and narrowed to f32 only
//! when world geometry is built), the sRGB transfer functions and a 64-bit mix.

pub mod bezier;
pub mod rotation;
pub(crate) mod srgb;
pub(crate) mod trig;

/// SplitMix64's finaliser: a bijective 64-bit mix with good avalanche (the sampler's hash,
/// and the loader's for scatters).
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// ⌊x⌋ for |x| < 2^63 (NaN gives 0). `f32::floor` is a libm call on baseline x86-64 (no
/// SSE4.1 `roundss`); this is a conversion and a compare.
#[inline]
pub(crate) fn floor_i64(x: f32) -> i64 {
    let i = x as i64;
    if (i as f32) > x { i - 1 } else { i }
}
