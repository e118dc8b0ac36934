//! A counting global allocator, for proving the loop allocation-free.
//!
//! Install it in a binary or test (`#[global_allocator] static A: CountingAlloc =
//! CountingAlloc;`); then [`allocations`] counts every allocation of the process and
//! [`thread_allocations`] those of the calling thread (e.g. the loop thread, read by
//! the runner). Without it installed both stay 0: check [`is_installed`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static ALLOCS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // const-initialised: touching it never allocates (no lazy init).
    static THREAD_ALLOCS: Cell<u64> = const { Cell::new(0) };
}

/// The system allocator plus counters (alloc, alloc_zeroed and realloc count; frees
/// do not).
#[derive(Debug, Default, Clone, Copy)]
pub struct CountingAlloc;

#[inline]
fn count() {
    ALLOCS.fetch_add(1, Ordering::Relaxed);
    // try_with: during thread teardown the slot may be gone; then only the global
    // counter moves.
    let _ = THREAD_ALLOCS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to `System` unchanged; counting has no effect on the memory.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations of the whole process so far.
pub fn allocations() -> u64 {
    ALLOCS.load(Ordering::Relaxed)
}

/// Allocations made by the calling thread so far.
pub fn thread_allocations() -> u64 {
    THREAD_ALLOCS.with(|c| c.get())
}

/// Whether [`CountingAlloc`] is the global allocator (allocates once to find out).
pub fn is_installed() -> bool {
    let before = thread_allocations();
    let b = std::hint::black_box(Box::new(0u64));
    drop(b);
    thread_allocations() > before
}
