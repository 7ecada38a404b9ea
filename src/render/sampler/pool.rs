//! The pool of random permutations that the padded samplers' index shuffles are made of.
//!
//! `sobol` and `pmj02` shuffle a pixel's sample indices anew for every pair of dimensions.
//! Shuffling 0..spp for each (pixel, dimension) by Fisher-Yates costs a hash per two entries
//! and the swaps, for every pixel. Instead, one pool of `SIZE` random permutations of 0..n is
//! made per n (once per process: 12 KB at 24 spp, 128 KB at 256) and a (pixel, dimension)
//! takes the composition of two of them, A after B, picked by its hash: 65,536 shuffles for
//! each dimension, each a true permutation (so every pair of dimensions stays a (0,m,2)-net
//! over a pixel's samples), for two loads per number. Two dimensions of one pixel get the
//! same shuffle with probability 1/65,536 per pair (Fisher-Yates: 1/n!), and then only their
//! indices coincide: their Owen scrambles stay their own. docs/sampling.md has the error
//! against spp before and after.

use std::sync::Mutex;

use super::hash;

/// Permutations per pool: each pick is two bytes of the dimension's hash.
pub(super) const SIZE: usize = 256;

/// `SIZE` permutations of 0..n, the k-th at `[k * n..(k + 1) * n]`, and one spare entry (so
/// that a 4-byte gather of any entry stays in the pool: `avx2::pool_dimension_x8`); n at
/// most 65,536 (the entries are u16). Made on first use and kept for the process (one pool per n that a
/// render asks for: the samples per pixel, and adaptive sampling's block).
pub(super) fn of(n: u32) -> &'static [u16] {
    debug_assert!((1..=1 << 16).contains(&n));
    static POOLS: Mutex<Vec<(u32, &'static [u16])>> = Mutex::new(Vec::new());
    // A panic elsewhere while the lock was held leaves the list valid: take it anyway.
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(&(_, pool)) = pools.iter().find(|(m, _)| *m == n) {
        return pool;
    }
    let len = n as usize;
    let mut v = Vec::with_capacity(SIZE * len + 1);
    for k in 0..SIZE as u64 {
        let base = v.len();
        v.extend((0..n).map(|i| i as u16));
        super::shuffle(&mut v[base..], hash(&[0x9001_5EED, n as u64, k]));
    }
    v.push(0);
    // Kept for the process: a render's samplers hold it without a lifetime or a count.
    let pool: &'static [u16] = Box::leak(v.into_boxed_slice());
    pools.push((n, pool));
    pool
}

/// The two permutations of a pool of n-entry permutations that the shuffle seed `p` takes,
/// as offsets into the pool: A from its low byte, B from the next.
#[inline]
pub(super) fn pick(p: u32, n: u32) -> (u32, u32) {
    ((p & 0xFF) * n, (p >> 8 & 0xFF) * n)
}

/// Entry `i` (below n) of the shuffle A after B that `pick` chose: A[B[i]].
#[inline]
pub(super) fn element(pool: &[u16], (a, b): (u32, u32), i: u32) -> u32 {
    pool[a as usize + pool[(b + i) as usize] as usize] as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pools_entries_are_permutations_and_its_shuffles_differ() {
        for n in [1u32, 2, 3, 24, 64, 100] {
            let pool = of(n);
            assert_eq!(pool.len(), SIZE * n as usize + 1);
            assert!(std::ptr::eq(pool, of(n)), "one pool per n");
            for p in [0u32, 1, 0x1234, 0xFFFF, 0xDEAD_BEEF] {
                let ab = pick(p, n);
                let mut seen = vec![false; n as usize];
                for i in 0..n {
                    let j = element(pool, ab, i) as usize;
                    assert!(!seen[j], "n {n} p {p:#x}: {j} twice");
                    seen[j] = true;
                }
            }
        }
        // The 65,536 picks of a 24-entry pool: as good as all distinct shuffles.
        let pool = of(24);
        let mut shuffles: Vec<Vec<u32>> =
            (0..1 << 16).map(|p| (0..24).map(|i| element(pool, pick(p, 24), i)).collect()).collect();
        shuffles.sort_unstable();
        shuffles.dedup();
        assert!(shuffles.len() > 65_000, "{} distinct shuffles", shuffles.len());
    }
}
