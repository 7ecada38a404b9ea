//! Deterministic sample generation. Every number is a pure function of
//! (seed, frame, pixel, sample index, dimension): no state crosses pixels or threads,
//! so images are bit-identical whatever the thread count or tile order, and a frame
//! renders the same alone as within a sequence.
//!
//! Three samplers (docs/sampling.md has their error-vs-spp curves):
//! - `sobol` (default): pbrt-v4's `PaddedSobolSampler`: each pair of dimensions is the 2D
//!   Sobol (0,2)-sequence, Owen-scrambled per dimension by Burley's (2020) hash, with the
//!   sample index shuffled per pair by a random permutation of the pixel's 0..spp (made once
//!   per pixel and pair: `PixelTable`), so dimensions are decorrelated while each pair stays
//!   a (0,m,2)-net over a pixel's 2^m samples;
//! - `zsobol`: pbrt-v4's `ZSobolSampler` (Ahmed and Wonka 2020): one global Sobol sequence
//!   indexed along a Morton curve over the pixels with randomly permuted base-4 digits, so
//!   neighbouring pixels' errors are negatively correlated (blue-noise error);
//! - `independent`: a hash per number (Mitsuba's `independent`).
//!
//! The Sobol hot path is branch-free: the second Sobol dimension's generator matrix (Pascal's
//! triangle mod 2) is applied in five shift-and-xor steps, not a loop over index bits whose
//! random branches the processor mispredicts (the loop made the sampler 37% of a Cornell-box
//! sample; docs/sampling.md has the profile before and after). Burley's cheaper index shuffle
//! (a nested uniform scramble of the index bits, as Cycles does) was tried and dropped: on
//! the deep glass paths of `scenes/materials/spheres-envmap` at 256 spp its masked RMSE over
//! seeds 1-4 was 0.090, 0.065, 0.049, 0.105 where a true permutation (Kensler's, then)
//! gives 0.068, 0.048, 0.047, 0.069 (and the independent sampler 0.048, 0.082, 0.075,
//! 0.067). A vertex's three 2D numbers come in one call (`next_vertex`), in AVX2 lanes
//! where the CPU has them.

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

#[cfg(target_arch = "x86_64")]
mod avx2;

use crate::model::SamplerKind;

/// What a frame's samplers share: the kind, and the seed and frame folded into one key.
#[derive(Debug, Clone, Copy)]
pub struct FrameSampler {
    kind: SamplerKind,
    frame_key: u64,
    spp: u32,
    /// ZSobol: log2 of the samples per pixel (rounded up) and the base-4 digits of a
    /// Morton-ordered sample index.
    log2_spp: u32,
    base4_digits: u32,
    /// The CPU has AVX2 (and `BAKE_SIMD` allows it): a vertex's numbers come in one batch.
    avx2: bool,
    /// Sobol: the sample indices are shuffled within blocks of `block` samples (`spp` itself
    /// unless sampling is adaptive), the blocks in a nested-uniform order over `block_bits`.
    block: u32,
    block_log2: u32,
    block_bits: u32,
}

impl FrameSampler {
    pub fn new(kind: SamplerKind, seed: u64, frame: i64, spp: u32, width: u32, height: u32) -> Self {
        let log2_spp = spp.max(1).next_power_of_two().trailing_zeros();
        let res = width.max(height).max(1).next_power_of_two();
        let base4_digits = res.trailing_zeros() + log2_spp.div_ceil(2);
        let avx2 = crate::simd::level() >= crate::simd::Level::Avx2;
        let spp = spp.max(1);
        let frame_key = hash(&[seed, frame as u64]);
        FrameSampler { kind, frame_key, spp, log2_spp, base4_digits, avx2, block: spp, block_log2: 0, block_bits: 0 }
    }

    /// For adaptive sampling, which stops a pixel after `block` x 2^k samples (`block` a
    /// power of two): every such prefix of a pixel's samples must be a well-stratified set,
    /// which a shuffle of all `spp` indices (Kensler's, below) does not give — its first 16
    /// of 256 samples are 16 random points of the sequence. So the indices are shuffled
    /// within aligned blocks of `block`, and the blocks are taken in an order that is a
    /// nested uniform scramble of the block number (Owen scrambling of its bits, as Burley
    /// 2020 shuffles whole sequences): a prefix of 2^k blocks maps onto 2^k blocks that are
    /// themselves aligned, so its points are consecutive Sobol points, a (0, m, 2)-net in
    /// every pair of dimensions. ZSobol's index is already nested (its base-4 digits are
    /// permuted from the top down: its prefixes of 4^k samples are nets, the others unions of
    /// them), and independent numbers need nothing.
    pub fn with_blocks(mut self, block: u32) -> Self {
        debug_assert!(block.is_power_of_two());
        let block = block.min(self.spp.next_power_of_two());
        if block < self.spp {
            self.block = block;
            self.block_log2 = block.trailing_zeros();
            self.block_bits = self.spp.div_ceil(block).next_power_of_two().trailing_zeros();
        }
        self
    }

    /// The stream of sample `sample` of pixel (x, y); `pixel` is its row-major index.
    #[inline]
    pub fn start(&self, x: u32, y: u32, pixel: u64, sample: u32) -> Sampler {
        let mut s = Sampler::blank();
        self.restart(&mut s, x, y, pixel, sample);
        s
    }

    /// Makes `s` the stream of sample `sample` of pixel (x, y), as `start` would, keeping
    /// the pixel's tables when `s` last drew for the same pixel of this frame: a renderer
    /// takes a pixel's samples one after another through one `Sampler`.
    #[inline]
    pub fn restart(&self, s: &mut Sampler, x: u32, y: u32, pixel: u64, sample: u32) {
        let key = mix64(self.frame_key ^ pixel.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let same = s.key == key
            && s.frame_key == self.frame_key
            && s.spp == self.spp
            && s.block == self.block
            && s.kind == self.kind
            && s.table.valid;
        if !same {
            // Another pixel (or frame layout): its own tables, in the old one's allocations.
            *s = Sampler {
                kind: self.kind,
                key,
                frame_key: self.frame_key,
                spp: self.spp,
                log2_spp: self.log2_spp,
                base4_digits: self.base4_digits,
                avx2: self.avx2,
                block: self.block,
                block_log2: self.block_log2,
                block_bits: self.block_bits,
                table: std::mem::take(&mut s.table),
                ..Sampler::blank()
            };
            s.table.clear();
        }
        s.index = match self.kind {
            SamplerKind::ZSobol => (morton2(x, y) << self.log2_spp) | sample as u64,
            _ => sample as u64,
        };
        s.dim = 0;
        s.ahead_dim = u32::MAX;
    }
}

/// What the padded Sobol sampler computes once per pixel and dimension rather than once per
/// sample: the dimension's hash seeds and, unless sampling is adaptive, its shuffle of the
/// pixel's sample indices (a Fisher-Yates shuffle of 0..spp from the dimension's hash).
/// Built lazily, a dimension at a time as the first of the pixel's samples reaches it (a
/// sample uses its dimensions in order, so the built ones are a prefix). Drawing Kensler's
/// permutation per sample instead, with its cycle walk for an spp that is not a power of two,
/// was 13% of a flythrough frame (`perf record`); this makes the shuffle a load. (Above
/// `TABLE_SPP` samples per pixel the shuffle stays Kensler's, per sample.)
#[derive(Debug, Default)]
struct PixelTable {
    /// The table belongs to the sampler's pixel (cleared when it moves to another).
    valid: bool,
    /// Per dimension: the permutation seed p, and the Owen seeds of x and y.
    seeds: Vec<[u32; 3]>,
    /// Per dimension, the shuffled index of each sample: `perms[d * spp + i]`.
    perms: Vec<u16>,
}

/// The most samples per pixel whose shuffles are tabled (u16 entries, 128 KiB a dimension).
const TABLE_SPP: u32 = 1 << 16;

impl PixelTable {
    fn clear(&mut self) {
        self.valid = true;
        self.seeds.clear();
        self.perms.clear();
    }
}

/// The sample stream of one (pixel, sample) pair.
pub struct Sampler {
    kind: SamplerKind,
    /// Hash of (seed, frame, pixel).
    key: u64,
    /// Hash of (seed, frame): ZSobol scrambles the same for every pixel.
    frame_key: u64,
    /// The sample index (ZSobol: the Morton-ordered index over the whole image).
    index: u64,
    spp: u32,
    log2_spp: u32,
    base4_digits: u32,
    avx2: bool,
    block: u32,
    block_log2: u32,
    block_bits: u32,
    dim: u32,
    table: PixelTable,
    /// The first vertex's numbers, drawn with the camera's (`next_2d_then_vertex`), and the
    /// dimension they start at (`u32::MAX`: none).
    ahead: [(f32, f32); 3],
    ahead_dim: u32,
}

impl Sampler {
    /// A sampler that draws nothing until `FrameSampler::restart` gives it a pixel and sample.
    pub fn blank() -> Sampler {
        Sampler {
            kind: SamplerKind::Independent,
            key: 0,
            frame_key: 0,
            index: 0,
            spp: 0,
            log2_spp: 0,
            base4_digits: 0,
            avx2: false,
            block: 0,
            block_log2: 0,
            block_bits: 0,
            dim: 0,
            table: PixelTable::default(),
            ahead: [(0.0, 0.0); 3],
            ahead_dim: u32::MAX,
        }
    }

    /// A sampler for tests and one-off uses: pixel `pixel` of a 1x1-pixel frame layout.
    pub fn new(kind: SamplerKind, seed: u64, frame: i64, pixel: u64, sample: u32, spp: u32) -> Self {
        FrameSampler::new(kind, seed, frame, spp, 1, 1).start(0, 0, pixel, sample)
    }

    /// A number in [0, 1) from a hash of this sample's key, the current dimension and `salt`,
    /// without taking a dimension: for choices whose count varies from path to path (alpha
    /// crossings), which must not shift the dimensions of what follows.
    #[inline]
    pub fn hash_1d(&self, salt: u64) -> f32 {
        to_unit(hash(&[self.key, self.index, self.dim as u64, salt ^ 0xA1FA_0000]) as u32)
    }

    /// The per-dimension hash: 64 bits from the pixel key and the dimension.
    #[inline]
    fn dim_hash(&self, d: u32) -> u64 {
        mix64(self.key ^ (d as u64 + 1).wrapping_mul(0xD6E8_FEB8_6659_FD93))
    }

    /// The seeds of dimension `d` of the Sobol sampler: [permutation, Owen x, Owen y].
    #[inline]
    fn seeds(&mut self, d: u32) -> [u32; 3] {
        if d as usize >= self.table.seeds.len() {
            self.build(d);
        }
        self.table.seeds[d as usize]
    }

    /// Builds the pixel's tables up to dimension `d`.
    #[cold]
    #[inline(never)]
    fn build(&mut self, d: u32) {
        let shuffle = self.block == self.spp && self.spp <= TABLE_SPP;
        let n = self.spp as usize;
        for dd in self.table.seeds.len() as u32..=d {
            let h = self.dim_hash(dd);
            let (p, sx) = (h as u32, (h >> 32) as u32);
            self.table.seeds.push([p, sx, lowbias32(sx ^ p)]);
            if shuffle {
                let base = self.table.perms.len();
                self.table.perms.extend((0..self.spp).map(|i| i as u16));
                let a = &mut self.table.perms[base..];
                // Fisher-Yates from the top; each step's index by a multiply-high of 32
                // random bits (Lemire), two steps per 64-bit hash. The bias, below 2^-32 * n,
                // is far under anything a render can show.
                let mut state = h ^ 0x5851_F42D_4C95_7F2D;
                let mut k = n;
                while k > 1 {
                    state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
                    let r = mix64(state);
                    for half in [r as u32, (r >> 32) as u32] {
                        if k > 1 {
                            let j = ((half as u64 * k as u64) >> 32) as usize;
                            a.swap(k - 1, j);
                            k -= 1;
                        }
                    }
                }
            }
        }
    }

    /// The Sobol index of this sample in the pair of dimensions `d` whose permutation seed is
    /// `p`: a shuffle of the pixel's sample indices (see `FrameSampler::with_blocks`).
    #[inline]
    fn padded_index(&self, d: u32, p: u32) -> u32 {
        let i = self.index as u32;
        if self.block == self.spp {
            if self.spp > TABLE_SPP {
                return permutation_element(i, self.spp, p);
            }
            return self.table.perms[d as usize * self.spp as usize + i as usize] as u32;
        }
        let (b, r) = (i >> self.block_log2, i & (self.block - 1));
        // The block's place: its number's bits Owen-scrambled, from the top down.
        let shift = 32 - self.block_bits;
        let seed = lowbias32(p ^ 0x68e3_1da4);
        let place = owen_core((b << shift).reverse_bits(), seed).reverse_bits() >> shift;
        (place << self.block_log2) | permutation_element(r, self.block, p ^ b.wrapping_mul(0x9E37_79B9))
    }

    /// One number in [0, 1).
    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        let d = self.dim;
        self.dim += 1;
        match self.kind {
            SamplerKind::Independent => to_unit(hash(&[self.key, self.index, d as u64]) as u32),
            SamplerKind::Sobol => {
                let [p, sx, _] = self.seeds(d);
                let j = self.padded_index(d, p);
                to_unit(owen_core(j, sx).reverse_bits())
            }
            SamplerKind::ZSobol => {
                let h = mix64(self.frame_key ^ (d as u64 + 1).wrapping_mul(0xD6E8_FEB8_6659_FD93));
                let j = self.zsobol_index(d) as u32;
                to_unit(owen_core(j, h as u32).reverse_bits())
            }
        }
    }

    /// The three 2D numbers of a path vertex: `[next_2d(); 3]`, the same bits, computed in
    /// one batch of SIMD lanes where the CPU has AVX2 (or already, by `next_2d_then_vertex`).
    #[inline]
    pub fn next_vertex(&mut self) -> [(f32, f32); 3] {
        if self.dim == self.ahead_dim {
            self.ahead_dim = u32::MAX;
            self.dim += 3;
            return self.ahead;
        }
        #[cfg(target_arch = "x86_64")]
        if self.kind == SamplerKind::Sobol && self.avx2 {
            let d = self.dim;
            self.dim += 3;
            let [a, b, c, _] = self.batch(d, false);
            return [a, b, c];
        }
        [self.next_2d(), self.next_2d(), self.next_2d()]
    }

    /// `next_2d()`, for the camera, when the next draw is the first vertex's `next_vertex()`:
    /// both in one batch (the same bits as drawn apart), whose fourth pair of lanes a vertex
    /// alone leaves empty.
    #[inline]
    pub fn next_2d_then_vertex(&mut self) -> (f32, f32) {
        #[cfg(target_arch = "x86_64")]
        if self.kind == SamplerKind::Sobol && self.avx2 {
            let d = self.dim;
            let [cam, a, b, c] = self.batch(d, true);
            self.dim += 1;
            (self.ahead, self.ahead_dim) = ([a, b, c], self.dim);
            return cam;
        }
        self.next_2d()
    }

    /// The Sobol numbers of dimensions d..d+3 (d..d+2 unless `four`) in AVX2 lanes.
    #[cfg(target_arch = "x86_64")]
    #[inline]
    fn batch(&mut self, d: u32, four: bool) -> [(f32, f32); 4] {
        // Dimension d + k's shuffled index and its two Owen seeds in one word each.
        let mut pair = |k: u32| {
            let [p, sx, sy] = self.seeds(d + k);
            (self.padded_index(d + k, p) as u64, sx as u64 | (sy as u64) << 32)
        };
        let ((j0, h0), (j1, h1), (j2, h2)) = (pair(0), pair(1), pair(2));
        let (j3, h3) = if four { pair(3) } else { (0, 0) };
        // SAFETY: `avx2` is set only where `simd::level()` found AVX2 on this CPU.
        unsafe { avx2::four_pairs(j0 | j1 << 32, j2 | j3 << 32, h0, h1, h2, h3) }
    }

    /// Two numbers in [0, 1), stratified together under the Sobol samplers.
    #[inline]
    pub fn next_2d(&mut self) -> (f32, f32) {
        let d = self.dim;
        self.dim += 1;
        match self.kind {
            SamplerKind::Independent => {
                let h = hash(&[self.key, self.index, d as u64]);
                (to_unit(h as u32), to_unit((h >> 32) as u32))
            }
            SamplerKind::Sobol => {
                let [p, sx, sy] = self.seeds(d);
                let j = self.padded_index(d, p);
                // x = owen(van_der_corput(j)), y = owen(sobol_dim1(j)), each scramble worked
                // on the bit-reversed value (reversed in, reversed out).
                let x = owen_core(j, sx).reverse_bits();
                let y = owen_core(sobol_dim1_reversed(j), sy).reverse_bits();
                (to_unit(x), to_unit(y))
            }
            SamplerKind::ZSobol => {
                let h = mix64(self.frame_key ^ (d as u64 + 1).wrapping_mul(0xD6E8_FEB8_6659_FD93));
                let j = self.zsobol_index(d) as u32;
                let x = owen_core(j, h as u32).reverse_bits();
                let y = owen_core(sobol_dim1_reversed(j), (h >> 32) as u32).reverse_bits();
                (to_unit(x), to_unit(y))
            }
        }
    }

    #[cfg(test)]
    fn clone_for_test(&self) -> Sampler {
        Sampler {
            table: PixelTable {
                valid: self.table.valid,
                seeds: self.table.seeds.clone(),
                perms: self.table.perms.clone(),
            },
            ..*self
        }
    }

    /// pbrt-v4's `ZSobolSampler::GetSampleIndex`: the Morton index with each base-4 digit
    /// permuted by a hash of the digits above it and the dimension (so the pixels' sample
    /// sets stay a (0,2)-sequence's consecutive blocks but the order over the image is
    /// random), plus a last base-2 digit when spp is an odd power of two. Only the low 32
    /// bits reach a 24-bit float through the Sobol matrices, which are upper triangular.
    #[inline]
    fn zsobol_index(&self, d: u32) -> u64 {
        const PERMUTATIONS: [[u8; 4]; 24] = [
            [0, 1, 2, 3],
            [0, 1, 3, 2],
            [0, 2, 1, 3],
            [0, 2, 3, 1],
            [0, 3, 2, 1],
            [0, 3, 1, 2],
            [1, 0, 2, 3],
            [1, 0, 3, 2],
            [1, 2, 0, 3],
            [1, 2, 3, 0],
            [1, 3, 2, 0],
            [1, 3, 0, 2],
            [2, 1, 0, 3],
            [2, 1, 3, 0],
            [2, 0, 1, 3],
            [2, 0, 3, 1],
            [2, 3, 0, 1],
            [2, 3, 1, 0],
            [3, 1, 2, 0],
            [3, 1, 0, 2],
            [3, 2, 1, 0],
            [3, 2, 0, 1],
            [3, 0, 2, 1],
            [3, 0, 1, 2],
        ];
        let m = self.index;
        let odd = self.log2_spp & 1;
        let salt = 0x5555_5555u64.wrapping_mul(d as u64 + 1);
        let mut out = 0u64;
        for i in (odd..self.base4_digits).rev() {
            let shift = 2 * i - odd;
            let digit = (m >> shift) & 3;
            let higher = m >> (shift + 2);
            let p = ((mix64(higher ^ salt) >> 24) % 24) as usize;
            out |= (PERMUTATIONS[p][digit as usize] as u64) << shift;
        }
        if odd == 1 {
            out |= (m & 1) ^ (mix64((m >> 1) ^ salt) & 1);
        }
        out
    }
}

/// Interleaves the bits of x and y (x in the even bits).
#[inline]
fn morton2(x: u32, y: u32) -> u64 {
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
fn lowbias32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^ (x >> 16)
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

/// `sobol_dim1(i).reverse_bits()`, branch-free. The direction numbers of the second Sobol
/// dimension, reversed, are v_k = (1 + x)^k over GF(2): by Lucas' theorem bit j of v_k is
/// set iff the bit positions j ⊆ k (as 5-bit sets), so bit j of the result is the xor of the
/// index bits at positions k ⊇ j: a superset-xor transform, five shift-mask-xor steps.
#[inline]
fn sobol_dim1_reversed(i: u32) -> u32 {
    let mut r = i;
    r ^= (r >> 1) & 0x5555_5555;
    r ^= (r >> 2) & 0x3333_3333;
    r ^= (r >> 4) & 0x0F0F_0F0F;
    r ^= (r >> 8) & 0x00FF_00FF;
    r ^ ((r >> 16) & 0x0000_FFFF)
}

/// The textbook loop over index bits, for the test of the transform above.
#[cfg(test)]
fn sobol_dim1_reversed_loop(mut i: u32) -> u32 {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reversal_free_sobol_path_equals_the_textbook_one() {
        let mut h = 1u64;
        for _ in 0..100_000 {
            h = mix64(h);
            let (i, seed) = (h as u32, (h >> 32) as u32);
            assert_eq!(owen_core(i, seed).reverse_bits(), owen_scramble(van_der_corput(i), seed));
            assert_eq!(sobol_dim1_reversed(i), sobol_dim1_reversed_loop(i));
            assert_eq!(sobol_dim1_reversed(i).reverse_bits(), sobol_dim1(i));
        }
        // The Sobol second dimension's first points: 0, 1/2, 3/4, 1/4.
        let firsts: Vec<u32> = (0..4).map(|i| sobol_dim1(i) >> 30).collect();
        assert_eq!(firsts, vec![0, 2, 3, 1]);
    }

    /// Counts, per cell of an `nx` x `ny` grid, the points `f(i)` for i in 0..n.
    fn cells(nx: usize, ny: usize, n: u32, mut f: impl FnMut(u32) -> (f32, f32)) -> Vec<u32> {
        let mut c = vec![0u32; nx * ny];
        for i in 0..n {
            let (x, y) = f(i);
            assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
            c[(x * nx as f32) as usize + nx * (y * ny as f32) as usize] += 1;
        }
        c
    }

    /// Point `i` of the 2D dimension `dim` of pixel (px, py) of a `width`-wide frame.
    fn point(fs: &FrameSampler, width: u32, (px, py): (u32, u32), dim: u32, i: u32) -> (f32, f32) {
        let mut s = fs.start(px, py, (py * width + px) as u64, i);
        for _ in 0..dim {
            s.next_2d();
        }
        s.next_2d()
    }

    #[test]
    fn every_pair_of_dimensions_is_a_net_for_every_pixel_and_block() {
        // For 64 samples, every elementary interval of area 1/64 (1x64, 2x32, ..., 64x1) holds
        // exactly one point: the (0,6,2)-net property, which the index shuffle and Owen
        // scrambling keep; checked for several pixels and dimensions with both Sobol samplers.
        for kind in [SamplerKind::Sobol, SamplerKind::ZSobol] {
            for (px, py) in [(0u32, 0u32), (5, 3), (100, 77)] {
                let fs = FrameSampler::new(kind, 9, 4, 64, 128, 128);
                for dim in 0..6 {
                    let pt = |i: u32| point(&fs, 128, (px, py), dim, i);
                    for k in 0..=6 {
                        let c = cells(1 << k, 1 << (6 - k), 64, pt);
                        assert!(c.iter().all(|&n| n == 1), "{kind:?} pixel ({px},{py}) dim {dim} {k}: {c:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn adaptive_prefixes_are_nets() {
        // Adaptive sampling stops a pixel after 16 x 2^k of its 256 samples (blocks of 8):
        // each such prefix must be a (0, m, 2)-net in every pair of dimensions. ZSobol's
        // digits are base 4, so its prefixes of 4^k samples are (its others are unions of
        // such nets).
        for kind in [SamplerKind::Sobol, SamplerKind::ZSobol] {
            let fs = FrameSampler::new(kind, 3, 1, 256, 64, 64).with_blocks(8);
            for (px, py) in [(0u32, 0u32), (7, 30)] {
                for dim in 0..4 {
                    let pt = |i: u32| point(&fs, 64, (px, py), dim, i);
                    for m in (3..=8).filter(|m| kind == SamplerKind::Sobol || m % 2 == 0) {
                        for k in 0..=m {
                            let c = cells(1 << k, 1 << (m - k), 1 << m, pt);
                            assert!(
                                c.iter().all(|&n| n == 1),
                                "{kind:?} ({px},{py}) dim {dim}: {} samples, {k}",
                                1 << m
                            );
                        }
                    }
                }
            }
        }
        // Without blocks the first 16 of 256 are 16 points scattered over the pixel's
        // sequence: some 4x4 cell holds two (which is why the blocks exist).
        let fs = FrameSampler::new(SamplerKind::Sobol, 3, 1, 256, 64, 64);
        let c = cells(4, 4, 16, |i| fs.start(0, 0, 0, i).next_2d());
        assert!(c.iter().any(|&n| n != 1), "{c:?}");
        // Any spp: the shuffled indices stay distinct.
        for spp in [24u32, 100, 1000] {
            let fs = FrameSampler::new(SamplerKind::Sobol, 1, 0, spp, 8, 8).with_blocks(16);
            let mut seen: Vec<u32> = (0..spp).map(|i| fs.start(3, 3, 27, i).padded_index(0, 0x9abc_def0)).collect();
            seen.sort_unstable();
            seen.dedup();
            assert_eq!(seen.len(), spp as usize);
            assert!(seen.iter().all(|&j| j < spp.div_ceil(16).next_power_of_two() * 16));
        }
    }

    #[test]
    fn one_dimensional_draws_are_stratified_and_dimensions_decorrelated() {
        let fs = FrameSampler::new(SamplerKind::Sobol, 2, 0, 32, 16, 16);
        let mut cov2 = 0.0f64;
        for pixel in 0..256u32 {
            let mut strata = [0u32; 32];
            let (mut sxy, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
            for i in 0..32 {
                let mut s = fs.start(pixel % 16, pixel / 16, pixel as u64, i);
                let a = s.next_1d();
                strata[(a * 32.0) as usize] += 1;
                let (b, _) = s.next_2d();
                sxy += (a * b) as f64;
                sx += a as f64;
                sy += b as f64;
            }
            assert!(strata.iter().all(|&n| n == 1), "{strata:?}");
            let cov = sxy / 32.0 - (sx / 32.0) * (sy / 32.0);
            cov2 += cov * cov;
        }
        // The covariance of dimension 0 with dimension 1's x over a pixel's 32 samples: for
        // independent dimensions its RMS over pixels is (1/12)/sqrt(32) = 0.0147; an index
        // shared by the dimensions would make each pair a scrambled diagonal (|cov| up to 1/12).
        let rms = (cov2 / 256.0).sqrt();
        assert!(rms < 0.02, "{rms}");
    }

    #[test]
    fn the_simd_vertex_batch_equals_three_scalar_draws() {
        if crate::simd::level() < crate::simd::Level::Avx2 {
            eprintln!("the_simd_vertex_batch_equals_three_scalar_draws: skipped, no AVX2 on this CPU");
            return;
        }
        for (spp, block) in [1u32, 2, 16, 24, 64, 100, 256, 1000].into_iter().flat_map(|n| [(n, None), (n, Some(8))]) {
            let fs = FrameSampler::new(SamplerKind::Sobol, 5, 2, spp, 32, 32);
            let fs = block.map_or(fs, |b| fs.with_blocks(b));
            for pixel in 0..64u32 {
                for i in (0..spp).step_by((spp as usize / 8).max(1)) {
                    let mut a = fs.start(pixel % 32, pixel / 32, pixel as u64, i);
                    let mut b = a.clone_for_test();
                    b.avx2 = false;
                    for _ in 0..4 {
                        assert_eq!(a.next_vertex(), b.next_vertex(), "spp {spp} pixel {pixel} sample {i}");
                    }
                    // The camera's number batched with the first vertex's, then the vertex's
                    // own draw; and a draw in between, after which the batch is not used.
                    for between in [false, true] {
                        let mut a = fs.start(pixel % 32, pixel / 32, pixel as u64, i);
                        let mut b = a.clone_for_test();
                        b.avx2 = false;
                        assert_eq!(a.next_2d_then_vertex(), b.next_2d());
                        if between {
                            assert_eq!(a.next_1d(), b.next_1d());
                        }
                        for _ in 0..3 {
                            assert_eq!(a.next_vertex(), b.next_vertex(), "spp {spp} pixel {pixel} {between}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_reused_sampler_draws_what_a_fresh_one_does() {
        // The renderer takes a pixel's samples through one sampler, whose tables persist
        // while the pixel does; a fresh sampler per sample must draw the same numbers, in
        // any order of pixels and samples, and each dimension's shuffle must be a
        // permutation of the pixel's sample indices.
        for kind in [SamplerKind::Sobol, SamplerKind::ZSobol, SamplerKind::Independent] {
            for (spp, block) in [(1u32, None), (24, None), (64, None), (100, Some(8)), (1000, None)] {
                let fs = FrameSampler::new(kind, 4, 2, spp, 16, 16);
                let fs = block.map_or(fs, |b| fs.with_blocks(b));
                let mut reused = Sampler::blank();
                for pixel in [3u32, 3, 200, 3] {
                    let (x, y) = (pixel % 16, pixel / 16);
                    let mut first = Vec::new();
                    for i in (0..spp).rev() {
                        fs.restart(&mut reused, x, y, pixel as u64, i);
                        let mut fresh = fs.start(x, y, pixel as u64, i);
                        for _ in 0..5 {
                            assert_eq!(reused.next_vertex(), fresh.next_vertex(), "{kind:?} spp {spp} {pixel} {i}");
                        }
                        assert_eq!(reused.next_1d(), fresh.next_1d());
                        if kind == SamplerKind::Sobol {
                            let p = fresh.seeds(2)[0];
                            first.push(fresh.padded_index(2, p));
                        }
                    }
                    if kind == SamplerKind::Sobol && block.is_none() {
                        first.sort_unstable();
                        assert_eq!(first, (0..spp).collect::<Vec<_>>());
                    }
                }
            }
        }
    }

    #[test]
    fn zsobol_neighbours_draw_different_points() {
        let fs = FrameSampler::new(SamplerKind::ZSobol, 0, 0, 4, 64, 64);
        let a: Vec<(f32, f32)> = (0..4).map(|i| fs.start(10, 10, 650, i).next_2d()).collect();
        let b: Vec<(f32, f32)> = (0..4).map(|i| fs.start(11, 10, 651, i).next_2d()).collect();
        assert!(a.iter().all(|p| !b.contains(p)));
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
