//! A counting global allocator for allocation-free tests.
//!
//! A test binary installs it with
//! `#[global_allocator] static GLOBAL: hilc_tests::alloc::Counting = hilc_tests::alloc::Counting;`
//! and measures a closure with [`allocations_in`]: only allocations (and
//! frees and reallocations) made on the calling thread while the closure
//! runs are counted, so other threads (a recorder's writer, the test
//! harness) may allocate as they like.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Forwards to the system allocator and counts the watched thread's calls.
pub struct Counting;

thread_local! {
    /// Whether this thread's calls are counted, and how many there were
    /// (const-initialised: using them never allocates). Per thread, so
    /// tests watching their own threads in parallel do not see each other.
    static WATCHED: Cell<bool> = const { Cell::new(false) };
    static CALLS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    if WATCHED.with(Cell::get) {
        CALLS.with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: forwards every call to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` with this thread's allocator calls counted; returns the count
/// (0 unless [`Counting`] is the binary's global allocator).
pub fn allocations_in(f: impl FnOnce()) -> u64 {
    let before = CALLS.with(Cell::get);
    WATCHED.with(|w| w.set(true));
    f();
    WATCHED.with(|w| w.set(false));
    CALLS.with(Cell::get) - before
}
