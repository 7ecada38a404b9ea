//! Deterministic sample generation. Every number is a pure function of
//! (seed, frame, pixel, sample index, dimension): no state crosses pixels or threads,
//! so images are bit-identical whatever the thread count or tile order, and a frame
//! renders the same alone as within a sequence.
//!
//! Four samplers (docs/sampling.md has their error-vs-spp curves):
//! - `sobol` (default): pbrt-v4's `PaddedSobolSampler`: each pair of dimensions is the 2D
//!   Sobol (0,2)-sequence, Owen-scrambled per dimension by Burley's (2020) hash, with the
//!   sample index shuffled per pair by a random permutation of the pixel's 0..spp (two of a
//!   pool's permutations composed, picked per pixel and pair: `pool.rs`), so dimensions are
//!   decorrelated while each pair stays a (0,m,2)-net over a pixel's 2^m samples;
//! - `zsobol`: pbrt-v4's `ZSobolSampler` (Ahmed and Wonka 2020): one global Sobol sequence
//!   indexed along a Morton curve over the pixels with randomly permuted base-4 digits, so
//!   neighbouring pixels' errors are negatively correlated (blue-noise error);
//! - `pmj02`: the same padding over a progressive multi-jittered (0,2) sequence
//!   (Christensen et al. 2018) in place of the Sobol pair (`pmj02.rs`);
//! - `independent`: a hash per number (Mitsuba's `independent`).
//!
//! The Sobol hot path is branch-free: the second Sobol dimension's generator matrix (Pascal's
//! triangle mod 2) is applied in five shift-and-xor steps, not a loop over index bits whose
//! random branches the processor mispredicts. Burley's cheaper index shuffle
//! (a nested uniform scramble of the index bits, as Cycles does) was tried and dropped: on
//! the deep glass paths of `scenes/materials/spheres-envmap` at 256 spp its masked RMSE over
//! seeds 1-4 was 0.090, 0.065, 0.049, 0.105 where a true permutation (Kensler's, then)
//! gives 0.068, 0.048, 0.047, 0.069 (and the independent sampler 0.048, 0.082, 0.075,
//! 0.067). A vertex's three 2D numbers come in one call (`next_vertex`), in AVX2 lanes
//! where the CPU has them; the camera's and the first vertex's, which every sample draws, are
//! computed for all of a pixel's samples at once, eight samples to a lane set.
//!
//! Here: the samplers' streams and the per-pixel tables; `sobol.rs`: the Sobol, Owen and
//! permutation primitives; `avx2.rs`: the vertex batch in AVX2 lanes; `tests.rs`.

pub use crate::math::mix64;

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
mod pmj02;
mod pool;
mod sobol;

use sobol::*;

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
    /// Sobol and pmj02: the sample indices are shuffled within blocks of `block` samples (`spp` itself
    /// unless sampling is adaptive), the blocks in a nested-uniform order over `block_bits`.
    block: u32,
    block_log2: u32,
    block_bits: u32,
    /// Sobol and pmj02 up to `TABLE_SPP` samples: the pools of permutations of 0..spp and of
    /// 0..block that the index shuffles are composed from (`pool.rs`; empty where unused).
    pool: &'static [u16],
    block_pool: &'static [u16],
}

impl FrameSampler {
    pub fn new(kind: SamplerKind, seed: u64, frame: i64, spp: u32, width: u32, height: u32) -> Self {
        let log2_spp = spp.max(1).next_power_of_two().trailing_zeros();
        let res = width.max(height).max(1).next_power_of_two();
        let base4_digits = res.trailing_zeros() + log2_spp.div_ceil(2);
        let avx2 = crate::simd::level() >= crate::simd::Level::Avx2;
        let spp = spp.max(1);
        let frame_key = hash(&[seed, frame as u64]);
        let padded = matches!(kind, SamplerKind::Sobol | SamplerKind::Pmj02) && spp <= TABLE_SPP;
        let pool = if padded { pool::of(spp) } else { &[] };
        FrameSampler {
            kind,
            frame_key,
            spp,
            log2_spp,
            base4_digits,
            avx2,
            block: spp,
            block_log2: 0,
            block_bits: 0,
            pool,
            block_pool: &[],
        }
    }

    /// For adaptive sampling, which stops a pixel after `block` x 2^k samples (`block` a
    /// power of two): every such prefix of a pixel's samples must be a well-stratified set,
    /// which a shuffle of all `spp` indices (the non-adaptive one) does not give — its first 16 of
    /// 256 samples are 16 random points of the sequence. So the indices are shuffled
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
            if !self.pool.is_empty() {
                self.block_pool = pool::of(block);
            }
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
                pool: self.pool,
                block_pool: self.block_pool,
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

/// A sample's place in its stream (`Sampler::position`).
#[derive(Debug, Clone, Copy)]
pub struct StreamPosition {
    dim: u32,
    ahead: [(f32, f32); 3],
    ahead_dim: u32,
}

impl StreamPosition {
    /// The next dimension the stream draws.
    pub fn dim(&self) -> u32 {
        self.dim
    }

    /// The next vertex's numbers if the camera's draw took them already
    /// (`next_2d_then_vertex`): what `next_vertex` returns next.
    pub fn ahead(&self) -> Option<[(f32, f32); 3]> {
        (self.ahead_dim == self.dim).then_some(self.ahead)
    }

    /// The place after `next_vertex` took the numbers `ahead` gives.
    pub fn skip_ahead(self) -> StreamPosition {
        StreamPosition { dim: self.dim + 3, ahead_dim: u32::MAX, ..self }
    }

    /// The place after `n` dimensions drawn elsewhere (`Sampler::vertex_x8`), nothing ahead.
    pub fn advanced(self, n: u32) -> StreamPosition {
        StreamPosition { dim: self.dim + n, ..self }
    }
}

/// What the padded Sobol sampler computes once per pixel and dimension rather than once per
/// sample: the dimension's hash seeds, whose first also picks the dimension's shuffle of the
/// pixel's sample indices from the process's pool (`pool.rs`). Built lazily, a dimension at a
/// time as the first of the pixel's samples reaches it (a sample uses its dimensions in
/// order, so the built ones are a prefix). The pool makes the shuffle two loads, where
/// Kensler's permutation per sample walks a cycle (mispredicted for an spp that is not a
/// power of two) and a Fisher-Yates shuffle per pixel and dimension hashes per entry. (Above
/// `TABLE_SPP` samples per pixel the shuffle stays Kensler's, per sample.)
///
/// With adaptive sampling the shuffle is per block (`FrameSampler::with_blocks`), and a
/// pixel's samples come in rounds of consecutive samples, so each dimension keeps the block
/// its last sample was in: the block's place and the pick of its indices' shuffle, redone
/// when a sample reaches the next block, not per sample.
#[derive(Debug, Default)]
struct PixelTable {
    /// The table belongs to the sampler's pixel (cleared when it moves to another).
    valid: bool,
    /// Per dimension: the permutation seed p (its low 16 bits pick the shuffle), and the
    /// Owen seeds of x and y.
    seeds: Vec<[u32; 3]>,
    /// Adaptive sampling, per dimension: the block its shuffle is of (`u32::MAX`: none
    /// yet), that block's place, and the pick of the shuffle of its indices from the block
    /// pool.
    blocks: Vec<BlockShuffle>,
    /// Per sample, its first four 2D numbers (the camera's and the first vertex's, which every
    /// sample draws), computed for all of the pixel's samples at once in AVX2 lanes when its
    /// first sample draws them (`Sampler::next_2d_then_vertex`); empty until then.
    first: Vec<[(f32, f32); 4]>,
}

/// One dimension's shuffle of one block of a pixel's samples (adaptive sampling).
#[derive(Debug, Clone, Copy)]
struct BlockShuffle {
    block: u32,
    place: u32,
    pick: (u32, u32),
}

/// The most samples per pixel whose shuffles come from a pool (u16 entries, 32 MiB a pool
/// at most).
const TABLE_SPP: u32 = 1 << 16;

impl PixelTable {
    fn clear(&mut self) {
        self.valid = true;
        self.seeds.clear();
        self.blocks.clear();
        self.first.clear();
    }
}

/// A Fisher-Yates shuffle of `a` from the top, driven by the hash `h`; each step's index by a
/// multiply-high of 32 random bits (Lemire), two steps per 64-bit hash. The bias, below
/// 2^-32 * n, is far under anything a render can show. The swaps go unchecked, two to a hash
/// without a test between them (the same permutation as with `swap` and a test per step). It
/// makes the permutation pools (`pool.rs`).
fn shuffle(a: &mut [u16], h: u64) {
    let mut state = h ^ 0x5851_F42D_4C95_7F2D;
    let mut k = a.len();
    let p = a.as_mut_ptr();
    // Swaps entry k - 1 with one below k; needs 1 <= k <= a.len().
    let step = |k: usize, half: u32| {
        let j = ((half as u64 * k as u64) >> 32) as usize;
        // SAFETY: j = floor(half k / 2^32) < k and k <= a.len(), so both entries are in `a`,
        // which `p` borrows mutably for the whole shuffle.
        unsafe {
            let x = *p.add(k - 1);
            *p.add(k - 1) = *p.add(j);
            *p.add(j) = x;
        }
    };
    while k > 2 {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let r = mix64(state);
        step(k, r as u32);
        step(k - 1, (r >> 32) as u32);
        k -= 2;
    }
    if k == 2 {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        step(2, mix64(state) as u32);
    }
}

/// Point `j` of the pmj02 sequence, each coordinate Owen-scrambled (nested uniform, on the
/// bit-reversed value as for the Sobol pair) by its seed; past the table, the table again
/// under seeds mixed with the block number.
#[inline]
fn pmj02_point(j: u32, sx: u32, sy: u32) -> (u32, u32) {
    let (block, k) = (j as usize / pmj02::LEN, j as usize % pmj02::LEN);
    let (sx, sy) = if block == 0 {
        (sx, sy)
    } else {
        let h = lowbias32(sx ^ (block as u32).wrapping_mul(0x9E37_79B9));
        (h, lowbias32(h ^ sy))
    };
    let [x, y] = pmj02::table()[k];
    (owen_core(x.reverse_bits(), sx).reverse_bits(), owen_core(y.reverse_bits(), sy).reverse_bits())
}

/// `dimension_x8` of samples `first..first + 8` under the shuffle `pick` of `pool`, the pool of
/// 0..n: gathered where all eight are the pixel's, else a lane at a time, the lanes past
/// the pixel's samples repeating its last (filler).
///
/// # Safety
/// The CPU must have AVX2 (`Sampler::avx2`); `pool` is `pool::of(n)` and `pick` is `pool::pick(_, n)`.
#[cfg(target_arch = "x86_64")]
#[inline]
unsafe fn pool_x8(pool: &[u16], n: u32, pick: (u32, u32), first: u32, sx: u32, sy: u32, out: &mut [f32; 16]) {
    if first + 8 <= n {
        // SAFETY: the caller guarantees AVX2; first + 8 <= n, so B's eight entries are in
        // the pool, and each A entry with the one after it too (`pool::of`).
        unsafe { avx2::pool_dimension_x8(pool, pick, first, 0, sx, sy, out) }
    } else {
        let j = std::array::from_fn(|l| pool::element(pool, pick, (first + l as u32).min(n - 1)));
        // SAFETY: the caller guarantees AVX2.
        unsafe { avx2::dimension_x8(&j, sx, sy, out) }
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
    pool: &'static [u16],
    block_pool: &'static [u16],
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
            pool: &[],
            block_pool: &[],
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
        for dd in self.table.seeds.len() as u32..=d {
            let h = self.dim_hash(dd);
            let (p, sx) = (h as u32, (h >> 32) as u32);
            self.table.seeds.push([p, sx, lowbias32(sx ^ p)]);
        }
    }

    /// The Sobol index of this sample in the pair of dimensions `d` whose permutation seed is
    /// `p`: a shuffle of the pixel's sample indices (see `FrameSampler::with_blocks`).
    #[inline]
    fn padded_index(&mut self, d: u32, p: u32) -> u32 {
        let i = self.index as u32;
        if self.block == self.spp {
            if self.spp > TABLE_SPP {
                return permutation_element(i, self.spp, p);
            }
            return pool::element(self.pool, pool::pick(p, self.spp), i);
        }
        let (b, r) = (i >> self.block_log2, i & (self.block - 1));
        if self.spp > TABLE_SPP {
            return (self.block_place(b, p) << self.block_log2)
                | permutation_element(r, self.block, p ^ b.wrapping_mul(0x9E37_79B9));
        }
        let s = self.block_shuffle(d as usize, b, p);
        (s.place << self.block_log2) | pool::element(self.block_pool, s.pick, r)
    }

    /// Dimension `d`'s shuffle of block `b`, whose permutation seed is `p`.
    #[inline]
    fn block_shuffle(&mut self, d: usize, b: u32, p: u32) -> BlockShuffle {
        match self.table.blocks.get(d) {
            Some(&s) if s.block == b => s,
            _ => self.build_block(d, b, p),
        }
    }

    /// The place of block `b` among the pixel's blocks: its number's bits Owen-scrambled,
    /// from the top down (see `FrameSampler::with_blocks`).
    #[inline]
    fn block_place(&self, b: u32, p: u32) -> u32 {
        let shift = 32 - self.block_bits;
        let seed = lowbias32(p ^ 0x68e3_1da4);
        owen_core((b << shift).reverse_bits(), seed).reverse_bits() >> shift
    }

    /// Tables block `b` of dimension `d`, whose permutation seed is `p`.
    #[cold]
    #[inline(never)]
    fn build_block(&mut self, d: usize, b: u32, p: u32) -> BlockShuffle {
        if d >= self.table.blocks.len() {
            self.table.blocks.resize(d + 1, BlockShuffle { block: u32::MAX, place: 0, pick: (0, 0) });
        }
        let h = mix64(((p as u64) << 32 | b as u64) ^ 0xB10C_5EED_0000_0000) as u32;
        let s = BlockShuffle { block: b, place: self.block_place(b, p), pick: pool::pick(h, self.block) };
        self.table.blocks[d] = s;
        s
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
            SamplerKind::Pmj02 => {
                let [p, sx, sy] = self.seeds(d);
                to_unit(pmj02_point(self.padded_index(d, p), sx, sy).0)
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

    /// `next_vertex()` of the pixel's samples `first..first + 8` whose streams all stand at
    /// dimension `dim` (with nothing drawn ahead): each dimension of the eight samples at once
    /// in AVX2 lanes (`avx2::dimension_x8`), the same bits; the numbers of dimension `dim + k`
    /// are `[2k]` (x) and `[2k + 1]` (y), a lane each. Lanes past the pixel's samples are
    /// filler. `None` where the sampler cannot (`draws_x8`).
    #[inline]
    pub fn vertex_x8(&mut self, first: u32, dim: u32) -> Option<[[f32; 8]; 6]> {
        #[cfg(target_arch = "x86_64")]
        if self.draws_x8(first) {
            self.seeds(dim + 2);
            let n = self.spp;
            let blocks = self.block != self.spp;
            let mut out = [[0f32; 8]; 6];
            for k in 0..3 {
                let d = (dim + k) as usize;
                let [p, sx, sy] = self.table.seeds[d];
                let mut xy = [0f32; 16];
                if blocks {
                    // Adaptive sampling: the eight are in one block (see `draws_x8`).
                    let (b, r) = (first >> self.block_log2, first & (self.block - 1));
                    let s = self.block_shuffle(d, b, p);
                    // SAFETY: `avx2` is set only where `simd::level()` found AVX2 on this CPU;
                    // r + 8 <= block (`draws_x8`), so B's eight entries are in the block pool,
                    // whose A entries plus one are too (`pool::of`).
                    unsafe {
                        avx2::pool_dimension_x8(self.block_pool, s.pick, r, s.place << self.block_log2, sx, sy, &mut xy)
                    };
                } else {
                    // SAFETY: `draws_x8` holds only where `avx2` is set.
                    unsafe { pool_x8(self.pool, n, pool::pick(p, n), first, sx, sy, &mut xy) };
                }
                out[2 * k as usize].copy_from_slice(&xy[..8]);
                out[2 * k as usize + 1].copy_from_slice(&xy[8..]);
            }
            return Some(out);
        }
        let _ = (first, dim);
        None
    }

    /// Whether `vertex_x8` draws samples `first..first + 8` here: the Sobol sampler with AVX2
    /// and tabled shuffles, and with adaptive sampling's blocks, eight of one block.
    #[inline]
    pub fn draws_x8(&self, first: u32) -> bool {
        cfg!(target_arch = "x86_64")
            && self.kind == SamplerKind::Sobol
            && self.avx2
            && self.spp <= TABLE_SPP
            && (self.block == self.spp || (self.block >= 8 && first.is_multiple_of(8)))
    }

    /// Where the current sample's stream stands: `resume` takes it up there again after
    /// another sample of the same pixel has drawn through this sampler.
    #[inline]
    pub fn position(&self) -> StreamPosition {
        StreamPosition { dim: self.dim, ahead: self.ahead, ahead_dim: self.ahead_dim }
    }

    /// Continues a sample's stream from `p` (its `position`), once `FrameSampler::restart`
    /// has made this sampler the sample's again: the same numbers as if it had gone on
    /// unbroken, without drawing again what came before.
    #[inline]
    pub fn resume(&mut self, p: StreamPosition) {
        (self.dim, self.ahead, self.ahead_dim) = (p.dim, p.ahead, p.ahead_dim);
    }

    /// `next_2d()`, for the camera, when the next draw is the first vertex's `next_vertex()`:
    /// both in one batch (the same bits as drawn apart), whose fourth pair of lanes a vertex
    /// alone leaves empty.
    #[inline]
    pub fn next_2d_then_vertex(&mut self) -> (f32, f32) {
        #[cfg(target_arch = "x86_64")]
        if self.kind == SamplerKind::Sobol && self.avx2 {
            let d = self.dim;
            if d == 0 && self.block == self.spp && self.spp <= TABLE_SPP {
                if self.table.first.is_empty() {
                    self.build_first();
                }
                let [cam, a, b, c] = self.table.first[self.index as usize];
                self.dim += 1;
                (self.ahead, self.ahead_dim) = ([a, b, c], self.dim);
                return cam;
            }
            let [cam, a, b, c] = self.batch(d, true);
            self.dim += 1;
            (self.ahead, self.ahead_dim) = ([a, b, c], self.dim);
            return cam;
        }
        self.next_2d()
    }

    /// Tables dimensions 0..4 of every sample of the pixel (see `PixelTable::first`): eight
    /// samples at a time where `batch` takes one, for numbers that every sample draws.
    #[cfg(target_arch = "x86_64")]
    #[cold]
    #[inline(never)]
    fn build_first(&mut self) {
        self.seeds(3);
        let n = self.spp;
        self.table.first.resize(n as usize, [(0.0, 0.0); 4]);
        for k in 0..4 {
            let [p, sx, sy] = self.table.seeds[k];
            let pick = pool::pick(p, n);
            for (c, first) in self.table.first.chunks_mut(8).enumerate() {
                let mut out = [0f32; 16];
                // SAFETY: `build_first` is called only where `avx2` is set.
                unsafe { pool_x8(self.pool, n, pick, c as u32 * 8, sx, sy, &mut out) };
                for (l, e) in first.iter_mut().enumerate() {
                    e[k] = (out[l], out[8 + l]);
                }
            }
        }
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
            SamplerKind::Pmj02 => {
                let [p, sx, sy] = self.seeds(d);
                let (x, y) = pmj02_point(self.padded_index(d, p), sx, sy);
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
                blocks: self.table.blocks.clone(),
                first: self.table.first.clone(),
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

#[cfg(test)]
mod tests;
