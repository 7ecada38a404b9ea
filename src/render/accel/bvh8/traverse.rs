//! Closest-hit and any-hit traversal: a stack of children ordered by entry distance, children
//! prefetched as they are pushed.

use std::mem::MaybeUninit;

use glam::Vec3;

#[cfg(target_arch = "x86_64")]
use super::kernels::Avx2;
use super::kernels::{Kernels, Portable};
use super::layout::*;
use super::{Bvh8, Isa, RawHit};

impl Bvh8 {
    /// Closest hit with t in [0, tmax).
    #[inline]
    pub fn intersect(&self, o: Vec3, d: Vec3, tmax: f32) -> Option<RawHit> {
        match self.isa {
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(k) => unsafe { self.intersect_avx2(k, o, d, tmax) },
            Isa::Portable => self.intersect_with(Portable, &Ray8::new(o, d), tmax),
        }
    }

    /// Whether any triangle lies at t in [0, tmax].
    #[inline]
    pub fn occluded(&self, o: Vec3, d: Vec3, tmax: f32) -> bool {
        // Accept t == tmax, as obvhs's miss query does.
        let tmax = tmax.next_up();
        match self.isa {
            // SAFETY: the token proves the CPU has AVX2 and FMA.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2(k) => unsafe { self.occluded_avx2(k, o, d, tmax) },
            Isa::Portable => self.occluded_with(Portable, &Ray8::new(o, d), tmax),
        }
    }

    /// The traversal compiled for AVX2, so that its kernels inline.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn intersect_avx2(&self, k: Avx2, o: Vec3, d: Vec3, tmax: f32) -> Option<RawHit> {
        self.intersect_with(k, &Ray8::new(o, d), tmax)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn occluded_avx2(&self, k: Avx2, o: Vec3, d: Vec3, tmax: f32) -> bool {
        self.occluded_with(k, &Ray8::new(o, d), tmax)
    }

    #[inline(always)]
    fn intersect_with<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32) -> Option<RawHit> {
        let n = self.depth * 7 + 1;
        match (self.qnodes.is_empty(), n <= STACK) {
            (true, true) => self.closest(k, &self.nodes, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (false, true) => self.closest(k, &self.qnodes, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (true, false) => self.closest(k, &self.nodes, ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
            (false, false) => self.closest(k, &self.qnodes, ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
        }
    }

    #[inline(always)]
    fn occluded_with<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32) -> bool {
        let n = self.depth * 7 + 1;
        match (self.qnodes.is_empty(), n <= STACK) {
            (true, true) => self.any(k, &self.nodes, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (false, true) => self.any(k, &self.qnodes, ray, tmax, &mut [const { MaybeUninit::uninit() }; STACK]),
            (true, false) => self.any(k, &self.nodes, ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
            (false, false) => self.any(k, &self.qnodes, ray, tmax, &mut vec![MaybeUninit::uninit(); n]),
        }
    }

    #[inline(always)]
    fn closest<K: Kernels, N: WideNode>(
        &self,
        k: K,
        nodes: &[N],
        ray: &Ray8,
        tmax: f32,
        stack: &mut [MaybeUninit<(u32, f32)>],
    ) -> Option<RawHit> {
        let mut best: Option<RawHit> = None;
        let mut tmax = tmax;
        let mut sp = 0usize;
        let mut cur = 0u32;
        loop {
            if cur & LEAF == 0 {
                let node = &nodes[cur as usize];
                let mut tn = [0f32; 8];
                let mut m = node.hits(k, ray, tmax, &mut tn);
                if m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    if m == 0 {
                        cur = node.child(i);
                        continue;
                    }
                    // Two or more: push them all, nearest on top (insertion sort of <= 8).
                    // Their fetches are started now, so that the misses overlap with the work
                    // on the nearest instead of each stalling when it is popped.
                    self.prefetch(nodes, node.child(i));
                    let mut rest = m;
                    while rest != 0 {
                        self.prefetch(nodes, node.child(rest.trailing_zeros() as usize));
                        rest &= rest - 1;
                    }
                    let base = sp;
                    stack[sp].write((node.child(i), tn[i]));
                    sp += 1;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let e = (node.child(i), tn[i]);
                        let mut j = sp;
                        // SAFETY: j - 1 < sp: slots below the stack pointer are written (pushes
                        // write stack[sp] before sp grows; this sort only moves written slots).
                        while j > base && unsafe { read(stack, j - 1) }.1 < e.1 {
                            stack[j] = stack[j - 1];
                            j -= 1;
                        }
                        stack[j].write(e);
                        sp += 1;
                    }
                    sp -= 1;
                    // SAFETY: sp was decremented from a pushed slot, so stack[sp] is written.
                    cur = unsafe { read(stack, sp) }.0;
                    continue;
                }
            } else {
                let (first, count) = leaf_range(cur);
                for p in &self.packs[first..first + count] {
                    if let Some(h) = k.tri4_closest(p, ray, tmax) {
                        tmax = h.0;
                        best = Some(h);
                    }
                }
            }
            // Pop the nearest entry that still starts before the closest hit.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                // SAFETY: as above: sp < the count of pushed, written slots.
                let (c, t) = unsafe { read(stack, sp) };
                if t < tmax {
                    cur = c;
                    break;
                }
            }
        }
    }

    /// Starts loading child c: a node, or the first pack of a leaf.
    #[inline(always)]
    fn prefetch<N>(&self, nodes: &[N], c: u32) {
        let (p, bytes) = if c & LEAF == 0 {
            (nodes.as_ptr().wrapping_add(c as usize).cast::<u8>(), size_of::<N>())
        } else {
            (self.packs.as_ptr().wrapping_add(leaf_range(c).0).cast::<u8>(), size_of::<Tri4>())
        };
        for off in (0..bytes).step_by(64) {
            prefetch_line(p.wrapping_add(off));
        }
    }

    #[inline(always)]
    fn any<K: Kernels, N: WideNode>(
        &self,
        k: K,
        nodes: &[N],
        ray: &Ray8,
        tmax: f32,
        stack: &mut [MaybeUninit<u32>],
    ) -> bool {
        let mut sp = 0usize;
        let mut cur = 0u32;
        loop {
            if cur & LEAF == 0 {
                let node = &nodes[cur as usize];
                let mut tn = [0f32; 8];
                let mut m = node.hits(k, ray, tmax, &mut tn);
                if m.count_ones() > 1 {
                    // As in closest: all but the last pushed wait on the stack, so start their loads.
                    let mut rest = m;
                    while rest != 0 {
                        self.prefetch(nodes, node.child(rest.trailing_zeros() as usize));
                        rest &= rest - 1;
                    }
                }
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    m &= m - 1;
                    stack[sp].write(node.child(i));
                    sp += 1;
                }
            } else {
                let (first, count) = leaf_range(cur);
                if self.packs[first..first + count].iter().any(|p| k.tri4_closest(p, ray, tmax).is_some()) {
                    return true;
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            // SAFETY: sp < the count of pushed (written) slots.
            cur = unsafe { read(stack, sp) };
        }
    }
}

/// The two node layouts' common face for the traversal loops.
trait WideNode {
    /// Bit s set when the ray enters child s's box at t <= tmax; tn gets the entry distances.
    fn hits<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32;
    fn child(&self, s: usize) -> u32;
}

impl WideNode for Node {
    #[inline(always)]
    fn hits<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        k.node_hits(self, ray, tmax, tn)
    }
    #[inline(always)]
    fn child(&self, s: usize) -> u32 {
        self.child[s]
    }
}

impl WideNode for QNode {
    #[inline(always)]
    fn hits<K: Kernels>(&self, k: K, ray: &Ray8, tmax: f32, tn: &mut [f32; 8]) -> u32 {
        k.qnode_hits(self, ray, tmax, tn)
    }
    #[inline(always)]
    fn child(&self, s: usize) -> u32 {
        self.child[s]
    }
}

/// A hint only: prefetching an address never faults, so any pointer will do.
#[inline(always)]
pub(super) fn prefetch_line(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is in every x86_64 target; a prefetch does not access memory architecturally.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Stack entry i. The traversal stacks are left uninitialised: zeroing 1 KB per ray was 3%
/// of the incoherent-ray time on bunny-1m in a profile.
///
/// # Safety
///
/// `stack[i]` must have been written.
#[inline(always)]
unsafe fn read<T: Copy>(stack: &[MaybeUninit<T>], i: usize) -> T {
    // SAFETY: the caller guarantees the slot was written.
    unsafe { stack[i].assume_init() }
}
