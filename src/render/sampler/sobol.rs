//! The Sobol sampler's primitives: the first two Sobol dimensions (the second without a
//! loop over the index bits), Owen scrambling by hashing, Kensler's permutation, the Morton
//! index of a pixel, and the small hashes they use. Pure functions of their arguments.

/// Interleaves the bits of x and y (x in the even bits).
#[inline]
pub(super) fn morton2(x: u32, y: u32) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut v = v as u64;
        v = (v | (v << 16)) & 0x0000_FFFF_0000_FFFF;
        v = (v | (v << 8)) & 0x00FF_00FF_00FF_00FF;
        v = (v | (v << 4)) & 0x0F0F_0F0F_0F0F_0F0F;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        (v | (v << 1)) & 0x5555_5555_5555_5555
    }
    spread(x) | (spread(y) << 1)
}

/// A 32-bit hash (Wellons' lowbias32): a second independent seed from the same bits.
#[inline]
pub(super) fn lowbias32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^ (x >> 16)
}

/// 32 random bits to [0, 1) with 24 bits of precision (never 1.0).
#[inline]
pub(super) fn to_unit(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// First Sobol dimension (radical inverse in base 2) as a 0.32 fixed-point number.
#[cfg(test)]
pub(super) fn van_der_corput(i: u32) -> u32 {
    i.reverse_bits()
}

/// Second Sobol dimension: direction numbers v_k = v_{k-1} ^ (v_{k-1} >> 1).
#[cfg(test)]
pub(super) fn sobol_dim1(mut i: u32) -> u32 {
    let mut r = 0u32;
    let mut v = 1u32 << 31;
    while i != 0 {
        if i & 1 != 0 {
            r ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    r
}

/// `sobol_dim1(i).reverse_bits()`, branch-free. The direction numbers of the second Sobol
/// dimension, reversed, are v_k = (1 + x)^k over GF(2): by Lucas' theorem bit j of v_k is
/// set iff the bit positions j ⊆ k (as 5-bit sets), so bit j of the result is the xor of the
/// index bits at positions k ⊇ j: a superset-xor transform, five shift-mask-xor steps.
#[inline]
pub(super) fn sobol_dim1_reversed(i: u32) -> u32 {
    let mut r = i;
    r ^= (r >> 1) & 0x5555_5555;
    r ^= (r >> 2) & 0x3333_3333;
    r ^= (r >> 4) & 0x0F0F_0F0F;
    r ^= (r >> 8) & 0x00FF_00FF;
    r ^ ((r >> 16) & 0x0000_FFFF)
}

/// The textbook loop over index bits, for the test of the transform above.
#[cfg(test)]
pub(super) fn sobol_dim1_reversed_loop(mut i: u32) -> u32 {
    let mut r = 0u32;
    let mut v = 1u32;
    while i != 0 {
        if i & 1 != 0 {
            r ^= v;
        }
        i >>= 1;
        v ^= v << 1;
    }
    r
}

/// Owen scrambling by hashing (Laine and Karras 2011, constants from Burley 2020 / pbrt-v4
/// `FastOwenScrambler`): flips each bit depending only on the bits above it.
#[cfg(test)]
pub(super) fn owen_scramble(v: u32, seed: u32) -> u32 {
    owen_core(v.reverse_bits(), seed).reverse_bits()
}

/// The scrambler on the bit-reversed value (reversed in, reversed out).
#[inline]
pub(super) fn owen_core(mut v: u32, seed: u32) -> u32 {
    v ^= v.wrapping_mul(0x3d20_adea);
    v = v.wrapping_add(seed);
    v = v.wrapping_mul((seed >> 16) | 1);
    v ^= v.wrapping_mul(0x0552_6c56);
    v ^= v.wrapping_mul(0x53a2_2864);
    v
}

/// Element `i` of a pseudo-random permutation of 0..n (Kensler 2013, "Correlated
/// Multi-Jittered Sampling"), as used by pbrt-v4's `PermutationElement`.
#[inline]
pub fn permutation_element(mut i: u32, n: u32, p: u32) -> u32 {
    if n <= 1 {
        return 0;
    }
    let mut w = n - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= p;
        i = i.wrapping_mul(0xe170_893d);
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i = i.wrapping_mul(0x0929_eb3f);
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | p >> 27);
        i = i.wrapping_mul(0x6935_fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dc_b303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e50_1cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860_a3df);
        i &= w;
        i ^= i >> 5;
        if i < n {
            break;
        }
    }
    // The final rotation by p mod n: a mask for a power-of-two n (the usual spp); otherwise
    // p is reduced by a multiply-high (Lemire's range reduction) and the sum wrapped by a
    // subtraction, with no division (a 32-bit division was a tenth of the sampler's time).
    if n.is_power_of_two() {
        i.wrapping_add(p) & (n - 1)
    } else {
        let r = ((p as u64 * n as u64) >> 32) as u32;
        let j = i + r;
        if j >= n { j - n } else { j }
    }
}
