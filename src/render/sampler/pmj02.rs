//! The `pmj02` sampler's point set: one progressive multi-jittered (0,2) sequence
//! (Christensen, Kensler and Kilpatrick 2018), generated once per process from a fixed seed.
//! Every prefix of 2^m points is a (0, m, 2)-net: each elementary interval of area 2^-m
//! (1 x 2^m, 2 x 2^(m-1), ..., 2^m x 1) holds exactly one point. The sampler gives each
//! pixel and pair of dimensions its own copy, Owen-scrambled (which keeps every net a net)
//! with its indices shuffled, as `sobol` does with the Sobol pair (`mod.rs`).
//!
//! The construction is the paper's: going from N to 2N points, new point N + i goes into the
//! cell of old point i in the squarest N-cell grid (the diagonally opposite half of it, which
//! the finer intervals then force), at a place drawn uniformly among the 2N-resolution
//! positions whose elementary intervals are all still empty, and uniformly within it. It
//! has never run out of places (30 seeds to 2,048 points, tried once; the tests generate 4
//! seeds to 1,024 and the table); if it did, the level would be drawn again. Points are 0.32 fixed-point numbers. No crate does this (the `pmj`
//! crate is not in this registry); the 4,096 points are made once per process.

use std::sync::OnceLock;

use super::mix64;

/// Points in the table; a sample index past it takes the table again, scrambled anew
/// (`Sampler::next_2d`), so more samples are unions of independently scrambled nets.
pub(super) const LEN: usize = 1 << 12;

/// The process's sequence.
pub(super) fn table() -> &'static [[u32; 2]] {
    static TABLE: OnceLock<Vec<[u32; 2]>> = OnceLock::new();
    TABLE.get_or_init(|| generate(LEN, 0x504D_4A30_3262_6B65))
}

/// Random 32-bit words from a counter (SplitMix64).
struct Rng(u64);

impl Rng {
    fn word(&mut self) -> u32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        (mix64(self.0) >> 32) as u32
    }

    /// Uniform in 0..n (Lemire's multiply-high; its bias, under n / 2^32, is immaterial).
    fn below(&mut self, n: usize) -> usize {
        ((self.word() as u64 * n as u64) >> 32) as usize
    }
}

/// Which elementary intervals at resolution 2^r (area 2^-r) hold a point: for each split
/// a + b = r, a bit per cell (2^a columns, 2^b rows).
struct Occupied {
    r: u32,
    cells: Vec<Vec<bool>>,
}

impl Occupied {
    fn new(r: u32) -> Occupied {
        Occupied { r, cells: vec![vec![false; 1 << r]; r as usize + 1] }
    }

    /// The cell of split a holding the point whose 2^r-strata are (x, y).
    #[inline]
    fn cell(&self, a: u32, x: u32, y: u32) -> usize {
        let b = self.r - a;
        (((x >> b) << b) | (y >> a)) as usize
    }

    fn free(&self, x: u32, y: u32) -> bool {
        (0..=self.r).all(|a| !self.cells[a as usize][self.cell(a, x, y)])
    }

    fn mark(&mut self, p: [u32; 2]) {
        let (x, y) = (p[0] >> (32 - self.r), p[1] >> (32 - self.r));
        for a in 0..=self.r {
            let c = self.cell(a, x, y);
            self.cells[a as usize][c] = true;
        }
    }
}

/// The top `bits` bits of a 0.32 fixed-point value: its stratum among 2^bits.
#[inline]
fn top(v: u32, bits: u32) -> u32 {
    if bits == 0 { 0 } else { v >> (32 - bits) }
}

/// The first `n` points of the sequence drawn from `seed`.
pub(super) fn generate(n: usize, seed: u64) -> Vec<[u32; 2]> {
    let mut rng = Rng(seed);
    let mut p = Vec::with_capacity(n);
    p.push([rng.word(), rng.word()]);
    let mut places = Vec::new();
    let mut m = 0u32;
    while p.len() < n {
        let half = 1usize << m;
        // 2N = 2^r points: strata of 2^r per axis. Old point i's cell in the squarest grid
        // of N cells has 2^a0 columns and 2^b0 rows.
        let r = m + 1;
        let (a0, b0) = (r / 2, m / 2);
        'level: loop {
            let mut occupied = Occupied::new(r);
            p.iter().for_each(|&q| occupied.mark(q));
            for i in 0..half.min(n - half) {
                let (cx, cy) = (top(p[i][0], a0), top(p[i][1], b0));
                let (xs, ys) = (r - a0, r - b0);
                places.clear();
                for dx in 0..1u32 << xs {
                    let x = (cx << xs) | dx;
                    // The 2^r x 1 split first: most columns are taken.
                    if occupied.cells[r as usize][x as usize] {
                        continue;
                    }
                    for dy in 0..1u32 << ys {
                        let y = (cy << ys) | dy;
                        if occupied.free(x, y) {
                            places.push((x, y));
                        }
                    }
                }
                if places.is_empty() {
                    p.truncate(half);
                    continue 'level;
                }
                let (x, y) = places[rng.below(places.len())];
                let q = [(x << (32 - r)) | (rng.word() >> r), (y << (32 - r)) | (rng.word() >> r)];
                occupied.mark(q);
                p.push(q);
            }
            break;
        }
        m += 1;
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether the 2^m points are a (0, m, 2)-net.
    fn is_net(p: &[[u32; 2]]) -> bool {
        let m = p.len().trailing_zeros();
        (0..=m).all(|a| {
            let mut seen = vec![false; p.len()];
            p.iter().all(|q| {
                let c = ((top(q[0], a) << (m - a)) | top(q[1], m - a)) as usize;
                !std::mem::replace(&mut seen[c], true)
            })
        })
    }

    #[test]
    fn every_power_of_two_prefix_is_a_net() {
        for seed in 0..4 {
            let p = generate(1024, seed);
            for m in 0..=10 {
                assert!(is_net(&p[..1 << m]), "seed {seed}: the first {} points", 1 << m);
            }
        }
        // The table's every aligned block of 2^m points is a net too (the construction does
        // not promise it, but it holds, and adaptive sampling's blocks use it).
        let t = table();
        assert_eq!(t.len(), LEN);
        for m in 0..=12 {
            for (b, block) in t.chunks(1 << m).enumerate() {
                assert!(is_net(block), "points {} + {}", b << m, 1 << m);
            }
        }
        // The check can fail: two points in one half are no net.
        assert!(!is_net(&[t[0], t[0]]));
    }

    #[test]
    fn progressive_in_between() {
        // Between powers of two the prefix is still stratified in the squarest grid of N
        // cells: the first N + k points put one or two in each (new point N + i shares old
        // point i's cell).
        let t = table();
        for n in [24usize, 48, 96, 100, 768] {
            let m = (n.next_power_of_two() / 2).trailing_zeros();
            let (a, b) = (m.div_ceil(2), m / 2);
            let mut c = vec![0u32; 1 << m];
            for q in &t[..n] {
                c[(((q[0] >> (32 - a)) << b) | (q[1] >> (32 - b))) as usize] += 1;
            }
            assert!(c.iter().all(|&k| (1..=2).contains(&k)), "{n}: {c:?}");
        }
    }

    #[test]
    fn the_same_seed_draws_the_same_sequence() {
        assert_eq!(generate(300, 7), generate(300, 7));
        assert_ne!(generate(300, 7), generate(300, 8));
        assert_eq!(&generate(LEN, 0x504D_4A30_3262_6B65)[..], table());
    }
}
