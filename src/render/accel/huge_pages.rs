//! A fixed-length array in memory the kernel is asked to back with 2 MB pages, for the
//! BVH's nodes and triangle packs. Incoherent rays into a large mesh touch those arrays at
//! random: with 4 KB pages nearly every node and pack fetch is also a TLB miss (a two-level
//! page walk under a hypervisor). Embree asks for the same (`madvise(MADV_HUGEPAGE)` in its
//! `os_malloc`). Linux only; elsewhere, and for arrays under 2 MB, it is a plain allocation.

use std::alloc::{Layout, alloc, dealloc, handle_alloc_error};
use std::ops::{Deref, DerefMut};
use std::ptr::NonNull;

const HUGE_PAGE: usize = 2 << 20;

pub struct HugePageBuf<T: Copy> {
    ptr: NonNull<T>,
    len: usize,
    layout: Layout,
}

// SAFETY: the buffer owns its elements as a Vec does (no sharing of the pointer), so sending
// it sends the elements.
unsafe impl<T: Copy + Send> Send for HugePageBuf<T> {}
// SAFETY: &HugePageBuf gives only &[T], so sharing it shares the elements.
unsafe impl<T: Copy + Sync> Sync for HugePageBuf<T> {}

impl<T: Copy> HugePageBuf<T> {
    pub fn from_slice(items: &[T]) -> HugePageBuf<T> {
        let bytes = std::mem::size_of_val(items);
        if bytes == 0 {
            return HugePageBuf { ptr: NonNull::dangling(), len: items.len(), layout: Layout::new::<()>() };
        }
        let huge = bytes >= HUGE_PAGE;
        // Huge arrays are rounded up to whole aligned 2 MB pages, so that every page can be huge.
        let layout = if huge {
            Layout::from_size_align(bytes.next_multiple_of(HUGE_PAGE), HUGE_PAGE)
        } else {
            Layout::from_size_align(bytes, std::mem::align_of::<T>())
        }
        .expect("array size overflows isize");
        // SAFETY: the layout has a non-zero size; the pointer is checked below.
        let raw = unsafe { alloc(layout) };
        let Some(ptr) = NonNull::new(raw as *mut T) else { handle_alloc_error(layout) };
        if huge {
            advise_huge_pages(raw, layout.size());
        }
        // SAFETY: the allocation holds items.len() T's, is aligned for T and does not overlap items.
        // The advice is given before this first write, so the faults take huge pages.
        unsafe { std::ptr::copy_nonoverlapping(items.as_ptr(), ptr.as_ptr(), items.len()) };
        HugePageBuf { ptr, len: items.len(), layout }
    }
}

#[cfg(target_os = "linux")]
fn advise_huge_pages(ptr: *mut u8, bytes: usize) {
    // Only advice: where the kernel has transparent huge pages off, the pages stay 4 KB.
    // SAFETY: [ptr, ptr + bytes) is one live allocation, aligned to the page size.
    unsafe { libc::madvise(ptr.cast(), bytes, libc::MADV_HUGEPAGE) };
}

#[cfg(not(target_os = "linux"))]
fn advise_huge_pages(_ptr: *mut u8, _bytes: usize) {}

impl<T: Copy> Drop for HugePageBuf<T> {
    fn drop(&mut self) {
        if self.layout.size() != 0 {
            // SAFETY: allocated in from_slice with this layout.
            unsafe { dealloc(self.ptr.as_ptr().cast(), self.layout) };
        }
    }
}

impl<T: Copy> Deref for HugePageBuf<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: ptr holds len initialised T's (or is dangling with len * size 0).
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Copy> DerefMut for HugePageBuf<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as in deref, and &mut self is unique.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl<'a, T: Copy> IntoIterator for &'a HugePageBuf<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<T: Copy> Clone for HugePageBuf<T> {
    fn clone(&self) -> Self {
        HugePageBuf::from_slice(self)
    }
}

impl<T: Copy> Default for HugePageBuf<T> {
    fn default() -> Self {
        HugePageBuf::from_slice(&[])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_what_it_was_given() {
        for n in [0usize, 1, 7, (HUGE_PAGE / 16) + 3] {
            let v: Vec<[u32; 4]> = (0..n as u32).map(|i| [i, i ^ 5, i * 3, !i]).collect();
            let mut b = HugePageBuf::from_slice(&v);
            assert_eq!(&b[..], &v[..]);
            let c = b.clone();
            if n > 0 {
                b[n - 1] = [1, 2, 3, 4];
                assert_eq!(c[n - 1], v[n - 1]);
            }
        }
    }
}
