//! Test helpers shared by the workspace's crates (dev-dependency only).
//!
//! [`Counting`] counts the allocations of the calling thread, so that a test can check a
//! solve or a prediction allocates nothing once its workspace exists. A test binary installs
//! it and measures with [`allocations`]:
//!
//! ```
//! #[global_allocator]
//! static ALLOC: atoc_test_support::Counting = atoc_test_support::Counting;
//!
//! let mut buf = Vec::with_capacity(4);
//! let ((), n) = atoc_test_support::allocations(|| buf.extend_from_slice(&[1, 2, 3]));
//! assert_eq!(n, 0, "within capacity");
//! let ((), n) = atoc_test_support::allocations(|| buf.extend_from_slice(&[4, 5]));
//! assert_eq!(n, 1, "grown once");
//! ```
//!
//! Per thread, so tests running in parallel on other threads do not count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The system allocator, counting allocations and reallocations per thread.
pub struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

/// `try_with`: a thread being torn down has no counter left, and still allocates.
fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is forwarded to `System` with the caller's arguments unchanged; the
// thread-local counter allocates nothing.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

/// Allocations made on this thread so far.
pub fn allocated() -> usize {
    ALLOCS.with(Cell::get)
}

/// Runs `f` and returns its result with the allocations it made on this thread (0 unless
/// [`Counting`] is the binary's global allocator).
pub fn allocations<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let before = allocated();
    let r = f();
    (r, allocated() - before)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOC: Counting = Counting;

    #[test]
    fn counts_this_threads_allocations() {
        let (v, n) = allocations(|| vec![1u8; 64]);
        assert_eq!(n, 1);
        let (_, n) = allocations(|| {
            let mut w: Vec<u64> = Vec::with_capacity(1);
            w.extend_from_slice(&[1, 2, 3]);
            w
        });
        assert_eq!(n, 2, "one allocation and one reallocation");
        let (_, n) = allocations(|| v.len());
        assert_eq!(n, 0);
        let (_, n) = allocations(|| vec![0u32; 16]);
        assert_eq!(n, 1, "zeroed");
    }
}
