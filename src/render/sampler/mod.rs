//! Deterministic sample generation. Every number is a pure function of
//! (seed, frame, pixel, sample index, dimension): no state crosses pixels or threads,
//! so images are bit-identical whatever the thread count or tile order, and a frame
//! renders the same alone as within a sequence.
//!
//! Two samplers: `independent` (a hash per number, like Mitsuba's `independent`) and
//! `sobol` (default; pbrt-v4's `PaddedSobolSampler`: each pair of dimensions is the
//! 2D Sobol (0,2)-sequence with Owen scrambling, and the sample index is shuffled per
//! pair, so dimensions are decorrelated while each pair stays stratified).

/// SplitMix64's finaliser: a bijective 64-bit mix with good avalanche.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Hashes several words into one.
#[inline]
pub fn hash(words: &[u64]) -> u64 {
    let mut h = 0x243F_6A88_85A3_08D3u64;
    for &w in words {
        h = mix64(h ^ w.wrapping_add(0x9E37_79B9_7F4A_7C15));
    }
    h
}

use crate::model::SamplerKind;

/// The sample stream of one (pixel, sample) pair.
pub struct Sampler {
    kind: SamplerKind,
    pixel_key: u64,
    sample: u32,
    spp: u32,
    dim: u32,
}

impl Sampler {
    pub fn new(kind: SamplerKind, seed: u64, frame: i64, pixel: u64, sample: u32, spp: u32) -> Self {
        Sampler { kind, pixel_key: hash(&[seed, frame as u64, pixel]), sample, spp, dim: 0 }
    }

    /// A number in [0, 1) from a hash of this sample's key, the current dimension and `salt`,
    /// without taking a dimension: for choices whose count varies from path to path (alpha
    /// crossings), which must not shift the dimensions of what follows.
    #[inline]
    pub fn hash_1d(&self, salt: u64) -> f32 {
        to_unit(hash(&[self.pixel_key, self.sample as u64, self.dim as u64, salt ^ 0xA1FA_0000]) as u32)
    }

    /// One number in [0, 1).
    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        self.next_2d().0
    }

    /// Two numbers in [0, 1), stratified together under the Sobol sampler.
    #[inline]
    pub fn next_2d(&mut self) -> (f32, f32) {
        let d = self.dim;
        self.dim += 1;
        match self.kind {
            SamplerKind::Independent => {
                let h = hash(&[self.pixel_key, self.sample as u64, d as u64]);
                (to_unit(h as u32), to_unit((h >> 32) as u32))
            }
            SamplerKind::Sobol => {
                let h = hash(&[self.pixel_key, d as u64]);
                let index = permutation_element(self.sample, self.spp, h as u32);
                // = owen_scramble(van_der_corput(index), ..) and owen_scramble(sobol_dim1(index), ..)
                // with the bit reversals that cancel left out (x86 has no bit-reverse
                // instruction: each costs a dozen); the sampler was a third of a frame.
                let x = owen_core(index, (h >> 32) as u32).reverse_bits();
                let y = owen_core(sobol_dim1_reversed(index), mix64(h) as u32).reverse_bits();
                (to_unit(x), to_unit(y))
            }
        }
    }
}

/// 32 random bits to [0, 1) with 24 bits of precision (never 1.0).
#[inline]
fn to_unit(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// First Sobol dimension (radical inverse in base 2) as a 0.32 fixed-point number.
#[cfg(test)]
fn van_der_corput(i: u32) -> u32 {
    i.reverse_bits()
}

/// Second Sobol dimension: direction numbers v_k = v_{k-1} ^ (v_{k-1} >> 1).
#[cfg(test)]
fn sobol_dim1(mut i: u32) -> u32 {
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

/// `sobol_dim1(i).reverse_bits()`, from the reversed direction numbers.
#[inline]
fn sobol_dim1_reversed(mut i: u32) -> u32 {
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
fn owen_scramble(v: u32, seed: u32) -> u32 {
    owen_core(v.reverse_bits(), seed).reverse_bits()
}

/// The scrambler on the bit-reversed value (reversed in, reversed out).
#[inline]
fn owen_core(mut v: u32, seed: u32) -> u32 {
    v ^= v.wrapping_mul(0x3d20_adea);
    v = v.wrapping_add(seed);
    v = v.wrapping_mul((seed >> 16) | 1);
    v ^= v.wrapping_mul(0x0552_6c56);
    v ^= v.wrapping_mul(0x53a2_2864);
    v
}

/// Element `i` of a pseudo-random permutation of 0..n (Kensler 2013, "Correlated
/// Multi-Jittered Sampling"), as used by pbrt-v4's `PermutationElement`.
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
    // A power-of-two n (the usual spp) takes a mask: the same value without a division,
    // which was a tenth of the sampler's time.
    let j = i.wrapping_add(p);
    if n.is_power_of_two() { j & (n - 1) } else { j % n }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reversal_free_sobol_path_equals_the_textbook_one() {
        let mut h = 1u64;
        for _ in 0..100_000 {
            h = mix64(h);
            let (i, seed) = ((h as u32) & 0xffff, (h >> 32) as u32);
            assert_eq!(owen_core(i, seed).reverse_bits(), owen_scramble(van_der_corput(i), seed));
            assert_eq!(owen_core(sobol_dim1_reversed(i), seed).reverse_bits(), owen_scramble(sobol_dim1(i), seed));
        }
        // The Sobol second dimension's first points: 0, 1/2, 3/4, 1/4.
        let firsts: Vec<u32> = (0..4).map(|i| sobol_dim1(i) >> 30).collect();
        assert_eq!(firsts, vec![0, 2, 3, 1]);
    }

    #[test]
    fn permutation_is_a_bijection() {
        for n in [1u32, 2, 3, 7, 16, 100, 256] {
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let j = permutation_element(i, n, 0xdead_beef);
                assert!(!seen[j as usize]);
                seen[j as usize] = true;
            }
        }
    }

    #[test]
    fn sobol_pairs_are_stratified() {
        // 16 samples of one pixel's first pair: one per 4x4 cell (the (0,2)-net property,
        // which Owen scrambling and index shuffling preserve).
        let mut cells = [0u32; 16];
        for s in 0..16 {
            let mut smp = Sampler::new(SamplerKind::Sobol, 1, 0, 42, s, 16);
            let (x, y) = smp.next_2d();
            cells[(x * 4.0) as usize + 4 * (y * 4.0) as usize] += 1;
        }
        assert!(cells.iter().all(|&c| c == 1), "{cells:?}");
    }

    #[test]
    fn samples_are_a_pure_function_of_their_key() {
        let a: Vec<f32> = (0..8)
            .map(|_| 0.0)
            .scan(Sampler::new(SamplerKind::Sobol, 3, 7, 99, 5, 64), |s, _| Some(s.next_1d()))
            .collect();
        let b: Vec<f32> = (0..8)
            .map(|_| 0.0)
            .scan(Sampler::new(SamplerKind::Sobol, 3, 7, 99, 5, 64), |s, _| Some(s.next_1d()))
            .collect();
        assert_eq!(a, b);
        let c: Vec<f32> = (0..8)
            .map(|_| 0.0)
            .scan(Sampler::new(SamplerKind::Sobol, 3, 8, 99, 5, 64), |s, _| Some(s.next_1d()))
            .collect();
        assert_ne!(a, c);
    }

    #[test]
    fn independent_is_uniform() {
        let n = 20000;
        let mut sum = 0.0f64;
        for s in 0..n {
            sum += Sampler::new(SamplerKind::Independent, 0, 0, 1, s, n).next_1d() as f64;
        }
        assert!((sum / n as f64 - 0.5).abs() < 0.01);
    }
}
