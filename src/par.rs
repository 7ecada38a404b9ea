//! Filling a large buffer in parallel without zeroing it first.
//!
//! `vec![0; n]` of an image-sized buffer is a serial memset, a pass over memory the filter
//! is about to write anyway (and freed memory is reused, so the zeroing is not free):
//! the filters instead write every element once, from rayon tasks, into uninitialised
//! capacity. This is the one place that pattern's `set_len` is argued.

use std::mem::MaybeUninit;

use rayon::prelude::*;

/// A vector of `n` elements written in parallel: `fill(scratch, k, chunk)` writes chunk `k`
/// (elements `k * chunk_len ..`, the last chunk possibly shorter), with a per-task scratch
/// value made by `init`.
///
/// # Safety
///
/// `fill` must write every element of the chunk it is given before it returns (by
/// `MaybeUninit::write`, or through a pointer from the chunk); elements it leaves unwritten
/// would be read as initialised values.
pub(crate) unsafe fn fill<T, S, I, F>(n: usize, chunk_len: usize, init: I, fill: F) -> Vec<T>
where
    T: Send,
    I: Fn() -> S + Sync + Send,
    F: Fn(&mut S, usize, &mut [MaybeUninit<T>]) + Sync + Send,
{
    let mut out = Vec::with_capacity(n);
    out.spare_capacity_mut()[..n]
        .par_chunks_mut(chunk_len.max(1))
        .enumerate()
        .for_each_init(init, |s, (k, chunk)| fill(s, k, chunk));
    // SAFETY: the chunks tile 0..n, and the caller's `fill` wrote every element of each, so
    // all n elements are initialised; capacity is at least n.
    unsafe { out.set_len(n) };
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_element_is_the_one_written() {
        for (n, c) in [(0usize, 3usize), (1, 1), (10, 3), (1000, 7), (4096, 4096)] {
            // SAFETY: the closure writes every element of its chunk.
            let v: Vec<usize> = unsafe {
                super::fill(
                    n,
                    c,
                    || (),
                    |_, k, chunk| {
                        for (i, e) in chunk.iter_mut().enumerate() {
                            e.write(k * c + i);
                        }
                    },
                )
            };
            assert_eq!(v, (0..n).collect::<Vec<_>>());
        }
    }
}
